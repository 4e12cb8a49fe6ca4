"""The frame's and the morph export's compiled passes against plain numpy restatements.

- the skin blend (rigkit.rig.frame.blend) visits the rows the joint index lists for the
  changed joints: which rows it blends, and their values, against a numpy LBS over every row;
- the morph encoding packs each frame's moved rows (rigkit.gltf.encodings.MovedRows): rows,
  float32 deltas and the reported error against numpy's rounding of the full deltas;
- all_finite against numpy's per-value test, including sums that overflow.
"""

from __future__ import annotations

import numpy as np
import pytest

from rigkit.gltf.encodings import all_finite, encode_morph
from rigkit.model import Character
from rigkit.rig import frame


def _skin(rng: np.random.Generator, rows: int, joints: int, k: int = 4) -> tuple[np.ndarray, np.ndarray]:
    idx = rng.integers(0, joints, size=(rows, k))
    w = rng.random((rows, k))
    w[rng.random((rows, k)) < 0.4] = 0.0  # unused slots, as a k-influence layout has
    idx[w == 0.0] = 0  # what loaders put there: joint 0 with no weight
    return w, idx


@pytest.mark.parametrize("seed", range(5))
def test_blend_visits_exactly_the_rows_weighted_on_a_changed_joint(seed: int) -> None:
    rng = np.random.default_rng(seed)
    A, J = 500, 12
    w, idx = _skin(rng, A, J)
    w_sum = w.sum(axis=1, keepdims=True)
    rest, rest_n = rng.normal(size=(A, 3)), rng.normal(size=(A, 3))
    deltas = np.tile(np.eye(4), (J, 1, 1))
    deltas[:, :3, :] += 0.3 * rng.normal(size=(J, 3, 4))
    changed = rng.random(J) < 0.3
    needed = rng.random(A) < 0.2
    p, n = np.full((A, 3), np.nan), np.full((A, 3), np.nan)
    active = np.zeros(A, dtype=bool)
    starts, rows = frame.joint_rows(w, idx, J)
    frame.blend(w, idx, w_sum, rest, rest_n, deltas, changed, needed, p, n, active, starts, rows)

    expect_active = ((w > 0.0) & changed[idx]).any(axis=1)
    np.testing.assert_array_equal(active, expect_active)
    m = np.einsum("ak,akij->aij", w, deltas[idx][:, :, :3, :])  # Σ_k w_k D_k, (A, 3, 4)
    lbs_p = np.einsum("aij,aj->ai", m[:, :, :3], rest) + m[:, :, 3]
    lbs_n = np.einsum("aij,aj->ai", m[:, :, :3], rest_n)
    np.testing.assert_allclose(p[active], lbs_p[active], rtol=0, atol=1e-12)
    np.testing.assert_allclose(n[active], lbs_n[active], rtol=0, atol=1e-12)
    held = needed & ~active  # needed rows no changed joint moves: their share of the rest, exactly
    np.testing.assert_array_equal(p[held], w_sum[held] * rest[held])
    np.testing.assert_array_equal(n[held], w_sum[held] * rest_n[held])
    assert np.isnan(p[~needed & ~active]).all()  # the others are left unset


def test_joint_rows_lists_each_weighted_row_once_per_joint() -> None:
    rng = np.random.default_rng(7)
    w, idx = _skin(rng, 300, 9)
    idx[:20, 1] = idx[:20, 0]  # a row weighted twice on one joint
    w[:20, :2] = 0.5
    starts, rows = frame.joint_rows(w, idx, 9)
    assert starts[0] == 0 and starts[-1] == len(rows) and np.all(np.diff(starts) >= 0)
    for j in range(9):
        mine = rows[starts[j] : starts[j + 1]]
        np.testing.assert_array_equal(mine, np.flatnonzero(((idx == j) & (w > 0.0)).any(axis=1)))


def _frames(rng: np.random.Generator, F: int, V: int) -> tuple[Character, np.ndarray, np.ndarray]:
    v = rng.normal(size=(V, 3))
    faces = np.array([[i, i + 1, i + 2] for i in range(V - 2)])
    c = Character(vertices=v, faces=faces)
    rest_n = np.asarray(c.normals, dtype=np.float64)
    pos = np.repeat(v[None], F, axis=0)
    nrm = np.repeat(rest_n[None], F, axis=0)
    for k in range(1, F):  # frame 0 at rest; each other frame moves a random set of vertices
        moving = rng.random(V) < 0.3
        pos[k, moving] += 0.1 * rng.normal(size=(int(moving.sum()), 3))
        turned = rng.random(V) < 0.1  # a normal that turns where its vertex stays
        nrm[k, turned] += 0.05 * rng.normal(size=(int(turned.sum()), 3))
    return c, pos, nrm


@pytest.mark.parametrize("seed", range(3))
def test_morph_encoding_packs_the_rows_numpy_finds_with_their_float32_deltas(seed: int) -> None:
    rng = np.random.default_rng(seed)
    F, V = 6, 200
    c, pos, nrm = _frames(rng, F, V)
    e = encode_morph(c, pos, nrm)
    m = e.moved
    assert m is not None and e.targets is None
    dp = (pos - c.vertices).astype(np.float32)
    dn = (nrm - np.asarray(c.normals)).astype(np.float32)
    assert m.starts[0] == 0 and m.starts[1] == 0  # the rest frame moves nothing
    for k in range(F):
        rows = np.flatnonzero(np.any(dp[k] != 0, axis=1) | np.any(dn[k] != 0, axis=1))
        np.testing.assert_array_equal(m.rows[m.starts[k] : m.starts[k + 1]], rows)
        p, n = m.values(k)
        np.testing.assert_array_equal(p, dp[k, rows])
        np.testing.assert_array_equal(n, dn[k, rows])
        full_p, full_n = m.dense(k, V)
        np.testing.assert_array_equal(full_p, dp[k])
        np.testing.assert_array_equal(full_n, dn[k])
    # the error: what a viewer shows (float32 rest + float32 delta) against the exact frames
    shown = c.vertices.astype(np.float32).astype(np.float64) + dp.astype(np.float64)
    assert e.max_error == pytest.approx(float(np.linalg.norm(shown - pos, axis=2).max()), rel=1e-12, abs=1e-300)


def test_all_finite_agrees_with_numpy_per_value() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        a = rng.normal(size=(40, 3)) * 10.0 ** rng.integers(0, 300)
        if rng.random() < 0.5:
            a.flat[rng.integers(a.size)] = rng.choice([np.nan, np.inf, -np.inf])
        if rng.random() < 0.3:  # values whose sum overflows but which are all finite
            a[:5] = 1.7e308
        assert all_finite(a) == bool(np.isfinite(a).all())
