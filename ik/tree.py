"""Several end effectors: a tree of FABRIK chains meeting at sub-bases.

Aristidou & Lasenby (2011), §5: each chain that ends in an end effector is solved
backward from its target to its sub-base (the joint where it meets its parent chain);
the sub-base goes to the *centroid* of the positions its child chains propose, and the
parent chain is then solved backward from there toward the root. The forward stage runs
from the root outward, each child chain starting at its parent's end joint. Chains keep
their own joint limits; a child chain's joint 0 is limited relative to the parent's last
bone.

Two extensions serve a character's skeleton, where one joint carries several limbs:

- a chain that has children may have a target of its own (a spine's chest): its end then
  goes to that target in the backward stage (the children's proposals are not averaged in),
  and the children reach from there;
- ``rigid=True`` makes the first bones of the chains that leave one sub-base (or that all
  start at the root) turn as one body, the way the bones of one skeleton joint do. Below a
  parent chain that rotation is the parent's last bone's (the sub-base joint follows the bone
  ending on it, like a chain tip with ``orientation = "follow"``); at the root it is the
  least-squares fit of the bones' proposed directions
  (:meth:`scipy.spatial.transform.Rotation.align_vectors`). Each chain's twist about its first
  bone is set so that its bone rotation is that one rotation.

Example — a spine with two arms::

    tree = ik.Tree([spine, left_arm, right_arm], parents=[None, 0, 0])
    result = tree.solve({1: left_target, 2: right_target})
    result.results[1].joint_motors()
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ik.chain import Chain, IKResult
from ik.checks import as_points, count, positive
from ik.constraints import Hinge
from ik.fabrik import turn_to_pole
from ik.frames import minimal_rotation, perpendicular_axis
from rigkit import lazy
from rigkit.errors import IKError

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    Rotation = lazy.attribute("scipy.spatial.transform", "Rotation")

_I3 = np.eye(3)
_I3.setflags(write=False)


@dataclass(frozen=True)
class TreeResult:
    """Solved poses of a :class:`Tree`.

    Attributes
    ----------
    results : tuple of IKResult
        One per chain (its ``error`` is to its own target, 0 for chains without one).
    errors : dict
        {chain index: distance to its target}.
    error : float
        The largest of ``errors``.
    iterations : int
        Tree iterations run.
    reached : bool
        Every target within tolerance.

    Examples
    --------
    >>> spine = Chain([[0.0, 0, 0], [0, 1, 0]])
    >>> arms = [Chain([[0.0, 1, 0], [s, 1, 0], [2 * s, 1, 0]]) for s in (1.0, -1.0)]
    >>> r = Tree([spine, *arms], parents=[None, 0, 0]).solve({1: [1.5, 1.5, 0.0]})
    >>> sorted(r.errors), len(r.results)
    ([1], 3)
    """

    results: tuple[IKResult, ...]
    errors: dict
    error: float
    iterations: int
    reached: bool


class Tree:
    """Several end effectors: chains joined at sub-bases (Aristidou & Lasenby 2011, §5).

    Parameters
    ----------
    chains : sequence of Chain
        The chains; their rest positions must agree at the sub-bases.
    parents : sequence of int or None
        ``parents[k]`` is the index of the chain whose end joint is chain k's root;
        ``None`` for a root chain. Several root chains must start at one point.
    rigid : bool, optional
        Turn the first bones of the chains leaving one sub-base (or the root) as one rigid
        body. Those chains' joint 0 must be free and their joint 1 must not be a hinge (it
        would re-twist joint 0); an :class:`~rigkit.errors.IKError` says which is not.

    Examples
    --------
    >>> spine = Chain([[0.0, 0, 0], [0, 1, 0]])
    >>> left = Chain([[0.0, 1, 0], [1, 1, 0], [2, 1, 0]])
    >>> right = Chain([[0.0, 1, 0], [-1, 1, 0], [-2, 1, 0]])
    >>> tree = Tree([spine, left, right], parents=[None, 0, 0])
    >>> r = tree.solve({1: [1.5, 1.5, 0.0], 2: [-1.5, 1.5, 0.0]})
    >>> bool(r.reached)
    True
    >>> rigid = Tree([spine, left, right], parents=[None, 0, 0], rigid=True)
    >>> r = rigid.solve({1: [1.5, 1.5, 0.0], 2: [-1.5, 1.5, 0.0]})
    >>> np.allclose(r.results[1].rotations()[0], r.results[2].rotations()[0])   # one shoulder girdle
    True
    """

    def __init__(self, chains: Sequence[Chain], parents: Sequence[int | None], *, rigid: bool = False) -> None:
        chains = list(chains)
        parents = list(parents)
        if not chains or any(not isinstance(c, Chain) for c in chains):
            raise IKError("chains: expected a non-empty sequence of ik.Chain")
        if len(parents) != len(chains):
            raise IKError(f"parents: expected {len(chains)} entries, got {len(parents)}")
        roots = [k for k, p in enumerate(parents) if p is None]
        if not roots:
            raise IKError("parents: at least one chain must have parent None (a root chain)")
        for k in roots[1:]:
            gap = np.linalg.norm(chains[k].positions[0] - chains[roots[0]].positions[0])
            if gap > 1e-9 * max(chains[k].length, chains[roots[0]].length):
                raise IKError(
                    f"parents: chains[{roots[0]}] and chains[{k}] are both roots but start "
                    f"{gap:.3g} apart; root chains must start at one point"
                )
        for k, p in enumerate(parents):
            if p is None:
                continue
            if not isinstance(p, (int, np.integer)) or not 0 <= p < len(chains) or p == k:
                raise IKError(f"parents[{k}]: invalid parent index {p!r}")
            gap = np.linalg.norm(chains[k].positions[0] - chains[p].positions[-1])
            if gap > 1e-9 * max(chains[k].length, chains[p].length):
                raise IKError(
                    f"chains[{k}]: its root is {gap:.3g} away from the end joint of "
                    f"its parent chains[{p}] (the sub-base)"
                )
        order, seen = [], set()
        frontier = roots
        while frontier:
            order += frontier
            seen.update(frontier)
            frontier = [k for k, p in enumerate(parents) if p in frontier and k not in seen]
        if len(order) != len(chains):
            raise IKError("parents: the chains do not form a tree (a cycle or an unreachable chain)")
        self._chains = tuple(chains)
        self._parents = tuple(None if p is None else int(p) for p in parents)
        self._order = tuple(order)  # parents before children
        self._children = tuple(tuple(k for k, p in enumerate(parents) if p == j) for j in range(len(chains)))
        #: groups of chains whose first bones turn as one body (rigid sub-bases), by first member
        fans: dict[int, tuple[int, ...]] = {}
        if rigid:
            groups = [tuple(roots), *self._children]
            for group in groups:
                if len(group) < 2:
                    continue
                for k in group:
                    c = chains[k].constraints
                    if c[0] is not None or (len(c) > 1 and isinstance(c[1], Hinge)):
                        raise IKError(
                            f"chains[{k}]: starts a rigid fan, so its joint 0 must be free and its "
                            "joint 1 no hinge (the fan sets joint 0's rotation)"
                        )
                fans[group[0]] = group
        self._fans = fans
        #: each fan's unit rest directions of its chains' first bones (the fan turns them every pass)
        self._fan_rest = {}
        for first, group in fans.items():
            rest = np.array([chains[k].positions[1] - chains[k].positions[0] for k in group])
            rest /= np.linalg.norm(rest, axis=1, keepdims=True)
            self._fan_rest[first] = rest
        self._rigid = bool(rigid)

    @property
    def chains(self) -> tuple[Chain, ...]:
        """The chains, in the order given.

        Returns
        -------
        tuple of Chain
            The chains.

        Examples
        --------
        >>> c = Chain([[0.0, 0, 0], [0, 1, 0]])
        >>> len(Tree([c], parents=[None]).chains)
        1
        """
        return self._chains

    @property
    def parents(self) -> tuple[int | None, ...]:
        """Each chain's parent chain index (None for the root chain).

        Returns
        -------
        tuple of int or None
            As given.

        Examples
        --------
        >>> c = Chain([[0.0, 0, 0], [0, 1, 0]])
        >>> Tree([c], parents=[None]).parents
        (None,)
        """
        return self._parents

    def solve(
        self,
        targets: Mapping[int, ArrayLike | None] | Sequence[ArrayLike | None],
        *,
        tolerance: float | None = None,
        max_iterations: int = 100,
        initial: Sequence[IKResult] | None = None,
        root: ArrayLike | None = None,
        poles: Mapping[int, ArrayLike] | None = None,
        pole_angles: Mapping[int, float] | None = None,
    ) -> TreeResult:
        """Reach every target.

        Parameters
        ----------
        targets : mapping or sequence
            Chain index → its end joint's target (3,); a sequence with ``None`` for chains
            without one works too. A chain with children (its end is a sub-base) may have a
            target too: its end then goes to it, and its children reach from there.
        tolerance : float, optional
            Distance counted as reached; default 1e-6 × the summed chain lengths.
        max_iterations : int, optional
            Tree iterations at most.
        initial : sequence of IKResult, optional
            A previous result's ``results`` (warm start).
        root : (3,) array_like, optional
            Where the root chain is pinned.
        poles : mapping, optional
            Chain index → a point (3,) its bend points toward: before each iteration the
            chain's inner joints turn about the line from its root (past a rigid fan's first
            bone: from its joint 1) to its end toward the pole, as :meth:`Chain.solve` does,
            and the answer is turned so once more when the limits and the reach allow (also
            after a warm start that already reaches): the swivel is the pole's, whatever the
            start.
        pole_angles : mapping, optional
            Chain index → its bend's angle from its pole (radians; ``pole_angle`` of
            :meth:`Chain.solve`); 0 for a chain not given.

        Returns
        -------
        TreeResult
            One pose per chain.

        Examples
        --------
        >>> spine = Chain([[0.0, 0, 0], [0, 1, 0]])
        >>> arm = Chain([[0.0, 1, 0], [1, 1, 0], [2, 1, 0]])
        >>> r = Tree([spine, arm], parents=[None, 0]).solve({1: [1.0, 2.0, 0.0]})
        >>> bool(r.reached), np.allclose(r.results[1].positions[0], r.results[0].positions[-1])
        (True, True)
        >>> long_arm = Chain([[0.0, 1, 0], [1, 1, 0], [2, 1, 0], [3, 1, 0]])
        >>> bent = Tree([spine, long_arm], parents=[None, 0]).solve({1: [2.0, 1.0, 0.0]}, poles={1: [1.0, 1.0, 5.0]})
        >>> bool(bent.results[1].positions[1:3, 2].min() > 0.0)   # the bend points to +z, the pole's side
        True
        """
        chains = self._chains
        bends: dict[int, np.ndarray] = {}
        for k, pole in (poles or {}).items():
            if not isinstance(k, (int, np.integer)) or not 0 <= k < len(chains):
                raise IKError(f"poles: chain index {k!r} out of range")
            bends[int(k)] = as_points(pole, f"poles[{k}]", (3,))
        angles: dict[int, float] = {}
        for k, angle in (pole_angles or {}).items():
            if k not in bends:
                raise IKError(f"pole_angles[{k!r}]: chain {k!r} has no pole")
            if not (isinstance(angle, (int, float)) and math.isfinite(angle)):
                raise IKError(f"pole_angles[{k}]: expected a finite number of radians, got {angle!r}")
            angles[int(k)] = float(angle)
        if len(chains) == 1 and initial is None and not bends:
            # one branch is a chain: its own solver, which also unsticks a straight chain and
            # closes the last step (the tree's stages are FABRIK's passes without those)
            only = targets.get(0) if isinstance(targets, Mapping) else (targets[0] if len(targets) else None)
            if only is not None:
                start = None if root is None else as_points(root, "root", (3,))
                r = chains[0].solve(only, tolerance=tolerance, max_iterations=max_iterations, root=start)
                scale = chains[0].length
                tol = scale * 1e-6 if tolerance is None else positive(tolerance, "tolerance")
                return TreeResult((r,), {0: r.error}, r.error, r.iterations, r.error <= tol)
        items = targets.items() if isinstance(targets, Mapping) else enumerate(targets)
        goal: dict[int, np.ndarray] = {}
        for k, t in items:
            if t is None:
                continue
            if not isinstance(k, (int, np.integer)) or not 0 <= k < len(chains):
                raise IKError(f"targets: chain index {k!r} out of range")
            goal[int(k)] = as_points(t, f"targets[{k}]", (3,))
        if not goal:
            raise IKError("targets: at least one end effector needs a target")
        scale = sum(c.length for c in chains)
        tol = scale * 1e-6 if tolerance is None else positive(tolerance, "tolerance")
        iters = count(max_iterations, "max_iterations")
        r0 = chains[self._order[0]].positions[0].copy() if root is None else as_points(root, "root", (3,))

        if initial is None:
            pts = [c.positions.copy() for c in chains]
            twists = [np.zeros(c.n_bones) for c in chains]
        else:
            if len(initial) != len(chains) or not all(isinstance(r, IKResult) for r in initial):
                raise IKError(f"initial: expected {len(chains)} IKResult (a TreeResult's results)")
            pts = [np.array(r.positions) for r in initial]
            twists = [np.array(r.twist) for r in initial]
        bases: list = [None] * len(chains)
        rots: list = [None] * len(chains)  # bone rotations of constrained chains, from the last forward stage
        self._forward_stage(pts, twists, bases, r0, rots)
        errors = self._errors(pts, goal)
        it = 0
        best, since_best = sum(errors.values()), 0
        while it < iters and max(errors.values()) > tol:
            for k, pole in bends.items():
                self._turn_to_pole(k, pts, pole, angles.get(k, 0.0))
            self._backward_stage(pts, goal, rots)
            self._forward_stage(pts, twists, bases, r0, rots)
            it += 1
            errors = self._errors(pts, goal)
            total = sum(errors.values())
            if total < best * (1.0 - 1e-9):
                best, since_best = total, 0
            else:
                since_best += 1
                if since_best >= 5:
                    break
        if bends:
            pts, twists, bases, rots, errors = self._settle_poles(
                pts, twists, bases, rots, errors, bends, angles, goal, r0, tol
            )
        for k in self._order:
            parent = self._parents[k]
            if parent is not None:
                bases[k] = self._base(k, pts, twists, bases)
            if k in self._fans:  # the fan chains' first twists, which the passes left unset
                start = r0 if parent is None else pts[parent][-1]
                self._turn_fan(self._fans[k], start, pts, twists, bases[k], final=True)
        results = []
        for k, c in enumerate(chains):
            p = np.array(pts[k])
            p.setflags(write=False)
            tw = np.array(twists[k])
            tw.setflags(write=False)
            e = errors.get(k, 0.0)
            results.append(IKResult(c, p, e, it, e <= tol, tw, bases[k]))
        err = max(errors.values())
        return TreeResult(tuple(results), errors, err, it, err <= tol)

    def _settle_poles(
        self,
        pts: list[np.ndarray],
        twists: list[np.ndarray],
        bases: list,
        rots: list,
        errors: dict[int, float],
        bends: dict[int, np.ndarray],
        angles: dict[int, float],
        goal: dict[int, np.ndarray],
        root: np.ndarray,
        tol: float,
    ) -> tuple[list[np.ndarray], list[np.ndarray], list, list, dict[int, float]]:
        """The pose with every poled chain turned onto its pole once more, when no end gets worse.

        The stages leave each chain's swivel about its root → end line where the start had
        it (a warm start that already reaches runs no stage at all), so without this a take
        that comes back would not come back to its first pose. The turn keeps each chain's
        ends; a forward stage then applies the limits (and moves the chains below, whose
        limits hang on their parent's last bone), and the trial is kept only if every end is
        still within the tolerance or no farther than before, as :meth:`Chain.solve` does.
        """
        trial = [p.copy() for p in pts]
        tw_trial = [t.copy() for t in twists]
        bases_trial, rots_trial = list(bases), list(rots)
        for k, pole in bends.items():
            self._turn_to_pole(k, trial, pole, angles.get(k, 0.0))
        self._forward_stage(trial, tw_trial, bases_trial, root, rots_trial)
        err_trial = self._errors(trial, goal)
        if all(err_trial[k] <= max(errors[k], tol) for k in goal):
            return trial, tw_trial, bases_trial, rots_trial, err_trial
        return pts, twists, bases, rots, errors

    @staticmethod
    def _errors(pts: list[np.ndarray], goal: dict[int, np.ndarray]) -> dict[int, float]:
        return {k: float(np.linalg.norm(pts[k][-1] - t)) for k, t in goal.items()}

    def _backward_stage(self, pts: list[np.ndarray], goal: dict[int, np.ndarray], rots: list) -> None:
        """Children before parents: each chain's end goes to its target or its children's centroid.

        The centroid is that of the sub-base positions the child chains proposed, and of the
        chain's own target when it has one.
        """
        proposals: dict[int, list] = {}
        for k in reversed(self._order):
            c = self._chains[k]
            if self._children[k]:
                props = proposals.get(k)
                if k in goal:
                    end = goal[k]  # its own target first: the chains below reach from there
                elif props:
                    end = np.mean(props, axis=0)
                else:
                    continue  # no effector below pulls on this chain
            elif k in goal:
                end = goal[k]
            else:
                continue
            pts[k] = c.backward_pass(pts[k], end, rots[k])
            parent = self._parents[k]
            if parent is not None:
                proposals.setdefault(parent, []).append(pts[k][0])

    def _forward_stage(
        self, pts: list[np.ndarray], twists: list[np.ndarray], bases: list, root: np.ndarray, rots: list
    ) -> None:
        """Parents before children: the root chain from the root, the others from their parent's end.

        Each chain's joint limits are relative to its parent's last bone.
        """
        last: dict[int, np.ndarray] = {}  # each parent's last bone rotation, once per stage
        for k in self._order:
            c = self._chains[k]
            parent = self._parents[k]
            start = root if parent is None else pts[parent][-1].copy()
            if parent is not None and (not c.free or self._rigid):
                if parent not in last:
                    last[parent] = self._base(k, pts, twists, bases)
                bases[k] = last[parent]
            if k in self._fans:
                self._turn_fan(self._fans[k], start, pts, twists, bases[k])
            pts[k], twists[k], rots[k] = c.forward_pass(pts[k], start, twists[k], bases[k])

    def _turn_to_pole(self, k: int, pts: list[np.ndarray], pole: np.ndarray, angle: float) -> None:
        """Chain ``k``'s inner joints turned about its root → end line toward ``pole``, ``angle`` off it (in place).

        A chain that leaves a rigid fan turns from its joint 1: its first bone is the fan's.
        """
        c = self._chains[k]
        first = 1 if self._in_fan(k) else 0
        p = np.ascontiguousarray(pts[k], dtype=np.float64)
        tail = p[first:]
        if len(tail) >= 3:
            turn_to_pole(tail, tail[0].copy(), pole, c.length, angle)
        pts[k] = p

    def _in_fan(self, k: int) -> bool:
        return any(k in group for group in self._fans.values())

    def _turn_fan(
        self,
        group: tuple[int, ...],
        sub: np.ndarray,
        pts: list[np.ndarray],
        twists: list[np.ndarray],
        base: Any,
        final: bool = False,
    ) -> None:
        """Turn the first bones of ``group`` (chains leaving ``sub``) as one body.

        The rotation D (rest → posed) is ``base`` below a parent chain; at the root it best maps
        each bone's rest direction onto its direction from ``sub`` to its current joint 1.
        Joint 1 goes where D puts it, and joint 0's twist makes the chain's bone rotation D
        (its forward pass then keeps joint 1 there); a free chain's twist is set only on the
        ``final`` call, as its passes do not read it.
        """
        b = _I3 if base is None else np.asarray(base)
        rest = self._fan_rest[group[0]]
        want = np.array([pts[k][1] - sub for k in group])
        norms = np.linalg.norm(want, axis=1, keepdims=True)
        if np.any(norms == 0.0):
            return  # a bone without a direction: leave the chains to their own passes
        if base is not None:
            # below a parent chain the joint turns with the bone ending on it, as a chain's tip
            # does: left free, the short first bones swing the joint far from the parent
            # (tens of degrees on a character's chest) where a small turn of the limbs would do
            turn = _I3
        else:
            want = want / norms
            carried = rest @ b.T
            axis = carried[0]
            if np.abs(np.cross(carried, axis)).max() > 1e-9:
                turn = Rotation.align_vectors(want, carried)[0].as_matrix()
            else:  # the bones lie on one line: no turn about it is preferred, take the smallest
                mean = (np.sign(carried @ axis)[:, None] * want).sum(axis=0)
                if np.linalg.norm(mean) == 0.0:
                    return
                turn = minimal_rotation(axis, mean / np.linalg.norm(mean), perpendicular_axis(axis))
        d = turn @ b
        for k, u in zip(group, rest, strict=True):
            c = self._chains[k]
            p = np.array(pts[k])
            p[0] = sub
            p[1] = sub + c.lengths[0] * (d @ u)
            pts[k] = p
            if not c.free or final:  # a free chain's passes never read its twist
                twists[k] = self._fan_twist(c, p, twists[k], b, d)

    @staticmethod
    def _fan_twist(c: Chain, p: np.ndarray, twist: np.ndarray, base: np.ndarray, d: np.ndarray) -> np.ndarray:
        """``twist`` with joint 0's set so that the chain's first bone rotation is ``d``.

        Bone 0's rotation is its twist about the bone times the minimal rotation carrying
        ``base``'s image of the rest bone onto the posed one, times ``base``
        (:meth:`Chain.rotations`); the twist is the angle of ``d`` against the untwisted part.
        """
        u0 = c.positions[1] - c.positions[0]
        u0 = base @ (u0 / np.linalg.norm(u0))
        v = p[1] - p[0]
        v = v / np.linalg.norm(v)
        rel = d @ (minimal_rotation(u0, v, perpendicular_axis(u0)) @ base).T  # a turn about v
        sin = 0.5 * np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]]) @ v
        tw = np.array(twist, dtype=np.float64)
        tw[0] = float(np.arctan2(sin, 0.5 * (np.trace(rel) - 1.0)))
        return tw

    def _base(self, k: int, pts: list[np.ndarray], twists: list[np.ndarray], bases: list) -> np.ndarray:
        """Rotation of chain k's parent's last bone: the frame chain k's joint 0 hangs from."""
        p = self._parents[k]
        assert p is not None, "the root chain hangs from the tree's base, not from a parent"
        return self._chains[p].rotations(pts[p], twists[p], base=bases[p])[-1]
