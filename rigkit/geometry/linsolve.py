"""Sparse symmetric positive-definite solves: factorize once, solve many times.

:class:`SPDSolver` wraps the fastest sparse direct method available:

- ``"cholespy"`` — a supernodal sparse Cholesky (CHOLMOD inside ``cholespy``, a dependency
  of rigkit), used when importable; it is handed the lower triangle in a
  reverse Cuthill–McKee numbering, which CHOLMOD orders and factors measurably faster;
- ``"scipy"`` — SciPy's SuperLU with COLAMD ordering and diagonal pivots (an SPD matrix
  needs no pivoting). On icosphere Laplacians (benchmarks/bench_harmonic.py) a first
  harmonic solve with it takes 1.4× (40,962 vertices) to 2.0× (163,842) the cholespy
  time; ``MMD_AT_PLUS_A`` ordering gives less fill but its ordering step is far slower.

The backend is chosen with ``backend="auto" | "cholespy" | "scipy"`` (``"auto"`` prefers
cholespy); the environment variable ``RIGKIT_SPD_BACKEND`` sets the default, which lets
tests and users force the fallback.
"""

from __future__ import annotations

import os
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee
from scipy.sparse.linalg import splu

from rigkit.errors import InputError, SolverError

__all__ = ["Backend", "SPDSolver", "available_backends"]

Backend = Literal["auto", "cholespy", "scipy"]


def _cholespy() -> Any:
    """The cholespy module, or None when it is not installed."""
    try:
        import cholespy
    except ImportError:
        return None
    return cholespy


def available_backends() -> tuple[str, ...]:
    """Backends usable in this environment, fastest first.

    Returns
    -------
    tuple of str
        ``("cholespy", "scipy")`` with cholespy installed, else ``("scipy",)``.

    Examples
    --------
    >>> "scipy" in available_backends()
    True
    """
    return ("cholespy", "scipy") if _cholespy() is not None else ("scipy",)


def _banded_lower(
    a: sp.csr_matrix, lower: bool
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """A banded numbering of ``a`` and its lower triangle, as cholespy takes it.

    Reverse Cuthill–McKee order ``perm``, its inverse ``rank`` and the lower triangle of
    ``A[perm][:, perm]`` as COO ``(rows, cols, data)`` (int32, unsorted: cholespy sorts).

    CHOLMOD computes its own fill-reducing ordering, but how fast it gets there depends
    on the numbering it is handed: on icosphere Laplacians (benchmarks/bench_harmonic.py)
    a banded (RCM) numbering makes the factorization 6–9 % faster than trimesh's
    numbering and ~20 % faster than a random one, for ~1 % spent here.
    """
    n = a.shape[0]
    pattern = a + a.T if lower else a  # RCM follows both directions of every edge
    perm = reverse_cuthill_mckee(pattern.tocsr(), symmetric_mode=True).astype(np.int64)
    rank = np.empty(n, dtype=np.int32)
    rank[perm] = np.arange(n, dtype=np.int32)
    rows = np.repeat(np.arange(n, dtype=np.int32), np.diff(a.indptr))
    if lower:  # each entry once, in the given lower triangle (anything above is ignored)
        keep = np.flatnonzero(rows >= a.indices)
        rows, cols = np.take(rank, rows[keep]), np.take(rank, a.indices[keep])
        rows, cols = np.maximum(rows, cols), np.minimum(rows, cols)
    else:  # both copies of each entry are there: keep the one below the new diagonal
        rows, cols = np.take(rank, rows), np.take(rank, a.indices)
        keep = np.flatnonzero(rows >= cols)
        rows, cols = rows[keep], cols[keep]
    return perm, rank, (rows, cols, np.ascontiguousarray(a.data[keep]))


class SPDSolver:
    """Factorization of a sparse symmetric positive-definite matrix ``A`` (n, n).

    ``SPDSolver(A).solve(b)`` solves ``A x = b`` for ``b`` of shape (n,) or (n, k); the
    factorization happens once, in the constructor. Symmetry and definiteness are
    assumed, not checked (checking costs as much as a factorization): cholespy reads the
    lower triangle and raises :class:`SolverError` for a matrix that is not positive
    definite; SuperLU factors any nonsingular matrix. An exactly singular matrix raises
    :class:`SolverError` with either backend, and a solve that produces non-finite values
    raises it too, so no NaN escapes.

    Parameters
    ----------
    A : array_like or scipy.sparse matrix
        (n, n) symmetric positive definite.
    backend : {"auto", "cholespy", "scipy"}, optional
        Default: the ``RIGKIT_SPD_BACKEND`` environment variable, else ``"auto"``
        (cholespy when installed).
    lower : bool, optional
        ``A`` holds only its lower triangle (diagonal included; anything above it is
        ignored): half the entries to build and hand over, which is all CHOLMOD reads anyway.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> solver = SPDSolver(sp.csr_matrix([[4.0, 1.0], [1.0, 3.0]]))
    >>> solver.solve([1.0, 2.0]).round(12).tolist()
    [0.090909090909, 0.636363636364]
    """

    def __init__(self, A: Any, *, backend: Backend | None = None, lower: bool = False) -> None:
        if backend is None:
            backend = os.environ.get("RIGKIT_SPD_BACKEND", "auto")  # type: ignore[assignment]
        if backend not in ("auto", "cholespy", "scipy"):
            raise InputError(f"backend must be 'auto', 'cholespy' or 'scipy', got {backend!r}")
        a = sp.csr_matrix(A, dtype=np.float64)
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise InputError(f"SPDSolver needs a square matrix, got shape {a.shape}")
        if not np.isfinite(a.data).all():
            raise InputError("SPDSolver matrix has non-finite entries")
        self.n = a.shape[0]
        self._factor: Any = None
        self._perm: np.ndarray | None = None  # the factor's numbering (cholespy), None: A's own
        chol: Any = _cholespy() if backend in ("auto", "cholespy") else None
        if backend == "cholespy" and chol is None:
            raise InputError("backend 'cholespy' requested but cholespy is not installed (pip install cholespy)")
        self.backend: str = "cholespy" if chol is not None else "scipy"
        if self.n == 0:
            self._factor = None
        elif self.backend == "cholespy":
            self._perm, self._rank, (rows, cols, data) = _banded_lower(a, lower)
            try:
                # COO: cholespy converts into buffers of its own and sorts them (its CSC
                # path sorts and resizes the passed buffers in place, per its sources)
                self._factor = chol.CholeskySolverD(self.n, rows, cols, data, chol.MatrixType.COO)
            except Exception as exc:  # CHOLMOD reports a non-SPD matrix as a runtime error
                raise SolverError(f"sparse Cholesky factorization failed: {exc}") from exc
        else:
            if lower:
                tri = sp.tril(a, format="csr")
                a = tri + sp.tril(tri, -1, format="csr").T
            try:
                # COLAMD measured faster than MMD_AT_PLUS_A here (MMD's ordering time
                # dominates on large meshes); diagonal pivots are stable for SPD matrices
                self._factor = splu(
                    a.tocsc(), permc_spec="COLAMD", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
                )
            except RuntimeError as exc:  # "Factor is exactly singular"
                raise SolverError(f"sparse LU factorization failed: {exc}") from exc

    @property
    def order(self) -> np.ndarray:
        """The factor's numbering: row i of an ordered right-hand side is row ``order[i]`` of ``A``.

        A caller that re-solves often can store its right-hand-side matrix with its rows in
        this order, and read the solution of :meth:`solve_ordered` in it, saving the two
        permutations that :meth:`solve` makes per call.

        Returns
        -------
        numpy.ndarray
            (n,) int64 permutation (the identity for the ``"scipy"`` backend).

        Examples
        --------
        >>> import scipy.sparse as sp
        >>> sorted(SPDSolver(sp.identity(3, format="csr")).order.tolist())
        [0, 1, 2]
        """
        return np.arange(self.n) if self._perm is None else self._perm

    def solve_ordered(self, b: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Solve ``A x = b`` with ``b`` and ``x`` in the numbering of :attr:`order`.

        Parameters
        ----------
        b : numpy.ndarray
            (n, k) C-contiguous float64: row i holds row ``order[i]`` of the right-hand side.
        out : numpy.ndarray
            (n, k) C-contiguous float64, receives ``x`` in the same numbering.

        Returns
        -------
        numpy.ndarray
            ``out``.

        Raises
        ------
        SolverError
            If the solution is not finite (a singular or indefinite ``A``).

        Examples
        --------
        >>> import scipy.sparse as sp
        >>> s = SPDSolver(sp.csr_matrix([[4.0, 1.0], [1.0, 3.0]]))
        >>> b = np.ascontiguousarray(np.array([[1.0], [2.0]])[s.order])
        >>> x = s.solve_ordered(b, np.empty((2, 1)))
        >>> x[np.argsort(s.order), 0].round(12).tolist()
        [0.090909090909, 0.636363636364]
        """
        if b.shape != out.shape or b.ndim != 2 or b.shape[0] != self.n:
            raise InputError(f"ordered right-hand side and output must both have shape ({self.n}, k), got {b.shape}")
        if b.size == 0:
            out[...] = 0.0
            return out
        if self.backend == "cholespy":
            self._factor.solve(b, out)
        else:
            out[...] = self._factor.solve(np.asfortranarray(b))
        if not np.isfinite(out).all():
            raise SolverError(
                "sparse solve produced non-finite values: the matrix is singular or not positive definite"
            )
        return out

    def solve(self, b: Any) -> np.ndarray:
        """Solve ``A x = b`` with the factorization.

        Parameters
        ----------
        b : array_like
            (n,) or (n, k) right-hand side(s).

        Returns
        -------
        numpy.ndarray
            ``x``, float64, the shape of ``b``.

        Raises
        ------
        SolverError
            If the solution is not finite (a singular or indefinite ``A``).

        Examples
        --------
        >>> import scipy.sparse as sp
        >>> SPDSolver(sp.identity(3, format="csr") * 2.0).solve(np.ones((3, 2))).round(12).tolist()
        [[0.5, 0.5], [0.5, 0.5], [0.5, 0.5]]
        """
        rhs = np.asarray(b, dtype=np.float64)
        if rhs.ndim not in (1, 2) or rhs.shape[0] != self.n:
            raise InputError(f"right-hand side must have shape ({self.n},) or ({self.n}, k), got {rhs.shape}")
        if rhs.size == 0:
            return np.zeros(rhs.shape)
        cols = rhs.reshape(self.n, -1)
        # np.take gives a contiguous copy in the factor's numbering
        ordered = np.ascontiguousarray(cols) if self._perm is None else np.take(cols, self._perm, axis=0)
        y = self.solve_ordered(ordered, np.empty_like(ordered))
        x = y if self._perm is None else np.take(y, self._rank, axis=0)
        return x.reshape(rhs.shape)

    def __repr__(self) -> str:
        return f"SPDSolver(n={self.n}, backend={self.backend!r})"
