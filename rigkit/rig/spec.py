"""Rig description files: a versioned TOML document holding everything a rig needs.

A rig file names the chains, their IK settings and target tracks, and the bake settings, so a
rig can be saved, edited by hand and re-used from the command line (``rigkit bake FILE --rig
RIG``). Format version 2 (``rigkit init`` writes a starter file)::

    rigkit_rig = 2
    character = "CesiumMan.glb"    # optional; inside the rig file's folder (like a glTF URI)

    [ik]                           # optional, defaults shown
    tolerance = 0.001              # end-effector tolerance, fraction of each chain's length
    max_iterations = 100

    [fields]                       # optional
    weighting = "mean_value"       # Laplacian weights of the harmonic fields ("cotan" too)

    [[chain]]                      # one table per chain
    name = "left_arm"              # unique; rig.pose({"left_arm": p}) and the outputs use it
    root = "joint13"               # joints of the file's skeleton (or index); root is an
    tip = "joint15"                #   ancestor of tip, and may be a branching joint
    keys = 4                       # optional: key motors (default min(5, what the chain allows))
    degree = 3                     # optional: B-spline degree (capped at keys - 1)
    deformer = "spline"            # optional: "spline" or "harmonic"
    cone = 80.0                    # optional: swing limit per joint, degrees
    pole = [0.1, 1.2, -0.3]        # optional: where the bend points (world), or a joint name
    hinge = ["joint14"]            # optional: joints that bend about one axis (elbow, knee)
    orientation = "follow"         # "follow": the tip turns with the last bone;
                                   # "hold": the tip joint keeps its rest orientation;
                                   # "track": it follows [chain.track] rotations
    # end_site = true              # optional: extend a leaf tip to the end of its vertices
    # twist = { start = 0.0, end = 180.0 }
                                   # optional: turn the chain about its tangent, degrees at
                                   #   root and tip, linear along it; target = "tip" adds the
                                   #   roll of the tip's orientation (see rigkit.rig.twist)
    # stretch = { max = 1.5, volume = "preserve", bulge_max = 2.0 }
                                   # optional: a target beyond reach stretches the bones up
                                   # to max times their length; volume "preserve" thins the
                                   # cross-sections by 1/sqrt(stretch), "bulge" the same
                                   # within [1/bulge_max, bulge_max], "none" keeps them
    [chain.track]                  # this chain's IK target keyframes
    space = "offset"               # "offset": from the chain's rest effector (from its
                                   #   effector in the base clip, with one); "world"; or
                                   #   "carried": from the rest effector, moved with the
                                   #   chain's root by the chains above it (a head's look
                                   #   that follows an arching spine)
    # base = "Walk"                # optional: this chain's own base clip (see [track])
    interpolation = "cubic"        # "linear", "step", "cubic", or "swing": arcs about the
                                   #   chain's root (keys at one distance from it keep the
                                   #   target where a one-bone chain can reach)
    times = [0.0, 1.0, 2.0]
    targets = [[0, 0, 0], [0.1, 0.2, 0.0], [0, 0, 0]]
    # rotations = [[0, 0, 0, 1], [0, 0, 0.259, 0.966], [0, 0, 0, 1]]
                                   # with orientation = "track": one [x, y, z, w] quaternion
                                   # per time, in the track's space ("offset": a turn on top
                                   # of the tip's rest world rotation; "world": the rotation);
                                   # slerped between keys (see rigkit.rig.rotation_track)

    [track]                        # optional: IK on top of one of the character's clips
    base = "Walk"                  # each frame starts from this animation's pose
    loop = true                    # repeat the clip past its end (default: hold its last pose)

    [bake]
    fps = 30
    duration = 2.0                 # default: the base clip's, else the longest track
    encoding = "auto"              # "auto", "morph", "pca", "skin" or "skin+morph"

Version 1 (one ``[chain]`` with ``[region]``, ``[spline]``, ``[deformer]``, ``[ik]`` and
``[track]`` tables, documented in the README) is still read; it becomes a rig of one chain
named ``"chain"``. Unknown keys are an error (a typo must not be silently ignored), and so
are values of the wrong type (``true`` is not a number).
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from rigkit.atomic import write_bytes_atomic
from rigkit.errors import RigError, RigkitError, did_you_mean
from rigkit.geometry.laplacian import ALIASES, KINDS
from rigkit.rig.rotation_track import RotationTrack
from rigkit.rig.track import INTERPOLATIONS, Track
from rigkit.rig.twist import TwistSpec
from skins.stretch import check_stretch

FORMAT_VERSION = 2
DEFORMERS = ("spline", "harmonic")
REGION_SOURCES = ("skin", "distance", "vertices")
ENCODINGS = ("auto", "morph", "pca", "skin", "skin+morph")
ORIENTATIONS = ("follow", "hold", "track")
SPACES = ("offset", "world", "carried")
WEIGHTINGS = (*KINDS, *ALIASES)
DEFAULT_KEYS = 5

Point = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]


def max_keys(n_bones: int) -> int:
    """The most key motors a chain of ``n_bones`` bones can fit.

    ``n_bones`` counts the bones between the chain's joints root … tip; an end site's bone
    only extends the IK and is not counted.

    The fit samples the chain's base frame (u = 0), each bone's frame at its midpoint, a frame
    on each inner joint and the tip frame (u = 1): ``2 n_bones + 1`` samples. The first and
    the last key are held at the base and tip frames (a clamped B-spline passes through its
    end controls), so ``K ≤ 2 n_bones + 1``.

    Parameters
    ----------
    n_bones : int
        The chain's bones (at least one).

    Returns
    -------
    int
        ``2 n_bones + 1``.

    Examples
    --------
    >>> max_keys(2)   # an arm: upper arm and forearm
    5
    """
    if n_bones < 1:
        raise RigError(f"a chain needs at least one bone, got {n_bones}")
    return 2 * n_bones + 1


@dataclass(frozen=True)
class TrackSpec:
    """A chain's target keyframes as written in a rig file (resolved by :meth:`track`).

    Examples
    --------
    ``base`` names a clip of the character this chain starts each frame from (default: the
    rig's ``[track] base``), ``loop`` whether that clip repeats (default: the rig's).

    >>> ts = TrackSpec((0.0, 1.0), ((0.0, 0.0, 0.0), (0.0, 0.5, 0.0)))
    >>> ts.interpolation, ts.space, ts.base
    ('cubic', 'offset', None)
    """

    times: tuple[float, ...]
    targets: tuple[Point, ...]
    interpolation: str = "cubic"
    space: str = "offset"
    base: str | None = None
    loop: bool | None = None
    rotations: tuple[Quaternion, ...] | None = None  #: [x, y, z, w] per key (orientation = "track")

    def track(self, rest_effector: np.ndarray, where: str, root: np.ndarray | None = None) -> Track:
        """The track's targets at rest; ``"offset"`` and ``"carried"`` add the rest effector position.

        An ``"offset"`` or ``"world"`` track is in world space; a ``"carried"`` one in the
        chain's rest space, which :meth:`Rig.pose_frame` moves with the chain's carrier
        (``carried=``).

        Parameters
        ----------
        rest_effector : numpy.ndarray
            (3,) the chain's effector at rest (world).
        where : str
            Names the file and chain in an error message.
        root : numpy.ndarray, optional
            (3,) the chain's root at rest (world): the center ``interpolation = "swing"``
            turns about (required for it).

        Returns
        -------
        Track
            The track, targets in world space.

        Examples
        --------
        >>> import numpy as np
        >>> ts = TrackSpec((0.0, 1.0), ((0.0, 0.0, 0.0), (0.0, 0.5, 0.0)), "linear")
        >>> t = ts.track(np.array([2.0, 0.0, 0.0]), "chain 'tail' track")
        >>> t.targets.tolist()
        [[2.0, 0.0, 0.0], [2.0, 0.5, 0.0]]
        """
        targets = np.asarray(self.targets, dtype=np.float64).reshape(-1, 3)
        if self.space in ("offset", "carried"):  # "carried": in the chain's rest space
            targets = targets + np.asarray(rest_effector, dtype=np.float64)
        try:
            center = root if self.interpolation == "swing" else None
            return Track(np.asarray(self.times, dtype=np.float64), targets, self.interpolation, center=center)
        except Exception as exc:  # InputError from Track, re-labelled with the file and chain
            raise RigError(f"{where}: {exc}") from None

    def rotation_track(self, rest_rotation: np.ndarray, where: str) -> RotationTrack:
        """The tip's world rotations (``orientation = "track"``); ``"offset"`` turns ``rest_rotation``.

        Parameters
        ----------
        rest_rotation : numpy.ndarray
            (3, 3) the tip joint's rest world rotation.
        where : str
            Names the file and chain in an error message.

        Returns
        -------
        RotationTrack
            World rotations, slerped between keys.

        Examples
        --------
        >>> import numpy as np
        >>> ts = TrackSpec((0.0, 1.0), ((0.0, 0.0, 0.0),) * 2, "linear", rotations=((0, 0, 0, 1), (0, 0, 1, 0)))
        >>> r = ts.rotation_track(np.eye(3), "chain 'neck' track")
        >>> round(float(np.degrees(r.at(0.5).magnitude())), 6)
        90.0
        """
        if self.rotations is None:
            raise RigError(f"{where}: orientation = 'track' needs rotations (one [x, y, z, w] per time)")
        try:
            return RotationTrack.from_keys(
                self.times, self.rotations, space=self.space, rest=rest_rotation, interpolation=self.interpolation
            )
        except Exception as exc:  # InputError, re-labelled with the file and chain
            raise RigError(f"{where}: {exc}") from None


@dataclass(frozen=True)
class StretchSpec:
    """A stretchy chain's settings (``stretch = {...}`` of a ``[[chain]]``; :mod:`skins.stretch`).

    Examples
    --------
    >>> StretchSpec()
    StretchSpec(max=1.5, volume='preserve', bulge_max=2.0)
    """

    max: float = 1.5  #: the most the bones may stretch by (≥ 1)
    volume: str = "preserve"  #: "preserve", "none" or "bulge"
    bulge_max: float = 2.0  #: the "bulge" clamp of the cross-section scale (≥ 1)


_STRETCH = {"max", "volume", "bulge_max"}


@dataclass(frozen=True)
class ChainSpec:
    """One IK chain of a rig: its joints, fit, deformer, limits and target track.

    ``root``/``tip`` name joints of the character's skeleton (or index them); ``positions``
    gives explicit world joint positions instead (a character without a skeleton). The
    ``region`` settings choose the vertices a chain moves: ``"skin"`` (default; each vertex
    by its skin weight on the chain's bones), ``"distance"`` (within ``radius`` of the chain)
    or ``"vertices"`` (the indices in ``deform``). ``keys = None`` takes
    ``min(5, max_keys(bones))``. ``end_site = None`` adds an end site beyond a leaf tip joint
    (format version 2) unless ``orientation = "hold"``. ``stretch`` (a :class:`StretchSpec`)
    lets the bones stretch toward a target beyond reach; None keeps them rigid.

    Examples
    --------
    >>> c = ChainSpec(name="tail", root="t0", tip="t6", keys=4, cone=45.0)
    >>> c.deformer, c.region, c.orientation
    ('spline', 'skin', 'follow')
    >>> c.check("example.rig.toml")  # a usable chain: no error
    """

    name: str = "chain"
    root: str | int | None = None
    tip: str | int | None = None
    positions: tuple[Point, ...] | None = None
    keys: int | None = None
    degree: int = 3
    deformer: str = "spline"
    cone: float | None = None
    pole: Point | str | None = None
    hinge: tuple[str | int, ...] = ()
    orientation: str = "follow"
    end_site: bool | None = None
    twist: TwistSpec | None = None  #: a turn about the chain's tangent (rigkit.rig.twist)
    region: str = "skin"
    threshold: float = 0.0
    radius: float | None = None
    deform: tuple[int, ...] | None = None
    track: TrackSpec | None = None
    stretch: StretchSpec | None = None

    def check(self, where: str) -> None:
        """Raise :class:`RigError` naming ``where`` and the field for an unusable setting.

        Parameters
        ----------
        where : str
            The rig file (or other source) to name in the message.

        Raises
        ------
        RigError
            If a setting is unusable.

        Examples
        --------
        >>> ChainSpec(root="t0", tip="t6").check("tail.rig.toml")
        >>> try:
        ...     ChainSpec(root="t0", tip="t6", keys=1).check("tail.rig.toml")
        ... except RigError as e:
        ...     print(e)
        tail.rig.toml: chain 'chain': keys must be at least 2, got 1
        """
        at = f"{where}: chain {self.name!r}"
        if not self.name or not isinstance(self.name, str):
            raise RigError(f"{where}: chain.name must be a non-empty string")
        if self.positions is None:
            if self.root is None or self.tip is None:
                raise RigError(f"{at} needs root and tip joints, or positions")
        elif self.root is not None or self.tip is not None:
            raise RigError(f"{at} takes either root/tip or positions, not both")
        elif len(self.positions) < 2:
            raise RigError(f"{at}: positions needs at least 2 joints")
        for ref in (self.root, self.tip, *self.hinge):
            if isinstance(ref, int) and ref < 0:
                raise RigError(f"{at}: joint index {ref} is negative")
        _choice(at, "deformer", self.deformer, DEFORMERS)
        _choice(at, "orientation", self.orientation, ORIENTATIONS)
        _choice(at, "region.source", self.region, REGION_SOURCES)
        if self.keys is not None and self.keys < 2:
            raise RigError(f"{at}: keys must be at least 2, got {self.keys}")
        if not 1 <= self.degree <= 7:
            raise RigError(f"{at}: degree must be between 1 and 7, got {self.degree}")
        if self.cone is not None and not 0 < self.cone <= 180:
            raise RigError(f"{at}: cone must be an angle in (0, 180] degrees, got {self.cone}")
        if not (0.0 <= self.threshold < 1.0):
            raise RigError(f"{at}: region.threshold must be in [0, 1), got {self.threshold}")
        if self.region == "distance" and not (self.radius and self.radius > 0 and math.isfinite(self.radius)):
            raise RigError(f"{at}: region.source = 'distance' needs a positive region.radius")
        if self.region == "vertices" and not self.deform:
            raise RigError(f"{at}: region.source = 'vertices' needs region.deform (vertex indices)")
        if self.deform is not None and any(i < 0 for i in self.deform):
            raise RigError(f"{at}: region.deform holds a negative vertex index")
        if self.track is not None:
            _choice(f"{at} track", "interpolation", self.track.interpolation, INTERPOLATIONS)
            _choice(f"{at} track", "space", self.track.space, SPACES)
            if len(self.track.times) != len(self.track.targets) or not self.track.times:
                raise RigError(
                    f"{at}: track needs as many targets as times (got {len(self.track.times)} "
                    f"times, {len(self.track.targets)} targets), at least one"
                )
            rot = self.track.rotations
            if rot is not None and len(rot) != len(self.track.times):
                raise RigError(
                    f"{at}: track.rotations needs one [x, y, z, w] per time (got {len(rot)} "
                    f"rotations, {len(self.track.times)} times)"
                )
            if rot is not None and self.orientation != "track":
                raise RigError(f"{at}: track.rotations are used only with orientation = 'track' (set it)")
            if self.track.space == "carried" and rot is not None:
                raise RigError(f"{at}: track space 'carried' cannot be combined yet with rotations")
            if rot is not None:
                for i, q in enumerate(rot):
                    if not all(math.isfinite(x) for x in q) or math.hypot(*q) < 1e-12:
                        raise RigError(f"{at}: track.rotations[{i}] = {list(q)} is not a rotation (zero or not finite)")
        if self.orientation == "track" and self.positions is not None:
            raise RigError(f"{at}: orientation = 'track' turns a skeleton joint; give root and tip")
        if self.twist is not None:
            self.twist.check(at)
        if self.stretch is not None:
            if not isinstance(self.stretch, StretchSpec):
                raise RigError(f"{at}: stretch must be a StretchSpec, got {type(self.stretch).__name__}")
            try:
                check_stretch(self.stretch.max, self.stretch.volume, self.stretch.bulge_max)
            except RigkitError as exc:
                raise RigError(f"{at}: {exc}") from None


@dataclass(frozen=True)
class RigSpec:
    """Everything a rig needs, as plain values (see the module docstring for the file form).

    Examples
    --------
    >>> spec = RigSpec(chains=(ChainSpec(name="tail", root="tail_00", tip="tail_11", keys=5),))
    >>> [c.name for c in spec.chains], spec.encoding
    (['tail'], 'auto')
    >>> RigSpec.from_toml(spec.to_toml()).chains[0].tip
    'tail_11'
    """

    chains: tuple[ChainSpec, ...] = ()
    character: str | None = None
    tolerance: float = 1e-3
    max_iterations: int = 100
    weighting: str = "mean_value"
    fps: float = 30.0
    duration: float | None = None
    encoding: str = "auto"
    base: str | None = None  #: the character's clip every frame starts from (``[track] base``)
    loop: bool = False  #: whether the base clip repeats past its end (``[track] loop``)
    version: int = FORMAT_VERSION
    source: str | None = field(default=None, compare=False)  # the file it was read from

    def __post_init__(self) -> None:
        where = self.source or "rig"
        object.__setattr__(self, "chains", tuple(self.chains))
        if not self.chains:
            raise RigError(f"{where}: a rig needs at least one [[chain]]")
        names = [c.name for c in self.chains]
        dup = next((n for n in names if names.count(n) > 1), None)
        if dup is not None:
            raise RigError(f"{where}: chain name {dup!r} is used twice; names must be unique")
        for c in self.chains:
            c.check(where)
        _choice(where, "fields.weighting", self.weighting, WEIGHTINGS)
        _choice(where, "bake.encoding", self.encoding, ENCODINGS)
        if not (self.tolerance > 0 and math.isfinite(self.tolerance)):
            raise RigError(f"{where}: ik.tolerance must be positive, got {self.tolerance}")
        if self.max_iterations < 1:
            raise RigError(f"{where}: ik.max_iterations must be at least 1")
        if not (self.fps > 0 and math.isfinite(self.fps)):
            raise RigError(f"{where}: bake.fps must be positive, got {self.fps}")
        if self.duration is not None and not (self.duration >= 0 and math.isfinite(self.duration)):
            raise RigError(f"{where}: bake.duration must be a non-negative number, got {self.duration}")
        for label, base in (
            ("track.base", self.base),
            *((f"chain {c.name!r} track.base", _base(c)) for c in self.chains),
        ):
            if base is not None and (not isinstance(base, str) or not base):
                raise RigError(f"{where}: {label} must be the name of one of the character's clips, got {base!r}")
        if not isinstance(self.loop, bool):
            raise RigError(f"{where}: track.loop must be true or false, got {self.loop!r}")

    def base_of(self, chain: ChainSpec) -> tuple[str | None, bool]:
        """The clip ``chain`` starts each frame from and whether it loops (its own, else the rig's).

        Parameters
        ----------
        chain : ChainSpec
            One of the rig's chains.

        Returns
        -------
        tuple of (str or None, bool)
            The clip's name (None: the rest pose) and whether it repeats.

        Examples
        --------
        >>> spec = RigSpec.single(root="t0", tip="t6", base="Walk", loop=True)
        >>> spec.base_of(spec.chains[0])
        ('Walk', True)
        """
        t = chain.track
        own = t.base if t is not None and t.base is not None else None
        loop = t.loop if t is not None and t.loop is not None else self.loop
        return (own, loop) if own is not None else (self.base, loop)

    # ------------------------------------------------------------------ conveniences
    @classmethod
    def single(cls, chain: ChainSpec | None = None, **settings: Any) -> RigSpec:
        """A rig of one chain; ``settings`` may mix :class:`ChainSpec` and RigSpec fields.

        Parameters
        ----------
        chain : ChainSpec, optional
            The chain to start from (default: a new one).
        **settings
            :class:`ChainSpec` fields (applied to the chain) and RigSpec fields.

        Returns
        -------
        RigSpec
            The one-chain rig.

        Examples
        --------
        >>> RigSpec.single(root="t0", tip="t6", keys=4, fps=24).chains[0].keys
        4
        """
        chain_fields = set(ChainSpec.__dataclass_fields__)
        own = {k: v for k, v in settings.items() if k in chain_fields}
        rest = {k: v for k, v in settings.items() if k not in chain_fields}
        c = replace(chain, **own) if chain is not None else ChainSpec(**own)
        return cls(chains=(c,), **rest)

    def chain(self, name: str) -> ChainSpec:
        """The chain called ``name``.

        Parameters
        ----------
        name : str
            A chain's name.

        Returns
        -------
        ChainSpec
            That chain.

        Raises
        ------
        RigError
            If the rig has no chain of that name.

        Examples
        --------
        >>> RigSpec.single(name="tail", root="t0", tip="t6").chain("tail").tip
        't6'
        """
        for c in self.chains:
            if c.name == name:
                return c
        raise RigError(
            f"{self.source or 'rig'}: no chain named {_short(name)}{did_you_mean(name, [c.name for c in self.chains])} "
            f"(chains: {', '.join(c.name for c in self.chains)})"
        )

    def with_(self, **changes: Any) -> RigSpec:
        """A copy with rig settings changed; chain fields apply to every chain.

        Parameters
        ----------
        **changes
            RigSpec fields, and :class:`ChainSpec` fields (except ``name``) for every chain.

        Returns
        -------
        RigSpec
            The changed copy.

        Examples
        --------
        >>> spec = RigSpec.single(root="a", tip="b")
        >>> spec.with_(deformer="harmonic", fps=24).chains[0].deformer
        'harmonic'
        """
        chain_fields = set(ChainSpec.__dataclass_fields__) - {"name"}
        own = {k: v for k, v in changes.items() if k in chain_fields}
        rest = {k: v for k, v in changes.items() if k not in chain_fields}
        chains = tuple(replace(c, **own) for c in self.chains) if own else self.chains
        return replace(self, chains=chains, **rest)

    # ------------------------------------------------------------------ file form
    def to_toml(self) -> str:
        """The rig as format-version-2 TOML text (what :meth:`save` writes).

        Returns
        -------
        str
            The rig file's text.

        Examples
        --------
        >>> spec = RigSpec.single(root="t0", tip="t6", keys=4)
        >>> text = spec.to_toml()
        >>> text.splitlines()[0]
        'rigkit_rig = 2'
        >>> RigSpec.from_toml(text) == spec
        True
        """
        lines = [f"rigkit_rig = {FORMAT_VERSION}"]
        if self.character is not None:
            lines.append(f"character = {toml_value(self.character)}")
        lines += [
            "",
            "[ik]",
            f"tolerance = {toml_value(self.tolerance)}",
            f"max_iterations = {self.max_iterations}",
            "",
            "[fields]",
            f"weighting = {toml_value(self.weighting)}",
        ]
        defaults = ChainSpec()
        for c in self.chains:
            body: dict[str, Any] = {"name": c.name}
            if c.positions is not None:
                body["positions"] = [list(p) for p in c.positions]
            else:
                body["root"], body["tip"] = c.root, c.tip
            for key in ("keys", "degree", "deformer", "cone", "pole", "orientation", "end_site"):
                value = getattr(c, key)
                if value is not None and value != getattr(defaults, key):
                    body[key] = list(value) if isinstance(value, tuple) else value
            if c.hinge:
                body["hinge"] = list(c.hinge)
            if c.twist is not None:
                body["twist"] = {"start": c.twist.start, "end": c.twist.end, "target": c.twist.target}
            lines += ["", "[[chain]]"] + [f"{k} = {toml_value(v)}" for k, v in body.items()]
            if c.stretch is not None:
                st = c.stretch
                lines.append(
                    f"stretch = {{ max = {toml_value(st.max)}, volume = {toml_value(st.volume)}, "
                    f"bulge_max = {toml_value(st.bulge_max)} }}"
                )
            region: dict[str, Any] = {}
            if c.region != defaults.region:
                region["source"] = c.region
            if c.threshold != defaults.threshold:
                region["threshold"] = c.threshold
            if c.radius is not None:
                region["radius"] = c.radius
            if c.deform is not None:
                region["deform"] = list(c.deform)
            if region:
                lines += ["[chain.region]"] + [f"{k} = {toml_value(v)}" for k, v in region.items()]
            if c.track is not None:
                t = c.track
                lines += [
                    "[chain.track]",
                    f"space = {toml_value(t.space)}",
                    f"interpolation = {toml_value(t.interpolation)}",
                    f"times = {toml_value(list(t.times))}",
                    f"targets = {toml_value([list(p) for p in t.targets])}",
                ]
                if t.rotations is not None:
                    lines.append(f"rotations = {toml_value([list(q) for q in t.rotations])}")
                lines += [f"{k} = {toml_value(v)}" for k, v in (("base", t.base), ("loop", t.loop)) if v is not None]
        if self.base is not None or self.loop:
            lines += ["", "[track]"] + ([f"base = {toml_value(self.base)}"] if self.base is not None else [])
            lines.append(f"loop = {toml_value(self.loop)}")
        lines += ["", "[bake]", f"fps = {toml_value(self.fps)}", f"encoding = {toml_value(self.encoding)}"]
        if self.duration is not None:
            lines.append(f"duration = {toml_value(self.duration)}")
        return "\n".join(lines) + "\n"

    def save(self, path: str | os.PathLike) -> None:
        """Write the rig file (format version 2) atomically.

        Parameters
        ----------
        path : str or os.PathLike
            The rig file to write.

        Examples
        --------
        >>> spec = RigSpec.single(root="t0", tip="t6", keys=4)
        >>> import os, tempfile
        >>> path = os.path.join(tempfile.mkdtemp(), "tentacle.rig.toml")
        >>> spec.save(path)
        >>> RigSpec.load(path) == spec
        True
        """
        write_bytes_atomic(path, self.to_toml().encode("utf-8"))

    @classmethod
    def load(cls, path: str | os.PathLike) -> RigSpec:
        """Read and check a rig file; errors name the file and the field.

        Parameters
        ----------
        path : str or os.PathLike
            The rig file (TOML, format version 1 or 2).

        Returns
        -------
        RigSpec
            The checked spec; ``source`` is ``path``.

        Raises
        ------
        RigError
            If the file cannot be read or holds an invalid rig.

        Examples
        --------
        >>> spec = RigSpec.single(root="t0", tip="t6", keys=4)
        >>> import os, tempfile
        >>> path = os.path.join(tempfile.mkdtemp(), "tentacle.rig.toml")
        >>> spec.save(path)
        >>> loaded = RigSpec.load(path)
        >>> loaded.chains[0].keys, loaded.source == path
        (4, True)
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise RigError(f"{path}: cannot read rig file ({exc.strerror})") from None
        except UnicodeDecodeError:
            raise RigError(f"{path}: rig file is not UTF-8 text") from None
        return cls.from_toml(text, source=str(path))

    @classmethod
    def from_toml(cls, text: str, *, source: str | None = None) -> RigSpec:
        """Parse rig-file text (either format version).

        Parameters
        ----------
        text : str
            The rig file's text.
        source : str, optional
            The file it came from (named in errors).

        Returns
        -------
        RigSpec
            The checked spec.

        Raises
        ------
        RigError
            If the text is not valid TOML or not a valid rig.

        Examples
        --------
        >>> text = '''
        ... rigkit_rig = 2
        ... [[chain]]
        ... name = "tail"
        ... root = "t0"
        ... tip = "t6"
        ... keys = 4
        ... '''
        >>> spec = RigSpec.from_toml(text)
        >>> spec.chains[0].name, spec.chains[0].keys, spec.fps
        ('tail', 4, 30.0)
        """
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise RigError(f"{source or 'rig'}: invalid TOML: {exc}") from None
        except RecursionError:
            raise RigError(f"{source or 'rig'}: invalid TOML: nested too deeply") from None
        return cls.from_dict(doc, source=source)

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], *, source: str | None = None) -> RigSpec:
        """A spec from a parsed rig file (a dict as :mod:`tomllib` gives it).

        Parameters
        ----------
        doc : mapping
            The parsed rig file.
        source : str, optional
            The file it came from (named in errors).

        Returns
        -------
        RigSpec
            The checked spec.

        Raises
        ------
        RigError
            If the format version or a field is invalid.

        Examples
        --------
        >>> doc = {"rigkit_rig": 2, "chain": [{"name": "tail", "root": "t0", "tip": "t6"}], "bake": {"fps": 24}}
        >>> spec = RigSpec.from_dict(doc)
        >>> spec.chains[0].tip, spec.fps
        ('t6', 24.0)
        """
        where = source or "rig"
        version = doc.get("rigkit_rig")
        if version is None:
            raise RigError(f"{where}: missing 'rigkit_rig = {FORMAT_VERSION}' (the format version)")
        if isinstance(version, bool) or version not in (1, 2):
            raise RigError(
                f"{where}: rig format version {_short(version)} is not supported "
                f"(this rigkit reads versions 1 and {FORMAT_VERSION})"
            )
        return _from_v1(doc, where, source) if version == 1 else _from_v2(doc, where, source)

    def resolve_character(self) -> Path | None:
        """The character path, inside the rig file's folder.

        A rig file's ``character`` is resolved like a glTF file's URIs
        (:func:`rigkit.gltf.uris.inside_folder`): relative to the rig file's folder and never
        outside it (no absolute path, no ``..``, no symlink out), so a rig file someone sends
        cannot make rigkit read ``/dev/zero`` or another user's files. A character elsewhere
        is given on the command line instead (``rigkit bake FILE --rig RIG``), which overrides
        this entry. A spec built in code (no ``source``) names its path as given.

        Returns
        -------
        pathlib.Path or None
            The character file, or None when the rig names none.

        Raises
        ------
        RigError
            Naming the rig file and the ``character`` field, for a path outside its folder.

        Examples
        --------
        >>> import tempfile
        >>> folder = Path(tempfile.mkdtemp())
        >>> spec = RigSpec.single(root="t0", tip="t6", character="tentacle.glb", source=str(folder / "t.rig.toml"))
        >>> spec.resolve_character() == (folder / "tentacle.glb").resolve()
        True
        >>> print(RigSpec.single(root="t0", tip="t6").resolve_character())
        None
        >>> RigSpec.single(root="t0", tip="t6", character="../x.glb", source="t.rig.toml").resolve_character()
        Traceback (most recent call last):
        rigkit.errors.RigError: t.rig.toml: character '../x.glb' leaves the file's folder; pass the character on ...
        """
        if self.character is None:
            return None
        if not self.source:
            return Path(self.character)
        from rigkit.gltf.uris import inside_folder  # here: importing rigkit.gltf costs a start-up ~13 ms

        target = inside_folder(self.character, Path(self.source).parent)
        if isinstance(target, str):
            raise RigError(
                f"{self.source}: character {_short(self.character)} {target}; "
                "pass the character on the command line instead"
            )
        return target


# ---------------------------------------------------------------------- parsing
_V2_TOP = {"rigkit_rig", "character", "ik", "fields", "chain", "track", "bake"}
_V2_CHAIN = {
    "name",
    "root",
    "tip",
    "positions",
    "keys",
    "degree",
    "deformer",
    "cone",
    "pole",
    "hinge",
    "orientation",
    "end_site",
    "twist",
    "region",
    "track",
    "stretch",
}
_REGION = {"source", "threshold", "radius", "deform"}
_TWIST = {"start", "end", "target"}
_TRACK = {"space", "interpolation", "times", "targets", "rotations", "base", "loop"}
_BASE = {"base", "loop"}
_IK = {"tolerance", "max_iterations"}
_BAKE = {"fps", "duration", "encoding"}


def _from_v2(doc: Mapping[str, Any], where: str, source: str | None) -> RigSpec:
    _known(doc, _V2_TOP, "top level", where)
    ik = _table(doc, "ik", where)
    _known(ik, _IK, "[ik]", where)
    fields_ = _table(doc, "fields", where)
    _known(fields_, {"weighting"}, "[fields]", where)
    bake = _table(doc, "bake", where)
    _known(bake, _BAKE, "[bake]", where)
    base = _table(doc, "track", where)
    _known(base, _BASE, "[track]", where)
    chains_doc = doc.get("chain")
    if chains_doc is None:
        raise RigError(f"{where}: no [[chain]] table; a version-2 rig file lists its chains as [[chain]]")
    if not isinstance(chains_doc, list) or not all(isinstance(c, dict) for c in chains_doc):
        raise RigError(f"{where}: 'chain' must be an array of tables ([[chain]], one per chain)")
    chains = []
    for i, c in enumerate(chains_doc):
        label = f"chain[{i}]" + (f" ({c['name']!r})" if isinstance(c.get("name"), str) else "")
        _known(c, _V2_CHAIN, f"[[chain]] {label}", where)
        get = _Getter(c, f"{where}: {label}")
        region = _table(c, "region", f"{where}: {label}")
        _known(region, _REGION, f"[chain.region] of {label}", where)
        rget = _Getter(region, f"{where}: {label}: region")
        track = _table(c, "track", f"{where}: {label}")
        _known(track, _TRACK, f"[chain.track] of {label}", where)
        chains.append(
            ChainSpec(
                name=get("name", f"chain{i}", _str),
                root=get("root", None, _joint_ref),
                tip=get("tip", None, _joint_ref),
                positions=get("positions", None, _points),
                keys=get("keys", None, _int),
                degree=get("degree", 3, _int),
                deformer=get("deformer", "spline", _str),
                cone=get("cone", None, _float),
                pole=get("pole", None, _pole),
                hinge=get("hinge", (), _joint_refs),
                orientation=get("orientation", "follow", _str),
                end_site=get("end_site", None, _bool),
                twist=_twist(c, f"{where}: {label}") if "twist" in c else None,
                region=rget("source", "skin", _str),
                threshold=rget("threshold", 0.0, _float),
                radius=rget("radius", None, _float),
                deform=rget("deform", None, _indices),
                track=_track(track, f"{where}: {label}: track") if track else None,
                stretch=_stretch(c, f"{where}: {label}"),
            )
        )
    iget, fget, bget = (_Getter(t, f"{where}: [{n}]") for t, n in ((ik, "ik"), (fields_, "fields"), (bake, "bake")))
    top, tget = _Getter(doc, where), _Getter(base, f"{where}: [track]")
    return RigSpec(
        chains=tuple(chains),
        character=top("character", None, _str),
        tolerance=iget("tolerance", 1e-3, _float),
        max_iterations=iget("max_iterations", 100, _int),
        weighting=fget("weighting", "mean_value", _str),
        fps=bget("fps", 30.0, _float),
        duration=bget("duration", None, _float),
        encoding=bget("encoding", "auto", _str),
        base=tget("base", None, _str),
        loop=tget("loop", False, _bool),
        version=2,
        source=source,
    )


def _from_v1(doc: Mapping[str, Any], where: str, source: str | None) -> RigSpec:
    allowed = {
        "": {"rigkit_rig", "character", "chain", "region", "spline", "deformer", "ik", "track", "bake"},
        "chain": {"root", "tip", "positions"},
        "region": {"source", "threshold", "radius", "deform"},
        "spline": {"keys", "degree"},
        "deformer": {"kind", "weighting"},
        "ik": {"tolerance", "max_iterations", "cone"},
        "track": {"interpolation", "space", "times", "targets"},
        "bake": {"fps", "duration", "encoding"},
    }
    tables = {"": doc}
    for section, keys in allowed.items():
        body = doc if section == "" else _table(doc, section, where)
        tables[section] = body
        _known(body, keys, f"[{section}]" if section else "top level", where)
    g = {s: _Getter(t, f"{where}: [{s}]" if s else where) for s, t in tables.items()}
    track = tables["track"]
    if bool(track.get("times") is None) != bool(track.get("targets") is None):
        raise RigError(f"{where}: [track] needs both times and targets")
    chain = ChainSpec(
        name="chain",
        root=g["chain"]("root", None, _joint_ref),
        tip=g["chain"]("tip", None, _joint_ref),
        positions=g["chain"]("positions", None, _points),
        keys=g["spline"]("keys", DEFAULT_KEYS, _int),
        degree=g["spline"]("degree", 3, _int),
        deformer=g["deformer"]("kind", "spline", _str),
        cone=g["ik"]("cone", None, _float),
        end_site=False,  # version 1 chains end at their tip joint
        region=g["region"]("source", "skin", _str),
        threshold=g["region"]("threshold", 0.02, _float),
        radius=g["region"]("radius", None, _float),
        deform=g["region"]("deform", None, _indices),
        track=_track(track, f"{where}: [track]") if track.get("times") is not None else None,
    )
    return RigSpec(
        chains=(chain,),
        character=g[""]("character", None, _str),
        tolerance=g["ik"]("tolerance", 1e-3, _float),
        max_iterations=g["ik"]("max_iterations", 100, _int),
        weighting=g["deformer"]("weighting", "mean_value", _str),
        fps=g["bake"]("fps", 30.0, _float),
        duration=g["bake"]("duration", None, _float),
        encoding=g["bake"]("encoding", "auto", _str),
        version=1,
        source=source,
    )


def _track(body: Mapping[str, Any], where: str) -> TrackSpec:
    get = _Getter(body, where)
    times = get("times", None, _floats)
    targets = get("targets", None, _points)
    base, loop = get("base", None, _str), get("loop", None, _bool)
    if times is None and targets is None and base is not None:
        times, targets = (0.0,), ((0.0, 0.0, 0.0),)  # a chain that only follows its clip
    if times is None or targets is None:
        raise RigError(f"{where}: needs both times and targets")
    return TrackSpec(
        times,
        targets,
        get("interpolation", "cubic", _str),
        get("space", "offset", _str),
        base=base,
        loop=loop,
        rotations=get("rotations", None, _quaternions),
    )


def _twist(chain: Mapping[str, Any], where: str) -> TwistSpec:
    body = _table(chain, "twist", where)
    _known(body, _TWIST, "twist", where)
    get = _Getter(body, f"{where}: twist")
    return TwistSpec(get("start", 0.0, _float), get("end", 0.0, _float), get("target", "none", _str))


def _stretch(chain: Mapping[str, Any], where: str) -> StretchSpec | None:
    if "stretch" not in chain:
        return None
    body = _table(chain, "stretch", where)
    _known(body, _STRETCH, "stretch", where)
    get = _Getter(body, f"{where}: stretch")
    d = StretchSpec()
    return StretchSpec(get("max", d.max, _float), get("volume", d.volume, _str), get("bulge_max", d.bulge_max, _float))


def _base(chain: ChainSpec) -> str | None:
    return chain.track.base if chain.track is not None else None


def _table(doc: Mapping[str, Any], key: str, where: str) -> dict:
    body = doc.get(key, {})
    if not isinstance(body, dict):
        raise RigError(f"{where}: [{key}] must be a table")
    return body


def _known(body: Mapping[str, Any], keys: set[str], label: str, where: str) -> None:
    extra = set(body) - keys
    if extra:
        raise RigError(f"{where}: unknown key(s) {sorted(extra)} in {label}; allowed: {sorted(keys)}")


class _Getter:
    """Reads ``body[key]`` through a converter; a bad value names the file and the field."""

    def __init__(self, body: Mapping[str, Any], where: str):
        self.body, self.where = body, where

    def __call__(self, key: str, default: Any, convert: Callable[[Any], Any]) -> Any:
        if key not in self.body:
            return default
        try:
            return convert(self.body[key])
        except (TypeError, ValueError) as exc:
            raise RigError(f"{self.where}: {key} = {_short(self.body[key])} is invalid ({exc})") from None


def _short(value: Any, limit: int = 60) -> str:
    """``repr`` cut to one short line: messages never echo kilobytes of input."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _choice(where: str, name: str, value: Any, options: tuple[str, ...]) -> None:
    if value not in options:
        raise RigError(f"{where}: {name} must be one of {list(options)}, got {_short(value)}")


def _int(v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ValueError("expected an integer")
    return v


def _float(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError("expected a number")
    x = float(v)
    if not math.isfinite(x):
        raise ValueError("expected a finite number")
    return x


def _bool(v: Any) -> bool:
    if not isinstance(v, bool):
        raise ValueError("expected true or false")
    return v


def _str(v: Any) -> str:
    if not isinstance(v, str):
        raise ValueError("expected a string")
    return v


def _floats(v: Any) -> tuple[float, ...]:
    if not isinstance(v, list):
        raise ValueError("expected a list of numbers")
    return tuple(_float(x) for x in v)


def _joint_ref(v: Any) -> str | int:
    if isinstance(v, bool) or not isinstance(v, (str, int)):
        raise ValueError("expected a joint name or index")
    if isinstance(v, int) and v < 0:
        raise ValueError("joint indices are not negative")
    return v


def _joint_refs(v: Any) -> tuple[str | int, ...]:
    if not isinstance(v, list):
        raise ValueError("expected a list of joint names")
    return tuple(_joint_ref(x) for x in v)


def _indices(v: Any) -> tuple[int, ...]:
    if not isinstance(v, list):
        raise ValueError("expected a list of vertex indices")
    out = tuple(_int(i) for i in v)
    if any(i < 0 for i in out):
        raise ValueError("vertex indices are not negative")
    return out


def _point(v: Any) -> Point:
    if not isinstance(v, list) or len(v) != 3:
        raise ValueError("expected an [x, y, z] point")
    x, y, z = (_float(c) for c in v)
    return (x, y, z)


def _points(v: Any) -> tuple[Point, ...]:
    if not isinstance(v, list):
        raise ValueError("expected a list of [x, y, z] points")
    return tuple(_point(p) for p in v)


def _quaternions(v: Any) -> tuple[Quaternion, ...]:
    if not isinstance(v, list) or not all(isinstance(q, list) and len(q) == 4 for q in v):
        raise ValueError("expected a list of [x, y, z, w] quaternions")
    return tuple((_float(q[0]), _float(q[1]), _float(q[2]), _float(q[3])) for q in v)


def _pole(v: Any) -> Point | str:
    return v if isinstance(v, str) else _point(v)


def toml_value(v: Any) -> str:
    """A value as TOML source text (numbers, strings, booleans and nested lists).

    Parameters
    ----------
    v : bool, int, float, str, list, tuple or dict
        The value (lists and tuples may nest; a dict is an inline table).

    Returns
    -------
    str
        Its TOML form.

    Examples
    --------
    >>> toml_value([1, 2.5, "a"])
    '[1, 2.5, "a"]'
    """
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):  # an inline table
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


__all__ = [
    "DEFAULT_KEYS",
    "DEFORMERS",
    "ENCODINGS",
    "FORMAT_VERSION",
    "ORIENTATIONS",
    "REGION_SOURCES",
    "ChainSpec",
    "RigSpec",
    "StretchSpec",
    "TrackSpec",
    "max_keys",
    "toml_value",
]
