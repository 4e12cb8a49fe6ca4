"""three.js plays what rigkit writes, and what the characters ship with, as rigkit says.

three.js (``tools/threejs``, see :mod:`support.threejs`) is a second glTF player written by
other people: its loader, animation mixer and CPU skinning share nothing with rigkit or with
``support.gltf_eval``. Checked:

- rigkit's ``morph`` and ``skin+morph`` exports of every development character's starter
  rig play the baked frames to 1e-5 of the bounding-box diagonal; ``pca``, ``skin`` and
  compressed ``skin+morph`` play them within the error the export reports (which is
  computed from the stored values, so the two agree);
- the characters' own clips (CesiumMan's walk, the Fox's first clip) play the same in
  three.js and in the independent evaluator, before, inside and after their key range;
- at rest, three.js shows the vertices rigkit loads.
"""

from __future__ import annotations

import numpy as np
import pytest

from rigkit.cli import main
from rigkit.rig import Rig, RigSpec
from support.gltf_eval import Scene, unit_weight_vertices
from support.models import load_model, model_path
from support.players import check_plays_as_baked
from support.threejs import play, require_threejs

#: the development characters with a starter rig (SimpleSkin has none: its bones have no length)
CHARACTERS = ("CesiumMan.glb", "Fox.glb", "RiggedFigure.glb", "RiggedSimple.glb")


@pytest.fixture(scope="module", params=CHARACTERS)
def baked(request, tmp_path_factory):
    require_threejs()
    name = request.param
    out = tmp_path_factory.mktemp("rig") / "rig.toml"
    assert main(["init", str(model_path(name)), "--out", str(out)]) == 0
    rig = Rig(load_model(name), RigSpec.load(out))  # every chain moving on its starter track
    return name, rig, rig.bake(fps=8)


ENCODINGS = ("morph", "pca", "skin", "skin+morph", "skin+morph compressed", "skin+morph quantized", "pca quantized")


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_threejs_plays_rigkits_exports_as_baked(baked, encoding, tmp_path):
    name, rig, frames = baked
    out = tmp_path / f"{encoding.replace(' ', '-')}.glb"
    # pca (and compressed correctives) meet their bound with up to one target per frame
    options = {
        "max_targets": len(frames.times),
        "compress": encoding.endswith("compressed"),
        "quantize": encoding.endswith("quantized"),
    }
    report = rig.export(out, frames, encoding=encoding.split()[0], **options)
    played = play(out, frames.times)
    # the take comes first, the character's own clips follow
    assert len(played.clips) == 1 + len(Scene(model_path(name)).g.animations or [])
    assert played.clips[0]["name"] == "rigkit"
    assert played.clips[0]["duration"] == pytest.approx(frames.times[-1], abs=1e-6)
    check_plays_as_baked(played.positions, frames, rig, encoding, report, f"three.js, {name}")


@pytest.mark.parametrize(("name", "clip"), [("CesiumMan.glb", 0), ("Fox.glb", 0), ("Fox.glb", 1)])
def test_a_characters_own_clip_plays_as_the_independent_evaluator_shows_it(name, clip):
    require_threejs()
    path = model_path(name)
    scene = Scene(path)
    keep = unit_weight_vertices(scene)
    assert keep.size > 0.5 * sum(scene.g.accessors[p.attributes.POSITION].count for p in scene.g.meshes[0].primitives)
    duration = max(float(scene.accessor(s.input).max()) for s in scene.g.animations[clip].samplers)
    times = np.array([-0.25, 0.0, 0.13, 0.37, 0.5, 0.81, 1.0, 1.2]) * duration
    played = play(path, times, clip)
    assert played.clips[clip]["duration"] == pytest.approx(duration, rel=1e-6)
    ref = np.stack([scene.positions(t, clip) for t in times])
    diag = float(np.linalg.norm(np.ptp(ref[1], axis=0)))
    gap = np.linalg.norm(played.positions[:, keep] - ref[:, keep], axis=2).max()
    assert gap <= 1e-6 * diag, (name, clip, gap / diag)
    assert np.linalg.norm(ref[3] - ref[1], axis=1).max() > 1e-2 * diag  # the clip moves the mesh


@pytest.mark.parametrize("name", CHARACTERS)
def test_at_rest_threejs_shows_the_vertices_rigkit_loads(name):
    require_threejs()
    c = load_model(name)
    shown = play(model_path(name), [0.0], clip=-1).positions[0]
    assert shown.shape == c.vertices.shape
    np.testing.assert_allclose(shown, c.vertices, rtol=0, atol=1e-6 * c.diagonal)
