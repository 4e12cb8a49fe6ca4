"""Against ikpy (an independent IK solver) on the equivalent chain: for random reachable
targets our end-effector error is at least as small as ikpy's."""

from __future__ import annotations

import numpy as np

import ik
from support.tooling import require_module


def test_error_at_most_ikpys_on_random_reachable_targets():
    require_module("ikpy")
    from benchmarks.bench_ik import ikpy_chain, reachable_targets

    rng = np.random.default_rng(42)
    lengths = rng.uniform(0.5, 1.5, size=4)
    rest = np.concatenate([[0.0], np.cumsum(lengths)])[:, None] * [1.0, 0.0, 0.0]
    chain = ik.Chain(rest)
    kchain = ikpy_chain(lengths)
    # the equivalent chain really is equivalent: same rest end effector
    np.testing.assert_allclose(kchain.forward_kinematics([0.0] * len(kchain.links))[:3, 3], rest[-1], atol=1e-12)
    for t in reachable_targets(rng, lengths, 8):
        q = kchain.inverse_kinematics(t)
        ikpy_err = np.linalg.norm(kchain.forward_kinematics(q)[:3, 3] - t)
        ours = chain.solve(t, tolerance=1e-12 * chain.length, max_iterations=2000)
        assert ours.error <= ikpy_err + 1e-12 * chain.length, (ours.error, ikpy_err)
        np.testing.assert_allclose(np.linalg.norm(np.diff(ours.positions, axis=0), axis=1), lengths, rtol=1e-12)
