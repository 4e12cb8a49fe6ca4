"""Chains that share joints, solved together as one FABRIK tree.

Two chains of a rig that have a joint in common (a spine ending at the chest and two arms
starting there; two arms rooted at one spine joint) cannot be solved one after the other:
each would move the shared joints its own way. :func:`chain_groups` joins such chains into a
:class:`ChainGroup`, which cuts the joints they cover (a subtree of the skeleton) into
*segments* between branching joints and chain tips and solves them as one :class:`ik.Tree`:
each tip's backward pass pulls on the segment above it, a branching joint goes to the
centroid of its branches' proposals (or to its own chain's target when the chain ending there
has one), and the forward pass runs from the group's top joint outward.

One joint has one rotation. The first bones of the segments leaving a branching joint belong
to that joint's bone (the chest carries both shoulders), so they turn as one rigid body
(``ik.Tree(rigid=True)``); every joint of the group gets the rotation of its bone in the tree,
and each chain's :class:`~ik.chain.IKResult` is read off the tree in the chain's own rest
space (carried by the motion of its root's parent joint), so the key-motor fit and the
deformer run per chain as for a chain solved alone. A bone two chains share is in neither
chain's deformer share (:mod:`rigkit.rig.binding`): it has a single motion, the skeleton's,
and its vertices follow it by the character's own skinning, blended by the skin weights with
the chains' deformers.

Each segment takes its joints' rest frames and limits from the first chain (in rig order)
that bends them; a segment that starts at a branching joint has no limit on its first joint
(the joint's rotation is the fan's) and may not start with a hinge on its second. A chain's
pole turns the segment its effector ends (from past the fan's bone), as ``ik.Chain.solve``
turns a chain alone.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ik.chain import Chain, IKResult
from ik.constraints import Hinge
from ik.tree import Tree, TreeResult
from rigkit.algebra import Motor, rigid_matrix
from rigkit.errors import RigError
from rigkit.model import Character, Skeleton
from rigkit.rig.binding import ChainBinding

#: an edge of the tree: (joint, its child joint), or (tip, -1) for an end site's bone
Edge = tuple[int, int]


@dataclass(frozen=True, eq=False)
class ChainGroup:
    """Chains of a rig that share joints, as one :class:`ik.Tree` (build with :func:`chain_groups`).

    Examples
    --------
    >>> from rigkit.rig import RigSpec, ChainSpec
    >>> from rigkit.shapes import skinned_tentacle
    >>> character = skinned_tentacle()
    >>> spec = RigSpec(chains=(ChainSpec(name="a", root="t0", tip="t3"), ChainSpec(name="b", root="t3", tip="t6")))
    >>> bindings = [ChainBinding.build(character, c, spec) for c in spec.chains]
    >>> [g.members for g in chain_groups(character, bindings)]
    [(0, 1)]
    """

    members: tuple[int, ...]  #: rig chain indices, parents first
    tree: Tree  #: the segments (rest space of the group's top joint)
    top: int  #: the group's top joint
    carrier: int  #: the top joint's parent (-1: none): the group is carried by its motion
    joints: tuple[int, ...]  #: every joint of the group, parents first
    points: dict[int, tuple[tuple[int, int], ...]]  #: member → (segment, index) of each IK point
    edges: dict[int, tuple[tuple[int, int], ...]]  #: member → (segment, bone index) of each bone
    effector: dict[int, int]  #: member → the segment its effector ends
    where: dict[int, tuple[int, int]]  #: joint → (segment, index) of its point
    out_edge: dict[int, tuple[int, int]]  #: joint → (segment, bone index) of its bone in the tree
    in_edge: dict[int, tuple[int, int]]  #: joint → (segment, bone index) of the bone ending on it
    joint_ids: dict[int, tuple[int, ...]]  #: member → its joints root … tip
    #: member → the joint whose motion carries it: the parent of its first bone of its own (a
    #: chain that starts on a shared bone rides on that bone, as a chain below another does)
    carrier_of: dict[int, int]

    def solve(
        self,
        targets: Mapping[int, np.ndarray],
        *,
        tolerance: float,
        max_iterations: int,
        warm: TreeResult | None = None,
        poles: Mapping[int, np.ndarray] | None = None,
    ) -> TreeResult:
        """Solve the tree for members' targets (group rest space), warm-started from ``warm``.

        Parameters
        ----------
        targets : mapping
            Member chain index → its target (3,), in the group's rest space.
        tolerance : float
            Distance counted as reached.
        max_iterations : int
            Tree iterations at most.
        warm : TreeResult, optional
            The previous frame's solve of this group.
        poles : mapping, optional
            Member chain index → its pole (group rest space), applied to the segment its
            effector ends.

        Returns
        -------
        TreeResult
            The segments' poses.

        Examples
        --------
        >>> from rigkit.rig import RigSpec, ChainSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character = skinned_tentacle()
        >>> spec = RigSpec(chains=(ChainSpec(name="a", root="t0", tip="t3"), ChainSpec(name="b", root="t3", tip="t6")))
        >>> bindings = [ChainBinding.build(character, c, spec) for c in spec.chains]
        >>> g = chain_groups(character, bindings)[0]
        >>> r = g.solve({1: bindings[1].rest_effector + [-0.3, 0.4, 0.0]}, tolerance=1e-6, max_iterations=100)
        >>> bool(r.reached)
        True
        """
        goal = {self.effector[k]: t for k, t in targets.items()}
        bends = {self.effector[k]: p for k, p in (poles or {}).items()}
        # each segment keeps its rest pose's bend angle from its pole (as a lone chain does)
        angles = {k: self.tree.chains[k].bend_angle(p) for k, p in bends.items()}
        initial = None if warm is None else warm.results
        return self.tree.solve(
            goal, tolerance=tolerance, max_iterations=max_iterations, initial=initial, poles=bends, pole_angles=angles
        )

    def member_result(
        self, k: int, chain: Chain, solved: TreeResult, to_local: Motor, error: float, reached: bool
    ) -> IKResult:
        """Member ``k``'s pose as an :class:`IKResult` of its own ``chain`` in its rest space.

        ``to_local`` maps the group's rest space onto the chain's (the inverse of the chain's
        carrier, times the group's); ``error`` is the member's distance to its target and
        ``reached`` whether that is within its tolerance.

        Parameters
        ----------
        k : int
            The member's rig chain index.
        chain : Chain
            The member's FABRIK chain (its binding's).
        solved : TreeResult
            The group's solve.
        to_local : Motor
            Group rest space → the chain's rest space.
        error : float
            The member's effector distance to its target.
        reached : bool
            Whether ``error`` is within the member's tolerance.

        Returns
        -------
        IKResult
            The chain's pose; its rotations are the tree's.

        Examples
        --------
        >>> from rigkit.rig import RigSpec, ChainSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character = skinned_tentacle()
        >>> spec = RigSpec(chains=(ChainSpec(name="a", root="t0", tip="t3"), ChainSpec(name="b", root="t3", tip="t6")))
        >>> bindings = [ChainBinding.build(character, c, spec) for c in spec.chains]
        >>> g = chain_groups(character, bindings)[0]
        >>> r = g.solve({1: bindings[1].rest_effector + [-0.3, 0.4, 0.0]}, tolerance=1e-6, max_iterations=100)
        >>> res = g.member_result(0, bindings[0].chain, r, Motor.identity(), 0.0, True)
        >>> res.positions.shape
        (4, 3)
        """
        res = solved.results
        p = np.array([res[s].positions[i] for s, i in self.points[k]])
        tw = np.array([res[s].twist[i] for s, i in self.edges[k]])
        root = self.joints_of(k)[0]
        base = None
        if root != self.top:
            s, i = self.in_edge[root]
            base = res[s].rotations()[i]
        m = to_local.as_matrix()
        p = p @ m[:3, :3].T + m[:3, 3]
        base = m[:3, :3] if base is None else m[:3, :3] @ base
        p.setflags(write=False)
        tw.setflags(write=False)
        return IKResult(chain, p, float(error), solved.iterations, bool(reached), tw, base)

    def joints_of(self, k: int) -> tuple[int, ...]:
        """Member ``k``'s joints root … tip.

        Parameters
        ----------
        k : int
            The member's rig chain index.

        Returns
        -------
        tuple of int
            Its skeleton joints.

        Examples
        --------
        >>> from rigkit.rig import RigSpec, ChainSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character = skinned_tentacle()
        >>> spec = RigSpec(chains=(ChainSpec(name="a", root="t0", tip="t3"), ChainSpec(name="b", root="t3", tip="t6")))
        >>> bindings = [ChainBinding.build(character, c, spec) for c in spec.chains]
        >>> chain_groups(character, bindings)[0].joints_of(1)
        (4, 5, 6, 7)
        """
        return self.joint_ids[k]

    def world(self, solved: TreeResult, carrier: np.ndarray, rest_world: np.ndarray) -> dict[int, np.ndarray]:
        """Posed world transforms (4, 4) of every joint of the group.

        Each joint turns by its bone in the tree (a branching joint by its rigid fan; a tip
        without a bone of its own by the bone ending on it) and moves to its solved point.

        Parameters
        ----------
        solved : TreeResult
            The group's solve.
        carrier : numpy.ndarray
            (4, 4) the motion of the group's carrier joint (group rest space → world).
        rest_world : numpy.ndarray
            (J, 4, 4) the skeleton's rest world transforms.

        Returns
        -------
        dict of int to numpy.ndarray
            Joint → its posed world transform.

        Examples
        --------
        >>> from rigkit.rig import RigSpec, ChainSpec
        >>> from rigkit.shapes import skinned_tentacle
        >>> character = skinned_tentacle()
        >>> spec = RigSpec(chains=(ChainSpec(name="a", root="t0", tip="t3"), ChainSpec(name="b", root="t3", tip="t6")))
        >>> bindings = [ChainBinding.build(character, c, spec) for c in spec.chains]
        >>> g = chain_groups(character, bindings)[0]
        >>> r = g.solve({1: bindings[1].rest_effector}, tolerance=1e-9, max_iterations=10)
        >>> w = g.world(r, np.eye(4), character.skeleton.rest_world)
        >>> bool(np.allclose(w[7], character.skeleton.rest_world[7]))
        True
        """
        res = solved.results
        joints = self.joints
        rot = np.empty((len(joints), 3, 3))
        pos = np.empty((len(joints), 3))
        rest = np.empty((len(joints), 3))
        for n, j in enumerate(joints):
            s, i = self.where[j]
            pos[n] = res[s].positions[i]
            rest[n] = self.tree.chains[s].positions[i]
            es, ei = self.out_edge.get(j, self.in_edge.get(j, (s, i)))
            rot[n] = res[es].rotations()[ei]
        d = carrier @ rigid_matrix(rot, pos - np.einsum("nij,nj->ni", rot, rest))
        return {j: d[n] @ rest_world[j] for n, j in enumerate(joints)}


def chain_groups(character: Character, bindings: Sequence[ChainBinding]) -> tuple[ChainGroup, ...]:
    """The groups of two or more chains that share joints (see the module docstring).

    Parameters
    ----------
    character : Character
        The character the chains are bound to.
    bindings : sequence of ChainBinding
        The rig's chains.

    Returns
    -------
    tuple of ChainGroup
        One per group of overlapping chains; a chain that shares no joint is in none.

    Raises
    ------
    RigError
        If the shared joints cannot be solved as one tree; the message names the chains.

    Examples
    --------
    >>> from rigkit.rig import RigSpec, ChainSpec
    >>> from rigkit.shapes import skinned_tentacle
    >>> character = skinned_tentacle()
    >>> spec = RigSpec(chains=(ChainSpec(name="a", root="t0", tip="t2"), ChainSpec(name="b", root="t3", tip="t6")))
    >>> chain_groups(character, [ChainBinding.build(character, c, spec) for c in spec.chains])
    ()
    """
    ids = [b.joint_ids for b in bindings]
    n = len(bindings)
    label = list(range(n))

    def find(i: int) -> int:
        while label[i] != i:
            i = label[i]
        return i

    for a in range(n):
        for b in range(a + 1, n):
            ia, ib = ids[a], ids[b]
            if ia is not None and ib is not None and set(ia) & set(ib):
                label[find(b)] = find(a)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return tuple(group_of(character, bindings, m) for m in groups.values() if len(m) > 1)


def group_of(character: Character, bindings: Sequence[ChainBinding], members: Sequence[int]) -> ChainGroup:
    """The tree of the chains ``members`` (indices into ``bindings``), which share joints.

    Parameters
    ----------
    character : Character
        The character the chains are bound to.
    bindings : sequence of ChainBinding
        The rig's chains.
    members : sequence of int
        The chains to join, connected by shared joints.

    Returns
    -------
    ChainGroup
        Their tree.

    Examples
    --------
    >>> from rigkit.rig import RigSpec, ChainSpec
    >>> from rigkit.shapes import skinned_tentacle
    >>> character = skinned_tentacle()
    >>> spec = RigSpec(chains=(ChainSpec(name="a", root="t0", tip="t3"), ChainSpec(name="b", root="t3", tip="t6")))
    >>> g = group_of(character, [ChainBinding.build(character, c, spec) for c in spec.chains], [0, 1])
    >>> g.tree.parents
    (None, 0)
    """
    sk = character.skeleton
    assert sk is not None, "chains with joint ids need a skeleton"
    members = list(members)
    return _build(sk, [bindings[i] for i in members], members)


def _build(sk: Skeleton, bindings: list[ChainBinding], members: list[int]) -> ChainGroup:
    names = ", ".join(repr(b.name) for b in bindings)
    parents = np.asarray(sk.parents)
    rest_pos = np.asarray(sk.rest_positions)
    joint_ids = {k: tuple(b.joint_ids or ()) for k, b in zip(members, bindings, strict=True)}
    union = sorted(set().union(*joint_ids.values()))
    in_union = set(union)
    tops = [j for j in union if int(parents[j]) not in in_union]
    assert len(tops) == 1, "chains that overlap cover one subtree of the skeleton"
    top = tops[0]
    kids = {j: [c for c in union if int(parents[c]) == j] for j in union}
    tips = {k: joint_ids[k][-1] for k in members}
    if len(set(tips.values())) < len(tips):
        raise RigError(f"chains {names} share joints and two of them end at the same joint; give each its own tip")
    split = {top} | {j for j in union if len(kids[j]) != 1} | set(tips.values())
    for k, b in zip(members, bindings, strict=True):
        if b.has_end_site and kids[tips[k]]:
            raise RigError(f"chain {b.name!r} has an end site past {b.spec.tip!r}, which another chain continues")
        if b.spec.orientation != "follow" and kids[tips[k]]:
            raise RigError(
                f"chain {b.name!r}: orientation = {b.spec.orientation!r} turns its tip {b.spec.tip!r}, "
                "but another chain continues from that joint (its bone is that chain's)"
            )
    end_site = {tips[k]: b.rest_points[-1] for k, b in zip(members, bindings, strict=True) if b.has_end_site}

    # segments: from each split joint along each child to the next split joint
    segments: list[list[int]] = []
    seg_parent: list[int | None] = []
    ending: dict[int, int] = {}  # split joint → the segment ending on it
    stack = [top]
    while stack:
        s = stack.pop(0)
        for c in kids[s]:
            path = [s, c]
            while path[-1] not in split:
                path.append(kids[path[-1]][0])
            seg_parent.append(ending.get(s))
            segments.append(path)
            ending[path[-1]] = len(segments) - 1
            stack.append(path[-1])
    owner: dict[Edge, tuple[ChainBinding, int]] = {}  # edge → first chain bending it, its index there
    for b in bindings:
        jid = b.joint_ids or ()
        for i in range(len(jid) - 1):
            owner.setdefault((jid[i], jid[i + 1]), (b, i))
        if b.has_end_site:
            owner.setdefault((jid[-1], -1), (b, len(jid) - 1))
    chains: list[Chain] = []
    where: dict[int, tuple[int, int]] = {}
    out_edge: dict[int, tuple[int, int]] = {}
    in_edge: dict[int, tuple[int, int]] = {}
    for si, path in enumerate(segments):
        pts = [rest_pos[j] for j in path]
        edges: list[Edge] = list(itertools.pairwise(path))
        if path[-1] in end_site:
            pts.append(end_site[path[-1]])
            edges.append((path[-1], -1))
        frames, limits = [], []
        for e in edges:
            b, i = owner[e]
            frames.append(b.chain.frames[i])
            limits.append(b.chain.constraints[i])
        b, i = owner[edges[-1]]
        frames.append(b.chain.frames[i + 1])
        fan = len(kids[path[0]]) > 1
        if fan:
            limits[0] = None  # the branching joint's rotation is the fan's
            if len(limits) > 1 and isinstance(limits[1], Hinge):
                raise RigError(
                    f"chains {names}: the hinge at the joint after {path[0]} would re-twist the "
                    "shared joint's bone; start the hinge one joint further down"
                )
        chains.append(Chain(np.array(pts), frames=np.array(frames), constraints=limits))
        for i, j in enumerate(path):
            where.setdefault(j, (si, i))
        for i, e in enumerate(edges):
            if e[1] == -1:  # an end site: the tip turns with its own bone
                out_edge[e[0]] = (si, i)
            else:  # a branching joint: any of its bones (the fan turns them as one)
                out_edge.setdefault(e[0], (si, i))
                in_edge[e[1]] = (si, i)
    try:
        tree = Tree(chains, seg_parent, rigid=True)
    except Exception as exc:  # IKError: the segments do not meet
        raise RigError(f"chains {names} share joints but cannot be solved as one tree: {exc}") from None
    seg_of_edge = {}
    for si, path in enumerate(segments):
        for i, e in enumerate(itertools.pairwise(path)):
            seg_of_edge[e] = (si, i)
        if path[-1] in end_site:
            seg_of_edge[(path[-1], -1)] = (si, len(path) - 1)
    points, edges_of, effector = {}, {}, {}
    for k, b in zip(members, bindings, strict=True):
        jid = joint_ids[k]
        es = [seg_of_edge[e] for e in itertools.pairwise(jid)]
        ps = [where[jid[0]]] + [(s, i + 1) for s, i in es]
        if b.has_end_site:
            s = ending[jid[-1]]
            es.append((s, len(chains[s].lengths) - 1))
            ps.append((s, len(chains[s].lengths)))
        points[k], edges_of[k] = tuple(ps), tuple(es)
        effector[k] = ps[-1][0]
    order = sorted(members, key=lambda k: _depth(parents, joint_ids[k][0]))
    carrier_of = {}
    for k, b in zip(members, bindings, strict=True):
        jid = joint_ids[k]
        first = next((i for i, j in enumerate(jid) if j in b.bones), 0)
        carrier_of[k] = jid[first - 1] if first > 0 else b.parent
    group = ChainGroup(
        members=tuple(order),
        tree=tree,
        top=top,
        carrier=int(parents[top]),
        joints=tuple(sorted(union, key=lambda j: _depth(parents, j))),
        points=points,
        edges=edges_of,
        effector=effector,
        where=where,
        out_edge=out_edge,
        in_edge=in_edge,
        joint_ids=joint_ids,
        carrier_of=carrier_of,
    )
    return group


def _depth(parents: np.ndarray, j: int) -> int:
    d = 0
    while parents[j] >= 0:
        j = int(parents[j])
        d += 1
    return d


__all__ = ["ChainGroup", "chain_groups", "group_of"]
