"""three.js as a second, independent glTF player for the tests.

``tools/threejs/play.mjs`` loads a file with three.js's ``GLTFLoader``, plays one clip with
an ``AnimationMixer`` and evaluates every mesh's vertices on the CPU the way three.js's
shaders do (morph targets, skinning, world matrix). It writes float64 positions to a file,
which :func:`play` reads back as a (T, V, 3) array. The pinned package is installed by
``npm ci`` in ``tools/threejs`` (``.ci/run`` does it); without node or the package the tests
skip locally and fail in CI (:func:`support.tooling.missing`).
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

TOOL = Path(__file__).resolve().parents[2] / "tools" / "threejs"
SCRIPT = TOOL / "play.mjs"


@dataclass(frozen=True)
class Played:
    """What three.js showed: ``positions`` (T, V, 3) and the file's meshes and clips."""

    positions: np.ndarray
    meshes: list[dict]
    clips: list[dict]


def require_threejs() -> Path:
    """The ``tools/threejs`` folder with ``three`` installed, or skip (locally) / fail (CI)."""
    if shutil.which("node") is None:
        missing("node (for three.js)")
    if not (TOOL / "node_modules" / "three" / "package.json").is_file():
        missing("three.js (node + tools/threejs; run `npm ci` there)")
    return TOOL


def play(path, times, clip: int | None = None) -> Played:
    """World-space vertices of every mesh of ``path`` with clip ``clip`` at each time in ``times``.

    ``clip`` None plays the first clip (the rest pose when there is none); -1 poses the rest.
    """
    require_threejs()
    times = np.asarray(times, dtype=np.float64).reshape(-1)
    with tempfile.TemporaryDirectory(prefix="rigkit-threejs-") as tmp:
        out = Path(tmp) / "positions.f64"
        stamps = ",".join(repr(float(t)) for t in times)  # repr round-trips a float64 exactly
        cmd = ["node", str(SCRIPT), str(Path(path).resolve()), str(out), "--times", stamps]
        if clip is not None:
            cmd += ["--clip", str(int(clip))]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=TOOL)
        if r.returncode != 0:
            raise RuntimeError(f"three.js could not play {path}: {r.stderr.strip()}")
        info = json.loads(r.stdout.strip().splitlines()[-1])
        positions = np.fromfile(out, dtype="<f8")
    positions = positions.reshape(info["frames"], info["vertices"], 3)
    return Played(positions, info["meshes"], info["clips"])
