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
free for the harmonic interpolation, and never overlap. Where the spline path gives a vertex
at ξ_j the spline value S(ξ_j) (a blend of neighbouring key motors), here the whole band
around ξ_j follows R_j exactly; between bands the blend is harmonic on the surface instead
of a function of λ alone.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rigkit.errors import InputError, MeshError

from skins.weighted import WeightedDeformer
from rigkit.geometry.harmonic import harmonic_weights

__all__ = ["HarmonicSkin", "handles_from_greville", "harmonic_skin_weights"]


def _handle_sets(handles, n_vertices: int) -> list[np.ndarray]:
    """Handles as sorted vertex-index arrays (from index arrays or boolean masks); checked
    non-empty, in range and pairwise disjoint."""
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


def harmonic_skin_weights(vertices, faces, handles, *, weighting: str = "mean_value") -> np.ndarray:
    """Harmonic coordinates (V, n) of the handles, with handle rows exactly one-hot.

    Thin wrapper of `rigkit.harmonic_weights` that validates the handles and refuses a
    vertex no handle reaches (a mesh component without a handle has no harmonic extension).
    """

    v = np.asarray(vertices, dtype=np.float64)
    sets = _handle_sets(handles, v.shape[0])
    if len(sets) == 1:  # a single handle: every vertex follows it
        return np.ones((v.shape[0], 1))
    w = np.asarray(harmonic_weights(v, faces, sets, weighting=weighting), dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(w).all(axis=1) | (np.abs(w.sum(axis=1) - 1) > 1e-6))
    if bad.size:
        raise MeshError(f"vertex {int(bad[0])} is not reached by any handle ({bad.size} vertices): "
                        "give every connected component of the mesh a handle")
    for j, a in enumerate(sets):
        w[a] = 0.0
        w[a, j] = 1.0
    return w


def handles_from_greville(lam, greville, *, band: float = 0.25) -> list[np.ndarray]:
    """Handle vertex sets of the key motors of a B-spline fit, one per Greville abscissa.

    ``lam``: the per-vertex spline-path parameter λ_i (V,); ``greville``: the abscissae ξ_j
    (n,), strictly increasing. Handle j holds the vertices with |λ_i − ξ_j| ≤ band · g_j,
    g_j the distance from ξ_j to its nearest neighbouring abscissa; ``band`` in (0, 0.5)
    keeps neighbouring handles apart. A band no vertex falls in gets the vertices nearest
    ξ_j (all those within 1e-9 of the nearest λ). Raises `MeshError` if the vertices are too
    coarse in λ for the handles to be disjoint.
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
    gaps = np.diff(xi)
    g = np.minimum(np.r_[np.inf, gaps], np.r_[gaps, np.inf])
    out = []
    for j, (x, r) in enumerate(zip(xi, band * g)):
        d = np.abs(lam - x)
        sel = np.flatnonzero(d <= r)
        if sel.size == 0:
            sel = np.flatnonzero(d <= d.min() + 1e-9)
        out.append(sel)
    try:
        return _handle_sets(out, lam.size)
    except InputError as exc:
        raise MeshError(f"handles_from_greville: {exc}; the mesh is too coarse along λ for "
                        f"{xi.size} key motors") from None


class HarmonicSkin(WeightedDeformer):
    """Mesh skinned to n handle motors by surface harmonic coordinates (see module docstring).

    ``HarmonicSkin(vertices, faces, handles, rest_motors=None, k=None)``; `pose` takes the n
    posed handle motors. With ``k`` the weights are truncated to the k largest per vertex
    (k = 4 for a glTF skin); handle vertices stay rigid under truncation (their rows are
    one-hot). Normals: `pose_normals` recomputes them from ``faces``.
    """

    def __init__(self, vertices, faces, handles: Sequence, rest_motors=None, *,
                 k: int | None = None, weighting: str = "mean_value", dtype=np.float64):
        v = np.asarray(vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 3:
            raise MeshError(f"vertices: expected shape (V, 3), got {v.shape}")
        self._handles = _handle_sets(handles, v.shape[0])
        w = harmonic_skin_weights(v, faces, self._handles, weighting=weighting)
        super().__init__(v, w, rest_motors, k=k, faces=faces, dtype=dtype)

    @classmethod
    def from_greville(cls, vertices, faces, lam, greville, rest_key_motors=None, *,
                      band: float = 0.25, k: int | None = None, weighting: str = "mean_value",
                      dtype=np.float64) -> HarmonicSkin:
        """Bind a chain's mesh to the key motors of a B-spline fit (the rig's ``harmonic`` mode).

        ``lam``: per-vertex spline-path parameter; ``greville``: the control points' Greville
        abscissae; ``rest_key_motors``: the fit's key motors at the rest pose. Handle regions
        come from `handles_from_greville`; `pose` then takes the posed key motors.
        """
        handles = handles_from_greville(lam, greville, band=band)
        return cls(vertices, faces, handles, rest_key_motors, k=k, weighting=weighting, dtype=dtype)

    @property
    def handles(self) -> list[np.ndarray]:
        """The handle vertex sets (sorted index arrays)."""
        return self._handles
