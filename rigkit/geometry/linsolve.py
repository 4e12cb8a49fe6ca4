"""Sparse symmetric positive-definite solves: factorize once, solve many times.

:class:`SPDSolver` wraps three sparse direct methods:

- ``"cholespy"`` — a supernodal sparse Cholesky (CHOLMOD inside ``cholespy``, a dependency
  of rigkit); it is handed the lower triangle in a reverse Cuthill–McKee numbering, which
  CHOLMOD orders and factors measurably faster;
- ``"rigkit"`` — rigkit's own supernodal Cholesky
  (:class:`rigkit.geometry.cholesky.SupernodalCholesky`, compiled) on the matrix in a
  nested-dissection order of its own (:func:`nested_dissection`: on mesh Laplacians a
  quarter less fill than SuperLU's COLAMD). On icosphere Laplacians
  (benchmarks/bench_harmonic.py, 9,244 and 36,924 unknowns, one thread) it factors in
  10 / 65 ms where SciPy's SuperLU takes 25 / 125 ms on the same order and cholespy
  44 / 257 ms (its wheel runs CHOLMOD on reference BLAS), and solves as fast as SuperLU
  (1.1 ms for two dense columns at 9,244 unknowns) but 1.5–2.5× slower than CHOLMOD;
- ``"scipy"`` — SciPy's SuperLU with diagonal pivots (an SPD matrix needs no pivoting) on
  the same dissection order, kept by SuperLU as given: what rigkit factored with before
  its own Cholesky, kept to be forced (it factors any nonsingular matrix, definite or not).

So which one is fastest depends on how many solves a factorization serves: with
``backend="auto"`` (the default) the ``solves`` hint picks cholespy for ``"many"`` (a
re-used solver; the default) and rigkit's own for ``"one"`` (weights computed once, e.g.
:func:`rigkit.geometry.harmonic.harmonic_weights`), and for ``"many"`` too where cholespy
is not installed. ``backend="cholespy" | "rigkit" | "scipy"`` forces one; the environment
variable ``RIGKIT_SPD_BACKEND`` sets the default, which lets tests and users force one.

A re-solve is CHOLMOD's supernodal solve and little else (:meth:`SPDSolver.solve_ordered`).
Measured on the same Laplacians (two right-hand sides, one thread), it is not improved on
cheaply: the numbering cholespy is handed (natural, RCM, nested dissection, random) changes
its solve time by no more than the noise (±5 %), since CHOLMOD orders the matrix itself.
A supernodal LDLᵀ solve compiled with numba over SuperLU's factor (dissection order) was
measured against it at length; it does not replace it. On fundamental supernodes (6,506 for
9,244 columns at 10,242 vertices: mostly single columns) it took 2.2–2.4× CHOLMOD's time.
Merging a child supernode into its parent while the block stays mostly non-zero (CHOLMOD's
relaxation), four block columns per sweep, the inverse of each chunk's unit-lower diagonal
block stored in its place (the triangle becomes a product, not a chain of dependent
updates), ``reassoc``/``contract`` float flags on the dot products (without them LLVM
leaves them scalar) and skipping the chunks a right-hand side's zeros do not reach brought
the harmonic re-solve at 10,242 vertices (two columns, non-zero only next to the
constrained vertices) to 0.74–0.83× CHOLMOD's time, agreeing to 1e-14. But one column took
1.1–1.3×, three or four 1.1–1.2×, a dense right-hand side 1.0–1.5×, and at 40,962
vertices two columns 1.08× (the relaxed blocks and their inverses store 30 % more values
than the factor has, and there the solve is bound by memory): no better than CHOLMOD over
the sizes and column counts rigkit solves. MKL's PARDISO (``pypardiso``, one thread) took
6.4 ms for the 10k solve that CHOLMOD does in 0.5 ms. rigkit's own Cholesky does not
replace it either: its solve (two columns per read of a block) takes 0.54 ms there
(1.15×), one column 1.4×, three 1.8× CHOLMOD's time. Numbering the free vertices next to the
constrained ones last (a harmonic right-hand side is non-zero only there, so the forward
pass skips every other block) left that within 5 %: the backward pass is most of the
solve, and it is bound by the compiled scalar arithmetic (numba without ``fastmath``
reaches 2.3 GFMA/s on a dense block), not by memory.

What a re-solve costs depends on what ran before it. Back to back, CHOLMOD's solve at
10k takes 0.47–0.48 ms; after 10 ms of other Python work (a busy loop, touching no memory)
the next two take 0.73 and 0.59 ms, after a 128 MB memory sweep 0.81 and 0.65, after
``gc.collect()`` (which the benchmarks run before each timed batch) 1.02 and 0.79: the
caches and branch predictors are cold, and the penalty is about the same in milliseconds
whatever the solver (rigkit's own: 0.56 → 1.30 and 1.04), so it weighs most on the
fastest. libigl's prefactored solve goes from 1.27 ms back to back to 1.42–1.51 ms in the
benchmark's alternation, rigkit's re-solve from 0.50 to 0.66–0.71 ms.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from rigkit import lazy
from rigkit.errors import InputError, SolverError
from rigkit.geometry.cholesky import SupernodalCholesky
from rigkit.jit import kernel

if TYPE_CHECKING:
    import scipy.sparse as sp
    from scipy.sparse.csgraph import reverse_cuthill_mckee
    from scipy.sparse.linalg import splu
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    sp = lazy.module("scipy.sparse")
    reverse_cuthill_mckee = lazy.attribute("scipy.sparse.csgraph", "reverse_cuthill_mckee")
    splu = lazy.attribute("scipy.sparse.linalg", "splu")

__all__ = ["Backend", "SPDSolver", "Solves", "available_backends", "nested_dissection"]

Backend = Literal["auto", "cholespy", "rigkit", "scipy"]
#: how many solves a factorization will serve: what ``backend="auto"`` optimizes for
Solves = Literal["many", "one"]


def _cholespy() -> Any:
    """The cholespy module, or None when it is not installed."""
    try:
        import cholespy
    except ImportError:
        return None
    return cholespy


def available_backends() -> tuple[str, ...]:
    """Backends usable in this environment.

    Returns
    -------
    tuple of str
        ``("cholespy", "rigkit", "scipy")`` with cholespy installed, else
        ``("rigkit", "scipy")``.

    Examples
    --------
    >>> available_backends()[-2:]
    ('rigkit', 'scipy')
    """
    return ("cholespy", "rigkit", "scipy") if _cholespy() is not None else ("rigkit", "scipy")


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


@kernel
def _sweep(
    indptr: np.ndarray,
    indices: np.ndarray,
    member: np.ndarray,
    tag: int,
    seen: np.ndarray,
    stamp: int,
    root: int,
    level: np.ndarray,
    queue: np.ndarray,
) -> int:
    """Breadth-first search from ``root`` inside ``{v: member[v] == tag}``.

    Fills ``queue`` with the vertices reached (in order) and ``level`` with their distance
    from ``root``; marks them ``seen[v] = stamp``. Returns how many were reached.
    """
    head, tail = 0, 1
    queue[0], level[root], seen[root] = root, 0, stamp
    while head < tail:
        v = queue[head]
        head += 1
        for k in range(indptr[v], indptr[v + 1]):
            w = indices[k]
            if member[w] == tag and seen[w] != stamp:
                seen[w], level[w] = stamp, level[v] + 1
                queue[tail] = w
                tail += 1
    return tail


@kernel
def _nested_dissection(indptr: np.ndarray, indices: np.ndarray, leaf: int, restarts: int) -> np.ndarray:
    """A nested-dissection order of a symmetric sparsity pattern (CSR, both triangles).

    Each part larger than ``leaf`` is split by a level set of a breadth-first search from a
    pseudo-peripheral vertex (George's level-structure dissection): the level holding the
    median vertex, less its vertices with no neighbour on the next level, is the
    separator; the levels below and above (and whatever the search did not reach, another
    component) are the two parts. Parts come first, each separator after them, so the
    elimination of one part never fills the other.
    """
    n = indptr.shape[0] - 1
    perm = np.empty(n, dtype=np.int64)
    verts = np.arange(n)
    scratch = np.empty(n, dtype=np.int64)
    member = np.zeros(n, dtype=np.int64)
    seen = np.zeros(n, dtype=np.int64)
    level = np.zeros(n, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    # pending parts: verts[start:end] is ordered into perm[out:out + end - start]
    start, end, out = np.empty(n + 1, np.int64), np.empty(n + 1, np.int64), np.empty(n + 1, np.int64)
    start[0], end[0], out[0] = 0, n, 0
    top, tag, stamp = 1 if n else 0, 0, 0
    while top > 0:
        top -= 1
        s, e, o = start[top], end[top], out[top]
        tag += 1
        for i in range(s, e):
            member[verts[i]] = tag
        depth = 0
        if e - s > leaf:
            stamp += 1
            cnt = _sweep(indptr, indices, member, tag, seen, stamp, verts[s], level, queue)
            depth = level[queue[cnt - 1]]
            # a pseudo-peripheral root: restart from the farthest vertex while that deepens
            # the search (deeper level structures have narrower levels: smaller separators)
            for _ in range(restarts):
                root = queue[cnt - 1]
                stamp += 1
                cnt = _sweep(indptr, indices, member, tag, seen, stamp, root, level, queue)
                if level[queue[cnt - 1]] <= depth:
                    break
                depth = level[queue[cnt - 1]]
            depth = level[queue[cnt - 1]]
        if depth < 2:  # small, or no level to cut: keep the order
            for i in range(s, e):
                perm[o + i - s] = verts[i]
            continue
        cut = min(max(level[queue[cnt // 2]], 1), depth - 1)
        n_a = n_b = n_s = 0
        for i in range(cnt):  # A: below the cut, and cut vertices that touch nothing above
            v = queue[i]
            if level[v] < cut:
                scratch[s + n_a] = v
                n_a += 1
            elif level[v] == cut:
                above = False
                for k in range(indptr[v], indptr[v + 1]):
                    w = indices[k]
                    if member[w] == tag and seen[w] == stamp and level[w] == cut + 1:
                        above = True
                        break
                if above:
                    n_s += 1
                    scratch[e - n_s] = v
                else:
                    scratch[s + n_a] = v
                    n_a += 1
        for i in range(cnt):  # B: above the cut
            v = queue[i]
            if level[v] > cut:
                scratch[s + n_a + n_b] = v
                n_b += 1
        for i in range(s, e):  # B: not reached (another component of this part)
            v = verts[i]
            if seen[v] != stamp:
                scratch[s + n_a + n_b] = v
                n_b += 1
        for i in range(s, e):
            verts[i] = scratch[i]
        for i in range(n_s):  # the separator, last
            perm[o + n_a + n_b + i] = verts[s + n_a + n_b + i]
        start[top], end[top], out[top] = s, s + n_a, o
        start[top + 1], end[top + 1], out[top + 1] = s + n_a, s + n_a + n_b, o + n_a
        top += 2
    return perm


@kernel
def _symmetric_rows(
    indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, lower: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR of the full symmetric matrix from its lower triangle (``lower``) or from itself.

    With ``lower`` only the entries on or below the diagonal are read and each one below
    it is placed twice (i, j) and (j, i); otherwise the rows are copied. Two counting
    passes, no sort (rows come out with unsorted columns, which the solvers accept).
    """
    n = indptr.shape[0] - 1
    count = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if not lower:
                count[i + 1] += 1
            elif j < i:
                count[i + 1] += 1
                count[j + 1] += 1
            elif j == i:
                count[i + 1] += 1
    for i in range(n):
        count[i + 1] += count[i]
    out_ptr = count.copy()
    out_idx = np.empty(count[n], dtype=np.int64)
    out_val = np.empty(count[n])
    for i in range(n):
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if not lower or j == i:
                out_idx[count[i]], out_val[count[i]] = j, data[k]
                count[i] += 1
            elif j < i:
                out_idx[count[i]], out_val[count[i]] = j, data[k]
                count[i] += 1
                out_idx[count[j]], out_val[count[j]] = i, data[k]
                count[j] += 1
    return out_ptr, out_idx, out_val


@kernel
def _permuted_rows(
    indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, rank: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR of ``P A Pᵀ`` (row and column i of ``A`` become ``rank[i]``), by counting."""
    n = indptr.shape[0] - 1
    out_ptr = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        out_ptr[rank[i] + 1] = indptr[i + 1] - indptr[i]
    for i in range(n):
        out_ptr[i + 1] += out_ptr[i]
    out_idx = np.empty(indptr[n], dtype=np.int64)
    out_val = np.empty(indptr[n])
    for i in range(n):
        at = out_ptr[rank[i]]
        for k in range(indptr[i], indptr[i + 1]):
            out_idx[at], out_val[at] = rank[indices[k]], data[k]
            at += 1
    return out_ptr, out_idx, out_val


#: parts of at most this many unknowns are not dissected further (measured on icosphere
#: Laplacians at 10k unknowns: 48 leaves 9 % less fill than 64 and 20 % less than 200, and
#: SuperLU factors ~10 % faster; smaller leaves gain little more)
ND_LEAF = 48
#: searches from the farthest vertex found, at most, when looking for a part's
#: pseudo-peripheral root (each only while the search deepens)
ND_RESTARTS = 2


def nested_dissection(a: sp.csr_matrix) -> np.ndarray:
    """A fill-reducing nested-dissection order of a symmetric matrix, from its pattern alone.

    The order rigkit's own Cholesky and SciPy's SuperLU factor with (:class:`SPDSolver`,
    ``"rigkit"`` and ``"scipy"`` backends): on mesh Laplacians it gives a quarter less fill
    than COLAMD, and SuperLU factors about twice as fast in it.

    Parameters
    ----------
    a : scipy.sparse.csr_matrix
        (n, n) with a symmetric pattern (both triangles stored).

    Returns
    -------
    numpy.ndarray
        (n,) int64 permutation: eliminate row ``perm[0]`` first.

    Examples
    --------
    A path of 200 vertices is cut in its middle: the middle vertex goes last.

    >>> import scipy.sparse as sp
    >>> path = sp.diags([np.ones(199), np.ones(199)], [-1, 1], format="csr")
    >>> perm = nested_dissection(path)
    >>> sorted(perm.tolist()) == list(range(200)), int(perm[-1]) in (99, 100)
    (True, True)
    """
    a = sp.csr_matrix(a)
    return _nested_dissection(a.indptr.astype(np.int64), a.indices.astype(np.int64), ND_LEAF, ND_RESTARTS)


class SPDSolver:
    """Factorization of a sparse symmetric positive-definite matrix ``A`` (n, n).

    ``SPDSolver(A).solve(b)`` solves ``A x = b`` for ``b`` of shape (n,) or (n, k); the
    factorization happens once, in the constructor. Symmetry and definiteness are
    assumed, not checked (checking costs as much as a factorization): the Cholesky
    backends (cholespy, rigkit) raise :class:`SolverError` for a matrix that is not
    positive definite; SuperLU factors any nonsingular matrix. An exactly singular matrix
    raises :class:`SolverError` with every backend, and a solve that produces non-finite
    values raises it too, so no NaN escapes.

    Parameters
    ----------
    A : array_like or scipy.sparse matrix
        (n, n) symmetric positive definite.
    backend : {"auto", "cholespy", "rigkit", "scipy"}, optional
        Default: the ``RIGKIT_SPD_BACKEND`` environment variable, else ``"auto"``
        (what ``solves`` asks for).
    lower : bool, optional
        ``A`` holds only its lower triangle (diagonal included; anything above it is
        ignored): half the entries to build and hand over, which is all CHOLMOD reads anyway.
    solves : {"many", "one"}, optional
        What ``"auto"`` optimizes for: ``"many"`` (default) takes cholespy, whose solves
        are 1.2–2.5× faster (rigkit's own where cholespy is not installed); ``"one"`` (a
        single :meth:`solve`, e.g. weights computed once) takes rigkit's own, whose
        factorization is 4× faster (module docstring).

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> solver = SPDSolver(sp.csr_matrix([[4.0, 1.0], [1.0, 3.0]]))
    >>> solver.solve([1.0, 2.0]).round(12).tolist()
    [0.090909090909, 0.636363636364]
    """

    def __init__(self, A: Any, *, backend: Backend | None = None, lower: bool = False, solves: Solves = "many") -> None:
        if backend is None:
            backend = os.environ.get("RIGKIT_SPD_BACKEND", "auto")  # type: ignore[assignment]
        if backend not in ("auto", "cholespy", "rigkit", "scipy"):
            raise InputError(f"backend must be 'auto', 'cholespy', 'rigkit' or 'scipy', got {backend!r}")
        if solves not in ("many", "one"):
            raise InputError(f"solves must be 'many' or 'one', got {solves!r}")
        a = sp.csr_matrix(A, dtype=np.float64)
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise InputError(f"SPDSolver needs a square matrix, got shape {a.shape}")
        if not np.isfinite(a.data).all():
            raise InputError("SPDSolver matrix has non-finite entries")
        self.n = a.shape[0]
        self._factor: Any = None
        self._perm: np.ndarray | None = None  # the factor's numbering (None only for n = 0)
        chol: Any = _cholespy() if backend == "cholespy" or (backend == "auto" and solves == "many") else None
        if backend == "cholespy" and chol is None:
            raise InputError("backend 'cholespy' requested but cholespy is not installed (pip install cholespy)")
        if backend == "auto":  # CHOLMOD's solves are the fastest; rigkit's factorization is
            backend = "cholespy" if chol is not None else "rigkit"
        self.backend: str = backend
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
            # the full symmetric matrix, its dissection order, and the matrix in that order:
            # symmetric, so its CSR arrays are its CSC arrays too (what both factor)
            ptr, idx, val = _symmetric_rows(a.indptr.astype(np.int64), a.indices.astype(np.int64), a.data, lower)
            self._perm = _nested_dissection(ptr, idx, ND_LEAF, ND_RESTARTS)
            self._rank = np.empty(self.n, dtype=np.int64)
            self._rank[self._perm] = np.arange(self.n)
            p_ptr, p_idx, p_val = _permuted_rows(ptr, idx, val, self._rank)
            if self.backend == "rigkit":
                self._factor = SupernodalCholesky(p_ptr, p_idx, p_val)
            else:
                permuted = sp.csc_matrix((p_val, p_idx, p_ptr), shape=a.shape)
                try:
                    # the matrix comes in the dissection's order, kept (NATURAL); diagonal
                    # pivots are stable for SPD matrices
                    self._factor = splu(
                        permuted, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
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
            (n,) int64 permutation.

        Examples
        --------
        >>> import scipy.sparse as sp
        >>> sorted(SPDSolver(sp.identity(3, format="csr")).order.tolist())
        [0, 1, 2]
        """
        return np.arange(self.n) if self._perm is None else self._perm

    def solve_ordered(self, b: np.ndarray, out: np.ndarray, *, check_finite: bool = True) -> np.ndarray:
        """Solve ``A x = b`` with ``b`` and ``x`` in the numbering of :attr:`order`.

        Parameters
        ----------
        b : numpy.ndarray
            (n, k) C-contiguous float64: row i holds row ``order[i]`` of the right-hand side.
        out : numpy.ndarray
            (n, k) C-contiguous float64, receives ``x`` in the same numbering.
        check_finite : bool, optional
            Raise if ``x`` is not finite (default). ``False`` leaves that check to a
            caller that reads every value of ``x`` anyway (saving one pass over it): such
            a caller must then not let a non-finite value out.

        Returns
        -------
        numpy.ndarray
            ``out``.

        Raises
        ------
        SolverError
            If the solution is not finite (a singular or indefinite ``A``) and
            ``check_finite`` is set.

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
        elif self.backend == "rigkit":
            self._factor.solve_into(b, out)
        else:
            out[...] = self._factor.solve(np.asfortranarray(b))
        if check_finite and not np.isfinite(out).all():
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
