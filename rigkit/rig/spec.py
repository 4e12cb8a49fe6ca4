"""Rig description files: a versioned TOML document holding everything a rig needs.

A rig file names the chain, the deformation region, the spline, the deformer, the IK
settings, the target track and the bake settings, so a rig can be saved, edited by hand
and re-used from the command line (``rigkit bake FILE --rig RIG``). Format version 1::

    rigkit_rig = 1                 # format version (required)
    character = "creature.glb"     # optional; relative to the rig file

    [chain]                        # joints from the character's skeleton ...
    root = "tail_00"               #   name or index of the first joint
    tip = "tail_11"                #   name or index of the end effector
    # positions = [[x, y, z], ...] # ... or explicit joint positions (world space)

    [region]                       # which vertices the chain deforms
    source = "skin"                # "skin" (skin weights on the chain's joints),
                                   # "distance" (within `radius` of the chain) or "vertices"
    threshold = 0.02               # skin: minimum total weight on the chain's joints
    # radius = 0.3                 # distance: in scene units
    # deform = [0, 1, 2, ...]      # vertices: explicit indices of the deformed region

    [spline]
    keys = 5                       # number of key motors K
    degree = 3                     # B-spline degree

    [deformer]
    kind = "spline"                # "spline" (spline path over λ) or "harmonic"
    weighting = "mean_value"       # Laplacian weights of the harmonic fields

    [ik]
    tolerance = 0.001              # end-effector tolerance, fraction of the chain length
    max_iterations = 100
    # cone = 25.0                  # optional: each joint's swing limit (degrees) from its parent

    [track]                        # the IK target's keyframes
    interpolation = "cubic"        # "linear", "step" or "cubic"
    space = "offset"               # "offset": from the tip's rest position; "world"
    times = [0.0, 1.0, 2.0]
    targets = [[0, 0, 0], [0.1, 0.2, 0], [0, 0, 0]]

    [bake]
    fps = 30
    duration = 2.0                 # default: the track's last key
    encoding = "morph"             # "morph", "pca" or "skin"

Unknown keys are an error (a typo must not be silently ignored).
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from rigkit.atomic import write_bytes_atomic
from rigkit.errors import RigError
from rigkit.rig.track import INTERPOLATIONS, Track

FORMAT_VERSION = 1
DEFORMERS = ("spline", "harmonic")
REGION_SOURCES = ("skin", "distance", "vertices")
ENCODINGS = ("morph", "pca", "skin")


def max_keys(n_bones: int) -> int:
    """The most key motors a chain of ``n_bones`` bones can fit.

    The fit samples the chain's base frame (u = 0), each bone's frame at its midpoint and
    the tip frame (u = 1): ``n_bones + 2`` samples. The first and the last key are held at
    the base and tip frames (a clamped B-spline passes through its end controls), so the
    remaining ``K - 2`` keys are fitted to the ``n_bones`` interior samples: ``K ≤ n_bones + 2``.

    Examples
    --------
    >>> max_keys(2)   # an arm: upper arm and forearm
    4
    """
    if n_bones < 1:
        raise RigError(f"a chain needs at least one bone, got {n_bones}")
    return n_bones + 2


@dataclass(frozen=True)
class RigSpec:
    """Everything a rig needs, as plain values (see the module docstring for the file form)."""

    character: str | None = None
    chain_root: str | int | None = None
    chain_tip: str | int | None = None
    chain_positions: tuple[tuple[float, float, float], ...] | None = None
    region: str = "skin"
    threshold: float = 0.02
    radius: float | None = None
    deform: tuple[int, ...] | None = None
    keys: int = 5
    degree: int = 3
    deformer: str = "spline"
    weighting: str = "mean_value"
    tolerance: float = 1e-3
    max_iterations: int = 100
    cone: float | None = None
    track_times: tuple[float, ...] | None = None
    track_targets: tuple[tuple[float, float, float], ...] | None = None
    track_interpolation: str = "cubic"
    track_space: str = "offset"
    fps: float = 30.0
    duration: float | None = None
    encoding: str = "morph"
    source: str | None = field(default=None, compare=False)  # the file it was read from

    def __post_init__(self):
        where = self.source or "rig"
        if (self.chain_positions is None) == (self.chain_root is None and self.chain_tip is None):
            if self.chain_positions is None:
                raise RigError(f"{where}: [chain] needs root and tip joints, or positions")
            raise RigError(f"{where}: [chain] takes either root/tip or positions, not both")
        if self.chain_positions is None and (self.chain_root is None or self.chain_tip is None):
            raise RigError(f"{where}: [chain] needs both root and tip")
        _choice(where, "region.source", self.region, REGION_SOURCES)
        _choice(where, "deformer.kind", self.deformer, DEFORMERS)
        _choice(where, "bake.encoding", self.encoding, ENCODINGS)
        _choice(where, "track.interpolation", self.track_interpolation, INTERPOLATIONS)
        _choice(where, "track.space", self.track_space, ("offset", "world"))
        if self.region == "distance" and not (self.radius and self.radius > 0):
            raise RigError(f"{where}: region.source = 'distance' needs a positive region.radius")
        if self.region == "vertices" and not self.deform:
            raise RigError(f"{where}: region.source = 'vertices' needs region.deform (vertex indices)")
        if self.keys < 2:
            raise RigError(f"{where}: spline.keys must be at least 2, got {self.keys}")
        if not 1 <= self.degree <= 7:
            raise RigError(f"{where}: spline.degree must be between 1 and 7, got {self.degree}")
        if not (self.tolerance > 0 and math.isfinite(self.tolerance)):
            raise RigError(f"{where}: ik.tolerance must be positive, got {self.tolerance}")
        if self.max_iterations < 1:
            raise RigError(f"{where}: ik.max_iterations must be at least 1")
        if self.cone is not None and not 0 < self.cone <= 180:
            raise RigError(f"{where}: ik.cone must be an angle in (0, 180] degrees, got {self.cone}")
        if not (self.fps > 0 and math.isfinite(self.fps)):
            raise RigError(f"{where}: bake.fps must be positive, got {self.fps}")
        if (self.track_times is None) != (self.track_targets is None):
            raise RigError(f"{where}: [track] needs both times and targets")

    def track(self, rest_tip: np.ndarray | None = None) -> Track | None:
        """The target track in world space (``rest_tip`` resolves ``space = "offset"``)."""
        if self.track_times is None:
            return None
        targets = np.asarray(self.track_targets, dtype=np.float64)
        if self.track_space == "offset":
            if rest_tip is None:
                raise RigError(f"{self.source or 'rig'}: an offset track needs the chain's rest tip")
            targets = targets + np.asarray(rest_tip, dtype=np.float64)
        try:
            return Track(np.asarray(self.track_times), targets, self.track_interpolation)
        except Exception as exc:  # InputError from Track, re-labelled with the file
            raise RigError(f"{self.source or 'rig'}: [track]: {exc}") from None

    def with_(self, **changes: Any) -> RigSpec:
        return replace(self, **changes)

    # ------------------------------------------------------------------ file form
    def to_toml(self) -> str:
        doc: dict[str, Any] = {"rigkit_rig": FORMAT_VERSION}
        if self.character is not None:
            doc["character"] = self.character
        chain: dict[str, Any] = {}
        if self.chain_positions is not None:
            chain["positions"] = [list(p) for p in self.chain_positions]
        else:
            chain["root"], chain["tip"] = self.chain_root, self.chain_tip
        region: dict[str, Any] = {"source": self.region, "threshold": self.threshold}
        if self.radius is not None:
            region["radius"] = self.radius
        if self.deform is not None:
            region["deform"] = list(self.deform)
        sections = {
            "chain": chain,
            "region": region,
            "spline": {"keys": self.keys, "degree": self.degree},
            "deformer": {"kind": self.deformer, "weighting": self.weighting},
            "ik": {"tolerance": self.tolerance, "max_iterations": self.max_iterations},
        }
        if self.cone is not None:
            sections["ik"]["cone"] = self.cone
        if self.track_times is not None:
            sections["track"] = {"interpolation": self.track_interpolation, "space": self.track_space,
                                 "times": list(self.track_times),
                                 "targets": [list(p) for p in self.track_targets]}
        bake: dict[str, Any] = {"fps": self.fps, "encoding": self.encoding}
        if self.duration is not None:
            bake["duration"] = self.duration
        sections["bake"] = bake
        lines = [f"{k} = {_toml_value(v)}" for k, v in doc.items()]
        for name, body in sections.items():
            lines.append("")
            lines.append(f"[{name}]")
            lines.extend(f"{k} = {_toml_value(v)}" for k, v in body.items())
        return "\n".join(lines) + "\n"

    def save(self, path: str | os.PathLike) -> None:
        """Write the rig file atomically."""
        write_bytes_atomic(path, self.to_toml().encode("utf-8"))

    @classmethod
    def load(cls, path: str | os.PathLike) -> RigSpec:
        """Read and check a rig file; errors name the file and the field."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise RigError(f"{path}: cannot read rig file ({exc.strerror})") from None
        except UnicodeDecodeError:
            raise RigError(f"{path}: rig file is not UTF-8 text") from None
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise RigError(f"{path}: invalid TOML: {exc}") from None
        return cls.from_dict(doc, source=str(path))

    @classmethod
    def from_dict(cls, doc: dict, *, source: str | None = None) -> RigSpec:
        where = source or "rig"
        version = doc.get("rigkit_rig")
        if version is None:
            raise RigError(f"{where}: missing 'rigkit_rig = {FORMAT_VERSION}' (the format version)")
        if version != FORMAT_VERSION:
            raise RigError(f"{where}: rig format version {version!r} is not supported "
                           f"(this rigkit reads version {FORMAT_VERSION})")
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
        for section, keys in allowed.items():
            body = doc if section == "" else doc.get(section, {})
            if not isinstance(body, dict):
                raise RigError(f"{where}: [{section}] must be a table")
            extra = set(body) - keys
            if extra:
                label = f"[{section}]" if section else "top level"
                raise RigError(f"{where}: unknown key(s) {sorted(extra)} in {label}; "
                               f"allowed: {sorted(keys)}")
        get = _Getter(doc, where)
        positions = get("chain", "positions", None, _points)
        kwargs = dict(
            character=get("", "character", None, str),
            chain_root=get("chain", "root", None, _joint_ref),
            chain_tip=get("chain", "tip", None, _joint_ref),
            chain_positions=positions,
            region=get("region", "source", "skin", str),
            threshold=get("region", "threshold", 0.02, float),
            radius=get("region", "radius", None, float),
            deform=get("region", "deform", None, _indices),
            keys=get("spline", "keys", 5, _int),
            degree=get("spline", "degree", 3, _int),
            deformer=get("deformer", "kind", "spline", str),
            weighting=get("deformer", "weighting", "mean_value", str),
            tolerance=get("ik", "tolerance", 1e-3, float),
            max_iterations=get("ik", "max_iterations", 100, _int),
            cone=get("ik", "cone", None, float),
            track_times=get("track", "times", None, lambda v: tuple(float(x) for x in v)),
            track_targets=get("track", "targets", None, _points),
            track_interpolation=get("track", "interpolation", "cubic", str),
            track_space=get("track", "space", "offset", str),
            fps=get("bake", "fps", 30.0, float),
            duration=get("bake", "duration", None, float),
            encoding=get("bake", "encoding", "morph", str),
            source=source,
        )
        return cls(**kwargs)

    def resolve_character(self) -> Path | None:
        """The character path, relative to the rig file's folder."""
        if self.character is None:
            return None
        p = Path(self.character)
        if not p.is_absolute() and self.source:
            p = Path(self.source).parent / p
        return p


class _Getter:
    def __init__(self, doc: dict, where: str):
        self.doc, self.where = doc, where

    def __call__(self, section: str, key: str, default, convert):
        body = self.doc if section == "" else self.doc.get(section, {})
        if key not in body:
            return default
        try:
            return convert(body[key])
        except (TypeError, ValueError) as exc:
            name = f"{section}.{key}" if section else key
            raise RigError(f"{self.where}: {name} = {body[key]!r} is invalid ({exc})") from None


def _choice(where: str, name: str, value: str, options: tuple[str, ...]) -> None:
    if value not in options:
        raise RigError(f"{where}: {name} must be one of {list(options)}, got {value!r}")


def _int(v) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ValueError("expected an integer")
    return v


def _joint_ref(v) -> str | int:
    if isinstance(v, bool) or not isinstance(v, (str, int)):
        raise ValueError("expected a joint name or index")
    return v


def _indices(v) -> tuple[int, ...]:
    return tuple(_int(i) for i in v)


def _points(v) -> tuple[tuple[float, float, float], ...]:
    pts = tuple(tuple(float(x) for x in p) for p in v)
    if any(len(p) != 3 for p in pts):
        raise ValueError("expected a list of [x, y, z] points")
    if not all(math.isfinite(x) for p in pts for x in p):
        raise ValueError("points must be finite")
    return pts


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(float(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


__all__ = ["max_keys", "RigSpec", "FORMAT_VERSION", "DEFORMERS", "ENCODINGS", "REGION_SOURCES"]
