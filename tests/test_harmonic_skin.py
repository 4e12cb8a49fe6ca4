"""skins.harmonic_skin: harmonic coordinates of motor handles (paper §IV)."""

import numpy as np
import pytest

from rigkit import InputError, MeshError, Motor, shapes
from skins.harmonic_skin import HarmonicSkin, handles_from_greville, harmonic_skin_weights


def make_tube(rings=61, sections=24, radius=0.3, height=3.0):
    """An open cylinder along z, 0 <= z <= height, in ``rings`` rings of ``sections`` vertices."""
    return shapes.tube(rings, sections, radius, height)


@pytest.fixture(scope="module")
def tube():
    return make_tube()


def _handles(v, levels=(0.0, 1.5, 3.0), tol=0.05):
    return [np.flatnonzero(np.abs(v[:, 2] - z) < tol) for z in levels]


def test_weights_partition_nonnegative_one_hot(tube):
    v, f = tube
    H = _handles(v)
    w = harmonic_skin_weights(v, f, H)
    assert w.shape == (len(v), 3)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-10)
    assert w.min() >= -1e-12 and w.max() <= 1 + 1e-12
    for j, h in enumerate(H):
        np.testing.assert_array_equal(w[h], np.eye(3)[j][None].repeat(len(h), 0))
    # the middle handle dominates around the middle
    mid = np.abs(v[:, 2] - 1.5) < 0.3
    assert np.all(np.argmax(w[mid], axis=1) == 1)


@pytest.mark.parametrize("k", [None, 2])
def test_rest_global_and_handle_rigidity(tube, k):
    v, f = tube
    H = _handles(v)
    rng = np.random.default_rng(0)
    rest = Motor.from_rotvec(rng.normal(size=(3, 3)), rng.normal(size=(3, 3)))
    skin = HarmonicSkin(v, f, H, rest, k=k)
    np.testing.assert_allclose(skin.pose(rest), v, atol=1e-13)
    G = Motor.from_rotvec([0.5, -0.3, 1.2], [2.0, 0.0, -1.0])
    np.testing.assert_allclose(skin.pose(G * rest), G.apply(v), atol=1e-12)
    D = Motor.from_rotvec(rng.normal(scale=0.7, size=(3, 3)), rng.normal(scale=0.5, size=(3, 3)))
    posed = skin.pose(D * rest)
    for j, h in enumerate(H):  # each handle moves rigidly with its (relative) motor
        np.testing.assert_allclose(posed[h], D[j].apply(v[h]), atol=1e-12)
    n = skin.pose_normals(D * rest, posed)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)


def test_truncation_error_reported(tube):
    v, f = tube
    H = _handles(v, levels=(0.0, 0.75, 1.5, 2.25, 3.0))
    rng = np.random.default_rng(1)
    D = Motor.from_rotvec(rng.normal(scale=0.5, size=(5, 3)), rng.normal(scale=0.3, size=(5, 3)))
    full = HarmonicSkin(v, f, H)
    errs = [HarmonicSkin(v, f, H, k=k).truncation_error(D).max for k in (1, 2, 4)]
    # ring handles cut the tube: between two rings only their two weights are non-zero, so
    # k = 2 is exact while k = 1 snaps each vertex to one handle
    assert errs[0] > 0.01
    assert errs[1] < 1e-9 and errs[2] < 1e-9
    skin1 = HarmonicSkin(v, f, H, k=1)
    assert skin1.dropped_weight.max() == pytest.approx(0.5, abs=0.02)
    np.testing.assert_allclose(HarmonicSkin(v, f, H, k=2).pose(D), full.pose(D), atol=1e-9)


def test_handles_from_greville():
    lam = np.linspace(0, 1, 1001)
    xi = np.array([0.0, 1 / 6, 0.5, 5 / 6, 1.0])  # Greville abscissae of a cubic clamped B-spline
    H = handles_from_greville(lam, xi)
    assert len(H) == 5
    for h, x, g in zip(H, xi, [1 / 6, 1 / 6, 1 / 3, 1 / 6, 1 / 6], strict=True):
        assert np.abs(lam[h] - x).max() <= 0.25 * g + 1e-12
        assert h.size >= 2
    assert len(np.unique(np.concatenate(H))) == sum(len(h) for h in H)  # disjoint
    # a band with no vertex in it falls back to the nearest vertex
    coarse = np.array([0.0, 0.3, 0.62, 1.0])
    Hc = handles_from_greville(coarse, np.array([0.0, 0.5, 1.0]), band=0.1)
    assert [list(h) for h in Hc] == [[0], [2], [3]]
    with pytest.raises(MeshError, match="2 vertices cannot hold 4 key handles"):
        handles_from_greville(np.array([0.0, 1.0]), np.array([0.0, 0.4, 0.6, 1.0]))
    with pytest.raises(InputError, match="increasing"):
        handles_from_greville(lam, np.array([0.0, 0.5, 0.5]))
    with pytest.raises(InputError, match="band"):
        handles_from_greville(lam, xi, band=0.5)


def test_greville_handles_drive_harmonic_skin(tube):
    """The rig's `harmonic` mode: key motors on bands around the Greville abscissae of λ."""
    v, f = tube
    lam = v[:, 2] / 3.0  # stand-in for the chain parameter of the spline path
    xi = np.array([0.0, 1 / 6, 0.5, 5 / 6, 1.0])
    H = handles_from_greville(lam, xi)
    rest = Motor.from_translation(np.outer(xi * 3.0, [0.0, 0.0, 1.0]))  # key frames on the axis
    skin = HarmonicSkin.from_greville(v, f, lam, xi, rest)
    assert [list(h) for h in skin.handles] == [list(h) for h in H]
    bend = Motor.from_rotvec(np.outer(xi, [0.9, 0.0, 0.0]))
    posed = skin.pose(bend * rest)
    for j, h in enumerate(H):
        np.testing.assert_allclose(posed[h], bend[j].apply(v[h]), atol=1e-12)
    # relative logs may be passed directly (the fit's branch is kept)
    np.testing.assert_allclose(skin.pose(logs=bend.log()), posed, atol=1e-12)


def test_bad_handles(tube):
    v, f = tube
    H = _handles(v)
    with pytest.raises(InputError, match="share vertex"):
        HarmonicSkin(v, f, [H[0], np.r_[H[1], H[0][:1]]])
    with pytest.raises(InputError, match="empty"):
        HarmonicSkin(v, f, [H[0], []])
    with pytest.raises(InputError, match="out of range"):
        HarmonicSkin(v, f, [H[0], [len(v)]])
    mask = np.zeros(len(v), dtype=bool)
    mask[H[1]] = True
    w = harmonic_skin_weights(v, f, [H[0], mask, H[2]])
    np.testing.assert_array_equal(w[H[1], 1], 1.0)


def _check_greville_handles(lam, xi, H, band=0.25):
    """Disjoint, non-empty, in-band vertices kept, and in-band vertices on their nearest key."""
    assert len(H) == len(xi) and all(h.size for h in H)
    owner = np.full(len(lam), -1)
    for j, h in enumerate(H):
        assert (owner[h] < 0).all()  # each vertex in at most one handle
        owner[h] = j
    gaps = np.diff(xi)
    g = np.minimum(np.r_[np.inf, gaps], np.r_[gaps, np.inf])
    d = np.abs(lam[:, None] - xi[None, :])
    in_band = d <= band * g
    rows, keys = np.nonzero(in_band)
    np.testing.assert_array_equal(owner[rows], keys)
    np.testing.assert_array_equal(np.argmin(d[rows], axis=1), keys)


def _check_skin(v, f, H, rng):
    skin = HarmonicSkin(v, f, H)
    w = np.asarray(skin.weights)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)
    assert w.min() >= -1e-12 and w.max() <= 1 + 1e-12
    np.testing.assert_array_equal(skin.pose(Motor.identity(len(H))), v)  # exact at rest
    D = Motor.from_rotvec(rng.normal(scale=0.4, size=(len(H), 3)), rng.normal(scale=0.2, size=(len(H), 3)))
    posed = skin.pose(D)
    for j, h in enumerate(H):
        np.testing.assert_allclose(posed[h], D[j].apply(v[h]), atol=1e-12)


@pytest.mark.parametrize("n_keys", [3, 4, 5])
def test_greville_handles_on_a_coarse_mesh(n_keys):
    from skins.bases import bspline

    v, f = make_tube(rings=4, sections=6)  # 24 vertices, rings at λ = 0, 1/3, 2/3, 1
    lam = v[:, 2] / 3.0
    xi = bspline(n_keys, min(3, n_keys - 1)).nodes
    H = handles_from_greville(lam, xi)
    _check_greville_handles(lam, xi, H)
    _check_skin(v, f, H, np.random.default_rng(n_keys))
    # as many keys as vertices still works: one vertex each
    few = np.array([0.0, 0.1, 0.2, 0.9, 1.0])
    H5 = handles_from_greville(few, np.linspace(0, 1, 5))
    assert sorted(int(h[0]) for h in H5) == list(range(5)) and all(h.size == 1 for h in H5)


@pytest.mark.parametrize("n_keys", [3, 4, 5, 12])
def test_greville_handles_on_cesium_mans_leg(n_keys):
    from rigkit.geometry.harmonic import harmonic_field
    from skins.bases import bspline
    from support.models import load_model

    c = load_model("CesiumMan.glb")
    v, f = c.vertices, c.faces
    shin_and_foot = [c.skeleton.names.index(n) for n in ("joint9", "joint10")]
    leg = np.where(np.isin(c.joints, shin_and_foot), c.weights, 0.0).sum(axis=1) >= 0.5
    y = v[:, 1]  # up
    sole = leg & (y <= np.quantile(y[leg], 0.03))
    lam = harmonic_field(v, f, np.flatnonzero(~leg), np.flatnonzero(sole))
    xi = bspline(n_keys, min(3, n_keys - 1)).nodes
    H = handles_from_greville(lam, xi)
    _check_greville_handles(lam, xi, H)
    _check_skin(v, f, H, np.random.default_rng(n_keys))


def test_handles_when_every_vertex_is_already_in_a_band():
    """Keys whose bands are empty while no vertex is free take one from a band of two or more."""
    lam = np.array([0.0, 0.0, 0.5, 0.5, 1.0, 1.0])
    handles = handles_from_greville(lam, np.array([0.0, 0.25, 0.5, 0.75, 1.0]), band=0.4)
    assert all(h.size > 0 for h in handles)
    flat = np.concatenate(handles)
    assert len(flat) == len(set(flat.tolist()))  # disjoint
