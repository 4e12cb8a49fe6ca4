"""The deformers' inner loop: blend per-vertex bivectors and apply their exponentials.

`rigkit.motor.exp_apply` builds each motor's eight components and then applies the
sandwich. A deformer only needs the moved point, and the composition collapses. With
ã = (b23, b31, b12) (minus half the rotation vector), v = (b1∞, b2∞, b3∞), θ = |ã|:

    p' = p + α u + g (ã × u) + β ã,      u = v + ã × p,
    α = −2 cos θ sinc θ,  g = 2 sinc² θ,  β = −2 (ã·v) (1 − cos θ sinc θ) / θ².

This is Rodrigues' formula for the rotation by 2θ plus the screw's translation
t = α v + β ã + g (ã × v) (from the dual-quaternion exponential, DESIGN.md §1), regrouped.
A pure translation (ã = 0) gives p' = p − 2v exactly. The quotient in β cancels for small θ,
but its absolute error (~eps/θ²) is multiplied by (ã·v) ã = O(θ²|v|): the result keeps an
error of order eps·|v| for every θ, so no series branch is needed.

Arrays are component-major ((6, V) bivectors, (3, V) points) and processed in slabs that
stay in cache; the working precision is the dtype of the points (float64, or float32 for
display-rate skinning).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

CHUNK = 8192

def screw_apply(blend: Callable[[slice], np.ndarray], points_t: np.ndarray,
                out: np.ndarray | None = None, *, rotate_only: bool = False) -> np.ndarray:
    """exp(B_i) applied to point i for all i; returns (V, 3).

    ``blend(sl)`` returns the bivectors of the vertices in slice ``sl`` as a (6, n) array in
    the points' dtype (computed per slab so the blend stays in cache too). ``points_t`` is
    (3, V). With ``rotate_only`` the translational components are ignored (for normals).
    """
    dt = points_t.dtype
    n_all = points_t.shape[1]
    if out is None:
        out = np.empty((n_all, 3), dtype=dt)
    tiny = dt.type(1e-30)
    two = dt.type(2.0)
    for start in range(0, n_all, CHUNK):
        sl = slice(start, min(start + CHUNK, n_all))
        b = blend(sl)
        px, py, pz = points_t[:, sl]
        ax, ay, az = b[2], b[1], b[0]
        x2 = ax * ax
        x2 += ay * ay
        x2 += az * az
        # θ + tiny: sinc(0) = sin(tiny)/tiny = 1 exactly, without a masked pass
        th = np.sqrt(x2)
        th += tiny
        c = np.cos(th)
        sc = np.sin(th)
        sc /= th
        # u = v + ã × p
        ux = ay * pz
        ux -= az * py
        uy = az * px
        uy -= ax * pz
        uz = ax * py
        uz -= ay * px
        if not rotate_only:
            vx, vy, vz = b[3], b[4], b[5]
            ux += vx
            uy += vy
            uz += vz
        # α = −2 cos θ sinc θ ; g = 2 sinc² θ
        cs = c * sc
        alpha = cs * -two
        g = sc * sc
        g *= two
        ox = alpha * ux
        oy = alpha * uy
        oz = alpha * uz
        ox += px
        oy += py
        oz += pz
        # + g (ã × u)
        t = ay * uz
        t -= az * uy
        t *= g
        ox += t
        t = az * ux
        t -= ax * uz
        t *= g
        oy += t
        t = ax * uy
        t -= ay * ux
        t *= g
        oz += t
        if not rotate_only:
            # β ã with β = −2 (ã·v) f(θ), f = (1 − cos θ sinc θ)/θ²
            f = 1 - cs
            x2 += tiny
            f /= x2
            dot = ax * vx
            dot += ay * vy
            dot += az * vz
            f *= dot
            f *= -two
            ox += f * ax
            oy += f * ay
            oz += f * az
        o = out[sl]
        o[:, 0] = ox
        o[:, 1] = oy
        o[:, 2] = oz
    return out
