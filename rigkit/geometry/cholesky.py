"""Supernodal sparse Cholesky ``A = L Lᵀ`` of a symmetric positive-definite matrix, compiled.

:class:`SupernodalCholesky` factors a matrix given in the order it is to be eliminated in
(:func:`rigkit.geometry.linsolve.nested_dissection` gives a fill-reducing one): the
symbolic analysis (elimination tree, column counts, relaxed supernodes and their row
sets) and the numeric factorization are compiled kernels; the factor is immutable
and :meth:`SupernodalCholesky.solve_into` solves for any number of right-hand sides.

It is :class:`~rigkit.geometry.linsolve.SPDSolver`'s ``"rigkit"`` backend, which factors a
system that is solved once (harmonic weights computed once): SciPy's SuperLU, which it
replaces there, computes both ``L`` and ``U = D Lᵀ`` of a symmetric matrix, twice the work
of a Cholesky factor.

The method (left-looking supernodal, as CHOLMOD's):

- **Symbolic.** The elimination tree (Liu's algorithm, with path compression), the column
  counts of ``L`` from each row's subtree (``ereach``, ``O(|L|)``), then each supernode's
  rows as the union of its columns of ``A`` and its children's rows: no column pattern of
  ``L`` is stored.
- **Relaxed supernodes.** A column whose parent in the tree is the next column and whose
  pattern is the parent's plus itself starts or grows a supernode (a dense block); a
  chain of columns is merged even when the patterns differ while the block is at most
  :data:`RELAX_ALWAYS` columns wide, or holds no more than :data:`RELAX_ZEROS` of
  explicit zeros (less for wider blocks): on mesh Laplacians most fundamental supernodes
  are a single column, and dense blocks are what makes the updates fast.
- **Numeric.** Supernodes in order: each one's columns of ``A`` are scattered into its
  block, every earlier supernode with rows in its columns subtracts its update (a dense
  product of two row ranges of its block, then one scatter through the block's row map),
  and the block is factored in place (Cholesky of the diagonal block, the rows below
  divided by it). Each earlier supernode waits in a list of the supernode its next rows
  fall in, so finding the updates costs nothing beyond them.

A matrix that is not positive definite (a pivot that is not positive, or not finite)
raises :class:`~rigkit.errors.SolverError` naming the column.

Block layout: supernode ``s`` covers columns ``starts[s]:starts[s+1]`` (width ``w``); its
rows are ``rows[row_ptr[s]:row_ptr[s+1]]`` (``ld`` of them: its own ``w`` columns, then
the rows below, increasing); its block ``values[val_ptr[s]:val_ptr[s+1]]`` is column-major
``ld × w`` and holds ``L`` at those rows (zeros above the diagonal and where the relaxation
added them).
"""

from __future__ import annotations

import math
import os

import numpy as np

from rigkit.errors import InputError, SolverError
from rigkit.jit import kernel

__all__ = ["RELAX_ALWAYS", "RELAX_ZEROS", "SupernodalCholesky"]

#: a chain of columns is merged into one supernode while it is at most this wide
RELAX_ALWAYS = 8
#: the most explicit zeros a wider merged supernode may hold, as a fraction of its stored
#: values, up to 16 columns; an eighth of it up to 48 columns and a sixteenth beyond. On
#: icosphere Laplacians (9,244 and 36,924 unknowns) the factorization's time stays within
#: the noise (±5 %) for RELAX_ALWAYS 4–32 and RELAX_ZEROS 0.2–0.5; wider relaxation stores
#: more (32 columns: 40 % more values) and slows the solve by as much
RELAX_ZEROS = 0.35


@kernel
def _elimination_tree(indptr: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Parent of each column in the elimination tree (−1 for a root), from the rows' entries left of the diagonal."""
    n = indptr.shape[0] - 1
    parent = np.full(n, -1, dtype=np.int64)
    ancestor = np.full(n, -1, dtype=np.int64)
    for k in range(n):
        for p in range(indptr[k], indptr[k + 1]):
            i = indices[p]
            while i != -1 and i < k:  # climb from i to its root so far, pointing the path at k
                up = ancestor[i]
                ancestor[i] = k
                if up == -1:
                    parent[i] = k
                i = up
    return parent


@kernel
def _column_counts(indptr: np.ndarray, indices: np.ndarray, parent: np.ndarray) -> np.ndarray:
    """Entries of each column of ``L``, its diagonal included, as ``ptr`` (n + 1,) of a CSC pattern.

    Row ``k`` of ``L`` is the set of tree nodes met climbing from each ``i < k`` with
    ``A[k, i] ≠ 0`` up to ``k`` (its row subtree); each node met counts one entry.
    """
    n = indptr.shape[0] - 1
    mark = np.full(n, -1, dtype=np.int64)
    ptr = np.zeros(n + 1, dtype=np.int64)
    for k in range(n):
        mark[k] = k
        ptr[k + 1] += 1
        for p in range(indptr[k], indptr[k + 1]):
            j = indices[p]
            if j < k:
                while mark[j] != k:
                    ptr[j + 1] += 1
                    mark[j] = k
                    j = parent[j]
    for j in range(n):
        ptr[j + 1] += ptr[j]
    return ptr


@kernel
def _supernodes(ptr: np.ndarray, parent: np.ndarray, zeros: float, always: int) -> np.ndarray:
    """First column of each relaxed supernode, and ``n`` last.

    Column ``j`` joins the supernode of columns ``c0 … j−1`` when ``j`` is the parent of
    ``j−1`` and either their patterns nest exactly (fundamental), or the merged block stays
    narrow or sparse enough (``always``, ``zeros``).
    """
    n = ptr.shape[0] - 1
    starts = np.empty(n + 1, dtype=np.int64)
    ns = 0
    c0 = 0
    actual = 0  # entries of L in the supernode being grown
    for j in range(n + 1):
        if j < n and j > c0 and parent[j - 1] == j:
            below = ptr[j + 1] - ptr[j] - 1  # rows of column j below its diagonal
            w = j + 1 - c0
            merged_stored = w * (w + 1) // 2 + w * below
            merged_actual = actual + below + 1
            keep = ptr[j] - ptr[j - 1] == below + 2  # fundamental: j−1's pattern is j's plus j−1
            if not keep:
                limit = zeros if w <= 16 else (zeros / 8.0 if w <= 48 else zeros / 16.0)
                keep = w <= always or 1.0 - merged_actual / merged_stored <= limit
            if keep:
                actual = merged_actual
                continue
        if j > 0:
            starts[ns] = c0
            ns += 1
        c0 = j
        if j < n:
            actual = ptr[j + 1] - ptr[j]
    starts[ns] = n
    return starts[: ns + 1].copy()


@kernel
def _sort(a: np.ndarray, lo: int, hi: int) -> None:
    """Sort ``a[lo:hi]`` in place: Shell's sort with Ciura's gaps (numba's ``np.sort`` takes seconds to compile)."""
    gaps = (701, 301, 132, 57, 23, 10, 4, 1)
    for gap in gaps:
        for i in range(lo + gap, hi):
            v = a[i]
            j = i
            while j - gap >= lo and a[j - gap] > v:
                a[j] = a[j - gap]
                j -= gap
            a[j] = v


@kernel
def _take_row(rows: np.ndarray, mark: np.ndarray, s: int, r: int, at: int, end: int) -> int:
    """Row ``r`` into supernode ``s``'s rows at ``at`` unless they have it: the next free place, −1 when full."""
    if mark[r] == s:
        return at
    if at == end:
        return -1
    mark[r] = s
    rows[at] = r
    return at + 1


@kernel
def _layout(
    a_ptr: np.ndarray, a_idx: np.ndarray, parent: np.ndarray, ptr: np.ndarray, starts: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Each supernode's rows (its columns, then the rows below, increasing), block offsets, and −1.

    The rows below supernode ``s`` are those of its columns of ``A`` and of its children
    in the supernodal tree that lie past its last column (no column pattern of ``L`` is
    built); their count is the last column's, from the column counts ``ptr``. The two
    agree by construction; the last value is a supernode where they do not (checked before
    each write, so that a fault would be reported, not written past the array).
    """
    n = a_ptr.shape[0] - 1
    ns = starts.shape[0] - 1
    owner = np.empty(n, dtype=np.int64)
    row_ptr = np.zeros(ns + 1, dtype=np.int64)
    val_ptr = np.zeros(ns + 1, dtype=np.int64)
    for s in range(ns):
        c0, c1 = starts[s], starts[s + 1]
        owner[c0:c1] = s
        w = c1 - c0
        ld = w + ptr[c1] - ptr[c1 - 1] - 1
        row_ptr[s + 1] = row_ptr[s] + ld
        val_ptr[s + 1] = val_ptr[s] + ld * w
    first_child = np.full(ns, -1, dtype=np.int64)
    sibling = np.full(ns, -1, dtype=np.int64)
    for t in range(ns - 1, -1, -1):
        up = parent[starts[t + 1] - 1]
        if up != -1:
            sibling[t] = first_child[owner[up]]
            first_child[owner[up]] = t
    rows = np.empty(row_ptr[ns], dtype=np.int64)
    mark = np.full(n, -1, dtype=np.int64)
    for s in range(ns):
        c0, c1 = starts[s], starts[s + 1]
        at = row_ptr[s]
        for j in range(c0, c1):
            rows[at] = j
            at += 1
        below = at
        end = row_ptr[s + 1]
        for j in range(c0, c1):
            for p in range(a_ptr[j], a_ptr[j + 1]):
                if a_idx[p] >= c1:
                    at = _take_row(rows, mark, s, a_idx[p], at, end)
                    if at < 0:
                        return row_ptr, rows, val_ptr, s
        t = first_child[s]
        while t != -1:
            for p in range(row_ptr[t] + starts[t + 1] - starts[t], row_ptr[t + 1]):
                if rows[p] >= c1:
                    at = _take_row(rows, mark, s, rows[p], at, end)
                    if at < 0:
                        return row_ptr, rows, val_ptr, s
            t = sibling[t]
        if at != end:
            return row_ptr, rows, val_ptr, s
        _sort(rows, below, at)
    return row_ptr, rows, val_ptr, -1


@kernel
def _factor(
    a_ptr: np.ndarray,
    a_idx: np.ndarray,
    a_val: np.ndarray,
    starts: np.ndarray,
    row_ptr: np.ndarray,
    rows: np.ndarray,
    val_ptr: np.ndarray,
    values: np.ndarray,
) -> int:
    """Fill ``values`` with ``L``; −1 when done, else the column whose pivot is not positive.

    ``a_*``: CSR of the symmetric matrix, both triangles (row ``j``'s entries right of the
    diagonal are column ``j``'s below it).
    """
    n = a_ptr.shape[0] - 1
    ns = starts.shape[0] - 1
    owner = np.empty(n, dtype=np.int64)  # column → its supernode
    widest = 0
    for s in range(ns):
        owner[starts[s] : starts[s + 1]] = s
        widest = max(widest, (row_ptr[s + 1] - row_ptr[s]) * (starts[s + 1] - starts[s]))
    local = np.empty(n, dtype=np.int64)  # row → its place in the current supernode's rows
    where = np.empty(n, dtype=np.int64)  # an updating supernode's rows → their places
    head = np.full(ns, -1, dtype=np.int64)  # supernodes waiting to update supernode s
    link = np.full(ns, -1, dtype=np.int64)
    next_row = np.zeros(ns, dtype=np.int64)  # first of a waiting supernode's rows not yet used
    update = np.empty(max(widest, 1))
    values[:] = 0.0
    for s in range(ns):
        c0, c1 = starts[s], starts[s + 1]
        w = c1 - c0
        r0 = row_ptr[s]
        ld = row_ptr[s + 1] - r0
        base = val_ptr[s]
        for t in range(ld):
            local[rows[r0 + t]] = t
        for jj in range(w):
            j = c0 + jj
            col = base + jj * ld
            for p in range(a_ptr[j], a_ptr[j + 1]):
                r = a_idx[p]
                if r >= j:
                    values[col + local[r]] += a_val[p]
        d = head[s]
        while d != -1:
            after = link[d]
            dr0 = row_ptr[d]
            dld = row_ptr[d + 1] - dr0
            dw = starts[d + 1] - starts[d]
            dbase = val_ptr[d]
            p0 = next_row[d]
            p1 = p0
            while p1 < dld and rows[dr0 + p1] < c1:
                p1 += 1
            pc, q = p1 - p0, dld - p0
            # update (q × pc, column-major): rows p0: of d times rows p0:p1, transposed;
            # four of its columns per sweep, so each column of d is read once for four
            for t in range(pc * q):
                update[t] = 0.0
            for j0 in range(0, pc, 4):
                if j0 + 4 <= pc:
                    u0 = update[j0 * q : (j0 + 1) * q]
                    u1 = update[(j0 + 1) * q : (j0 + 2) * q]
                    u2 = update[(j0 + 2) * q : (j0 + 3) * q]
                    u3 = update[(j0 + 3) * q : (j0 + 4) * q]
                    for k in range(dw):
                        col = dbase + k * dld + p0
                        f0, f1 = values[col + j0], values[col + j0 + 1]
                        f2, f3 = values[col + j0 + 2], values[col + j0 + 3]
                        if f0 == 0.0 and f1 == 0.0 and f2 == 0.0 and f3 == 0.0:
                            continue
                        v = values[col : col + q]
                        for ii in range(j0, q):
                            x = v[ii]
                            u0[ii] += x * f0
                            u1[ii] += x * f1
                            u2[ii] += x * f2
                            u3[ii] += x * f3
                else:
                    for jj in range(j0, pc):
                        u0 = update[jj * q : (jj + 1) * q]
                        for k in range(dw):
                            col = dbase + k * dld + p0
                            f0 = values[col + jj]
                            if f0 != 0.0:
                                v = values[col : col + q]
                                for ii in range(jj, q):
                                    u0[ii] += v[ii] * f0
            for ii in range(q):
                where[ii] = local[rows[dr0 + p0 + ii]]
            for jj in range(pc):
                tcol = base + (rows[dr0 + p0 + jj] - c0) * ld
                u = jj * q
                for ii in range(jj, q):
                    values[tcol + where[ii]] -= update[u + ii]
            next_row[d] = p1
            if p1 < dld:  # on to the supernode of its next row
                t = owner[rows[dr0 + p1]]
                link[d] = head[t]
                head[t] = d
            d = after
        for jj in range(w):  # the block itself, column by column, four earlier columns per sweep
            colj = base + jj * ld
            y = values[colj + jj : colj + ld]
            k = 0
            while k + 4 <= jj:
                ck = base + k * ld + jj
                f0, f1, f2, f3 = values[ck], values[ck + ld], values[ck + 2 * ld], values[ck + 3 * ld]
                a0 = values[ck : ck + ld - jj]
                a1 = values[ck + ld : ck + 2 * ld - jj]
                a2 = values[ck + 2 * ld : ck + 3 * ld - jj]
                a3 = values[ck + 3 * ld : ck + 4 * ld - jj]
                for ii in range(ld - jj):
                    y[ii] -= a0[ii] * f0 + a1[ii] * f1 + a2[ii] * f2 + a3[ii] * f3
                k += 4
            while k < jj:
                ck = base + k * ld + jj
                f0 = values[ck]
                if f0 != 0.0:
                    a0 = values[ck : ck + ld - jj]
                    for ii in range(ld - jj):
                        y[ii] -= a0[ii] * f0
                k += 1
            pivot = values[colj + jj]
            if not (pivot > 0.0) or not (pivot < np.inf):
                return c0 + jj
            pivot = math.sqrt(pivot)
            values[colj + jj] = pivot
            inv = 1.0 / pivot
            for ii in range(jj + 1, ld):
                values[colj + ii] *= inv
        if ld > w:
            next_row[s] = w
            t = owner[rows[r0 + w]]
            link[s] = head[t]
            head[t] = s
    return -1


@kernel
def _forward(
    x0: np.ndarray, x1: np.ndarray, c0: int, w: int, ld: int, base: int, values: np.ndarray,
    rows: np.ndarray, r0: int, g0: np.ndarray, g1: np.ndarray,
) -> None:  # fmt: skip
    """One block of ``L y = b`` for two columns."""
    m = ld - w
    for i in range(m):
        g0[i] = 0.0
        g1[i] = 0.0
    for jj in range(w):
        col = base + jj * ld
        d = values[col + jj]
        a = x0[c0 + jj] / d
        b = x1[c0 + jj] / d
        x0[c0 + jj] = a
        x1[c0 + jj] = b
        if a == 0.0 and b == 0.0:
            continue
        tri = values[col + jj + 1 : col + w]
        y0 = x0[c0 + jj + 1 : c0 + w]
        y1 = x1[c0 + jj + 1 : c0 + w]
        for ii in range(w - jj - 1):
            y0[ii] -= tri[ii] * a
            y1[ii] -= tri[ii] * b
        below = values[col + w : col + ld]
        for i in range(m):
            g0[i] += below[i] * a
            g1[i] += below[i] * b
    for i in range(m):
        r = rows[r0 + w + i]
        x0[r] -= g0[i]
        x1[r] -= g1[i]


@kernel
def _backward(
    x0: np.ndarray, x1: np.ndarray, c0: int, w: int, ld: int, base: int, values: np.ndarray,
    rows: np.ndarray, r0: int, g0: np.ndarray, g1: np.ndarray,
) -> None:  # fmt: skip
    """One block of ``Lᵀ x = y`` for two columns.

    The block's column below each diagonal entry is dotted with the solution at those
    rows (gathered once into ``g``, the block's own rows updated in it as they are
    solved): four partial sums per column, independent chains the processor overlaps (the
    sum's order is fixed, so the result does not depend on the compiler).
    """
    for t in range(w):
        g0[t] = x0[c0 + t]
        g1[t] = x1[c0 + t]
    for i in range(ld - w):
        r = rows[r0 + w + i]
        g0[w + i] = x0[r]
        g1[w + i] = x1[r]
    for jj in range(w - 1, -1, -1):
        col = base + jj * ld
        v = values[col + jj + 1 : col + ld]
        h0 = g0[jj + 1 : ld]
        h1 = g1[jj + 1 : ld]
        n = ld - jj - 1
        a0 = a1 = a2 = a3 = 0.0
        b0 = b1 = b2 = b3 = 0.0
        i = 0
        while i + 4 <= n:
            a0 += v[i] * h0[i]
            a1 += v[i + 1] * h0[i + 1]
            a2 += v[i + 2] * h0[i + 2]
            a3 += v[i + 3] * h0[i + 3]
            b0 += v[i] * h1[i]
            b1 += v[i + 1] * h1[i + 1]
            b2 += v[i + 2] * h1[i + 2]
            b3 += v[i + 3] * h1[i + 3]
            i += 4
        while i < n:
            a0 += v[i] * h0[i]
            b0 += v[i] * h1[i]
            i += 1
        d = values[col + jj]
        g0[jj] = (g0[jj] - ((a0 + a1) + (a2 + a3))) / d
        g1[jj] = (g1[jj] - ((b0 + b1) + (b2 + b3))) / d
    for t in range(w):
        x0[c0 + t] = g0[t]
        x1[c0 + t] = g1[t]


@kernel
def _solve_columns(
    starts: np.ndarray,
    row_ptr: np.ndarray,
    rows: np.ndarray,
    val_ptr: np.ndarray,
    values: np.ndarray,
    xt: np.ndarray,
    g0: np.ndarray,
    g1: np.ndarray,
) -> None:
    """``xt[c] ← (L Lᵀ)⁻¹ xt[c]`` in place for each row ``c`` of ``xt`` (2p, n); ``g0``, ``g1`` scratch (longest block).

    The columns go in pairs (a caller with an odd count adds a zero row), each block read
    from memory once per pass for all of them (the later pairs find it in cache). In the
    forward pass a pair whose values at the block's columns are all zero skips the block:
    they stay zero and update nothing, so a right-hand side that is non-zero only in the
    last rows costs one pass, not two.
    """
    ns = starts.shape[0] - 1
    pairs = xt.shape[0] // 2
    for s in range(ns):
        c0 = starts[s]
        w = starts[s + 1] - c0
        r0 = row_ptr[s]
        for p in range(pairs):
            x0 = xt[2 * p]
            x1 = xt[2 * p + 1]
            nonzero = False
            for jj in range(w):
                if x0[c0 + jj] != 0.0 or x1[c0 + jj] != 0.0:
                    nonzero = True
                    break
            if nonzero:
                _forward(x0, x1, c0, w, row_ptr[s + 1] - r0, val_ptr[s], values, rows, r0, g0, g1)
    for s in range(ns - 1, -1, -1):
        c0 = starts[s]
        w = starts[s + 1] - c0
        r0 = row_ptr[s]
        for p in range(pairs):
            _backward(xt[2 * p], xt[2 * p + 1], c0, w, row_ptr[s + 1] - r0, val_ptr[s], values, rows, r0, g0, g1)


def _memory_bytes() -> int:
    """Physical memory of the machine, or 0 where the system does not say."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return 0


class SupernodalCholesky:
    """``A = L Lᵀ`` of a sparse symmetric positive-definite matrix, eliminated in its given order.

    Built once (symbolic analysis and numeric factorization in the constructor), then
    :meth:`solve_into` solves ``A x = b``. Immutable.

    Parameters
    ----------
    indptr, indices, data : numpy.ndarray
        CSR of the (n, n) matrix with **both** triangles stored (a symmetric matrix's CSR is
        its CSC); columns within a row in any order, duplicates summed. Eliminated in the
        numbering given: permute the matrix into a fill-reducing order first.

    Raises
    ------
    SolverError
        If the matrix is not positive definite (a pivot is not positive), or its factor
        would not fit in the machine's memory.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> a = sp.csr_matrix([[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]])
    >>> f = SupernodalCholesky(a.indptr, a.indices, a.data)
    >>> x = f.solve_into(np.array([[1.0], [2.0], [3.0]]), np.empty((3, 1)))
    >>> bool(np.allclose(a @ x, [[1.0], [2.0], [3.0]]))
    True
    """

    def __init__(self, indptr: np.ndarray, indices: np.ndarray, data: np.ndarray) -> None:
        ptr = np.ascontiguousarray(indptr, dtype=np.int64)
        idx = np.ascontiguousarray(indices, dtype=np.int64)
        val = np.ascontiguousarray(data, dtype=np.float64)
        n = len(ptr) - 1
        if n < 0 or len(idx) != ptr[-1] or len(val) != len(idx):
            raise InputError(f"CSR arrays do not agree: indptr {ptr.shape}, indices {idx.shape}, data {val.shape}")
        if len(idx) and (idx.min() < 0 or idx.max() >= n):
            raise InputError(f"column indices must lie in [0, {n}), got {int(idx.min())}..{int(idx.max())}")
        # both triangles, as the symbolic analysis reads the lower and the factorization the
        # upper: a triangle alone would be factored as its diagonal (the values' symmetry is
        # assumed, as SPDSolver's is; the counts are checked, at a pass over the indices)
        rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(ptr))
        below, above = int(np.count_nonzero(idx < rows)), int(np.count_nonzero(idx > rows))
        if below != above:
            raise InputError(
                f"the matrix must be given with both triangles: {below} entries below the diagonal, {above} above"
            )
        self.n = n
        parent = _elimination_tree(ptr, idx)
        l_ptr = _column_counts(ptr, idx, parent)
        starts = _supernodes(l_ptr, parent, RELAX_ZEROS, RELAX_ALWAYS) if n else np.zeros(1, dtype=np.int64)
        row_ptr, rows, val_ptr, wrong = _layout(ptr, idx, parent, l_ptr, starts)
        if wrong >= 0:  # cannot happen for a symmetric pattern; reported, never solved with
            raise SolverError(
                f"sparse Cholesky analysis failed: supernode {wrong}'s rows disagree with its column counts"
            )
        stored = int(val_ptr[-1])
        memory = _memory_bytes()
        if memory and stored * 8 > memory:  # checked before the values are allocated
            raise SolverError(
                f"the Cholesky factor of this {n} × {n} matrix needs {stored * 8 / 2**30:.1f} GiB, "
                f"more than the machine's {memory / 2**30:.1f} GiB"
            )
        values = np.empty(stored)
        bad = _factor(ptr, idx, val, starts, row_ptr, rows, val_ptr, values)
        if bad >= 0:
            raise SolverError(
                f"sparse Cholesky factorization failed: pivot {bad} is not positive "
                "(the matrix is singular or not positive definite)"
            )
        self.nnz = int(l_ptr[-1])
        self._starts, self._row_ptr, self._rows, self._val_ptr, self._values = starts, row_ptr, rows, val_ptr, values
        for a in (starts, row_ptr, rows, val_ptr, values):
            a.setflags(write=False)

    def _scratch(self) -> np.ndarray:
        return np.empty(max(int(np.diff(self._row_ptr).max(initial=0)), 1))

    @property
    def supernodes(self) -> int:
        """Number of supernodes (dense blocks) of the factor."""
        return int(self._starts.size - 1)

    @property
    def stored(self) -> int:
        """Values stored in the blocks: ``L``'s entries, the relaxation's zeros and the blocks' upper triangles."""
        return int(self._values.size)

    def solve_into(self, b: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Solve ``A x = b`` into ``out``.

        Parameters
        ----------
        b : numpy.ndarray
            (n, k) float64 right-hand sides.
        out : numpy.ndarray
            (n, k) float64, C-contiguous; receives ``x`` (it may be ``b`` itself).

        Returns
        -------
        numpy.ndarray
            ``out``.

        Examples
        --------
        >>> import scipy.sparse as sp
        >>> a = sp.csr_matrix(np.diag([2.0, 4.0]))
        >>> SupernodalCholesky(a.indptr, a.indices, a.data).solve_into(np.ones((2, 2)), np.empty((2, 2))).tolist()
        [[0.5, 0.5], [0.25, 0.25]]
        """
        if b.ndim != 2 or b.shape[0] != self.n or out.shape != b.shape:
            raise InputError(
                f"right-hand side and output must both have shape ({self.n}, k), got {b.shape} and {out.shape}"
            )
        if not out.flags.c_contiguous or out.dtype != np.float64:
            raise InputError("output must be a C-contiguous float64 array")
        k = b.shape[1]
        xt = np.zeros((k + k % 2, self.n))  # one right-hand side per row (contiguous sweeps), in pairs
        xt[:k] = b.T
        g = self._scratch()
        _solve_columns(self._starts, self._row_ptr, self._rows, self._val_ptr, self._values, xt, g, np.empty_like(g))
        out[...] = xt[:k].T
        return out

    def __repr__(self) -> str:
        return f"SupernodalCholesky(n={self.n}, supernodes={self.supernodes}, nnz={self.nnz})"
