"""Blender as a third, independent glTF player for the tests.

``tools/blender/play.py`` runs inside Blender (``blender -b``): Blender's own glTF importer
loads the file, one animation plays, and Blender's depsgraph evaluates every mesh (shape
keys, armature modifier, object transforms) at each time; the vertices come back in glTF's
axes as a (T, V, 3) array, in the file's vertex order. Debian's ``blender`` package (with
``python3-numpy``, which its importer needs) is installed by ``.ci/run``; without it the
tests skip locally and fail in CI (:func:`support.tooling.missing`).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from support.tooling import missing

TOOL = Path(__file__).resolve().parents[2] / "tools" / "blender"
SCRIPT = TOOL / "play.py"


@dataclass(frozen=True)
class Played:
    """What Blender showed: ``rest`` (V, 3), ``positions`` (T, V, 3), its frame rate and clips."""

    rest: np.ndarray
    positions: np.ndarray
    fps: float
    clips: list[dict]


def require_blender() -> str:
    """The ``blender`` command, or skip (locally) / fail (CI)."""
    exe = shutil.which("blender")
    if exe is None:
        missing("blender (Debian: apt-get install blender python3-numpy)")
    assert exe is not None
    return exe


def _run(script: Path, args: list[str]) -> str:
    """Blender's standard output from running ``script`` with ``args``; a RuntimeError if it failed."""
    exe = require_blender()
    cmd = [exe, "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(script), "--", *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        raise RuntimeError(f"Blender failed on {args[0]}: {(r.stderr or r.stdout).strip()[-2000:]}")
    return r.stdout


def rigify_human(out, *options: str) -> Path:
    """A character on one of Blender's Rigify metarigs, written to ``out`` (.glb) by Blender.

    ``options`` (``tools/blender/rigify_human.py``): ``"mixamo"`` (Mixamo's bone names,
    centimetres under an armature scaled by 0.01), ``"fingers"`` (keep the hands' fingers),
    ``"tangents"`` (UV-unwrapped, exported with Blender's TANGENT),
    ``"wolf"``, ``"horse"``, ``"cat"``, ``"bird"`` or ``"shark"`` (that animal instead of the human); none: the human
    with Rigify's names, in metres.
    """
    _run(TOOL / "rigify_human.py", [str(Path(out).resolve()), *options])
    return Path(out)


def reexport(path, out) -> Path:
    """``path`` as Blender writes it: imported, then exported to ``out`` (a .glb) by Blender."""
    _run(TOOL / "reexport.py", [str(Path(path).resolve()), str(Path(out).resolve())])
    return Path(out)


def play(path, times, clip: str | None = None) -> Played:
    """World-space vertices of every mesh of ``path`` at each time in ``times``, as Blender plays it.

    ``clip`` names the glTF animation to play (default: the first, which Blender makes active).
    """
    times = np.asarray(times, dtype=np.float64).reshape(-1)
    with tempfile.TemporaryDirectory(prefix="rigkit-blender-") as tmp:
        out = Path(tmp) / "positions.f64"
        stamps = ",".join(repr(float(t)) for t in times)  # repr round-trips a float64 exactly
        args = [str(Path(path).resolve()), str(out), "--times", stamps]
        if clip is not None:
            args += ["--clip", clip]
        lines = [line for line in _run(SCRIPT, args).splitlines() if line.startswith("{")]
        if not lines:
            raise RuntimeError(f"Blender did not report what it played of {path}")
        info = json.loads(lines[-1])
        data = np.fromfile(out, dtype="<f8").reshape(info["frames"] + 1, info["vertices"], 3)
    return Played(data[0], data[1:], float(info["fps"]), info["clips"])
