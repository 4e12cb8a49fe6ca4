"""Harmonic skinning with motor handles: generalized barycentric coordinates (paper §IV).

n handles H_1..H_n (vertex sets) each carry a motor R_j. The weights are the surface
harmonic coordinates λ_ij of `rigkit.harmonic_weights`: column j is 1 on H_j, 0 on the
other handles and harmonic (discrete Laplace–Beltrami, mean-value weights) elsewhere, so
rows sum to one and, with the positive mean-value weights, lie in [0, 1]. A vertex moves by

    M_i = exp( Σ_j λ_ij log D_j ),      D_j = R_j R̃_j⁰,

so the vertices of H_j move rigidly with D_j and the rest of the mesh interpolates the
handle motions smoothly (`WeightedDeformer`).

Driven by a B-spline fit (the rig's ``harmonic`` mode beside ``spline``): the key motor R_j
of control point j gets the handle region around its Greville abscissa ξ_j along the chain,
`handles_from_greville`: the vertices whose spline-path parameter λ (the harmonic field of
the spline path, §III/§VIII) lies within ``band`` × (distance to the nearest neighbouring
abscissa) of ξ_j. For the default band of 1/4, consecutive regions leave half of each gap
free for the harmonic interpolation, and never overlap; on a coarse mesh a key whose band
holds no vertex takes the nearest vertex no other handle holds. Where the spline path gives a vertex
at ξ_j the spline value S(ξ_j) (a blend of neighbouring key motors), here the whole band
around ξ_j follows R_j exactly; between bands the blend is harmonic on the surface instead
of a function of λ alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, DTypeLike

from rigkit.errors import InputError, MeshError
from rigkit.geometry.harmonic import harmonic_weights
from rigkit.geometry.laplacian import Kind
from skins.weighted import MotorLike, WeightedDeformer

__all__ = ["HarmonicSkin", "handles_from_greville", "harmonic_skin_weights"]


def _handle_sets(handles: Any, n_vertices: int) -> list[np.ndarray]:
    """Handles as sorted vertex-index arrays, checked.

    Handles as sorted vertex-index arrays (from index arrays or boolean masks); checked
    non-empty, in range and pairwise disjoint.
    """
    if isinstance(handles, np.ndarray) and handles.dtype == bool and handles.ndim == 2:
        handles = list(handles)
    out = []
    for j, h in enumerate(handles):
        a = np.asarray(h)
        if a.dtype == bool:
            if a.shape != (n_vertices,):
                raise InputError(f"handle {j}: boolean mask of shape {a.shape}, expected ({n_vertices},)")
            a = np.flatnonzero(a)
        elif a.size and not np.issubdtype(a.dtype, np.integer):
            raise InputError(f"handle {j}: expected vertex indices or a boolean mask, got {a.dtype}")
        a = np.unique(a.astype(np.int64).ravel())
        if a.size == 0:
            raise InputError(f"handle {j} is empty")
        if a[0] < 0 or a[-1] >= n_vertices:
            raise InputError(f"handle {j}: vertex index out of range 0..{n_vertices - 1}")
        out.append(a)
    if not out:
        raise InputError("handles: need at least one handle")
    owner = np.full(n_vertices, -1)
    for j, a in enumerate(out):
        clash = a[owner[a] >= 0]
        if clash.size:
            raise InputError(f"handles {int(owner[clash[0]])} and {j} share vertex {int(clash[0])}")
        owner[a] = j
    return out


def harmonic_skin_weights(
    vertices: ArrayLike,
    faces: ArrayLike,
    handles: Sequence[ArrayLike],
    *,
    weighting: Kind = "mean_value",
    weld: bool = True,
) -> np.ndarray:
    """Harmonic coordinates of the handles, with handle rows exactly one-hot.

    Thin wrapper of :func:`rigkit.geometry.harmonic.harmonic_weights` that validates the
    handles and refuses a vertex no handle reaches (a mesh component without a handle has
    no harmonic extension). Solved on the welded surface, so seam copies get equal rows.

    Parameters
    ----------
    vertices : array_like
        (V, 3) positions.
    faces : array_like
        (F, 3) vertex indices.
    handles : sequence of array_like
        n vertex index arrays or boolean masks, pairwise disjoint.
    weighting : str, optional
        ``"mean_value"`` (default), ``"cotangent"`` (``"cotan"``) or ``"uniform"``.
    weld : bool, optional
        Merge coincident vertices for the solve (default True).

    Returns
    -------
    numpy.ndarray
        (V, n) float64, rows summing to one.

    Examples
    --------
    >>> v = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]]
    >>> f = [[0, 1, 4], [0, 4, 3], [1, 2, 4], [2, 5, 4]]
    >>> harmonic_skin_weights(v, f, [[0, 3], [2, 5]], weighting="cotan").round(12).tolist()
    [[1.0, 0.0], [0.5, 0.5], [0.0, 1.0], [1.0, 0.0], [0.5, 0.5], [0.0, 1.0]]
    """
    v = np.asarray(vertices, dtype=np.float64)
    sets = _handle_sets(handles, v.shape[0])
    if len(sets) == 1:  # a single handle: every vertex follows it
        return np.ones((v.shape[0], 1))
    w = np.asarray(harmonic_weights(v, faces, sets, weighting=weighting, weld=weld), dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(w).all(axis=1) | (np.abs(w.sum(axis=1) - 1) > 1e-6))
    if bad.size:
        raise MeshError(
            f"vertex {int(bad[0])} is not reached by any handle ({bad.size} vertices): "
            "give every connected component of the mesh a handle"
        )
    for j, a in enumerate(sets):
        w[a] = 0.0
        w[a, j] = 1.0
    return w


def handles_from_greville(lam: ArrayLike, greville: ArrayLike, *, band: float = 0.25) -> list[np.ndarray]:
    """Handle vertex sets of the key motors of a B-spline fit, one per Greville abscissa.

    Handle j holds the vertices with |λ_i − ξ_j| ≤ band · g_j, g_j the distance from ξ_j
    to its nearest neighbouring abscissa; with ``band`` < 1/2 such a vertex is nearer ξ_j
    than any other abscissa, so every vertex is in at most one handle. On a coarse mesh a
    band can hold no vertex; that key then takes the nearest vertex no handle holds (and
    every other free vertex at exactly the same λ, such as the copies of a seam vertex or
    a ring of a tube, as long as enough free vertices remain for the keys still without
    one). Keys are served nearest first. This works on any mesh with at least as many
    vertices as keys, and the handles are disjoint and non-empty, so
    :func:`harmonic_skin_weights` over them is a partition of unity, exact at rest.

    Parameters
    ----------
    lam : array_like
        (V,) the per-vertex spline-path parameter λ_i (finite).
    greville : array_like
        (n,) the abscissae ξ_j, strictly increasing.
    band : float, optional
        Half-width of a handle as a fraction of g_j, in (0, 0.5); default 0.25 (consecutive
        handles leave half of each gap to the harmonic interpolation).

    Returns
    -------
    list of numpy.ndarray
        n sorted int64 index arrays, pairwise disjoint, none empty.

    Raises
    ------
    MeshError
        If there are fewer vertices than keys.

    Examples
    --------
    Four vertices along λ and three keys: the middle key's band is empty, so it takes the
    nearest vertex no other key holds.

    >>> [h.tolist() for h in handles_from_greville([0.0, 0.3, 0.62, 1.0], [0.0, 0.5, 1.0], band=0.1)]
    [[0], [2], [3]]
    """
    lam = np.asarray(lam, dtype=np.float64).ravel()
    xi = np.asarray(greville, dtype=np.float64).ravel()
    if not np.isfinite(lam).all() or lam.size == 0:
        raise InputError("lam: expected a non-empty array of finite spline parameters")
    if xi.size < 1 or not np.isfinite(xi).all() or np.any(np.diff(xi) <= 0):
        raise InputError(f"greville: expected strictly increasing finite abscissae, got {xi}")
    if not 0 < band < 0.5:
        raise InputError(f"band: expected a value in (0, 0.5), got {band}")
    if xi.size == 1:
        return [np.arange(lam.size)]
    if lam.size < xi.size:
        raise MeshError(
            f"handles_from_greville: {lam.size} vertices cannot hold {xi.size} key handles "
            "(one vertex at least per key)"
        )
    gaps = np.diff(xi)
    g = np.minimum(np.r_[np.inf, gaps], np.r_[gaps, np.inf])
    owner = np.full(lam.size, -1)
    out: list[np.ndarray] = []
    for j, (x, r) in enumerate(zip(xi, band * g, strict=True)):
        sel = np.flatnonzero(np.abs(lam - x) <= r)  # disjoint: r < half the gap on both sides
        owner[sel] = j
        out.append(sel)
    waiting = [j for j, h in enumerate(out) if h.size == 0]
    while waiting:
        free = np.flatnonzero(owner < 0)
        if free.size == 0:  # every vertex is in some band: the key takes its nearest vertex from a band of two or more
            j = waiting.pop(0)
            sizes = np.bincount(owner[owner >= 0], minlength=xi.size)
            can = np.flatnonzero((owner >= 0) & (sizes[np.maximum(owner, 0)] > 1))
            v = int(can[np.argmin(np.abs(lam[can] - xi[j]))])
            out[owner[v]] = out[owner[v]][out[owner[v]] != v]
            owner[v] = j
            out[j] = np.array([v], dtype=np.int64)
            continue
        # the waiting key nearest to a free vertex goes first (ties: the lower key)
        d = np.abs(lam[free][None, :] - xi[waiting][:, None])
        k, i = np.unravel_index(np.argmin(d), d.shape)
        j = waiting.pop(int(k))
        same = free[lam[free] == lam[free[i]]]
        spare = free.size - len(waiting)  # leave one free vertex for every key still waiting
        sel = same if same.size <= spare else np.r_[free[i], same[same != free[i]][: spare - 1]]
        sel = np.sort(sel)
        owner[sel] = j
        out[j] = sel
    return out


class HarmonicSkin(WeightedDeformer):
    """Mesh skinned to n handle motors by surface harmonic coordinates (see module docstring).

    `pose` takes the n posed handle motors. Handle vertices stay rigid, also under
    truncation (their rows are one-hot). Normals: `pose_normals` recomputes them from
    ``faces``.

    Parameters
    ----------
    vertices : array_like
        (V, 3) rest positions.
    faces : array_like
        (F, 3) vertex indices.
    handles : sequence of array_like
        n disjoint vertex index arrays or boolean masks.
    rest_motors : Motor, optional
        The n handles' rest motors (identity if None).
    k : int, optional
        Keep the k largest weights per vertex (k = 4 for a glTF skin).
    weighting : str, optional
        The Laplacian weighting (:func:`harmonic_skin_weights`).
    dtype : numpy dtype, optional
        Posing precision, float64 (default) or float32.

    Examples
    --------
    >>> from rigkit.algebra.motor import Motor
    >>> v = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]]
    >>> f = [[0, 1, 4], [0, 4, 3], [1, 2, 4], [2, 5, 4]]
    >>> skin = HarmonicSkin(v, f, [[0, 3], [2, 5]])
    >>> up = Motor.from_translation([[0, 0, 0], [0, 0, 1.0]])
    >>> skin.pose(up)[:, 2].round(12).tolist()
    [0.0, 0.5, 1.0, 0.0, 0.5, 1.0]
    """

    def __init__(
        self,
        vertices: ArrayLike,
        faces: ArrayLike,
        handles: Sequence[ArrayLike],
        rest_motors: MotorLike | None = None,
        *,
        k: int | None = None,
        weighting: Kind = "mean_value",
        dtype: DTypeLike = np.float64,
    ) -> None:
        v = np.asarray(vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 3:
            raise MeshError(f"vertices: expected shape (V, 3), got {v.shape}")
        self._handles = _handle_sets(handles, v.shape[0])
        w = harmonic_skin_weights(v, faces, self._handles, weighting=weighting)
        super().__init__(v, w, rest_motors, k=k, faces=faces, dtype=dtype)

    @classmethod
    def from_greville(
        cls,
        vertices: ArrayLike,
        faces: ArrayLike,
        lam: ArrayLike,
        greville: ArrayLike,
        rest_key_motors: MotorLike | None = None,
        *,
        band: float = 0.25,
        k: int | None = None,
        weighting: Kind = "mean_value",
        dtype: DTypeLike = np.float64,
    ) -> HarmonicSkin:
        """Bind a chain's mesh to the key motors of a B-spline fit (the rig's ``harmonic`` mode).

        Handle regions come from :func:`handles_from_greville`; `pose` then takes the posed
        key motors.

        Parameters
        ----------
        vertices, faces : array_like
            The mesh.
        lam : array_like
            (V,) per-vertex spline-path parameter.
        greville : array_like
            (K,) the control points' Greville abscissae.
        rest_key_motors : Motor, optional
            The fit's K key motors at the rest pose.
        band, k, weighting, dtype
            As for :func:`handles_from_greville` and :class:`HarmonicSkin`.

        Returns
        -------
        HarmonicSkin

        Examples
        --------
        >>> v = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]]
        >>> f = [[0, 1, 4], [0, 4, 3], [1, 2, 4], [2, 5, 4]]
        >>> skin = HarmonicSkin.from_greville(v, f, [0, 0.5, 1, 0, 0.5, 1], [0.0, 0.5, 1.0])
        >>> [h.tolist() for h in skin.handles]
        [[0, 3], [1, 4], [2, 5]]
        """
        handles = handles_from_greville(lam, greville, band=band)
        return cls(vertices, faces, handles, rest_key_motors, k=k, weighting=weighting, dtype=dtype)

    @property
    def handles(self) -> list[np.ndarray]:
        """The handle vertex sets (sorted index arrays).

        Examples
        --------
        >>> v, f = [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]
        >>> [h.tolist() for h in HarmonicSkin(v, f, [[1, 0], [2]]).handles]
        [[0, 1], [2]]
        """
        return self._handles
