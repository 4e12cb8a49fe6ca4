"""Motor kernels on 1M motors/points against scipy's compiled RigidTransform (same run)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import RigidTransform

from rigkit import Motor
from rigkit.algebra.motor import exp_apply

from ._util import best_interleaved, best_time, record


def run(quick: bool) -> list[dict]:
    n = 20_000 if quick else 1_000_000
    repeat = 3 if quick else 5
    rng = np.random.default_rng(0)
    ec = rng.normal(size=(n, 6))
    # the same motions in both conventions (see tests/test_motor.py::test_exp_coords_agree_with_scipy_screw)
    biv = np.concatenate([-ec[:, [2, 1, 0]] / 2, -ec[:, 3:] / 2], axis=1)
    pts = rng.normal(size=(n, 3))
    m = Motor.exp(biv)
    m2 = Motor.exp(biv[::-1].copy())
    rt = RigidTransform.from_exp_coords(ec)
    rt2 = RigidTransform.from_exp_coords(ec[::-1].copy())
    mat = rt.as_matrix()

    rows = []
    label = f"{n:,}"
    cases = [
        (
            "exp",
            lambda: Motor.exp(biv),
            lambda: RigidTransform.from_exp_coords(ec),
            "RigidTransform.from_exp_coords",
            0.5,
        ),
        ("log", lambda: m.log(), lambda: rt.as_exp_coords(), "RigidTransform.as_exp_coords", 0.5),
        ("compose", lambda: m * m2, lambda: rt * rt2, "RigidTransform * RigidTransform", 0.25),
        ("apply", lambda: m.apply(pts), lambda: rt.apply(pts), "RigidTransform.apply", 1.0),
        # the deformers' fused exp-and-apply (rigkit.algebra.screw), without building motors
        (
            "exp_apply",
            lambda: exp_apply(biv, pts),
            lambda: RigidTransform.from_exp_coords(ec).apply(pts),
            "RigidTransform.from_exp_coords(...).apply",
            0.5,
        ),
    ]
    for name, ours, ref, ref_name, goal in cases:
        t_ref = best_time(ref, repeat=repeat)
        t_ours = best_time(ours, repeat=repeat)
        rows.append(
            record(f"motor {name} ({label})", t_ours, "s", reference=ref_name, reference_value=t_ref, goal=goal)
        )
    # the goal of issue #19: one motor per point no slower than numpy's R p + t on contiguous
    # (n, 3, 3) rotations and (n, 3) translations; timed in alternation
    rot, trans = np.ascontiguousarray(mat[:, :3, :3]), np.ascontiguousarray(mat[:, :3, 3])
    t_ap, t_mat = best_interleaved(
        lambda: m.apply(pts), lambda: np.einsum("nij,nj->ni", rot, pts) + trans, rounds=repeat
    )
    rows.append(
        record(
            f"motor apply vs numpy R p + t einsum ({label})",
            t_ap,
            "s",
            reference="numpy einsum R p + t",
            reference_value=t_mat,
            goal=1.0,
        )
    )
    # the one exp(B)·p kernel against the unfused path it replaced (exp, then the sandwich)
    t_unfused = best_time(lambda: Motor.exp(biv).apply(pts), repeat=repeat)
    t_fused = best_time(lambda: exp_apply(biv, pts), repeat=repeat)
    rows.append(
        record(
            f"motor exp_apply vs Motor.exp(B).apply(p) ({label})",
            t_fused,
            "s",
            reference="Motor.exp(B).apply(p)",
            reference_value=t_unfused,
        )
    )
    return rows
