"""``rigkit.rig.limbs`` and ``rigkit init`` on the real development characters and the default one.

The real characters live in ``../shared/models`` beside the repository: without that folder
these tests skip (locally) or fail (``RIGKIT_REQUIRE_TOOLS=1``). Expectations are checked
against facts read independently of the classifier: joint names where the file has them,
and for the unnamed skeletons the mesh itself (which way the toes stick out).
"""

from __future__ import annotations

import doctest
import math
import re
import tomllib
from functools import cache
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

import rigkit
import rigkit.rig.limbs as limbs_module
from rigkit.cli.main import main
from rigkit.errors import RigError
from rigkit.gltf import load_character
from rigkit.rig.limbs import body_frame, candidate_chains, find_limbs, limb_chain, moved_vertices, starter_rig_toml
from rigkit.rig.spec import max_keys
from rigkit.rig.track import Track
from support.tooling import missing

MODELS = Path(__file__).resolve().parents[1] / ".." / "shared" / "models"
SKINNED = ["CesiumMan.glb", "Fox.glb", "RiggedFigure.glb", "RiggedSimple.glb", "SimpleSkin.gltf"]
ALL = [*SKINNED, "default"]


def _model(name: str) -> Path:
    if not MODELS.is_dir():
        missing(f"the development characters in {MODELS}")
    return MODELS / name


@cache
def _character(name: str) -> rigkit.Character:
    return rigkit.default_character() if name == "default" else load_character(_model(name))


@pytest.fixture(params=ALL)
def character(request) -> rigkit.Character:
    return _character(request.param)


def _working(name: str) -> bool:
    return name != "SimpleSkin.gltf"  # its two joints coincide (checked below)


# --- candidate chains ----------------------------------------------------------------------


def test_candidates_are_runs_down_the_skeleton(character):
    sk = character.skeleton
    n_children = np.bincount(sk.parents[sk.parents >= 0], minlength=len(sk))
    W = character.dense_weights()
    covered = set()
    for c in candidate_chains(character):
        path = sk.chain(c.root, c.tip)
        assert [sk.names[j] for j in path] == list(c.joints) and len(path) >= 2
        # a run: single children inside, a leaf or a branching joint at the tip, and a root that
        # is a skeleton root, a branching joint or a branching joint's child
        assert all(n_children[j] == 1 for j in path[1:-1])
        assert n_children[path[-1]] != 1
        parent = sk.parents[path[0]]
        assert parent < 0 or n_children[path[0]] > 1 or n_children[parent] > 1
        covered.update(pairwise(path))
        # bones, length and the most keys agree with the points they are made of
        pts = sk.rest_positions[path]
        if c.end_site is not None:
            assert n_children[path[-1]] == 0
            pts = np.vstack([pts, c.end_site])
        lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        assert c.bones == len(lengths) and c.length == pytest.approx(lengths.sum(), rel=1e-12)
        assert c.max_keys == max_keys(len(c.joints) - 1)  # the spline runs along the joints
        # moved vertices: weight on a joint that one of the chain's own joints is an ancestor of
        own = path[1:] if n_children[path[0]] > 1 else path
        below = [k for k in range(len(sk)) if any(_is_ancestor_or_self(sk, j, k) for j in own)]
        expect = W[:, below].sum(axis=1) > 0
        assert c.vertices == int(expect.sum())
        np.testing.assert_array_equal(moved_vertices(character, c), expect)
        assert c.works == (c.bones >= 1 and c.vertices >= 3 and bool(np.all(lengths > 0)))
        assert (c.problem is None) == c.works
    # together the runs follow every bone of the skeleton
    assert covered == {(int(p), j) for j, p in enumerate(sk.parents) if p >= 0}


def _is_ancestor_or_self(sk, a: int, k: int) -> bool:
    while k >= 0:
        if k == a:
            return True
        k = int(sk.parents[k])
    return False


def test_end_sites_lie_beyond_the_leaf_along_its_bone(character):
    sk = character.skeleton
    for c in candidate_chains(character):
        if c.end_site is None:
            continue
        tip = sk.index(c.tip)
        p = sk.parents[tip]
        site = np.array(c.end_site)
        d = sk.rest_positions[tip] - sk.rest_positions[p]
        if np.linalg.norm(d) > 1e-9 * character.diagonal:
            # on the continued bone, as far out as the farthest vertex skinned to the tip
            d /= np.linalg.norm(d)
            off = site - sk.rest_positions[tip]
            assert np.linalg.norm(np.cross(off, d)) <= 1e-9 * character.diagonal
            w = character.dense_weights()[:, tip] > 0
            reach = (character.vertices[w] - sk.rest_positions[tip]) @ d
            assert off @ d == pytest.approx(reach.max(), rel=1e-9) and off @ d > 0


def test_simple_skin_has_one_chain_that_cannot_work_as_written():
    c = _character("SimpleSkin.gltf")
    sk = c.skeleton
    (chain,) = candidate_chains(c)
    assert chain.joints == sk.names and len(sk) == 2
    # its two joints sit at the same point, so the first bone has no length
    assert np.allclose(*sk.rest_positions)
    assert not chain.works and "zero length" in chain.problem
    assert find_limbs(c) == []
    with pytest.raises(RigError, match="zero length"):
        starter_rig_toml(c, "SimpleSkin.gltf")


def test_rigged_simple_is_one_chain():
    c = _character("RiggedSimple.glb")
    (chain,) = candidate_chains(c)
    (limb,) = find_limbs(c)
    assert chain.works and (limb.root, limb.tip) == (chain.root, chain.tip) == c.skeleton.names


# --- limbs ---------------------------------------------------------------------------------


def _toes_forward(c: rigkit.Character) -> np.ndarray:
    """The horizontal axis the toes point along, read from the mesh alone.

    The feet are the vertices within 3 % of the height of the ground; seen from the body's
    centre they reach much farther forward (toes) than backward (heels).
    """
    lo, hi = c.bounds
    feet = c.vertices[c.vertices[:, 1] <= lo[1] + 0.03 * (hi[1] - lo[1])] - c.vertices.mean(axis=0)
    axes = np.array([[1.0, 0, 0], [0, 0, 1.0]])
    s = feet @ axes.T
    lean = s.max(axis=0) + s.min(axis=0)  # > 0: the feet stick out more on the + side
    k = int(np.argmax(np.abs(lean)))
    return np.sign(lean[k]) * axes[k]


EXPECTED = {
    "CesiumMan.glb": {"left_arm", "right_arm", "left_leg", "right_leg", "neck"},
    "RiggedFigure.glb": {"left_arm", "right_arm", "left_leg", "right_leg"},
    "Fox.glb": {"tail", "neck", "front_left_leg", "front_right_leg", "hind_left_leg", "hind_right_leg"},
    "default": {"tail", "neck", "front_left_leg", "front_right_leg", "hind_left_leg", "hind_right_leg"},
}


@pytest.mark.parametrize("name", list(EXPECTED))
def test_limbs_found_and_sided(name):
    c = _character(name)
    sk = c.skeleton
    limbs = {limb.name: limb for limb in find_limbs(c)}
    assert EXPECTED[name] <= set(limbs), sorted(limbs)
    frame = body_frame(c)
    fwd, left, up = (np.array(v) for v in (frame.forward, frame.left, frame.up))
    np.testing.assert_allclose(left, np.cross(up, fwd), atol=1e-12)
    if name in ("CesiumMan.glb", "RiggedFigure.glb"):
        # unnamed joints: the mesh says which way the character faces (CesiumMan faces +X, not +Z)
        np.testing.assert_allclose(fwd, _toes_forward(c), atol=0.05)
    else:
        # the head is ahead of the tail
        head = sk.rest_positions[sk.index(limbs["neck"].tip)]
        tail = sk.rest_positions[sk.index(limbs["tail"].tip)]
        assert (head - tail) @ fwd > 0.5 * np.linalg.norm(head - tail)
    centre = np.mean(c.vertices, axis=0)
    for limb in limbs.values():
        joints = sk.chain(limb.root, limb.tip)
        words = " ".join(sk.names[j] for j in joints)
        if limb.side:
            # left is up × forward; where the joints are named, the names agree
            lateral = (sk.rest_positions[joints].mean(axis=0) - centre) @ left
            assert (lateral > 0) == (limb.side == "left"), limb
            if name == "Fox.glb":
                assert ("Left" if limb.side == "left" else "Right") in words
            if name == "default":
                assert ("_L_" if limb.side == "left" else "_R_") in words
        if name in ("Fox.glb", "default") and limb.kind in ("tail", "neck"):
            assert limb.kind in words.lower() or "head" in words.lower()
    if name == "default":
        assert (limbs["tail"].root, limbs["tail"].tip) == rigkit.creature.DEFAULT_CHAIN
    if name == "Fox.glb":
        assert "Arm" in sk.names[sk.index(limbs["front_left_leg"].root)]  # named arm, works as a leg


#: limbs whose rest pose bends their middle joint against the usual way (knees forward,
#: elbows back): a fox's elbows behind its front legs, the salamander's hind knees splayed back
BENT_BACK = {"Fox.glb": {"front_left_leg", "front_right_leg"}, "default": {"hind_left_leg", "hind_right_leg"}}


@pytest.mark.parametrize("name", ["CesiumMan.glb", "RiggedFigure.glb", "Fox.glb", "default"])
def test_poles_where_the_rest_pose_bends_else_knees_forward_and_elbows_back(name):
    c = _character(name)
    sk = c.skeleton
    fwd = np.array(body_frame(c).forward)
    for limb in find_limbs(c):
        if limb.kind not in ("arm", "leg"):
            assert limb.pole is None and limb.hinge == ()
            continue
        path = sk.chain(limb.root, limb.tip)
        (hinge,) = limb.hinge
        assert sk.index(hinge) in path[1:] or hinge == limb.tip
        pole = np.array(limb.pole)
        assert np.all(np.isfinite(pole))
        mid = sk.rest_positions[sk.index(hinge)]
        length = limb_chain(c, limb).length
        assert 0.5 * length <= np.linalg.norm(pole - mid) <= 1.5 * length
        ahead = (pole - mid) @ fwd
        usual = limb.kind == "leg"
        forward = usual != (limb.name in BENT_BACK.get(name, set()))
        if name == "CesiumMan.glb" and limb.kind == "leg":
            assert pole[0] - mid[0] > 0  # CesiumMan faces +X: the knee pole has a positive x offset
        # where the rest pose visibly bends the middle joint (off the chain's own root → tip
        # line), the pole is on that side: the default salamander's front knees bend out and
        # up, a hair backward; else knees forward, elbows back
        root, end = sk.rest_positions[path[0]], sk.rest_positions[path[-1]]
        axis = (end - root) / np.linalg.norm(end - root)
        bulge = (mid - root) - ((mid - root) @ axis) * axis
        if np.linalg.norm(bulge) > 0.01 * length:
            side = (pole - mid) - ((pole - mid) @ axis) * axis
            assert bulge @ side > 0.99 * np.linalg.norm(bulge) * np.linalg.norm(side), limb
            if abs(bulge @ fwd) > 0.5 * np.linalg.norm(bulge):  # bent mostly forward or back
                assert ahead > 0 if forward else ahead < 0, limb
        else:
            assert ahead > 0 if forward else ahead < 0, limb


# --- the starter rig file ------------------------------------------------------------------


@pytest.mark.parametrize("name", [n for n in ALL if _working(n)])
def test_starter_rig_parses_and_every_key_is_within_reach(name):
    c = _character(name)
    sk = c.skeleton
    doc = tomllib.loads(starter_rig_toml(c, "the model.glb"))
    assert doc["rigkit_rig"] == 2 and doc["character"] == "the model.glb"
    assert set(doc) == {"rigkit_rig", "character", "ik", "chain", "bake"}
    assert doc["ik"]["tolerance"] > 0 and doc["bake"]["fps"] > 0
    names = [ch["name"] for ch in doc["chain"]]
    assert len(names) == len(set(names)) == len(find_limbs(c)) >= 1
    limbs = {limb.name: limb for limb in find_limbs(c)}
    for ch in doc["chain"]:
        path = sk.chain(ch["root"], ch["tip"])  # raises unless root is an ancestor of tip
        assert len(path) >= 2
        cand = limb_chain(c, limbs[ch["name"]])
        assert cand.works and 2 <= ch["keys"] <= max_keys(len(cand.joints) - 1) and 1 <= ch["degree"] < ch["keys"]
        for joint in ch.get("hinge", []):
            assert sk.index(joint) in path
        if "pole" in ch:
            assert len(ch["pole"]) == 3 and all(math.isfinite(x) for x in ch["pole"])
        track = ch["track"]
        one_bone = cand.bones == 1 and cand.end_site is None
        assert track["interpolation"] == ("swing" if one_bone else "cubic")
        # a chain hanging below another starter chain's joints moves its targets with it
        above, j = set(), sk.parents[path[0]]
        while j >= 0:
            above.add(int(j))
            j = sk.parents[j]
        others = (sk.chain(o["root"], o["tip"]) for o in doc["chain"] if o is not ch)
        assert track["space"] == ("carried" if any(above & set(p) for p in others) else "offset")
        times, offsets = np.array(track["times"]), np.array(track["targets"], dtype=float)
        assert offsets.shape == (len(times), 3) and np.all(np.diff(times) > 0)
        assert 2.0 <= times[-1] - times[0] <= 4.0
        root = sk.rest_positions[path[0]]
        effector = np.array(cand.end_site) if cand.end_site is not None else sk.rest_positions[path[-1]]
        reach = np.linalg.norm(effector + offsets - root, axis=1)
        away = np.linalg.norm(offsets, axis=1)
        assert away[0] == away[-1] == 0  # starts and ends at rest
        # inside the chain's reach; a single bone only swings, at its own length
        bound = 0.96 * cand.length if cand.bones > 1 else cand.length * 1.002  # (offsets written to 5 digits)
        assert np.all(reach[away > 0] <= bound), (ch["name"], reach / cand.length)
        assert away.max() >= 0.15 * cand.length  # bends well away from rest
        if one_bone:  # and between the keys too: the swing stays on the bone's sphere
            swing = Track(times, effector + offsets, "swing", center=root)
            along = np.linalg.norm(swing.at(np.linspace(times[0], times[-1], 601)) - root, axis=1)
            np.testing.assert_allclose(along, cand.length, rtol=2e-3)


@pytest.mark.parametrize("name", ["CesiumMan.glb", "RiggedFigure.glb", "Fox.glb"])
def test_baked_starter_rig_reaches_every_target(name):
    """Every chain of a baked starter rig stays within its IK tolerance in every frame.

    One-bone spines and necks swing on their bone's sphere; necks, arms and a fox's front legs
    hang below the spine and are carried with it (a world target would be left behind by the
    arching spine, out of reach); a fox's front legs bend their elbows back, as at rest.
    """
    from rigkit.cli.bake import missed_frames
    from rigkit.rig import Rig, RigSpec

    c = _character(name)
    spec = RigSpec.from_toml(starter_rig_toml(c, None))
    spaces = {ch.name: ch.track.space for ch in spec.chains if ch.track is not None}
    assert "carried" in spaces.values() and "offset" in spaces.values()
    rig = Rig(c, spec)
    frames = rig.bake(fps=10)
    assert missed_frames(rig, frames) == []


def test_docstring_examples_run():
    result = doctest.testmod(limbs_module, optionflags=doctest.ELLIPSIS)
    assert result.attempted >= 6 and result.failed == 0


# --- the commands --------------------------------------------------------------------------


def test_init_writes_a_rig_beside_another_folder(tmp_path, capsys):
    src = _model("CesiumMan.glb")
    out = tmp_path / "rigs" / "cesium.toml"
    out.parent.mkdir()
    assert main(["init", str(src), "--out", str(out)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    doc = tomllib.loads(out.read_text())
    assert len(lines) == len(doc["chain"]) + 2 and str(out) in lines[-2]
    for line, ch in zip(lines[:-2], doc["chain"], strict=True):
        assert line.split()[0] == ch["name"] and f"{ch['root']} → {ch['tip']}" in line
    # a rig file names only a character inside its own folder (like a glTF URI): this one is
    # elsewhere, so the rig names none and the note says to give it on the command line
    assert "character" not in doc
    assert lines[-1].startswith("note: ") and f"rigkit bake {src} --rig {out}" in lines[-1]
    # an existing file is kept unless --force; --force replaces it
    out.write_text("mine")
    assert main(["init", str(src), "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err and out.read_text() == "mine"
    assert main(["init", str(src), "--out", str(out), "--force"]) == 0
    assert tomllib.loads(out.read_text()) == doc


def test_init_refuses_to_write_over_its_input_or_without_chains(tmp_path, capsys):
    copy = tmp_path / "model.glb"
    copy.write_bytes(_model("RiggedSimple.glb").read_bytes())
    before = copy.read_bytes()
    assert main(["init", str(copy), "--out", str(copy), "--force"]) == 2
    assert "model.glb" in capsys.readouterr().err and copy.read_bytes() == before
    out = tmp_path / "simple.toml"
    assert main(["init", str(_model("SimpleSkin.gltf")), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "SimpleSkin.gltf" in err and "zero length" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.glb"]


@pytest.mark.parametrize("name", SKINNED)
def test_info_lists_chains_and_pieces(name, capsys):
    c = _character(name)
    assert main(["info", str(_model(name))]) == 0
    text = capsys.readouterr().out
    assert "\nchains (" in text and "mesh pieces:" in text
    for ch in candidate_chains(c):
        assert f"{ch.root} → {ch.tip}" in text
    for limb in find_limbs(c):
        assert any(row.split()[:1] == [limb.name] for row in text.splitlines())
    if not _working(name):
        assert "no: bone" in text


@pytest.mark.parametrize("name", ["Fox.glb", "default"])
def test_every_commented_option_of_a_starter_rig_loads_uncommented(name):
    """The starter's commented lines (deformer, cone, stretch, twist …) are settings that work as written."""
    from rigkit.rig import Rig, RigSpec

    c = _character(name)
    text = starter_rig_toml(c, None)
    options = re.compile(r"^# (\w+ = .*)$", re.M)
    assert {"deformer", "cone", "stretch", "twist"} <= {m.split(" ")[0] for m in options.findall(text)}
    spec = RigSpec.from_toml(options.sub(r"\1", text))
    assert all(ch.stretch is not None and ch.twist is not None for ch in spec.chains)
    assert len(Rig(c, spec).chain_names) == len(find_limbs(c))
