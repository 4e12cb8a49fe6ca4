"""Which joint chains of a character's skeleton a rig can drive, what they are, and a starter rig.

Pure functions over :class:`rigkit.model.Character` (no file access):

- :func:`candidate_chains` — every run of joints the skeleton allows, with what a rig
  needs to know about it (bones, length, the most key motors, vertices it moves, whether
  it works as written and why not).
- :func:`find_limbs` — arms, legs, neck, tail and spine among those runs, sided left or
  right, with a pole and hinge joints for arms and legs.
- :func:`starter_track` — a short reach per limb, in rig-file offset units.
- :func:`starter_rig_toml` — all of it as a format-2 rig file (``rigkit init``).

A *run* follows single children: it starts at a branching joint (or a skeleton root) and
goes down through joints with exactly one child to a leaf or to the next branching joint.
A run that hangs from a branching joint is listed twice: rooted at the branching joint
itself (a tail rooted at the hips, an arm rooted at the chest) and rooted one joint lower,
at the limb's own first joint (the clavicle or upper arm). Limbs use the lower root, so
the joint that several limbs share is left to the spine; the spine keeps its root.

The effector of a chain whose tip is a leaf is its *end site*: the tip's bone continued
to the far end of the vertices skinned to the tip (:func:`end_site`), which is one more
bone. Directions follow glTF: +Y up; the character's forward is read from its feet (the
horizontal direction its toes point), and its left is up × forward, so a character
facing +Z has its left at +X.
"""

from __future__ import annotations

import math
import re
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from rigkit.errors import RigError
from rigkit.model import Character, Skeleton
from rigkit.rig.spec import max_keys, toml_value

__all__ = [
    "KINDS",
    "BodyFrame",
    "ChainCandidate",
    "Limb",
    "body_frame",
    "candidate_chains",
    "end_site",
    "find_limbs",
    "moved_vertices",
    "starter_rig_toml",
    "starter_track",
]

#: Limb kinds, in the order a starter rig lists them ("chain": a run that is none of the others).
KINDS = ("spine", "neck", "arm", "leg", "tail", "chain")

#: Joint-name words that say what a limb is (matched case-insensitively against the words of
#: a joint name: "LeftForeArm" reads as left, fore, arm; a word may end with the keyword).
_NAME_WORDS = {
    "tail": ("tail",),
    "leg": ("leg", "thigh", "knee", "foot", "ankle", "toe", "shin", "calf"),
    "arm": ("arm", "hand", "shoulder", "clavicle", "elbow", "wrist", "finger"),
    "neck": ("neck", "head"),
    "spine": ("spine", "chest", "hip", "hips", "pelvis", "torso", "back"),
}
# Ties between kinds go to the earlier one: a "tail" word is the clearest, a spine word the vaguest.
_NAME_PRIORITY = ("tail", "leg", "arm", "neck", "spine")

# A reach key lands this fraction of the chain's length from its root: short enough that the
# limb must bend, inside the ~85 % of the reach that FABRIK meets without straightening.
#: an end site must reach at least this fraction of the parent bone's length past the leaf
END_SITE_MIN = 0.25
#: a limb whose middle joint sits this fraction of its length off the root–tip line is bent
#: at rest, and its pole follows that bend
BENT = 0.01
_REACH = {"arm": 0.9, "leg": 0.9, "neck": 0.95, "tail": 0.9, "spine": 0.95, "chain": 0.9}
#: how far each starter-track key turns a limb from its rest direction, degrees
_SWING = {"arm": 40.0, "leg": 20.0, "neck": 30.0, "tail": 25.0, "spine": 20.0, "chain": 30.0}


@dataclass(frozen=True)
class ChainCandidate:
    """One run of joints a rig can use as a chain (see the module docstring).

    ``bones`` counts one bone per joint pair plus the end-site bone when the tip is a leaf
    with vertices beyond it; ``length`` is their total; ``max_keys`` is
    :func:`rigkit.rig.spec.max_keys` of the joint pairs (the key-motor spline runs along the
    joints; an end site's bone only extends the IK), None for a single joint; ``vertices`` is how
    many vertices have skin weight on the joints the chain moves (all of its joints and
    their descendants, except a branching root, which the chain does not turn for the other
    limbs that hang from it). ``works`` is False with ``problem`` saying why when the run
    has no bone, a zero-length bone or fewer than three weighted vertices.
    """

    root: str
    tip: str
    joints: tuple[str, ...]
    bones: int
    length: float
    max_keys: int | None
    vertices: int
    works: bool
    problem: str | None
    end_site: tuple[float, float, float] | None
    branching_root: bool


@dataclass(frozen=True)
class Limb:
    """A chain picked and named for a starter rig.

    ``kind`` is one of :data:`KINDS`; ``side`` is "left", "right" or "" (on the midline, or
    not an arm or leg); ``pole`` is the world point the middle joint bends toward (arms and
    legs of three or more points, else None) and ``hinge`` the joints that bend about one
    axis (the elbow or knee). A leg ends at its ankle with ``orientation = "hold"`` (the foot
    keeps its rest rotation and the toes do not crumple); an arm ends at its wrist and a neck
    at its head joint with no end site (``end_site = False``: the hand turns with the forearm,
    the head with the neck).
    """

    name: str
    kind: str
    side: str
    root: str
    tip: str
    pole: tuple[float, float, float] | None
    hinge: tuple[str, ...]
    orientation: str = "follow"
    end_site: bool | None = None


@dataclass(frozen=True)
class BodyFrame:
    """The character's directions: unit ``up``, ``forward`` (horizontal) and ``left`` = up × forward.

    ``source`` says where ``forward`` came from ("feet", "tail", "neck" or "default").
    """

    up: tuple[float, float, float]
    forward: tuple[float, float, float]
    left: tuple[float, float, float]
    source: str


# --- runs of joints -----------------------------------------------------------------------


class _Analysis:
    """Everything about one character that the public functions share (computed once per call)."""

    def __init__(self, character: Character, *, candidates: bool = True):
        sk = character.skeleton
        if sk is None:
            raise RigError(f"{character.name}: the character has no skeleton, so it has no joint chains")
        self.character = character
        self.sk: Skeleton = sk
        self.rest = sk.rest_positions
        # Each joint's subtree is one interval of a preorder numbering, so the joints below
        # any joint are found without a pass over the whole skeleton (linear in all, for
        # skeletons of 100,000 joints); iterative, so depth costs no recursion.
        self.order, self.preorder, self.subtree = _preorder(sk)
        # each influence as the preorder position of its joint (−1 where its weight is 0): the
        # sparse skin, never the (V, J) dense matrix, which 10,000 joints would make gigabytes
        joints, weights = character.joints, character.weights
        assert joints is not None and weights is not None  # a character with a skeleton has both
        self.influence = np.where(weights > 0, self.preorder[joints], -1)
        lo, hi = character.bounds
        self.scale = max(float(np.linalg.norm(hi - lo)), float(np.ptp(self.rest, axis=0).max(initial=0.0)), 1e-300)
        self.n_children = np.bincount(sk.parents[sk.parents >= 0], minlength=len(sk))
        self.runs = self._runs()
        self.candidates = [self._candidate(run) for run in self.runs] if candidates else []

    def _through(self, j: int) -> int:
        """The child a run goes on through at joint ``j``, or −1 where the skeleton branches.

        The only child; or, where every other child is a twig (a leaf or a two-joint
        decoration: a mane or ear bone, a breast or belly bone) and one child's subtree has
        three times as many joints as all the twigs, that one: a horse's neck runs on past
        its mane, a cat's spine past its belly bone.
        """
        kids = self.sk.children(j)
        if len(kids) == 1:
            return int(kids[0])
        if len(kids) == 0:
            return -1
        sizes = self.subtree[kids]
        big = int(np.argmax(sizes))
        rest = np.delete(sizes, big)
        if rest.max() <= 2 and sizes[big] >= 3 * rest.sum():
            return int(kids[big])
        return -1

    def _runs(self) -> list[list[int]]:
        sk = self.sk
        self.through = np.array([self._through(j) for j in range(len(sk))], dtype=np.int64)
        self.twigs: set[tuple[int, ...]] = set()  # runs off a joint the body runs on through
        runs = []
        for s in range(len(sk)):
            kids = [int(c) for c in sk.children(s)]
            for c in kids:
                if c == self.through[s] and sk.parents[s] >= 0:
                    continue  # the run that reached s goes on through c
                run = [s, c]
                while self.through[run[-1]] >= 0:
                    run.append(int(self.through[run[-1]]))
                twig = self.through[s] >= 0 and c != self.through[s]
                variants = [run, run[1:]] if len(kids) > 1 and len(run) > 2 else [run]  # and from its own joint
                runs += variants
                if twig:
                    self.twigs.update(tuple(v) for v in variants)
        return runs

    def moved(self, run: list[int]) -> np.ndarray:
        """(V,) mask of the vertices a chain along ``run`` moves."""
        top = run[1] if self.n_children[run[0]] > 1 else run[0]  # the joints below it are its own
        start = self.preorder[top]
        return ((self.influence >= start) & (self.influence < start + self.subtree[top])).any(axis=1)

    def limb_candidate(self, limb: Limb) -> ChainCandidate:
        """The chain the rig builds for ``limb`` (its end site only where it uses one)."""
        return self._candidate(self.sk.chain(limb.root, limb.tip), end_site=_uses_end_site(limb))

    def points(self, run: list[int]) -> np.ndarray:
        """The chain's points: its joints' rest positions, then the end site when there is one."""
        site = end_site(self.character, run[-1])
        pts = self.rest[run]
        return pts if site is None else np.vstack([pts, site])

    def _candidate(self, run: list[int], *, end_site: bool = True) -> ChainCandidate:
        names = self.sk.names
        pts = self.points(run) if end_site else self.rest[run]
        lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        n_moved = int(self.moved(run).sum())
        problem = None
        zero = np.flatnonzero(lengths <= 1e-9 * self.scale)
        if len(lengths) == 0:
            problem = "no bone"
        elif len(run) < 2:
            problem = "a single joint: start the chain at a joint above it"
        elif zero.size:
            a = names[run[zero[0]]]
            b = names[run[zero[0] + 1]] if zero[0] + 1 < len(run) else "its end site"
            problem = f"bone {a} → {b} has zero length"
        elif n_moved < 3:
            problem = f"only {n_moved} vertices are weighted on it"
        site = pts[-1] if len(pts) > len(run) else None
        return ChainCandidate(
            root=names[run[0]],
            tip=names[run[-1]],
            joints=tuple(names[j] for j in run),
            bones=len(lengths),
            length=float(lengths.sum()),
            max_keys=max_keys(len(run) - 1) if len(run) >= 2 else None,
            vertices=n_moved,
            works=problem is None,
            problem=problem,
            end_site=None if site is None else (float(site[0]), float(site[1]), float(site[2])),
            branching_root=bool(self.n_children[run[0]] > 1),
        )


def _preorder(sk: Skeleton) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The joints in preorder, each joint's position in it, and each joint's subtree size."""
    J = len(sk)
    size = np.ones(J, dtype=np.int64)
    parents = sk.parents
    for j in range(J - 1, -1, -1):  # children come after their parent: sizes bottom-up
        if parents[j] >= 0:
            size[parents[j]] += size[j]
    order = np.empty(J, dtype=np.int64)
    stack = sk.roots()[::-1]
    k = 0
    while stack:
        j = stack.pop()
        order[k] = j
        k += 1
        stack.extend(reversed(sk.children(j)))
    position = np.empty(J, dtype=np.int64)
    position[order] = np.arange(J)
    return order, position, size


def end_site(character: Character, joint: int | str, *, weights: np.ndarray | None = None) -> np.ndarray | None:
    """Where the bone of a leaf joint ends: the far end of the vertices skinned to it.

    The bone continues the parent → joint direction (or, when the joint coincides with its
    parent or has none, the direction from the joint to its vertices' weighted centre) up
    to the farthest vertex with weight on the joint.

    Parameters
    ----------
    character : a skinned character
    joint : index or name of a joint of ``character.skeleton``
    weights : (V, J) ``character.dense_weights()``, when the caller already has it

    Returns
    -------
    (3,) float64 world position, or None when the joint has children or its vertices reach less
    than :data:`END_SITE_MIN` of the parent bone past it.

    Examples
    --------
    >>> import rigkit
    >>> c = rigkit.default_character(detail=0.25)
    >>> site = end_site(c, "front_leg_L_foot")   # the toes reach well past the ankle
    >>> bool(site[1] < c.skeleton.rest_positions[c.skeleton.index("front_leg_L_foot")][1])   # down to the ground
    True
    >>> end_site(c, "tail_11") is None   # the tail's mesh ends at its last joint
    True
    """
    sk = character.skeleton
    if sk is None:
        raise RigError(f"{character.name}: the character has no skeleton")
    j = sk.index(joint) if isinstance(joint, str) else int(joint)
    if sk.children(j):
        return None
    if weights is not None:
        w = weights[:, j]
    else:  # from the sparse skin: a dense (V, J) matrix can be gigabytes
        assert character.joints is not None and character.weights is not None
        w = np.where(character.joints == j, character.weights, 0.0).sum(axis=1)
    mask = w > 0
    if not mask.any():
        return None
    tip = sk.rest_positions[j]
    verts = character.vertices[mask]
    p = int(sk.parents[j])
    tiny = 1e-9 * max(character.diagonal, 1e-300)
    d = tip - sk.rest_positions[p] if p >= 0 else np.zeros(3)
    if np.linalg.norm(d) <= tiny:
        d = np.average(verts, axis=0, weights=w[mask]) - tip
    norm = float(np.linalg.norm(d))
    if norm <= tiny:
        return None
    d = d / norm
    reach = float(np.max((verts - tip) @ d))
    # a stub much shorter than the bone before it is no limb segment of its own: a bone that
    # short only slows the solver and adds nothing a target could reach
    parent_bone = float(np.linalg.norm(tip - sk.rest_positions[p])) if p >= 0 else 0.0
    if reach <= max(tiny, END_SITE_MIN * parent_bone):
        return None
    return tip + reach * d


def moved_vertices(character: Character, chains: ChainCandidate | list[ChainCandidate]) -> np.ndarray:
    """(V,) boolean mask of the vertices one chain, or any of several chains, moves.

    A chain's mask is what its ``vertices`` counts.

    Examples
    --------
    >>> import rigkit
    >>> c = rigkit.default_character(detail=0.25)
    >>> tail = next(ch for ch in candidate_chains(c) if ch.root == "tail_00")
    >>> int(moved_vertices(c, tail).sum()) == tail.vertices
    True
    """
    a = _Analysis(character, candidates=False)
    mask = np.zeros(character.n_vertices, dtype=bool)
    for ch in [chains] if isinstance(chains, ChainCandidate) else chains:
        mask |= a.moved(a.sk.chain(ch.root, ch.tip))
    return mask


def candidate_chains(character: Character) -> list[ChainCandidate]:
    """Every run of joints of the character's skeleton that a chain can follow.

    Parameters
    ----------
    character : a skinned character (raises :class:`~rigkit.errors.RigError` without a skeleton)

    Returns
    -------
    list of :class:`ChainCandidate`, in skeleton order of their roots.

    Examples
    --------
    >>> import rigkit
    >>> chains = candidate_chains(rigkit.default_character(detail=0.25))
    >>> tail = next(c for c in chains if c.root == "tail_00")
    >>> tail.tip, tail.bones, tail.works
    ('tail_11', 11, True)
    """
    return list(_Analysis(character).candidates)


# --- what each run is ---------------------------------------------------------------------


def _unit(v: np.ndarray, fallback: np.ndarray | None = None) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n > 1e-12:
        return v / n
    return np.zeros(3) if fallback is None else fallback


def _is_collarbone(name: str) -> bool:
    """Whether a joint's name says it is a clavicle or scapula (``LeftShoulder``, ``shoulder.L``, ``Clavicle_R``)."""
    return any(w in ("shoulder", "clavicle", "scapula", "collar") for w in _words(name))


def _words(name: str) -> list[str]:
    return [w.lower() for w in re.findall(r"[A-Z]?[a-z]+|[A-Z]+(?![a-z])", name)]


def _kind_from_names(names: tuple[str, ...]) -> str | None:
    hits = dict.fromkeys(_NAME_PRIORITY, 0)
    for name in names:
        for word in _words(name):
            for kind, keys in _NAME_WORDS.items():
                if any(word == k or (len(k) >= 3 and word.endswith(k)) for k in keys):
                    hits[kind] += 1
    best = max(_NAME_PRIORITY, key=lambda k: (hits[k], -_NAME_PRIORITY.index(k)))
    return best if hits[best] else None


@dataclass
class _Pick:
    run: list[int]
    cand: ChainCandidate
    pts: np.ndarray
    attach: np.ndarray  # the joint the limb hangs from (the body side of it)
    kind: str | None = "chain"
    side: str = ""


class _Limbs:
    """Classifies the runs of one character into limbs (arms, legs, ...), then names them."""

    def __init__(self, a: _Analysis):
        self.a = a
        lo, hi = a.character.bounds
        self.ymin, self.height = float(lo[1]), max(float(hi[1] - lo[1]), 1e-300)
        self.up = np.array([0.0, 1.0, 0.0])
        self.picks = self._pick_runs()
        for p in self.picks:
            p.kind = self._kind_before_frame(p)
        self.frame = self._frame()
        fwd, left = np.array(self.frame.forward), np.array(self.frame.left)
        for p in self.picks:
            if p.kind is None:
                p.kind = self._kind_by_direction(p, fwd, left)
        # what hangs from the end of a limb (fingers, toes, a palm bone; a head's ears, eyes
        # and jaw) is part of its hand, foot or head, not a limb (`rigkit info` lists them)
        ends = [p.run[-1] for p in self.picks if p.kind in ("arm", "leg", "neck", "tail")]
        self.picks = [p for p in self.picks if not any(self._below(p.run[0], e) for e in ends)]
        self.picks = self._buildable(self._joined_spines(self.picks))
        for p in self.picks:
            if p.kind in ("arm", "leg"):
                lateral = float((p.pts.mean(axis=0) - p.attach) @ left)
                if abs(lateral) > 0.02 * p.cand.length:
                    p.side = "left" if lateral > 0 else "right"
        self.limbs = self._name(fwd, left)

    def _pick_runs(self) -> list[_Pick]:
        """One run per limb: the variant from the limb's own first joint when it works."""
        a, out = self.a, []
        by_run = {tuple(r): c for r, c in zip(a.runs, a.candidates, strict=True)}
        for run, cand in zip(a.runs, a.candidates, strict=True):
            if not (cand.branching_root or a.sk.parents[run[0]] < 0):
                continue  # a lower variant: looked at together with its full run
            if tuple(run) in a.twigs:
                continue  # a mane or ear bone the body runs on past: not a limb
            lower = by_run.get(tuple(run[1:])) if len(run) > 2 and cand.branching_root else None
            internal = a.n_children[run[-1]] > 1  # ends at a branching joint: the body, not a limb
            use = run
            if lower is not None and lower.works:
                # a limb from its own first joint; a spine from above the hips, so that the
                # pelvis (and the legs and tail hanging from it) stay put while the torso bends
                use, cand = run[1:], lower
            if not cand.works:
                continue
            out.append(_Pick(use, cand, a.points(use), a.rest[run[0]].copy()))
            if internal:
                out[-1].kind = "spine"
        return out

    def _joined_spines(self, picks: list[_Pick]) -> list[_Pick]:
        """Spine picks end to end (one's tip the next's root) joined into one spine.

        A spine cut at every joint a leg or an arm leaves (a bird's, a cat's) would make
        chains that share a joint, which the rig solves together, and a one-bone piece's
        carried target does not follow the piece below it there (it missed by 5 % of its
        length). One spine through those joints carries the legs and arms hanging from them.
        """
        out = list(picks)
        joined = True
        while joined:
            joined = False
            for a_pick in out:
                b_pick = next(
                    (q for q in out if q is not a_pick and q.kind == "spine" and q.run[0] == a_pick.run[-1]), None
                )
                if a_pick.kind == "spine" and b_pick is not None:
                    run = a_pick.run + b_pick.run[1:]
                    cand = self.a._candidate(run)
                    if cand.works:
                        merged = _Pick(run, cand, self.a.points(run), a_pick.attach, "spine", a_pick.side)
                        out = [merged if q is a_pick else q for q in out if q is not b_pick]
                        joined = True
                        break
        return out

    def _buildable(self, picks: list[_Pick]) -> list[_Pick]:
        """The picks one rig can hold together, the most telling first.

        - A limb (not a spine) whose every bone turns at a joint other bones leave too would
          drag them: a one-bone tail off the hips, a breast bone off a chest both arms
          leave. It is left out (a joint whose other children are twigs is the run's own).
        - Every chain must keep a bone no other chain turns (the rig refuses one whose bones
          are all shared): picks are taken arms and legs first, then necks, tails, spines,
          the rest, more vertices first, and one that would leave itself or a taken chain
          without a bone of its own is left out.
        """
        through = self.a.through  # a joint a run goes on through turns that run's bones only
        keep = [p for p in picks if p.kind == "spine" or any(through[j] >= 0 for j in p.run[:-1])]
        rank = {"arm": 0, "leg": 0, "neck": 1, "tail": 2, "spine": 3}
        keep.sort(key=lambda p: (rank.get(p.kind or "chain", 4), -p.cand.vertices))
        taken: list[tuple[_Pick, set[int]]] = []
        for p in keep:
            own = set(self._bones(p))
            everyone = [*taken, (p, own)]
            if all(b - set().union(*(c for q, c in everyone if q is not t)) for t, b in everyone):
                taken.append((p, own))
        chosen = {id(p) for p, _ in taken}
        return [p for p in picks if id(p) in chosen]  # in their first order

    def _bones(self, p: _Pick) -> list[int]:
        """The joints whose rotation the chain of ``p`` sets: its run's up to the chain's tip."""
        return p.run[:-1]

    def _below(self, joint: int, top: int) -> bool:
        """Whether ``joint`` is ``top`` or one of the joints below it."""
        a = self.a
        return bool(a.preorder[top] <= a.preorder[joint] < a.preorder[top] + a.subtree[top])

    def _is_leg(self, p: _Pick) -> bool:
        eff, root = p.pts[-1], p.pts[0]
        near_ground = eff[1] - self.ymin <= 0.15 * self.height
        return bool(near_ground and root[1] - eff[1] >= 0.4 * p.cand.length)

    def _kind_before_frame(self, p: _Pick) -> str | None:
        named = _kind_from_names(p.cand.joints)
        if p.kind == "spine":  # it ends where the skeleton branches
            if named in ("arm", "leg", "neck", "tail"):
                # an arm ending at a hand its fingers branch from, a leg at a foot with toes, a
                # neck at a head with ears, eyes and a jaw
                return "leg" if named == "arm" and self._is_leg(p) else named
            return (
                "spine" if named in (None, "spine") and p.pts[-1][1] - p.pts[0][1] > -0.3 * p.cand.length else "chain"
            )
        if named == "arm" and self._is_leg(p):
            return "leg"  # a quadruped's front leg, named like an arm
        if named == "spine":
            # a run named like a spine that ends in a leaf is not the body's spine: Rigify names
            # its neck and head spine.004-006; where it points says what it is
            return "leg" if self._is_leg(p) else None
        if named is not None:
            return named
        return "leg" if self._is_leg(p) else None

    def _frame(self) -> BodyFrame:
        up = self.up

        def flat(v: np.ndarray) -> np.ndarray:
            return v - (v @ up) * up

        fwd, source = np.zeros(3), "default"
        legs = [p for p in self.picks if p.kind == "leg"]
        if legs:
            # the toes point forward: the last bone of each leg, left and right cancelling sideways
            fwd, source = sum((flat(p.pts[-1] - p.pts[-2]) for p in legs), np.zeros(3)), "feet"
        if np.linalg.norm(fwd) < 1e-9 * self.a.scale:
            tails = [p for p in self.picks if p.kind == "tail"]
            necks = [p for p in self.picks if p.kind == "neck"]
            if tails:
                fwd, source = -sum((flat(p.pts[-1] - p.pts[0]) for p in tails), np.zeros(3)), "tail"
            elif necks:
                fwd, source = sum((flat(p.pts[-1] - p.pts[0]) for p in necks), np.zeros(3)), "neck"
        if np.linalg.norm(fwd) < 1e-9 * self.a.scale:
            fwd, source = np.array([0.0, 0.0, 1.0]), "default"
        fwd = _unit(fwd)
        # characters are modelled facing an axis, and the feet only estimate it: snap within 10°
        axes = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 0, 1.0], [0, 0, -1.0]])
        nearest = axes[int(np.argmax(axes @ fwd))]
        if nearest @ fwd > math.cos(math.radians(10)):
            fwd = nearest
        left = np.cross(up, fwd)
        return BodyFrame(tuple(up.tolist()), tuple(fwd.tolist()), tuple(left.tolist()), source)

    def _kind_by_direction(self, p: _Pick, fwd: np.ndarray, left: np.ndarray) -> str:
        d = _unit(p.pts[-1] - p.pts[0])
        h = (p.pts[0][1] - self.ymin) / self.height
        # a four-legged body is low and long: its tail leaves the hips at 80 % of its height
        # (a wolf's); a biped's hips are at half of it
        four_legged = sum(q.kind == "leg" for q in self.picks) >= 4
        if d @ fwd < -0.5 and (h < 0.75 or four_legged):
            return "tail"
        if h > 0.5 and abs(d @ left) < 0.5 and (d @ self.up > 0.5 or d @ fwd > 0.5):
            return "neck"
        sideways = abs(d @ left) > 0.4 or abs((p.pts[0] - p.attach) @ left) > 0.2 * p.cand.length
        if h > 0.5 and sideways:
            return "arm"
        return "chain"

    def _name(self, fwd: np.ndarray, left: np.ndarray) -> list[Limb]:
        names = self.a.sk.names
        groups: dict[tuple[str, str], list[_Pick]] = {}
        for p in self.picks:
            if p.kind is None:  # __init__ classifies every pick before naming them
                raise RigError(f"joint chain {p.cand.root} → {p.cand.tip} was left unclassified")
            groups.setdefault((p.kind, p.side), []).append(p)
        out: list[tuple[str, str, _Pick]] = []  # (name, kind, pick)
        for (kind, side), picks in groups.items():
            picks.sort(key=lambda p: -float(p.pts[0] @ fwd))  # front to back
            base = f"{side}_{kind}" if side else kind
            if kind in ("arm", "leg") and len(picks) == 2:
                out += [(f"front_{base}", kind, picks[0]), (f"hind_{base}", kind, picks[1])]
            else:
                out += [(base if i == 0 else f"{base}_{i + 1}", kind, p) for i, p in enumerate(picks)]
        seen: set[str] = set()
        limbs = []
        order = {k: i for i, k in enumerate(KINDS)}
        for name, kind, p in sorted(out, key=lambda t: (order[t[1]], t[2].side, t[0])):
            unique, i = name, 2
            while unique in seen:
                unique, i = f"{name}_{i}", i + 1
            seen.add(unique)
            pole: tuple[float, float, float] | None = None
            hinge: tuple[str, ...] = ()
            end_at = len(p.run) - 1  # the chain's last joint in the run
            start = 0  # and its first
            if kind in ("arm", "leg") and len(p.pts) >= 4 and _is_collarbone(names[p.run[0]]):
                # IK from the shoulder joint: a clavicle or scapula in the chain takes FABRIK's
                # pole turn with it, and a wolf's or horse's front leg, its scapula steep,
                # missed its step by 13 % of the leg; the collarbone follows the body
                start = 1
            if kind in ("arm", "leg") and len(p.pts) - start >= 3:
                # knees forward, elbows backward, unless the rest pose bends them another way
                usual = fwd if kind == "leg" else -fwd
                q, mid = limb_pole(p.pts[start:], p.cand.length, usual)
                if kind == "leg":
                    # IK to the ankle, the foot held flat: a foot's short bones would fold under
                    # FABRIK. The bend is the hip → ankle line's, not the toe's (a Rigify leg's
                    # knee, 4 % forward of the first, is behind the second)
                    end_at = min(start + mid + 1, end_at)
                    if end_at - start >= 2:
                        q, mid = limb_pole(p.pts[start : end_at + 1], p.cand.length, usual)
                if end_at - start >= 2:  # a hinge and a pole need a joint between two bones
                    pole = (float(q[0]), float(q[1]), float(q[2]))
                    hinge = (names[p.run[start + mid]],)
            tip, orientation, end = names[p.run[end_at]], "follow", None
            if kind == "leg" and hinge:
                orientation = "hold"
            elif kind == "arm" and hinge:
                end = False  # the target is the wrist; the hand turns with the forearm
            elif kind == "neck":
                end = False  # the head turns with the neck: no second bend at the skull
            limbs.append(Limb(unique, kind, p.side, names[p.run[start]], tip, pole, hinge, orientation, end))
        return limbs


def limb_pole(points: np.ndarray, length: float, usual: np.ndarray) -> tuple[np.ndarray, int]:
    """A limb's pole: one limb length from its middle joint toward the way that joint points.

    That is where the rest pose bends it off the line of its two neighbours, when it visibly
    does (by :data:`BENT` of the length: a modeller poses a quadruped's elbow behind the leg,
    a salamander's knees splayed back), else the ``usual`` way (knees forward, elbows backward) on the side of a
    slight bend's plane. A joint bent against its pole would have to straighten and fold
    through the other side, which FABRIK does not do.

    Parameters
    ----------
    points : (m, 3) ndarray
        The limb's rest points, root to tip (m ≥ 3).
    length : float
        The limb's length.
    usual : (3,) ndarray
        The unit direction a straight limb of its kind bends toward.

    Returns
    -------
    tuple of ((3,) ndarray, int)
        The pole, and the index of the middle point (the joint that bends most, a hinge).

    Examples
    --------
    >>> pts = np.array([[0.0, 1.0, 0.0], [0.0, 0.5, -0.2], [0.0, 0.0, 0.0]])  # a knee bent back
    >>> pole, mid = limb_pole(pts, 1.08, np.array([0.0, 0.0, 1.0]))
    >>> mid, bool(pole[2] < -1.0)
    (1, True)
    """
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    inner = np.arange(1, len(points) - 1)  # interior points are joints of the run
    mid = int(inner[np.argmin(np.abs(along[inner] - 0.5 * along[-1]))])
    toward = np.asarray(usual, dtype=np.float64)
    # the bend at the middle joint, off the line of its two neighbours: a quadruped's front
    # leg (scapula, upper arm, forearm) or an arm from the clavicle bends at the elbow, while
    # off the root → tip line the elbow sits where the scapula's slant puts it (a wolf's: out)
    before, after = points[mid - 1], points[mid + 1]
    axis = _unit(after - before, toward)
    bend = (points[mid] - before) - ((points[mid] - before) @ axis) * axis
    if np.linalg.norm(bend) > BENT * length:
        toward = _unit(bend, toward)
    elif np.linalg.norm(bend) > 1e-3 * length:  # nearly straight: its plane, the usual side
        toward = _unit(bend, toward) * (1.0 if bend @ toward >= 0 else -1.0)
    return points[mid] + length * toward, mid


def limb_chain(character: Character, limb: Limb) -> ChainCandidate:
    """The chain a rig builds for a limb of :func:`find_limbs` (bones, length, keys, vertices).

    Examples
    --------
    >>> import rigkit
    >>> c = rigkit.default_character(detail=0.25)
    >>> tail = next(limb for limb in find_limbs(c) if limb.kind == "tail")
    >>> limb_chain(c, tail).max_keys
    23
    """
    return _Analysis(character, candidates=False).limb_candidate(limb)


def body_frame(character: Character) -> BodyFrame:
    """The character's up, forward and left directions, as :func:`find_limbs` reads them.

    Examples
    --------
    >>> import rigkit
    >>> f = body_frame(rigkit.default_character(detail=0.25))   # the salamander faces +Z
    >>> [round(x, 3) for x in f.forward], f.source
    ([0.0, 0.0, 1.0], 'feet')
    """
    return _Limbs(_Analysis(character)).frame


def find_limbs(character: Character) -> list[Limb]:
    """The arms, legs, neck, tail and spine of a character, named and sided, from its skeleton.

    Names decide when they say what a chain is (case-insensitive words such as arm, hand,
    leg, foot, neck, head, tail, spine); otherwise the shape does: legs hang from the body
    to near its lowest vertices, arms leave the upper body sideways, the neck goes up or
    forward from the top, a tail goes backwards. An arm that reaches the ground is a
    (quadruped's front) leg. Only chains that work as written are used.

    Parameters
    ----------
    character : a skinned character

    Returns
    -------
    list of :class:`Limb`, by kind (:data:`KINDS` order), with unique names such as
    ``left_arm``, ``front_right_leg``, ``neck``, ``tail``.

    Examples
    --------
    >>> import rigkit
    >>> [limb.name for limb in find_limbs(rigkit.default_character(detail=0.25))]
    ['spine', 'neck', 'front_left_leg', 'hind_left_leg', 'front_right_leg', 'hind_right_leg', 'tail']
    """
    return list(_Limbs(_Analysis(character)).limbs)


# --- starter tracks and the rig file -------------------------------------------------------


def _track(lm: _Limbs, limb: Limb) -> tuple[list[float], np.ndarray, list[str]]:
    a = lm.a
    run = a.sk.chain(limb.root, limb.tip)
    pts = a.points(run) if _uses_end_site(limb) else a.rest[run]
    root, eff = pts[0], pts[-1]
    L = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    fwd, left, up = (np.array(v) for v in (lm.frame.forward, lm.frame.left, lm.frame.up))
    d0 = _unit(eff - root, up)
    # each key turns the root → effector line by a limb's working angle (the joints then bend
    # it further), and draws the effector in to _REACH of the rest distance: the limb moves well
    # away from rest yet stays in poses its skin weights were painted for
    reach = _REACH[limb.kind] if len(pts) > 2 else 1.0  # one bone only swings: keep its length
    r = reach * float(np.linalg.norm(eff - root)) if L > 0 else 0.0
    swing = np.radians(_SWING[limb.kind])

    def at(direction: np.ndarray) -> np.ndarray:
        side = direction - (direction @ d0) * d0
        side = _unit(side, _unit(np.cross(d0, up), fwd))
        return root + r * (np.cos(swing) * d0 + np.sin(swing) * side)

    if limb.kind == "arm":
        times, targets = [0.0, 1.5, 3.0], [eff, at(fwd + 0.5 * up), eff]
        what = ["rest", "reach forward and up", "back to rest"]
    elif limb.kind == "leg":
        times, targets = [0.0, 1.2, 2.4], [eff, at(d0 + 0.7 * fwd), eff]
        what = ["rest", "step forward, foot lifted", "back to rest"]
    elif limb.kind in ("neck", "tail"):
        s = 0.6 if limb.kind == "neck" else 0.8
        times, targets = [0.0, 1.0, 2.0, 3.0], [eff, at(d0 + s * left), at(d0 - s * left), eff]
        verb = "look" if limb.kind == "neck" else "sweep"
        what = ["rest", f"{verb} to the character's left", f"{verb} to its right", "back to rest"]
    else:
        if limb.kind == "spine":
            bend = fwd if abs(d0 @ fwd) < 0.7 else up
            what = ["rest", "lean forward" if bend is fwd else "arch up", "back to rest"]
        else:
            axes = [fwd, left, up]
            bend = axes[int(np.argmin([abs(d0 @ x) for x in axes]))]
            what = ["rest", "bend aside", "back to rest"]
        times, targets = [0.0, 1.5, 3.0], [eff, at(d0 + 0.5 * bend), eff]
    return times, np.array(targets) - eff, what


def _carrier(sk: Skeleton, limb: Limb, limbs: Sequence[Limb]) -> str | None:
    """The starter chain that moves ``limb``'s root (its root hangs below that chain's joints), if any.

    Such a limb's test track is ``space = "carried"``: a neck's look turns with the arching
    spine it hangs from, where world-space targets would be left behind, out of its reach.
    """
    above = set()
    j = int(sk.parents[sk.index(limb.root)])
    while j >= 0:
        above.add(j)
        j = int(sk.parents[j])
    for other in limbs:
        if other is not limb and above & set(sk.chain(other.root, other.tip)):
            return other.name
    return None


def _uses_end_site(limb: Limb) -> bool:
    """Whether the rig adds an end site past the limb's tip (when the tip is a leaf with vertices beyond it).

    It does not when the file says ``end_site = false`` or the tip's rotation is held.
    """
    return limb.end_site is not False and limb.orientation == "follow"


def starter_track(character: Character, limb: Limb) -> tuple[list[float], np.ndarray]:
    """A short reach for one limb: key times (s) and target offsets from its rest effector.

    Arms reach forward and up, legs step forward, a neck looks to each side, a tail sweeps,
    a spine leans; each key away from rest lands at most 85 % of the chain's length from its
    root (so the chain must bend), and the track starts and ends at rest.

    Parameters
    ----------
    character : the character ``limb`` was found on
    limb : one of :func:`find_limbs` ``(character)``

    Returns
    -------
    times : list of float, seconds
    offsets : (K, 3) float64, ``space = "offset"`` targets

    Examples
    --------
    >>> import rigkit
    >>> c = rigkit.default_character(detail=0.25)
    >>> tail = next(limb for limb in find_limbs(c) if limb.kind == "tail")
    >>> times, offsets = starter_track(c, tail)
    >>> times, bool(abs(offsets[0]).max() == abs(offsets[-1]).max() == 0)
    ([0.0, 1.0, 2.0, 3.0], True)
    """
    times, offsets, _ = _track(_Limbs(_Analysis(character)), limb)
    return times, offsets


def _comment(line: str, note: str, width: int = 34) -> str:
    return f"{line:<{width - 1}} # {note}" if note else line


def starter_rig_toml(character: Character, character_path: str | None, *, leave_out: Collection[str] = ()) -> str:
    """A format-2 rig file with one chain per limb of :func:`find_limbs`, each with a starter track.

    Parameters
    ----------
    character : a skinned character
    character_path : the ``character`` entry (the model's path relative to the rig file's
        folder), or None to leave it out
    leave_out : names of limbs not to write (``rigkit init`` leaves out a chain the rig
        cannot build, e.g. one whose tip owns no vertex)

    Returns
    -------
    str, TOML with comments on what each entry means. Raises :class:`~rigkit.errors.RigError`
    when no chain of the skeleton works as written.

    Examples
    --------
    >>> import tomllib, rigkit
    >>> doc = tomllib.loads(starter_rig_toml(rigkit.default_character(detail=0.25), "salamander.glb"))
    >>> doc["rigkit_rig"], doc["character"], len(doc["chain"])
    (2, 'salamander.glb', 7)
    """
    a = _Analysis(character)
    lm = _Limbs(a)
    lm.limbs = [limb for limb in lm.limbs if limb.name not in leave_out]
    if not lm.limbs:
        why = "; ".join(f"{c.root} → {c.tip}: {c.problem}" for c in a.candidates) or "it has no joint chain"
        raise RigError(f"no joint chain of {character.name!r} works as written ({why})")
    digits = max(0, 4 - math.floor(math.log10(a.scale)))  # ~5 significant digits of the character's size

    def num(x: float) -> float:
        return round(float(x), digits) + 0.0  # + 0.0: no "-0.0"

    def vec(v: Iterable[float]) -> str:
        return toml_value([num(x) for x in v])

    f = lm.frame
    lines = [
        f"# Starter rig for {character.name!r}, written by `rigkit init`: one chain per limb found,",
        "# each with a short test track. Edit freely; `rigkit info` lists every chain the skeleton allows.",
        f"# Directions read from the character: up {vec(f.up)}, forward {vec(f.forward)} (from its {f.source}),",
        f"# left {vec(f.left)}.",
        "",
        _comment("rigkit_rig = 2", "rig file format version"),
    ]
    if character_path is not None:
        lines.append(_comment(f"character = {toml_value(str(character_path))}", "relative to this file's folder"))
    lines += [
        "",
        "[ik]",
        _comment("tolerance = 0.001", "a target counts as reached within this fraction of the chain's length"),
        _comment("max_iterations = 100", "FABRIK iterations per solve, at most"),
    ]
    for limb in lm.limbs:
        c = a.limb_candidate(limb)
        if c.max_keys is None:  # a limb is a working chain: it has at least one bone
            raise RigError(f"limb {limb.name!r} ({c.root} → {c.tip}) has a single joint")
        keys = min(5, c.max_keys)
        eff = f"the end site beyond {c.tip}" if c.end_site is not None else c.tip
        times, offsets, what = _track(lm, limb)
        # one bone's tip only moves on a sphere about its root, which a cubic through the keys
        # would cut across: the keys are on that sphere, and a swing stays on it between them
        swing = c.bones == 1 and c.end_site is None
        interpolation = "swing" if swing else "cubic"
        carrier = _carrier(a.sk, limb, lm.limbs)
        lines += [
            "",
            (
                f"# {limb.name}: {' '.join(x for x in (limb.side, limb.kind) if x)}, {c.root} → {c.tip}, "
                f"{len(c.joints)} joints, {c.bones} bones, length {c.length:.4g}, moves {c.vertices:,} vertices"
            ),
            "[[chain]]",
            _comment(f"name = {toml_value(limb.name)}", "used by rig.pose({name: target}) and in output"),
            _comment(f"root = {toml_value(limb.root)}", "the chain's first joint (it stays in place)"),
            _comment(f"tip = {toml_value(limb.tip)}", f"its last joint; the effector is {eff}"),
            _comment(f"keys = {keys}", f"key motors (this chain allows at most {c.max_keys})"),
            _comment(f"degree = {min(3, keys - 1)}", "B-spline degree of the key-motor fit"),
            _comment('# deformer = "spline"', 'or "harmonic"'),
            _comment("# cone = 80.0", "swing limit per joint, degrees"),
            _comment("# stretch = { max = 1.5 }", "bones stretch toward a target beyond reach"),
            _comment("# twist = { start = 0.0, end = 90.0 }", "turn about its length, degrees at root, tip"),
        ]
        if limb.pole is not None:
            joint = "knee" if limb.kind == "leg" else "elbow"
            ends = a.rest[[a.sk.index(limb.root), a.sk.index(limb.tip)]]
            ahead = (np.asarray(limb.pole) - ends.mean(axis=0)) @ np.asarray(lm.frame.forward) >= 0
            way = "forward" if ahead else "backward"
            lines.append(_comment(f"pole = {vec(limb.pole)}", f"world point the {joint} bends toward ({way})"))
        if limb.hinge:
            lines.append(_comment(f"hinge = {toml_value(list(limb.hinge))}", "joints that bend about one axis"))
        if limb.orientation == "hold":
            lines.append(_comment('orientation = "hold"', "the foot keeps its world rest rotation"))
        else:
            lines.append(_comment('# orientation = "follow"', 'or "hold" (rest rotation), "track" (track rotations)'))
        if limb.end_site is False:
            turns = "the head turns with the neck" if limb.kind == "neck" else "the hand turns with the forearm"
            lines.append(_comment("end_site = false", f"the target is {limb.tip} itself; {turns}"))
        lines += [
            "[chain.track]",
            (
                _comment('space = "carried"', f"offsets from the rest effector, carried with the {carrier}")
                if carrier is not None
                else _comment('space = "offset"', "targets are offsets from the chain's rest effector")
            ),
            _comment(
                f"interpolation = {toml_value(interpolation)}",
                '"linear" | "step" | "cubic" | "swing"' + (": arcs about the root, as one bone moves" if swing else ""),
            ),
            _comment(f"times = {toml_value([float(t) for t in times])}", "seconds"),
            "targets = [",
        ]
        for t, off, note in zip(times, offsets, what, strict=True):
            lines.append(_comment(f"  {vec(off)},", f"{t:g} s: {note}"))
        lines.append("]")
    lines += [
        "",
        "[bake]",
        _comment("fps = 30", "frames per second of the baked animation"),
        _comment("# duration = 3.0", "default: the longest track"),
        _comment('encoding = "auto"', '"auto" (= "skin": own skeleton) | "skin+morph" (exact) | "morph" | "pca"'),
    ]
    return "\n".join(lines) + "\n"
