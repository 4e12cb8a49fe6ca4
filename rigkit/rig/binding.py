"""Binding one IK chain to a character: its joints, limits, vertices, field and deformer.

A :class:`ChainBinding` is built once per chain (:meth:`ChainBinding.build`) and is
immutable afterwards; posing reads it and never writes to it. It holds, in the chain's
*rest space* (world coordinates of the rest pose):

- the IK points: the chain's joints root → tip, plus an *end site* past a leaf tip joint
  (at the far end of the vertices skinned to it, along the last bone), so that a tail, a
  hand or a foot is posed to its end; the :class:`ik.Chain` with cones, hinges and pole;
- the vertices the chain's motor deformer moves and how much: each vertex's *share*, its
  skin weight on the chain's bones (the joints root … tip, the tip's own bone included when
  there is an end site); the character's own skinning keeps the rest of each vertex, so the
  deformer and the skeleton blend continuously by the skin weights. A bone another chain of
  the rig bends too (the chest both arms start from) is in no chain's share: it has one
  motion, the skeleton's, and its vertices follow it (see :mod:`rigkit.rig.groups`);
- the harmonic field λ (0 where the chain has no share, 1 on the chain's tip; solved on the
  welded surface, so copies of a seam vertex agree) and each vertex's chain parameter u:
  λ mapped monotonically onto the chain's arc-length parameter (see :func:`monotone_map`);
- the key-motor fit (a clamped B-spline in log space; the first key held at the chain's base
  frame and the last at its tip frame, so the limb stays attached to the body and its end
  follows the solved tip exactly) and the deformer over the chain's vertices.

A chain below another one (an arm below a spine) is posed in its rest space and then carried
by the motion of its root's parent joint; see :mod:`rigkit.rig.rig`.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, cast, get_args

import numpy as np

from ik.chain import Chain
from ik.constraints import BallSocket, Hinge
from ik.frames import rest_frames
from rigkit.algebra import Motor, rigid_matrix
from rigkit.algebra import kernels as K
from rigkit.algebra.interpolate import hermite, pchip_slopes
from rigkit.cache import memoized
from rigkit.errors import RigError, RigkitError, did_you_mean
from rigkit.geometry.harmonic import harmonic_field
from rigkit.geometry.laplacian import Kind
from rigkit.jit import kernel
from rigkit.model import Character
from rigkit.rig.frame import fit_samples
from rigkit.rig.limbs import end_site
from rigkit.rig.spec import DEFAULT_KEYS, ChainSpec, RigSpec, max_keys
from skins.bases import Basis, bspline
from skins.fit import KeyFitter, SplineFit, path_motions, unwrap_logs
from skins.harmonic_skin import handles_from_greville, harmonic_skin_weights
from skins.spline_path import SplinePathDeformer
from skins.weighted import WeightedDeformer

#: the steepest λ → u map kept (du/dλ); a steeper one falls back to u = λ (see monotone_map)
MAX_MAP_SLOPE = 4.0
#: a hinge bends at most this far from its rest angle (radians; a knee or an elbow)
HINGE_RANGE = (0.0, np.radians(165.0))


def project_on_polyline(points: np.ndarray, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chord parameter u ∈ [0, 1] of each point's nearest point on a polyline, and the distance.

    Parameters
    ----------
    points : (N, 3) array
    joints : (n+1, 3) array, the polyline's vertices in order

    Returns
    -------
    u : (N,) array, arc length to the nearest point over the total length
    distance : (N,) array

    Examples
    --------
    >>> u, d = project_on_polyline(np.array([[0.5, 1.0, 0.0]]), np.array([[0.0, 0, 0], [1.0, 0, 0]]))
    >>> float(u[0]), float(d[0])
    (0.5, 1.0)
    """
    p = np.ascontiguousarray(points, dtype=np.float64)
    q = np.ascontiguousarray(joints, dtype=np.float64)
    u, d = np.empty(len(p)), np.empty(len(p))
    _project(p, q, u, d)
    return u, d


@kernel
def _project(points: np.ndarray, joints: np.ndarray, u: np.ndarray, dist: np.ndarray) -> None:
    """:func:`project_on_polyline` into ``u`` and ``dist``, in one pass over the points.

    A binding projects every vertex of its region (the default rig's start-up, six regions).
    The first nearest segment wins a tie, as a strict ``<`` over the segments in order gives.
    """
    n = joints.shape[0] - 1
    total = 0.0
    for i in range(n):
        total += math.sqrt(
            (joints[i + 1, 0] - joints[i, 0]) ** 2
            + (joints[i + 1, 1] - joints[i, 1]) ** 2
            + (joints[i + 1, 2] - joints[i, 2]) ** 2
        )
    for v in range(points.shape[0]):
        best, at, along = math.inf, 0.0, 0.0
        for i in range(n):
            sx = joints[i + 1, 0] - joints[i, 0]
            sy = joints[i + 1, 1] - joints[i, 1]
            sz = joints[i + 1, 2] - joints[i, 2]
            rx, ry, rz = points[v, 0] - joints[i, 0], points[v, 1] - joints[i, 1], points[v, 2] - joints[i, 2]
            ll = sx * sx + sy * sy + sz * sz
            t = min(max((rx * sx + ry * sy + rz * sz) / ll, 0.0), 1.0)
            dx, dy, dz = rx - t * sx, ry - t * sy, rz - t * sz
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            if d < best:
                best, at = d, (along + t * math.sqrt(ll)) / total
            along += math.sqrt(ll)
        u[v], dist[v] = at, best


def monotone_map(lam: np.ndarray, u: np.ndarray, bins: int = 64) -> Callable[[np.ndarray], np.ndarray]:
    """A monotone map λ → u through the median λ of the vertices binned by their projection u.

    A harmonic field on a limb is not proportional to arc length (on a tapering tail it runs
    faster where the tail is thin: the flux through each cross-section is the same). The map
    sends each vertex to the part of the chain that belongs to it while keeping the field's
    smoothness (monotone cubic, PCHIP). A degenerate field, or one measured so coarsely that
    the map would be steeper than :data:`MAX_MAP_SLOPE`, maps by the identity.

    Parameters
    ----------
    lam : numpy.ndarray
        (N,) the harmonic field λ at the vertices.
    u : numpy.ndarray
        (N,) each vertex's projection onto the chain, in [0, 1].
    bins : int, optional
        The number of bins along u.

    Returns
    -------
    callable
        Maps λ values (array) to u values in [0, 1].

    Examples
    --------
    >>> u = np.linspace(0, 1, 2000)
    >>> to_u = monotone_map(0.5 * u + 0.5 * u**2, u)   # a field that runs behind the chain parameter
    >>> round(float(to_u(np.array([0.375]))[0]), 2)
    0.5
    """
    # vertices beyond either end of the chain project onto the end itself: they say nothing
    # about how λ grows along the chain, and would put a cliff into the map just past the root
    inside = (u > 1e-9) & (u < 1.0 - 1e-9)
    lam, u = lam[inside], u[inside]
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.searchsorted(edges, u, side="right") - 1, 0, bins - 1)
    # one sort by bin, then λ, instead of a mask and a median per bin (a rig build runs this
    # per chain); each bin's median is then np.median's, the middle value or the mean of two
    by_bin = lam[np.lexsort((lam, which))]
    counts = np.bincount(which, minlength=bins)
    starts = np.concatenate([[0], np.cumsum(counts)])
    us, ls = [0.0], [0.0]
    for b in range(bins):
        n = int(counts[b])
        if n >= 3:
            seg = by_bin[starts[b] : starts[b + 1]]
            k = n // 2
            median = np.nan if np.isnan(seg[-1]) else seg[k] if n % 2 else (seg[k - 1] + seg[k]) / 2
            us.append(0.5 * (edges[b] + edges[b + 1]))
            ls.append(float(median))
    us.append(1.0)
    ls.append(1.0)
    ls_arr = np.maximum.accumulate(np.clip(ls, 0.0, 1.0))
    # PCHIP needs strictly increasing abscissae: keep the first u of each λ plateau.
    lx, uy = [ls_arr[0]], [us[0]]
    for lv, uv in zip(ls_arr[1:], us[1:], strict=True):
        if lv > lx[-1] + 1e-9:
            lx.append(lv)
            uy.append(uv)
    steepest = (
        max((b - a) / (d - c) for a, b, c, d in zip(uy[:-1], uy[1:], lx[:-1], lx[1:], strict=True))
        if len(lx) >= 2
        else np.inf
    )
    if len(lx) < 2 or steepest > MAX_MAP_SLOPE:
        # too few vertices along the chain to measure the field's pace (a short neck bone, a
        # coarse mesh): a steep map would tear what λ keeps smooth, so λ itself is the parameter
        return lambda x: np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    knots, values = np.array(lx), np.array(uy)
    slopes = pchip_slopes(knots, values)  # scipy's PchipInterpolator, to the bit
    return lambda x: np.clip(hermite(knots, values, slopes, np.clip(x, 0.0, 1.0)), 0.0, 1.0)


def frame_motors(rotations: np.ndarray, origins: np.ndarray) -> Motor:
    """Motors of frames given as rotations (..., 3, 3) placed at origins (..., 3).

    Parameters
    ----------
    rotations : numpy.ndarray
        (..., 3, 3) rotation matrices.
    origins : numpy.ndarray
        (..., 3) the frames' origins.

    Returns
    -------
    Motor
        (...) the frames' motors.

    Examples
    --------
    >>> m = frame_motors(np.repeat(np.eye(3)[None], 2, axis=0), np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    >>> m.shape, m.apply(np.zeros((2, 3))).tolist()
    ((2,), [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    """
    return Motor.from_matrix(rigid_matrix(rotations, origins))


def sample_parameters(cum: np.ndarray) -> np.ndarray:
    """The fit's sample parameters for joints at arc-length parameters ``cum`` (m+1,).

    The samples are the root, then each bone's midpoint and, between bones, the joint, then
    the tip (2m + 1 + 1).

    Parameters
    ----------
    cum : numpy.ndarray
        (m+1,) the joints' arc-length parameters, 0 … 1.

    Returns
    -------
    numpy.ndarray
        (2m + 1,) the sample parameters, 0 … 1.

    Examples
    --------
    >>> sample_parameters(np.array([0.0, 0.5, 1.0])).tolist()   # two bones
    [0.0, 0.25, 0.5, 0.75, 1.0]
    """
    mids = 0.5 * (cum[:-1] + cum[1:])
    inner = cum[1:-1]
    u = np.empty(2 * len(mids) - 1)
    u[0::2], u[1::2] = mids, inner
    return np.concatenate([[0.0], u, [1.0]])


@dataclass(frozen=True, eq=False)
class PoseFit:
    """The key-motor fit of a chain's solved poses, factorized once.

    The first key is held at the base frame, the last at the tip frame.

    Examples
    --------
    >>> from rigkit.rig import RigSpec
    >>> from rigkit.shapes import skinned_tentacle
    >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
    >>> b = ChainBinding.build(character, spec.chains[0], spec)
    >>> b.keys_fit.bones, b.keys_fit.rest_frames.shape
    (6, (7, 3, 3))
    """

    fitter: KeyFitter
    base_inv: Motor
    rest_frames: np.ndarray  #: (n+1, 3, 3) rest frames of the IK points
    bones: int  #: m, the bones the spline runs along (joints root … tip)

    def fit(self, rotations: np.ndarray, positions: np.ndarray) -> SplineFit:
        """Key motors (relative to the base) of a solved pose.

        ``rotations`` (n+1, 3, 3) are the IK result's rotations from rest, ``positions``
        (n+1, 3) its points (rest space).

        Samples, along the joints' arc length: the base frame at the root (u = 0); bone i's
        frame at its midpoint and, at each inner joint, the frame halfway between the two
        bones' rotations, placed on the joint (so the path goes through the joints instead of
        cutting the corner a bend makes); the last bone's frame again at the tip (u = 1).
        Holding the last key there makes the path end exactly on the last bone's motion, which
        is what the tip joint's own vertices blend with by their skin weights.

        Parameters
        ----------
        rotations : numpy.ndarray
            (n+1, 3, 3) the IK result's rotations from rest.
        positions : numpy.ndarray
            (n+1, 3) the IK result's points (rest space).

        Returns
        -------
        SplineFit
            The fitted key logs, relative to the base.

        Examples
        --------
        >>> from rigkit.rig import RigSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
        >>> b = ChainBinding.build(character, spec.chains[0], spec)
        >>> still = np.repeat(np.eye(3)[None], 7, axis=0)   # no joint rotated: the rest pose
        >>> fit = b.keys_fit.fit(still, b.rest_points)
        >>> fit.key_logs.shape, bool(np.allclose(fit.key_logs, b.rest_fit.key_logs))
        ((4, 6), True)
        """
        rel = Motor(self._samples(rotations, positions), normalize=False)
        return self.fitter.fit(rel, fixed={len(self.fitter.basis) - 1: rel[-1]})

    def scale_logs(self, across: float, along: float) -> np.ndarray:
        """Key log scales (K, 2) of a stretched chain: ln c across its bones and ln s along them.

        Column 0 is the seventh channel of the similarity frames (the dilation of each
        cross-section); column 1 scales a vertex's offset along its frame's bone axis, which
        is a displacement in the chain's parameter and so stretches with the bones (see
        :meth:`skins.spline_path.SplinePathDeformer.pose`). The stretch is uniform along the
        chain, so every key takes the values but the first, which is held at 0 like the motors'
        base key: where the limb meets the body it keeps the body's shape. A B-spline is
        variation diminishing, so each channel then rises monotonically from the body's to the
        limb's over the first key's support. (A least-squares fit of the samples, 0 at the base
        and ln c past it, rings instead: for ln c = −0.13 it gave keys 0, −0.30, −0.05, −0.13,
        a limb pinched and bulging along its length.)

        Parameters
        ----------
        across : float
            ln c, the log of the cross-sections' scale (:mod:`skins.stretch`).
        along : float
            ln s, the log of the bones' stretch.

        Returns
        -------
        numpy.ndarray
            (K, 2) the keys; 0 at the first.

        Examples
        --------
        >>> from rigkit.rig import RigSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
        >>> b = ChainBinding.build(character, spec.chains[0], spec)
        >>> b.keys_fit.scale_logs(-0.2, 0.4)[[0, -1]].tolist()
        [[0.0, 0.0], [-0.2, 0.4]]
        """
        keys = np.tile([float(across), float(along)], (len(self.fitter.basis), 1))
        keys[0] = 0.0
        return keys

    def fit_logs(self, rotations: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, float]:
        """:meth:`fit`'s key logs and largest log residual, without the motors (the per-frame fit).

        Parameters
        ----------
        rotations : numpy.ndarray
            (n+1, 3, 3) the IK result's rotations from rest.
        positions : numpy.ndarray
            (n+1, 3) the IK result's points (rest space).

        Returns
        -------
        key_logs : numpy.ndarray
            (K, 6) the fitted key logs, relative to the base.
        max_residual : float
            The largest per-sample log residual norm.

        Examples
        --------
        >>> from rigkit.rig import RigSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
        >>> b = ChainBinding.build(character, spec.chains[0], spec)
        >>> logs, worst = b.keys_fit.fit_logs(np.repeat(np.eye(3)[None], 7, axis=0), b.rest_points)
        >>> bool(np.array_equal(logs, b.rest_fit.key_logs)), worst == b.rest_fit.max_residual
        (True, True)
        """
        logs = K.log(self._samples(rotations, positions))
        x, _, _, largest = self.fitter.fit_logs(logs, {len(self.fitter.basis) - 1: logs[-1]})
        return x, largest

    def _samples(self, rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """The fit's samples relative to the base, motor components (2m + 1, 8).

        See :func:`rigkit.rig.frame.fit_samples`; raw arrays, as a frame fits every chain.
        """
        samples = fit_samples(
            np.ascontiguousarray(rotations, dtype=np.float64),
            np.ascontiguousarray(positions, dtype=np.float64),
            self.rest_frames,
            self.bones,
        )
        return K.product(self.base_inv.as_array().reshape(1, 8), samples)


@dataclass(frozen=True, eq=False)
class ChainBinding:
    """One chain bound to a character (see the module docstring). Build with :meth:`build`.

    Examples
    --------
    >>> from rigkit.rig import RigSpec
    >>> from rigkit.shapes import skinned_tentacle
    >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
    >>> b = ChainBinding.build(character, spec.chains[0], spec)
    >>> b.name, b.n_keys, b.region.shape, b.lam.shape
    ('chain', 4, (592,), (768,))
    """

    spec: ChainSpec
    joint_ids: tuple[int, ...] | None  #: skeleton joints root … tip (None: explicit positions)
    parent: int  #: the root's parent joint (-1: none; the chain's base is fixed)
    has_end_site: bool
    chain: Chain  #: FABRIK chain over the IK points (rest space)
    pole: np.ndarray | None  #: (3,) rest-space pole or None
    pole_angle: float  #: the rest pose's bend angle from the pole (0.0 without one; ik.Chain.bend_angle)
    bones: tuple[int, ...]  #: skeleton joints whose skin weight is the chain's share
    region: np.ndarray  #: (R,) vertex indices the deformer moves
    share: np.ndarray  #: (R,) how much of each region vertex the deformer takes
    tip_set: np.ndarray  #: vertex indices held at λ = 1
    lam: np.ndarray  #: (V,) harmonic field (NaN where no constraint reaches)
    u: np.ndarray  #: (R,) chain parameter of each region vertex
    sample_u: np.ndarray  #: (n+2,) parameters of the fit samples
    basis: Basis
    keys_fit: PoseFit
    base: Motor  #: the chain's base frame (root joint at rest)
    base_inv: Motor
    rest_fit: SplineFit
    rest_keys: Motor  #: (K,) absolute rest key motors B exp(X⁰_j)
    tolerance: float  #: IK tolerance in scene units
    max_iterations: int
    weighting: Kind  #: Laplacian weights of the fields

    @property
    def name(self) -> str:
        """The chain's name (from its spec).

        Examples
        --------
        >>> from rigkit.rig import RigSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
        >>> b = ChainBinding.build(character, spec.chains[0], spec)
        >>> b.name
        'chain'
        """
        return self.spec.name

    @property
    def rest_points(self) -> np.ndarray:
        """(n+1, 3) rest IK points (joints, then the end site when there is one).

        Examples
        --------
        >>> from rigkit.rig import RigSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
        >>> b = ChainBinding.build(character, spec.chains[0], spec)
        >>> b.rest_points.shape, b.has_end_site
        ((7, 3), False)
        """
        return self.chain.positions

    @property
    def rest_joints(self) -> np.ndarray:
        """(m+1, 3) rest positions of the chain's joints root … tip (the spline's polyline).

        Examples
        --------
        >>> from rigkit.rig import RigSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
        >>> b = ChainBinding.build(character, spec.chains[0], spec)
        >>> b.rest_joints[[0, -1]].tolist()
        [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]]
        """
        return self.chain.positions[: self.keys_fit.bones + 1]

    @property
    def rest_effector(self) -> np.ndarray:
        """(3,) where the chain's effector (its last IK point) is at rest.

        Examples
        --------
        >>> from rigkit.rig import RigSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
        >>> b = ChainBinding.build(character, spec.chains[0], spec)
        >>> b.rest_effector.tolist()
        [2.0, 0.0, 0.0]
        """
        return self.chain.positions[-1].copy()

    @property
    def n_keys(self) -> int:
        """The number K of key motors.

        Examples
        --------
        >>> from rigkit.rig import RigSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
        >>> b = ChainBinding.build(character, spec.chains[0], spec)
        >>> b.n_keys
        4
        """
        return len(self.basis)

    def describe(self) -> str:
        """The chain as the user named it: its name and root → tip (or its joint count).

        Returns
        -------
        str
            The description.

        Examples
        --------
        >>> from rigkit.rig import RigSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
        >>> b = ChainBinding.build(character, spec.chains[0], spec)
        >>> b.describe()
        "'chain' ('t0' → 't6')"
        """
        s = self.spec
        body = f"{s.root!r} → {s.tip!r}" if s.positions is None else f"{len(s.positions)} joints"
        return f"{s.name!r} ({body})"

    # ------------------------------------------------------------------ building
    @classmethod
    def build(cls, character: Character, spec: ChainSpec, rig: RigSpec) -> ChainBinding:
        """Bind ``spec`` to ``character`` (rig-wide settings from ``rig``).

        Parameters
        ----------
        character : Character
            The character.
        spec : ChainSpec
            The chain.
        rig : RigSpec
            The rig the chain belongs to (tolerance, weighting, source).

        Returns
        -------
        ChainBinding
            The bound chain.

        Raises
        ------
        RigError
            If the chain cannot be bound; the message names it.

        Examples
        --------
        >>> from rigkit.rig import RigSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
        >>> b = ChainBinding.build(character, spec.chains[0], spec)
        >>> b.spec is spec.chains[0], b.joint_ids
        (True, (1, 2, 3, 4, 5, 6, 7))
        """
        where = f"{rig.source or 'rig'}: chain {spec.name!r}"
        try:
            return _build(cls, character, spec, rig, where)
        except RigError:
            raise
        except RigkitError as exc:  # IK, mesh or fit errors, labelled with the chain
            raise RigError(f"{where}: {exc}") from None

    # ------------------------------------------------------------------ per frame
    def path_motions(self, key_logs: np.ndarray, u: np.ndarray, twist: np.ndarray | None = None) -> Motor:
        """The path's motion from rest at parameters u, S(u) S̃⁰(u) (rest space).

        Key logs (…, K, 6) give motions (…, U); a ``twist`` (…, 2), the chain's angles at its
        root and tip (:mod:`rigkit.rig.twist`), turns the path's frames about its tangent.

        Parameters
        ----------
        key_logs : numpy.ndarray
            (…, K, 6) key logs relative to the base.
        u : numpy.ndarray
            (U,) chain parameters in [0, 1].
        twist : numpy.ndarray, optional
            (…, 2) radians at u = 0 and u = 1.

        Returns
        -------
        Motor
            (…, U) the path's motions from rest.

        Examples
        --------
        >>> from rigkit.rig import RigSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
        >>> b = ChainBinding.build(character, spec.chains[0], spec)
        >>> m = b.path_motions(b.rest_fit.key_logs, np.linspace(0.0, 1.0, 5))
        >>> m.shape, bool(np.allclose(m.log(), 0.0))   # at rest the path does not move
        ((5,), True)
        """
        return path_motions(self.basis, self.base, key_logs, self.rest_fit.key_logs, u, twist)

    def handle_logs(self, key_logs: np.ndarray, twist: np.ndarray | None = None) -> np.ndarray:
        """Logs (K, 6) of the harmonic deformer's handle motions.

        Each handle moves by the path's motion at its key's Greville abscissa (a handle moved
        by its control motor would sit off the path, as a control point sits off its curve).
        A twist turns each handle about the path's tangent; the handles' logs are blended, so
        neighbouring handles must differ by less than a half turn (the spline deformer has no
        such limit: it turns the path's frames per vertex).

        Parameters
        ----------
        key_logs : numpy.ndarray
            (K, 6) key logs relative to the base.
        twist : numpy.ndarray, optional
            (2,) the chain's twist at its root and tip, radians.

        Returns
        -------
        numpy.ndarray
            (K, 6) the handles' motion logs.

        Examples
        --------
        >>> from rigkit.rig import RigSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
        >>> b = ChainBinding.build(character, spec.chains[0], spec)
        >>> logs = b.handle_logs(b.rest_fit.key_logs)
        >>> logs.shape, bool(np.allclose(logs, 0.0))
        ((4, 6), True)
        """
        return unwrap_logs(self.path_motions(key_logs, self.basis.nodes, twist).log())

    def u_full(self, n_vertices: int) -> np.ndarray:
        """(V,) chain parameter of every vertex: u on the region, 1 on the tip set, 0 elsewhere.

        Parameters
        ----------
        n_vertices : int
            The character's vertex count V.

        Returns
        -------
        numpy.ndarray
            (V,) the parameters.

        Examples
        --------
        >>> from rigkit.rig import RigSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
        >>> b = ChainBinding.build(character, spec.chains[0], spec)
        >>> u = b.u_full(character.n_vertices)
        >>> u.shape, float(u.min()), float(u.max())
        ((768,), 0.0, 1.0)
        """
        out = np.zeros(n_vertices)
        out[self.region] = self.u
        out[self.tip_set] = 1.0
        return out


@dataclass(frozen=True, eq=False)
class ChainDeformer:
    """A chain's motor deformer over its region.

    ``"spline"`` is the paper's spline path over the chain parameter u; ``"harmonic"`` is
    harmonic coordinates over one handle per key, each moved by the path's motion at its
    Greville abscissa. Build with :meth:`build`.

    Examples
    --------
    >>> from rigkit.rig import RigSpec
    >>> from rigkit.shapes import skinned_tentacle
    >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
    >>> b = ChainBinding.build(character, spec.chains[0], spec)
    >>> d = ChainDeformer.build(b, character, "harmonic")
    >>> d.kind, d.handle_weights.shape
    ('harmonic', (768, 4))
    """

    kind: str
    binding: ChainBinding
    deformer: WeightedDeformer | SplinePathDeformer
    handle_weights: np.ndarray | None  #: (V, K) harmonic coordinates (harmonic only)
    #: a stretchy chain's harmonic deformer scales each region vertex about its rest path
    #: frame S⁰(u) (the spline path does so in its own frames): the frames' origins (R, 3),
    #: rotations (R, 3, 3), and the vertex's offset in its frame (R, 3); None for the spline
    stretch_frames: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    #: the spline path refines and caches its table per call: one caller at a time
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    @classmethod
    def build(cls, binding: ChainBinding, character: Character, kind: str) -> ChainDeformer:
        """The deformer of ``kind`` (``"spline"`` or ``"harmonic"``) for ``binding`` on ``character``.

        Parameters
        ----------
        binding : ChainBinding
            The chain.
        character : Character
            The character it is bound to.
        kind : str
            ``"spline"`` or ``"harmonic"``.

        Returns
        -------
        ChainDeformer
            The deformer over the chain's region.

        Examples
        --------
        >>> from rigkit.rig import RigSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
        >>> b = ChainBinding.build(character, spec.chains[0], spec)
        >>> d = ChainDeformer.build(b, character, "spline")
        >>> d.kind, d.handle_weights is None
        ('spline', True)
        """
        b = binding
        rest_r = np.asarray(character.vertices, dtype=np.float64)[b.region]
        normals_r = np.asarray(character.normals, dtype=np.float64)[b.region]
        try:
            if kind == "spline":
                return cls(
                    kind,
                    b,
                    SplinePathDeformer(
                        rest_r,
                        b.u,
                        b.rest_keys,
                        b.basis,
                        mode="path",
                        rest_normals=normals_r,
                        rest_logs=b.rest_fit.key_logs,
                    ),
                    None,
                )
            if kind != "harmonic":
                raise RigError(f"unknown deformer {kind!r} (choose from spline, harmonic)")
            handles = handles_from_greville(b.u_full(character.n_vertices), b.basis.nodes)
            w = harmonic_skin_weights(character.vertices, character.faces, handles, weighting=b.weighting)
            d = WeightedDeformer(rest_r, w[b.region], Motor.identity(len(b.basis)), rest_normals=normals_r)
            frames = (b.base * Motor.exp(b.basis(b.u) @ b.rest_fit.key_logs)).as_matrix()
            origin, rot = frames[:, :3, 3], frames[:, :3, :3]
            local = np.einsum("nji,nj->ni", rot, rest_r - origin)
            return cls(kind, b, d, w, stretch_frames=(origin, rot, local))
        except RigError:
            raise
        except RigkitError as exc:
            raise RigError(f"chain {b.name!r}, {kind} deformer: {exc}") from None

    def deform(
        self, key_logs: np.ndarray, twist: np.ndarray | None = None, scale_logs: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Deformed positions and normals (R, 3) of the region (rest space) for key logs (K, 6).

        Parameters
        ----------
        key_logs : numpy.ndarray
            (K, 6) key logs relative to the base.
        twist : numpy.ndarray, optional
            (2,) the chain's twist at its root and tip, radians (:mod:`rigkit.rig.twist`).
        scale_logs : numpy.ndarray, optional
            (K, 2) the keys' log scales across and along a stretched chain
            (:meth:`PoseFit.scale_logs`); None is rigid. The spline path scales each vertex in
            its path frame; harmonic skinning scales each rest vertex in its rest path frame
            (:attr:`stretch_frames`) by the handles' scales blended with its coordinates, then
            moves it with its blended motor.

        Returns
        -------
        positions : numpy.ndarray
            (R, 3) the region's deformed vertices.
        normals : numpy.ndarray
            (R, 3) their normals.

        Examples
        --------
        >>> from rigkit.rig import RigSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character, spec = skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)
        >>> b = ChainBinding.build(character, spec.chains[0], spec)
        >>> positions, normals = ChainDeformer.build(b, character, "spline").deform(b.rest_fit.key_logs)
        >>> positions.shape, bool(np.allclose(positions, character.vertices[b.region]))   # the rest keys: at rest
        ((592, 3), True)
        """
        d = self.deformer
        if isinstance(d, SplinePathDeformer):
            with self.lock:
                return d.pose_and_normals(
                    logs=key_logs, twist=None if twist is None else (twist[0], twist[1]), scale_logs=scale_logs
                )
        logs = self.binding.handle_logs(key_logs, twist)
        if scale_logs is None or not np.any(scale_logs) or self.stretch_frames is None:
            return d.pose_and_normals(logs=logs)
        origin, rot, local = self.stretch_frames
        handles = self.binding.basis(self.binding.basis.nodes) @ scale_logs  # the path's scales at the handles
        f = np.exp(d.blend_logs(handles))[:, [0, 1, 0]]  # (across, along, across) in each frame
        return d.pose_and_normals(logs=logs, sources=origin + np.einsum("nij,nj->ni", rot, f * local))


def _build(cls: type[ChainBinding], character: Character, spec: ChainSpec, rig: RigSpec, where: str) -> ChainBinding:
    V = character.n_vertices
    rest = np.asarray(character.vertices, dtype=np.float64)
    sk = character.skeleton
    joint_ids: tuple[int, ...] | None
    parent = -1
    if spec.positions is not None:
        joint_ids, points, has_end = None, np.asarray(spec.positions, dtype=np.float64), False
    else:
        if sk is None:
            raise RigError(f"{where}: character {character.name!r} has no skeleton; give the chain positions")
        # the lookups' errors name the chain and the field already (no second prefix)
        root, tip = (
            _joint(sk, spec.root, where, "root"),
            _joint(sk, spec.tip, where, "tip"),
        )  # their errors name the chain
        try:
            ids = sk.chain(root, tip)
        except RigkitError as exc:
            raise RigError(f"{where}: {exc}") from None
        joint_ids = tuple(ids)
        parent = int(sk.parents[ids[0]])
        tip = ids[-1]
        leaf = len(sk.children(tip)) == 0
        has_end = (
            spec.end_site if spec.end_site is not None else (rig.version >= 2 and leaf and spec.orientation == "follow")
        )
        points = sk.rest_positions[list(ids)]
        end = end_site(character, tip) if has_end else None
        if end is not None:
            points = np.vstack([points, end])
        elif has_end and spec.end_site:
            raise RigError(f"{where}: end_site = true but no vertex skinned to {spec.tip!r} reaches past it")
        has_end = end is not None
        if len(points) < 2:
            raise RigError(
                f"{where}: the chain {spec.root!r} → {spec.tip!r} has a single joint and no end site; "
                "choose a tip further down the skeleton"
            )
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if np.any(lengths <= 1e-9 * max(1.0, float(np.abs(points).max()))):
        bad = int(np.argmin(lengths))
        raise RigError(f"{where}: bone {bad} has zero length (two joints coincide); drop one of them")
    frames0 = rest_frames(points)
    pole = _pole(sk, spec, where)
    constraints = _constraints(spec, sk, joint_ids, points, frames0, pole, where)
    chain = Chain(points, frames=frames0, constraints=constraints)
    # the spline runs along the joints root … tip; an end site's bone only extends the IK
    joints_polyline = points[:-1] if has_end else points
    n_bones = len(joints_polyline) - 1
    if n_bones < 1:
        raise RigError(f"{where}: the chain has a single joint; choose a root above its tip")
    cum = np.concatenate([[0.0], np.cumsum(chain.lengths[:n_bones])])
    cum /= cum[-1]
    u_proj, _ = project_on_polyline(rest, joints_polyline)

    # which vertices the deformer moves, and how much of each
    bones: tuple[int, ...] = ()
    if spec.region == "skin":
        if sk is None or joint_ids is None or character.weights is None:
            raise RigError(
                f"{where}: region.source = 'skin' needs a skinned character and skeleton joints; "
                "use region.source = 'distance' or 'vertices'"
            )
        # the tip's own vertices follow the tip joint; a bone another chain bends too (a chest
        # both arms start from) has one motion, the skeleton's, and its vertices follow it
        shared = _shared_bones(sk, spec, rig)
        bones = tuple(j for j in joint_ids[:-1] if j not in shared)
        if not bones:
            raise RigError(
                f"{where}: every bone of the chain is shared with another chain; "
                "start it where the other chains end, or end it further down"
            )
        dense = character.dense_weights(copy=False)
        share_full = dense[:, list(bones)].sum(axis=1)
        share_full[share_full < max(spec.threshold, 1e-12)] = 0.0
    else:
        mask = np.zeros(V, dtype=bool)
        if spec.region == "vertices":
            idx = np.asarray(spec.deform, dtype=np.int64)
            if idx.max() >= V:
                raise RigError(f"{where}: region.deform has vertex indices outside 0..{V - 1}")
            mask[idx] = True
        else:
            if spec.radius is None:  # ChainSpec.check requires it for region.source = 'distance'
                raise RigError(f"{where}: region.source = 'distance' needs a positive region.radius")
            mask = project_on_polyline(rest, points)[1] <= float(spec.radius)
        share_full = mask.astype(np.float64)
    region = np.flatnonzero(share_full > 0)
    if region.size == 0:
        raise RigError(
            f"{where}: no vertex is skinned to the chain's bones (region {spec.region!r}); "
            "check root/tip, or use region.source = 'distance'"
        )

    # λ's constraints: 1 on the chain's tip, 0 where the chain has no share
    tip_set = _tip_set(character, spec, joint_ids, has_end, share_full, u_proj, cum, sk)
    if tip_set.size == 0:
        raise RigError(f"{where}: no vertex lies at the chain's tip; extend the chain or its region")
    fixed = share_full == 0
    fixed[tip_set] = False
    if not fixed.any():  # the chain moves the whole mesh: hold the part around its root
        fixed = u_proj <= 0.5 * cum[1]
        fixed[tip_set] = False
    if not fixed.any():
        raise RigError(f"{where}: every vertex is at the chain's tip; the chain needs more bones")
    weighting = _weighting(rig.weighting, where)
    # from the disk cache inside a rigkit.cache scope (the default rig's), else solved
    lam = memoized(
        harmonic_field,
        rest,
        np.asarray(character.faces),
        np.flatnonzero(fixed),
        tip_set,
        weighting=weighting,
        weld=True,
        unconstrained=-1.0,
        check=lambda f: f.shape == (V,) and f.dtype == np.float64 and bool(np.isfinite(f).all()),
    )
    lam = np.where(lam < 0.0, np.nan, lam)  # -1: a piece no constraint reaches
    lam_r = lam[region]
    lost = ~np.isfinite(lam_r)
    lam_r = np.where(lost, u_proj[region], lam_r)  # pieces no constraint reaches: their projection
    to_u = monotone_map(lam_r, u_proj[region])
    u = to_u(lam_r)
    u[np.isin(region, tip_set)] = 1.0

    # the key-motor fit (see PoseFit for its samples)
    allowed = max_keys(n_bones)
    k = spec.keys if spec.keys is not None else min(DEFAULT_KEYS, allowed)
    if k > allowed:
        raise RigError(
            f"{where}: keys = {k} but a chain of {n_bones} bone(s) allows at most {allowed}; "
            f"set keys = {allowed} or fewer (or add joints to the chain)"
        )
    sample_u = sample_parameters(cum)
    basis = bspline(k, min(spec.degree, k - 1))
    fitter = KeyFitter(basis, sample_u, fixed={0: Motor.identity(), k - 1: Motor.identity()})
    base = frame_motors(frames0[:1], points[:1])[0]
    base_inv = base.inv()
    keys_fit = PoseFit(fitter, base_inv, np.asarray(chain.frames), n_bones)
    rest_fit = keys_fit.fit(np.broadcast_to(np.eye(3), (chain.n_bones + 1, 3, 3)), points)
    rest_keys = base * Motor.exp(rest_fit.key_logs)
    return cls(
        spec=spec,
        joint_ids=joint_ids,
        parent=parent,
        has_end_site=has_end,
        chain=chain,
        pole=pole,
        pole_angle=0.0 if pole is None else chain.bend_angle(pole),
        bones=bones,
        region=region,
        share=share_full[region],
        tip_set=tip_set,
        lam=lam,
        u=u,
        sample_u=sample_u,
        basis=basis,
        keys_fit=keys_fit,
        base=base,
        base_inv=base_inv,
        rest_fit=rest_fit,
        rest_keys=rest_keys,
        tolerance=rig.tolerance * chain.length,
        max_iterations=rig.max_iterations,
        weighting=weighting,
    )


def _weighting(name: str, where: str) -> Kind:
    """``name`` as a Laplacian weighting (:class:`RigSpec` has already checked it)."""
    if name not in get_args(Kind):
        raise RigError(f"{where}: unknown fields.weighting {name!r} (choose from {', '.join(get_args(Kind))})")
    return cast(Kind, name)


def _joint(sk: Any, ref: str | int | None, where: str, field: str) -> int:
    """The index of the joint ``ref`` names; errors name the rig file, the chain and the field."""
    if isinstance(ref, str):
        if ref in sk.names:
            return sk.index(ref)
        raise RigError(
            f"{where}: {field} = {ref[:60]!r}: no joint of that name in the skeleton{did_you_mean(ref, sk.names)}"
        )
    j = int(ref)  # type: ignore[arg-type]
    if not 0 <= j < len(sk):
        raise RigError(f"{where}: {field} = {j}: joint index outside 0..{len(sk) - 1}")
    return j


def _shared_bones(sk: Any, spec: ChainSpec, rig: RigSpec) -> set[int]:
    """Joints whose bone ``spec``'s chain shares with another chain of ``rig`` (by joint ids)."""
    out: set[int] = set()
    own: set[int] | None = None
    for other in rig.chains:
        if other.positions is not None or other.root is None or other.tip is None:
            continue
        try:
            ids = sk.chain(_joint(sk, other.root, "", "root"), _joint(sk, other.tip, "", "tip"))
        except RigkitError:
            continue  # that chain reports its own error when it is bound
        if other is spec:
            own = set(ids[:-1])
        else:
            out |= set(ids[:-1])
    return out & own if own is not None else out


def _pole(sk: Any, spec: ChainSpec, where: str) -> np.ndarray | None:
    if spec.pole is None:
        return None
    if isinstance(spec.pole, str):
        if sk is None:
            raise RigError(f"{where}: pole = {spec.pole!r} names a joint but the character has no skeleton")
        return sk.rest_positions[_joint(sk, spec.pole, where, "pole")]
    return np.asarray(spec.pole, dtype=np.float64)


def _constraints(
    spec: ChainSpec,
    sk: Any,
    joint_ids: tuple[int, ...] | None,
    points: np.ndarray,
    frames0: np.ndarray,
    pole: np.ndarray | None,
    where: str,
) -> dict[int, Any] | None:
    n = len(points) - 1
    out: dict[int, Any] = {}
    if spec.cone is not None:
        half = np.radians(spec.cone)
        out = {i: BallSocket(half_angles=(half, half)) for i in range(n)}
    for ref in spec.hinge:
        if sk is None or joint_ids is None:
            raise RigError(f"{where}: hinge needs skeleton joints")
        j = _joint(sk, ref, where, "hinge")
        if j not in joint_ids:
            raise RigError(f"{where}: hinge joint {ref!r} is not in the chain")
        i = joint_ids.index(j)
        if i == 0 or i >= n:
            raise RigError(
                f"{where}: hinge joint {ref!r} must be an inner joint of the chain (not its root or effector)"
            )
        d_in = points[i] - points[i - 1]
        d_out = points[i + 1] - points[i]
        d_in, d_out = d_in / np.linalg.norm(d_in), d_out / np.linalg.norm(d_out)
        if pole is not None:
            off = pole - points[i]
            off = off - (off @ d_out) * d_out
            if np.linalg.norm(off) < 1e-9:
                raise RigError(f"{where}: the pole lies on the bone of hinge joint {ref!r}; move it off the limb")
            axis = np.cross(off / np.linalg.norm(off), d_out)  # positive angles bend toward the pole
        else:
            axis = np.cross(d_in, d_out)  # deepen the rest bend
            if np.linalg.norm(axis) < 1e-6:
                raise RigError(
                    f"{where}: hinge joint {ref!r} is straight at rest; give the chain a pole "
                    "so the bend has a direction"
                )
        axis = axis / np.linalg.norm(axis)
        out[i] = Hinge(axis=tuple(frames0[i].T @ axis), limits=HINGE_RANGE)
    return out or None


def _tip_set(
    character: Character,
    spec: ChainSpec,
    joint_ids: tuple[int, ...] | None,
    has_end: bool,
    share: np.ndarray,
    u_proj: np.ndarray,
    cum: np.ndarray,
    sk: Any,
) -> np.ndarray:
    """Vertices held at λ = 1, which move rigidly with the chain's tip frame.

    These are the vertices the tip joint and its descendants own (a hand, a foot, a head:
    skin weight ≥ ½), or, for an explicit region or when the tip owns no vertex, the far part
    of the last bone (``cum`` the joints' arc-length parameters).
    """
    if spec.region == "skin" and joint_ids is not None and sk is not None:
        tip = joint_ids[-1]
        below = [tip, *sk.descendants(tip).tolist()]
        own = character.dense_weights(copy=False)[:, below].sum(axis=1)
        sel = np.flatnonzero(own >= 0.5)
        if sel.size:
            return sel
    near_end = u_proj >= 1.0 - 0.25 * (1.0 - cum[-2])
    return np.flatnonzero(near_end & (share > 0))


__all__ = [
    "HINGE_RANGE",
    "ChainBinding",
    "ChainDeformer",
    "PoseFit",
    "frame_motors",
    "monotone_map",
    "project_on_polyline",
]
