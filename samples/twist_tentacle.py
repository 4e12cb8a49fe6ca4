"""A twisted tentacle beside an untwisted one, on the same IK pose.

    python samples/twist_tentacle.py [--png DIR] [--glb DIR]

Both rigs bend the same tentacle to the same target; the second one's chain has
``twist = { start = 0, end = 270 }``: its path's frames turn about the chain's tangent by
270°·u (u the chain parameter, root → tip, right-handed about the tangent pointing to the
tip), and the tip joint turns with the path's end. The sample prints the twist it measures on
the mesh at a few parameters, in the posed path's frames, against the formula. Then it rolls
the tip of a third rig through two full turns with an ``orientation = "track"`` rotation
track and ``twist = { target = "tip" }`` and prints the largest frame-to-frame change of the
roll, which stays the track's own step. With ``--png`` a picture of the two tentacles is
rendered, the untwisted tentacle above the twisted one (half light, half dark around its
girth, so the twist shows; needs OpenGL: Mesa's EGL or a display);
with ``--glb`` the rolling take is written as a morph-target animation.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from rigkit.algebra import Motor
from rigkit.rig import Rig, RigSpec, TrackSpec, TwistSpec
from rigkit.shapes import skinned_tentacle

#: the bend both tentacles are posed to
TARGET = np.array([1.7, 0.6, 0.1])


def tentacle_rig(**chain: object) -> Rig:
    return Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=5, **chain))


def twist_error(plain: Rig, pose_plain, pose_twisted, twist: TwistSpec, u: float) -> float:
    """How far (degrees) the turn about the posed path's tangent between the two meshes is from
    the formula, at the vertices near parameter u (each against the formula at its own u)."""
    b = plain.bindings[0]
    near = np.flatnonzero((np.abs(b.u - u) < 0.02) & (b.share == 1.0))
    frames = b.base * Motor.exp(b.basis(b.u[near]) @ pose_plain.chains[0].key_logs)  # S(u) per vertex
    a = frames.inv().apply(pose_plain.positions[b.region][near])
    t = frames.inv().apply(pose_twisted.positions[b.region][near])
    turn = np.arctan2(t[:, 0], t[:, 2]) - np.arctan2(a[:, 0], a[:, 2])  # about the frame's +Y
    want = np.radians(twist.start + (twist.end - twist.start) * b.u[near])
    return float(np.degrees(np.abs(np.angle(np.exp(1j * (turn - want)))).max()))


def striped() -> np.ndarray:
    """An RGBA texture, one half of the tentacle's girth light and one dark (the UVs' v runs
    around it; the tube's seam faces run v back from its last ring to 0, where more stripes
    would be squeezed into one row of faces)."""
    v = (np.arange(64)[:, None] + 0.5) / 64.0
    on = (v > 0.5).astype(float)  # the light half faces the camera
    rgb = np.where(on[..., None], [230, 200, 120], [120, 50, 80]) * np.ones((64, 8, 1))
    return np.concatenate([rgb, np.full((64, 8, 1), 255.0)], axis=2).astype(np.uint8)


def main(argv: list[str] | None = None) -> dict:
    args = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    args.add_argument("--png", metavar="DIR", help="render the two tentacles to DIR/twist_tentacle.png")
    args.add_argument("--glb", metavar="DIR", help="write the rolling take to DIR/twist_roll.glb")
    opts = args.parse_args(argv)

    twist = TwistSpec(start=0.0, end=270.0)
    plain, twisted = tentacle_rig(), tentacle_rig(twist=twist)
    a, t = plain.pose(TARGET), twisted.pose(TARGET)
    worst = 0.0
    for u in (0.2, 0.4, 0.6, 0.8):
        off = twist_error(plain, a, t, twist, u)
        worst = max(worst, off)
        print(f"u = {u:.1f}: twist {twist.start + (twist.end - twist.start) * u:6.1f}°, measured within {off:.1e}°")
    print(f"largest difference from the formula: {worst:.1e}°; tip error {t.error:.1e}")

    # two turns of the tip in 100 frames (keys 45° apart, slerped), the twist following its roll
    angles = np.radians(np.linspace(0.0, 720.0, 17))
    track = TrackSpec(
        tuple(np.linspace(0.0, 99 / 30, 17).tolist()),
        ((0.0, 0.0, 0.0),) * 17,
        "linear",
        rotations=tuple((float(np.sin(x / 2)), 0.0, 0.0, float(np.cos(x / 2))) for x in angles),
    )
    roller = tentacle_rig(orientation="track", track=track, twist=TwistSpec(target="tip"), fps=30.0)
    frames = roller.bake()
    assert frames.twists is not None
    roll = np.degrees(frames.twists[:, 0, 1])
    print(f"roll: {roll[0]:.1f}° → {roll[-1]:.1f}° over {len(roll)} frames, largest step {np.diff(roll).max():.2f}°")

    if opts.glb:
        out = Path(opts.glb)
        out.mkdir(parents=True, exist_ok=True)
        report = roller.export(out / "twist_roll.glb", frames, encoding="morph")
        print(f"wrote {report.path} ({report.bytes / 1e6:.1f} MB)")
    if opts.png:
        from rigkit.viewer.offscreen import Snapshot, render_png

        out = Path(opts.png)
        out.mkdir(parents=True, exist_ok=True)
        shift = np.array([0.0, 1.4, 0.0])  # the untwisted one above, the twisted one below
        n, rest = plain.character.n_vertices, plain.rest_positions
        snap = Snapshot(
            faces=np.concatenate([plain.faces, plain.faces + n]),
            positions=np.concatenate([a.positions + shift, t.positions]),
            normals=np.concatenate([a.normals, t.normals]),
            uvs=np.concatenate([plain.uvs, plain.uvs]),
            texture=striped(),
            rest_positions=np.concatenate([rest + shift, rest]),  # the camera looks broadside at them
        )
        render_png(snap, out / "twist_tentacle.png", (960, 540), skeleton=False)
        print(f"wrote {out / 'twist_tentacle.png'}")
    return {"worst": worst, "roll": float(roll[-1]), "step": float(np.diff(roll).max())}


if __name__ == "__main__":
    main()
