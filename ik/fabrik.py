"""The FABRIK passes on one chain, compiled (:func:`rigkit.jit.kernel`).

Aristidou & Lasenby (2011), "FABRIK: a fast, iterative solver for the inverse
kinematics problem", Graphical Models 73(5). Backward pass: pin the end effector on the
target and walk to the root, putting each joint on the line to its old position at its
bone's length. Forward pass: pin the root and walk back out. Each pass keeps every bone
length exactly (to rounding) and moves the end effector monotonically toward a
reachable target. With joint limits (:mod:`ik.constraints`) the forward pass projects
each bone onto its joint's allowed set and the backward pass honours the limits in
reverse.

The passes are sequential along the chain, so one chain gains nothing from numpy calls
on (3,) arrays; these kernels run the whole solve loop in machine code, on 3-vectors and
3×3 matrices held as tuples (rows of a matrix are tuples). Many chains at once go through
:mod:`ik.batch`, vectorized over the batch. Positions are float64 ``(n+1, 3)`` arrays,
updated in place.

A chain's joint limits reach the kernels encoded per joint (:func:`ik.constraints.encode`):
``kind`` (:data:`FREE`, :data:`CONE`, :data:`HINGE`), ``params`` (the cone's half-angles or
the hinge's angle range) and ``twist`` (``(has limits, low, high)``).
"""

from __future__ import annotations

import math

import numpy as np

from rigkit.jit import kernel

#: constraint kinds of the encoded limits: free swing, elliptical cone, hinge
FREE, CONE, HINGE = 0, 1, 2

#: tilt (radians) given to the bones of a straight chain whose target lies on its own line
#: (FABRIK alone never leaves that line); shared by :class:`ik.Chain` and :func:`ik.solve_batch`
UNSTICK_TILT = 0.2

#: the closing step runs once the end effector is this close, relative to the shorter of
#: the last two bones: the residual is then small, so the last elbow moves only a little.
CLOSE_GATE = 0.1

#: a 3-vector and a 3×3 matrix (three rows) inside the kernels
_Vec = tuple[float, float, float]
_Mat = tuple[_Vec, _Vec, _Vec]

_I3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


# ---------------------------------------------------------------- 3-vectors and 3×3 matrices
@kernel
def _dot(a: _Vec, b: _Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def _cross(a: _Vec, b: _Vec) -> _Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel
def _sub(a: _Vec, b: _Vec) -> _Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel
def _add(a: _Vec, b: _Vec) -> _Vec:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@kernel
def _axpy(s: float, x: _Vec, y: _Vec) -> _Vec:
    return (y[0] + s * x[0], y[1] + s * x[1], y[2] + s * x[2])


@kernel
def _scale(s: float, x: _Vec) -> _Vec:
    return (s * x[0], s * x[1], s * x[2])


@kernel
def _unit(a: _Vec) -> tuple[_Vec, float]:
    n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    if n == 0.0:
        return (0.0, 0.0, 0.0), 0.0
    return (a[0] / n, a[1] / n, a[2] / n), n


@kernel
def _row(a: np.ndarray, i: int) -> _Vec:
    return (a[i, 0], a[i, 1], a[i, 2])


@kernel
def _mat(a: np.ndarray, i: int) -> _Mat:
    return (
        (a[i, 0, 0], a[i, 0, 1], a[i, 0, 2]),
        (a[i, 1, 0], a[i, 1, 1], a[i, 1, 2]),
        (a[i, 2, 0], a[i, 2, 1], a[i, 2, 2]),
    )


@kernel
def _mat2(a: np.ndarray) -> _Mat:
    return ((a[0, 0], a[0, 1], a[0, 2]), (a[1, 0], a[1, 1], a[1, 2]), (a[2, 0], a[2, 1], a[2, 2]))


@kernel
def _put(a: np.ndarray, i: int, v: _Vec) -> None:
    a[i, 0] = v[0]
    a[i, 1] = v[1]
    a[i, 2] = v[2]


@kernel
def _put_mat(a: np.ndarray, i: int, m: _Mat) -> None:
    for r in range(3):
        for c in range(3):
            a[i, r, c] = m[r][c]


@kernel
def _matvec(m: _Mat, v: _Vec) -> _Vec:
    return (
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    )


@kernel
def _tmatvec(m: _Mat, v: _Vec) -> _Vec:
    return (
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    )


@kernel
def _matmul(a: _Mat, b: _Mat) -> _Mat:
    return (
        (
            a[0][0] * b[0][0] + a[0][1] * b[1][0] + a[0][2] * b[2][0],
            a[0][0] * b[0][1] + a[0][1] * b[1][1] + a[0][2] * b[2][1],
            a[0][0] * b[0][2] + a[0][1] * b[1][2] + a[0][2] * b[2][2],
        ),
        (
            a[1][0] * b[0][0] + a[1][1] * b[1][0] + a[1][2] * b[2][0],
            a[1][0] * b[0][1] + a[1][1] * b[1][1] + a[1][2] * b[2][1],
            a[1][0] * b[0][2] + a[1][1] * b[1][2] + a[1][2] * b[2][2],
        ),
        (
            a[2][0] * b[0][0] + a[2][1] * b[1][0] + a[2][2] * b[2][0],
            a[2][0] * b[0][1] + a[2][1] * b[1][1] + a[2][2] * b[2][1],
            a[2][0] * b[0][2] + a[2][1] * b[1][2] + a[2][2] * b[2][2],
        ),
    )


@kernel
def _minimal_rotation(a: _Vec, b: _Vec, f: _Vec) -> _Mat:
    # I + [v]x + [v]x²/(1+c): exactly the identity when a == b (ik.frames.minimal_rotation)
    c = _dot(a, b)
    if 1.0 + c < 1e-9:  # a reversal: the half-turn about the fallback axis
        return (
            (2.0 * f[0] * f[0] - 1.0, 2.0 * f[0] * f[1], 2.0 * f[0] * f[2]),
            (2.0 * f[1] * f[0], 2.0 * f[1] * f[1] - 1.0, 2.0 * f[1] * f[2]),
            (2.0 * f[2] * f[0], 2.0 * f[2] * f[1], 2.0 * f[2] * f[2] - 1.0),
        )
    x, y, z = _cross(a, b)
    k = 1.0 / (1.0 + c)
    vv = x * x + y * y + z * z
    return (
        (1.0 + k * (x * x - vv), -z + k * x * y, y + k * x * z),
        (z + k * y * x, 1.0 + k * (y * y - vv), -x + k * y * z),
        (-y + k * z * x, x + k * z * y, 1.0 + k * (z * z - vv)),
    )


@kernel
def _axis_angle(axis: _Vec, angle: float) -> _Mat:
    # Rodrigues; exactly the identity at angle 0
    if angle == 0.0:
        return _I3
    s, c1 = math.sin(angle), 1.0 - math.cos(angle)
    x, y, z = axis
    return (
        (1.0 - c1 * (y * y + z * z), -s * z + c1 * x * y, s * y + c1 * x * z),
        (s * z + c1 * y * x, 1.0 - c1 * (x * x + z * z), -s * x + c1 * y * z),
        (-s * y + c1 * z * x, s * x + c1 * z * y, 1.0 - c1 * (x * x + y * y)),
    )


@kernel
def wrap(angle: float) -> float:
    """An angle wrapped to [−π, π).

    Parameters
    ----------
    angle : float
        Radians.

    Returns
    -------
    float
        The equivalent angle in [−π, π).

    Examples
    --------
    >>> round(wrap(3 * math.pi / 2), 12)
    -1.570796326795
    """
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@kernel
def clamp_angle(angle: float, has_limits: bool, lo: float, hi: float) -> float:
    """:func:`wrap` an angle, then clamp it to the nearer end of ``[lo, hi]`` (on the circle).

    Parameters
    ----------
    angle : float
        Radians.
    has_limits : bool
        False leaves the (wrapped) angle free.
    lo, hi : float
        Allowed range within [−π, π].

    Returns
    -------
    float
        The clamped angle.

    Examples
    --------
    >>> clamp_angle(2.0, True, -1.0, 1.0), clamp_angle(0.5, False, 0.0, 0.0)
    (1.0, 0.5)
    """
    if angle == 0.0 and (not has_limits or lo <= 0.0 <= hi):
        # an untwisted joint (the common case): wrap(±0) is +0 exactly, so the float
        # modulo (the costliest step of a forward pass's twist update) is skipped
        return 0.0
    angle = wrap(angle)
    if not has_limits or lo <= angle <= hi:
        return angle
    return lo if abs(wrap(lo - angle)) <= abs(wrap(angle - hi)) else hi


# ---------------------------------------------------------------- joint limits
@kernel
def swing(u: _Vec, u0: _Vec, ref: _Vec) -> tuple[float, float, _Vec, float]:
    """Swing-plane coordinates of a local direction (see :class:`ik.BallSocket`).

    Parameters
    ----------
    u, u0, ref : tuple of 3 floats
        Direction, rest direction and reference axis, all unit, in the joint's frame.

    Returns
    -------
    x, y : float
        ``(θ cos φ, θ sin φ)``.
    w : tuple of 3 floats
        The unit deviation direction (perpendicular to ``u0``).
    theta : float
        The swing angle θ.

    Examples
    --------
    >>> x, y, w, theta = swing((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
    >>> round(x, 12), round(y, 12), round(theta, 12)
    (1.570796326795, 0.0, 1.570796326795)
    """
    c = _dot(u, u0)
    w, s = _unit(_axpy(-c, u0, u))
    if s <= 1e-15:  # exactly along ±u0: measure toward e_a
        w = (ref[0], ref[1], ref[2])
    theta = math.atan2(s, c)
    return theta * _dot(w, ref), theta * _dot(w, _cross(u0, ref)), w, theta


@kernel
def hinge_angle(u: _Vec, u0: _Vec, ref: _Vec) -> float:
    """Hinge angle of a local direction (of its projection onto the hinge plane).

    Parameters
    ----------
    u, u0, ref : tuple of 3 floats
        Direction, rest direction and the hinge axis (perpendicular to ``u0``).

    Returns
    -------
    float
        Radians in [−π, π].

    Examples
    --------
    >>> round(hinge_angle((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)), 12)
    1.570796326795
    """
    return math.atan2(_dot(u, _cross(ref, u0)), _dot(u, u0))


@kernel
def project(kind: int, p0: float, p1: float, u: _Vec, u0: _Vec, ref: _Vec) -> _Vec:
    """Map a local unit direction onto a joint's allowed set.

    Parameters
    ----------
    kind : int
        :data:`FREE`, :data:`CONE` or :data:`HINGE`.
    p0, p1 : float
        The cone's half-angles (α, β), or the hinge's angle range (low, high).
    u, u0, ref : tuple of 3 floats
        Proposed direction, rest direction and reference axis, in the joint's frame.

    Returns
    -------
    tuple of 3 floats
        The nearest allowed unit direction (``u`` itself when allowed): radially in the
        swing plane for a cone, at the clamped hinge angle for a hinge.

    Examples
    --------
    >>> u = project(CONE, 0.5, 0.5, (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
    >>> round(math.acos(u[1]), 12)
    0.5
    """
    if kind == CONE:
        x, y, w, theta = swing(u, u0, ref)
        k = math.sqrt((x / p0) ** 2 + (y / p1) ** 2)
        if k <= 1.0:
            return (u[0], u[1], u[2])
        t = theta / k
        return _axpy(math.sin(t), w, _scale(math.cos(t), u0))
    if kind == HINGE:
        theta = clamp_angle(hinge_angle(u, u0, ref), True, p0, p1)
        return _axpy(math.sin(theta), _cross(ref, u0), _scale(math.cos(theta), u0))
    return (u[0], u[1], u[2])


#: a cone joint's inner cone: half-angle the smaller of its two, less this fraction. Inside
#: it a direction is within the ellipse with room to spare for any rounding of the swing
#: coordinates, so :func:`project` would return it unchanged.
INNER_MARGIN = 1e-6


@kernel
def cone_inner_bounds(kind: np.ndarray, params: np.ndarray) -> np.ndarray:
    """``(cos a, sin a)`` of each cone joint's inner half-angle ``a`` (:data:`INNER_MARGIN`).

    Parameters
    ----------
    kind, params : ndarray
        The encoded limits (:func:`ik.constraints.encode`).

    Returns
    -------
    (n, 2) ndarray
        NaN for joints that are not cones (the inner test never passes for them).

    Examples
    --------
    >>> b = cone_inner_bounds(np.array([CONE, FREE]), np.array([[0.9, 0.5], [0.0, 0.0]]))
    >>> bool(np.isclose(math.atan2(b[0, 1], b[0, 0]), 0.5)), bool(np.isnan(b[1]).all())
    (True, True)
    """
    n = kind.shape[0]
    out = np.full((n, 2), np.nan)
    for i in range(n):
        if kind[i] == CONE:
            a = min(params[i, 0], params[i, 1]) * (1.0 - INNER_MARGIN)
            out[i, 0], out[i, 1] = math.cos(a), math.sin(a)
    return out


@kernel
def _project_bounded(kind: int, p0: float, p1: float, inner: np.ndarray, i: int, u: _Vec, u0: _Vec, ref: _Vec) -> _Vec:
    """:func:`project`, returning a direction inside the inner cone as it is, without its swing.

    The swing angle θ = atan2(s, c) of ``u`` (``c = u·u0``, ``s = |u − c u0|``) is at most the
    inner half-angle a exactly when ``c sin a − s cos a ≥ 0``; then θ ≤ a < min(α, β), the
    swing lies inside the ellipse and :func:`project` returns ``u`` itself, so the result is
    the same to the bit. The test costs a square root where the swing costs an atan2.
    """
    if kind == CONE:
        c = _dot(u, u0)
        wx, wy, wz = u[0] - c * u0[0], u[1] - c * u0[1], u[2] - c * u0[2]
        if c * inner[i, 1] - math.sqrt(wx * wx + wy * wy + wz * wz) * inner[i, 0] >= 0.0:
            return (u[0], u[1], u[2])
    return project(kind, p0, p1, u, u0, ref)


# ---------------------------------------------------------------- unconstrained passes
@kernel
def _follow(
    points: np.ndarray,
    anchor: np.ndarray,
    first: int,
    step: int,
    lengths: np.ndarray,
    rest_dirs: np.ndarray,
    away: float,
) -> None:
    """The pass both directions share.

    ``points[first]`` goes on ``anchor``, then each joint walking away from ``first`` by
    ``step`` (±1) goes on the line to its old position at its bone's length. ``away`` (±1)
    orients the rest direction of a bone, taken when the joint sits exactly where the
    previous one landed and where it was.
    """
    n = lengths.shape[0]
    q = (anchor[0], anchor[1], anchor[2])
    old = _row(points, first)
    _put(points, first, q)
    for s in range(n):
        j = first + step * (s + 1)
        b = j if step < 0 else j - 1
        p = _row(points, j)
        dx, dy, dz = p[0] - q[0], p[1] - q[1], p[2] - q[2]
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        if d == 0.0:
            # the joint sits where its neighbour landed: keep the bone's previous direction
            dx, dy, dz = p[0] - old[0], p[1] - old[1], p[2] - old[2]
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            if d == 0.0:
                dx, dy, dz = away * rest_dirs[b, 0], away * rest_dirs[b, 1], away * rest_dirs[b, 2]
                d = 1.0
        k = lengths[b] / d
        q = (q[0] + k * dx, q[1] + k * dy, q[2] + k * dz)
        old = p
        _put(points, j, q)


@kernel
def backward(points: np.ndarray, target: np.ndarray, lengths: np.ndarray, rest_dirs: np.ndarray) -> None:
    """Backward pass: the end effector on ``target``, then each joint toward its old position.

    Parameters
    ----------
    points : (n+1, 3) ndarray
        Joint positions, updated in place.
    target : (3,) ndarray
        The end effector's target.
    lengths : (n,) ndarray
        Bone lengths.
    rest_dirs : (n, 3) ndarray
        Unit rest bone directions: the fallback when a joint lands on its neighbour.

    Returns
    -------
    None

    Examples
    --------
    >>> p = np.array([[0.0, 0, 0], [0.0, 1, 0], [0.0, 2, 0]])
    >>> backward(p, np.array([0.0, 3.0, 0.0]), np.ones(2), np.array([[0.0, 1, 0], [0.0, 1, 0]]))
    >>> p.tolist()
    [[0.0, 1.0, 0.0], [0.0, 2.0, 0.0], [0.0, 3.0, 0.0]]
    """
    _follow(points, target, lengths.shape[0], -1, lengths, rest_dirs, -1.0)


@kernel
def forward(points: np.ndarray, root: np.ndarray, lengths: np.ndarray, rest_dirs: np.ndarray) -> None:
    """Forward pass: the root on ``root``, then each joint toward its old position.

    Parameters
    ----------
    points : (n+1, 3) ndarray
        Joint positions, updated in place.
    root : (3,) ndarray
        Where joint 0 goes.
    lengths : (n,) ndarray
        Bone lengths.
    rest_dirs : (n, 3) ndarray
        Unit rest bone directions.

    Returns
    -------
    None

    Examples
    --------
    >>> p = np.array([[0.0, 1, 0], [0.0, 2, 0], [0.0, 3, 0]])
    >>> forward(p, np.zeros(3), np.ones(2), np.array([[0.0, 1, 0], [0.0, 1, 0]]))
    >>> p.tolist()
    [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 2.0, 0.0]]
    """
    _follow(points, root, 0, 1, lengths, rest_dirs, 1.0)


@kernel
def _distance(points: np.ndarray, i: int, t: np.ndarray) -> float:
    dx, dy, dz = points[i, 0] - t[0], points[i, 1] - t[1], points[i, 2] - t[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@kernel
def close_last_two(points: np.ndarray, target: np.ndarray, lengths: np.ndarray) -> bool:
    """Put the end effector exactly on ``target`` by moving only joint n−1.

    The two last bones form a triangle with ``target`` and joint n−2; joint n−1 goes to the
    nearest point of the circle where the spheres (joint n−2, L_{n−2}) and (target, L_{n−1})
    meet. FABRIK's convergence is linear and crawls near a fold or full extension; this
    step ends it.

    Parameters
    ----------
    points : (n+1, 3) ndarray
        Joint positions (n ≥ 2), updated in place on success.
    target : (3,) ndarray
        The end effector's target.
    lengths : (n,) ndarray
        Bone lengths.

    Returns
    -------
    bool
        False (nothing moved) when the triangle does not exist or joint n−1 lies on its axis.

    Examples
    --------
    >>> p = np.array([[0.0, 0, 0], [1.0, 0.1, 0], [2.0, 0, 0]])
    >>> close_last_two(p, np.array([1.0, 1.0, 0.0]), np.ones(2))
    True
    >>> (p.round(12) + 0.0).tolist()
    [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]
    """
    n = lengths.shape[0]
    a, q = _row(points, n - 2), _row(points, n - 1)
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
    _put(points, n - 1, (a[0] + x * ux + r * wx, a[1] + x * uy + r * wy, a[2] + x * uz + r * wz))
    _put(points, n, (target[0], target[1], target[2]))
    return True


@kernel
def iterate(
    points: np.ndarray,
    root: np.ndarray,
    target: np.ndarray,
    lengths: np.ndarray,
    rest_dirs: np.ndarray,
    tolerance: float,
    max_iterations: int,
    fixed_root: bool,
) -> tuple[float, int]:
    """Unconstrained FABRIK iterations on one chain.

    Iterates until the end effector is within ``tolerance``, the error stops decreasing, or
    ``max_iterations``; once close, :func:`close_last_two` finishes the job.

    Parameters
    ----------
    points : (n+1, 3) ndarray
        Joint positions, updated in place.
    root : (3,) ndarray
        Where the root is pinned (with ``fixed_root``).
    target : (3,) ndarray
        The end effector's target.
    lengths : (n,) ndarray
        Bone lengths.
    rest_dirs : (n, 3) ndarray
        Unit rest bone directions.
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
    >>> p = np.arange(4.0)[:, None] * [0.0, 1.0, 0.0]
    >>> dirs = np.array([[0.0, 1, 0]] * 3)
    >>> err, it = iterate(p, np.zeros(3), np.ones(3), np.ones(3), dirs, 1e-9, 100, True)
    >>> err <= 1e-9, np.linalg.norm(np.diff(p, axis=0), axis=1).round(12).tolist()
    (True, [1.0, 1.0, 1.0])
    """
    n = lengths.shape[0]
    err = _distance(points, n, target)
    it = 0
    gate = CLOSE_GATE * min(lengths[n - 2], lengths[n - 1]) if n >= 2 else 0.0
    while it < max_iterations and err > tolerance:
        backward(points, target, lengths, rest_dirs)
        if fixed_root:
            forward(points, root, lengths, rest_dirs)
        else:
            forward(points, points[0].copy(), lengths, rest_dirs)
        it += 1
        new = _distance(points, n, target)
        if n >= 2 and tolerance < new <= gate and close_last_two(points, target, lengths):
            new = _distance(points, n, target)
        if new >= err:  # stalled (rounding level): more passes cannot help
            err = new
            break
        err = new
    return err, it


# ---------------------------------------------------------------- passes with joint limits
@kernel
def _align_parent_twist(
    i: int,
    v: _Vec,
    untwisted_parent: _Mat,
    d_parent: _Vec,
    current: float,
    frames: np.ndarray,
    axes: np.ndarray,
    refs: np.ndarray,
    kind: np.ndarray,
    params: np.ndarray,
    twist_lim: np.ndarray,
) -> float:
    """Twist of joint i-1 that turns joint i's hinge plane toward the proposed direction ``v``.

    The twist is about the parent's bone ``d_parent``, within its twist limits. The hinge
    axis turns as ``a(τ) = a∥ + cos τ a⊥ + sin τ (d × a⊥)``; ``a(τ)·v = 0`` is
    ``A cos τ + B sin τ = −C``. Candidates: its roots, the best effort when it has none,
    and the current twist; the one whose projected direction is closest to ``v`` wins
    (ties: the smallest change, for continuity).
    """
    has, lo, hi = twist_lim[i - 1, 0] != 0.0, twist_lim[i - 1, 1], twist_lim[i - 1, 2]
    fi, ui, ri = _mat(frames, i), _row(axes, i), _row(refs, i)
    a0 = _matvec(untwisted_parent, _matvec(fi, ri))
    a_par = _dot(a0, d_parent)
    a_perp = _axpy(-a_par, d_parent, a0)
    A = _dot(a_perp, v)
    B = _dot(_cross(d_parent, a_perp), v)
    C = a_par * _dot(d_parent, v)
    R = math.hypot(A, B)
    cands = np.empty(3)
    cands[0] = current
    m = 1
    if R > 1e-12:
        phi = math.atan2(B, A)
        ratio = -C / R
        if abs(ratio) <= 1.0:
            delta = math.acos(ratio)
            cands[1], cands[2] = phi + delta, phi - delta
            m = 3
        else:
            cands[1] = phi + math.pi if C > 0 else phi
            m = 2
    best, best_fit, best_change = current, 0.0, 0.0
    for k in range(m):
        tau = clamp_angle(cands[k], has, lo, hi)
        frame = _matmul(_matmul(_axis_angle(d_parent, tau), untwisted_parent), fi)
        u = _tmatvec(frame, v)
        fit = -round(_dot(project(kind[i], params[i, 0], params[i, 1], u, ui, ri), u), 12)
        change = abs(wrap(tau - current))
        if k == 0 or fit < best_fit or (fit == best_fit and change < best_change):
            best, best_fit, best_change = tau, fit, change
    return best


@kernel
def forward_limited(
    p: np.ndarray,
    root: np.ndarray,
    twist: np.ndarray,
    base: np.ndarray,
    rots: np.ndarray,
    frames: np.ndarray,
    axes: np.ndarray,
    refs: np.ndarray,
    dirs: np.ndarray,
    lengths: np.ndarray,
    kind: np.ndarray,
    params: np.ndarray,
    twist_lim: np.ndarray,
    align: np.ndarray,
) -> None:
    """Forward pass that projects each bone onto its joint's limits.

    Parameters
    ----------
    p : (n+1, 3) ndarray
        Joint positions, updated in place; the result satisfies every limit.
    root : (3,) ndarray
        Where joint 0 goes.
    twist : (n,) ndarray
        Joint twists (radians), updated in place.
    base : (3, 3) ndarray
        Rotation of joint 0's parent.
    rots : (n, 3, 3) ndarray
        Receives the bone rotations ``D_i`` of the new pose.
    frames, axes, refs, dirs, lengths : ndarray
        The chain's rest frames (n+1, 3, 3), local rest axes, reference axes and world rest
        directions (n, 3), and bone lengths (n,).
    kind, params, twist_lim, align : ndarray
        The encoded limits (:func:`ik.constraints.encode`).

    Returns
    -------
    None

    Examples
    --------
    >>> from ik import Chain, BallSocket
    >>> chain = Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]], constraints=[None, BallSocket((0.3, 0.3))])
    >>> p, tw, rots = chain.forward_pass([[0.0, 0, 0], [0, 1, 0], [1, 1, 0]], [0.0, 0, 0])
    >>> round(math.degrees(math.acos((p[2] - p[1])[1])), 6)  # the cone's 0.3 rad
    17.188734
    """
    _forward_limited(
        p, root, twist, base, rots, frames, axes, refs, dirs, lengths, kind, params, twist_lim, align,
        cone_inner_bounds(kind, params),
    )  # fmt: skip


@kernel
def _forward_limited(
    p: np.ndarray,
    root: np.ndarray,
    twist: np.ndarray,
    base: np.ndarray,
    rots: np.ndarray,
    frames: np.ndarray,
    axes: np.ndarray,
    refs: np.ndarray,
    dirs: np.ndarray,
    lengths: np.ndarray,
    kind: np.ndarray,
    params: np.ndarray,
    twist_lim: np.ndarray,
    align: np.ndarray,
    inner: np.ndarray,
) -> None:
    """:func:`forward_limited` with the chain's :func:`cone_inner_bounds` given."""
    n = lengths.shape[0]
    prev = _mat2(base)
    _put(p, 0, (root[0], root[1], root[2]))
    untwisted_prev = _I3
    d_prev = (0.0, 0.0, 0.0)
    for i in range(n):
        v, norm = _unit(_sub(_row(p, i + 1), _row(p, i)))
        di = _row(dirs, i)
        if norm == 0.0:
            v = _matvec(prev, di)
        if align[i]:
            twist[i - 1] = _align_parent_twist(
                i, v, untwisted_prev, d_prev, twist[i - 1], frames, axes, refs, kind, params, twist_lim
            )
            prev = _matmul(_axis_angle(d_prev, twist[i - 1]), untwisted_prev)
            _put_mat(rots, i - 1, prev)
        frame = _matmul(prev, _mat(frames, i))
        ri = _row(refs, i)
        local = _project_bounded(kind[i], params[i, 0], params[i, 1], inner, i, _tmatvec(frame, v), _row(axes, i), ri)
        d, _ = _unit(_matvec(frame, local))
        _put(p, i + 1, _axpy(lengths[i], d, _row(p, i)))
        untwisted = _matmul(_minimal_rotation(_matvec(prev, di), d, _matvec(frame, ri)), prev)
        twist[i] = clamp_angle(twist[i], twist_lim[i, 0] != 0.0, twist_lim[i, 1], twist_lim[i, 2])
        # no twist (the common case): D_i is the untwisted rotation, without the identity product
        prev = untwisted if twist[i] == 0.0 else _matmul(_axis_angle(d, twist[i]), untwisted)
        _put_mat(rots, i, prev)
        untwisted_prev, d_prev = untwisted, d


@kernel
def backward_limited(
    p: np.ndarray,
    target: np.ndarray,
    rots: np.ndarray,
    frames: np.ndarray,
    axes: np.ndarray,
    refs: np.ndarray,
    lengths: np.ndarray,
    kind: np.ndarray,
    params: np.ndarray,
) -> None:
    """Backward pass honouring the limits in reverse (Aristidou & Lasenby 2011, §4), in place.

    Once bone i+1 is placed, bone i is turned so that bone i+1 lies within joint i+1's
    limits as seen from bone i's (carried) frame.

    Parameters
    ----------
    p : (n+1, 3) ndarray
        Joint positions, updated in place.
    target : (3,) ndarray
        The end effector's target.
    rots : (n, 3, 3) ndarray
        The bone rotations of the last :func:`forward_limited`.
    frames, axes, refs, lengths, kind, params : ndarray
        As for :func:`forward_limited`.

    Returns
    -------
    None

    Examples
    --------
    >>> from ik import Chain, Hinge
    >>> chain = Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]], constraints={1: Hinge((1, 0, 0), (0.0, 1.0))})
    >>> p, tw, rots = chain.forward_pass(chain.positions, [0.0, 0, 0])
    >>> q = chain.backward_pass(p, [0.0, 1.5, 1.0], rots)
    >>> np.linalg.norm(np.diff(q, axis=0), axis=1).round(12).tolist()
    [1.0, 1.0]
    """
    _backward_limited(
        p, target, rots, frames, frame_references(frames, refs), axes, refs, lengths, kind, params,
        cone_inner_bounds(kind, params),
    )  # fmt: skip


@kernel
def frame_references(frames: np.ndarray, refs: np.ndarray) -> np.ndarray:
    """Each joint's reference axis in its rest frame's parent coordinates: ``F⁰_i ref_i``.

    Constant for a chain; the backward pass with limits turns it by the bone rotation at
    every bone of every iteration, so the solvers compute it once.

    Parameters
    ----------
    frames : (n+1, 3, 3) ndarray
        Rest frames.
    refs : (n, 3) ndarray
        Reference axes, local.

    Returns
    -------
    (n, 3) ndarray
        ``frames[i] @ refs[i]``.

    Examples
    --------
    >>> frame_references(np.eye(3)[None].repeat(2, axis=0), np.array([[1.0, 0.0, 0.0]])).tolist()
    [[1.0, 0.0, 0.0]]
    """
    n = refs.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        _put(out, i, _matvec(_mat(frames, i), _row(refs, i)))
    return out


@kernel
def _backward_limited(
    p: np.ndarray,
    target: np.ndarray,
    rots: np.ndarray,
    frames: np.ndarray,
    frame_refs: np.ndarray,
    axes: np.ndarray,
    refs: np.ndarray,
    lengths: np.ndarray,
    kind: np.ndarray,
    params: np.ndarray,
    inner: np.ndarray,
) -> None:
    """:func:`backward_limited` with the chain's :func:`frame_references` and :func:`cone_inner_bounds` given.

    The old position of joint i+1 is carried from the step before (joint i is still
    unmoved when step i reads it), so the pass needs no copy of the pose.
    """
    n = lengths.shape[0]
    old_hi = _row(p, n)
    _put(p, n, (target[0], target[1], target[2]))
    for i in range(n - 1, -1, -1):
        old_lo = _row(p, i)
        b_old, _ = _unit(_sub(old_hi, old_lo))
        b, norm = _unit(_sub(_row(p, i + 1), old_lo))
        if norm == 0.0:
            b = b_old
        if i + 1 < n and kind[i + 1] != FREE:
            ri = _mat(rots, i)
            turn = _minimal_rotation(b_old, b, _matvec(ri, _row(frame_refs, i)))
            frame = _matmul(_matmul(turn, ri), _mat(frames, i + 1))
            w, _ = _unit(_sub(_row(p, i + 2), _row(p, i + 1)))
            r1 = _row(refs, i + 1)
            u, u0 = _tmatvec(frame, w), _row(axes, i + 1)
            local = _project_bounded(kind[i + 1], params[i + 1, 0], params[i + 1, 1], inner, i + 1, u, u0, r1)
            allowed, _ = _unit(_matvec(frame, local))
            if _dot(allowed, w) < 1.0 - 1e-15:
                b = _matvec(_minimal_rotation(allowed, w, _matvec(frame, r1)), b)
        _put(p, i, _axpy(-lengths[i], b, _row(p, i + 1)))
        old_hi = old_lo


@kernel
def _pole_offsets(p: np.ndarray, root: np.ndarray, pole: np.ndarray, length: float) -> tuple[_Vec, _Vec, _Vec, bool]:
    """The root→end-effector direction, the inner joints' summed offset from that line and the pole's.

    The last item says whether both offsets are defined (the chain bends, the pole is off the line).
    """
    n = p.shape[0] - 1
    r = (root[0], root[1], root[2])
    a, norm = _unit(_sub(_row(p, n), r))
    off = (0.0, 0.0, 0.0)
    if norm < 1e-12 * length or n < 2:
        return a, off, off, False
    for k in range(1, n):
        q = _sub(_row(p, k), r)
        off = _add(off, _axpy(-_dot(q, a), a, q))
    pr = _sub((pole[0], pole[1], pole[2]), r)
    want = _axpy(-_dot(pr, a), a, pr)
    ok = math.sqrt(_dot(off, off)) >= 1e-12 * length and math.sqrt(_dot(want, want)) >= 1e-12 * length
    return a, off, want, ok


@kernel
def bend_angle(p: np.ndarray, root: np.ndarray, pole: np.ndarray, length: float) -> float:
    """The signed angle, about the root→end-effector line, from the pole to the way the chain bends.

    The bend is the inner joints' mean offset from the line; the angle is positive
    counter-clockwise seen from the end looking back at the root (right-handed about the line).
    Measured on a rest pose, it is the ``angle`` of :func:`turn_to_pole` that keeps that pose.

    Parameters
    ----------
    p : (n+1, 3) ndarray
        Joint positions.
    root : (3,) ndarray
        A point of the line (the root's pin).
    pole : (3,) ndarray
        The pole.
    length : float
        The chain's length (the scale of the degenerate-case thresholds).

    Returns
    -------
    float
        Radians in (−π, π]; 0.0 when the chain is straight or the pole lies on its line.

    Examples
    --------
    A chain along +x bending toward +y, its pole toward +z: a quarter turn back about +x.

    >>> p = np.array([[0.0, 0, 0], [1.0, 1, 0], [2.0, 0, 0]])
    >>> round(bend_angle(p, np.zeros(3), np.array([1.0, 0.0, 5.0]), 2.9), 12)
    -1.570796326795
    """
    a, off, want, ok = _pole_offsets(p, root, pole, length)
    if not ok:
        return 0.0
    return math.atan2(_dot(_cross(want, off), a), _dot(want, off))


@kernel
def turn_to_pole(p: np.ndarray, root: np.ndarray, pole: np.ndarray, length: float, angle: float) -> None:
    """Turn the inner joints rigidly about the root→end-effector line toward ``pole``, in place.

    Their mean offset from the line then points at the pole turned by ``angle`` about the
    line (:func:`bend_angle` is the inverse); bone lengths and the end stay put.

    Parameters
    ----------
    p : (n+1, 3) ndarray
        Joint positions.
    root : (3,) ndarray
        A point of the line (the root's pin).
    pole : (3,) ndarray
        The point the chain bends toward.
    length : float
        The chain's length (the scale of the degenerate-case thresholds).
    angle : float
        Radians: 0 bends the chain straight at the pole.

    Returns
    -------
    None

    Examples
    --------
    >>> p = np.array([[0.0, 0, 0], [1.0, 1, 0], [2.0, 0, 0]])
    >>> turn_to_pole(p, np.zeros(3), np.array([1.0, 0.0, 5.0]), 2.9, 0.0)
    >>> (p.round(12) + 0.0).tolist()
    [[0.0, 0.0, 0.0], [1.0, 0.0, 1.0], [2.0, 0.0, 0.0]]
    >>> turn_to_pole(p, np.zeros(3), np.array([1.0, 0.0, 5.0]), 2.9, -np.pi / 2)  # back where it was
    >>> (p.round(12) + 0.0).tolist()
    [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [2.0, 0.0, 0.0]]
    """
    n = p.shape[0] - 1
    a, off, want, ok = _pole_offsets(p, root, pole, length)
    if not ok:
        return
    r = (root[0], root[1], root[2])
    rot = _axis_angle(a, math.atan2(_dot(_cross(off, want), a), _dot(off, want)) + angle)
    for k in range(1, n):
        _put(p, k, _add(r, _matvec(rot, _sub(_row(p, k), r))))


@kernel
def solve_limited(
    p: np.ndarray,
    twist: np.ndarray,
    root: np.ndarray,
    target: np.ndarray,
    fixed_root: bool,
    pole: np.ndarray,
    pole_angle: float,
    base: np.ndarray,
    rots: np.ndarray,
    frames: np.ndarray,
    axes: np.ndarray,
    refs: np.ndarray,
    dirs: np.ndarray,
    lengths: np.ndarray,
    kind: np.ndarray,
    params: np.ndarray,
    twist_lim: np.ndarray,
    align: np.ndarray,
    tolerance: float,
    max_iterations: int,
) -> int:
    """FABRIK iterations with joint limits (and a pole) on one chain.

    ``p`` must have left a :func:`forward_limited` (``rots`` its rotations). Each iteration:
    turn toward the pole (``pole`` of shape (3,), or (0,) for none; the bend ``pole_angle``
    from it), a backward pass (with the limits in reverse when a joint beyond the root
    limits its bone's direction), a forward pass; once close, the closing step, kept only if
    the limits let it stand. Stops within ``tolerance``, after ``max_iterations``, or after
    20 iterations without progress; the best pose seen is left in ``p`` and ``twist``
    (every pose here left a forward pass, so each satisfies the limits). With a pole, the
    pose is turned onto it once more at the end when the limits and the reach allow: the
    swivel about the root→end line is then the pole's, not what the start pose had.

    Parameters
    ----------
    p, twist, root, target, fixed_root, pole, pole_angle, base, rots : ndarray or scalar
        The pose (in place), the twists (in place), the root's pin, the target, whether the
        root is pinned, the pole and the angle of the bend from it (:func:`turn_to_pole`),
        the base rotation, the rotations scratch.
    frames, axes, refs, dirs, lengths, kind, params, twist_lim, align : ndarray
        As for :func:`forward_limited`.
    tolerance : float
        End-effector distance counted as reached.
    max_iterations : int
        Iterations at most.

    Returns
    -------
    int
        Iterations run.

    Examples
    --------
    >>> from ik import Chain, BallSocket
    >>> chain = Chain(np.arange(4.0)[:, None] * [0.0, 1.0, 0.0], constraints=[BallSocket((0.9, 0.5))] * 3)
    >>> r = chain.solve([0.5, 2.7, 0.3])
    >>> bool(r.reached), r.iterations > 0
    (True, True)
    """
    n = lengths.shape[0]
    # once per solve, not once per pass
    frame_refs, inner = frame_references(frames, refs), cone_inner_bounds(kind, params)
    reverse = False
    for i in range(1, n):
        reverse = reverse or kind[i] != FREE
    gate = CLOSE_GATE * min(lengths[n - 2], lengths[n - 1]) if n >= 2 else 0.0
    err = _distance(p, n, target)
    best, since_best, it = err, 0, 0
    length = lengths.sum()
    best_p, best_tw = p.copy(), twist.copy()
    trial, tw_trial, rots_trial = p.copy(), twist.copy(), rots.copy()
    start = np.empty(3)
    while it < max_iterations and err > tolerance:
        if pole.shape[0] == 3:
            start[:] = root if fixed_root else p[0]
            turn_to_pole(p, start, pole, length, pole_angle)
        if reverse:
            _backward_limited(p, target, rots, frames, frame_refs, axes, refs, lengths, kind, params, inner)
        else:
            backward(p, target, lengths, dirs)
        start[:] = root if fixed_root else p[0]
        _forward_limited(
            p, start, twist, base, rots, frames, axes, refs, dirs, lengths, kind, params, twist_lim, align, inner
        )
        it += 1
        err = _distance(p, n, target)
        if n >= 2 and tolerance < err <= gate:
            trial[:] = p
            tw_trial[:] = twist
            if close_last_two(trial, target, lengths):
                start[:] = root if fixed_root else trial[0]
                _forward_limited(
                    trial, start, tw_trial, base, rots_trial, frames, axes, refs, dirs, lengths, kind, params,
                    twist_lim, align, inner,
                )  # fmt: skip
                err_trial = _distance(trial, n, target)
                if err_trial < err:
                    p[:] = trial
                    twist[:] = tw_trial
                    rots[:] = rots_trial
                    err = err_trial
        if err < best * (1.0 - 1e-9):
            best, since_best = err, 0
            best_p[:] = p
            best_tw[:] = twist
        else:
            since_best += 1
            if since_best >= 20:  # no progress: the limits hold the chain short
                break
    if best < err:
        p[:] = best_p
        twist[:] = best_tw
        err = best
    if pole.shape[0] == 3 and n >= 2:
        # The passes leave the swivel about the root→end line wherever the start had it (a
        # warm start that already reaches moves nothing): turned onto the pole once more, the
        # pose is the pole's, whatever frame came before, so a take that comes back closes.
        trial[:] = p
        tw_trial[:] = twist
        start[:] = root if fixed_root else p[0]
        turn_to_pole(trial, start, pole, length, pole_angle)
        _forward_limited(
            trial, start, tw_trial, base, rots_trial, frames, axes, refs, dirs, lengths, kind, params,
            twist_lim, align, inner,
        )  # fmt: skip
        err_trial = _distance(trial, n, target)
        if err_trial <= max(err, tolerance):
            p[:] = trial
            twist[:] = tw_trial
            rots[:] = rots_trial
    return it


@kernel
def solve_chain_limited(
    p: np.ndarray,
    twist: np.ndarray,
    root: np.ndarray,
    target: np.ndarray,
    fixed_root: bool,
    pole: np.ndarray,
    pole_angle: float,
    base: np.ndarray,
    rots: np.ndarray,
    frames: np.ndarray,
    axes: np.ndarray,
    refs: np.ndarray,
    dirs: np.ndarray,
    lengths: np.ndarray,
    kind: np.ndarray,
    params: np.ndarray,
    twist_lim: np.ndarray,
    align: np.ndarray,
    tolerance: float,
    max_iterations: int,
    length: float,
    line: np.ndarray,
) -> int:
    """A whole limited solve of :class:`ik.Chain` from its starting pose, in one call.

    The forward pass that puts the start within the limits; with a pinned root, the check
    for a straight chain on its target's line (:func:`on_target_line`) and a second forward
    pass; then :func:`solve_limited`'s iterations. One call instead of four keeps the
    per-solve cost of a short chain in the passes rather than in the calls.

    Parameters
    ----------
    p, twist, root, target, fixed_root, pole, pole_angle, base, rots : ndarray or scalar
        As for :func:`solve_limited`; ``p`` is the starting pose (need not satisfy the limits).
    frames, axes, refs, dirs, lengths, kind, params, twist_lim, align : ndarray
        As for :func:`forward_limited`.
    tolerance : float
        End-effector distance counted as reached.
    max_iterations : int
        Iterations at most.
    length : float
        The chain's length (:attr:`ik.Chain.length`), the scale of the on-the-line test.
    line : (3,) ndarray
        Receives the target line's direction when the chain is stuck on it.

    Returns
    -------
    int
        Iterations run, or −1 when the chain is straight on its target's line: ``p`` then
        holds the first forward pass, to be tilted (:class:`ik.Chain`) before solving.

    Examples
    --------
    A straight 3-bone chain along +y with free joints (identity frames, x reference axes),
    its target on its own line:

    >>> p = np.arange(4.0)[:, None] * [0.0, 1.0, 0.0]
    >>> frames, refs, dirs = np.tile(np.eye(3), (4, 1, 1)), np.tile([1.0, 0.0, 0.0], (3, 1)), directions(p)
    >>> kind, params, twist_lim, align = np.zeros(3, np.int64), np.zeros((3, 2)), np.zeros((3, 3)), np.zeros(3, bool)
    >>> line = np.empty(3)
    >>> solve_chain_limited(p, np.zeros(3), np.zeros(3), np.array([0.0, 2.0, 0.0]), True, np.zeros(0), 0.0, np.eye(3),
    ...                     np.empty((3, 3, 3)), frames, dirs, refs, dirs, np.ones(3),
    ...                     kind, params, twist_lim, align, 1e-6, 100, 3.0, line), line.tolist()
    (-1, [0.0, 1.0, 0.0])
    """
    forward_limited(p, root, twist, base, rots, frames, axes, refs, dirs, lengths, kind, params, twist_lim, align)
    if fixed_root:
        if lengths.shape[0] >= 2 and on_target_line(p, root, target, length, tolerance, line):
            return -1
        forward_limited(p, root, twist, base, rots, frames, axes, refs, dirs, lengths, kind, params, twist_lim, align)
    return solve_limited(
        p, twist, root, target, fixed_root, pole, pole_angle, base, rots, frames, axes, refs, dirs, lengths, kind,
        params, twist_lim, align, tolerance, max_iterations,
    )  # fmt: skip


@kernel
def rotations_one(
    p: np.ndarray, twist: np.ndarray, base: np.ndarray, frames: np.ndarray, refs: np.ndarray, dirs: np.ndarray
) -> np.ndarray:
    """World rotations rest → posed of one pose, by parallel transport (:meth:`ik.Chain.rotations`).

    Parameters
    ----------
    p : (n+1, 3) ndarray
        Posed joints (no two consecutive joints coincide).
    twist : (n,) ndarray
        Joint twists (radians).
    base : (3, 3) ndarray
        Rotation of joint 0's parent.
    frames, refs, dirs : ndarray
        The chain's rest frames, reference axes and world rest directions.

    Returns
    -------
    (n+1, 3, 3) ndarray
        Entry n (the end effector) equals the last bone's.

    Examples
    --------
    >>> from ik import Chain
    >>> chain = Chain([[0.0, 0, 0], [0, 1, 0]])
    >>> rotations_one(np.array([[0.0, 0, 0], [1.0, 0, 0]]), np.zeros(1), np.eye(3), chain.frames,
    ...               np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]]))[0].round(12).tolist()
    [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    """
    n = p.shape[0] - 1
    out = np.empty((n + 1, 3, 3))
    prev = _mat2(base)
    for i in range(n):
        d, _ = _unit(_sub(_row(p, i + 1), _row(p, i)))
        fallback = _matvec(prev, _matvec(_mat(frames, i), _row(refs, i)))
        r = _matmul(_minimal_rotation(_matvec(prev, _row(dirs, i)), d, fallback), prev)
        if twist[i] != 0.0:
            r = _matmul(_axis_angle(d, twist[i]), r)
        _put_mat(out, i, r)
        prev = r
    out[n] = out[n - 1]
    return out


@kernel
def directions(p: np.ndarray) -> np.ndarray:
    """Unit bone directions of joint positions, by the formula every pass uses.

    A chain's rest directions come from here, so a bone at rest gives bit-identical
    vectors inside the passes and exactly the identity rotation.

    Parameters
    ----------
    p : (n+1, 3) ndarray
        Joint positions.

    Returns
    -------
    (n, 3) ndarray
        ``(p[i+1] − p[i]) / |p[i+1] − p[i]|`` (zero for coinciding joints).

    Examples
    --------
    >>> directions(np.array([[0.0, 0, 0], [0.0, 2, 0], [3.0, 2, 4]])).tolist()
    [[0.0, 1.0, 0.0], [0.6, 0.0, 0.8]]
    """
    n = p.shape[0] - 1
    out = np.empty((n, 3))
    for i in range(n):
        d, _ = _unit(_sub(_row(p, i + 1), _row(p, i)))
        _put(out, i, d)
    return out


@kernel
def on_target_line(p: np.ndarray, root: np.ndarray, t: np.ndarray, length: float, tol: float, a: np.ndarray) -> bool:
    """Whether a straight chain lies on its target's line, short of full reach (FABRIK's stuck case).

    The line runs from ``root`` toward ``t`` (toward the end effector, or along the first
    bone, when the target sits on the root). FABRIK never leaves it; :class:`ik.Chain`
    then tilts the bones.

    Parameters
    ----------
    p : (n+1, 3) ndarray
        Joint positions.
    root, t : (3,) ndarray
        The root's pin and the target.
    length : float
        The chain's length.
    tol : float
        The solve's tolerance: a target within it of full reach is not stuck.
    a : (3,) ndarray
        Receives the line's unit direction.

    Returns
    -------
    bool
        True when every joint is within 1e-9 of the length off the line and the target is
        closer than full reach.

    Examples
    --------
    >>> a = np.empty(3)
    >>> p = np.arange(3.0)[:, None] * [0.0, 1.0, 0.0]
    >>> on_target_line(p, np.zeros(3), np.array([0.0, 1.0, 0.0]), 2.0, 0.0, a), a.tolist()
    (True, [0.0, 1.0, 0.0])
    """
    n = p.shape[0] - 1
    r = (root[0], root[1], root[2])
    d, dist = _unit(_sub((t[0], t[1], t[2]), r))
    if dist < 1e-12 * length:
        d, norm = _unit(_sub(_row(p, n), r))
        if norm < 1e-12 * length:
            d, _ = _unit(_sub(_row(p, 1), _row(p, 0)))
    a[0], a[1], a[2] = d
    if dist >= length - tol:
        return False
    for k in range(n + 1):
        q = _sub(_row(p, k), r)
        off = _axpy(-_dot(q, d), d, q)
        if max(abs(off[0]), abs(off[1]), abs(off[2])) > 1e-9 * length:
            return False
    return True
