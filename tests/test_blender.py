"""Blender plays what rigkit writes, and what the characters ship with, as rigkit says.

Blender (``tools/blender/play.py``, see :mod:`support.blender`) is a third glTF player: its
importer turns the file into shape keys, an armature with its own actions and an armature
modifier, and its depsgraph evaluates them; none of it is shared with rigkit, three.js or
``support.gltf_eval``. Checked:

- rigkit's ``morph`` and ``skin+morph`` exports of every development character's starter
  rig, and of the default character's demo take, play the baked frames to 1e-5 of the
  bounding-box diagonal; ``skin`` plays them within the error the export reports;
- the take is the animation Blender makes active, and the character's own clips come with it
  and play as the independent evaluator plays them in the original file;
- at rest, Blender shows the vertices rigkit loads, in the file's order;
- a character as Blender's exporter writes it (other node names, an armature hierarchy,
  vertices split where Blender splits them) gets a starter rig whose every chain reaches its
  targets, and its morph export plays in Blender as baked.
"""

from __future__ import annotations

import functools
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

from rigkit.cli import main
from rigkit.gltf.load import load_character
from rigkit.rig import Frames, Rig, RigSpec, default_rig
from support.blender import play, reexport, require_blender, rigify_human
from support.gltf_eval import Scene, unit_weight_vertices
from support.models import load_model, model_path
from support.players import check_plays_as_baked

#: the development characters with a starter rig (SimpleSkin has none: its bones have no length)
CHARACTERS = ("CesiumMan.glb", "Fox.glb", "RiggedFigure.glb", "RiggedSimple.glb")


#: (character, encoding): every exact encoding and the skin on each starter rig; the built-in
#: character has no file of its own for skin+morph to correct
CASES = [(c, e) for c in CHARACTERS for e in ("morph", "skin", "skin+morph")]
CASES += [("default", "morph"), ("default", "skin")]


@functools.cache
def _baked(name: str) -> tuple[Rig, Frames]:
    # every chain of a starter rig on its starter track
    rig = default_rig(0.4) if name == "default" else Rig(load_model(name), _starter(name))
    return rig, rig.bake(fps=8)


@pytest.mark.parametrize(("name", "encoding"), CASES)
def test_blender_plays_rigkits_exports_as_baked(name, encoding, tmp_path):
    require_blender()
    rig, frames = _baked(name)
    out = tmp_path / f"{encoding}.glb"
    report = rig.export(out, frames, encoding=encoding)
    played = play(out, frames.times)
    own = 0 if name == "default" else len(Scene(model_path(name)).g.animations or [])
    assert len({c["name"].split("_")[0] for c in played.clips}) == 1 + own  # the take and the character's clips
    np.testing.assert_allclose(played.rest, rig.character.vertices, rtol=0, atol=1e-6 * rig.character.diagonal)
    check_plays_as_baked(played.positions, frames, rig, encoding, report, f"Blender, {name}")


@pytest.mark.parametrize(("name", "clip"), [("CesiumMan.glb", 0), ("Fox.glb", 1)])
def test_the_characters_own_clips_play_in_blender_from_rigkits_export(name, clip, tmp_path):
    """An export keeps the character's clips; Blender plays them as the evaluator plays the original."""
    require_blender()
    rig_file = tmp_path / "rig.toml"
    assert main(["init", str(model_path(name)), "--out", str(rig_file)]) == 0
    rig = Rig(load_model(name), RigSpec.load(rig_file))
    out = tmp_path / "take.glb"
    rig.export(out, rig.bake(fps=4), encoding="skin")
    source, exported = Scene(model_path(name)), Scene(out)
    anim = source.g.animations[clip]
    k = 1 + clip  # the take comes first, then the character's clips in their order
    assert exported.g.animations[k].name == anim.name
    # at key times: between keys Blender blends quaternion components, where glTF slerps
    keys = np.unique(np.concatenate([source.accessor(s.input).reshape(-1) for s in anim.samplers]))
    times = keys[np.linspace(0, len(keys) - 1, 6).round().astype(int)]
    played = play(out, times, anim.name or f"Anim_{k}")  # (Blender's name for an unnamed animation)
    ref = np.stack([source.positions(t, clip) for t in times])
    # the export renormalizes stored weights that do not sum to one (CesiumMan has some),
    # which the evaluator applies as stored in the original: compare the other vertices
    keep = unit_weight_vertices(source)
    assert keep.size > 0.9 * len(ref[0])
    diag = float(np.linalg.norm(np.ptp(ref[0], axis=0)))
    gap = np.linalg.norm(played.positions[:, keep] - ref[:, keep], axis=2).max()
    assert gap <= 1e-5 * diag, (name, clip, gap / diag)
    assert np.linalg.norm(ref[2] - ref[0], axis=1).max() > 1e-2 * diag  # the clip moves the mesh


@pytest.mark.parametrize("name", ["CesiumMan.glb", "Fox.glb"])
def test_a_character_blender_exported_rigs_bakes_and_plays(name, tmp_path):
    from rigkit.cli.bake import missed_frames

    require_blender()
    src = reexport(model_path(name), tmp_path / "from-blender.glb")
    rig_file = tmp_path / "rig.toml"
    assert main(["init", str(src), "--out", str(rig_file)]) == 0
    character = load_model(name)
    rig = Rig(load_character(src), RigSpec.load(rig_file))
    assert len(rig.chain_names) == len(Rig(character, _starter(name)).chain_names) >= 6
    frames = rig.bake(fps=8)
    assert missed_frames(rig, frames) == []
    out = tmp_path / "take.glb"
    rig.export(out, frames, encoding="morph")
    played = play(out, frames.times)
    diag = rig.character.diagonal
    assert abs(diag - character.diagonal) <= 1e-6 * diag  # the same character, as Blender wrote it
    assert float(np.linalg.norm(played.positions - frames.positions, axis=2).max()) <= 1e-5 * diag


@pytest.fixture(scope="module")
def human(tmp_path_factory):
    """Blender builds each humanoid once per module: ``human("mixamo+tangents")`` (options by "+") is its file."""
    folder = tmp_path_factory.mktemp("humans")
    return functools.cache(lambda names: rigify_human(folder / f"{names}.glb", *names.split("+")))


@pytest.mark.parametrize(
    "names,neck",
    [
        ("rigify", ("spine.004", "spine.006")),
        ("mixamo", ("mixamorig:Neck", "mixamorig:HeadTop_End")),
        ("mixamo+fingers", ("mixamorig:Neck", "mixamorig:HeadTop_End")),  # arms end at the hands
    ],
)
def test_a_blender_rigged_humanoid_gets_knees_forward_elbows_back_and_a_neck(names, neck, human, tmp_path):
    """Blender's Rigify metarig, with its own names or Mixamo's (in centimetres under a 0.01
    armature), with or without fingers. Rigify's neck and head are spine.004-006, and its knee
    is forward of the hip → ankle line but behind the hip → toe one (the starter rig pointed
    its knees back); with fingers, the arms (which end where the fingers branch) were called
    plain chains and every finger an arm."""
    from rigkit.cli.bake import missed_frames

    src = human(names)
    rig_file = tmp_path / "rig.toml"
    assert main(["init", str(src), "--out", str(rig_file)]) == 0
    spec = RigSpec.load(rig_file)
    chains = {c.name: c for c in spec.chains}
    assert set(chains) == {"spine", "neck", "left_arm", "right_arm", "left_leg", "right_leg"}
    assert (chains["neck"].root, chains["neck"].tip) == neck
    character = load_character(src)
    assert 1.9 < character.bounds[1][1] - character.bounds[0][1] < 2.0  # metres, whatever the units
    sk = character.skeleton
    forward = np.array([0.0, 0.0, 1.0])  # Blender's −Y, as glTF writes it
    for side in ("left", "right"):
        leg, arm = chains[f"{side}_leg"], chains[f"{side}_arm"]
        _, shin, _ = sk.chain(leg.root, leg.tip)  # hip, knee, ankle: IK to the ankle; the foot is held
        assert leg.hinge == (sk.names[shin],) and leg.orientation == "hold"
        knee = sk.rest_positions[shin]
        elbow = sk.rest_positions[sk.names.index(arm.hinge[0])]
        assert arm.tip.endswith(("Hand", "hand.L", "hand.R"))
        assert arm.root.endswith(("Arm", "upper_arm.L", "upper_arm.R"))  # from the shoulder joint, not the clavicle
        assert (np.asarray(leg.pole) - knee) @ forward > 0.5  # knees forward
        assert (np.asarray(arm.pole) - elbow) @ forward < -0.5  # elbows back
    rig = Rig(character, spec)
    frames = rig.bake(fps=8)
    assert missed_frames(rig, frames) == []
    assert float(np.abs(frames.positions[-1] - frames.positions[0]).max()) <= 1e-9 * character.diagonal


@pytest.mark.parametrize("encoding", ["morph", "skin", "skin+morph"])
def test_a_mixamo_named_humanoids_take_plays_in_blender_and_threejs(encoding, human, tmp_path):
    """Exported onto its own skeleton (a 0.01 armature node above centimetre joints), the take
    plays as baked in both players."""
    from support.threejs import play as play_in_threejs

    src = human("mixamo")
    rig_file = tmp_path / "rig.toml"
    assert main(["init", str(src), "--out", str(rig_file)]) == 0
    rig = Rig(load_character(src), RigSpec.load(rig_file))
    frames = rig.bake(fps=4)
    out = tmp_path / "take.glb"
    report = rig.export(out, frames, encoding=encoding)
    check_plays_as_baked(play(out, frames.times).positions, frames, rig, encoding, report, "blender")
    check_plays_as_baked(play_in_threejs(out, frames.times).positions, frames, rig, encoding, report, "three.js")


@pytest.mark.parametrize("encoding", ["morph", "skin+morph"])
def test_blenders_own_tangents_are_kept_and_turn_with_the_surface(encoding, human, tmp_path):
    """A UV-unwrapped humanoid exported by Blender with its MikkTSpace tangents (what a
    normal-mapped character carries): the morph exports keep TANGENT, every target carries
    its displacements, the played tangents follow the surface within the tangent floor, and
    Blender still plays the take as baked."""
    from rigkit.geometry.tangents import deformed_tangents
    from rigkit.gltf.rewrite import TANGENT_FLOOR
    from rigkit.gltf.validator import validate
    from support.tooling import require_validator

    src = human("mixamo+tangents")
    before = Scene(src)
    prims = [p for n in before.mesh_nodes() for p in before.g.meshes[before.g.nodes[n].mesh].primitives]
    assert all(p.attributes.TANGENT is not None for p in prims)  # Blender wrote them
    rig_file = tmp_path / "rig.toml"
    assert main(["init", str(src), "--out", str(rig_file)]) == 0
    character = load_character(src)
    rig = Rig(character, RigSpec.load(rig_file))
    frames = rig.bake(fps=4)
    out = tmp_path / "take.glb"
    report = rig.export(out, frames, encoding=encoding)
    # Blender writes zero tangents where the projection left degenerate UVs: the validator's
    # errors on them are the source's, kept (the file's bytes), and the export adds none
    errors = lambda path: sorted(  # noqa: E731
        (m["code"], m["message"]) for m in validate(path, modules=require_validator()).messages if m["severity"] == 0
    )
    assert errors(out) == errors(src) and {code for code, _ in errors(src)} <= {"ACCESSOR_VECTOR3_NON_UNIT"}
    scene = Scene(out)
    base = np.concatenate([before.accessor(p.attributes.POSITION) for p in prims]).astype(np.float64)
    rest_t = np.concatenate([before.accessor(p.attributes.TANGENT)[:, :3] for p in prims]).astype(np.float64)
    given = np.linalg.norm(rest_t, axis=1) > 0.5
    assert given.mean() > 0.95
    worst = 0.0
    for k in range(len(frames.times)):
        tan = scene.directions("TANGENT", float(frames.times[k]))[given]
        want = deformed_tangents(base, character.faces, frames.positions[k], frames.normals[k], rest_t)[given]
        worst = max(worst, float(np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", tan, want), -1, 1))).max()))
    assert worst < TANGENT_FLOOR + 0.05, worst
    check_plays_as_baked(play(out, frames.times).positions, frames, rig, encoding, report, "blender")


@pytest.mark.parametrize(
    "animal,legs",
    [("wolf", ("front_thigh", "thigh")), ("horse", ("upper_arm", "thigh")), ("cat", ("upper_arm", "thigh"))],
)
def test_rigify_animals_get_four_legs_a_neck_a_tail_and_a_rig_that_builds(animal, legs, human, tmp_path, capsys):
    """Rigify's animal metarigs: toes and fingers branch from the feet, mane, breast and belly
    bones from the neck and chest. Before, the hind legs were plain chains, every toe and mane
    bone a chain (33 for the horse), the wolf's raised tail a plain chain, and the starter
    rigs of the horse and cat did not build (a belly bone's chain took the spine's only bone).
    The front legs start below the scapula (with it, FABRIK's pole turn swung it and they
    missed their step). A leg the rig cannot build on these weights would be left out with a
    note."""
    src = human(animal)
    rig_file = tmp_path / "rig.toml"
    assert main(["init", str(src), "--out", str(rig_file)]) == 0
    spec = RigSpec.load(rig_file)
    names = [c.name for c in spec.chains]
    left_out = set(re.findall(r"^note: left out (\S+):", capsys.readouterr().out, re.M))
    assert {"front_left_leg", "front_right_leg", "hind_left_leg", "hind_right_leg"} <= set(names) | left_out
    for c in spec.chains:
        if c.name.endswith("_leg"):
            assert c.root.startswith(legs[0] if c.name.startswith("front") else legs[1]), c
    assert len(names) <= 9, names  # limbs, not every toe and mane bone
    assert any(n.startswith("neck") for n in names) and "tail" in names, names
    character = load_character(src)
    sk = character.skeleton
    for c in spec.chains:  # nothing hangs below a limb's tip: toes are the foot's, ears the head's
        if c.name.endswith("_leg") or c.name in ("neck", "tail"):
            below = {sk.names[j] for j in sk.descendants(sk.names.index(c.tip))}
            assert not any(o.root in below for o in spec.chains), (c.name, below)
    from rigkit.cli.bake import missed_frames

    rig = Rig(character, spec)  # what init writes builds
    frames = rig.bake(fps=8)
    assert missed_frames(rig, frames) == []  # the front legs, from the scapula, missed by 13 %


@pytest.mark.parametrize("animal", ["bird", "shark"])
def test_any_rigify_metarigs_starter_rig_builds_and_reaches_its_targets(animal, human, tmp_path):
    """Rigify's bird (wings, a spine cut at every leg and wing: chains end to end, which the
    rig solves together and whose carried targets missed) and shark (fins, a jaw): whatever
    the limbs are called, what init writes builds, bakes and reaches every target."""
    from rigkit.cli.bake import missed_frames

    src = human(animal)
    rig_file = tmp_path / "rig.toml"
    assert main(["init", str(src), "--out", str(rig_file)]) == 0
    rig = Rig(load_character(src), RigSpec.load(rig_file))
    assert not rig.groups, [[rig.chain_names[m] for m in g.members] for g in rig.groups]  # no chains end to end
    frames = rig.bake(fps=8)
    assert missed_frames(rig, frames) == []


def _starter(name: str) -> RigSpec:
    folder = Path(tempfile.mkdtemp(prefix="rigkit-blender-rig-"))
    try:
        assert main(["init", str(model_path(name)), "--out", str(folder / "rig.toml")]) == 0
        return RigSpec.load(folder / "rig.toml")
    finally:
        shutil.rmtree(folder)
