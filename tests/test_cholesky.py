"""rigkit.geometry.cholesky: the supernodal Cholesky against SciPy's sparse and dense solvers."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp
from hypothesis import given
from hypothesis import strategies as st
from scipy.sparse.linalg import splu, spsolve

from rigkit.errors import InputError, SolverError
from rigkit.geometry import cholesky
from rigkit.geometry.cholesky import SupernodalCholesky
from rigkit.geometry.laplacian import laplacian
from rigkit.geometry.linsolve import SPDSolver, nested_dissection
from tests.support.mesh_cases import icosphere


def _factor(a: sp.spmatrix) -> SupernodalCholesky:
    a = sp.csr_matrix(a)
    return SupernodalCholesky(a.indptr, a.indices, a.data)


def _solve(a: sp.spmatrix, b: np.ndarray) -> np.ndarray:
    return _factor(a).solve_into(b, np.empty_like(b))


def _random_spd(n: int, density: float, seed: int) -> sp.csr_matrix:
    """A random sparse graph's Laplacian plus a positive diagonal: SPD, irregular pattern."""
    rng = np.random.default_rng(seed)
    g = sp.random(n, n, density=density, random_state=rng, format="csr")
    g = g + g.T
    g.data[:] = rng.uniform(0.1, 2.0, size=g.nnz)
    g = (g + g.T) * 0.5
    degree = np.asarray(g.sum(axis=1)).ravel()
    return sp.csr_matrix(sp.diags(degree + rng.uniform(0.01, 1.0, size=n)) - g)


def _dirichlet_laplacian(subdivisions: int) -> sp.csr_matrix:
    v, f = icosphere(subdivisions)
    free = np.flatnonzero(np.abs(v[:, 2]) <= 0.9)
    a = (-laplacian(v, f, "cotangent")).tocsr()[free][:, free]
    perm = nested_dissection(a)
    return sp.csr_matrix(a[perm][:, perm])


@pytest.mark.parametrize(
    "make",
    [
        lambda: _random_spd(300, 0.02, 0),
        lambda: _random_spd(60, 0.3, 1),  # dense-ish: wide supernodes
        lambda: _dirichlet_laplacian(3),  # a mesh Laplacian in dissection order
        lambda: sp.csr_matrix(scipy.linalg.hilbert(12) + np.eye(12)),  # fully dense
        lambda: sp.diags(np.arange(1.0, 40.0), format="csr"),  # no off-diagonal entry
        lambda: sp.diags([-np.ones(199), 2.5 * np.ones(200), -np.ones(199)], [-1, 0, 1], format="csr"),  # a chain
        lambda: sp.block_diag([_random_spd(50, 0.05, 2), sp.identity(3), _random_spd(20, 0.2, 3)], format="csr"),
        lambda: sp.csr_matrix([[2.0]]),
    ],
    ids=["random", "denser", "mesh", "dense", "diagonal", "chain", "components", "one"],
)
def test_solutions_equal_scipys_and_the_residual_is_at_rounding(make):
    a = make()
    n = a.shape[0]
    b = np.random.default_rng(4).normal(size=(n, 3))
    x = _solve(a, b)
    ref = spsolve(a.tocsc(), b)
    ref = ref.reshape(n, -1)
    scale = np.abs(ref).max()
    assert np.abs(x - ref).max() <= 1e-10 * scale
    assert np.abs(a @ x - b).max() <= 1e-10 * (abs(a).sum(axis=1).max() * scale)
    # one column and many columns give the same answer per column
    np.testing.assert_allclose(_solve(a, np.ascontiguousarray(b[:, :1])), x[:, :1], rtol=0, atol=1e-13 * scale)


def test_the_inverse_of_a_small_matrix_is_the_dense_inverse():
    a = _random_spd(40, 0.1, 5)
    inverse = _solve(a, np.eye(40))
    np.testing.assert_allclose(inverse, np.linalg.inv(a.toarray()), atol=1e-12 * np.abs(inverse).max())
    np.testing.assert_allclose(inverse, inverse.T, atol=1e-13 * np.abs(inverse).max())  # A⁻¹ symmetric


def test_supernodes_are_relaxed_and_store_every_entry():
    a = _dirichlet_laplacian(4)
    f = _factor(a)
    # the column counts are the symbolic ones SuperLU finds for the same order
    lu = splu(a.tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    assert f.nnz == lu.L.nnz
    assert f.supernodes < a.shape[0] / 4  # merged: mesh columns are rarely alone
    assert f.stored >= f.nnz  # the blocks hold every entry of L (and the relaxation's zeros)
    assert "supernodes=" in repr(f)


def test_unsorted_and_duplicate_entries_are_summed():
    a = _random_spd(80, 0.05, 6).tocoo()
    rng = np.random.default_rng(7)
    order = rng.permutation(a.nnz)
    rows, cols, vals = a.row[order], a.col[order], a.data[order]
    # split every value in two entries, both kept: CSR built by hand, unsorted, with duplicates
    rows, cols, vals = np.concatenate([rows, rows]), np.concatenate([cols, cols]), np.concatenate([vals, vals]) * 0.5
    by_row = np.argsort(rows, kind="stable")
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=80))])
    f = SupernodalCholesky(indptr, cols[by_row], vals[by_row])
    b = rng.normal(size=(80, 2))
    np.testing.assert_allclose(f.solve_into(b, np.empty_like(b)), spsolve(a.tocsc(), b), atol=1e-11)


@pytest.mark.parametrize(
    "matrix, pivot",
    [
        (sp.csr_matrix([[1.0, 2.0], [2.0, 1.0]]), 1),  # indefinite
        (sp.csr_matrix([[-1.0, 0.0], [0.0, 1.0]]), 0),
        (sp.csr_matrix([[1.0, -1.0], [-1.0, 1.0]]), 1),  # a graph Laplacian: singular
        (sp.csr_matrix([[1.0, np.nan], [np.nan, 1.0]]), 1),
    ],
    ids=["indefinite", "negative", "singular", "nan"],
)
def test_a_matrix_that_is_not_positive_definite_is_refused_naming_the_pivot(matrix, pivot):
    with pytest.raises(SolverError, match=rf"pivot {pivot} is not positive"):
        _factor(matrix)


def test_bad_arrays_and_shapes_are_refused():
    a = sp.csr_matrix(np.eye(3))
    with pytest.raises(InputError, match="CSR arrays do not agree"):
        SupernodalCholesky(a.indptr, a.indices[:2], a.data)
    with pytest.raises(InputError, match=r"column indices must lie in \[0, 3\)"):
        SupernodalCholesky(a.indptr, np.array([0, 1, 5]), a.data)
    f = _factor(a)
    with pytest.raises(InputError, match=r"shape \(3, k\)"):
        f.solve_into(np.ones((2, 1)), np.empty((2, 1)))
    with pytest.raises(InputError, match="C-contiguous float64"):
        f.solve_into(np.ones((3, 2)), np.empty((2, 3)).T)


@pytest.mark.parametrize("triangle", [sp.tril, sp.triu])
def test_one_triangle_alone_is_refused(triangle):
    a = _random_spd(30, 0.1, 12)
    t = triangle(a, format="csr")
    with pytest.raises(InputError, match="both triangles"):
        SupernodalCholesky(t.indptr, t.indices, t.data)


def test_a_factor_survives_pickling_and_solves_the_same():
    import pickle

    a = _random_spd(90, 0.05, 10)
    f = _factor(a)
    g = pickle.loads(pickle.dumps(f))
    b = np.random.default_rng(11).normal(size=(90, 2))
    np.testing.assert_array_equal(g.solve_into(b, np.empty_like(b)), f.solve_into(b, np.empty_like(b)))


def test_a_factor_larger_than_memory_is_refused_before_it_is_allocated(monkeypatch):
    monkeypatch.setattr(cholesky, "_memory_bytes", lambda: 1024)  # 128 values
    with pytest.raises(SolverError, match=r"needs .* GiB, more than the machine's"):
        _factor(_random_spd(60, 0.3, 1))


def test_spdsolver_rigkit_backend_from_a_lower_triangle_and_empty():
    a = _random_spd(120, 0.04, 8)
    s = SPDSolver(sp.tril(a, format="csr"), lower=True, backend="rigkit")
    assert s.backend == "rigkit"
    b = np.random.default_rng(9).normal(size=120)
    np.testing.assert_allclose(s.solve(b), spsolve(a.tocsc(), b), atol=1e-11)
    assert SPDSolver(sp.csr_matrix((0, 0)), backend="rigkit").solve(np.zeros((0, 2))).shape == (0, 2)
    with pytest.raises(SolverError, match="not positive"):
        SPDSolver(sp.csr_matrix([[1.0, 2.0], [2.0, 1.0]]), backend="rigkit")


@given(
    n=st.integers(1, 70),
    density=st.floats(0.0, 0.4),
    seed=st.integers(0, 2**32 - 1),
    ordered=st.booleans(),
    k=st.integers(1, 5),
)
def test_any_sparse_spd_matrix_solves_as_the_dense_solver_does(n, density, seed, ordered, k):
    """Random patterns (empty to dense, any number of components), numbered as given or
    dissected: the solution is numpy's dense one, the residual at rounding."""
    a = _random_spd(n, density, seed)
    if ordered:
        perm = nested_dissection(a)
        a = sp.csr_matrix(a[perm][:, perm])
    b = np.random.default_rng(seed).normal(size=(n, k))
    x = _solve(a, b)
    ref = np.linalg.solve(a.toarray(), b)
    assert np.isfinite(x).all()
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-9 * max(np.abs(ref).max(), 1.0))
