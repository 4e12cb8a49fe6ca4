"""The pure-Python FABRIK that ik's compiled passes replaced, kept as the tests' reference.

The same algorithm as ``ik.fabrik`` (backward and forward passes, joint limits projected in
the forward pass and honoured in reverse in the backward pass, the parent twist that turns a
hinge plane, the closing step, the pole), written on plain float tuples the way rigkit
0.x ran it, before the solve loop was compiled. The numpy set-up steps (the straight chain
beyond reach, the unstick tilt) are not part of what was compiled and are shared with the
chain. Only the tests import this.
"""

from __future__ import annotations

import math

import numpy as np

import ik
from ik.frames import perpendicular_axis

I3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def vunit(a):
    n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    if n == 0.0:
        return (0.0, 0.0, 0.0), 0.0
    return (a[0] / n, a[1] / n, a[2] / n), n


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def axpy(s, x, y):
    return (y[0] + s * x[0], y[1] + s * x[1], y[2] + s * x[2])


def matvec(m, v):
    return tuple(r[0] * v[0] + r[1] * v[1] + r[2] * v[2] for r in m)


def tmatvec(m, v):
    return tuple(m[0][j] * v[0] + m[1][j] * v[1] + m[2][j] * v[2] for j in range(3))


def matmul(a, b):
    return tuple(tuple(r[0] * b[0][j] + r[1] * b[1][j] + r[2] * b[2][j] for j in range(3)) for r in a)


def minimal_rotation(a, b, f):
    c = dot(a, b)
    if 1.0 + c < 1e-9:
        return tuple(tuple(2.0 * f[i] * f[j] - (1.0 if i == j else 0.0) for j in range(3)) for i in range(3))
    x, y, z = cross(a, b)
    k = 1.0 / (1.0 + c)
    vv = x * x + y * y + z * z
    return (
        (1.0 + k * (x * x - vv), -z + k * x * y, y + k * x * z),
        (z + k * y * x, 1.0 + k * (y * y - vv), -x + k * y * z),
        (-y + k * z * x, x + k * z * y, 1.0 + k * (z * z - vv)),
    )


def axis_angle(axis, angle):
    if angle == 0.0:
        return I3
    s, c1 = math.sin(angle), 1.0 - math.cos(angle)
    x, y, z = axis
    return (
        (1.0 - c1 * (y * y + z * z), -s * z + c1 * x * y, s * y + c1 * x * z),
        (s * z + c1 * y * x, 1.0 - c1 * (x * x + z * z), -s * x + c1 * y * z),
        (-s * y + c1 * z * x, s * x + c1 * z * y, 1.0 - c1 * (x * x + y * y)),
    )


def wrap(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def clamp_angle(angle, limits):
    angle = wrap(angle)
    if limits is None:
        return angle
    lo, hi = limits
    if lo <= angle <= hi:
        return angle
    return lo if abs(wrap(lo - angle)) <= abs(wrap(angle - hi)) else hi


def project(c, u, u0, ref):
    """A constraint's projection of a local direction (BallSocket cone, Hinge, or free)."""
    if isinstance(c, ik.Hinge):
        theta = clamp_angle(math.atan2(dot(u, cross(ref, u0)), dot(u, u0)), c.limits)
        return axpy(math.sin(theta), cross(ref, u0), tuple(math.cos(theta) * x for x in u0))
    if c is None or getattr(c, "half_angles", None) is None:
        return tuple(u)
    a, b = c.half_angles
    cu = dot(u, u0)
    w, s = vunit(axpy(-cu, u0, u))
    if s <= 1e-15:
        w = ref
    theta = math.atan2(s, cu)
    x, y = theta * dot(w, ref), theta * dot(w, cross(u0, ref))
    k = math.sqrt((x / a) ** 2 + (y / b) ** 2)
    if k <= 1.0:
        return tuple(u)
    t = theta / k
    return axpy(math.sin(t), w, tuple(math.cos(t) * x for x in u0))


def follow(points, anchor, first, steps, lengths, rest_dirs, away):
    qx, qy, qz = anchor
    old = points[first]
    points[first] = (qx, qy, qz)
    for j, b in steps:
        p = points[j]
        dx, dy, dz = p[0] - qx, p[1] - qy, p[2] - qz
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        if d == 0.0:
            dx, dy, dz = p[0] - old[0], p[1] - old[1], p[2] - old[2]
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            if d == 0.0:
                r = rest_dirs[b]
                dx, dy, dz = away * r[0], away * r[1], away * r[2]
                d = 1.0
        k = lengths[b] / d
        qx, qy, qz = qx + k * dx, qy + k * dy, qz + k * dz
        old = p
        points[j] = (qx, qy, qz)


def distance(p, q):
    return math.sqrt((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2)


def close_last_two(points, target, lengths):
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
    points[n - 1] = (a[0] + x * ux + r * wx, a[1] + x * uy + r * wy, a[2] + x * uz + r * wz)
    points[n] = tuple(float(c) for c in target)
    return True


class Reference:
    """One chain's data as tuples, and the pure-Python passes and solve on it."""

    def __init__(self, chain: ik.Chain) -> None:
        self.chain = chain
        self.n = chain.n_bones
        self.L = chain.lengths.tolist()
        rest = [tuple(q) for q in chain.positions.tolist()]
        self.dirs = [vunit(sub(rest[i + 1], rest[i]))[0] for i in range(self.n)]
        self.F = [tuple(map(tuple, f)) for f in chain.frames.tolist()]
        self.U = [tuple(u) for u in chain.rest_axes.tolist()]
        self.C = list(chain.constraints)
        refs = perpendicular_axis(chain.rest_axes)
        for i, c in enumerate(self.C):
            if c is not None:
                refs[i] = c.reference(chain.rest_axes[i])
        self.refs = [tuple(r) for r in refs.tolist()]

    def limits_direction(self, i):
        c = self.C[i]
        return isinstance(c, ik.Hinge) or getattr(c, "half_angles", None) is not None

    def twist_limits(self, i):
        c = self.C[i]
        return None if c is None else c.twist_limits

    def backward(self, p, target):
        follow(p, target, self.n, [(i, i) for i in range(self.n - 1, -1, -1)], self.L, self.dirs, -1.0)

    def forward(self, p, root):
        follow(p, root, 0, [(i + 1, i) for i in range(self.n)], self.L, self.dirs, 1.0)

    def iterate(self, p, root, target, tol, iters, fixed_root):
        n, L = self.n, self.L
        err = distance(p[n], target)
        it = 0
        while it < iters and err > tol:
            self.backward(p, target)
            self.forward(p, root if fixed_root else p[0])
            it += 1
            new = distance(p[n], target)
            if n >= 2 and tol < new <= ik.fabrik.CLOSE_GATE * min(L[n - 2], L[n - 1]) and close_last_two(p, target, L):
                new = distance(p[n], target)
            if new >= err:
                err = new
                break
            err = new
        return err, it

    def align_parent_twist(self, i, v, untwisted_parent, d_parent, current):
        c, F, U, refs = self.C[i], self.F, self.U, self.refs
        limits = self.twist_limits(i - 1)
        a0 = matvec(untwisted_parent, matvec(F[i], refs[i]))
        a_par = dot(a0, d_parent)
        a_perp = axpy(-a_par, d_parent, a0)
        A, B, C = dot(a_perp, v), dot(cross(d_parent, a_perp), v), a_par * dot(d_parent, v)
        R = math.hypot(A, B)
        candidates = [current]
        if R > 1e-12:
            phi = math.atan2(B, A)
            ratio = -C / R
            if abs(ratio) <= 1.0:
                delta = math.acos(ratio)
                candidates += [phi + delta, phi - delta]
            else:
                candidates.append(phi + math.pi if C > 0 else phi)
        best, best_key = current, None
        for tau in candidates:
            tau = clamp_angle(tau, limits)
            frame = matmul(matmul(axis_angle(d_parent, tau), untwisted_parent), F[i])
            u = tmatvec(frame, v)
            fit = dot(project(c, u, U[i], refs[i]), u)
            key = (-round(fit, 12), abs(wrap(tau - current)))
            if best_key is None or key < best_key:
                best, best_key = tau, key
        return best

    def forward_limited(self, p, root, twist, base):
        F, U, refs, dirs, L = self.F, self.U, self.refs, self.dirs, self.L
        prev = base
        rots = [None] * self.n
        p[0] = tuple(root)
        untwisted_prev = d_prev = ()
        for i in range(self.n):
            c = self.C[i]
            v, norm = vunit(sub(p[i + 1], p[i]))
            if norm == 0.0:
                v = matvec(prev, dirs[i])
            if isinstance(c, ik.Hinge) and i > 0 and self.twist_limits(i - 1) != (0.0, 0.0):
                twist[i - 1] = self.align_parent_twist(i, v, untwisted_prev, d_prev, twist[i - 1])
                prev = rots[i - 1] = matmul(axis_angle(d_prev, twist[i - 1]), untwisted_prev)
            frame = matmul(prev, F[i])
            d, _ = vunit(matvec(frame, project(c, tmatvec(frame, v), U[i], refs[i])))
            p[i + 1] = axpy(L[i], d, p[i])
            untwisted = matmul(minimal_rotation(matvec(prev, dirs[i]), d, matvec(frame, refs[i])), prev)
            twist[i] = clamp_angle(twist[i], self.twist_limits(i))
            prev = rots[i] = matmul(axis_angle(d, twist[i]), untwisted)
            untwisted_prev, d_prev = untwisted, d
        return rots

    def backward_limited(self, p, target, rots):
        n, F, U, refs, L = self.n, self.F, self.U, self.refs, self.L
        old = list(p)
        p[n] = tuple(target)
        for i in range(n - 1, -1, -1):
            b_old, _ = vunit(sub(old[i + 1], old[i]))
            b, norm = vunit(sub(p[i + 1], old[i]))
            if norm == 0.0:
                b = b_old
            if i + 1 < n and self.limits_direction(i + 1):
                c = self.C[i + 1]
                turn = minimal_rotation(b_old, b, matvec(rots[i], matvec(F[i], refs[i])))
                frame = matmul(matmul(turn, rots[i]), F[i + 1])
                w, _ = vunit(sub(p[i + 2], p[i + 1]))
                allowed, _ = vunit(matvec(frame, project(c, tmatvec(frame, w), U[i + 1], refs[i + 1])))
                if dot(allowed, w) < 1.0 - 1e-15:
                    b = matvec(minimal_rotation(allowed, w, matvec(frame, refs[i + 1])), b)
            p[i] = axpy(-L[i], b, p[i + 1])

    def turn_to_pole(self, p, root, pole, angle=0.0):
        length = self.chain.length
        a, norm = vunit(sub(p[-1], root))
        if norm < 1e-12 * length or len(p) < 3:
            return p
        inner = [sub(q, root) for q in p[1:-1]]
        off = (0.0, 0.0, 0.0)
        for q in inner:
            off = axpy(1.0, axpy(-dot(q, a), a, q), off)
        pr = sub(pole, root)
        want = axpy(-dot(pr, a), a, pr)
        if math.sqrt(dot(off, off)) < 1e-12 * length or math.sqrt(dot(want, want)) < 1e-12 * length:
            return p
        rot = axis_angle(a, math.atan2(dot(cross(off, want), a), dot(off, want)) + angle)
        return [p[0], *(axpy(1.0, matvec(rot, q), root) for q in inner), p[-1]]

    def solve(self, target, *, tolerance=None, max_iterations=100, pole=None, pole_angle=0.0, fixed_root=True):
        """The old ``Chain.solve`` from rest (root at the rest root, no base): (positions, twist, iterations)."""
        chain, n, L = self.chain, self.n, self.L
        t = tuple(float(x) for x in target)
        tol = chain.length * 1e-6 if tolerance is None else tolerance
        root = tuple(chain.positions[0].tolist())
        rt, tn = np.array(root), np.array(t)
        pole_a = None if pole is None else np.asarray(pole, dtype=float)
        if chain.free and pole is None:
            if fixed_root and distance(root, t) >= chain.length - tol:
                return chain._straight(rt, tn), np.zeros(n), 0
            p = [tuple(q) for q in chain.positions.tolist()]
            self.forward(p, root)
            if fixed_root:
                p = [tuple(q) for q in chain._unstick(np.array(p), rt, tn, None, None).tolist()]
            _, it = self.iterate(p, root, t, tol, max_iterations, fixed_root)
            return np.array(p), np.zeros(n), it
        tw = [0.0] * n
        start = chain.positions
        if fixed_root and distance(root, t) >= chain.length - tol:
            start = chain._straight(rt, tn)
        p = [tuple(q) for q in start.tolist()]
        rots = self.forward_limited(p, root, tw, I3)
        if fixed_root:
            p = [tuple(q) for q in chain._unstick(np.array(p), rt, tn, pole_a, None, tol).tolist()]
            rots = self.forward_limited(p, root, tw, I3)
        err = distance(p[-1], t)
        best, since_best, it = err, 0, 0
        best_pose = (list(p), list(tw))
        reverse = any(self.limits_direction(i) for i in range(1, n))
        gate = ik.fabrik.CLOSE_GATE * min(L[n - 2], L[n - 1]) if n >= 2 else 0.0
        while it < max_iterations and err > tol:
            if pole is not None:
                p = self.turn_to_pole(p, root if fixed_root else p[0], tuple(pole_a.tolist()), pole_angle)
            if reverse:
                self.backward_limited(p, t, rots)
            else:
                self.backward(p, t)
            rots = self.forward_limited(p, root if fixed_root else p[0], tw, I3)
            it += 1
            err = distance(p[-1], t)
            if n >= 2 and tol < err <= gate:
                trial, tw_trial = list(p), list(tw)
                if close_last_two(trial, t, L):
                    rots_trial = self.forward_limited(trial, root if fixed_root else trial[0], tw_trial, I3)
                    err_trial = distance(trial[-1], t)
                    if err_trial < err:
                        p, tw[:], rots, err = trial, tw_trial, rots_trial, err_trial
            if err < best * (1.0 - 1e-9):
                best, since_best, best_pose = err, 0, (list(p), list(tw))
            else:
                since_best += 1
                if since_best >= 20:
                    break
        if best < err:
            (p, tw), err = best_pose, best
        if pole is not None and n >= 2:  # the last turn onto the pole, kept when the limits and reach allow
            trial = self.turn_to_pole(list(p), root if fixed_root else p[0], tuple(pole_a.tolist()), pole_angle)
            tw_trial = list(tw)
            self.forward_limited(trial, root if fixed_root else trial[0], tw_trial, I3)
            if distance(trial[-1], t) <= max(err, tol):
                p, tw = trial, tw_trial
        return np.array(p), np.array(tw), it
