"""Spline-path deformation: a mesh follows a path of key motors (López Belón 2013, §III).

Each vertex i has a scalar λ_i ∈ [0, 1] (typically a harmonic field, paper §VIII) and is
moved by a motor D(λ_i) of the path at its parameter, p_i = D(λ_i) p⁰_i D̃(λ_i), built from
key motors R_j, their rest poses R_j⁰ and a basis W (:mod:`skins.bases`). Two ways to make
D relative to the rest pose, chosen by ``mode``:

``mode="keys"`` (default) — blend the relative key motors (docs/architecture.md):

    D(λ) = exp( Σ_j W_j(λ) log D_j ),   D_j = R_j R̃_j⁰.

This is :class:`~skins.weighted.WeightedDeformer` with weights W_j(λ_i) (which holds the
weights here). The rest pose is exactly the identity and a global rigid motion G of the
rest keys (D_j = G for all j) moves the mesh exactly by G.

``mode="path"`` — the paper's binding p' = S̃⁰(λ) p S⁰(λ), p = S(λ) p' S̃(λ) (§III.A), with
each path blended in the frame of the first key so that it is covariant:

    S(λ) = R_0 exp( Σ_j W_j(λ) log(R̃_0 R_j) ),   D(λ) = S(λ) S̃⁰(λ)   (S⁰ likewise from R_j⁰).

Besides the rest pose and a global motion of the rest keys, a global motion of *any* pose
(R_j → G R_j) is exact, and the two-key linear case is the analytic bend: a straight tube
bound to R_0⁰ = 1, R_1⁰ = T(L e) and posed with R_1 = the rotation about the bend centre
follows the circular arc exactly (paper Fig. 2). The "keys" mode cannot do that: its D(λ)
is a one-parameter screw exp(λ log D_1), under which a straight tube spirals instead.

In both modes W(0) = e_0 and W(1) = e_{K−1} for every basis here, so the vertices with
λ = 0 / 1 move rigidly with the first / last key (D_0, D_{K−1}). Logs are unwrapped between
neighbouring keys (:func:`skins.fit.unwrap_logs`), so keys that turn by more than π from
their neighbours are followed the way they turn, not folded back to the principal branch.

Fast path (the default for :meth:`SplinePathDeformer.pose`). A vertex's motor depends only
on its scalar λ, so D is tabulated as 3×4 matrices on a grid of λ and each vertex is moved
by the linear interpolation between the two nodes of its cell:
p̂ = [(1 − τ) M_g + τ M_{g+1}] x̂ with x̂ = (x, 1), τ the vertex's position in its cell.
Per frame that is one or two exps per grid node (with the table's error bound, one compiled
pass) and, per vertex, p = M_g x̂ + τ (M_{g+1} − M_g) x̂ from the table row of its cell (a
compiled loop; the rotated rest normals come from the same rows). At rest the table is the
identity, so the rest pose stays exact; a global motion gives a constant table.

Accuracy. Interpolating the matrix is interpolating the vertex's trajectory
p(λ) = M(λ) x̂ linearly, so on a cell of width h the error is at most h²/8 · max |p''(λ)|
over the cell (the linear-interpolation remainder). The grid has a node at every
breakpoint of the basis, so p is analytic inside each cell. With c the centroid of the
cell's vertices and r their largest distance to it, |M'' x̂| ≤ ‖R''‖_F r + |M'' ĉ|, and the
second derivatives are estimated by the second differences of the tabulated matrices at the
cell's end nodes (Δ²f = h² f''(ξ) with ξ within a cell of them). The reported bound
(:attr:`SplinePathDeformer.last_error_bound`) is twice that estimate, the factor covering
the variation of p'' over a cell. When a pose's bound exceeds ``tol × bbox diagonal`` the
grid is refined (h scales as the square root of the error) and rebuilt for that pose; the
grid only grows, so later poses reuse it. If even the largest grid cannot meet the
tolerance the frame is computed by the exact path.

Stretch (``scale_logs``, "path" mode). The keys may also carry log scales, (K,) for a
uniform dilation (the frames become similarities S(λ) D(c(λ)), :class:`rigkit.algebra.Similarity`)
or (K, 2) across and along the chain: D(λ) = S(λ) diag(c(λ), a(λ), c(λ)) S̃⁰(λ) in the frame's
(x, y, z), y being the bone axis of rigkit's frames, with ln c(λ) and ln a(λ) blended by the
same weights as the logs. The table holds these matrices as it holds the rigid ones; no scale
(None, or all zero) leaves the rigid path untouched, bit for bit.

Normals (:meth:`SplinePathDeformer.pose_normals`): with ``faces`` bound, the area-weighted
normals of the posed mesh (:func:`rigkit.geometry.mesh.vertex_normals`), which are the posed
surface's by construction. Without faces, the rest normals rotated by each vertex's motor:
cheap (the fast path tabulates the rotation too; the viewer's choice) and exact where the
deformation is locally rigid (handles, a uniform bend), but blind to the shear of a twist
and the stretch of a varying translation.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from rigkit.algebra.motor import Motor, as_motor
from rigkit.algebra.screw import blend_exp_apply, exp_rigid, unit_scale
from rigkit.algebra.similarity import Similarity
from rigkit.errors import InputError, MeshError
from rigkit.geometry.mesh import vertex_normals
from rigkit.jit import kernel
from skins.bases import Basis, bspline, check_parameters
from skins.fit import unwrap_logs
from skins.weighted import MotorLike, WeightedDeformer

__all__ = ["SplinePathDeformer"]

_SAFETY = 2.0
_MAX_CELLS = 1 << 16
_MIN_CELLS_PER_SPAN = 2
_KEPT_GRIDS = 8  # the most grids a deformer keeps for reuse (each refinement makes one)
_MODES = ("keys", "path")
_NONE = np.empty((0, 3))  # "no such array" for the compiled loops' optional inputs and outputs
_NO_TWIST = np.empty(0)  # no twist of the path's frames (see _node_matrices)
_RIGID = np.empty((0, 2))  # "no dilation": the key scales of a rigid path


@kernel
def _node_matrices(
    node_weights: np.ndarray,
    logs: np.ndarray,
    root: np.ndarray,
    rest_inv: np.ndarray,
    nodes: np.ndarray,
    twist: np.ndarray,
    scales: np.ndarray,
    needed: np.ndarray,
) -> np.ndarray:
    """D(λ_g) = root ∘ exp(Σ_j W_gj log_j) ∘ Ry(θ_g) ∘ diag(c_g, a_g, c_g) ∘ rest_inv_g, (G, 3, 4), needed nodes.

    ``rest_inv`` (G, 3, 4) holds S⁰(λ_g)⁻¹ ("path" mode), or has shape (0, 3, 4) for the
    "keys" mode (D = exp(Σ W log), ``root`` unused). ``twist`` (2,), (θ₀, θ₁), turns each
    node's path frame about its own +Y by θ_g = θ₀ + (θ₁ − θ₀) λ_g (``nodes`` (G,) the λ_g;
    "path" mode), or has shape (0,) for none: its cosine and sine are taken here for the
    needed nodes only (a refined grid has many more nodes than a frame reads).
    ``scales`` (K, 2) are the keys' logs of the scale across (the frame's x and z) and along
    (its y): c_g = exp(Σ_j W_gj scales_j0), a_g likewise from column 1, about the path
    frame's origin; shape (0, 2) for a rigid path (no multiplication at all, so it stays bit
    for bit). Ry(θ) and diag(c, a, c) commute (both keep the frame's y axis), so twist and
    stretch compose in either order. ``needed`` (G,) marks the nodes the table and its bound
    read (those of the occupied cells and their neighbours); the others are left unset (never
    read): a refined grid has many empty cells between the rings of a mesh, and a frame builds
    the tables of a few chains.
    """
    n_nodes, n_keys = node_weights.shape
    path = rest_inv.shape[0] > 0
    turn = twist.shape[0] > 0
    dilate = scales.shape[0] > 0
    mats = np.empty((n_nodes, 3, 4))
    m = np.empty((3, 4))
    for g in range(n_nodes):
        if not needed[g]:
            continue
        b0 = b1 = b2 = b3 = b4 = b5 = 0.0
        for j in range(n_keys):
            w = node_weights[g, j]
            b0 += w * logs[j, 0]
            b1 += w * logs[j, 1]
            b2 += w * logs[j, 2]
            b3 += w * logs[j, 3]
            b4 += w * logs[j, 4]
            b5 += w * logs[j, 5]
        r00, r01, r02, r10, r11, r12, r20, r21, r22, tx, ty, tz = exp_rigid(b0, b1, b2, b3, b4, b5)
        if dilate:
            across = along = 0.0
            for j in range(n_keys):
                across += node_weights[g, j] * scales[j, 0]
                along += node_weights[g, j] * scales[j, 1]
            c, a = np.exp(across), np.exp(along)
            # R diag(c, a, c): the frame's columns scaled
            r00, r01, r02 = c * r00, a * r01, c * r02
            r10, r11, r12 = c * r10, a * r11, c * r12
            r20, r21, r22 = c * r20, a * r21, c * r22
        m[0, 0], m[0, 1], m[0, 2], m[0, 3] = r00, r01, r02, tx
        m[1, 0], m[1, 1], m[1, 2], m[1, 3] = r10, r11, r12, ty
        m[2, 0], m[2, 1], m[2, 2], m[2, 3] = r20, r21, r22, tz
        if turn:  # m ∘ Ry(θ): the frame turns about its +Y column, its origin stays
            theta = twist[0] + (twist[1] - twist[0]) * nodes[g]
            c, s = np.cos(theta), np.sin(theta)
            for r in range(3):
                x, z = m[r, 0], m[r, 2]
                m[r, 0] = c * x - s * z
                m[r, 2] = s * x + c * z
        if not path:
            mats[g] = m
            continue
        # root ∘ m ∘ rest_inv_g, affine 3×4 products
        for r in range(3):
            a0 = root[r, 0] * m[0, 0] + root[r, 1] * m[1, 0] + root[r, 2] * m[2, 0]
            a1 = root[r, 0] * m[0, 1] + root[r, 1] * m[1, 1] + root[r, 2] * m[2, 1]
            a2 = root[r, 0] * m[0, 2] + root[r, 1] * m[1, 2] + root[r, 2] * m[2, 2]
            a3 = root[r, 0] * m[0, 3] + root[r, 1] * m[1, 3] + root[r, 2] * m[2, 3] + root[r, 3]
            q = rest_inv[g]
            for c in range(4):
                mats[g, r, c] = a0 * q[0, c] + a1 * q[1, c] + a2 * q[2, c]
            mats[g, r, 3] += a3
    return mats


@kernel
def _table_and_bound(
    mats: np.ndarray,
    interior: np.ndarray,
    occupied: np.ndarray,
    center: np.ndarray,
    radius: np.ndarray,
    needed: np.ndarray,
) -> tuple[np.ndarray, float]:
    """The fast path's table [M_g | M_{g+1} − M_g] (G−1, 3, 8) and the error bound (module docstring).

    The bound: second differences of the tabulated matrices at the nodes interior to a
    polynomial span (0 at breakpoints); an occupied cell takes the larger of its two end
    nodes' ‖Δ²R‖_F r + |Δ²M ĉ|, over 8, times the safety factor. Only the rows and
    differences that read ``needed`` nodes alone are filled (the others are unset: no
    occupied cell reads them).
    """
    n_nodes = mats.shape[0]
    table = np.empty((n_nodes - 1, 3, 8))
    for g in range(n_nodes - 1):
        if not (needed[g] and needed[g + 1]):
            continue
        for r in range(3):
            for c in range(4):
                table[g, r, c] = mats[g, r, c]
                table[g, r, 4 + c] = mats[g + 1, r, c] - mats[g, r, c]
    d2 = np.empty((n_nodes, 3, 4))
    rot = np.empty(n_nodes)
    for g in range(n_nodes):
        if not needed[g]:
            continue
        d2[g] = 0.0
        rot[g] = 0.0
        if 0 < g < n_nodes - 1 and interior[g - 1] and needed[g - 1] and needed[g + 1]:
            f = 0.0
            for r in range(3):
                for c in range(4):
                    d2[g, r, c] = mats[g - 1, r, c] - 2.0 * mats[g, r, c] + mats[g + 1, r, c]
                for c in range(3):
                    f += d2[g, r, c] * d2[g, r, c]
            rot[g] = np.sqrt(f)
    bound = 0.0
    for i in range(occupied.shape[0]):
        c0 = occupied[i]
        worst_ctr = 0.0
        for g in (c0, c0 + 1):
            s = 0.0
            for r in range(3):
                e = d2[g, r, 0] * center[i, 0] + d2[g, r, 1] * center[i, 1] + d2[g, r, 2] * center[i, 2] + d2[g, r, 3]
                s += e * e
            worst_ctr = max(worst_ctr, np.sqrt(s))
        err = (max(rot[c0], rot[c0 + 1]) * radius[i] + worst_ctr) / 8.0
        bound = max(bound, err)
    return table, _SAFETY * bound


@kernel
def _deform(
    table: np.ndarray,
    cell: np.ndarray,
    tau: np.ndarray,
    points: np.ndarray,
    normals: np.ndarray,
    out_points: np.ndarray,
    out_normals: np.ndarray,
) -> None:
    """Per vertex: p = M_g x̂ + τ ΔM_g x̂ from the row of its cell g of the table.

    Normals by the rotation part, made unit (`rigkit.algebra.screw.unit_scale`). An output of
    shape (0, 3) is skipped.
    """
    do_p, do_n = out_points.shape[0] > 0, out_normals.shape[0] > 0
    for i in range(cell.shape[0]):
        t = table[cell[i]]
        u = tau[i]
        if do_p:
            x, y, z = points[i, 0], points[i, 1], points[i, 2]
            for r in range(3):
                a = t[r, 0] * x + t[r, 1] * y + t[r, 2] * z + t[r, 3]
                d = t[r, 4] * x + t[r, 5] * y + t[r, 6] * z + t[r, 7]
                out_points[i, r] = a + u * d
        if do_n:
            x, y, z = normals[i, 0], normals[i, 1], normals[i, 2]
            nx = t[0, 0] * x + t[0, 1] * y + t[0, 2] * z + u * (t[0, 4] * x + t[0, 5] * y + t[0, 6] * z)
            ny = t[1, 0] * x + t[1, 1] * y + t[1, 2] * z + u * (t[1, 4] * x + t[1, 5] * y + t[1, 6] * z)
            nz = t[2, 0] * x + t[2, 1] * y + t[2, 2] * z + u * (t[2, 4] * x + t[2, 5] * y + t[2, 6] * z)
            s = unit_scale(nx, ny, nz)
            out_normals[i, 0] = nx * s
            out_normals[i, 1] = ny * s
            out_normals[i, 2] = nz * s


class SplinePathDeformer:
    """Deform a mesh along a spline path of K key motors (see the module docstring).

    Build with the constructor or :meth:`bind` (the same arguments); pose per frame with
    :meth:`pose` (fast tabulated path) or ``pose(..., exact=True)`` (per-vertex exp).
    Positions are float64.

    Parameters
    ----------
    rest_points : array_like
        (V, 3) rest vertices.
    lam : array_like
        (V,) each vertex's path parameter in [0, 1].
    rest_key_motors : Motor
        The K ≥ 2 rest key motors.
    basis : Basis, optional
        Any :class:`~skins.bases.Basis` with K functions (default: cubic clamped-uniform
        B-spline, lower degree for K < 4).
    mode : {"keys", "path"}, optional
        Blend relative key motors, or the relative path (covariant paper binding).
    faces, rest_normals : array_like, optional
        How :meth:`pose_normals` gets normals.
    tol : float, optional
        The fast path's error bound as a fraction of the bounding-box diagonal.
    cells : int, optional
        Initial number of grid cells on [0, 1] (refined on demand).
    rest_logs : array_like, optional
        ("path" mode) the rest keys' logs relative to the first, on the caller's branch.

    Examples
    --------
    >>> import numpy as np
    >>> from rigkit.algebra.motor import Motor
    >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
    >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
    >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
    >>> (d.pose(Motor.from_translation([[0, 0, 0], [0, 0, 4.0]])).round(9) + 0.0).tolist()
    [[0.0, 0.0, 0.0], [0.0, 0.0, 2.0], [0.0, 0.0, 4.0]]
    """

    def __init__(
        self,
        rest_points: ArrayLike,
        lam: ArrayLike,
        rest_key_motors: MotorLike,
        basis: Basis | None = None,
        *,
        mode: str = "keys",
        faces: ArrayLike | None = None,
        rest_normals: ArrayLike | None = None,
        tol: float = 5e-7,
        cells: int = 1024,
        rest_logs: ArrayLike | None = None,
    ) -> None:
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
        if mode not in _MODES:
            raise InputError(f"mode must be one of {_MODES}, got {mode!r}")
        p = np.asarray(rest_points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise MeshError(f"rest_points: expected shape (V, 3), got {p.shape}")
        lam = np.asarray(lam, dtype=np.float64)
        if lam.shape != (len(p),):
            raise InputError(f"lam: expected one value per vertex, shape ({len(p)},), got {lam.shape}")
        lam = check_parameters(lam)
        if not (isinstance(tol, (int, float)) and tol > 0):
            raise InputError(f"tol must be a positive number, got {tol!r}")
        self._basis = basis
        self._mode = mode
        self._rest_root = rest[0]
        self._rest_root_m = np.ascontiguousarray(self._rest_root.as_matrix()[:3])
        self._lam = lam
        self._lam.setflags(write=False)
        # faces / rest normals are validated by the weighted deformer; kept here for normals
        self._weighted = WeightedDeformer.bind(p, basis(lam), rest, faces=faces, rest_normals=rest_normals)
        self._faces = None if faces is None else np.asarray(faces)
        # private writable C-ordered copies: one array type for the compiled loops (see
        # skins.weighted)
        self._rest_normals = None if rest_normals is None else np.array(rest_normals, np.float64, order="C")
        self._points = np.array(self._weighted.rest_points, order="C")
        if mode == "path":
            # S⁰(λ_i)⁻¹ per vertex: the paper's binding p' = S̃⁰ p S⁰
            self._rest_root_inv = rest[0].inv()
            # rest_logs: log(R̃⁰_0 R⁰_j) on the caller's branch (e.g. a fit's), else unwrapped
            self._rest_rel_logs = (
                unwrap_logs((self._rest_root_inv * rest).log())
                if rest_logs is None
                else self._weighted.pose_logs(logs=rest_logs)
            )
            s0 = rest[0] * Motor.exp(self._weighted.blend_logs(self._rest_rel_logs))
            self._bound_points = s0.inv().apply(p)
            self._bound_normals = None if self._rest_normals is None else s0.inv().apply_vector(self._rest_normals)
        lo, hi = (p.min(axis=0), p.max(axis=0)) if len(p) else (np.zeros(3), np.zeros(3))
        self._diag = float(np.linalg.norm(hi - lo))
        self._tol = float(tol)
        self._last_bound = 0.0
        self._cache: tuple[bytes, int, float, np.ndarray | None] | None = None
        self._cells = max(int(cells), 1)
        self._refined = False  # whether a pose refined the grid past the bound one
        self._grids: dict[int, tuple[np.ndarray, ...]] = {}  # every grid built, by its cells (_build_grid)
        self._build_grid(self._cells)
        # compile (or load from numba's cache) the per-frame kernels now, not in the first
        # interactive frame: the rest table, and the deform loop on one vertex
        table = self._table_bound(self._matrices(self._rest_root, np.zeros((k, 6))))[0]
        self._run(table, points=True, normals=self._rest_normals is not None, rows=1)

    @classmethod
    def bind(
        cls,
        rest_points: ArrayLike,
        lam: ArrayLike,
        rest_key_motors: MotorLike,
        basis: Basis | None = None,
        *,
        mode: str = "keys",
        faces: ArrayLike | None = None,
        rest_normals: ArrayLike | None = None,
        tol: float = 5e-7,
        cells: int = 1024,
        rest_logs: ArrayLike | None = None,
    ) -> SplinePathDeformer:
        """Bind rest vertices with parameters to K rest key motors.

        Parameters
        ----------
        rest_points, lam, rest_key_motors, basis, mode, faces, rest_normals, tol, cells, rest_logs
            As for :class:`SplinePathDeformer`.

        Returns
        -------
        SplinePathDeformer

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
        >>> d.mode, len(d.basis)
        ('keys', 2)
        """
        return cls(
            rest_points,
            lam,
            rest_key_motors,
            basis,
            mode=mode,
            faces=faces,
            rest_normals=rest_normals,
            tol=tol,
            cells=cells,
            rest_logs=rest_logs,
        )

    # ------------------------------------------------------------------ properties
    @property
    def basis(self) -> Basis:
        """The key motors' basis.

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
        >>> d.basis
        Basis(linear B-spline, degree=1, n=2)
        """
        return self._basis

    @property
    def mode(self) -> str:
        """``"keys"`` or ``"path"``.

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
        >>> d.mode
        'keys'
        """
        return self._mode

    @property
    def lam(self) -> np.ndarray:
        """The vertices' parameters (V,), read-only.

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
        >>> d.lam.tolist()
        [0.0, 0.5, 1.0]
        """
        return self._lam

    @property
    def rest_points(self) -> np.ndarray:
        """The rest vertices (V, 3).

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
        >>> d.rest_points.shape
        (3, 3)
        """
        return self._weighted.rest_points

    @property
    def rest_key_motors(self) -> Motor:
        """The K rest key motors.

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
        >>> d.rest_key_motors.shape
        (2,)
        """
        return self._weighted.rest_motors

    @property
    def weighted(self) -> WeightedDeformer:
        """The per-vertex weighted deformer holding the weights W_j(λ_i).

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
        >>> d.weighted.weights.tolist()
        [[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]]
        """
        return self._weighted

    @property
    def grid(self) -> np.ndarray:
        """The λ nodes of the fast path's table (breakpoints of the basis included).

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
        >>> float(d.grid[0]), float(d.grid[-1]), len(d.grid) > 2
        (0.0, 1.0, True)
        """
        return self._nodes

    @property
    def last_error_bound(self) -> float:
        """Error bound (absolute, in mesh units) of the last fast :meth:`pose` (0 if exact).

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
        >>> _ = d.pose(Motor.from_rotvec([[0, 0, 0], [0.5, 0, 0]]))
        >>> d.last_error_bound <= d.tolerance
        True
        """
        return self._last_bound

    def reset(self) -> None:
        """Return to the fast path's grid as bound, forgetting the refinements poses asked for.

        A pose whose error bound misses the tolerance refines the grid, and the finer grid
        stays for the poses after it (they are usually alike), so a pose's float rounding can
        depend on the poses before it. After ``reset`` the next poses are computed as by a
        newly bound deformer; ``rigkit.rig.bake.bake`` resets before each bake, which makes a
        bake's output a function of the rig and its tracks alone.

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest, cells=1)
        >>> keys = Motor.from_rotvec([[0, 0, 0], [2.5, 0, 0]])
        >>> first = d.pose(keys)
        >>> d.reset()
        >>> bool(np.array_equal(d.pose(keys), first))
        True
        """
        self._cache = None
        self._last_bound = 0.0
        if self._refined:
            self._build_grid(self._cells)
            self._refined = False

    @property
    def tolerance(self) -> float:
        """The fast path's target bound in mesh units (``tol`` × bounding-box diagonal).

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
        >>> round(d.tolerance, 15)
        1e-06
        """
        return self._tol * self._diag

    # ------------------------------------------------------------------ the path
    def key_logs(self, key_motors: MotorLike | None = None, logs: ArrayLike | None = None) -> tuple[Motor, np.ndarray]:
        """(root, logs): the motor in front of the blend and the unwrapped key logs.

        "keys": (identity, log(R_j R̃_j⁰)); "path": (R_0, log(R̃_0 R_j)). The logs may be
        given directly (``logs``), e.g. a fit's key logs, whose branch is then kept as it is
        (see :meth:`skins.weighted.WeightedDeformer.pose_logs`); in "path" mode they are
        relative to the first key, R_0 = ``key_motors[0]`` if given, else the rest pose's R⁰_0.

        Parameters
        ----------
        key_motors : Motor, optional
            The K posed key motors.
        logs : array_like, optional
            (K, 6) logs instead.

        Returns
        -------
        root : Motor
        logs : numpy.ndarray
            (K, 6).

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
        >>> root, logs = d.key_logs(Motor.from_translation([[0, 0, 0], [0, 0, 4.0]]))
        >>> (logs[1].round(12) + 0.0).tolist()
        [0.0, 0.0, 0.0, 0.0, 0.0, -1.0]
        """
        if logs is not None:
            logs = self._weighted.pose_logs(logs=logs)
            if self._mode == "keys":
                return Motor.identity(), logs
            root = self._rest_root if key_motors is None else as_motor(key_motors)[0]
            return root, logs
        m = self._check_keys(key_motors)
        if self._mode == "keys":
            return Motor.identity(), unwrap_logs(self._weighted.relative_logs(m))
        root = m[0]
        return root, unwrap_logs((root.inv() * m).log())

    def path(self, key_motors: MotorLike, lam: ArrayLike, scale_logs: ArrayLike | None = None) -> Motor | Similarity:
        """The relative path motor D(λ): the motor of a vertex at λ.

        Parameters
        ----------
        key_motors : Motor
            The K posed key motors.
        lam : array_like
            Parameters (…) in [0, 1].
        scale_logs : array_like, optional
            (K,) the keys' log dilations ("path" mode; see :meth:`pose`: a uniform dilation,
            so the path's frames are similarities).

        Returns
        -------
        Motor or Similarity
            (…) motors; similarities S(λ) D(c(λ)) S̃⁰(λ) when ``scale_logs`` dilate.

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
        >>> (d.path(Motor.from_translation([[0, 0, 0], [0, 0, 4.0]]), [0.5]).translation.round(12) + 0.0).tolist()
        [[0.0, 0.0, 1.0]]
        """
        root, logs = self.key_logs(key_motors)
        if scale_logs is not None and np.ndim(scale_logs) != 1:
            raise InputError("scale_logs: path() takes a uniform dilation (K,); the frames are then similarities")
        sigma = self._scale_logs(scale_logs)
        w = self._basis(lam)
        d = root * Motor.exp(w @ logs)
        if self._mode == "path":
            rest0 = self.rest_key_motors[0] * Motor.exp(w @ self._rest_rel_logs)
            if sigma.size:
                return Similarity(d, w @ sigma[:, 0]) * rest0.inv()
            d = d * rest0.inv()
        return d

    def vertex_motors(self, key_motors: MotorLike) -> Motor:
        """Each vertex's motor D(λ_i).

        Parameters
        ----------
        key_motors : Motor
            The K posed key motors.

        Returns
        -------
        Motor
            Shape (V,).

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
        >>> d.vertex_motors(Motor.identity((2,))).shape
        (3,)
        """
        m = self.path(key_motors, self._lam)
        assert isinstance(m, Motor)  # no scale_logs: a rigid path
        return m

    # ------------------------------------------------------------------ posing
    def pose(
        self,
        key_motors: MotorLike | None = None,
        *,
        exact: bool = False,
        logs: ArrayLike | None = None,
        twist: tuple[float, float] | None = None,
        scale_logs: ArrayLike | None = None,
    ) -> np.ndarray:
        """Posed vertex positions for posed key motors (or their relative ``logs``).

        Parameters
        ----------
        key_motors : Motor, optional
            The K posed key motors.
        exact : bool, optional
            Per-vertex exp of the blended log (the reference). Otherwise the tabulated fast
            path, within :attr:`last_error_bound` ≤ :attr:`tolerance` of it.
        logs : array_like, optional
            (K, 6) logs instead (see :meth:`key_logs`).
        twist : (float, float), optional
            ("path" mode) turn the path's frame at λ about its own +Y axis (the tangent of a
            path of bone frames) by θ(λ) = θ₀ + (θ₁ − θ₀) λ radians, given as (θ₀, θ₁): a
            vertex moves by S(λ) Ry(θ(λ)) S̃⁰(λ). A scalar channel beside the key logs, so
            a path twisted by several turns has none of the branch ambiguity of a motor's log.
        scale_logs : array_like, optional
            ("path" mode) (K,) ln c_j, each key's dilation: the path's frames become
            similarities S(λ) D(c(λ)) with ln c(λ) = Σ_j W_j(λ) ln c_j, which scale each
            vertex's offset from its rest frame's origin by c(λ). Or (K, 2): ln c_j across
            and ln a_j along the chain, the offset's components along the frame's local x, z
            and y (the bone axis of rigkit's frames) scaled by c(λ) and a(λ): a stretchy
            chain's cross-sections by the volume factor and its offsets along the bones by
            the stretch (:mod:`skins.stretch`). None or all zero is the rigid path, bit for bit.

        Returns
        -------
        numpy.ndarray
            (V, 3).

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
        >>> turn = Motor.from_rotvec([[0, 0, 0], [0.3, 0, 0]])
        >>> bool(np.abs(d.pose(turn) - d.pose(turn, exact=True)).max() <= d.tolerance)
        True
        >>> ring = SplinePathDeformer.bind([[1.0, 0, 0], [1.0, 0, 2]], [0.0, 1.0], rest, mode="path")
        >>> ring.pose(rest, scale_logs=np.log([0.5, 0.5])).round(12).tolist()   # thinner about the axis
        [[0.5, 0.0, 0.0], [0.5, 0.0, 2.0]]
        """
        root, logs = self.key_logs(key_motors, logs)
        turn = self._twist(twist)
        sigma = self._scale_logs(scale_logs)
        table = None if exact else self._table(root, logs, turn, sigma)
        if table is None:
            return self._exact(root, logs, normals=False, twist=turn, scales=sigma)
        return self._run(table, points=True, normals=False)[0]

    def _run(
        self, table: np.ndarray, *, points: bool, normals: bool, rows: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The compiled per-vertex pass over the table (all vertices, or the first ``rows``).

        Returns (positions, unit normals), either of shape (0, 3) when not asked for.
        """
        n = len(self._cell) if rows is None else min(rows, len(self._cell))
        out_p = np.empty((n, 3)) if points else _NONE
        out_n = np.empty((n, 3)) if normals else _NONE
        nrm = _NONE if self._rest_normals is None or not normals else self._rest_normals[:n]
        _deform(table, self._cell[:n], self._tau[:n], self._points[:n], nrm, out_p, out_n)
        return out_p, out_n

    def pose_and_normals(
        self,
        key_motors: MotorLike | None = None,
        *,
        logs: ArrayLike | None = None,
        twist: tuple[float, float] | None = None,
        scale_logs: ArrayLike | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Positions and rotated rest normals from one table (the per-frame path of a rig).

        Parameters
        ----------
        key_motors : Motor, optional
            The K posed key motors.
        logs : array_like, optional
            (K, 6) logs instead.
        twist : (float, float), optional
            The path's twist, as for :meth:`pose`.
        scale_logs : array_like, optional
            (K,) or (K, 2) the keys' log scales (see :meth:`pose`). The rest normals are
            turned by the same matrices and made unit: exact for a uniform dilation, and for
            the faces along the chain (whose normals lie across it) when the stretch differs.

        Returns
        -------
        positions : numpy.ndarray
            (V, 3).
        normals : numpy.ndarray
            (V, 3) unit normals.

        Examples
        --------
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer(p, p[:, 2] / 2, rest, rest_normals=np.tile([1.0, 0, 0], (3, 1)))
        >>> pos, nrm = d.pose_and_normals(rest)
        >>> bool(np.allclose(pos, p)), nrm[0].tolist()
        (True, [1.0, 0.0, 0.0])
        """
        if self._rest_normals is None:
            raise InputError("pose_and_normals: bind with rest_normals")
        root, logs = self.key_logs(key_motors, logs)
        turn = self._twist(twist)
        sigma = self._scale_logs(scale_logs)
        table = self._table(root, logs, turn, sigma)
        if table is None:
            p = self._exact(root, logs, normals=False, twist=turn, scales=sigma)
            return p, self._unit(self._exact(root, logs, normals=True, twist=turn, scales=sigma))
        return self._run(table, points=True, normals=True)

    def _twist(self, twist: tuple[float, float] | None) -> tuple[float, float] | None:
        """A twist as two finite floats, None for none (zero at both ends is none: the same bits)."""
        if twist is None:
            return None
        a, b = (float(x) for x in twist)
        if not (np.isfinite(a) and np.isfinite(b)):
            raise InputError(f"twist must be two finite angles, got {twist!r}")
        if a == 0.0 and b == 0.0:
            return None
        if self._mode != "path":
            raise InputError("twist turns the path's frames: bind with mode='path'")
        return a, b

    @staticmethod
    def _unit(n: np.ndarray) -> np.ndarray:
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)

    def error_bound(self, key_motors: MotorLike) -> float:
        """The fast path's error bound at this pose on the current grid.

        Parameters
        ----------
        key_motors : Motor
            The K posed key motors.

        Returns
        -------
        float
            In mesh units.

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.algebra.motor import Motor
        >>> p = np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 2]])
        >>> rest = Motor.from_translation([[0, 0, 0], [0, 0, 2.0]])
        >>> d = SplinePathDeformer.bind(p, p[:, 2] / 2, rest)
        >>> d.error_bound(rest)
        0.0
        """
        return self._bound(self._matrices(*self.key_logs(key_motors)))

    def pose_normals(
        self,
        key_motors: MotorLike | None = None,
        points: ArrayLike | None = None,
        *,
        exact: bool = False,
        logs: ArrayLike | None = None,
        scale_logs: ArrayLike | None = None,
    ) -> np.ndarray:
        """Unit vertex normals of the posed mesh (how: module docstring).

        Parameters
        ----------
        key_motors : Motor, optional
            The K posed key motors.
        points : array_like, optional
            The positions from :meth:`pose` at the same key motors, if at hand (saves posing
            twice when normals come from faces).
        exact : bool, optional
            As for :meth:`pose`.
        logs : array_like, optional
            (K, 6) logs instead.
        scale_logs : array_like, optional
            (K,) or (K, 2) the keys' log scales (see :meth:`pose`).

        Returns
        -------
        numpy.ndarray
            (V, 3).

        Examples
        --------
        >>> p = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
        >>> rest = Motor.identity((2,))
        >>> d = SplinePathDeformer(p, [0.0, 0.5, 1.0], rest, faces=[[0, 1, 2]])
        >>> d.pose_normals(rest).tolist()
        [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]
        """
        if self._faces is not None:
            pts = (
                self.pose(key_motors, exact=exact, logs=logs, scale_logs=scale_logs)
                if points is None
                else np.asarray(points, np.float64)
            )
            return vertex_normals(pts, self._faces)
        if self._rest_normals is None:
            raise InputError("pose_normals: bind with faces or rest_normals to get normals")
        root, logs = self.key_logs(key_motors, logs)
        sigma = self._scale_logs(scale_logs)
        table = None if exact else self._table(root, logs, None, sigma)
        if table is None:
            return self._unit(self._exact(root, logs, normals=True, scales=sigma))
        return self._run(table, points=False, normals=True)[1]

    def _exact(
        self,
        root: Motor,
        logs: np.ndarray,
        *,
        normals: bool,
        twist: tuple[float, float] | None = None,
        scales: np.ndarray = _RIGID,
    ) -> np.ndarray:
        if self._mode == "keys":
            src = self._rest_normals if normals else self._points
        else:
            src = self._bound_normals if normals else self._bound_points
        if src is None:
            raise InputError("bind with rest_normals to get normals without faces")
        if scales.size:
            # the offset from the rest frame's origin, scaled (x, z across, y along) before the
            # path frame moves it; normals by the same matrix (see pose_and_normals)
            f = np.exp(self._weighted.blend_logs(scales))
            src = src * f[:, [0, 1, 0]]
        if twist is not None:  # bound to the rest path's frame: turn about its +Y, then follow the path
            theta = twist[0] + (twist[1] - twist[0]) * self._lam
            c, s = np.cos(theta), np.sin(theta)
            src = np.stack([c * src[:, 0] + s * src[:, 2], src[:, 1], c * src[:, 2] - s * src[:, 0]], axis=1)
        # exp(Σ_j W_j(λ_i) log_j) per vertex: the weighted deformers' compiled loop on the
        # dense basis weights (slot j is key j)
        w = np.ascontiguousarray(self._weighted.weights)
        out = np.empty((len(src), 3))
        src = np.ascontiguousarray(src)
        dense = np.empty((0, w.shape[1]), np.int32)
        if normals:
            blend_exp_apply(dense, w, np.array(logs, np.float64, order="C"), _NONE, src, _NONE, out)
        else:
            blend_exp_apply(dense, w, np.array(logs, np.float64, order="C"), src, _NONE, out, _NONE)
        if self._mode == "keys":
            return out
        return root.apply_vector(out) if normals else root.apply(out)

    def _scale_logs(self, scale_logs: ArrayLike | None) -> np.ndarray:
        """The keys' log scales (K, 2) (across, along), or the empty "rigid" array when none dilate."""
        if scale_logs is None:
            return _RIGID
        k = len(self._basis)
        sigma = np.array(scale_logs, dtype=np.float64)
        if sigma.shape not in ((k,), (k, 2)) or not np.isfinite(sigma).all():
            raise InputError(f"scale_logs: expected finite values of shape ({k},) or ({k}, 2), got {sigma.shape}")
        if not sigma.any():
            return _RIGID
        if self._mode != "path":
            raise InputError('scale_logs: a dilating path needs mode="path" (the keys mode has no frame to dilate in)')
        if sigma.ndim == 1:
            sigma = np.stack([sigma, sigma], axis=1)
        return np.ascontiguousarray(sigma)

    def _check_keys(self, key_motors: MotorLike | None) -> Motor:
        if key_motors is None:
            raise InputError("pass the posed key motors or their logs (logs=...)")
        m = as_motor(key_motors)
        k = len(self._basis)
        if m.shape != (k,):
            raise InputError(f"key_motors: expected {k} motors, got shape {m.shape}")
        return m

    # ------------------------------------------------------------------ fast path
    def _build_grid(self, cells: int) -> None:
        """Make the grid of ``cells`` (at least) the fast path's, reusing it if built before.

        A bake resets the grid and its poses refine it again through the same sizes (the
        refinement is a function of the pose), so each grid built is kept: the sizes of one
        deformer are few (the grid only grows between resets, by a factor of 1.25 or more).
        """
        grid = self._grids.get(cells)
        if grid is None:
            if len(self._grids) >= _KEPT_GRIDS:  # a long interactive session: keep the bound grid only
                self._grids = {self._cells: self._grids[self._cells]}
            grid = self._grid(cells)
            self._grids[cells] = grid
        (
            self._nodes,
            self._node_weights,
            self._node_rest_inv,
            self._cell,
            self._tau,
            self._occupied,
            self._needed,
            self._cell_center,
            self._cell_radius,
            self._interior,
        ) = grid

    def _grid(self, cells: int) -> tuple[np.ndarray, ...]:
        """The arrays of the grid of ``cells`` cells, in :meth:`_build_grid`'s order (none is changed later)."""
        brk = self._basis.breakpoints
        per = np.maximum(np.ceil(np.diff(brk) * cells).astype(int), _MIN_CELLS_PER_SPAN)
        nodes = np.concatenate(
            [brk[:1]] + [np.linspace(a, b, m + 1)[1:] for a, b, m in zip(brk[:-1], brk[1:], per, strict=True)]
        )
        nodes[-1] = 1.0
        node_weights = self._basis(nodes)  # (G, K)
        if self._mode == "path":
            s0 = self.rest_key_motors[0] * Motor.exp(node_weights @ self._rest_rel_logs)
            node_rest_inv = np.ascontiguousarray(s0.inv().as_matrix()[:, :3, :])  # (G, 3, 4)
        else:
            node_rest_inv = np.empty((0, 3, 4))
        n_cells = len(nodes) - 1
        cell = np.clip(np.searchsorted(nodes, self._lam, side="right") - 1, 0, n_cells - 1)
        tau = (self._lam - nodes[cell]) / (nodes[cell + 1] - nodes[cell])
        x = self.rest_points
        # per occupied cell: centroid c of its vertices and radius r = max |x − c|
        occ, inv, count = np.unique(cell, return_inverse=True, return_counts=True)
        centroid = (
            np.stack([np.bincount(inv, weights=x[:, i], minlength=len(occ)) for i in range(3)], axis=1)
            / np.maximum(count, 1)[:, None]
        )
        radius = np.zeros(len(occ))
        np.maximum.at(radius, inv, np.linalg.norm(x - centroid[inv], axis=1))
        # the nodes the table and its bound read: an occupied cell's two ends and their neighbours
        needed = np.zeros(len(nodes), dtype=bool)
        for step in (-1, 0, 1, 2):
            near = occ + step
            needed[near[(near >= 0) & (near < len(nodes))]] = True
        center = np.concatenate([centroid, np.ones((len(occ), 1))], axis=1)
        span = np.repeat(np.arange(len(per)), per)  # polynomial span of each cell
        interior = span[:-1] == span[1:]  # node g+1 lies inside a span
        return (
            nodes,
            node_weights,
            node_rest_inv,
            np.ascontiguousarray(cell),
            np.ascontiguousarray(tau),
            occ,
            needed,
            center,
            radius,
            interior,
        )

    def _matrices(
        self, root: Motor, logs: np.ndarray, twist: tuple[float, float] | None = None, scales: np.ndarray = _RIGID
    ) -> np.ndarray:
        """D(λ_g) as 3×4 matrices (G, 3, 4)."""
        # the rest root (every rig frame's) is converted once
        root_m = self._rest_root_m if root is self._rest_root else np.ascontiguousarray(root.as_matrix()[:3])
        turn = _NO_TWIST if twist is None else np.array(twist, dtype=np.float64)
        return _node_matrices(
            np.ascontiguousarray(self._node_weights),
            np.array(logs, np.float64, order="C"),
            root_m,
            self._node_rest_inv,
            self._nodes,
            turn,
            scales,
            self._needed,
        )

    def _table_bound(self, mats: np.ndarray) -> tuple[np.ndarray, float]:
        return _table_and_bound(
            mats, self._interior, self._occupied, self._cell_center, self._cell_radius, self._needed
        )

    def _bound(self, mats: np.ndarray) -> float:
        return self._table_bound(mats)[1]

    def _table(
        self, root: Motor, logs: np.ndarray, twist: tuple[float, float] | None = None, scales: np.ndarray = _RIGID
    ) -> np.ndarray | None:
        """The fast path's table for a pose, refined or cached.

        [M_g | M_{g+1} − M_g] per cell (G−1, 3, 8), refining the grid if the bound asks;
        None when no grid up to the size limit meets the tolerance (use the exact path).
        The last table is kept, so pose() and pose_normals() of one frame build it once.
        """
        key = (
            root.as_array().tobytes()
            + logs.tobytes()
            + (b"" if twist is None else np.array(twist).tobytes())
            + scales.tobytes()
        )
        if self._cache is not None and self._cache[0] == key and self._cache[1] == len(self._nodes):
            self._last_bound = self._cache[2]
            return self._cache[3]
        table = self._build_table(root, logs, twist, scales)
        self._cache = (key, len(self._nodes), self._last_bound, table)
        return table

    def _build_table(
        self, root: Motor, logs: np.ndarray, twist: tuple[float, float] | None = None, scales: np.ndarray = _RIGID
    ) -> np.ndarray | None:
        table, bound = self._table_bound(self._matrices(root, logs, twist, scales))
        target = self._tol * self._diag
        if bound > target:
            n_cells = len(self._nodes) - 1
            want = int(np.ceil(n_cells * np.sqrt(bound / target) * 1.25))
            if want > _MAX_CELLS:
                self._last_bound = 0.0
                return None
            self._build_grid(want)
            self._refined = True
            table, bound = self._table_bound(self._matrices(root, logs, twist, scales))
            if bound > target:
                self._last_bound = 0.0
                return None
        self._last_bound = bound
        return table
