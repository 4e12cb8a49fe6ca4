"""Pose a tube with four motor handles through surface harmonic coordinates (paper §IV, Fig. 6).

Four rings of an open tube are handles. The bottom ring stays, the others are turned and
moved by motors; every other vertex follows exp(Σ_j λ_ij log D_j). Prints the handle
rigidity, the weight properties and what truncating to 4 and 2 influences costs.

    python samples/harmonic_handles.py [--rings 81] [--sections 32]
"""

from __future__ import annotations

import argparse

import numpy as np

from rigkit import Motor
from rigkit.shapes import tube
from skins import HarmonicSkin


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rings", type=int, default=81)
    ap.add_argument("--sections", type=int, default=32)
    args = ap.parse_args(argv)
    v, f = tube(args.rings, args.sections)
    ring = [0, args.rings // 3, 2 * args.rings // 3, args.rings - 1]
    handles = [np.arange(r * args.sections, (r + 1) * args.sections) for r in ring]
    centers = np.array([[0.0, 0.0, v[h[0], 2]] for h in handles])
    rest = Motor.from_translation(centers)  # a handle's frame sits on the tube's axis
    skin = HarmonicSkin(v, f, handles, rest, k=None)
    # bend about x, increasingly, and twist the top ring about its own axis
    rel = Motor.from_rotvec(
        [[0, 0, 0], [0.35, 0, 0], [0.7, 0, 0], [1.0, 0, 0.8]],
        [[0, 0, 0], [0, -0.2, 0], [0, -0.8, -0.1], [0, -1.6, -0.4]],
    )
    posed_motors = Motor.from_translation(centers) * rel * Motor.from_translation(-centers) * rest
    posed = skin.pose(posed_motors)
    D = posed_motors * rest.inv()
    rigid = max(np.abs(posed[h] - D[j].apply(v[h])).max() for j, h in enumerate(handles))
    w = np.asarray(skin.full_weights)
    print(f"tube: {len(v)} vertices, {len(handles)} handles")
    print(f"weights: min {w.min():.3g}, max {w.max():.3g}, |row sum - 1| <= {np.abs(w.sum(1) - 1).max():.2g}")
    print(f"handle rigidity error: {rigid:.2g}")
    for k in (4, 2, 1):
        e = HarmonicSkin(v, f, handles, rest, k=k).truncation_error(posed_motors)
        print(f"truncated to k={k}: max error {e.max:.3g}, rms {e.rms:.3g}")
    top = handles[-1]
    print(f"top ring moved to z = {posed[top, 2].mean():.3f} (rest {v[top, 2].mean():.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
