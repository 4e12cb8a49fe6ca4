"""The rig frame against 4-influence linear-blend skinning, numpy and compiled, timed in alternation.

The rig frame is every chain's FABRIK solve + key-motor fit + deform + normals; the
skinning pass covers the whole mesh (positions and renormalized normals).

Rows (issues #13 and #19):

- the embedded default character with all six chains (tail, neck and a front leg moving
  along the default tracks, the other legs holding) against numpy LBS4, goal 1.5 (#13);
- the default character at 50k vertices against a compiled (numba) LBS4, goal 3 (#19);
- twist: the default character with every chain twisted (0° → 90°, plus its tip's roll)
  against the same rig untwisted, goal 1.2 (#20);
- a skinned humanoid — CesiumMan, from the development models the tests use, subdivided twice
  (41,154 vertices: the next subdivision would be 160k; the rows name the real count), skin
  weights interpolated — rigged with both arms and both legs from its
  ``rigkit init`` starter rig, against the compiled LBS4, goal 4;
- start-up: a fresh interpreter that builds the default rig and computes its first frame
  (the ahead-of-time kernels built by ``rigkit compile`` and rigkit's disk cache warm: the
  second start after an install) against one that imports numpy and scipy, goal 3; the
  first start with every cache empty (compiling every kernel, solving every field) and the
  ``rigkit compile`` time are reported beside it, with the numba and scipy modules the
  start-up imported;
- bake + export morph, 120 frames of that humanoid (2 chains moving), against 120 compiled
  LBS4 frames plus writing the same number of bytes with numpy, goal 3;
- stretch (issue #20): the default character's frames with its tail pulled to 1.3 times its
  reach and stretchy (stretching by 1.3 every frame) against the same rig with the tail rigid
  and pulled to its full reach (the same straight solve), goal 1.2.

The LBS references gather each vertex's four joint matrices (float64) and apply their blend:
the per-frame work of a game engine's CPU skinning. The compiled one is
``benchmarks.references.lbs`` (serial numba, rigkit's compile options) run on the positions
and on the normals.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rigkit.gltf import load_character
from rigkit.model import Character
from rigkit.rig import Rig, RigSpec, StretchSpec, TrackSpec, TwistSpec, default_rig
from rigkit.rig.limbs import starter_rig_toml

from ._util import best_interleaved, record
from .references import lbs_with_normals


def models_folder() -> Path:
    """Where the tests find the real third-party characters (``tests/support/models.py`` says)."""
    tests = Path(__file__).resolve().parents[1] / "tests"
    if str(tests) not in sys.path:
        sys.path.insert(0, str(tests))
    from support.models import MODELS

    return Path(MODELS)


def _lbs_inputs(character: Character, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    idx = np.ascontiguousarray(np.asarray(character.joints)[:, :4])
    w = np.ascontiguousarray(np.asarray(character.weights)[:, :4])
    J = len(character.skeleton) if character.skeleton is not None else 1
    q = rng.normal(size=(J, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    from scipy.spatial.transform import Rotation

    mats = np.zeros((J, 3, 4))
    mats[:, :, :3] = Rotation.from_quat(q).as_matrix()
    mats[:, :, 3] = rng.normal(size=(J, 3))
    pts = np.ascontiguousarray(character.vertices, dtype=np.float64)
    nrm = np.ascontiguousarray(character.normals, dtype=np.float64)
    return idx, w, mats, pts, nrm


def lbs4(character: Character, rng: np.random.Generator):
    """A 4-influence float64 LBS pass over the whole mesh with random joint motions, in numpy."""
    idx, w, mats, pts, nrm = _lbs_inputs(character, rng)

    def run() -> None:
        a = np.einsum("vk,vkij->vij", w, mats[idx])
        p = np.einsum("vij,vj->vi", a[:, :, :3], pts) + a[:, :, 3]
        n = np.einsum("vij,vj->vi", a[:, :, :3], nrm)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return p

    return run


def lbs4_compiled(character: Character, rng: np.random.Generator):
    """The compiled LBS4 pass on positions and normals, warmed.

    One blended matrix per vertex serves both and the normals are renormalized
    (``benchmarks.references.lbs_with_normals``), as an engine's skinning pass does.
    """
    idx, w, mats, pts, nrm = _lbs_inputs(character, rng)
    idx = idx.astype(np.int32)
    out = (np.empty_like(pts), np.empty_like(nrm))

    def run() -> None:
        lbs_with_normals(pts, nrm, idx, w, mats, out)

    run()
    return run


def track_targets(rig: Rig, n: int) -> list[list[np.ndarray]]:
    """Every chain's target at ``n`` evenly spaced times of the rig's tracks."""
    tracks = rig.tracks()
    duration = max(t.duration for t in tracks.values())
    times = np.linspace(0.0, duration, n)
    return [[tracks[name].at(t) for name in rig.chain_names] for t in times]


def frames_of(rig: Rig, n: int, targets: list[list[np.ndarray]] | None = None):
    """A function that poses ``n`` frames of the rig's tracks (or ``targets``) in order, warm-started."""
    targets = track_targets(rig, n) if targets is None else targets
    out = (rig.rest_positions.copy(), np.asarray(rig.character.normals).copy())

    def run() -> None:
        pose = None
        for tg in targets:
            pose = rig.pose_frame(tg, warm=pose, out=out)

    return run


def subdivide(c: Character, times: int) -> Character:
    """Midpoint subdivision (each triangle into four), skin weights and UVs interpolated.

    The edge midpoints are shared, so seams stay seams.
    """
    V, F = np.asarray(c.vertices), np.asarray(c.faces)
    W = c.dense_weights()
    uv = None if c.uvs is None else np.asarray(c.uvs)
    for _ in range(times):
        e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(e, axis=0, return_inverse=True)
        mid = len(V) + inv.reshape(3, -1).T  # (F, 3): midpoints of edges 01, 12, 20
        V = np.vstack([V, 0.5 * (V[uniq[:, 0]] + V[uniq[:, 1]])])
        W = np.vstack([W, 0.5 * (W[uniq[:, 0]] + W[uniq[:, 1]])])
        if uv is not None:
            uv = np.vstack([uv, 0.5 * (uv[uniq[:, 0]] + uv[uniq[:, 1]])])
        a, b, d = F[:, 0], F[:, 1], F[:, 2]
        m01, m12, m20 = mid[:, 0], mid[:, 1], mid[:, 2]
        F = np.concatenate(
            [
                np.stack([a, m01, m20], 1),
                np.stack([m01, b, m12], 1),
                np.stack([m20, m12, d], 1),
                np.stack([m01, m12, m20], 1),
            ]
        )
    top = np.argsort(-W, axis=1)[:, :4]
    tw = np.take_along_axis(W, top, axis=1)
    return Character(
        vertices=V,
        faces=F,
        uvs=uv,
        materials=c.materials,
        skeleton=c.skeleton,
        joints=top,
        weights=tw,
        name=f"{c.name} x{4**times}",
    )


def humanoid_rig(character: Character, chains: tuple[str, ...]) -> Rig:
    spec = RigSpec.from_toml(starter_rig_toml(character, None))
    rest = TrackSpec((0.0,), ((0.0, 0.0, 0.0),), "linear")
    return Rig(
        character,
        dataclasses.replace(
            spec, chains=tuple(c if c.name in chains else dataclasses.replace(c, track=rest) for c in spec.chains)
        ),
    )


def frame_row(name: str, rig: Rig, n_frames: int, rounds: int, reference, ref_name: str, goal: float) -> dict:
    ours, ref = best_interleaved(frames_of(rig, n_frames), reference, rounds)
    per = ours / n_frames
    return record(
        f"rig frame, {name}",
        per * 1e3,
        "ms",
        reference=ref_name,
        reference_value=ref * 1e3,
        goal=goal,
        lbs4_ms=ref * 1e3,
    )


def twist_row(quick: bool) -> dict:
    """The default rig's frame with every chain twisted against the same frames untwisted."""
    detail = 0.4 if quick else 1.0
    n_frames, rounds = (10, 2) if quick else (60, 5)
    plain = default_rig(detail)
    twisted = default_rig(detail, twist=TwistSpec(0.0, 90.0, "tip"))
    ours, ref = best_interleaved(frames_of(twisted, n_frames), frames_of(plain, n_frames), rounds)
    return record(
        f"rig frame with twist on every chain, default character ({plain.character.n_vertices:,} v)",
        ours / n_frames * 1e3,
        "ms",
        reference="the same rig and frames without twist",
        reference_value=ref / n_frames * 1e3,
        goal=1.2,
    )


NUMPY_LBS = "numpy 4-influence LBS, whole mesh"
NUMBA_LBS = "compiled 4-influence LBS, positions + normals in one pass (benchmarks.references)"

_STARTUP = """
from rigkit.rig import default_rig
rig = default_rig({detail})
tracks = rig.tracks()
rig.pose_frame([tracks[name].at(0.5) for name in rig.chain_names])
"""


def _run_python(code: str, env: dict | None = None) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
    return time.perf_counter() - t0


def _run_rigkit(args: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "rigkit", *args], check=True, env=env)
    return time.perf_counter() - t0


_MODULES_LOADED = """
import sys
print(",".join(sorted(m for m in sys.modules if m == "numba" or m.startswith("scipy."))))
"""


def startup_rows(quick: bool) -> list[dict]:
    """``rigkit demo``'s start-up to its first frame against ``import numpy, scipy``.

    The install is ``pip install`` and then ``rigkit compile`` (the ahead-of-time kernels,
    which ``rigkit demo`` starts by itself after its first run), timed as ``aot_build_s``.
    Both run in a fresh cache folder; the first start before it, with numba's cache empty
    too, is ``first_start_compiling_s``.
    """
    code = _STARTUP.format(detail=0.4 if quick else 1.0)
    with tempfile.TemporaryDirectory() as cold_cache, tempfile.TemporaryDirectory() as cache:
        # every kernel compiled, the character generated and every field solved (both caches empty)
        cold = _run_python(code, {**os.environ, "NUMBA_CACHE_DIR": cold_cache, "RIGKIT_CACHE_DIR": cold_cache})
        env = {**os.environ, "RIGKIT_CACHE_DIR": cache}
        env.pop("RIGKIT_AOT", None)
        # an install compiles rigkit's bytecode, as pip does, and as numpy's and scipy's is:
        # without it each start recompiles every module (0.3 s of the 0.5 s of imports)
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        build = _run_rigkit(["compile", "--quiet"], env)
        _run_python(code, env)  # rigkit's disk cache, filled for this detail
        loaded = subprocess.run(
            [sys.executable, "-c", code + _MODULES_LOADED], check=True, env=env, capture_output=True, text=True
        ).stdout.strip()
        ours, ref = best_interleaved(
            lambda: _run_python(code, env), lambda: _run_python("import numpy, scipy", env), 3 if quick else 5
        )
    return [
        record(
            "rigkit demo start-up to its first frame (kernels cached)",
            ours,
            "s",
            reference='python -c "import numpy, scipy"',
            reference_value=ref,
            goal=3.0,
            first_start_compiling_s=cold,
            aot_build_s=build,
            numba_scipy_modules_at_start=loaded or "none",
        )
    ]


def bake_row(cesium: Path, quick: bool, rng: np.random.Generator) -> dict:
    """Bake + export morph of a 2-chain take on the 50k humanoid vs compiled LBS4 frames + numpy writes."""
    humanoid = subdivide(load_character(cesium), 1 if quick else 2)
    rig = humanoid_rig(humanoid, ("left_arm", "right_leg"))
    frames_n = 30 if quick else 120
    lbs = lbs4_compiled(humanoid, rng)
    with tempfile.TemporaryDirectory() as tmp:
        out, raw = Path(tmp) / "take.glb", Path(tmp) / "take.bin"

        def bake() -> None:
            f = rig.bake(fps=frames_n / 4.0, duration=4.0 * (frames_n - 1) / frames_n)
            rig.export(out, f, encoding="morph")

        bake()
        size = out.stat().st_size
        payload = np.zeros(size // 4, dtype=np.float32)

        def reference() -> None:
            for _ in range(frames_n):
                lbs()
            payload.tofile(raw)

        ours, ref = best_interleaved(bake, reference, 1 if quick else 2)
    return record(
        f"rigkit bake + export morph, {frames_n} frames x {humanoid.n_vertices:,} v",
        ours,
        "s",
        reference=f"{frames_n} compiled LBS4 frames + numpy write of {size:,} bytes",
        reference_value=ref,
        goal=3.0,
    )


def stretch_row(quick: bool, n_frames: int, rounds: int) -> dict:
    """The default character's frames with a stretchy tail against the same frames with it rigid.

    The tail's targets are its track's directions from its root: at 1.3 times its length for
    the stretchy tail, which stretches by 1.3 in every frame (FABRIK on scaled bones, the scale
    keys, both scales in the deformer and the skeleton), and at its full length for the rigid
    one, so that both solve the same straight chain and reach their targets (a rigid tail
    short of its target would re-solve from rest every frame, which is not the cost of stretch).
    """
    rig = default_rig(0.4 if quick else 1.0)
    tail = rig.binding("tail")
    root = tail.rest_points[0]  # the tail's root: no chain above it moves
    k = rig.chain_names.index("tail")

    def pulled(reach: float) -> list[list[np.ndarray]]:
        targets = track_targets(rig, n_frames)
        for tg in targets:
            d = tg[k] - root
            tg[k] = root + reach * tail.chain.length * d / np.linalg.norm(d)
        return targets

    stretchy, rigid = frames_of(rig, n_frames, pulled(1.3)), frames_of(rig, n_frames, pulled(1.0))

    def with_stretch() -> None:
        rig.set_stretch("tail", StretchSpec(max=1.5))
        stretchy()

    def without() -> None:
        rig.set_stretch("tail", None)
        rigid()

    with_stretch()  # the same warm-up for both
    without()
    ours, ref = best_interleaved(with_stretch, without, rounds)
    rig.set_stretch("tail", None)
    return record(
        f"rig frame, stretchy tail x1.3 ({rig.character.n_vertices:,} v)",
        ours / n_frames * 1e3,
        "ms",
        reference="the same frames, the tail rigid at full reach",
        reference_value=ref / n_frames * 1e3,
        goal=1.2,
    )


def run(quick: bool) -> list[dict]:
    rng = np.random.default_rng(0)
    n_frames, rounds = (10, 2) if quick else (60, 5)
    rows = []
    rig = default_rig(0.4 if quick else 1.0)
    name = f"default character, 6 chains ({rig.character.n_vertices:,} v)"
    rows.append(frame_row(name, rig, n_frames, rounds, lbs4(rig.character, rng), NUMPY_LBS, 1.5))
    rows.append(twist_row(quick))
    rig = default_rig(0.5 if quick else 1.23)  # ≈ 50k vertices
    name = f"default character, 6 chains ({rig.character.n_vertices:,} v)"
    rows.append(frame_row(name, rig, n_frames, rounds, lbs4_compiled(rig.character, rng), NUMBA_LBS, 3.0))
    rows.append(stretch_row(quick, n_frames, rounds))
    cesium = models_folder() / "CesiumMan.glb"
    if not cesium.is_file():
        print(f"bench_rig: {cesium} not found; the humanoid rows are skipped")
        return rows + startup_rows(quick)
    humanoid = subdivide(load_character(cesium), 1 if quick else 2)
    rig = humanoid_rig(humanoid, ("left_arm", "right_arm", "left_leg", "right_leg"))
    name = f"humanoid, 4 chains ({humanoid.n_vertices:,} v)"
    rows.append(frame_row(name, rig, n_frames, rounds, lbs4_compiled(humanoid, rng), NUMBA_LBS, 4.0))
    rows.append(frame_row(name, rig, n_frames, rounds, lbs4(humanoid, rng), NUMPY_LBS, 1.5))
    rows += startup_rows(quick)
    rows.append(bake_row(cesium, quick, rng))
    return rows
