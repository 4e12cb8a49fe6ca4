"""``rigkit batch JOBS.toml --out DIR``: bake every (character, rig file) pair of a jobs file."""

from __future__ import annotations

import argparse
import re
import sys

from rigkit.errors import InputError

_SIZE = re.compile(r"^\s*(\d+(?:\.\d+)?)\s*([kmgt]?)i?b?\s*$", re.IGNORECASE)


def parse_size(text: str) -> int:
    """Bytes of a size such as ``4G``, ``512M``, ``1.5GiB`` or ``1000000``.

    Parameters
    ----------
    text : str
        The size; K, M, G and T are powers of 1024.

    Returns
    -------
    int
        Bytes.

    Examples
    --------
    >>> parse_size("4G"), parse_size("512m"), parse_size("1000")
    (4294967296, 536870912, 1000)
    """
    m = _SIZE.match(text)
    if m is None:
        raise InputError(f"--max-memory {text!r}: give a size such as 4G or 512M")
    return int(float(m.group(1)) * 1024 ** " kmgt".index((m.group(2) or " ").lower()))


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``batch`` subcommand to ``sub`` (the ``rigkit`` subparsers)."""
    p = sub.add_parser(
        "batch",
        help="bake many characters × rig files from a jobs file, locally or on a Dask cluster",
        description="Bake every (character, rig file) pair that JOBS.toml lists into DIR/<character>/<rig>.glb, "
        "as `rigkit bake` would one by one, on a local pool of worker processes or on a running "
        "dask.distributed scheduler. DIR/manifest.json records each job (inputs and their sha256, settings, "
        "status, error, timings, outputs and their sha256) after each one; a rerun skips jobs whose inputs, "
        "settings and outputs are unchanged. A bad character or rig file fails its own jobs only.",
    )
    p.add_argument("jobs", metavar="JOBS.toml", help="the jobs file (see rigkit.batch.jobs)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="local worker processes (default: cores)")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:PORT",
        help="run on this dask.distributed scheduler (needs rigkit[cluster]; default: the jobs file's [cluster])",
    )
    p.add_argument("--timeout", type=float, default=None, metavar="S", help="stop and fail a job after S seconds")
    p.add_argument(
        "--max-memory", default=None, metavar="SIZE", help="address-space limit of each job's process, e.g. 4G"
    )
    p.add_argument("--force", action="store_true", help="rerun every job, even those already done")
    p.add_argument("--quiet", action="store_true", help="no progress, only the summary")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the batch and print the summary table; 0 when every job is done, else 1."""
    from rigkit.batch import run as run_batch
    from rigkit.batch import summary_table

    result = run_batch(
        args.jobs,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        timeout=args.timeout,
        max_memory=None if args.max_memory is None else parse_size(args.max_memory),
        force=args.force,
        progress=None if args.quiet else sys.stderr,
    )
    print(summary_table(result))
    return 0 if result.ok else 1
