"""Spline-path deformation: a mesh follows a path of key motors (López Belón 2013, §III).

Each vertex i has a scalar λ_i ∈ [0, 1] (typically a harmonic field, paper §VIII) and is
moved by the motor of the path at its parameter,

    M_i = S(λ_i) = exp( Σ_j W_j(λ_i) log D_j ),   D_j = R_j R̃_j⁰,   p_i = M_i p⁰_i M̃_i,

with key motors R_j, their rest poses R_j⁰ and a basis W (:mod:`skins.bases`). This is
:class:`~skins.weighted.WeightedDeformer` with weights W_j(λ_i), which provides the exact
path. Blending the *relative* motors D_j (DESIGN.md §1) makes the rest pose exactly the
identity, a global rigid motion of all keys exactly that motion, and, since W(0) = e_0
and W(1) = e_{K−1} for every basis here, the vertices with λ = 0 / 1 move rigidly with the
first / last key. The relative logs are unwrapped between neighbouring keys
(:func:`skins.fit.unwrap_logs`), so a path that turns by more than π between two keys is
followed the way it turns rather than folded back to the principal branch.

Fast path (the default for :meth:`SplinePathDeformer.pose`). A vertex's motor depends only
on its scalar λ, so the path is tabulated as 3×4 matrices M(λ_g) on a grid of λ and each
vertex is moved by the linear interpolation between the two nodes of its cell:
p̂ = [(1 − τ) M_g + τ M_{g+1}] x̂ with x̂ = (x, 1), τ the vertex's position in its cell.
Per frame that is one exp per grid node and one 3×8 gather-and-contract per vertex
(``[M_g | M_{g+1} − M_g] · (x, 1, τx, τ)``, the 8-vector precomputed at bind).

Accuracy. Interpolating the matrix is interpolating the vertex's trajectory
p(λ) = M(λ) x̂ linearly, so on a cell of width h the error is
|p̂ − p| ≤ h²/8 · max_cell |p''(λ)| (the linear-interpolation remainder). The grid has a
node at every breakpoint of the basis, so p is analytic inside each cell. |p''| is bounded
through the matrix: |M'' x̂| ≤ ‖R''‖_F · |x − c| + |(M ĉ)''| (c the bounding-box centre,
ĉ = (c, 1)), and the second derivatives are estimated per cell by the second differences
of the tabulated matrices (Δ²f = h² f''(ξ), ξ within one cell of it), with r the largest
|x − c| of the vertices actually in the cell. The reported bound is twice that estimate
(:attr:`SplinePathDeformer.last_error_bound`). When a pose's bound exceeds
``tol × bbox diagonal`` the grid is refined (h scales as the square root of the error)
and rebuilt, once for that pose; the grid only grows, so later poses reuse it. If even the
largest grid cannot meet the tolerance the frame is computed by the exact path.

Normals (:meth:`SplinePathDeformer.pose_normals`): with ``faces`` bound, the area-weighted
normals of the posed mesh (:func:`rigkit.mesh.vertex_normals`) — exactly the posed
surface's. Without faces, the rest normals rotated by each vertex's motor — cheap (the
viewer's choice) and exact where the deformation is locally rigid (handles, a uniform
bend), but it ignores the shear of a twist and the stretch of a varying translation.
"""

from __future__ import annotations

import numpy as np

from rigkit.errors import InputError, MeshError
from rigkit.motor import Motor, as_motor, exp_apply

from .bases import Basis, _check_lambda, bspline
from .fit import unwrap_logs
from .weighted import WeightedDeformer

__all__ = ["SplinePathDeformer"]

_SAFETY = 2.0
_MAX_CELLS = 1 << 16
_MIN_CELLS_PER_SPAN = 2


class SplinePathDeformer:
    """Deform a mesh along a spline path of K key motors (see the module docstring).

    Build with :meth:`bind`; pose per frame with :meth:`pose` (fast tabulated path) or
    ``pose(..., exact=True)`` (per-vertex exp). Positions are float64.
    """

    def __init__(self, rest_points, lam, rest_key_motors, basis: Basis | None = None, *,
                 faces=None, rest_normals=None, tol: float = 5e-7, cells: int = 1024):
        rest = as_motor(rest_key_motors)
        if rest.ndim != 1 or len(rest) < 2:
            raise InputError(f"rest_key_motors must be a batch of K >= 2 motors, got shape {rest.shape}")
        k = len(rest)
        if basis is None:
            basis = bspline(k, min(3, k - 1))
        if not isinstance(basis, Basis):
            raise InputError(f"basis must be a skins.bases.Basis, got {type(basis).__name__}")
        if len(basis) != k:
            raise InputError(f"basis {basis} has {len(basis)} functions for {k} key motors")
        p = np.asarray(rest_points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise MeshError(f"rest_points: expected shape (V, 3), got {p.shape}")
        lam = np.asarray(lam, dtype=np.float64)
        if lam.shape != (len(p),):
            raise InputError(f"lam: expected one value per vertex, shape ({len(p)},), got {lam.shape}")
        lam = _check_lambda(lam)
        if not (isinstance(tol, (int, float)) and tol > 0):
            raise InputError(f"tol must be a positive number, got {tol!r}")
        self._basis = basis
        self._lam = lam
        self._lam.setflags(write=False)
        self._weighted = WeightedDeformer.bind(p, basis(lam), rest, faces=faces,
                                               rest_normals=rest_normals)
        lo, hi = (p.min(axis=0), p.max(axis=0)) if len(p) else (np.zeros(3), np.zeros(3))
        self._center = 0.5 * (lo + hi)
        self._diag = float(np.linalg.norm(hi - lo))
        self._tol = float(tol)
        self._last_bound = 0.0
        self._build_grid(max(int(cells), 1))

    @classmethod
    def bind(cls, rest_points, lam, rest_key_motors, basis: Basis | None = None, *,
             faces=None, rest_normals=None, tol: float = 5e-7, cells: int = 1024) -> SplinePathDeformer:
        """Bind rest vertices (V, 3) with parameters ``lam`` (V,) to K rest key motors.

        ``basis``: any :class:`~skins.bases.Basis` with K functions (default: cubic
        clamped-uniform B-spline, lower degree for K < 4). ``faces`` / ``rest_normals``:
        how :meth:`pose_normals` gets normals (module docstring). ``tol``: the fast path's
        error bound as a fraction of the bounding-box diagonal. ``cells``: initial number of
        grid cells on [0, 1] (refined on demand).
        """
        return cls(rest_points, lam, rest_key_motors, basis, faces=faces,
                   rest_normals=rest_normals, tol=tol, cells=cells)

    # ------------------------------------------------------------------ properties
    @property
    def basis(self) -> Basis:
        return self._basis

    @property
    def lam(self) -> np.ndarray:
        return self._lam

    @property
    def rest_points(self) -> np.ndarray:
        return self._weighted.rest_points

    @property
    def rest_key_motors(self) -> Motor:
        return self._weighted.rest_motors

    @property
    def weighted(self) -> WeightedDeformer:
        """The underlying per-vertex weighted deformer (weights W_j(λ_i))."""
        return self._weighted

    @property
    def grid(self) -> np.ndarray:
        """The λ nodes of the fast path's table (breakpoints of the basis included)."""
        return self._nodes

    @property
    def last_error_bound(self) -> float:
        """Error bound (absolute, in mesh units) of the last fast :meth:`pose`."""
        return self._last_bound

    @property
    def tolerance(self) -> float:
        """The fast path's target bound in mesh units (``tol`` × bounding-box diagonal)."""
        return self._tol * self._diag

    # ------------------------------------------------------------------ posing
    def relative_logs(self, key_motors) -> np.ndarray:
        """log D_j, D_j = R_j R̃_j⁰, unwrapped between neighbouring keys: (K, 6)."""
        return unwrap_logs(self._weighted.relative_logs(key_motors))

    def path(self, key_motors, lam) -> Motor:
        """The relative path motor S(λ) = exp(Σ_j W_j(λ) log D_j) at parameters ``lam``."""
        return Motor.exp(self._basis(lam) @ self.relative_logs(key_motors))

    def vertex_logs(self, key_motors) -> np.ndarray:
        """Σ_j W_j(λ_i) log D_j for every vertex: (V, 6)."""
        return self._weighted.blend_logs(self.relative_logs(key_motors))

    def vertex_motors(self, key_motors) -> Motor:
        """Each vertex's motor M_i = S(λ_i), shape (V,)."""
        return Motor.exp(self.vertex_logs(key_motors))

    def pose(self, key_motors, *, exact: bool = False) -> np.ndarray:
        """Posed vertex positions (V, 3) for posed key motors (K,).

        ``exact=True``: per-vertex exp of the blended log (the reference). Otherwise the
        tabulated fast path, within :attr:`last_error_bound` ≤ :attr:`tolerance` of it.
        """
        logs = self.relative_logs(key_motors)
        if exact:
            return exp_apply(self._weighted.blend_logs(logs), self.rest_points)
        table = self._table(logs)
        if table is None:
            return exp_apply(self._weighted.blend_logs(logs), self.rest_points)
        return np.einsum("vij,vj->vi", table[self._cell], self._u)

    def error_bound(self, key_motors) -> float:
        """The fast path's error bound (mesh units) at this pose on the current grid."""
        mats = self._matrices(self.relative_logs(key_motors))
        return self._bound(mats)

    def pose_normals(self, key_motors, points=None, *, exact: bool = False) -> np.ndarray:
        """Unit vertex normals (V, 3) of the posed mesh (how: module docstring).

        ``points``: the positions from :meth:`pose` at the same key motors, if at hand
        (saves posing twice when normals come from faces).
        """
        w = self._weighted
        if w._faces is not None:
            from rigkit.mesh import vertex_normals
            pts = self.pose(key_motors, exact=exact) if points is None else np.asarray(points, np.float64)
            return vertex_normals(pts, w._faces)
        if w._rest_normals is None:
            raise InputError("pose_normals: bind with faces or rest_normals to get normals")
        logs = self.relative_logs(key_motors)
        table = None if exact else self._table(logs)
        if table is None:
            b = w.blend_logs(logs)
            b[:, 3:] = 0.0  # exp of the rotational part is the rotation part of exp(b)
            n = exp_apply(b, w._rest_normals)
        else:
            rot = np.concatenate([table[:, :, 0:3], table[:, :, 4:7]], axis=2)  # [R_g | ΔR_g]
            nt = w._rest_normals * self._tau[:, None]
            n = np.einsum("vij,vj->vi", rot[self._cell], np.concatenate([w._rest_normals, nt], axis=1))
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)

    # ------------------------------------------------------------------ fast path
    def _build_grid(self, cells: int) -> None:
        brk = self._basis.breakpoints
        widths = np.diff(brk)
        per = np.maximum(np.ceil(widths * cells).astype(int), _MIN_CELLS_PER_SPAN)
        nodes = [brk[:1]]
        for a, b, m in zip(brk[:-1], brk[1:], per):
            nodes.append(np.linspace(a, b, m + 1)[1:])
        nodes = np.concatenate(nodes)
        nodes[-1] = 1.0
        self._nodes = nodes
        self._node_weights = self._basis(nodes)  # (G, K)
        n_cells = len(nodes) - 1
        cell = np.clip(np.searchsorted(nodes, self._lam, side="right") - 1, 0, n_cells - 1)
        tau = (self._lam - nodes[cell]) / (nodes[cell + 1] - nodes[cell])
        x = self.rest_points
        self._cell = cell
        self._tau = tau
        xh = np.concatenate([x, np.ones((len(x), 1))], axis=1)
        self._u = np.concatenate([xh, xh * tau[:, None]], axis=1)  # (x, 1, τx, τ)
        # per occupied cell: centroid c of its vertices and radius r = max |x − c|
        occ, inv, count = np.unique(cell, return_inverse=True, return_counts=True)
        centroid = np.stack([np.bincount(inv, weights=x[:, i]) for i in range(3)], axis=1) / count[:, None]
        radius = np.zeros(len(occ))
        np.maximum.at(radius, inv, np.linalg.norm(x - centroid[inv], axis=1))
        self._occupied = occ
        self._cell_center = np.concatenate([centroid, np.ones((len(occ), 1))], axis=1)
        self._cell_radius = radius
        span = np.repeat(np.arange(len(per)), per)  # polynomial span of each cell
        self._interior = span[:-1] == span[1:]      # node g+1 lies inside a span

    def _matrices(self, logs: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(Motor.exp(self._node_weights @ logs).as_matrix()[:, :3, :])  # (G, 3, 4)

    def _bound(self, mats: np.ndarray) -> float:
        if len(self._occupied) == 0:
            return 0.0
        # second differences at the nodes interior to a polynomial span (0 at breakpoints);
        # a cell takes the larger value of its two end nodes
        d2 = np.zeros_like(mats)
        d2[1:-1] = (mats[:-2] - 2.0 * mats[1:-1] + mats[2:]) * self._interior[:, None, None]
        rot_n = np.sqrt(np.einsum("gij,gij->g", d2[:, :, :3], d2[:, :, :3]))
        c = self._occupied
        rot = np.maximum(rot_n[c], rot_n[c + 1])
        ctr = np.maximum(np.linalg.norm(np.einsum("cij,cj->ci", d2[c], self._cell_center), axis=1),
                         np.linalg.norm(np.einsum("cij,cj->ci", d2[c + 1], self._cell_center), axis=1))
        err = (rot * self._cell_radius + ctr) / 8.0
        return _SAFETY * float(err.max())

    def _table(self, logs: np.ndarray) -> np.ndarray | None:
        """[M_g | M_{g+1} − M_g] per cell (G−1, 3, 8), refining the grid if the bound asks."""
        mats = self._matrices(logs)
        bound = self._bound(mats)
        target = self._tol * self._diag
        if bound > target:
            n_cells = len(self._nodes) - 1
            want = int(np.ceil(n_cells * np.sqrt(bound / target) * 1.25))
            if want > _MAX_CELLS:
                self._last_bound = 0.0
                return None
            self._build_grid(want)
            mats = self._matrices(logs)
            bound = self._bound(mats)
            if bound > target:
                self._last_bound = 0.0
                return None
        self._last_bound = bound
        return np.concatenate([mats[:-1], mats[1:] - mats[:-1]], axis=2)
