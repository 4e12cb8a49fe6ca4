"""A bake never jumps: 3,000 frames of a random target walk on a chain with joint cones."""

from __future__ import annotations

import numpy as np

from rigkit.rig import Rig, RigSpec, Track
from rigkit.rig.rig import is_explained, nearest_candidate
from rigkit.shapes import skinned_tentacle


def test_a_long_random_walk_moves_no_vertex_further_than_the_targets_step_explains():
    """Bound: per frame, every vertex moves at most 1.5 (4 s + tol + e/4).

    s is the target's step, tol the IK tolerance, e the previous frame's IK error (a chain
    held back catches up by a quarter of its miss per frame; see ``nearest_candidate``).
    Before the candidate choice, a warm solve that missed fell back to a cold solve from
    rest and the chain jumped (1.9× this bound on this walk; 0.46 chain lengths on the
    default tail while its target moved 0.07). A chain with joint cones on a cheap mesh, so
    3,000 frames cost seconds.
    """
    rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4, cone=35.0))
    b = rig.bindings[0]
    length, tol = b.chain.length, b.tolerance
    rest = rig.pose().chains[0]
    root, p = rest.points[0], np.array(rest.points[-1])
    rng = np.random.default_rng(18)
    walk = []
    for _ in range(3000):  # a walk with excursions just past full reach, reflected back
        walk.append(p.copy())
        p = p + rng.normal(scale=0.03 * length, size=3)
        d = np.linalg.norm(p - root)
        if d > 1.05 * length:
            p = root + (p - root) / d * (2.1 * length - d)
    settle = rest.points[-1] + [-0.3 * length, 0.4 * length, 0.0]  # then held still, in reach
    walk += [settle] * 120
    frames = rig.bake({"chain": Track(np.arange(len(walk)) / 30.0, np.array(walk))}, fps=30.0)
    assert len(frames.times) == len(walk)
    step = np.linalg.norm(np.diff(frames.targets[:, 0], axis=0), axis=1)
    error = frames.errors[:, 0]
    jump = np.linalg.norm(np.diff(frames.positions, axis=0), axis=2).max(axis=1)
    bound = 1.5 * (4.0 * step + tol + 0.25 * error[:-1])
    worst = int(np.argmax(jump / bound))
    assert np.all(jump <= bound), (worst, jump[worst] / length, step[worst] / length, error[worst : worst + 2])
    assert np.median(error[:3000]) <= 0.05 * length  # the chain follows the walk where its cones allow
    assert error[-1] <= tol  # a chain held back catches up once the target is reachable and still


def test_the_previous_frame_is_kept_when_every_candidate_jumps():
    from ik import Chain

    chain = Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]])
    up = chain.solve([1.0, 1.0, 0.0], initial=[[0, 0, 0], [0, 1, 0], [1, 1, 0]])
    target = np.array([1.0, 1.02, 0.0])
    down = chain.solve(target, initial=[[0, 0, 0], [1, 0, 0], [1, 1, 0]])  # reaches, elbow flipped
    assert down.reached and not is_explained(down, up, target, 1e-3)
    kept = nearest_candidate([down], up, target, 1e-3)
    assert kept.positions is up.positions and not kept.reached
    assert kept.error == np.linalg.norm(up.positions[-1] - target)
    near = chain.solve(target, initial=up)
    assert nearest_candidate([down, near], up, target, 1e-3) is near
