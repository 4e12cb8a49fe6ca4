"""FABRIK (ik) against ikpy's ``inverse_kinematics`` on the equivalent chain, same run.

A 10-bone chain (unit bones along +x), random reachable targets. ikpy models each ball
joint as two revolute joints (about z, then y) — the same reachable positions — and is
started from the same straight pose. Per-solve time and the worst end-effector error of
each; ours at tolerance 1e-6 × chain length, and at 1e-10 × length (below ikpy's
error, so that the times compare at an equal or smaller error). Batch: 10,000 independent chain/target
pairs in one ``ik.solve_batch`` call against a Python loop of ``ik.Chain(...).solve``.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from benchmarks._util import best_interleaved, best_time, record
from rigkit.jit import kernel


def ikpy_chain(lengths):
    """An ikpy Chain equivalent to a straight ik.Chain along +x with these bone lengths.

    Two revolute joints (z, then y) at every joint, links along x, a fixed tip.
    """
    from ikpy.chain import Chain
    from ikpy.link import OriginLink, URDFLink

    links = [OriginLink()]
    prev = 0.0
    for i, length in enumerate(lengths):
        links.append(
            URDFLink(f"j{i}z", origin_translation=[prev, 0, 0], origin_orientation=[0, 0, 0], rotation=[0, 0, 1])
        )
        links.append(URDFLink(f"j{i}y", origin_translation=[0, 0, 0], origin_orientation=[0, 0, 0], rotation=[0, 1, 0]))
        prev = float(length)
    links.append(URDFLink("tip", origin_translation=[prev, 0, 0], origin_orientation=[0, 0, 0], joint_type="fixed"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Chain(links, active_links_mask=[False] + [True] * (2 * len(lengths)) + [False])


def reachable_targets(rng, lengths, count):
    """End effectors of random poses, kept between 10 % and 95 % of full reach."""
    out = []
    while len(out) < count:
        d = rng.normal(size=(len(lengths), 3))
        d /= np.linalg.norm(d, axis=1)[:, None]
        t = (lengths[:, None] * d).sum(axis=0)
        if 0.1 <= np.linalg.norm(t) / lengths.sum() <= 0.95:
            out.append(t)
    return np.array(out)


def _versus_ikpy(quick: bool) -> list[dict]:
    try:
        import ikpy  # noqa: F401
    except ImportError:
        return []
    import ik

    n = 10
    lengths = np.ones(n)
    rest = np.concatenate([[0.0], np.cumsum(lengths)])[:, None] * [1.0, 0.0, 0.0]
    chain = ik.Chain(rest)
    kchain = ikpy_chain(lengths)
    rng = np.random.default_rng(0)
    targets = reachable_targets(rng, lengths, 3 if quick else 20)
    tol = 1e-6 * chain.length

    t0 = time.perf_counter()
    ikpy_err = []
    for t in targets:
        q = kchain.inverse_kinematics(t)
        ikpy_err.append(np.linalg.norm(kchain.forward_kinematics(q)[:3, 3] - t))
    t_ikpy = (time.perf_counter() - t0) / len(targets)

    out = []
    # 1e-6 L is the brief's tolerance; 1e-10 L is tighter than ikpy's own accuracy, so the
    # second record compares times at an equal-or-smaller error.
    for label, tol in (("1e-6 L", 1e-6 * chain.length), ("1e-10 L", 1e-10 * chain.length)):
        ours_err = [chain.solve(t, tolerance=tol, max_iterations=1000).error for t in targets]

        def ours(tol=tol):
            for t in targets:
                chain.solve(t, tolerance=tol, max_iterations=1000)

        t_ours = best_time(ours, repeat=3 if quick else 20) / len(targets)
        out.append(
            record(
                f"ik solve, {n}-bone chain, tol {label} (per solve)",
                t_ours * 1e3,
                "ms",
                reference="ikpy inverse_kinematics",
                reference_value=t_ikpy * 1e3,
                goal=0.05,
                error_max=float(np.max(ours_err)),
                reference_error_max=float(np.max(ikpy_err)),
                targets=len(targets),
            )
        )
    return out


def _batch(quick: bool) -> list[dict]:
    import ik

    b, n = (500, 10) if quick else (10_000, 10)
    rng = np.random.default_rng(1)
    lengths = rng.uniform(0.5, 1.5, size=(b, n))
    dirs = rng.normal(size=(b, n, 3))
    dirs /= np.linalg.norm(dirs, axis=2)[..., None]
    pos = np.concatenate([np.zeros((b, 1, 3)), np.cumsum(lengths[..., None] * dirs, axis=1)], axis=1)
    targets = np.stack([reachable_targets(rng, lengths[k], 1)[0] for k in range(b)])

    t_batch = best_time(lambda: ik.solve_batch(pos, targets), repeat=3)
    res = ik.solve_batch(pos, targets)

    def loop():
        for k in range(b):
            ik.Chain(pos[k]).solve(targets[k], initial=pos[k])

    chains = [ik.Chain(pos[k]) for k in range(b)]

    def loop_solves():
        for k in range(b):
            chains[k].solve(targets[k], initial=pos[k])

    t_loop = best_time(loop, repeat=1)
    t_solves = best_time(loop_solves, repeat=1)
    extra = {"reached": float(res.reached.mean()), "error_max": float(res.error.max())}
    return [
        record(
            f"ik solve_batch, {b} chains x {n} bones (one call)",
            t_batch,
            "s",
            reference="Python loop: ik.Chain(...).solve(...)",
            reference_value=t_loop,
            goal=0.1,
            **extra,
        ),
        record(
            f"ik solve_batch, {b} chains x {n} bones (one call)",
            t_batch,
            "s",
            reference="Python loop of solve on prebuilt chains",
            reference_value=t_solves,
            goal=0.1,
            **extra,
        ),
    ]


@kernel
def numba_fabrik_cones(p, target, lengths, ea0, half_a, half_b, tol, max_iterations):
    """Textbook FABRIK with elliptical swing cones, in numba on scalars: the compiled reference.

    Backward pass unconstrained; forward pass clamps each bone into its cone around the
    parent bone's direction, the cone's axes carried along the chain by minimal rotations
    (parallel transport, no twist); stops within ``tol``, after ``max_iterations`` or after
    20 iterations without progress. ``p`` (n+1, 3) is updated in place; returns the
    iterations.
    """
    n = lengths.shape[0]
    r0, r1, r2 = p[0, 0], p[0, 1], p[0, 2]
    best, since, it = np.inf, 0, 0
    while it < max_iterations:
        e0, e1, e2 = p[n, 0] - target[0], p[n, 1] - target[1], p[n, 2] - target[2]
        err = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        if err <= tol:
            break
        if err < best * (1.0 - 1e-9):
            best, since = err, 0
        else:
            since += 1
            if since >= 20:
                break
        p[n, 0], p[n, 1], p[n, 2] = target[0], target[1], target[2]
        for i in range(n - 1, -1, -1):
            d0, d1, d2 = p[i, 0] - p[i + 1, 0], p[i, 1] - p[i + 1, 1], p[i, 2] - p[i + 1, 2]
            k = lengths[i] / math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            p[i, 0], p[i, 1], p[i, 2] = p[i + 1, 0] + k * d0, p[i + 1, 1] + k * d1, p[i + 1, 2] + k * d2
        p[0, 0], p[0, 1], p[0, 2] = r0, r1, r2
        a0, a1, a2 = 0.0, 1.0, 0.0  # the parent bone's direction (the base's for bone 0)
        x0, x1, x2 = ea0[0], ea0[1], ea0[2]  # the cone's reference axis e_a, carried
        for i in range(n):
            v0, v1, v2 = p[i + 1, 0] - p[i, 0], p[i + 1, 1] - p[i, 1], p[i + 1, 2] - p[i, 2]
            m = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            v0, v1, v2 = v0 / m, v1 / m, v2 / m
            y0, y1, y2 = a1 * x2 - a2 * x1, a2 * x0 - a0 * x2, a0 * x1 - a1 * x0  # e_b = axis × e_a
            c = v0 * a0 + v1 * a1 + v2 * a2
            w0, w1, w2 = v0 - c * a0, v1 - c * a1, v2 - c * a2
            s = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
            if s > 1e-15:
                w0, w1, w2 = w0 / s, w1 / s, w2 / s
                theta = math.atan2(s, c)
                x, y = theta * (w0 * x0 + w1 * x1 + w2 * x2), theta * (w0 * y0 + w1 * y1 + w2 * y2)
                k = math.sqrt((x / half_a) ** 2 + (y / half_b) ** 2)
                if k > 1.0:
                    t = theta / k
                    ct, st = math.cos(t), math.sin(t)
                    v0, v1, v2 = ct * a0 + st * w0, ct * a1 + st * w1, ct * a2 + st * w2
            L = lengths[i]
            p[i + 1, 0], p[i + 1, 1], p[i + 1, 2] = p[i, 0] + L * v0, p[i, 1] + L * v1, p[i, 2] + L * v2
            # carry e_a onto the new bone: the minimal rotation axis → v (Rodrigues, u = axis × v)
            u0, u1, u2 = a1 * v2 - a2 * v1, a2 * v0 - a0 * v2, a0 * v1 - a1 * v0
            q = 1.0 / (1.0 + a0 * v0 + a1 * v1 + a2 * v2)
            c0, c1, c2 = u1 * x2 - u2 * x1, u2 * x0 - u0 * x2, u0 * x1 - u1 * x0
            x0, x1, x2 = (
                x0 + c0 + q * (u1 * c2 - u2 * c1),
                x1 + c1 + q * (u2 * c0 - u0 * c2),
                x2 + c2 + q * (u0 * c1 - u1 * c0),
            )
            a0, a1, a2 = v0, v1, v2
        it += 1
    return it


def _constrained(quick: bool) -> list[dict]:
    """ik.Chain.solve with elliptical cones against a numba FABRIK with the same cones."""
    from scipy.spatial.transform import Rotation

    import ik

    n = 10
    rest = np.arange(n + 1)[:, None] * [0.0, 1.0, 0.0]
    chain = ik.Chain(rest, constraints=[ik.BallSocket((0.9, 0.5))] * n)
    rng = np.random.default_rng(2)
    # end effectors of random poses inside the cones: each bone swings ≤ 0.4 rad off its parent
    targets = []
    for _ in range(5 if quick else 20):
        p, rot = np.zeros(3), np.eye(3)
        for _ in range(n):
            axis = rng.normal(size=3)
            axis -= axis @ (rot @ [0.0, 1.0, 0.0]) * (rot @ [0.0, 1.0, 0.0])
            axis /= np.linalg.norm(axis)
            rot = Rotation.from_rotvec(axis * rng.uniform(0, 0.4)).as_matrix() @ rot
            p = p + rot @ [0.0, 1.0, 0.0]
        targets.append(p)
    tol = 1e-6 * chain.length
    res = [chain.solve(t, tolerance=tol) for t in targets]
    ea0 = np.array([1.0, 0.0, 0.0])
    ref_iters = []
    for t in targets:
        q = rest.copy()
        ref_iters.append(numba_fabrik_cones(q, t, chain.lengths, ea0, 0.9, 0.5, tol, 100))

    def ours() -> None:
        for t in targets:
            chain.solve(t, tolerance=tol)

    def ref() -> None:
        for t in targets:
            numba_fabrik_cones(rest.copy(), t, chain.lengths, ea0, 0.9, 0.5, tol, 100)

    t_ours, t_ref = best_interleaved(ours, ref, 3 if quick else 10)
    return [
        record(
            f"ik solve, {n}-bone chain with elliptical cones, tol 1e-6 L (per solve)",
            t_ours / len(targets) * 1e3,
            "ms",
            reference="numba FABRIK with the same cones (benchmarks.bench_ik)",
            reference_value=t_ref / len(targets) * 1e3,
            goal=2.0,
            reached=float(np.mean([r.reached for r in res])),
            iterations_mean=float(np.mean([r.iterations for r in res])),
            reference_iterations_mean=float(np.mean(ref_iters)),
        )
    ]


def run(quick: bool) -> list[dict]:
    return _versus_ikpy(quick) + _batch(quick) + _constrained(quick)
