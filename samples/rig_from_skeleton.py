"""Rig a skinned glTF character from its own skeleton, with a rig file, and bake it.

    python samples/rig_from_skeleton.py [WORKDIR]

Writes a small skinned tentacle (``tentacle.glb``), a rig file naming its chain
(``tentacle.rig.toml``), then loads both the way ``rigkit bake`` does and exports the
baked track (``tentacle-baked.glb``): the file's own joints animated, plus the morph
correctives that make it play the deformer's exact shape (``skin+morph``). The same from the command line:

    rigkit info tentacle.glb                       # find the chain: t0 → t6
    rigkit bake tentacle.glb --rig tentacle.rig.toml --out tentacle-baked.glb
"""

from __future__ import annotations

import sys
from pathlib import Path

from rigkit.gltf import save_character
from rigkit.rig import Rig
from rigkit.rig.spec import ChainSpec, RigSpec, TrackSpec
from rigkit.shapes import skinned_tentacle


def main(workdir: str = ".") -> Path:
    d = Path(workdir)
    d.mkdir(parents=True, exist_ok=True)
    save_character(d / "tentacle.glb", skinned_tentacle())

    tentacle = ChainSpec(
        name="tentacle",
        root="t0",
        tip="t6",  # joints of the file's skeleton
        keys=5,
        degree=3,
        deformer="spline",
        cone=35.0,
        track=TrackSpec(
            times=(0.0, 1.0, 2.0),
            space="offset",  # offsets from the tip's rest position
            targets=((0.0, 0.0, 0.0), (-0.9, 1.0, 0.3), (0.0, 0.0, 0.0)),
        ),
    )
    spec = RigSpec(chains=(tentacle,), character="tentacle.glb", fps=24.0, encoding="skin+morph")
    spec.save(d / "tentacle.rig.toml")
    print((d / "tentacle.rig.toml").read_text())

    rig = Rig.from_file(None, d / "tentacle.rig.toml")  # the character path comes from the rig file
    report = rig.export(d / "tentacle-baked.glb")
    print(
        f"{report.path}: {report.frames} frames on the file's own skeleton ({report.joints} joints "
        f"animated) with {report.targets} morph correctives, max error {report.relative_error:.1e} of the diagonal"
    )
    return Path(report.path)


if __name__ == "__main__":
    main(*sys.argv[1:])
