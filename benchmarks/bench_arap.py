"""ARAP (skins.arap) against libigl's ``arap_solve`` (SPOKES energy), same meshes, same run.

Icosphere with its bottom cap fixed and its top cap moved by a motor. Per-iteration time:
one ``solve(iterations=1)`` warm-started from a previous result against ``igl.arap_solve``
with ``max_iter = 1`` from the same guess. Precomputation: binding the deformer (cotangent
weights, sparse operators, factorization) against ``igl.arap_precomputation``.
"""

from __future__ import annotations

import numpy as np

from benchmarks._util import best_interleaved, record


def _problem(subdivisions: int):
    import trimesh

    from rigkit import Motor

    mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    fixed = np.flatnonzero(v[:, 2] < -0.8)
    handles = np.flatnonzero(v[:, 2] > 0.8)
    motor = Motor.from_rotvec([0.6, 0.0, 0.0], translation=[0.2, 0.0, 0.3])
    return v, f, fixed, handles, motor


def run(quick: bool) -> list[dict]:
    try:
        import igl
    except ImportError:
        return []
    from skins.arap import ARAPDeformer

    records = []
    for sub in [4] if quick else [6, 7]:
        v, f, fixed, handles, motor = _problem(sub)
        n = len(v)
        b = np.concatenate([fixed, handles]).astype(np.int32)
        repeat = 3 if n < 50_000 else 2

        def ours_pre():
            return ARAPDeformer(v, f, fixed=fixed, handles=handles)

        def igl_pre():
            data = igl.ARAPData()
            data.energy = igl.ARAP_ENERGY_TYPE_SPOKES
            data.max_iter = 1
            igl.arap_precomputation(v, f, 3, b, data)
            return data

        t_pre, t_igl_pre = best_interleaved(ours_pre, igl_pre, repeat)
        deformer, data = ours_pre(), igl_pre()
        guess = deformer.solve(motor, iterations=2).positions
        bc = np.concatenate([v[fixed], motor.apply(v[handles])])
        t_it, t_igl_it = best_interleaved(
            lambda: deformer.solve(motor, iterations=1, initial=guess), lambda: igl.arap_solve(bc, data, guess), 10
        )
        records.append(
            record(
                f"arap iteration, icosphere {n} vertices",
                t_it,
                "s",
                reference="igl.arap_solve max_iter=1 (SPOKES)",
                reference_value=t_igl_it,
                goal=1.0,
                backend=deformer.backend,
            )
        )
        records.append(
            record(
                f"arap precomputation, icosphere {n} vertices",
                t_pre,
                "s",
                reference="igl.arap_precomputation (SPOKES)",
                reference_value=t_igl_pre,
                backend=deformer.backend,
            )
        )
    return records
