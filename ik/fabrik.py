"""The two FABRIK passes on one chain, in plain floating-point Python.

Aristidou & Lasenby (2011), "FABRIK: a fast, iterative solver for the inverse
kinematics problem", Graphical Models 73(5). Backward pass: pin the end effector on the
target and walk to the root, putting each joint on the line to its old position at its
bone's length. Forward pass: pin the root and walk back out. Each pass keeps every bone
length exactly (to rounding) and moves the end effector monotonically toward a
reachable target.

The passes are sequential along the chain, so one chain gains nothing from numpy: on a
10-joint chain these scalar loops are several times faster than numpy calls on (3,)
arrays. Many chains at once go through :mod:`ik.batch`, vectorized over the batch.
Positions are lists of ``[x, y, z]`` lists, updated in place.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def distance(p: Sequence[float], q: Sequence[float]) -> float:
    """Euclidean distance of two 3-points.

    Parameters
    ----------
    p, q : sequence of 3 floats
        Points.

    Returns
    -------
    float
        ``|p − q|``.

    Examples
    --------
    >>> distance([0.0, 0.0, 0.0], [3.0, 4.0, 0.0])
    5.0
    """
    return math.sqrt((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2)


def backward(points: list, target: Sequence[float], lengths: list, rest_dirs: list) -> None:
    """Backward pass: the end effector on ``target``, then each joint toward its old position.

    Parameters
    ----------
    points : list of [x, y, z] lists
        Joint positions (n+1), updated in place.
    target : sequence of 3 floats
        The end effector's target.
    lengths : list of float
        Bone lengths (n).
    rest_dirs : list of 3-sequences
        Unit rest bone directions (n): the fallback when a joint lands on its neighbour.

    Returns
    -------
    None

    Examples
    --------
    >>> p = [[0.0, 0, 0], [0.0, 1, 0], [0.0, 2, 0]]
    >>> backward(p, [0.0, 3.0, 0.0], [1.0, 1.0], [[0.0, 1, 0], [0.0, 1, 0]])
    >>> p
    [[0.0, 1.0, 0.0], [0.0, 2.0, 0.0], [0.0, 3.0, 0.0]]
    """
    n = len(lengths)
    _follow(points, target, n, _steps(n)[0], lengths, rest_dirs, -1.0)


def forward(points: list, root: Sequence[float], lengths: list, rest_dirs: list) -> None:
    """Forward pass: the root on ``root``, then each joint toward its old position.

    Parameters
    ----------
    points : list of [x, y, z] lists
        Joint positions (n+1), updated in place.
    root : sequence of 3 floats
        Where joint 0 goes.
    lengths : list of float
        Bone lengths (n).
    rest_dirs : list of 3-sequences
        Unit rest bone directions (n).

    Returns
    -------
    None

    Examples
    --------
    >>> p = [[0.0, 1, 0], [0.0, 2, 0], [0.0, 3, 0]]
    >>> forward(p, [0.0, 0.0, 0.0], [1.0, 1.0], [[0.0, 1, 0], [0.0, 1, 0]])
    >>> p
    [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 2.0, 0.0]]
    """
    n = len(lengths)
    _follow(points, root, 0, _steps(n)[1], lengths, rest_dirs, 1.0)


# (joint, bone) visiting orders per bone count: backward (n-1, n-1) … (0, 0), forward (1, 0) … (n, n-1)
_STEPS: dict[int, tuple[tuple[tuple[int, int], ...], tuple[tuple[int, int], ...]]] = {}


def _steps(n: int) -> tuple[tuple[tuple[int, int], ...], tuple[tuple[int, int], ...]]:
    s = _STEPS.get(n)
    if s is None:
        s = _STEPS[n] = (tuple((i, i) for i in range(n - 1, -1, -1)), tuple((i + 1, i) for i in range(n)))
    return s


def _follow(
    points: list,
    anchor: Sequence[float],
    first: int,
    steps: tuple[tuple[int, int], ...],
    lengths: list,
    rest_dirs: list,
    away: float,
) -> None:
    """The pass both directions share.

    ``points[first]`` goes on ``anchor``, then each joint of ``steps`` (``(joint, bone)`` pairs,
    walking away from ``first``) goes on the line to its old position at its bone's length.
    ``away`` (±1) orients the rest direction of a bone, taken when the joint sits exactly where
    the previous one landed and where it was.

    One loop over precomputed index pairs: as fast as the two inlined mirror loops it replaced
    (measured on 10-bone chains, same run), where a loop over ``zip`` of ranges cost 14 %.
    """
    qx, qy, qz = anchor
    old = points[first]
    points[first] = [qx, qy, qz]
    for j, b in steps:
        p = points[j]
        dx, dy, dz = p[0] - qx, p[1] - qy, p[2] - qz
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        if d == 0.0:
            # The joint sits where its neighbour landed: keep the bone's previous direction.
            dx, dy, dz = p[0] - old[0], p[1] - old[1], p[2] - old[2]
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            if d == 0.0:
                r = rest_dirs[b]
                dx, dy, dz = away * r[0], away * r[1], away * r[2]
                d = 1.0
        k = lengths[b] / d
        qx, qy, qz = qx + k * dx, qy + k * dy, qz + k * dz
        old = p
        points[j] = [qx, qy, qz]


#: tilt (radians) given to the bones of a straight chain whose target lies on its own line
#: (FABRIK alone never leaves that line); shared by :class:`ik.Chain` and :func:`ik.solve_batch`
UNSTICK_TILT = 0.2

#: the closing step runs once the end effector is this close, relative to the shorter of
#: the last two bones: the residual is then small, so the last elbow moves only a little.
CLOSE_GATE = 0.1


def close_last_two(points: list, target: Sequence[float], lengths: list) -> bool:
    """Put the end effector exactly on ``target`` by moving only joint n−1.

    The two last bones form a triangle with ``target`` and joint n−2; joint n−1 goes to the
    nearest point of the circle where the spheres (joint n−2, L_{n−2}) and (target, L_{n−1})
    meet. FABRIK's convergence is linear and crawls near a fold or full extension; this
    step ends it.

    Parameters
    ----------
    points : list of [x, y, z] lists
        Joint positions (n+1, n ≥ 2), updated in place on success.
    target : sequence of 3 floats
        The end effector's target.
    lengths : list of float
        Bone lengths (n).

    Returns
    -------
    bool
        False (nothing moved) when the triangle does not exist or joint n−1 lies on its axis.

    Examples
    --------
    >>> p = [[0.0, 0, 0], [1.0, 0.1, 0], [2.0, 0, 0]]
    >>> close_last_two(p, [1.0, 1.0, 0.0], [1.0, 1.0])
    True
    >>> [round(c, 12) + 0.0 for c in p[1]], p[2]
    ([1.0, 0.0, 0.0], [1.0, 1.0, 0.0])
    """
    n = len(lengths)
    a, q = points[n - 2], points[n - 1]
    la, lb = lengths[n - 2], lengths[n - 1]
    ux, uy, uz = target[0] - a[0], target[1] - a[1], target[2] - a[2]
    dist = math.sqrt(ux * ux + uy * uy + uz * uz)
    if not abs(la - lb) < dist < la + lb:
        return False
    ux, uy, uz = ux / dist, uy / dist, uz / dist
    x = (la * la - lb * lb + dist * dist) / (2.0 * dist)
    h = math.sqrt(max(la * la - x * x, 0.0))
    wx, wy, wz = q[0] - a[0], q[1] - a[1], q[2] - a[2]
    s = wx * ux + wy * uy + wz * uz
    wx, wy, wz = wx - s * ux, wy - s * uy, wz - s * uz
    w = math.sqrt(wx * wx + wy * wy + wz * wz)
    if w <= 1e-12 * la:
        return False
    r = h / w
    points[n - 1] = [a[0] + x * ux + r * wx, a[1] + x * uy + r * wy, a[2] + x * uz + r * wz]
    points[n] = [float(target[0]), float(target[1]), float(target[2])]
    return True


def iterate(
    points: list,
    root: Sequence[float],
    target: Sequence[float],
    lengths: list,
    rest_dirs: list,
    *,
    tolerance: float,
    max_iterations: int,
    fixed_root: bool,
) -> tuple[float, int]:
    """Unconstrained FABRIK iterations on one chain.

    Iterates until the end effector is within ``tolerance``, the error stops decreasing, or
    ``max_iterations``; once close, :func:`close_last_two` finishes the job.

    Parameters
    ----------
    points : list of [x, y, z] lists
        Joint positions (n+1), updated in place.
    root : sequence of 3 floats
        Where the root is pinned (with ``fixed_root``).
    target : sequence of 3 floats
        The end effector's target.
    lengths : list of float
        Bone lengths (n).
    rest_dirs : list of 3-sequences
        Unit rest bone directions (n).
    tolerance : float
        End-effector distance counted as reached.
    max_iterations : int
        Iterations at most.
    fixed_root : bool
        Pin the root at ``root``; otherwise it stays where the backward pass leaves it.

    Returns
    -------
    error : float
        Final end-effector distance.
    iterations : int
        Iterations run.

    Examples
    --------
    >>> p = [[0.0, 0, 0], [0.0, 1, 0], [0.0, 2, 0], [0.0, 3, 0]]
    >>> dirs = [[0.0, 1, 0]] * 3
    >>> err, it = iterate(p, [0.0, 0, 0], [1.0, 1.0, 1.0], [1.0] * 3, dirs, tolerance=1e-9,
    ...                   max_iterations=100, fixed_root=True)
    >>> err <= 1e-9, [round(distance(p[i], p[i + 1]), 12) for i in range(3)]
    (True, [1.0, 1.0, 1.0])
    """
    n = len(lengths)
    err = distance(points[n], target)
    it = 0
    while it < max_iterations and err > tolerance:
        backward(points, target, lengths, rest_dirs)
        forward(points, root if fixed_root else points[0], lengths, rest_dirs)
        it += 1
        new = distance(points[n], target)
        near = n >= 2 and tolerance < new <= CLOSE_GATE * min(lengths[n - 2], lengths[n - 1])
        if near and close_last_two(points, target, lengths):
            new = distance(points[n], target)
        if new >= err:  # stalled (rounding level): more passes cannot help
            err = new
            break
        err = new
    return err, it
