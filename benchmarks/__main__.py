"""Run every benchmark module and print one table (see ``benchmarks/__init__.py``)."""

from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
import sys
import time
from pathlib import Path


def _modules(only: str | None):
    here = Path(__file__).parent
    for info in sorted(pkgutil.iter_modules([str(here)]), key=lambda m: m.name):
        if info.name.startswith("bench_") and (only is None or only in info.name):
            yield importlib.import_module(f"benchmarks.{info.name}")


def _fmt(x, spec="{:.4g}"):
    return "-" if x is None else spec.format(x)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="small sizes (a smoke run, as in CI)")
    parser.add_argument("--json", metavar="PATH", help="write the records as a JSON list")
    parser.add_argument("--only", metavar="SUBSTRING", help="run only modules whose name contains this")
    args = parser.parse_args(argv)

    records = []
    header = f"{'benchmark':<58} {'value':>10} {'unit':<6} {'ratio':>7} {'goal':>6}  reference"
    print(header)
    print("-" * len(header))
    for mod in _modules(args.only):
        t0 = time.perf_counter()
        for rec in mod.run(args.quick):
            records.append(rec)
            flag = ""
            if rec.get("ratio") is not None and rec.get("goal") is not None:
                flag = " ok" if rec["ratio"] <= rec["goal"] else " MISS"
            print(
                f"{rec['name']:<58} {_fmt(rec['value']):>10} {rec['unit']:<6} "
                f"{_fmt(rec.get('ratio'), '{:.3f}'):>7} {_fmt(rec.get('goal'), '{:.3g}'):>6}{flag:5} "
                f"{rec.get('reference') or ''}",
                flush=True,
            )
        print(f"  ({mod.__name__} took {time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    if args.json:
        Path(args.json).write_text(json.dumps(records, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
