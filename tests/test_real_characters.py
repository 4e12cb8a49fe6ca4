"""Real third-party characters (``../shared/models``) rigged from a ``rigkit init`` rig file.

For each character the starter rig is written by ``rigkit init`` and edited only in its
targets: the chains under test keep their starter tracks, every other chain holds its rest
target. Over every baked frame:

- copies of a seam vertex stay together (1e-9 of the bounding-box diagonal);
- no triangle edge grows past 2x or shrinks below 0.5x its rest length;
- vertices with no skin weight on a moving chain's joints or their descendants stay put;
- the limb's tip rides on its solved tip joint;
- the exports validate with 0 errors and 0 warnings.

And every starter rig, all chains moving, bakes from the command line.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from rigkit.cli import main
from rigkit.rig import Rig, RigSpec, TrackSpec
from support.models import load_model, model_path
from support.rig_checks import edge_ratios, seam_pairs, tip_lag
from support.tooling import require_validator

#: the chains each character is checked with (the rest of its starter rig holds still)
CHECKED = {
    "CesiumMan.glb": ("left_arm", "right_arm", "left_leg"),
    "RiggedFigure.glb": ("left_arm", "right_arm"),
    "Fox.glb": ("tail", "neck"),
    "RiggedSimple.glb": ("chain",),
}


def starter_rig(tmp_path, name: str) -> RigSpec:
    out = tmp_path / (name.split(".")[0] + ".rig.toml")
    assert main(["init", str(model_path(name)), "--out", str(out)]) == 0
    return RigSpec.load(out)


def hold_others(spec: RigSpec, moving: tuple[str, ...]) -> RigSpec:
    """The rig with every chain not in ``moving`` holding its rest target (only targets edited)."""
    rest = TrackSpec((0.0,), ((0.0, 0.0, 0.0),), "linear", "offset")
    chains = tuple(c if c.name in moving else dataclasses.replace(c, track=rest) for c in spec.chains)
    assert {c.name for c in spec.chains} >= set(moving)
    return dataclasses.replace(spec, chains=chains)


@pytest.fixture(scope="module", params=sorted(CHECKED))
def baked(request, tmp_path_factory):
    name = request.param
    character = load_model(name)
    spec = hold_others(starter_rig(tmp_path_factory.mktemp("rig"), name), CHECKED[name])
    rig = Rig(character, spec)
    return name, rig, rig.bake(fps=15)


def test_seam_copies_stay_together(baked):
    name, rig, frames = baked
    c = rig.character
    pairs = seam_pairs(c)
    if name != "RiggedSimple.glb":  # the others are split at UV / normal seams
        assert len(pairs) > 100
    for positions in frames.positions:
        gap = np.linalg.norm(positions[pairs[:, 0]] - positions[pairs[:, 1]], axis=1)
        assert gap.max(initial=0.0) <= 1e-9 * c.diagonal, (name, gap.max())


def test_edges_keep_their_length_within_bounds(baked):
    name, rig, frames = baked
    lo, hi = 1.0, 1.0
    for positions in frames.positions:
        a, b = edge_ratios(rig.character, positions)
        lo, hi = min(lo, a), max(hi, b)
    assert lo > 0.5 and hi < 2.0, (name, lo, hi)
    assert hi > 1.01 or lo < 0.99  # the track really bends the mesh


def test_vertices_off_the_moving_chains_stay_put(baked):
    name, rig, frames = baked
    c = rig.character
    sk = c.skeleton
    moving = set()
    for b in rig.bindings:
        if b.name in CHECKED[name]:
            for j in b.joint_ids:
                moving |= {j, *sk.descendants(j).tolist()}
    weighted = np.zeros(c.n_vertices, dtype=bool)
    for j in moving:
        weighted |= (c.joints == j).any(axis=1) & (np.where(c.joints == j, c.weights, 0.0).sum(axis=1) > 0)
    still = np.flatnonzero(~weighted)
    if name == "Fox.glb":
        assert still.size > 0.5 * c.n_vertices  # the tail and the neck leave the body alone
    for positions in frames.positions:
        np.testing.assert_allclose(positions[still], c.vertices[still], rtol=0, atol=1e-9 * c.diagonal)


def test_limb_tips_ride_on_their_solved_joints(baked):
    name, rig, frames = baked
    pose = None
    for f in range(len(frames.times)):  # every frame, warm-started as the bake was: the same poses
        pose = rig.pose(dict(zip(rig.chain_names, frames.targets[f], strict=True)), warm=pose)
        # the same poses, to the spline deformer's tabulated-path bound (its table adapts to each call)
        np.testing.assert_allclose(pose.positions, frames.positions[f], rtol=0, atol=1e-6 * rig.character.diagonal)
        for i, b in enumerate(rig.bindings):
            if b.name in CHECKED[name]:
                assert tip_lag(rig, pose, i) <= 2e-3 * b.chain.length, (name, b.name)
                assert pose.chains[i].error <= 2e-3 * b.chain.length or b.chain.n_bones == 1


@pytest.mark.parametrize("encoding", ["morph", "pca", "skin", "skin+morph"])
def test_exports_validate(baked, encoding, tmp_path):
    modules = require_validator()
    from rigkit.gltf.validator import validate

    name, rig, frames = baked
    out = tmp_path / f"{name.split('.')[0]}-{encoding}.glb"
    # pca may need more than 8 targets to meet its bound on these takes: allow one per frame
    report = rig.export(out, frames, encoding=encoding, max_targets=len(frames.times))
    v = validate(out, modules=modules)
    assert v.errors == 0 and v.warnings == 0, (name, encoding, v.summary())
    assert report.frames == len(frames.times)


@pytest.mark.parametrize("name", sorted(CHECKED))
def test_every_starter_rig_bakes_from_the_command_line(name, tmp_path):
    require_validator()
    spec_path = tmp_path / "rig.toml"
    assert main(["init", str(model_path(name)), "--out", str(spec_path)]) == 0
    out, frames = tmp_path / "take.glb", tmp_path / "frames.npz"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "rigkit",
            "bake",
            str(model_path(name)),
            "--rig",
            str(spec_path),
            "--out",
            str(out),
            "--fps",
            "10",
            "--save-frames",
            str(frames),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert "validator   0 errors, 0 warnings" in r.stdout
    data = np.load(frames)
    spec = RigSpec.load(spec_path)
    assert data["chains"].tolist() == [c.name for c in spec.chains]
    assert np.isfinite(data["positions"]).all() and np.isfinite(data["targets"]).all()


def test_a_skeleton_that_cannot_be_rigged_says_why(tmp_path, capsys):
    """SimpleSkin's two joints sit on one point: no chain of it has a bone."""
    assert main(["init", str(model_path("SimpleSkin.gltf")), "--out", str(tmp_path / "r.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rigkit: error:") and "zero length" in err[0]
    assert not (tmp_path / "r.toml").exists()


@pytest.mark.parametrize("name", sorted(CHECKED))
def test_the_harmonic_deformer_works_on_low_poly_characters(name, tmp_path):
    """Harmonic skinning (one handle per key) on the same rigs: no "mesh too coarse" refusal,
    seams closed, edges within bounds."""
    character = load_model(name)
    spec = hold_others(starter_rig(tmp_path, name), CHECKED[name]).with_(deformer="harmonic")
    rig = Rig(character, spec)
    frames = rig.bake(fps=10)
    pairs = seam_pairs(character)
    for positions in frames.positions:
        gap = np.linalg.norm(positions[pairs[:, 0]] - positions[pairs[:, 1]], axis=1)
        assert gap.max(initial=0.0) <= 1e-9 * character.diagonal
        lo, hi = edge_ratios(character, positions)
        assert lo > 0.5 and hi < 2.0, (name, lo, hi)
