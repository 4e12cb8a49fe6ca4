"""As-rigid-as-possible surface modelling with rotors (paper §VII; Sorkine & Alexa 2007).

Unknowns: deformed positions p'_i and one rotor M_i per vertex. The energy is the one-ring
"spokes" energy with cotangent weights w_ij = ½ (cot α_ij + cot β_ij),

    E(p', M) = Σ_i Σ_{j ∈ N(i)} w_ij ‖ (p'_i − p'_j) − M_i (p_i − p_j) M̃_i ‖²,

minimized with the fixed and handle vertices held at their targets, by alternating

- local step: every M_i maximizes Σ_j w_ij (M_i v_ij M̃_i)·v'_ij, i.e. it is the dominant
  eigenvector of Horn's 4×4 matrix of the covariance S_i = Σ_j w_ij v_ij v'_ijᵀ
  (:mod:`skins.horn`, batched over all vertices, closed form);
- global step: Σ_j w_ij (p'_i − p'_j) = Σ_j ½ w_ij (R_i + R_j)(p_i − p_j) for the free
  vertices, the cotangent Laplacian system with the constrained rows and columns moved
  to the right-hand side. Its matrix never changes: it is factorized once, at bind time,
  and every iteration solves it for three right-hand sides.

Each step minimizes E over its own unknowns exactly, so E never increases from one
iteration to the next (:attr:`ARAPResult.energies`). This is libigl's
``ARAP_ENERGY_TYPE_SPOKES`` scheme step for step (handles placed, rotations fitted, system
solved); libigl fits its rotations with a single-precision 3×3 SVD, rigkit in double.

**Obtuse triangles.** Cotangent weights go negative on edges whose opposite angles add up
to more than π. They are kept as they are (as libigl and the paper do): the global matrix is
then still the linear finite-element stiffness matrix, positive semi-definite for *any*
triangle mesh (and definite once every part has a constrained vertex), and the local step's
optimal rotation is defined for any covariance. Both steps remain exact minimizations, so the
scheme stays monotone and stable; clamping the weights would change the energy and lose the
agreement with libigl.

**Real meshes.** Open boundaries need nothing special (a boundary edge has one triangle's
weight). Degenerate triangles carry no weight (:func:`rigkit.geometry.laplacian.laplacian`). Vertices
in no non-degenerate triangle carry no energy: they are not solved for and keep their
initial-guess positions (warm-start from a skinning deformer to carry them along). A
connected part without a fixed or handle vertex has no defined position and is refused
with :class:`~rigkit.errors.MeshError`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from rigkit import lazy
from rigkit.algebra.motor import Motor
from rigkit.errors import MeshError
from rigkit.geometry.laplacian import laplacian
from rigkit.geometry.linsolve import Backend, SPDSolver
from rigkit.geometry.mesh import as_mesh, connected_components, degenerate_faces
from skins.horn import quaternions_from_components

if TYPE_CHECKING:
    import scipy.sparse as sp
    from scipy.spatial.transform import Rotation
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    sp = lazy.module("scipy.sparse")
    Rotation = lazy.attribute("scipy.spatial.transform", "Rotation")

__all__ = ["ARAPDeformer", "ARAPResult"]


def _first_duplicate(idx: np.ndarray) -> int | None:
    values, counts = np.unique(idx, return_counts=True)
    return int(values[counts > 1][0]) if (counts > 1).any() else None


def _index_set(indices: Any, n: int, what: str) -> np.ndarray:
    """Vertex indices (or a boolean mask over the vertices) as a duplicate-free int64 array."""
    idx = np.asarray(indices)
    if idx.dtype == bool:
        if idx.shape != (n,):
            raise MeshError(f"{what}: a boolean mask must have shape ({n},), got {idx.shape}")
        return np.flatnonzero(idx)
    idx = idx.reshape(-1)
    if idx.size == 0:
        return np.zeros(0, np.int64)
    if idx.dtype.kind == "f" and np.array_equal(idx, np.round(idx)):
        idx = idx.astype(np.int64)
    if idx.dtype.kind not in "iu":
        raise MeshError(f"{what}: vertex indices must be integers, got {idx[:5].tolist()}")
    idx = idx.astype(np.int64)
    if idx.min() < 0 or idx.max() >= n:
        bad = int(idx[(idx < 0) | (idx >= n)][0])
        raise MeshError(f"{what}: vertex index {bad} is outside the {n} vertices")
    dup = _first_duplicate(idx)
    if dup is not None:
        raise MeshError(f"{what}: vertex {dup} is listed more than once")
    return idx


def _groups(handles: Any) -> list:
    """One index array, a boolean mask, a 2-D array (one group per row) or a list of groups."""
    if isinstance(handles, np.ndarray):
        return list(handles) if handles.ndim == 2 and handles.dtype != bool else [handles]
    if isinstance(handles, Sequence) and len(handles) and not np.isscalar(handles[0]):
        return list(handles)
    return [handles]


class ARAPResult:
    """The outcome of :meth:`ARAPDeformer.solve`.

    ``positions`` (V, 3); ``iterations`` performed; ``converged`` is True when the
    tolerance stopped the solve. ``energies`` (iterations + 1,) holds the ARAP energy of the
    initial guess (handles placed) and after every iteration; it never increases. The last
    entry costs one extra local step and is computed on first access.

    Examples
    --------
    >>> import trimesh
    >>> bar = trimesh.creation.box(extents=[1.0, 1.0, 4.0]).subdivide()
    >>> v = np.asarray(bar.vertices)
    >>> ends = np.flatnonzero(v[:, 2] < -1.9), np.flatnonzero(v[:, 2] > 1.9)
    >>> arap = ARAPDeformer(v, bar.faces, fixed=ends[0], handles=ends[1])
    >>> res = arap.solve(Motor.from_translation([0.5, 0, 0]), iterations=3)
    >>> res.iterations, res.positions.shape
    (3, (26, 3))
    """

    __slots__ = ("_deformer", "_energies", "converged", "iterations", "positions")

    def __init__(
        self, positions: np.ndarray, iterations: int, converged: bool, energies: list[float], deformer: ARAPDeformer
    ) -> None:
        self.positions: np.ndarray = positions
        self.iterations: int = iterations
        self.converged: bool = converged
        self._energies = energies
        self._deformer = deformer

    @property
    def energies(self) -> np.ndarray:
        """The energy of the initial guess and after every iteration, (iterations + 1,).

        Examples
        --------
        >>> import trimesh
        >>> bar = trimesh.creation.box(extents=[1.0, 1.0, 4.0]).subdivide()
        >>> v = np.asarray(bar.vertices)
        >>> ends = np.flatnonzero(v[:, 2] < -1.9), np.flatnonzero(v[:, 2] > 1.9)
        >>> arap = ARAPDeformer(v, bar.faces, fixed=ends[0], handles=ends[1])
        >>> e = arap.solve(Motor.from_translation([0.5, 0, 0]), iterations=3).energies
        >>> len(e), bool(np.all(np.diff(e) <= 1e-12 * e[0]))
        (4, True)
        """
        if len(self._energies) < self.iterations + 1:
            self._energies.append(self._deformer.energy(self.positions))
        return np.array(self._energies)

    @property
    def energy(self) -> float:
        """ARAP energy of :attr:`positions`.

        Examples
        --------
        >>> import trimesh
        >>> bar = trimesh.creation.box(extents=[1.0, 1.0, 4.0]).subdivide()
        >>> v = np.asarray(bar.vertices)
        >>> ends = np.flatnonzero(v[:, 2] < -1.9), np.flatnonzero(v[:, 2] > 1.9)
        >>> arap = ARAPDeformer(v, bar.faces, fixed=ends[0], handles=ends[1])
        >>> arap.solve(iterations=2).energy < 1e-20  # at rest the energy vanishes
        True
        """
        return float(self.energies[-1])

    def __repr__(self) -> str:
        return f"ARAPResult(vertices={len(self.positions)}, iterations={self.iterations}, converged={self.converged})"


class ARAPDeformer:
    """ARAP deformer bound to a mesh, its fixed vertices and its handle vertex groups.

    Binding computes the cotangent weights and factorizes the constrained system once.
    Then :meth:`solve` poses the handles and returns the deformed mesh.

    Parameters
    ----------
    vertices, faces : array_like or trimesh.Trimesh
        The rest mesh.
    fixed : array_like, optional
        Vertices that stay at their rest positions.
    handles : array_like or sequence of array_like, optional
        One index array, or a sequence of index arrays (one group per motor handle).
    backend : str, optional
        As in :class:`rigkit.geometry.linsolve.SPDSolver`.

    Examples
    --------
    >>> import trimesh
    >>> bar = trimesh.creation.box(extents=[1.0, 1.0, 4.0]).subdivide()
    >>> v = np.asarray(bar.vertices)
    >>> ends = np.flatnonzero(v[:, 2] < -1.9), np.flatnonzero(v[:, 2] > 1.9)
    >>> arap = ARAPDeformer(v, bar.faces, fixed=ends[0], handles=ends[1])
    >>> len(arap.fixed) > 0, len(arap.handle_groups)
    (True, 1)
    """

    def __init__(
        self, vertices: Any, faces: Any = None, fixed: Any = (), handles: Any = (), *, backend: Backend | None = None
    ) -> None:
        v, f = as_mesh(vertices, faces)
        v = v.copy()  # ours to freeze: as_mesh may hand back the caller's array
        v.flags.writeable = False
        n = len(v)
        self.vertices = v
        self.faces = f
        self.fixed = _index_set(fixed, n, "fixed")
        self.handle_groups: tuple[np.ndarray, ...] = tuple(
            _index_set(g, n, f"handle group {k}") for k, g in enumerate(_groups(handles))
        )
        if len(self.handle_groups) == 1 and not len(self.handle_groups[0]):
            self.handle_groups = ()
        self.handles = np.concatenate(self.handle_groups) if self.handle_groups else np.zeros(0, np.int64)
        self._group_of = np.repeat(np.arange(len(self.handle_groups)), [len(g) for g in self.handle_groups])
        constrained = np.concatenate([self.fixed, self.handles])
        dup = _first_duplicate(constrained)
        if dup is not None:
            raise MeshError(f"vertex {dup} is in more than one of the fixed and handle sets")
        self._constrained = constrained

        # Vertices in a non-degenerate triangle carry energy; every part they form needs a
        # constrained vertex, or the Laplacian block of that part is singular.
        live_faces = f[~degenerate_faces(v, f)] if len(f) else f
        active = np.zeros(n, bool)
        active[live_faces.reshape(-1)] = True
        _, labels = connected_components(live_faces, n)
        anchored = np.zeros(labels.max() + 1 if n else 0, bool)
        anchored[labels[constrained]] = True
        loose = active & ~anchored[labels]
        if loose.any():
            first = int(np.flatnonzero(loose)[0])
            size = int(np.count_nonzero(labels == labels[first]))
            parts = len(np.unique(labels[loose]))
            raise MeshError(
                f"{parts} connected mesh part(s) have no fixed or handle vertex "
                f"(the part of vertex {first} has {size} vertices): ARAP cannot "
                "place them; add a handle or fixed vertex there or remove the part"
            )
        is_c = np.zeros(n, bool)
        is_c[constrained] = True
        self._free = np.flatnonzero(active & ~is_c)

        lap = laplacian(v, f, kind="cotangent")
        self.laplacian: sp.csr_matrix = lap
        # One sparsity pattern (every edge plus the whole diagonal) serves all operators.
        coo = lap.tocoo()
        off = coo.row != coo.col
        pattern = sp.csr_matrix(
            (
                np.concatenate([coo.data[off], np.ones(n)]),
                (np.concatenate([coo.row[off], np.arange(n)]), np.concatenate([coo.col[off], np.arange(n)])),
            ),
            shape=(n, n),
        )
        pattern.sort_indices()
        indptr, cols = pattern.indptr, pattern.indices
        rows = np.repeat(np.arange(n), np.diff(indptr))
        diag = cols == rows
        w = np.where(diag, 0.0, pattern.data)

        def on_pattern(data: np.ndarray) -> sp.csr_matrix:
            return sp.csr_matrix((data, cols, indptr), shape=(n, n))

        self._q = on_pattern(np.where(diag, np.bincount(rows, w, minlength=n)[rows], -w))
        # a_b = w_ij (p_i − p_j)_b, c_b its row sums: vertex i's covariance row b is
        # S_i[b, :] = Σ_j a_b,ij (u_i − u_j) and Σ_j ½ w_ij (R_i + R_j)(p_i − p_j) is
        # Σ_b ½ (c_b,i R_i[:, b] + Σ_j a_b,ij R_j[:, b])
        cov, rhs = [], []
        for b in range(3):
            a_b = w * (v[rows, b] - v[cols, b])
            c_b = np.bincount(rows, a_b, minlength=n)[rows]
            cov.append(np.where(diag, c_b, -a_b))
            rhs.append(on_pattern(0.5 * np.where(diag, c_b, a_b))[self._free])
        nnz = len(cols)
        self._cov = sp.csr_matrix(
            (np.concatenate(cov), np.tile(cols, 3), np.concatenate([indptr[:-1], indptr[:-1] + nnz, indptr + 2 * nnz])),
            shape=(3 * n, n),
        )
        self._rhs = rhs
        self._rest_energy = 2.0 * float(np.sum(v * (self._q @ v)))
        q_free = self._q[self._free]
        self._q_fc = q_free[:, constrained].tocsr()
        self._solver = SPDSolver(q_free[:, self._free], backend=backend) if len(self._free) else None

    @property
    def n_vertices(self) -> int:
        """V, the number of vertices.

        Examples
        --------
        >>> import trimesh
        >>> bar = trimesh.creation.box(extents=[1.0, 1.0, 4.0]).subdivide()
        >>> v = np.asarray(bar.vertices)
        >>> ends = np.flatnonzero(v[:, 2] < -1.9), np.flatnonzero(v[:, 2] > 1.9)
        >>> arap = ARAPDeformer(v, bar.faces, fixed=ends[0], handles=ends[1])
        >>> arap.n_vertices == len(v)
        True
        """
        return len(self.vertices)

    @property
    def backend(self) -> str | None:
        """The sparse solver backend in use (None when no vertex is free).

        Examples
        --------
        >>> import trimesh
        >>> bar = trimesh.creation.box(extents=[1.0, 1.0, 4.0]).subdivide()
        >>> v = np.asarray(bar.vertices)
        >>> ends = np.flatnonzero(v[:, 2] < -1.9), np.flatnonzero(v[:, 2] > 1.9)
        >>> arap = ARAPDeformer(v, bar.faces, fixed=ends[0], handles=ends[1])
        >>> arap.backend in ("cholespy", "rigkit", "scipy")
        True
        """
        return None if self._solver is None else self._solver.backend

    # -- handles ---------------------------------------------------------------------------

    def handle_positions(self, targets: Any = None) -> np.ndarray:
        """Target positions of the handle vertices (groups concatenated).

        Parameters
        ----------
        targets : Motor or array_like, optional
            None (rest); a :class:`~rigkit.algebra.motor.Motor` — one motor for all groups or
            one per group, shape (G,), each group moving rigidly from its rest positions; or
            positions (H, 3).

        Returns
        -------
        numpy.ndarray
            (H, 3).

        Examples
        --------
        >>> import trimesh
        >>> bar = trimesh.creation.box(extents=[1.0, 1.0, 4.0]).subdivide()
        >>> v = np.asarray(bar.vertices)
        >>> ends = np.flatnonzero(v[:, 2] < -1.9), np.flatnonzero(v[:, 2] > 1.9)
        >>> arap = ARAPDeformer(v, bar.faces, fixed=ends[0], handles=ends[1])
        >>> moved = arap.handle_positions(Motor.from_translation([0, 0, 1.0]))
        >>> bool(np.allclose(moved - v[arap.handles], [0, 0, 1.0]))
        True
        """
        rest = self.vertices[self.handles]
        if targets is None:
            return rest.copy()
        if isinstance(targets, Motor):
            if targets.single:
                return targets.apply(rest)
            if targets.shape != (len(self.handle_groups),):
                raise MeshError(
                    f"handle motors must have shape () or ({len(self.handle_groups)},)"
                    f" (one per handle group), got {targets.shape}"
                )
            return targets[self._group_of].apply(rest)
        try:
            pos = np.asarray(targets, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise MeshError(f"handle positions are not numeric: {exc}") from None
        if pos.shape != rest.shape:
            raise MeshError(
                f"handle positions must have shape {rest.shape} (one row per handle "
                f"vertex, groups concatenated), got {pos.shape}"
            )
        if not np.isfinite(pos).all():
            bad = int(np.flatnonzero(~np.isfinite(pos).all(axis=1))[0])
            raise MeshError(f"handle position {bad} (vertex {self.handles[bad]}) is not finite")
        return pos

    # -- the two steps ---------------------------------------------------------------------

    def _covariances(self, u: np.ndarray) -> np.ndarray:
        """Stacked covariances (3V, 3): row b·V + i, column c is S_i[b, c] (libigl's layout)."""
        return self._cov @ u

    def _quaternions(self, cov: np.ndarray) -> np.ndarray:
        n = self.n_vertices
        return quaternions_from_components(*(cov[b * n : (b + 1) * n, c] for b in range(3) for c in range(3)))

    def _fit_rotations(self, cov: np.ndarray) -> np.ndarray:
        """Local step: rotation matrices (V, 3, 3) from Horn's dominant eigenvector."""
        return Rotation.from_quat(self._quaternions(cov)).as_matrix()

    def _energy(self, u: np.ndarray, cov: np.ndarray, r: np.ndarray) -> float:
        # Σ_ij w_ij ‖e'_ij − R_i e_ij‖² = 2 tr(UᵀQU) + 2 tr(PᵀQP) − 2 Σ_i tr(R_i S_i)
        n = self.n_vertices
        fit = np.einsum("iab,bia->", r, cov.reshape(3, n, 3))
        return 2.0 * float(np.sum(u * (self._q @ u))) + self._rest_energy - 2.0 * float(fit)

    def rotors(self, positions: Any) -> Motor:
        """The local step: each vertex's optimal rotor for deformed positions.

        Parameters
        ----------
        positions : array_like or ARAPResult
            (V, 3) deformed positions.

        Returns
        -------
        Motor
            (V,) rotations (no translation).

        Examples
        --------
        >>> import trimesh
        >>> bar = trimesh.creation.box(extents=[1.0, 1.0, 4.0]).subdivide()
        >>> v = np.asarray(bar.vertices)
        >>> ends = np.flatnonzero(v[:, 2] < -1.9), np.flatnonzero(v[:, 2] > 1.9)
        >>> arap = ARAPDeformer(v, bar.faces, fixed=ends[0], handles=ends[1])
        >>> r = arap.rotors(v)  # at rest every rotor is the identity
        >>> bool(np.allclose(r.as_matrix()[:, :3, :3], np.eye(3)))
        True
        """
        u = self._as_positions(positions, "positions")
        return Motor.from_quaternion(self._quaternions(self._covariances(u)))

    def energy(self, positions: Any) -> float:
        """ARAP energy of positions with the optimal rotations.

        Parameters
        ----------
        positions : array_like or ARAPResult
            (V, 3) deformed positions.

        Returns
        -------
        float

        Examples
        --------
        >>> import trimesh
        >>> bar = trimesh.creation.box(extents=[1.0, 1.0, 4.0]).subdivide()
        >>> v = np.asarray(bar.vertices)
        >>> ends = np.flatnonzero(v[:, 2] < -1.9), np.flatnonzero(v[:, 2] > 1.9)
        >>> arap = ARAPDeformer(v, bar.faces, fixed=ends[0], handles=ends[1])
        >>> arap.energy(v + [1.0, 2.0, 3.0]) < 1e-20  # a translation costs nothing
        True
        """
        u = self._as_positions(positions, "positions")
        cov = self._covariances(u)
        return self._energy(u, cov, self._fit_rotations(cov))

    def _as_positions(self, x: Any, what: str) -> np.ndarray:
        if isinstance(x, ARAPResult):
            x = x.positions
        try:
            u = np.array(x, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise MeshError(f"{what} are not numeric: {exc}") from None
        if u.shape != self.vertices.shape:
            raise MeshError(f"{what} must have shape {self.vertices.shape}, got {u.shape}")
        if not np.isfinite(u).all():
            bad = int(np.flatnonzero(~np.isfinite(u).all(axis=1))[0])
            raise MeshError(f"{what}: vertex {bad} is not finite")
        return u

    # -- solve -----------------------------------------------------------------------------

    def solve(
        self, targets: Any = None, *, iterations: int = 10, tolerance: float = 0.0, initial: Any = None
    ) -> ARAPResult:
        """Deform the mesh with the handles at ``targets`` (see :meth:`handle_positions`).

        The fixed and handle vertices are placed before the first local step, as libigl does.

        Parameters
        ----------
        targets : Motor or array_like, optional
            As for :meth:`handle_positions` (None: rest).
        iterations : int, optional
            Most local/global iterations (default 10).
        tolerance : float, optional
            With ``tolerance`` > 0, stop once an iteration lowers the energy by no more than
            ``tolerance`` times its value.
        initial : array_like or ARAPResult, optional
            Start: None (the rest mesh), positions (V, 3) such as a previous result or another
            deformer's output, or an :class:`ARAPResult` (warm start).

        Returns
        -------
        ARAPResult

        Examples
        --------
        >>> import trimesh
        >>> bar = trimesh.creation.box(extents=[1.0, 1.0, 4.0]).subdivide()
        >>> v = np.asarray(bar.vertices)
        >>> ends = np.flatnonzero(v[:, 2] < -1.9), np.flatnonzero(v[:, 2] > 1.9)
        >>> arap = ARAPDeformer(v, bar.faces, fixed=ends[0], handles=ends[1])
        >>> res = arap.solve(Motor.from_rotvec([0, 0.5, 0]), iterations=5)
        >>> bool(np.allclose(res.positions[arap.handles], arap.handle_positions(Motor.from_rotvec([0, 0.5, 0]))))
        True
        """
        if not isinstance(iterations, (int, np.integer)) or iterations < 0:
            raise MeshError(f"iterations must be a non-negative integer, got {iterations!r}")
        if not isinstance(tolerance, (int, float, np.floating)) or not (np.isfinite(tolerance) and tolerance >= 0):
            raise MeshError(f"tolerance must be a finite number >= 0, got {tolerance!r}")
        bc = np.concatenate([self.vertices[self.fixed], self.handle_positions(targets)])
        u = self.vertices.copy() if initial is None else self._as_positions(initial, "initial positions")
        u[self._constrained] = bc
        rhs_known = self._q_fc @ bc
        energies: list[float] = []
        converged = False
        done = 0
        for _ in range(int(iterations)):
            cov = self._covariances(u)
            r = self._fit_rotations(cov)
            energies.append(self._energy(u, cov, r))
            if tolerance > 0 and len(energies) > 1 and energies[-2] - energies[-1] <= tolerance * abs(energies[-2]):
                converged = True
                break
            if self._solver is not None:
                rhs = self._rhs[0] @ r[:, :, 0] + self._rhs[1] @ r[:, :, 1] + self._rhs[2] @ r[:, :, 2]
                u[self._free] = self._solver.solve(rhs - rhs_known)
            done += 1
        return ARAPResult(u, done, converged, energies, self)

    def __repr__(self) -> str:
        return (
            f"ARAPDeformer(vertices={self.n_vertices}, fixed={len(self.fixed)}, "
            f"handles={len(self.handles)} in {len(self.handle_groups)} group(s), "
            f"free={len(self._free)}, backend={self.backend!r})"
        )
