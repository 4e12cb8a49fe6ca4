"""rigkit.geometry.harmonic: agreement with libigl, harmonicity, the maximum principle, re-solves,
solver backends and every dirty-mesh case the issue names."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import rigkit
import rigkit.geometry.harmonic as harmonic_mod
import rigkit.geometry.linsolve as linsolve
from rigkit.errors import InputError, MeshError, SolverError
from rigkit.geometry.harmonic import HarmonicSolver, harmonic_field, harmonic_weights
from rigkit.geometry.laplacian import laplacian
from rigkit.geometry.linsolve import SPDSolver, available_backends
from support.mesh_cases import grid, icosphere, igl_bc, obtuse_fraction, poles, split_seam, wavy_grid
from support.tooling import require_module


def _sphere_handles(v):
    return [*poles(v), np.flatnonzero(v[:, 0] > 0.85)]


def _grid_handles(v):
    x = v[:, 0]
    return [np.flatnonzero(x <= x.min() + 1e-9), np.flatnonzero(x >= x.max() - 1e-9), np.array([len(v) // 2 + 3])]


CASES = {
    "icosphere": lambda: (*icosphere(3), _sphere_handles),
    "obtuse_wavy_grid": lambda: (*wavy_grid(16, 12), _grid_handles),
    "open_grid": lambda: (*grid(10, 8), _grid_handles),
}


# --- agreement with libigl ------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(CASES))
def test_cotangent_equals_igl_harmonic(name):
    igl = require_module("igl")
    v, f, handles_of = CASES[name]()
    handles = handles_of(v)
    if name == "obtuse_wavy_grid":
        assert obtuse_fraction(v, f) > 0.5
    b, bc = igl_bc(handles)
    ref = igl.harmonic(v, f, b, bc, 1)
    for backend in available_backends():
        w = harmonic_weights(v, f, handles, weighting="cotangent", backend=backend)
        assert np.abs(w - ref).max() <= 1e-9, backend


def test_cotangent_general_boundary_values_equal_igl():
    igl = require_module("igl")
    v, f = icosphere(3)
    b = np.flatnonzero(np.abs(v[:, 2]) > 0.7)
    rng = np.random.default_rng(3)
    bc = rng.normal(size=(len(b), 3))
    solver = HarmonicSolver(v, f, [b], weighting="cotangent")
    order = np.argsort(b)  # constrained_vertices are sorted
    x = solver.solve_vertex_values(bc[order])
    assert np.array_equal(solver.constrained_vertices, b[order])
    assert np.abs(x - igl.harmonic(v, f, b, bc, 1)).max() <= 1e-9


# --- properties of mean-value fields --------------------------------------------------


@pytest.mark.parametrize("name", sorted(CASES))
def test_mean_value_harmonic_partition_of_unity_maximum_principle(name):
    v, f, handles_of = CASES[name]()
    handles = handles_of(v)
    w = harmonic_weights(v, f, handles)
    assert w.shape == (len(v), len(handles))
    lap = laplacian(v, f, "mean_value")
    constrained = np.zeros(len(v), bool)
    constrained[np.concatenate(handles)] = True
    assert np.abs((lap @ w)[~constrained]).max() <= 1e-10
    assert np.abs(w.sum(axis=1) - 1).max() <= 1e-12
    for k, h in enumerate(handles):
        np.testing.assert_array_equal(w[h], np.eye(len(handles))[k][None].repeat(len(h), 0))
    # maximum principle: all values in [0, 1] (to rounding of the solve)
    assert w.min() >= -1e-14 and w.max() <= 1 + 1e-14


def test_mean_value_differs_from_cotangent_on_obtuse_meshes_and_stays_in_range():
    v, f = wavy_grid(16, 12)
    handles = _grid_handles(v)
    wm = harmonic_weights(v, f, handles, weighting="mean_value")
    wc = harmonic_weights(v, f, handles, weighting="cotangent")
    wu = harmonic_weights(v, f, handles, weighting="uniform")
    assert np.abs(wm - wc).max() > 1e-3 and np.abs(wm - wu).max() > 1e-3
    assert wm.min() >= -1e-14 and wu.min() >= -1e-14


def test_harmonic_field_is_the_two_handle_case():
    v, f = icosphere(3)
    zero, one = poles(v)
    lam = harmonic_field(v, f, zero, one)
    assert lam.shape == (len(v),)
    assert (lam[zero] == 0).all() and (lam[one] == 1).all()
    np.testing.assert_allclose(lam, harmonic_weights(v, f, [zero, one])[:, 1], atol=1e-14)
    # the icosphere is symmetric under v -> -v, which swaps the caps: λ(-v) = 1 - λ(v)
    from scipy.spatial import cKDTree

    dist, opposite = cKDTree(v).query(-v)
    assert dist.max() < 1e-12
    np.testing.assert_allclose(lam[opposite], 1 - lam, atol=1e-12)
    # λ falls from the zero cap (top) to the one cap (bottom)
    assert np.corrcoef(v[:, 2], lam)[0, 1] < -0.95


def test_single_handle_gives_ones():
    v, f = icosphere(2)
    np.testing.assert_allclose(harmonic_weights(v, f, [[0, 5]]), 1.0, atol=1e-13)


# --- factor once, solve many ----------------------------------------------------------


def test_resolve_reuses_the_factorization(monkeypatch):
    v, f = icosphere(3)
    handles = _sphere_handles(v)
    made = []

    class Counting(SPDSolver):
        def __init__(self, *a, **k):
            made.append(1)
            super().__init__(*a, **k)

    monkeypatch.setattr(harmonic_mod, "SPDSolver", Counting)
    solver = HarmonicSolver(v, f, handles)
    w = solver.solve(np.eye(3))
    rng = np.random.default_rng(0)
    for _ in range(3):
        values = rng.normal(size=(3, 2))
        np.testing.assert_allclose(solver.solve(values), w @ values, atol=1e-12)  # linearity
        np.testing.assert_allclose(solver.solve(values[:, 0]), w @ values[:, 0], atol=1e-12)
    assert len(made) == 1
    with pytest.raises(MeshError, match=r"shape \(3,\) or \(3, k\)"):
        solver.solve(np.ones(2))
    with pytest.raises(MeshError, match="finite"):
        solver.solve([0, np.nan, 1])


def test_backends_agree_and_can_be_forced(monkeypatch):
    monkeypatch.delenv("RIGKIT_SPD_BACKEND", raising=False)
    v, f = icosphere(3)
    handles = _sphere_handles(v)
    sp_solver = HarmonicSolver(v, f, handles, backend="scipy")
    assert sp_solver.backend == "scipy"
    ref = sp_solver.solve(np.eye(3))
    if "cholespy" in available_backends():
        ch = HarmonicSolver(v, f, handles, backend="cholespy")
        assert ch.backend == "cholespy"
        np.testing.assert_allclose(ch.solve(np.eye(3)), ref, atol=1e-12)
        assert HarmonicSolver(v, f, handles).backend == "cholespy"  # auto prefers it
    monkeypatch.setenv("RIGKIT_SPD_BACKEND", "scipy")
    assert HarmonicSolver(v, f, handles).backend == "scipy"
    own = HarmonicSolver(v, f, handles, backend="rigkit")
    assert own.backend == "rigkit"
    np.testing.assert_allclose(own.solve(np.eye(3)), ref, atol=1e-12)
    # without cholespy, auto falls back to rigkit's own Cholesky and an explicit request
    # says what is missing
    monkeypatch.delenv("RIGKIT_SPD_BACKEND")
    monkeypatch.setattr(linsolve, "_cholespy", lambda: None)
    fallback = HarmonicSolver(v, f, handles)
    assert fallback.backend == "rigkit"
    np.testing.assert_allclose(fallback.solve(np.eye(3)), ref, atol=1e-12)
    with pytest.raises(InputError, match="cholespy is not installed"):
        SPDSolver(laplacian(v, f), backend="cholespy")


@pytest.mark.parametrize("backend", available_backends())
def test_spd_solver_contract(backend):
    v, f = icosphere(2)
    a = -laplacian(v, f, "cotangent")[1:, 1:]
    s = SPDSolver(a, backend=backend)
    rng = np.random.default_rng(1)
    b = rng.normal(size=(a.shape[0], 3))
    x = s.solve(b)
    assert x.shape == b.shape
    assert np.abs(a @ x - b).max() <= 1e-10
    assert np.abs(a @ s.solve(b[:, 1]) - b[:, 1]).max() <= 1e-10
    with pytest.raises(InputError):
        s.solve(np.ones(3))
    with pytest.raises(InputError, match="square"):
        SPDSolver(a[:, 1:], backend=backend)
    with pytest.raises(InputError, match="backend"):
        SPDSolver(a, backend="magic")
    # an exactly singular matrix is an error, not NaN (a zero pivot on the diagonal)
    singular = sp.diags(np.r_[np.ones(5), 0.0]).tocsr()
    with pytest.raises(SolverError, match="factorization failed"):
        SPDSolver(singular, backend=backend)
    if backend == "cholespy":  # Cholesky also rejects an indefinite matrix
        with pytest.raises(SolverError, match="positive definite"):
            SPDSolver(-a, backend=backend)
    assert SPDSolver(sp.csr_matrix((0, 0)), backend=backend).solve(np.zeros((0, 2))).shape == (0, 2)


@pytest.mark.parametrize("backend", available_backends())
def test_ordered_solve_is_the_solve_in_the_factor_numbering(backend):
    v, f = icosphere(2)
    a = -laplacian(v, f, "cotangent")[1:, 1:]
    s = SPDSolver(a, backend=backend)
    order = s.order
    np.testing.assert_array_equal(np.sort(order), np.arange(a.shape[0]))
    b = np.random.default_rng(3).normal(size=(a.shape[0], 2))
    x = np.empty_like(b)
    assert s.solve_ordered(np.ascontiguousarray(b[order]), x) is x
    y = np.empty_like(x)
    y[order] = x
    np.testing.assert_array_equal(y, s.solve(b))  # the same arithmetic, only the permutations moved
    with pytest.raises(InputError, match="ordered right-hand side"):
        s.solve_ordered(b, np.empty((a.shape[0], 3)))


# --- re-solves: reused buffers, one finiteness check -------------------------------------


def _dirichlet_reference(solver: HarmonicSolver, xc: np.ndarray) -> np.ndarray:
    """SciPy's spsolve of (−L_ff) x_f = L_fc x_c on slices of the full Laplacian (welded mesh)."""
    from scipy.sparse.linalg import spsolve

    lap = solver.laplacian.tocsr()
    c = solver.constrained_vertices
    free = np.setdiff1d(np.arange(lap.shape[0]), np.concatenate([c, solver._lost]))
    out = np.full((lap.shape[0], *xc.shape[1:]), np.nan)
    out[c] = xc
    rhs = lap[free][:, c] @ xc
    out[free] = spsolve((-lap[free][:, free]).tocsc(), rhs).reshape(len(free), *xc.shape[1:])
    return out


@pytest.mark.parametrize("backend", available_backends())
def test_resolves_agree_with_spsolve_for_any_column_count(backend):
    """Column counts that change between calls (new buffers) and back, on a dirty welded mesh."""
    v, f = icosphere(3)
    v2, f2, copy_of = split_seam(v, f)
    v3 = np.concatenate([v2, [[4.0, 0, 0]]])  # a stray vertex, filled with NaN on request
    handles = [np.flatnonzero(np.isin(copy_of, h)) for h in poles(v)]
    solver = HarmonicSolver(v3, f2, handles, weighting="cotangent", unconstrained=np.nan, backend=backend)
    n_c = len(solver.constrained_vertices)
    assert solver._index is not None  # welded: caller's vertex -> solved vertex
    rng = np.random.default_rng(7)
    for shape in [(n_c, 2), (n_c,), (n_c, 3), (n_c, 2), (n_c, 1)]:
        xc = rng.normal(size=shape)
        x = solver.solve_vertex_values(xc)
        assert x.shape == (len(v3), *shape[1:])
        ref = _dirichlet_reference(solver, xc)
        assert np.abs(x[:-1] - ref[solver._index[:-1]]).max() <= 1e-10
        assert np.isnan(x[-1]).all()  # the requested fill is the only non-finite value


def test_resolved_fields_never_alias_the_reused_buffers():
    v, f = icosphere(3)
    solver = HarmonicSolver(v, f, poles(v))
    first = solver.solve([[0.0, 1.0], [1.0, 0.0]])
    kept = first.copy()
    second = solver.solve([[5.0, -1.0], [2.0, 3.0]])
    np.testing.assert_array_equal(first, kept)  # the second solve did not write into the first
    assert not np.shares_memory(first, second)
    first[:] = 7.0  # nor does a caller's write reach the next solve
    np.testing.assert_array_equal(solver.solve([[0.0, 1.0], [1.0, 0.0]]), kept)


def test_resolve_degenerate_values_and_shapes():
    v, f = grid(10, 8)
    x = v[:, 0]
    left, right = np.flatnonzero(x <= x.min() + 1e-9), np.flatnonzero(x >= x.max() - 1e-9)
    solver = HarmonicSolver(v, f, [left, right], weighting="uniform")
    n_c = len(solver.constrained_vertices)
    # non-finite input is the caller's error, named as such (not a solver failure)
    for bad in (np.nan, np.inf, -np.inf):
        xc = np.zeros(n_c)
        xc[3] = bad
        with pytest.raises(MeshError, match="boundary values must be finite"):
            solver.solve_vertex_values(xc)
    # finite values whose sums overflow float64: an error, never an inf or NaN field
    with pytest.raises(SolverError, match="overflow"):
        solver.solve_vertex_values(np.full(n_c, np.finfo(np.float64).max))
    # the solver is still good after the errors, and large-but-safe values are exact
    big = solver.solve([1e300, -1e300])
    assert np.isfinite(big).all()
    np.testing.assert_allclose(big / 1e300, solver.solve([1.0, -1.0]), rtol=0, atol=1e-12)
    # no columns, and every vertex constrained (nothing to solve)
    assert solver.solve_vertex_values(np.zeros((n_c, 0))).shape == (len(v), 0)
    every = HarmonicSolver(v, f, [np.arange(len(v))])
    values = np.random.default_rng(0).normal(size=(len(v), 2))
    np.testing.assert_array_equal(every.solve_vertex_values(values), values)
    with pytest.raises(MeshError, match="finite"):
        every.solve_vertex_values(np.full(len(v), np.nan))


def test_resolves_from_two_threads_get_their_own_results():
    """The kernels release the GIL: concurrent re-solves must not share the buffers."""
    from concurrent.futures import ThreadPoolExecutor

    v, f = icosphere(3)
    solver = HarmonicSolver(v, f, _sphere_handles(v))
    rng = np.random.default_rng(5)
    values = [rng.normal(size=(3, 2)) for _ in range(16)]
    expected = [solver.solve(x) for x in values]
    with ThreadPoolExecutor(2) as pool:
        got = list(pool.map(solver.solve, values * 4))
    for x, ref in zip(got, expected * 4, strict=True):
        np.testing.assert_array_equal(x, ref)


@pytest.mark.parametrize("backend", available_backends())
def test_ordered_solve_can_leave_the_finiteness_check_to_the_caller(backend):
    a = sp.csr_matrix(np.array([[4.0, 1.0], [1.0, 3.0]]))
    s = SPDSolver(a, backend=backend)
    b = np.array([[np.nan], [1.0]])
    with pytest.raises(SolverError, match="non-finite"):
        s.solve_ordered(b, np.empty((2, 1)))
    out = s.solve_ordered(b, np.empty((2, 1)), check_finite=False)
    assert np.isnan(out).any()  # passed through, for the caller to check


# --- dirty meshes ---------------------------------------------------------------------


def _copies_agree(v: np.ndarray, x: np.ndarray) -> float:
    """Largest difference of a field between vertices that share a position exactly."""
    _, group = np.unique(v, axis=0, return_inverse=True)
    group = group.reshape(-1)
    lo = np.full((group.max() + 1, *x.shape[1:]), np.inf)
    hi = np.full_like(lo, -np.inf)
    np.minimum.at(lo, group, x)
    np.maximum.at(hi, group, x)
    return float((hi - lo).max())


def test_uv_seam_split_mesh_is_welded_by_default():
    v, f = icosphere(3)
    handles = poles(v)
    clean = harmonic_weights(v, f, handles)
    v2, f2, copy_of = split_seam(v, f)
    # handles given on the split mesh: the caps (both copies of seam vertices)
    handles2 = [np.flatnonzero(np.isin(copy_of, h)) for h in handles]
    w = harmonic_weights(v2, f2, handles2)
    np.testing.assert_allclose(w, clean[copy_of], atol=1e-12)
    assert _copies_agree(v2, w) == 0.0
    # one copy of a seam vertex is enough to hold it: the welded surface is one piece
    w1 = harmonic_weights(v2, f2, [handles2[0][:1], handles2[1][:1]])
    assert _copies_agree(v2, w1) == 0.0
    # the pieces as given: one of them touches no handle, and the error says what to pass
    with pytest.raises(MeshError, match=r"unconstrained.*weld=True.*unconstrained=") as info:
        harmonic_weights(v2, f2, [handles2[0][:1], handles2[1][:1]], weld=False)
    assert f"of {len(v2)} vertices are unconstrained" in str(info.value)
    # copies in different handles collide once welded
    seam = np.flatnonzero(np.bincount(copy_of) == 2)[0]
    a, b = np.flatnonzero(copy_of == seam)
    with pytest.raises(MeshError, match=r"overlap.*after welding"):
        harmonic_weights(v2, f2, [[a], [b]], weld=True)


def test_vertices_in_no_face():
    v, f = icosphere(3)
    handles = poles(v)
    clean = harmonic_weights(v, f, handles)
    v2 = np.concatenate([v, [[5.0, 0, 0], [6.0, 0, 0]]])
    with pytest.raises(MeshError, match=rf"2 of {len(v2)} vertices are unconstrained.*2 vertices in no"):
        harmonic_weights(v2, f, handles)
    w = harmonic_weights(v2, f, handles, unconstrained=0.5)
    np.testing.assert_allclose(w[: len(v)], clean, atol=1e-13)
    np.testing.assert_array_equal(w[len(v) :], 0.5)
    # a stray vertex that is itself a handle is fine
    w2 = harmonic_weights(v2, f, [handles[0], np.append(handles[1], len(v)), [len(v) + 1]])
    np.testing.assert_array_equal(w2[len(v) :], [[0, 1, 0], [0, 0, 1]])
    # one value per column for the unconstrained vertices
    w3 = harmonic_weights(v2, f, handles, unconstrained=[1.0, 0.0])
    np.testing.assert_array_equal(w3[len(v) :], [[1, 0], [1, 0]])
    with pytest.raises(MeshError, match="does not match"):
        harmonic_weights(v2, f, handles, unconstrained=[1.0, 0.0, 0.0])


def test_component_without_handle():
    v, f = icosphere(2)
    v2 = np.concatenate([v, v + np.array([3.0, 0, 0])])
    f2 = np.concatenate([f, f + len(v)])
    handles = poles(v)
    with pytest.raises(MeshError, match=rf"{len(v)} of {len(v2)} vertices are unconstrained: 1 connected"):
        HarmonicSolver(v2, f2, handles)
    s = HarmonicSolver(v2, f2, handles, unconstrained=0.0)
    np.testing.assert_array_equal(s.unconstrained_vertices, np.arange(len(v), 2 * len(v)))
    w = s.solve(np.eye(2))
    np.testing.assert_allclose(w[: len(v)], harmonic_weights(v, f, handles), atol=1e-13)
    assert (w[len(v) :] == 0).all()
    with pytest.raises(MeshError, match="unconstrained must be"):
        HarmonicSolver(v2, f2, handles, unconstrained="zero")
    with pytest.raises(MeshError, match="unconstrained must be"):
        HarmonicSolver(v2, f2, handles, unconstrained=None)
    with pytest.raises(MeshError, match="finite or NaN"):
        HarmonicSolver(v2, f2, handles, unconstrained=np.inf)
    # NaN marks them for the caller to fill; the reached vertices are unaffected
    w_nan = HarmonicSolver(v2, f2, handles, unconstrained=np.nan).solve(np.eye(2))
    assert np.isnan(w_nan[len(v) :]).all()
    np.testing.assert_array_equal(w_nan[: len(v)], w[: len(v)])


def test_unconstrained_count_is_in_callers_vertices_when_welding():
    v, f = icosphere(2)
    v2, f2, copy_of = split_seam(v, f)
    v3 = np.concatenate([v2, v2 + np.array([3.0, 0, 0])])  # a second, handle-free split sphere
    f3 = np.concatenate([f2, f2 + len(v2)])
    handles = [np.flatnonzero(np.isin(copy_of, h)) for h in poles(v)]
    with pytest.raises(
        MeshError, match=rf"^{len(v2)} of {len(v3)} vertices are unconstrained: 1 connected.*unconstrained="
    ):
        harmonic_weights(v3, f3, handles, weld=True)
    w = harmonic_weights(v3, f3, handles, weld=True, unconstrained=0.25)
    assert (w[len(v2) :] == 0.25).all()
    np.testing.assert_allclose(w[: len(v2)], harmonic_weights(v, f, poles(v))[copy_of], atol=1e-12)


def test_degenerate_triangles():
    igl = require_module("igl")
    v, f = grid(10, 8)
    handles = _grid_handles(v)
    clean = harmonic_weights(v, f, handles, weighting="cotangent")
    assert np.abs(clean - igl.harmonic(v, f, *igl_bc(handles), 1)).max() <= 1e-9
    s = len(v)
    v2 = np.concatenate([v, [(v[0] + v[1]) / 2]])
    f2 = np.concatenate([f, [[0, s, 1], [3, 3, 4], [0, 1, 2], [20, 21, 22]]])
    for weighting in ("mean_value", "cotangent", "uniform"):
        ref = harmonic_weights(v, f, handles, weighting=weighting)
        # vertex s lies only in a zero-area triangle: it has no equation
        with pytest.raises(MeshError, match="1 vertices in no non-degenerate face"):
            harmonic_weights(v2, f2, handles, weighting=weighting)
        w = harmonic_weights(v2, f2, handles, weighting=weighting, unconstrained=0.0)
        assert np.isfinite(w).all()
        np.testing.assert_allclose(w[:s], ref, atol=1e-13)


def test_non_manifold_edge():
    igl = require_module("igl")
    v, f = grid(8, 6)
    # a fin: two extra triangles on an interior edge, going up out of the plane
    i, j = 17, 18
    tip = np.array([[(v[i, 0] + v[j, 0]) / 2, v[i, 1], 0.3], [(v[i, 0] + v[j, 0]) / 2, v[i, 1] + 0.05, 0.5]])
    s = len(v)
    v2 = np.concatenate([v, tip])
    f2 = np.concatenate([f, [[i, j, s], [i, j, s + 1]]])
    handles = _grid_handles(v2[:s])
    w = harmonic_weights(v2, f2, handles, weighting="cotangent")
    assert np.abs(w - igl.harmonic(v2, f2, *igl_bc(handles), 1)).max() <= 1e-9
    wm = harmonic_weights(v2, f2, handles)
    assert np.abs(wm.sum(1) - 1).max() <= 1e-12 and wm.min() >= -1e-14 and wm.max() <= 1 + 1e-14


@pytest.mark.parametrize(
    "handles, match",
    [
        ([[0, 1], []], "constrained set 1 is empty"),
        ([[0, 1], [10**6]], r"constrained set 1 holds vertex index 1000000, outside 0\.\.161"),
        ([[-1, 2]], r"index -1"),
        ([[0, 1, 2], [5, 2]], r"constrained sets 0 and 1 overlap in 1 vertices \(e\.g\. vertex 2\)"),
        ([np.ones(10, bool)], "boolean mask of length 10, the mesh has 162"),
        ([[0.0, 1.0]], "integer vertex indices or booleans"),
        ([[[0, 1]]], "1-D"),
        ([], "at least one"),
        (np.array([0, 1, 2]), "sequence of vertex-index arrays"),
    ],
)
def test_bad_handles(handles, match):
    v, f = icosphere(2)
    with pytest.raises(MeshError, match=match):
        harmonic_weights(v, f, handles)


def test_masks_and_trimesh_input():
    trimesh = pytest.importorskip("trimesh")
    m = trimesh.creation.icosphere(subdivisions=2)
    v = np.asarray(m.vertices)
    masks = [v[:, 2] > 0.8, v[:, 2] < -0.8]
    a = harmonic_weights(m, None, masks)
    b = harmonic_weights(v, m.faces, [np.flatnonzero(k) for k in masks])
    np.testing.assert_array_equal(a, b)
    assert rigkit.harmonic_weights is harmonic_weights and rigkit.HarmonicSolver is HarmonicSolver
    with pytest.raises(MeshError, match="unknown weighting"):
        HarmonicSolver(m, None, masks, weighting="cot")


# --- the direct block assembly ------------------------------------------------------------


def test_blocks_equal_slices_of_the_laplacian_on_a_dirty_mesh():
    """−L_ff (lower triangle) and L_fc built by renumbering equal slices of laplacian()."""
    g, gf = wavy_grid(9, 7)
    s = len(g)
    loose, loose_f = grid(3, 3)
    v = np.concatenate([g, loose + np.array([0, 0, 5.0]), [[9, 9, 9]]])  # a loose part, a stray vertex
    f = np.concatenate([gf, loose_f + s, [[0, 1, 0]]])  # ... and a degenerate face
    x = g[:, 0]
    handles = [np.flatnonzero(x <= x.min() + 1e-9), np.flatnonzero(x >= x.max() - 1e-9)]
    for kind in ("cotangent", "mean_value", "uniform"):
        solver = HarmonicSolver(v, f, handles, weighting=kind, unconstrained=0.5)
        lap = laplacian(v, f, kind)
        assert abs(solver.laplacian - lap).max() == 0
        free, c = solver._free, solver.constrained_vertices
        assert len(solver.unconstrained_vertices) == len(v) - s
        a_lower, l_fc = harmonic_mod._blocks(solver._lower, solver._degree, free, c)
        assert a_lower.has_canonical_format and l_fc.shape == (len(free), len(c))
        ref = -lap[free][:, free]
        assert abs(a_lower - sp.tril(ref)).max() == 0
        assert abs(l_fc - lap[free][:, c]).max() == 0
        np.testing.assert_array_equal(a_lower.indices[a_lower.indptr[1:] - 1], np.arange(len(free)))


@pytest.mark.parametrize("backend", available_backends())
def test_spd_solver_from_the_lower_triangle(backend):
    v, f = wavy_grid(9, 7)
    a = (-laplacian(v, f, "cotangent")[2:, 2:]).tocsr()
    rng = np.random.default_rng(2)
    b = rng.normal(size=(a.shape[0], 2))
    x_full = SPDSolver(a, backend=backend).solve(b)
    for tri in (sp.tril(a, format="csr"), sp.tril(a, format="csr") + 7 * sp.triu(a, 1, format="csr")):
        x = SPDSolver(tri, backend=backend, lower=True).solve(b)  # the upper part is ignored
        np.testing.assert_allclose(x, x_full, rtol=0, atol=1e-12)
        assert np.abs(a @ x - b).max() <= 1e-10


def test_nested_dissection_order_reduces_fill():
    """The SciPy backend's order: a permutation, with less fill than SuperLU's own COLAMD."""
    from scipy.sparse.linalg import splu

    v, f = icosphere(4)
    a = (-laplacian(v, f, "cotangent")[1:, 1:]).tocsr()
    perm = linsolve.nested_dissection(a)
    np.testing.assert_array_equal(np.sort(perm), np.arange(a.shape[0]))
    opts = {"diag_pivot_thresh": 0.0, "options": {"SymmetricMode": True}}
    nd = splu(a[perm][:, perm].tocsc(), permc_spec="NATURAL", **opts)
    colamd = splu(a.tocsc(), permc_spec="COLAMD", **opts)
    assert nd.L.nnz < 0.9 * colamd.L.nnz
    # the first cut of a path is its middle vertex, eliminated last
    path = sp.diags([np.ones(299), np.ones(299)], [-1, 1], format="csr")
    assert abs(int(linsolve.nested_dissection(path)[-1]) - 149.5) <= 1
    # several components and an isolated vertex: still a permutation
    parts = sp.block_diag([a, sp.csr_matrix((1, 1)), a[:100, :100]], format="csr")
    np.testing.assert_array_equal(np.sort(linsolve.nested_dissection(parts)), np.arange(parts.shape[0]))


def test_solves_hint_picks_the_backend(monkeypatch):
    monkeypatch.delenv("RIGKIT_SPD_BACKEND", raising=False)
    a = sp.identity(3, format="csr")
    assert SPDSolver(a, solves="one").backend == "rigkit"  # its own Cholesky factors fastest
    if "cholespy" in available_backends():
        assert SPDSolver(a).backend == "cholespy"  # its solves are faster
        assert SPDSolver(a, solves="one", backend="cholespy").backend == "cholespy"  # a backend named wins
        monkeypatch.setenv("RIGKIT_SPD_BACKEND", "cholespy")
        assert SPDSolver(a, solves="one").backend == "cholespy"  # the environment forces it
    with pytest.raises(InputError, match="solves"):
        SPDSolver(a, solves="twice")  # type: ignore[arg-type]


@pytest.mark.parametrize("lower", [False, True])
def test_banded_numbering_is_a_symmetric_permutation(lower):
    """cholespy is handed tril(P A Pᵀ) for the RCM order P; solutions come back unpermuted."""
    v, f = wavy_grid(9, 7)
    a = (-laplacian(v, f, "cotangent")[2:, 2:]).tocsr()
    perm, rank, (rows, cols, data) = linsolve._banded_lower(sp.tril(a, format="csr") if lower else a, lower)
    assert rows.dtype == cols.dtype == np.int32 and (rows >= cols).all()
    tri = sp.csr_matrix((data, (rows, cols)), shape=a.shape)
    assert tri.nnz == len(data)  # no duplicates handed over
    np.testing.assert_array_equal(np.sort(perm), np.arange(a.shape[0]))
    np.testing.assert_array_equal(rank[perm], np.arange(a.shape[0]))
    assert abs(tri - sp.tril(a[perm][:, perm])).max() == 0
    # banded: RCM keeps every entry close to the diagonal
    coo = tri.tocoo()
    assert np.abs(coo.row - coo.col).max() < np.abs(a.tocoo().row - a.tocoo().col).max()


# --- welding by default, and the real characters ------------------------------------------


def test_closed_mesh_is_solved_as_given():
    # nothing can be a seam on a closed surface: the solve is the unwelded one, bit for bit
    v, f = icosphere(3)
    handles = _sphere_handles(v)
    solver = HarmonicSolver(v, f, handles)
    np.testing.assert_array_equal(solver.solve(np.eye(3)), HarmonicSolver(v, f, handles, weld=False).solve(np.eye(3)))
    np.testing.assert_array_equal(harmonic_weights(v, f, handles), harmonic_weights(v, f, handles, weld=False))
    np.testing.assert_array_equal(solver.constrained_vertices, np.sort(np.concatenate(handles)))


def test_weld_tolerance_is_relative_to_the_mesh_size():
    # seam copies off by float32 rounding merge at any scale; a scaled mesh welds alike
    v, f = icosphere(2)
    v2, f2, copy_of = split_seam(v, f)
    handles = [np.flatnonzero(np.isin(copy_of, h)) for h in poles(v)]
    noisy = v2.astype(np.float32).astype(np.float64)
    second = np.ones(len(v2), dtype=bool)
    second[np.unique(copy_of, return_index=True)[1]] = False  # every copy but the first
    noisy[second] += 1e-8 * np.random.default_rng(0).normal(size=(int(second.sum()), 3))
    clean = harmonic_weights(v, f, poles(v))[copy_of]
    for scale in (1e-3, 1.0, 1e4):
        w = harmonic_weights(noisy * scale, f2, handles)
        np.testing.assert_allclose(w, clean, atol=1e-6)
        # all copies of a vertex get the identical row
        assert np.abs(w - w[np.unique(copy_of, return_index=True)[1]][copy_of]).max() == 0.0
    # an exact weld keeps the noisy copies apart
    assert HarmonicSolver(noisy, f2, handles).laplacian.shape[0] == len(v)
    assert HarmonicSolver(noisy, f2, handles, weld_tol=0.0).laplacian.shape[0] == len(v) + second.sum()


@pytest.mark.parametrize("weighting", ["cotan", "cotangent"])
def test_cotan_equals_igl_harmonic(weighting):
    igl = require_module("igl")
    v, f = wavy_grid(12, 9)
    handles = _grid_handles(v)
    w = harmonic_weights(v, f, handles, weighting=weighting)
    b, bc = igl_bc(handles)
    np.testing.assert_allclose(w, igl.harmonic(v, f, b, bc, 1), atol=1e-10)
    solver = HarmonicSolver(v, f, handles, weighting=weighting)
    assert solver.weighting == "cotangent"
    np.testing.assert_array_equal(
        harmonic_field(v, f, handles[0], handles[1], weighting=weighting),
        harmonic_field(v, f, handles[0], handles[1], weighting="cotangent"),
    )


def _extreme_sets(v: np.ndarray, axis: int, frac: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    x = v[:, axis]
    lo, hi = np.quantile(x, [frac, 1 - frac])
    return np.flatnonzero(x <= lo), np.flatnonzero(x >= hi)


@pytest.mark.parametrize("name", ["CesiumMan.glb", "Fox.glb", "RiggedFigure.glb"])
def test_real_characters_fields_are_seam_safe(name):
    from support.models import load_model

    c = load_model(name)
    v, f = c.vertices, c.faces
    axis = int(np.argmax(np.ptp(v, axis=0)))  # the character's long axis
    zero, one = _extreme_sets(v, axis)
    lam = harmonic_field(v, f, zero, one)
    assert np.isfinite(lam).all() and lam.min() >= 0.0 and lam.max() <= 1.0
    assert _copies_agree(v, lam) <= 1e-12
    # harmonicity on the welded surface: L λ = 0 off the constrained vertices
    solver = HarmonicSolver(v, f, [zero, one])
    r = solver.laplacian @ solver_field_on_welded(solver, lam)
    free = np.setdiff1d(np.arange(len(r)), solver.constrained_vertices)
    assert np.abs(r[free]).max() <= 1e-9 * np.abs(solver.laplacian.data).max()
    side = np.setdiff1d(_extreme_sets(v, (axis + 1) % 3)[0], np.concatenate([zero, one]))
    w = harmonic_weights(v, f, [zero, one, side])
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-10)
    assert _copies_agree(v, w) <= 1e-12
    # solved as given, the pieces that touch no handle are the caller's to fill
    n_pieces = rigkit.geometry.mesh.connected_components(f, len(v))[0]
    if n_pieces > 1:
        with pytest.raises(MeshError, match="unconstrained=<value>"):
            harmonic_field(v, f, zero, one, weld=False)
        raw = harmonic_field(v, f, zero, one, weld=False, unconstrained=np.nan)
        lost = np.isnan(raw)
        assert lost.any() and not lost[np.concatenate([zero, one])].any()


def solver_field_on_welded(solver: HarmonicSolver, x: np.ndarray) -> np.ndarray:
    """A field on the caller's vertices as one value per vertex of the solved (welded) mesh."""
    out = np.empty(solver.laplacian.shape[0])
    index = getattr(solver, "_index", None)
    out[np.arange(len(x)) if index is None else index] = x
    return out
