"""rigkit.geometry.laplacian: agreement with libigl, operator properties, dirty meshes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from rigkit.errors import MeshError
from rigkit.geometry.laplacian import (
    KINDS,
    edge_weights,
    laplacian,
    lower_edge_weights,
    symmetric_from_lower,
    weighted_degrees,
    weighting_kind,
)
from support.mesh_cases import grid, icosphere, obtuse_fraction, wavy_grid
from support.tooling import require_module

MESHES = {
    "icosphere": lambda: icosphere(2),
    "open_grid": lambda: grid(7, 5),
    "obtuse_grid": lambda: wavy_grid(9, 7),
}


def _mean_value_oracle(v, f):
    """Floater weights from explicit angles, symmetrized: (w_ij + w_ji) / 2."""
    n = len(v)
    w = np.zeros((n, n))
    for tri in f:
        for c in range(3):
            i, j, k = tri[c], tri[(c + 1) % 3], tri[(c + 2) % 3]
            a, b = v[j] - v[i], v[k] - v[i]
            angle = np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))
            t = np.tan(angle / 2)
            w[i, j] += t / np.linalg.norm(a)
            w[i, k] += t / np.linalg.norm(b)
    return (w + w.T) / 2


@pytest.mark.parametrize("name", sorted(MESHES))
def test_cotangent_equals_igl_cotmatrix(name):
    igl = require_module("igl")
    v, f = MESHES[name]()
    ref = igl.cotmatrix(v, f)
    lap = laplacian(v, f, "cotangent")
    assert abs(lap - ref).max() <= 1e-12


def test_obtuse_mesh_really_has_negative_cotangent_weights():
    v, f = wavy_grid(9, 7)
    assert obtuse_fraction(v, f) > 0.5
    assert edge_weights(v, f, "cotangent").data.min() < 0
    assert edge_weights(v, f, "mean_value").data.min() > 0


@pytest.mark.parametrize("name", sorted(MESHES))
def test_mean_value_matches_explicit_angle_formula(name):
    v, f = MESHES[name]()
    w = edge_weights(v, f, "mean_value").toarray()
    np.testing.assert_allclose(w, _mean_value_oracle(v, f), rtol=1e-10, atol=1e-12)


def test_uniform_is_the_edge_graph():
    m = trimesh.creation.icosphere(subdivisions=2)
    w = edge_weights(m, kind="uniform").toarray()
    ref = np.zeros_like(w)
    e = m.edges_unique
    ref[e[:, 0], e[:, 1]] = ref[e[:, 1], e[:, 0]] = 1
    np.testing.assert_array_equal(w, ref)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", sorted(MESHES))
def test_operator_properties(kind, name):
    v, f = MESHES[name]()
    lap = laplacian(v, f, kind)
    assert lap.format == "csr" and lap.shape == (len(v), len(v))
    assert abs(lap - lap.T).max() == 0.0  # exactly symmetric
    dense = lap.toarray()
    assert np.abs(dense.sum(axis=1)).max() <= 1e-12 * np.abs(dense).max()
    assert np.linalg.eigvalsh(dense).max() <= 1e-10 * np.abs(dense).max()  # NSD
    # constants are in the kernel; linear functions too for cotangent on a flat mesh
    assert np.abs(lap @ np.ones(len(v))).max() <= 1e-12 * np.abs(dense).max()


def test_cotangent_reproduces_linear_functions_on_flat_interior():
    v, f = grid(8, 6, shear=1.5)
    lap = laplacian(v, f, "cotangent")
    x = v @ [0.3, -1.2, 0.0]
    boundary = np.unique(
        trimesh.Trimesh(v, f, process=False).edges[
            trimesh.grouping.group_rows(trimesh.Trimesh(v, f, process=False).edges_sorted, require_count=1)
        ]
    )
    interior = np.setdiff1d(np.arange(len(v)), boundary)
    assert np.abs((lap @ x)[interior]).max() <= 1e-12


def test_scaling_behaviour():
    v, f = icosphere(2)
    for kind, power in [("cotangent", 0), ("mean_value", -1), ("uniform", 0)]:
        a = laplacian(v, f, kind)
        b = laplacian(3.0 * v + 1.0, f, kind)
        assert abs(b - a * 3.0**power).max() <= 1e-12 * abs(a).max()


def test_degenerate_triangles_contribute_nothing_and_stay_finite():
    v, f = grid(5, 4)
    s = len(v)
    mid = (v[0] + v[1]) / 2
    v2 = np.concatenate([v, [mid, v[2], v[2]]])
    f2 = np.concatenate(
        [
            f,
            [
                [0, s, 1],  # collinear (a point on an edge)
                [3, 3, 4],  # repeated index
                [s + 1, s + 2, 2],  # three coincident points
                [0, 1, 2],
            ],
        ]
    )  # collinear existing vertices
    clean = {k: laplacian(v, f, k) for k in KINDS}
    for kind in KINDS:
        lap = laplacian(v2, f2, kind)
        assert np.isfinite(lap.data).all()
        assert abs(lap[:s, :s] - clean[kind]).max() == 0.0
        assert lap[s:].nnz == 0 or abs(lap[s:]).max() == 0.0


def test_non_manifold_edge_sums_all_triangles():
    igl = require_module("igl")
    v = np.array([[0, 0, 0], [1, 0, 0], [0.4, 1, 0], [0.5, -1, 0.2], [0.6, 0.1, 1]], float)
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])  # edge (0, 1) has three triangles
    lap = laplacian(v, f, "cotangent")
    assert abs(lap - igl.cotmatrix(v, f)).max() <= 1e-12
    w = edge_weights(v, f, "mean_value").toarray()
    np.testing.assert_allclose(w, _mean_value_oracle(v, f), rtol=1e-12)
    per_tri = sum(edge_weights(v, f[[k]], "cotangent")[0, 1] for k in range(3))
    assert np.isclose(lap[0, 1], per_tri, rtol=1e-14)
    # a duplicated face counts twice, as in libigl
    g, gf = grid(4, 4)
    gf2 = np.concatenate([gf, gf[:3]])
    assert abs(laplacian(g, gf2, "cotangent") - igl.cotmatrix(g, gf2)).max() <= 1e-12


def test_input_forms_and_errors():
    m = trimesh.creation.icosphere(subdivisions=1)
    a = laplacian(m.vertices, m.faces, "cotangent")
    assert abs(a - laplacian(m, "cotangent")).max() == 0
    assert abs(a - laplacian(m, kind="cotangent")).max() == 0
    with pytest.raises(MeshError, match="unknown weighting 'cot'"):
        laplacian(m, kind="cot")
    with pytest.raises(MeshError):
        laplacian(m.vertices, m.faces + 1000)
    empty = laplacian(np.zeros((3, 3)), np.zeros((0, 3), int))
    assert empty.shape == (3, 3) and empty.nnz == 0


def test_cotan_is_libigls_name_for_cotangent():
    igl = require_module("igl")
    v, f = wavy_grid(9, 7)
    lap = laplacian(v, f, "cotan")
    assert abs(lap - laplacian(v, f, "cotangent")).max() == 0
    assert abs(edge_weights(v, f, kind="cotan") - edge_weights(v, f, "cotangent")).max() == 0
    assert abs(lap - igl.cotmatrix(v, f)).max() <= 1e-12
    lower = lower_edge_weights(v, f, "cotan")
    assert abs(symmetric_from_lower(lower, -weighted_degrees(lower)) - lap).max() == 0
    assert weighting_kind("cotan") == "cotangent"
    with pytest.raises(MeshError, match="'cotan'"):  # the error lists the alias too
        weighting_kind("cot")


def test_mean_value_stays_finite_and_accurate_at_a_nearly_straight_corner():
    # a kept sliver (area ratio far above DEGENERATE_RTOL) whose apex angle is within ~1e-9
    # of 180°: tan(α/2) = |a×b| / (|a||b| + a·b) divides by a cancelled ~0 there
    for h in [1e-6, 1e-9, 1e-11]:
        v = np.array([[0, 0, 0], [1, 0, 0], [0.5, h, 0], [0.5, -1, 0]], float)
        f = np.array([[0, 1, 2], [1, 0, 3]])
        w = edge_weights(v, f, "mean_value").toarray()
        assert np.isfinite(w).all() and (w[w != 0] > 0).all()
        # oracle from atan2 angles (accurate near 180°, unlike arccos of the cosine)
        ref = np.zeros((4, 4))
        for tri in f:
            for c in range(3):
                i, j, k = tri[c], tri[(c + 1) % 3], tri[(c + 2) % 3]
                a, b = v[j] - v[i], v[k] - v[i]
                t = np.tan(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b) / 2)
                ref[i, j] += t / np.linalg.norm(a)
                ref[i, k] += t / np.linalg.norm(b)
        # the oracle's own error near the pole of tan is ~1e-16 / (π − α)
        np.testing.assert_allclose(w, (ref + ref.T) / 2, rtol=max(1e-10, 1e-15 / h))


@pytest.mark.parametrize("kind", KINDS)
def test_assembly_equals_a_plain_coo_reference(kind):
    """The placed CSR assembly against a straightforward COO sum of the same face terms."""
    import scipy.sparse as sp

    from rigkit.geometry.laplacian import _face_edge_terms
    from rigkit.geometry.mesh import as_mesh

    v, f = wavy_grid(9, 7)
    f = np.concatenate([f, f[:2], [[3, 3, 4]]])  # duplicated and degenerate faces
    v, f = as_mesh(v, f)
    rows, cols, val = (a.reshape(-1) for a in _face_edge_terms(v, f, kind))
    n = len(v)
    if kind == "uniform":
        val = np.ones_like(val)
    w = sp.coo_matrix(
        (np.concatenate([val, val]), (np.concatenate([rows, cols]), np.concatenate([cols, rows]))), shape=(n, n)
    ).toarray()
    if kind == "uniform":
        w = (w != 0).astype(float)
    lap = laplacian(v, f, kind)
    assert lap.has_canonical_format and lap.format == "csr"
    np.testing.assert_array_equal(np.diff(lap.indptr), np.count_nonzero(lap.toarray(), axis=1))
    np.testing.assert_allclose(edge_weights(v, f, kind).toarray(), w, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(lap.toarray(), w - np.diag(w.sum(axis=1)), rtol=1e-13, atol=1e-14)
