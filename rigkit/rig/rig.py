"""The rig: IK target → FABRIK → B-spline fit of joint motors → mesh deformer.

A :class:`Rig` joins the parts on one character:

1. **Chain.** Joints from the character's skeleton (root to tip) or explicit positions,
   solved by :class:`ik.Chain` (FABRIK, warm-started from the previous pose).
2. **Bone frames.** Each bone's frame (its joint's orientation, carried by parallel
   transport from the rest pose, placed at the bone's midpoint) sits at the chord-length
   parameter u_i of that midpoint; the chain's base frame B (the root joint's rest frame,
   attached to the body) sits at u = 0 and the last bone's frame at the tip, u = 1. All are
   taken relative to B, so the whole pipeline is covariant under a rigid motion of the rig.
3. **Fit.** K key motors R_j = B exp(X_j) by least squares in log space over a clamped
   cubic B-spline (:func:`skins.fit.fit_key_motors`), with the first key held at B: for a
   clamped basis S(0) = R_0, so the body side of the limb stays exactly still. The rest
   frames are fitted the same way once, giving the rest path S⁰(u).
4. **Deformer.** Over the *region* (the vertices the chain moves; the rest of the mesh is
   never touched) either
   - ``"spline"``: a harmonic scalar field λ (0 on the fixed part of the mesh, 1 at the
     limb's tip; mean-value Laplacian, paper §VIII) mapped monotonically onto the chain's
     parameter u, and each vertex bound to the rest path and posed by the paper's
     p = S(u) S̃⁰(u) p⁰ (:class:`skins.spline_path.SplinePathDeformer`, "path" mode);
   - ``"harmonic"``: harmonic coordinates over K handle regions, one per key motor,
     placed around each key's Greville abscissa ξ_j and moved by the path's motion there,
     S(ξ_j) S̃⁰(ξ_j) (:mod:`skins.harmonic_skin`).

Why frames and not relative motors Q_i = F_i F̃⁰_i: along a uniformly curled limb the bone
frames are samples of one screw motion, F(u) = B exp(u ξ), which a spline of motors fits
exactly, while the relative motors are not (exp(u ξ) exp(−u ξ⁰)); with few keys the
relative blend makes a curl spiral off its arc.

The λ → u map. A harmonic field on a limb is not proportional to arc length (on a tapering
tail it runs faster where the tail is thin: the flux through each cross-section is the
same). The rig measures, along the rest chain, the median λ of the vertices whose
projection onto the chain falls at each parameter, makes that monotone, and maps λ to u by
monotone cubic (PCHIP) interpolation, so each vertex follows the part of the spline that
belongs to its own bone while keeping the field's smoothness.

The rest pose reproduces the rest mesh (to rounding), and a rigid motion of the whole rig
moves the region rigidly (DESIGN.md §1).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from rigkit.errors import RigError
from rigkit.algebra.motor import Motor
from rigkit.rig.spec import RigSpec
from rigkit.rig.track import Track


@dataclass(frozen=True, eq=False)
class Pose:
    """One solved and deformed frame of a rig."""

    positions: np.ndarray    #: (V, 3) deformed vertices (whole mesh)
    normals: np.ndarray      #: (V, 3) unit normals
    joints: np.ndarray       #: (n+1, 3) solved chain joint positions
    key_motors: Motor        #: (K,) the keys' motions from rest, R_j R̃⁰_j (identity at rest)
    key_logs: np.ndarray     #: (K, 6) the fitted keys X_j (R_j = B exp(X_j)), on the branch
                             #: continuous along the chain
    path: np.ndarray         #: (S, 3) points of the spline path (the chain's centre line)
    target: np.ndarray       #: (3,) the IK target
    error: float             #: end-effector distance to the target
    fit_residual: float      #: max log residual of the key-motor fit


@dataclass(frozen=True, eq=False)
class Frames:
    """Baked frames: ``times`` (F,), ``positions`` and ``normals`` (F, V, 3), key logs (F, K, 6)."""

    times: np.ndarray
    positions: np.ndarray
    normals: np.ndarray
    key_logs: np.ndarray
    targets: np.ndarray
    errors: np.ndarray
    seconds_per_frame: float = 0.0


def _project_on_polyline(points: np.ndarray, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chord parameter u ∈ [0, 1] of each point's nearest point on the polyline, and the distance."""
    seg = np.diff(joints, axis=0)
    seglen = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seglen)])
    best_d = np.full(len(points), np.inf)
    best_u = np.zeros(len(points))
    for i in range(len(seg)):
        rel = points - joints[i]
        s = np.clip(rel @ seg[i] / seglen[i] ** 2, 0.0, 1.0)
        d = np.linalg.norm(rel - s[:, None] * seg[i], axis=1)
        closer = d < best_d
        best_d[closer] = d[closer]
        best_u[closer] = (cum[i] + s[closer] * seglen[i]) / cum[-1]
    return best_u, best_d


def _monotone_map(lam: np.ndarray, u: np.ndarray, bins: int = 64) -> Callable[[np.ndarray], np.ndarray]:
    """Monotone λ → u map through the median λ of vertices binned by their projection u."""
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.searchsorted(edges, u, side="right") - 1, 0, bins - 1)
    us, ls = [0.0], [0.0]
    for b in range(bins):
        sel = which == b
        if sel.sum() >= 3:
            us.append(0.5 * (edges[b] + edges[b + 1]))
            ls.append(float(np.median(lam[sel])))
    us.append(1.0)
    ls.append(1.0)
    ls_arr = np.maximum.accumulate(np.clip(ls, 0.0, 1.0))
    # PCHIP needs strictly increasing abscissae: keep the first u of each λ plateau.
    lx, uy = [ls_arr[0]], [us[0]]
    for lv, uv in zip(ls_arr[1:], us[1:]):
        if lv > lx[-1] + 1e-9:
            lx.append(lv)
            uy.append(uv)
    if len(lx) < 2:  # a degenerate field: fall back to λ itself
        return lambda x: np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    interp = PchipInterpolator(lx, uy)
    return lambda x: np.clip(interp(np.clip(x, 0.0, 1.0)), 0.0, 1.0)


class Rig:
    """A posable rig on a character (see the module docstring for the pipeline).

    Build one with :meth:`from_spec` (a :class:`~rigkit.rig.spec.RigSpec`), :meth:`from_file`
    (a character file and a rig file) or :func:`default_rig`. ``rig.pose(target)`` solves and
    deforms; ``rig.bake(track)`` poses every frame of a track; ``rig.export(path)`` writes
    an animated glTF.
    """

    def __init__(self, character, spec: RigSpec):
        from ik import Chain

        self.character = character
        self.spec = spec
        V = character.n_vertices
        self._rest = np.asarray(character.vertices, dtype=np.float64)
        self._rest_normals = np.asarray(character.normals, dtype=np.float64)
        self._joint_indices, joints = self._chain_positions()
        constraints = None
        if spec.cone is not None:
            from ik import BallSocket

            half = np.radians(spec.cone)
            constraints = [BallSocket(half_angles=(half, half))] * (len(joints) - 1)
        self.chain = Chain(joints, constraints=constraints)
        self._rest_joints = self.chain.positions
        lengths = self.chain.lengths
        cum = np.concatenate([[0.0], np.cumsum(lengths)]) / self.chain.length
        self._joint_u = cum
        # Fit samples: the base frame at 0, each bone's frame at its midpoint, the last at 1.
        self._sample_u = np.concatenate([[0.0], 0.5 * (cum[:-1] + cum[1:]), [1.0]])
        self._rest_frames = np.asarray(self.chain.frames, dtype=np.float64)
        self._base = self._frame_motors(self._rest_frames[:1], self._rest_joints[:1])[0]
        self._base_inv = self._base.inv()

        region = self._region_mask()
        u_proj, _ = _project_on_polyline(self._rest, self._rest_joints)
        fixed = ~region
        if not fixed.any():
            fixed = region & (u_proj <= 0.5 * cum[1])
        tip = region & (u_proj >= 1.0 - 0.25 * (1.0 - cum[-2]))
        if not tip.any():
            raise RigError("the deformation region has no vertices near the chain's tip "
                           f"(chain {self.describe_chain()}); widen the region")
        self._region = np.flatnonzero(region & ~fixed | tip)
        self._fixed = fixed
        self._tip = tip
        from rigkit.geometry.harmonic import harmonic_field

        lam = harmonic_field(character.vertices, character.faces, np.flatnonzero(fixed), np.flatnonzero(tip),
                             weighting=spec.weighting)
        self._lam = lam
        reg = self._region
        self._to_u = _monotone_map(lam[reg], u_proj[reg])
        self._u = np.zeros(V)
        self._u[reg] = self._to_u(lam[reg])
        self._u[tip] = 1.0
        self._u_proj = u_proj

        from skins.bases import bspline

        k = int(spec.keys)
        if k > len(self._sample_u):
            raise RigError(f"spline.keys = {k} is more than the chain's {len(self._sample_u)} fit samples")
        self._basis = bspline(k, min(spec.degree, k - 1))
        from skins.fit import KeyFitter

        self._fitter = KeyFitter(self._basis, self._sample_u, fixed={0: Motor.identity()})
        self._rest_fit = self._fit_frames(self._rest_frames, self._rest_joints)
        self._rest_keys = self._base * Motor.exp(self._rest_fit.key_logs)
        self._rest_keys_inv = self._rest_keys.inv()
        # the chain's centre line bound to the rest path, for drawing the posed path cheaply
        u = np.linspace(0.0, 1.0, 48)
        self._path_w = self._basis(u)
        rest_line = np.stack([np.interp(u, self._joint_u, self._rest_joints[:, k]) for k in range(3)], axis=1)
        self._path_bound = (self._base * Motor.exp(self._path_w @ self._rest_fit.key_logs)).inv().apply(rest_line)
        self._deformers: dict[str, object] = {}
        self._hw: np.ndarray | None = None
        self._deformer = spec.deformer
        self._last = None
        self.target = self.rest_target.copy()
        self._rest_pose: Pose | None = None

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_spec(cls, character, spec: RigSpec) -> Rig:
        return cls(character, spec)

    @classmethod
    def from_file(cls, character_path: str | os.PathLike | None, rig_path: str | os.PathLike) -> Rig:
        """A rig from a rig file; ``character_path`` overrides the file's ``character``."""
        from rigkit.gltf import load_character

        spec = RigSpec.load(rig_path)
        path = character_path if character_path is not None else spec.resolve_character()
        if path is None:
            raise RigError(f"{rig_path}: no character given (pass FILE or set 'character' in the rig file)")
        return cls(load_character(path), spec)

    def describe_chain(self) -> str:
        """The chain as the user named it."""
        s = self.spec
        return f"{s.chain_root!r} → {s.chain_tip!r}" if s.chain_positions is None else f"{len(s.chain_positions)} joints"

    def _chain_positions(self) -> tuple[list[int] | None, np.ndarray]:
        s = self.spec
        if s.chain_positions is not None:
            return None, np.asarray(s.chain_positions, dtype=np.float64)
        sk = self.character.skeleton
        if sk is None:
            raise RigError(f"character {self.character.name!r} has no skeleton; give [chain] positions")
        try:
            idx = sk.chain(s.chain_root, s.chain_tip)
        except Exception as exc:
            raise RigError(f"chain {s.chain_root!r} → {s.chain_tip!r}: {exc}") from None
        if len(idx) < 2:
            raise RigError(f"chain {s.chain_root!r} → {s.chain_tip!r} has a single joint")
        return idx, sk.rest_positions[idx]

    def _region_mask(self) -> np.ndarray:
        s, c = self.spec, self.character
        V = c.n_vertices
        if s.region == "vertices":
            idx = np.asarray(s.deform, dtype=np.int64)
            if idx.min() < 0 or idx.max() >= V:
                raise RigError(f"region.deform has vertex indices outside 0..{V - 1}")
            mask = np.zeros(V, bool)
            mask[idx] = True
            return mask
        if s.region == "distance":
            _, d = _project_on_polyline(self._rest, np.asarray(self._chain_positions()[1]))
            mask = d <= s.radius
        else:
            if c.joints is None or self._joint_indices is None:
                raise RigError("region.source = 'skin' needs a skinned character and a skeleton chain; "
                               "use region.source = 'distance' or 'vertices'")
            on_chain = np.isin(c.joints, np.asarray(self._joint_indices))
            mask = (np.where(on_chain, c.weights, 0.0).sum(axis=1)) >= s.threshold
        if not mask.any():
            raise RigError(f"the deformation region ({s.region}) is empty for chain {self.describe_chain()}")
        return mask

    # ------------------------------------------------------------------ properties
    @property
    def faces(self) -> np.ndarray:
        return self.character.faces

    @property
    def uvs(self) -> np.ndarray | None:
        return self.character.uvs

    @property
    def rest_positions(self) -> np.ndarray:
        return self._rest

    @property
    def rest_target(self) -> np.ndarray:
        """The chain tip's rest position."""
        return self._rest_joints[-1].copy()

    @property
    def basis(self):
        """The key motors' basis (a clamped B-spline, :mod:`skins.bases`)."""
        return self._basis

    @property
    def key_parameters(self) -> np.ndarray:
        """(K,) where each key motor sits on the chain (the basis' Greville abscissae)."""
        return self._basis.nodes

    @property
    def region(self) -> np.ndarray:
        """Indices of the vertices the chain deforms."""
        return self._region

    @property
    def parameters(self) -> np.ndarray:
        """(V,) chain parameter u of every vertex (0 on the fixed part, 1 at the tip)."""
        return self._u

    @property
    def texture(self) -> np.ndarray | None:
        """The base-colour texture as RGBA uint8 (H, W, 4), or None."""
        mats = self.character.materials
        if not mats or mats[0].base_color_texture is None:
            return None
        from rigkit.images import decode_image

        return decode_image(mats[0].base_color_texture, where=f"material {mats[0].name!r} base color texture")

    deformers = ("spline", "harmonic")

    @property
    def deformer(self) -> str:
        return self._deformer

    def set_deformer(self, name: str) -> None:
        if name not in self.deformers:
            raise RigError(f"unknown deformer {name!r} (choose from {', '.join(self.deformers)})")
        self._deformer = name

    def fields(self) -> dict[str, np.ndarray]:
        """Scalar fields for heat maps: the harmonic λ, the chain parameter u, and the
        harmonic-skinning weight of each key motor."""
        out = {"lambda": self._lam.copy(), "parameter": self._u.copy()}
        w = self._harmonic_weights_full()
        for j in range(w.shape[1]):
            out[f"harmonic_{j}"] = w[:, j]
        return out

    # ------------------------------------------------------------------ deformers
    def _deformer_for(self, name: str):
        if name in self._deformers:
            return self._deformers[name]
        reg = self._region
        identity = Motor.identity(len(self._basis))
        if name == "spline":
            from skins.spline_path import SplinePathDeformer

            d = SplinePathDeformer(self._rest[reg], self._u[reg], self._rest_keys, self._basis, mode="path",
                                   rest_normals=self._rest_normals[reg], rest_logs=self._rest_fit.key_logs)
        else:
            from skins.weighted import WeightedDeformer

            d = WeightedDeformer(self._rest[reg], self._harmonic_weights_full()[reg], identity,
                                 rest_normals=self._rest_normals[reg])
        self._deformers[name] = d
        return d

    def _harmonic_weights_full(self) -> np.ndarray:
        """Harmonic coordinates (V, K) over one handle per key motor: the vertices whose
        parameter u lies near the key's Greville abscissa (the fixed part is key 0's)."""
        if self._hw is None:
            from skins.harmonic_skin import handles_from_greville, harmonic_skin_weights

            handles = handles_from_greville(self._u, self._basis.nodes)
            self._hw = harmonic_skin_weights(self.character.vertices, self.character.faces, handles,
                                             weighting=self.spec.weighting)
        return self._hw

    def skin_parameters(self) -> np.ndarray:
        """Where the joints of an exported glTF skin sit along the chain (parameter u):
        the key's Greville abscissae for the harmonic deformer; for the spline deformer,
        two per bone, which a linear blend of neighbours follows closely."""
        if self._deformer == "spline":
            return np.linspace(0.0, 1.0, 2 * self.chain.n_bones + 1)
        return self._basis.nodes

    def skin_motors(self, key_logs: np.ndarray) -> Motor:
        """The motions (…, J) a glTF skin's joints follow for key logs (…, K, 6): the path's
        motion from rest, S(u) S̃⁰(u), at :meth:`skin_parameters`."""
        logs = np.asarray(key_logs)
        flat = logs.reshape(-1, *logs.shape[-2:])
        s = self.skin_parameters()
        return Motor.concatenate([self.path_motions(x, s)[None] for x in flat]).reshape(logs.shape[:-2] + (len(s),))

    def skin_weights(self) -> np.ndarray:
        """(V, J) per-vertex weights over :meth:`skin_motors`: for the spline deformer the
        piecewise-linear hat functions of each vertex's parameter (two joints per vertex),
        for the harmonic deformer its harmonic coordinates."""
        if self._deformer == "spline":
            s = self.skin_parameters()
            u = np.clip(self._u, 0.0, 1.0)
            cell = np.clip(np.searchsorted(s, u, side="right") - 1, 0, len(s) - 2)
            t = (u - s[cell]) / (s[cell + 1] - s[cell])
            w = np.zeros((len(u), len(s)))
            rows = np.arange(len(u))
            w[rows, cell] = 1.0 - t
            w[rows, cell + 1] += t
            return w
        return self._harmonic_weights_full()

    # ------------------------------------------------------------------ posing
    @staticmethod
    def _frame_motors(rotations: np.ndarray, origins: np.ndarray) -> Motor:
        m = np.zeros(rotations.shape[:-2] + (4, 4))
        m[..., :3, :3] = rotations
        m[..., :3, 3] = origins
        m[..., 3, 3] = 1.0
        return Motor.from_matrix(m)

    def _fit_frames(self, frames: np.ndarray, joints: np.ndarray):
        """Fit the keys to the bone frames (n+1, 3, 3) of joints (n+1, 3), relative to the base."""
        mids = 0.5 * (joints[:-1] + joints[1:])
        samples = self._frame_motors(np.concatenate([self._rest_frames[:1], frames[:-1], frames[-1:]]),
                                     np.concatenate([joints[:1], mids, joints[-1:]]))
        return self._fitter.fit(self._base_inv * samples)

    def fit(self, result):
        """The key-motor fit (a :class:`skins.fit.SplineFit`, logs relative to the base frame)
        of an IK result's bone frames, with the first key held at the base."""
        return self._fit_frames(result.rotations() @ self._rest_frames, np.asarray(result.positions))

    def key_motions(self, key_logs: np.ndarray) -> Motor:
        """Each key's motion from rest, R_j R̃⁰_j (…, K), for key logs X (…, K, 6)."""
        return (self._base * Motor.exp(key_logs)) * self._rest_keys_inv

    def path_motions(self, key_logs: np.ndarray, u: np.ndarray) -> Motor:
        """The path's motion from rest at parameters u, S(u) S̃⁰(u), for key logs (K, 6)."""
        w = self._basis(u)
        return (self._base * Motor.exp(w @ key_logs)) * (self._base * Motor.exp(w @ self._rest_fit.key_logs)).inv()

    def solve(self, target, *, warm: bool = True):
        """FABRIK solve for ``target``, warm-started from the previous solve.

        FABRIK creeps toward targets near full reach from a bent start; when a warm solve
        ends outside the tolerance, a solve from the rest pose is tried too and the closer
        one kept (a nearly stretched chain has little room, so the two agree closely).
        """
        t = np.asarray(target, dtype=np.float64)
        tol = self.spec.tolerance * self.chain.length
        initial = self._last if warm else None
        res = self.chain.solve(t, tolerance=tol, max_iterations=self.spec.max_iterations, initial=initial)
        if initial is not None and not res.reached:
            cold = self.chain.solve(t, tolerance=tol, max_iterations=self.spec.max_iterations)
            if cold.error < res.error:
                res = cold
        self._last = res
        return res

    def pose(self, target=None, *, deformer: str | None = None, warm: bool = True) -> Pose:
        """Solve the chain for ``target`` (default: the current target), fit, deform."""
        t = self.target if target is None else np.asarray(target, dtype=np.float64)
        res = self.solve(t, warm=warm)
        fit = self.fit(res)
        return self._deform(t, res, fit, deformer or self._deformer)

    def handle_logs(self, key_logs: np.ndarray) -> np.ndarray:
        """Logs (K, 6) of the harmonic deformer's handle motions: the path's motion at each
        key's Greville abscissa, S(ξ_j) S̃⁰(ξ_j), unwrapped along the chain. (The key motors
        are the spline's control motors; a handle moved by its control motor would sit off
        the path, as a control point sits off its curve.)"""
        from skins.fit import unwrap_logs

        return unwrap_logs(self.path_motions(key_logs, self._basis.nodes).log())

    def _deform(self, target, res, fit, name: str) -> Pose:
        positions, normals = self._rest.copy(), self._rest_normals.copy()
        self._deform_into(fit, name, positions, normals)
        self.target = np.array(target, dtype=np.float64)
        return Pose(positions, normals, np.array(res.positions), self.key_motions(fit.key_logs), fit.key_logs,
                    self._path(fit.key_logs), self.target.copy(), float(res.error), float(fit.max_residual))

    def _deform_into(self, fit, name: str, positions: np.ndarray, normals: np.ndarray) -> None:
        """Write the deformed region into ``positions`` / ``normals`` (V, 3), which hold the rest."""
        d = self._deformer_for(name)
        reg = self._region
        # Deformers take the fit's logs, not motors: the fit's branch is continuous along the
        # limb, while log(exp(X)) would fold a key that turned past a half turn.
        # Normals: rest normals rotated by each vertex's motor — consistent with the untouched
        # body's normals at the region's border, and cheap enough for every interactive frame.
        if name == "spline":
            positions[reg], normals[reg] = d.pose_and_normals(logs=fit.key_logs)
        else:
            logs = self.handle_logs(fit.key_logs)
            positions[reg] = d.pose(logs=logs)
            normals[reg] = d.pose_normals(logs=logs)

    def _path(self, key_logs: np.ndarray) -> np.ndarray:
        """The chain's rest centre line moved by the spline path, S(u) S̃⁰(u)."""
        return (self._base * Motor.exp(self._path_w @ key_logs)).apply(self._path_bound)

    def reset(self) -> Pose:
        """Back to the rest pose (and forget the warm start)."""
        self._last = None
        self.target = self.rest_target
        return self.pose(self.rest_target, warm=False)

    # ------------------------------------------------------------------ baking
    def default_track(self) -> Track:
        return default_track(self)

    def track(self) -> Track:
        """The rig file's track, or the default scripted track."""
        t = self.spec.track(self.rest_target)
        return t if t is not None else self.default_track()

    def bake(self, track: Track | None = None, *, fps: float | None = None, duration: float | None = None,
             progress: Callable[[int, int], None] | None = None) -> Frames:
        """Pose every frame of ``track`` (default: :meth:`track`) at ``fps`` for ``duration``."""
        import time as _time

        track = self.track() if track is None else track
        fps = self.spec.fps if fps is None else fps
        duration = (self.spec.duration if self.spec.duration is not None else track.duration) \
            if duration is None else duration
        times = track.frame_times(fps, duration)
        targets = track.at(times)
        pos = np.repeat(self._rest[None], len(times), axis=0)
        nrm = np.repeat(self._rest_normals[None], len(times), axis=0)
        keys, errors = [], np.empty(len(times))
        self._last = None
        t0 = _time.perf_counter()
        for f, tgt in enumerate(targets):
            res = self.solve(tgt, warm=f > 0)
            fit = self.fit(res)
            self._deform_into(fit, self._deformer, pos[f], nrm[f])
            keys.append(fit.key_logs)
            errors[f] = res.error
            if progress is not None:
                progress(f + 1, len(times))
        self.target = np.array(targets[-1], dtype=np.float64)
        spf = (_time.perf_counter() - t0) / max(1, len(times))
        return Frames(times, pos, nrm, np.stack(keys), targets, errors, spf)

    def export(self, path: str | os.PathLike, frames: Frames | None = None, *, track: Track | None = None,
               encoding: str | None = None, name: str = "rigkit"):
        """Bake (unless ``frames`` are given) and write an animated glTF; returns the export report."""
        from rigkit.gltf import export_animation

        frames = self.bake(track) if frames is None else frames
        encoding = self.spec.encoding if encoding is None else encoding
        skin = (self.skin_motors(frames.key_logs), self.skin_weights()) if encoding == "skin" else None
        return export_animation(path, self.character, frames.times, frames.positions, frames.normals,
                                encoding=encoding, name=name, skin=skin)


def default_track(rig: Rig) -> Track:
    """A scripted 4-second track for a rig's tip: curl up, sweep to each side, settle back.

    Offsets are in units of the chain's length, in the chain's own frame (along the chain
    back toward its root, up, and to the side), so the track suits any limb.
    """
    joints = rig.chain.positions
    L = rig.chain.length
    along = joints[-1] - joints[0]
    along /= np.linalg.norm(along)
    up = np.array([0.0, 1.0, 0.0])
    up = up - (up @ along) * along
    if np.linalg.norm(up) < 1e-6:
        up = np.array([1.0, 0.0, 0.0]) - along[0] * along
    up /= np.linalg.norm(up)
    side = np.cross(along, up)
    keys = np.array([
        [0.0, 0.0, 0.0],
        [-0.30, 0.45, 0.15],
        [-0.25, 0.25, 0.55],
        [-0.20, 0.35, -0.55],
        [-0.45, 0.55, 0.0],
        [0.0, 0.0, 0.0],
    ])
    times = np.array([0.0, 0.8, 1.6, 2.4, 3.2, 4.0])
    targets = rig.rest_target + L * (keys[:, :1] * along + keys[:, 1:2] * up + keys[:, 2:3] * side)
    # Keep every key well inside the chain's reach so the cubic's overshoot stays reachable too.
    rel = targets - joints[0]
    dist = np.linalg.norm(rel, axis=1, keepdims=True)
    targets = joints[0] + rel * np.minimum(1.0, 0.85 * L / np.maximum(dist, 1e-12))
    targets[0] = targets[-1] = rig.rest_target
    return Track(times, targets, "cubic")


def default_rig(detail: float = 1.0, **changes) -> Rig:
    """The rig on the embedded default character's tail (:data:`rigkit.creature.DEFAULT_CHAIN`)."""
    from rigkit.creature import DEFAULT_CHAIN, default_character

    spec = RigSpec(chain_root=DEFAULT_CHAIN[0], chain_tip=DEFAULT_CHAIN[1], keys=5, degree=3, cone=30.0)
    if changes:
        spec = spec.with_(**changes)
    return Rig(default_character(detail), spec)


__all__ = ["Rig", "Pose", "Frames", "default_rig", "default_track"]

