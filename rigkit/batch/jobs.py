"""Jobs files: which characters to bake with which rig files, and with what settings.

A jobs file is TOML (paths and globs relative to its folder)::

    rigkit_batch = 1

    [settings]                     # optional: every job's settings (each key optional)
    encoding = "morph"             # "morph", "pca" or "skin" (default: each rig file's)
    fps = 30                       # default: each rig file's
    duration = 2.0                 # seconds (default: each rig file's, else its longest track)
    deformer = "spline"            # override every chain's deformer ("spline" or "harmonic")
    save_frames = false            # also write each take's exact frames (<rig>.npz)
    format = "glb"                 # "glb" or "gltf" (+ .bin)

    [[jobs]]                       # one table per group: every character × every rig file
    characters = ["characters/*.glb", "hero.gltf"]
    rigs = ["rigs/walk.rig.toml", "rigs/wave.rig.toml"]
    fps = 15                       # any [settings] key: overrides it for this group's jobs

    [[jobs]]
    rigs = ["salamander/*.rig.toml"]   # no characters: each rig file's own `character`

    [cluster]                      # optional: run on a dask.distributed scheduler
    scheduler = "tcp://10.0.0.5:8786"

Every (character, rig file) pair is one :class:`Job`; its output is
``OUT/<character stem>/<rig stem>.glb`` (the rig stem drops ``.toml`` and ``.rig``), so two
jobs that would write one file are refused before anything runs.
"""

from __future__ import annotations

import glob
import hashlib
import json
import math
import os
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rigkit.errors import InputError, RigkitError
from rigkit.rig.spec import DEFORMERS, ENCODINGS, RigSpec

FORMAT_VERSION = 1
FORMATS = ("glb", "gltf")
#: the settings a job takes, with their defaults (None: the rig file's)
SETTINGS: dict[str, Any] = {
    "encoding": None,
    "fps": None,
    "duration": None,
    "deformer": None,
    "base": None,
    "save_frames": False,
    "format": "glb",
}
_TOP = {"rigkit_batch", "settings", "jobs", "cluster"}
_CLUSTER = {"scheduler"}
_CHUNK = 1 << 20


@dataclass(frozen=True)
class Job:
    """One take: a character baked with one rig file, its settings and where it goes.

    ``id`` is ``<character stem>/<rig stem>``, unique in a batch; ``character`` is None when
    the rig file names it and could not be read here (the job then fails with the rig's error).
    ``inputs`` maps each input file (absolute path) to its sha256; ``settings`` holds the
    :data:`SETTINGS` keys; ``out`` and ``frames`` are absolute output paths (``frames``
    None unless ``save_frames``).

    Examples
    --------
    >>> job = Job("hero/walk", "/data/hero.glb", "/data/walk.rig.toml", {}, dict(SETTINGS), "/out/hero/walk.glb")
    >>> job.outputs
    ('/out/hero/walk.glb',)
    """

    id: str
    character: str | None
    rig: str
    inputs: Mapping[str, str]
    settings: Mapping[str, Any]
    out: str
    frames: str | None = None
    error: str | None = field(default=None, compare=False)  # a failure known before it runs

    @property
    def outputs(self) -> tuple[str, ...]:
        """Every file the job writes: the glTF (and its ``.bin``), the frames."""
        files = [self.out]
        if self.out.endswith(".gltf"):
            files.append(self.out[: -len(".gltf")] + ".bin")
        if self.frames is not None:
            files.append(self.frames)
        return tuple(files)


@dataclass(frozen=True)
class JobsFile:
    """A parsed jobs file: its jobs, its path and the scheduler it names (or None).

    Examples
    --------
    >>> JobsFile((), None, None).jobs
    ()
    """

    jobs: tuple[Job, ...]
    path: str | None
    scheduler: str | None


def sha256_file(path: str | os.PathLike) -> str:
    """The sha256 of a file's bytes, as hex.

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    str
        64 hex digits.

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "empty")
    >>> open(path, "wb").close()
    >>> sha256_file(path)[:16]
    'e3b0c44298fc1c14'
    """
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def character_files(path: str | os.PathLike) -> list[str]:
    """A character file and the files a ``.gltf`` refers to (buffers, images), which exist.

    A ``.glb`` is one file. A ``.gltf`` names its buffers and images by relative URI; those
    are inputs of a bake too, so a change to them must rerun its jobs. A file that cannot
    be read as JSON is returned alone (the bake reports what is wrong with it).

    Parameters
    ----------
    path : str or os.PathLike
        The character file.

    Returns
    -------
    list of str
        Absolute paths, the character first.

    Examples
    --------
    >>> import json, os, tempfile
    >>> folder = tempfile.mkdtemp()
    >>> open(os.path.join(folder, "a.bin"), "wb").close()
    >>> with open(os.path.join(folder, "a.gltf"), "w") as fh:
    ...     json.dump({"buffers": [{"uri": "a.bin"}, {"uri": "data:,"}]}, fh)
    >>> [os.path.basename(p) for p in character_files(os.path.join(folder, "a.gltf"))]
    ['a.gltf', 'a.bin']
    """
    main = os.path.abspath(path)
    files = [main]
    if not main.lower().endswith(".gltf"):
        return files
    try:
        with open(main, "rb") as fh:
            doc = json.loads(fh.read())
    except (OSError, ValueError):
        return files
    if not isinstance(doc, dict):
        return files
    folder = os.path.dirname(main)
    for key in ("buffers", "images"):
        entries = doc.get(key)
        for entry in entries if isinstance(entries, list) else []:
            uri = entry.get("uri") if isinstance(entry, dict) else None
            if isinstance(uri, str) and uri and ":" not in uri:
                from urllib.parse import unquote

                p = os.path.normpath(os.path.join(folder, unquote(uri)))
                if os.path.isfile(p) and p not in files:
                    files.append(p)
    return files


def rig_stem(path: str | os.PathLike) -> str:
    """A rig file's name for its outputs: ``walk.rig.toml`` → ``walk``.

    Parameters
    ----------
    path : str or os.PathLike
        The rig file.

    Returns
    -------
    str
        The name without ``.toml`` and ``.rig``.

    Examples
    --------
    >>> rig_stem("rigs/walk.rig.toml"), rig_stem("wave.toml")
    ('walk', 'wave')
    """
    name = Path(path).name
    for suffix in (".toml", ".rig"):
        if name.lower().endswith(suffix):
            name = name[: -len(suffix)]
    return name


def check_settings(values: Mapping[str, Any], where: str) -> dict[str, Any]:
    """Check job settings (keys of :data:`SETTINGS`), returning them as plain values.

    Parameters
    ----------
    values : mapping
        Some of the :data:`SETTINGS` keys.
    where : str
        Names the file and table in an error message.

    Returns
    -------
    dict
        The settings given, checked (fps and duration as floats).

    Raises
    ------
    InputError
        An unknown key or a bad value; ``base`` while rig files have no base clips.

    Examples
    --------
    >>> check_settings({"fps": 24, "encoding": "skin"}, "jobs.toml: [settings]")
    {'fps': 24.0, 'encoding': 'skin'}
    >>> check_settings({"fps": 0}, "jobs.toml: [settings]")
    Traceback (most recent call last):
    ...
    rigkit.errors.InputError: jobs.toml: [settings]: fps must be a positive number, got 0
    """
    out: dict[str, Any] = {}
    for key, value in values.items():
        if key not in SETTINGS:
            raise InputError(f"{where}: unknown key {key!r} (known: {', '.join(SETTINGS)})")
        if key in ("fps", "duration"):
            ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
            ok = ok and (value > 0 if key == "fps" else value >= 0)
            if not ok:
                need = "a positive number" if key == "fps" else "a non-negative number"
                raise InputError(f"{where}: {key} must be {need}, got {value!r}")
            value = float(value)
        elif key in ("encoding", "deformer", "format"):
            options = {"encoding": ENCODINGS, "deformer": DEFORMERS, "format": FORMATS}[key]
            if value not in options:
                raise InputError(f"{where}: {key} must be one of {', '.join(options)}, got {value!r}")
        elif key == "save_frames":
            if not isinstance(value, bool):
                raise InputError(f"{where}: save_frames must be true or false, got {value!r}")
        # a base clip is the name of one of the character's clips, checked when its rig is built
        elif key == "base" and (not isinstance(value, str) or not value):
            raise InputError(f"{where}: base must be the name of one of the character's clips, got {value!r}")
        out[key] = value
    return out


def expand(
    groups: Sequence[Mapping[str, Any]],
    out: str | os.PathLike,
    *,
    root: str | os.PathLike = ".",
    settings: Mapping[str, Any] | None = None,
    where: str = "jobs",
) -> tuple[Job, ...]:
    """The jobs of some groups: each group's characters × its rig files.

    Parameters
    ----------
    groups : sequence of mapping
        Each has ``rigs`` (paths or globs), optionally ``characters`` (paths or globs;
        default: each rig file's own ``character``) and any :data:`SETTINGS` key.
    out : str or os.PathLike
        The output folder.
    root : str or os.PathLike, optional
        What relative paths and globs are relative to.
    settings : mapping, optional
        Settings for every group (a group's own keys win).
    where : str, optional
        Names the source in error messages.

    Returns
    -------
    tuple of Job
        In the groups' order, characters then rigs.

    Raises
    ------
    InputError
        A pattern that matches no file, a missing key, two jobs writing one file.

    Examples
    --------
    >>> import os, tempfile
    >>> from rigkit.rig import RigSpec
    >>> folder = tempfile.mkdtemp()
    >>> for name in ("fox.glb", "cat.glb"):
    ...     open(os.path.join(folder, name), "wb").close()
    >>> RigSpec.single(root="t0", tip="t6").save(os.path.join(folder, "run.rig.toml"))
    >>> out = os.path.join(folder, "out")
    >>> jobs = expand([{"characters": ["*.glb"], "rigs": ["run.rig.toml"], "fps": 12}], out, root=folder)
    >>> [(j.id, j.settings["fps"], os.path.relpath(j.out, folder)) for j in jobs]
    [('cat/run', 12.0, 'out/cat/run.glb'), ('fox/run', 12.0, 'out/fox/run.glb')]
    """
    base = check_settings(settings or {}, where)
    root = Path(root)
    out_dir = os.path.abspath(os.fspath(out))
    jobs: list[Job] = []
    writers: dict[str, int] = {}
    for g, group in enumerate(groups):
        label = f"{where}: [[jobs]] {g}"
        if not isinstance(group, Mapping):
            raise InputError(f"{label}: must be a table")
        unknown = set(group) - {"characters", "rigs"} - set(SETTINGS)
        if unknown:
            raise InputError(f"{label}: unknown key {sorted(unknown)[0]!r}")
        own = check_settings({k: v for k, v in group.items() if k in SETTINGS}, label)
        job_settings = {**SETTINGS, **base, **own}
        if "rigs" not in group:
            raise InputError(f"{label}: needs 'rigs' (rig files or globs)")
        rigs = _matches(group["rigs"], root, f"{label}: rigs")
        characters = None
        if group.get("characters") is not None:
            characters = _matches(group["characters"], root, f"{label}: characters")
        for character in characters if characters is not None else [None]:
            for rig in rigs:
                jobs.append(_job(character, rig, job_settings, out_dir))
    inputs = {p for job in jobs for p in job.inputs}
    for k, job in enumerate(jobs):
        for path in job.outputs:
            other = writers.setdefault(path, k)
            if other != k:
                raise InputError(
                    f"{where}: jobs {jobs[other].character} × {jobs[other].rig} and {job.character} × {job.rig} "
                    f"would both write {path}; give the characters or rig files distinct names"
                )
            if path in inputs:
                raise InputError(
                    f"{where}: job {job.id} would overwrite the input {path}; choose another output folder"
                )
    return tuple(jobs)


def _matches(patterns: Any, root: Path, where: str) -> list[str]:
    if isinstance(patterns, str):
        patterns = [patterns]
    if not isinstance(patterns, list) or not all(isinstance(p, str) and p for p in patterns):
        raise InputError(f"{where}: must be a list of paths or globs")
    found: list[str] = []
    for pattern in patterns:
        full = os.path.join(root, os.path.expanduser(pattern))
        hits = sorted(glob.glob(full, recursive=True)) if glob.has_magic(pattern) else [full]
        hits = [h for h in hits if os.path.isfile(h)]
        if not hits:
            raise InputError(f"{where}: {pattern!r} matches no file (relative to {root})")
        found.extend(os.path.abspath(h) for h in hits if os.path.abspath(h) not in found)
    return found


def _job(character: str | None, rig: str, settings: dict[str, Any], out_dir: str) -> Job:
    error = None
    if character is None:
        try:
            named = RigSpec.load(rig).resolve_character()
        except RigkitError as exc:
            error = str(exc)
            named = None
        else:
            if named is None:
                error = f"{rig}: no character given (list it under 'characters' or set 'character' in the rig file)"
        character = None if named is None else os.path.abspath(named)
    inputs: dict[str, str] = {}
    for path in [*(character_files(character) if character is not None else []), rig]:
        try:
            inputs[path] = sha256_file(path)
        except OSError as exc:
            error = error or f"{path}: {exc.strerror or exc}"
    stem = Path(character).stem if character is not None else "(no character)"
    name = rig_stem(rig)
    folder = os.path.join(out_dir, stem)
    out = os.path.join(folder, f"{name}.{settings['format']}")
    frames = os.path.join(folder, f"{name}.npz") if settings["save_frames"] else None
    return Job(f"{stem}/{name}", character, rig, inputs, dict(settings), out, frames, error)


def load_jobs(path: str | os.PathLike, out: str | os.PathLike) -> JobsFile:
    r"""Read a jobs file (see the module docstring) and expand its jobs into ``out``.

    Parameters
    ----------
    path : str or os.PathLike
        The jobs file (TOML).
    out : str or os.PathLike
        The output folder.

    Returns
    -------
    JobsFile
        Its jobs and the scheduler its ``[cluster]`` table names.

    Raises
    ------
    InputError
        The file cannot be read or is not a valid jobs file.

    Examples
    --------
    >>> import os, tempfile
    >>> from rigkit.rig import RigSpec
    >>> folder = tempfile.mkdtemp()
    >>> open(os.path.join(folder, "fox.glb"), "wb").close()
    >>> RigSpec.single(root="t0", tip="t6").save(os.path.join(folder, "run.rig.toml"))
    >>> with open(os.path.join(folder, "jobs.toml"), "w") as fh:
    ...     _ = fh.write('rigkit_batch = 1\n[[jobs]]\ncharacters = ["fox.glb"]\nrigs = ["run.rig.toml"]\n')
    >>> [j.id for j in load_jobs(os.path.join(folder, "jobs.toml"), os.path.join(folder, "out")).jobs]
    ['fox/run']
    """
    where = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: not valid TOML ({exc})") from None
    version = doc.get("rigkit_batch")
    if version != FORMAT_VERSION or isinstance(version, bool):
        raise InputError(f"{where}: needs rigkit_batch = {FORMAT_VERSION} (got {version!r})")
    unknown = set(doc) - _TOP
    if unknown:
        raise InputError(f"{where}: unknown key {sorted(unknown)[0]!r} (known: {', '.join(sorted(_TOP))})")
    settings = doc.get("settings", {})
    cluster = doc.get("cluster", {})
    groups = doc.get("jobs")
    if not isinstance(settings, dict) or not isinstance(cluster, dict):
        raise InputError(f"{where}: [settings] and [cluster] must be tables")
    if not isinstance(groups, list) or not groups:
        raise InputError(f"{where}: no [[jobs]] table; list each group of characters and rigs as [[jobs]]")
    if set(cluster) - _CLUSTER:
        raise InputError(f"{where}: [cluster]: unknown key {sorted(set(cluster) - _CLUSTER)[0]!r}")
    scheduler = cluster.get("scheduler")
    if scheduler is not None and not isinstance(scheduler, str):
        raise InputError(f"{where}: [cluster] scheduler must be an address such as 'tcp://host:8786'")
    jobs = expand(groups, out, root=Path(path).parent, settings=settings, where=where)
    return JobsFile(jobs, os.path.abspath(path), scheduler)


__all__ = [
    "FORMATS",
    "FORMAT_VERSION",
    "SETTINGS",
    "Job",
    "JobsFile",
    "character_files",
    "check_settings",
    "expand",
    "load_jobs",
    "rig_stem",
    "sha256_file",
]
