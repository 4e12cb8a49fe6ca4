"""The character data model: a merged world-space rest mesh, its materials, skeleton and skin.

A :class:`Character` is what the rig pipeline works on. It is built by
:func:`rigkit.gltf.load_character` from a glTF file, or directly from arrays in code
(the procedural default character). All arrays are float64 / int64, validated on
construction and stored read-only, so a character is an immutable value.

Conventions (glTF 2.0): right-handed, +Y up, metres. ``vertices`` is the rest pose as
a viewer displays it, in world space: node transforms applied and, for skinned
primitives, the skin evaluated with the rest node transforms (a skinned mesh node's
own transform is ignored, as the spec says).
"""

from __future__ import annotations

import weakref
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rigkit.errors import InputError, did_you_mean
from rigkit.geometry.mesh import vertex_normals

_ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a


def _floats(value: ArrayLike, shape_tail: tuple[int, ...], what: str) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail:
        want = "(N, " + ", ".join(map(str, shape_tail)) + ")"
        raise InputError(f"{what} must have shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{what} holds non-finite values")
    return a


@dataclass(frozen=True)
class Material:
    """A metallic-roughness material (the glTF core model, reduced to what rigkit keeps).

    ``base_color_texture`` holds the encoded image bytes (PNG or JPEG, see
    ``texture_mime``); it is sampled with the character's ``uvs`` (TEXCOORD_0).

    Examples
    --------
    >>> m = Material(name="skin", base_color_factor=(0.8, 0.4, 0.5, 1.0))
    >>> m.base_color_factor, m.roughness_factor, m.base_color_texture is None
    ((0.8, 0.4, 0.5, 1.0), 0.8, True)
    """

    name: str = "material"
    base_color_factor: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    base_color_texture: bytes | None = None
    texture_mime: str = "image/png"
    metallic_factor: float = 0.0
    roughness_factor: float = 0.8
    double_sided: bool = False
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5

    def __post_init__(self) -> None:
        c = tuple(float(x) for x in self.base_color_factor)
        if len(c) != 4 or not all(0.0 <= x <= 1.0 for x in c):
            raise InputError(f"material {self.name!r}: base_color_factor must be 4 values in [0, 1], got {c}")
        object.__setattr__(self, "base_color_factor", c)
        for attr in ("metallic_factor", "roughness_factor"):
            v = float(getattr(self, attr))
            if not 0.0 <= v <= 1.0:
                raise InputError(f"material {self.name!r}: {attr} must be in [0, 1], got {v}")
            object.__setattr__(self, attr, v)
        if self.alpha_mode not in _ALPHA_MODES:
            raise InputError(f"material {self.name!r}: alpha_mode must be one of {_ALPHA_MODES}")
        if self.base_color_texture is not None:
            object.__setattr__(self, "base_color_texture", bytes(self.base_color_texture))
            if self.texture_mime not in ("image/png", "image/jpeg"):
                raise InputError(f"material {self.name!r}: texture_mime must be image/png or image/jpeg")


@dataclass(frozen=True)
class PrimitiveRange:
    """Where one source primitive lives in the merged arrays.

    ``mesh``/``primitive``/``node`` index the source file (-1 for characters built in
    code). Vertices ``vertex_start:vertex_stop`` and faces ``face_start:face_stop`` of
    the character belong to it; its faces index only its own vertices. ``material``
    indexes ``Character.materials`` (None: the glTF default material).

    Examples
    --------
    >>> p = PrimitiveRange(0, 8, 0, 12, material=0)
    >>> p.vertex_slice, p.face_slice, p.mesh
    (slice(0, 8, None), slice(0, 12, None), -1)
    """

    vertex_start: int
    vertex_stop: int
    face_start: int
    face_stop: int
    material: int | None = None
    mesh: int = -1
    primitive: int = -1
    node: int = -1

    @property
    def vertex_slice(self) -> slice:
        """The primitive's vertex rows, ``vertex_start:vertex_stop``.

        Examples
        --------
        >>> PrimitiveRange(4, 8, 2, 6).vertex_slice
        slice(4, 8, None)
        """
        return slice(self.vertex_start, self.vertex_stop)

    @property
    def face_slice(self) -> slice:
        """The primitive's face rows, ``face_start:face_stop``.

        Examples
        --------
        >>> PrimitiveRange(4, 8, 2, 6).face_slice
        slice(2, 6, None)
        """
        return slice(self.face_start, self.face_stop)


class Skeleton:
    """A joint hierarchy: names, parents (−1 for roots), world rest transforms, inverse binds.

    Joints are in topological order: ``parents[j] < j`` for every non-root joint, so one
    forward pass over the joints visits parents before children.

    Parameters
    ----------
    names : sequence of J unique strings (None entries get the stable name ``joint<j>``)
    parents : (J,) ints
    rest_world : (J, 4, 4) rigid world transforms of the joints in the rest pose
    inverse_bind : (J, 4, 4), default ``inv(rest_world)``

    Examples
    --------
    >>> sk = Skeleton(["hip", "knee", "foot"], [-1, 0, 1], np.tile(np.eye(4), (3, 1, 1)))
    >>> sk
    Skeleton(3 joints, roots=['hip'])
    >>> len(sk), sk.names[2], sk.parents.tolist()
    (3, 'foot', [-1, 0, 1])
    """

    __slots__ = ("_children", "_index_of", "_inverse_bind", "_local_rest", "_names", "_parents", "_rest_world")

    def __init__(
        self,
        names: Iterable[str | None],
        parents: ArrayLike,
        rest_world: ArrayLike,
        inverse_bind: ArrayLike | None = None,
    ) -> None:
        given = np.asarray(parents)
        if given.ndim != 1 or (given.size and not np.issubdtype(given.dtype, np.integer)):
            raise InputError(f"skeleton parents must be a 1-D integer array, got {given.dtype} {given.shape}")
        parents = given.astype(np.int64)
        J = len(parents)
        idx = np.arange(J)
        if np.any((parents != -1) & ((parents < 0) | (parents >= idx))):
            bad = int(np.flatnonzero((parents != -1) & ((parents < 0) | (parents >= idx)))[0])
            raise InputError(
                f"skeleton parents[{bad}] = {parents[bad]}: joints must be in topological "
                "order (parent index < joint index, −1 for roots)"
            )
        raw_names = list(names)
        if len(raw_names) != J:
            raise InputError(f"skeleton has {J} parents but {len(raw_names)} names")
        labels = [f"joint{j}" if n is None or n == "" else str(n) for j, n in enumerate(raw_names)]
        # name → index and the child lists are built once, so that lookups by name and walks
        # down the hierarchy stay linear in the joint count (a file may have 100,000 joints)
        index_of: dict[str, int] = {}
        for j, n in enumerate(labels):
            if index_of.setdefault(n, j) != j:
                raise InputError(f"skeleton joint name {n!r} is not unique")
        children: list[list[int]] = [[] for _ in range(J)]
        for j in np.flatnonzero(parents >= 0).tolist():
            children[int(parents[j])].append(j)
        rest = np.asarray(rest_world, dtype=np.float64)
        if rest.shape != (J, 4, 4) or not np.all(np.isfinite(rest)):
            raise InputError(f"skeleton rest_world must be finite with shape ({J}, 4, 4), got {rest.shape}")
        if inverse_bind is None:
            inv = np.linalg.inv(rest) if J else np.zeros((0, 4, 4))
        else:
            inv = np.asarray(inverse_bind, dtype=np.float64)
            if inv.shape != (J, 4, 4) or not np.all(np.isfinite(inv)):
                raise InputError(f"skeleton inverse_bind must be finite with shape ({J}, 4, 4), got {inv.shape}")
        self._names = tuple(labels)
        self._index_of = index_of
        self._children = tuple(tuple(c) for c in children)
        self._parents = _frozen(parents)
        self._rest_world = _frozen(rest)
        self._inverse_bind = _frozen(inv)
        local = rest.copy()
        has = parents >= 0
        local[has] = np.linalg.inv(rest[parents[has]]) @ rest[has]
        self._local_rest = _frozen(local)  # the pose of every frame starts from it

    names = property(
        lambda self: self._names,
        doc="""Joint names (tuple of J str).

        Examples
        --------
        >>> sk = Skeleton(["hip", "knee"], [-1, 0], np.tile(np.eye(4), (2, 1, 1)))
        >>> sk.names
        ('hip', 'knee')
        """,
    )
    parents = property(
        lambda self: self._parents,
        doc="""(J,) parent indices, −1 for roots.

        Examples
        --------
        >>> sk = Skeleton(["hip", "knee"], [-1, 0], np.tile(np.eye(4), (2, 1, 1)))
        >>> sk.parents.tolist()
        [-1, 0]
        """,
    )
    rest_world = property(
        lambda self: self._rest_world,
        doc="""(J, 4, 4) world rest transforms.

        Examples
        --------
        >>> sk = Skeleton(["hip", "knee"], [-1, 0], np.tile(np.eye(4), (2, 1, 1)))
        >>> sk.rest_world.shape
        (2, 4, 4)
        """,
    )
    inverse_bind = property(
        lambda self: self._inverse_bind,
        doc="""(J, 4, 4) inverse bind matrices.

        Examples
        --------
        >>> sk = Skeleton(["hip", "knee"], [-1, 0], np.tile(np.eye(4), (2, 1, 1)))
        >>> bool(np.allclose(sk.inverse_bind @ sk.rest_world, np.eye(4)))
        True
        """,
    )

    def __len__(self) -> int:
        return len(self._names)

    def __repr__(self) -> str:
        return f"Skeleton({len(self)} joints, roots={[self._names[j] for j in self.roots()]})"

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Skeleton)
            and self._names == other._names
            and np.array_equal(self._parents, other._parents)
            and np.array_equal(self._rest_world, other._rest_world)
            and np.array_equal(self._inverse_bind, other._inverse_bind)
        )

    # Defining __eq__ without __hash__ leaves __hash__ = None: a skeleton is unhashable.

    def index(self, name: str) -> int:
        """Index of the joint called ``name``.

        Parameters
        ----------
        name : str
            A joint's name.

        Returns
        -------
        int
            Its index.

        Raises
        ------
        InputError
            If no joint has that name.

        Examples
        --------
        >>> rest = np.tile(np.eye(4), (3, 1, 1))
        >>> rest[:, 1, 3] = [0.0, -1.0, -2.0]
        >>> sk = Skeleton(["hip", "knee", "foot"], [-1, 0, 1], rest)
        >>> sk.index("knee")
        1
        """
        j = self._index_of.get(name) if isinstance(name, str) else None
        if j is None:
            listed = ", ".join(self._names[:40]) + (" …" if len(self._names) > 40 else "")
            raise InputError(f"no joint named {str(name)[:60]!r}{did_you_mean(name, self._names)} (joints: {listed})")
        return j

    def roots(self) -> list[int]:
        """Indices of the root joints (parent −1), in order.

        Returns
        -------
        list of int
            The roots' indices.

        Examples
        --------
        >>> rest = np.tile(np.eye(4), (3, 1, 1))
        >>> rest[:, 1, 3] = [0.0, -1.0, -2.0]
        >>> sk = Skeleton(["hip", "knee", "foot"], [-1, 0, 1], rest)
        >>> sk.roots()
        [0]
        """
        return [int(j) for j in np.flatnonzero(self._parents == -1)]

    def children(self, j: int) -> list[int]:
        """Indices of the direct children of joint ``j``, in order.

        Parameters
        ----------
        j : int
            A joint's index.

        Returns
        -------
        list of int
            Its children's indices.

        Examples
        --------
        >>> rest = np.tile(np.eye(4), (3, 1, 1))
        >>> rest[:, 1, 3] = [0.0, -1.0, -2.0]
        >>> sk = Skeleton(["hip", "knee", "foot"], [-1, 0, 1], rest)
        >>> sk.children(0), sk.children(2)
        ([1], [])
        """
        if not 0 <= j < len(self._children):
            raise InputError(f"joint index {j} is outside 0..{len(self._children) - 1}")
        return list(self._children[j])

    def chain(self, start: int | str, end: int | str) -> list[int]:
        """Joint indices from ``start`` down to its descendant ``end`` (both included).

        Parameters
        ----------
        start : int or str
            The upper joint (index or name).
        end : int or str
            A descendant of ``start`` (index or name).

        Returns
        -------
        list of int
            The joints from ``start`` to ``end``.

        Raises
        ------
        InputError
            If ``end`` is not below ``start``.

        Examples
        --------
        >>> rest = np.tile(np.eye(4), (3, 1, 1))
        >>> rest[:, 1, 3] = [0.0, -1.0, -2.0]
        >>> sk = Skeleton(["hip", "knee", "foot"], [-1, 0, 1], rest)
        >>> sk.chain("hip", "foot"), sk.chain(1, 2)
        ([0, 1, 2], [1, 2])
        """
        s = self.index(start) if isinstance(start, str) else int(start)
        e = self.index(end) if isinstance(end, str) else int(end)
        path = [e]
        while path[-1] != s:
            p = int(self._parents[path[-1]])
            if p < 0:
                raise InputError(f"joint {self._names[e]!r} is not a descendant of {self._names[s]!r}")
            path.append(p)
        return path[::-1]

    def local_rest(self) -> np.ndarray:
        """(J, 4, 4) rest transforms relative to the parent (world for roots).

        Returns
        -------
        numpy.ndarray
            (J, 4, 4) local rest transforms.

        Examples
        --------
        >>> rest = np.tile(np.eye(4), (3, 1, 1))
        >>> rest[:, 1, 3] = [0.0, -1.0, -2.0]
        >>> sk = Skeleton(["hip", "knee", "foot"], [-1, 0, 1], rest)
        >>> sk.local_rest()[:, :3, 3].tolist()
        [[0.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0]]
        """
        return self._local_rest.copy()

    def descendants(self, j: int) -> np.ndarray:
        """Indices of every joint below joint ``j`` (not ``j`` itself), in topological order.

        Parameters
        ----------
        j : int
            A joint's index.

        Returns
        -------
        numpy.ndarray
            The descendants' indices, ascending.

        Examples
        --------
        >>> sk = Skeleton(["hip", "knee", "foot"], [-1, 0, 1], np.tile(np.eye(4), (3, 1, 1)))
        >>> sk.descendants(0).tolist()
        [1, 2]
        """
        below = np.zeros(len(self._names), dtype=bool)
        below[j] = True
        for k in range(j + 1, len(self._names)):  # parents come first: one forward pass
            p = self._parents[k]
            if p >= 0 and below[p]:
                below[k] = True
        below[j] = False
        return np.flatnonzero(below)

    def pose(self, pinned: Mapping[int, np.ndarray], base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """World transforms with some joints pinned, every other joint following its parent.

        Joints are visited parents first. A pinned joint takes its given world transform; a
        joint below a changed one is its parent's world transform times its local rest
        transform; every other joint keeps its rest transform exactly (bit for bit, so nothing
        below an unmoved joint moves by rounding).

        Parameters
        ----------
        pinned : mapping of int to numpy.ndarray
            (4, 4) world transforms of the joints to pin, by index (an IK chain's solved joints).
        base : numpy.ndarray, optional
            (J, 4, 4) world transforms to start from instead of the rest pose (an animation
            clip's pose): unpinned joints keep them, and a joint below a changed one keeps its
            local transform in ``base``. ``changed`` is then relative to ``base``.

        Returns
        -------
        world : numpy.ndarray
            (J, 4, 4) world transforms.
        changed : numpy.ndarray
            (J,) bool, the joints that left their rest transform (pinned or below a pinned one).

        Examples
        --------
        >>> sk = Skeleton(["a", "b", "c"], [-1, 0, -1], np.tile(np.eye(4), (3, 1, 1)))
        >>> lift = np.eye(4); lift[1, 3] = 1.0
        >>> world, changed = sk.pose({0: lift})
        >>> world[1, :3, 3].tolist(), changed.tolist()
        ([0.0, 1.0, 0.0], [True, True, False])
        """
        start = self._rest_world if base is None else np.asarray(base, dtype=np.float64)
        if start.shape != self._rest_world.shape:
            raise InputError(f"skeleton pose base must have shape {self._rest_world.shape}, got {start.shape}")
        world = start.copy()
        changed = np.zeros(len(self._names), dtype=bool)
        for j, parent in enumerate(self._parents.tolist()):
            if j in pinned:
                world[j] = pinned[j]
                changed[j] = True
            elif parent >= 0 and changed[parent]:
                local = self._local_rest[j] if base is None else np.linalg.solve(start[parent], start[j])
                world[j] = world[parent] @ local
                changed[j] = True
        return world, changed

    @property
    def rest_positions(self) -> np.ndarray:
        """(J, 3) joint origins in the rest pose.

        Examples
        --------
        >>> rest = np.tile(np.eye(4), (3, 1, 1))
        >>> rest[:, 1, 3] = [0.0, -1.0, -2.0]
        >>> sk = Skeleton(["hip", "knee", "foot"], [-1, 0, 1], rest)
        >>> sk.rest_positions.tolist()
        [[0.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, -2.0, 0.0]]
        """
        return self._rest_world[:, :3, 3].copy()


#: each live character's dense weights (Character.dense_weights), computed once
_DENSE_WEIGHTS: weakref.WeakKeyDictionary[Character, np.ndarray] = weakref.WeakKeyDictionary()


@dataclass(frozen=True, eq=False)
class Character:
    """A character's merged world-space rest mesh, materials, skeleton and skin.

    Parameters
    ----------
    vertices : (V, 3) float64 rest positions, world space
    faces : (F, 3) int triangles (counter-clockwise front faces)
    normals : (V, 3) unit normals; computed (area-weighted) when None
    uvs : (V, 2) TEXCOORD_0 or None
    materials : Materials, indexed by ``PrimitiveRange.material``
    primitives : how the merged arrays split into source primitives; default one
        primitive covering everything, with material 0 when there is one
    skeleton, joints (V, k) int, weights (V, k) float64 : the skin. Rows of ``weights``
        are normalized to sum to one; an all-zero row is a vertex no joint moves.
    name, notes : a name, and what loading had to repair (for the user to read)
    source : where the character came from, opaque to the data model (the glTF loader puts
        its :class:`rigkit.gltf.load.Source` here so an export can keep what the file had);
        None for a character built in code

    Examples
    --------
    >>> c = Character(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], faces=[[0, 1, 2]], name="triangle")
    >>> c
    Character('triangle', 3 vertices, 1 faces, 1 primitives)
    >>> c.normals.tolist()[0], c.skeleton is None
    ([0.0, 0.0, 1.0], True)
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    materials: tuple[Material, ...] = ()
    primitives: tuple[PrimitiveRange, ...] = ()
    skeleton: Skeleton | None = None
    joints: np.ndarray | None = None
    weights: np.ndarray | None = None
    name: str = "character"
    notes: tuple[str, ...] = field(default=())
    source: object | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        v = _floats(self.vertices, (3,), "vertices")
        V = len(v)
        f = np.asarray(self.faces)
        if f.size == 0:
            f = f.reshape(0, 3)
        if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
            raise InputError(f"faces must be an (F, 3) integer array, got {f.dtype} {f.shape}")
        f = f.astype(np.int64)
        if f.size and (f.min() < 0 or f.max() >= V):
            raise InputError(f"faces index vertices outside [0, {V})")
        set_("vertices", _frozen(v))
        set_("faces", _frozen(f))
        if self.normals is None:
            n = unit_normals(v, f)
        else:
            n = _floats(self.normals, (3,), "normals")
            if len(n) != V:
                raise InputError(f"normals has {len(n)} rows for {V} vertices")
            n = _unit_rows(n)
        set_("normals", _frozen(n))
        if self.uvs is not None:
            uv = _floats(self.uvs, (2,), "uvs")
            if len(uv) != V:
                raise InputError(f"uvs has {len(uv)} rows for {V} vertices")
            set_("uvs", _frozen(uv))
        mats = tuple(self.materials)
        if not all(isinstance(m, Material) for m in mats):
            raise InputError("materials must be Material instances")
        set_("materials", mats)
        prims = tuple(self.primitives) or (PrimitiveRange(0, V, 0, len(f), material=0 if mats else None),)
        vs = fs = 0
        for i, p in enumerate(prims):
            if p.vertex_start != vs or p.face_start != fs or p.vertex_stop < vs or p.face_stop < fs:
                raise InputError(
                    f"primitives[{i}] does not continue the previous range (vertices from {vs}, faces from {fs})"
                )
            if p.material is not None and not 0 <= p.material < len(mats):
                raise InputError(f"primitives[{i}].material = {p.material} but there are {len(mats)} materials")
            pf = f[p.face_start : p.face_stop]
            if pf.size and (pf.min() < p.vertex_start or pf.max() >= p.vertex_stop):
                raise InputError(f"primitives[{i}] faces index vertices outside its own range")
            vs, fs = p.vertex_stop, p.face_stop
        if vs != V or fs != len(f):
            raise InputError(f"primitives cover {vs} vertices and {fs} faces, not {V} and {len(f)}")
        set_("primitives", prims)
        self._check_skin(V)
        set_("notes", tuple(str(x) for x in self.notes))

    def _check_skin(self, V: int) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        if self.skeleton is None:
            if self.joints is not None or self.weights is not None:
                raise InputError("joints/weights given without a skeleton")
            return
        if not isinstance(self.skeleton, Skeleton):
            raise InputError("skeleton must be a Skeleton")
        J = len(self.skeleton)
        if self.joints is None or self.weights is None:
            raise InputError("a character with a skeleton needs joints and weights")
        jn = np.asarray(self.joints)
        w = np.asarray(self.weights, dtype=np.float64)
        if jn.ndim != 2 or jn.shape[0] != V or not np.issubdtype(jn.dtype, np.integer):
            raise InputError(f"joints must be a ({V}, k) integer array, got {jn.dtype} {jn.shape}")
        if w.shape != jn.shape:
            raise InputError(f"weights shape {w.shape} differs from joints shape {jn.shape}")
        if not np.all(np.isfinite(w)) or np.any(w < 0):
            raise InputError("skin weights must be finite and non-negative")
        jn = jn.astype(np.int64)
        if jn.size and (jn.min() < 0 or jn.max() >= J):
            raise InputError(f"joints index outside the skeleton's {J} joints")
        s = w.sum(axis=1, keepdims=True)
        w = np.divide(w, s, out=np.zeros_like(w), where=s > 0)
        set_("joints", _frozen(jn))
        set_("weights", _frozen(w))

    # --- conveniences -------------------------------------------------------------
    def __repr__(self) -> str:
        sk = f", {len(self.skeleton)} joints" if self.skeleton is not None else ""
        return (
            f"Character({self.name!r}, {len(self.vertices)} vertices, {len(self.faces)} faces, "
            f"{len(self.primitives)} primitives{sk})"
        )

    @property
    def n_vertices(self) -> int:
        """Number of rest vertices V.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> c = skinned_tentacle()
        >>> c.n_vertices
        768
        """
        return len(self.vertices)

    @property
    def n_faces(self) -> int:
        """Number of triangles F.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> c = skinned_tentacle()
        >>> c.n_faces
        1504
        """
        return len(self.faces)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) min and max corner of the rest vertices.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> c = skinned_tentacle()
        >>> c.bounds.round(2).tolist()
        [[-0.6, -0.35, -0.35], [2.0, 0.35, 0.35]]
        """
        if len(self.vertices) == 0:
            return np.zeros((2, 3))
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @property
    def diagonal(self) -> float:
        """Length of the rest bounding box diagonal (the unit of relative errors).

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> c = skinned_tentacle()
        >>> round(c.diagonal, 3)
        2.782
        """
        lo, hi = self.bounds
        return float(np.linalg.norm(hi - lo))

    def dense_weights(self, *, copy: bool = True) -> np.ndarray:
        """(V, J) skin weight matrix (sums over repeated joints in a row).

        Parameters
        ----------
        copy : bool, optional
            True (default): an array of the caller's own; False: the character's read-only
            one, computed once (a rig build reads it several times per chain).

        Returns
        -------
        numpy.ndarray
            (V, J) weights; each row sums to one (or zero for a vertex no joint moves).

        Raises
        ------
        InputError
            If the character has no skeleton.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> c = skinned_tentacle()
        >>> w = c.dense_weights()
        >>> w.shape, bool(np.allclose(w.sum(axis=1), 1.0))
        ((768, 8), True)
        >>> c.dense_weights(copy=False).flags.writeable
        False
        """
        # A validated character with a skeleton always has joints and weights.
        if self.skeleton is None or self.joints is None or self.weights is None:
            raise InputError("character has no skeleton")
        dense = _DENSE_WEIGHTS.get(self)
        if dense is None:
            V, J = len(self.joints), len(self.skeleton)
            # bincount adds in the same order np.add.at does (the same bits), at twice its speed
            cells = (np.arange(V)[:, None] * J + self.joints).ravel()
            dense = np.bincount(cells, weights=self.weights.ravel(), minlength=V * J).reshape(V, J)
            # a rig build asks twice per chain: kept while the character lives (it is frozen)
            dense.setflags(write=False)
            _DENSE_WEIGHTS[self] = dense
        return dense.copy() if copy else dense

    def with_(self, **changes: Any) -> Character:
        """A copy with some fields replaced (validated again).

        Parameters
        ----------
        **changes
            Character fields and their new values.

        Returns
        -------
        Character
            The changed, validated copy.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> c = skinned_tentacle()
        >>> c.with_(name="arm").name, c.name
        ('arm', 'tentacle')
        """
        kw = {k: getattr(self, k) for k in self.__dataclass_fields__}
        kw.update(changes)
        return Character(**kw)


def _unit_rows(n: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    out = np.zeros_like(n)
    out[:, 1] = 1.0  # a zero normal (isolated vertex) gets +Y instead of NaN
    np.divide(n, norm, out=out, where=norm > 1e-300)
    return out


def unit_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(..., V, 3) area-weighted unit vertex normals.

    As :func:`rigkit.geometry.mesh.vertex_normals`, except that a vertex in no proper face
    gets +Y, since glTF requires unit normals.

    Parameters
    ----------
    vertices : numpy.ndarray
        (..., V, 3) positions.
    faces : numpy.ndarray
        (F, 3) triangles.

    Returns
    -------
    numpy.ndarray
        (..., V, 3) unit normals.

    Examples
    --------
    >>> v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [5.0, 5.0, 5.0]])
    >>> unit_normals(v, np.array([[0, 1, 2]])).tolist()   # the last vertex is in no face
    [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]
    """
    n = vertex_normals(vertices, faces)
    zero = np.linalg.norm(n, axis=-1) < 0.5
    if zero.any():
        n[zero] = (0.0, 1.0, 0.0)
    return n
