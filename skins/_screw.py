"""The deformers' inner loop: blend per-vertex bivectors and apply their exponentials.

`rigkit.motor.exp_apply` builds each motor's eight components and then applies the
sandwich. A deformer only needs the moved point, and the composition collapses. With
ã = (b23, b31, b12) (minus half the rotation vector), v = (b1∞, b2∞, b3∞), θ = |ã|:

    p' = p + α u + g (ã × u) + β ã,      u = v + ã × p,
    α = −2 cos θ sinc θ,  g = 2 sinc² θ,  β = −2 (ã·v) (1 − cos θ sinc θ) / θ².

This is Rodrigues' formula for the rotation by 2θ plus the screw's translation
t = α v + β ã + g (ã × v) (from the dual-quaternion exponential, DESIGN.md §1), regrouped.
A pure translation (ã = 0) gives p' = p − 2v exactly. The last factor of β cancels for
small θ and is replaced by its Taylor polynomial there.

Arrays are component-major ((6, V) bivectors, (3, V) points) and processed in slabs that
stay in cache; the working precision is the dtype of the points (float64, or float32 for
display-rate skinning).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

CHUNK = 8192

# Below this half-angle (1 − cos θ sinc θ)/θ² uses its series 2/3 − 2θ²/15 + 4θ⁴/315 − θ⁶/1417.5
# (truncation ~ 2.6e-5 θ⁸) instead of the cancelling quotient (error ~ eps/θ²).
_SERIES_BELOW = {np.dtype(np.float64): 0.1, np.dtype(np.float32): 0.5}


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
    thresh = dt.type(_SERIES_BELOW[dt])
    two = dt.type(2.0)
    for start in range(0, n_all, CHUNK):
        sl = slice(start, min(start + CHUNK, n_all))
        b = blend(sl)
        px, py, pz = points_t[:, sl]
        ax, ay, az = b[2], b[1], b[0]
        x2 = ax * ax
        x2 += ay * ay
        x2 += az * az
        th = np.sqrt(x2)
        c = np.cos(th)
        # sinc θ: θ is 0 exactly where the blend is a pure translation (rest pose, handles)
        sc = np.sin(th)
        zero = th == 0
        th[zero] = 1
        sc /= th
        sc[zero] = 1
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
            f /= x2 + zero  # x2 = 0 only where the series below takes over
            small = np.flatnonzero(th < thresh)  # (θ = 0 has ã·v = 0: no term)
            if small.size:
                s2 = x2[small]
                f[small] = 2 / 3 + s2 * (-2 / 15 + s2 * (4 / 315 - s2 * (1 / 1417.5)))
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
