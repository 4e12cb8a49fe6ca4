"""Several end effectors: a tree of FABRIK chains meeting at sub-bases.

Aristidou & Lasenby (2011), §5: each chain that ends in an end effector is solved
backward from its target to its sub-base (the joint where it meets its parent chain);
the sub-base goes to the *centroid* of the positions its child chains propose, and the
parent chain is then solved backward from there toward the root. The forward stage runs
from the root outward, each child chain starting at its parent's end joint. Chains keep
their own joint limits; a child chain's joint 0 is limited relative to the parent's last
bone.

Example — a spine with two arms::

    tree = ik.Tree([spine, left_arm, right_arm], parents=[None, 0, 0])
    result = tree.solve({1: left_target, 2: right_target})
    result.results[1].joint_motors()
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ik.chain import Chain, IKResult
from ik.checks import as_points, count, positive
from rigkit.errors import IKError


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
        ``None`` for the one root chain.

    Examples
    --------
    >>> spine = Chain([[0.0, 0, 0], [0, 1, 0]])
    >>> left = Chain([[0.0, 1, 0], [1, 1, 0], [2, 1, 0]])
    >>> right = Chain([[0.0, 1, 0], [-1, 1, 0], [-2, 1, 0]])
    >>> tree = Tree([spine, left, right], parents=[None, 0, 0])
    >>> r = tree.solve({1: [1.5, 1.5, 0.0], 2: [-1.5, 1.5, 0.0]})
    >>> bool(r.reached)
    True
    """

    def __init__(self, chains: Sequence[Chain], parents: Sequence[int | None]) -> None:
        chains = list(chains)
        parents = list(parents)
        if not chains or any(not isinstance(c, Chain) for c in chains):
            raise IKError("chains: expected a non-empty sequence of ik.Chain")
        if len(parents) != len(chains):
            raise IKError(f"parents: expected {len(chains)} entries, got {len(parents)}")
        roots = [k for k, p in enumerate(parents) if p is None]
        if len(roots) != 1:
            raise IKError(f"parents: exactly one chain must have parent None, got {len(roots)}")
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
    ) -> TreeResult:
        """Reach every target.

        Parameters
        ----------
        targets : mapping or sequence
            Chain index → its end effector's target (3,); a sequence with ``None`` for chains
            without one works too. Chains with children end in a sub-base and take no target.
        tolerance : float, optional
            Distance counted as reached; default 1e-6 × the summed chain lengths.
        max_iterations : int, optional
            Tree iterations at most.
        initial : sequence of IKResult, optional
            A previous result's ``results`` (warm start).
        root : (3,) array_like, optional
            Where the root chain is pinned.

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
        """
        chains = self._chains
        items = targets.items() if isinstance(targets, Mapping) else enumerate(targets)
        goal: dict[int, np.ndarray] = {}
        for k, t in items:
            if t is None:
                continue
            if not isinstance(k, (int, np.integer)) or not 0 <= k < len(chains):
                raise IKError(f"targets: chain index {k!r} out of range")
            if self._children[k]:
                raise IKError(f"targets[{k}]: chain {k} ends in a sub-base; only end effectors take targets")
            goal[int(k)] = as_points(t, f"targets[{k}]", (3,))
        if not goal:
            raise IKError("targets: at least one end effector needs a target")
        scale = sum(c.length for c in chains)
        tol = scale * 1e-6 if tolerance is None else positive(tolerance, "tolerance")
        iters = count(max_iterations, "max_iterations")
        r0 = chains[self._order[0]].positions[0] if root is None else as_points(root, "root", (3,))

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
        for k in self._order:
            if self._parents[k] is not None:
                bases[k] = self._base(k, pts, twists, bases)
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

    @staticmethod
    def _errors(pts: list[np.ndarray], goal: dict[int, np.ndarray]) -> dict[int, float]:
        return {k: float(np.linalg.norm(pts[k][-1] - t)) for k, t in goal.items()}

    def _backward_stage(self, pts: list[np.ndarray], goal: dict[int, np.ndarray], rots: list) -> None:
        """Children before parents: each chain's end goes to its target or its children's centroid.

        The centroid is that of the sub-base positions the child chains proposed.
        """
        proposals: dict[int, list] = {}
        for k in reversed(self._order):
            c = self._chains[k]
            if self._children[k]:
                props = proposals.get(k)
                if not props:
                    continue  # no effector below pulls on this chain
                end = np.mean(props, axis=0)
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
        for k in self._order:
            c = self._chains[k]
            parent = self._parents[k]
            start = root if parent is None else pts[parent][-1].copy()
            if parent is not None and not c.free:
                bases[k] = self._base(k, pts, twists, bases)
            pts[k], twists[k], rots[k] = c.forward_pass(pts[k], start, twists[k], bases[k])

    def _base(self, k: int, pts: list[np.ndarray], twists: list[np.ndarray], bases: list) -> np.ndarray:
        """Rotation of chain k's parent's last bone: the frame chain k's joint 0 hangs from."""
        p = self._parents[k]
        assert p is not None, "the root chain hangs from the tree's base, not from a parent"
        return self._chains[p].rotations(pts[p], twists[p], base=bases[p])[-1]
