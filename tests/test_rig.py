"""The rig end to end: targets → FABRIK → fit → deformer → glTF, from Python and the CLI."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from rigkit import Motor, RigError
from rigkit.gltf import load_character, save_character
from rigkit.model import Character
from rigkit.rig import ChainSpec, Rig, RigSpec, StretchSpec, Track, TrackSpec, default_rig
from rigkit.rig.binding import monotone_map
from rigkit.shapes import skinned_tentacle
from support.rig_checks import edge_ratios, moved_rigidly, seam_pairs, tip_lag
from support.tooling import require_validator


def tentacle_character() -> Character:
    return skinned_tentacle()


def tentacle_spec(**kw) -> RigSpec:
    return RigSpec.single(root="t0", tip="t6", **({"keys": 5} | kw))


@pytest.fixture(scope="module")
def tentacle_rig():
    return Rig(tentacle_character(), tentacle_spec())


@pytest.fixture(scope="module")
def stretchy_rig():
    return Rig(tentacle_character(), tentacle_spec(stretch=StretchSpec(max=1.5)))


@pytest.fixture(scope="module")
def creature_rig():
    return default_rig(0.4)


def test_rest_pose_is_exact(tentacle_rig, creature_rig, stretchy_rig):
    for rig in (tentacle_rig, creature_rig, stretchy_rig):
        for deformer in rig.deformers:
            p = rig.pose(deformer=deformer)
            diag = rig.character.diagonal
            np.testing.assert_allclose(p.positions, rig.rest_positions, rtol=0, atol=1e-12 * diag)
            for b, c in zip(rig.bindings, p.chains, strict=True):
                np.testing.assert_allclose(c.points, b.rest_points, atol=1e-15)
            np.testing.assert_allclose(p.skeleton, rig.character.skeleton.rest_world, atol=1e-12)


def test_fields_and_parameters(tentacle_rig):
    rig = tentacle_rig
    f = rig.fields()
    lam, u = f["lambda"], f["parameter"]
    assert lam.min() >= -1e-12 and lam.max() <= 1 + 1e-12
    assert u.min() >= 0 and u.max() <= 1
    # the parameter grows along the tentacle (x) — the λ → u map is monotone
    reg = rig.region
    order = np.argsort(rig.rest_positions[reg, 0])
    ring_means = np.array([m.mean() for m in np.array_split(u[reg][order], 20)])
    assert np.all(np.diff(ring_means) >= 0)
    assert np.all(np.diff(ring_means[:-2]) > 0)
    # and follows the chord parameter of the chain closely on a uniform tube
    x = rig.rest_positions[reg, 0]
    assert np.abs(u[reg] - np.clip(x / 2.0, 0, 1)).max() < 0.12
    # the map's purpose: on a tapering limb λ runs ahead of the chain parameter; u does not
    assert np.abs(u[reg] - np.clip(x / 2.0, 0, 1)).mean() < 0.5 * np.abs(lam[reg] - np.clip(x / 2.0, 0, 1)).mean()
    hw = np.stack([f[k] for k in f if k.startswith("harmonic_")], axis=1)
    np.testing.assert_allclose(hw.sum(axis=1), 1.0, atol=1e-10)
    # each vertex's shares (chains and its own skinning) sum to one
    total = rig.skeleton_weights().sum(axis=1) + f["share"]
    np.testing.assert_allclose(total, 1.0, atol=1e-12)


def test_monotone_map_degenerate_field_falls_back_to_lambda():
    f = monotone_map(np.zeros(50), np.linspace(0, 1, 50))
    np.testing.assert_allclose(f(np.array([0.0, 0.3, 1.0])), [0.0, 0.3, 1.0])


@pytest.mark.parametrize("deformer", ["spline", "harmonic"])
def test_pose_follows_target(tentacle_rig, deformer):
    rig = tentacle_rig
    target = np.array([1.2, 0.9, 0.3])
    p = rig.pose(target, deformer=deformer)
    b = rig.bindings[0]
    L = b.chain.length
    assert p.error <= rig.spec.tolerance * L + 1e-12
    np.testing.assert_allclose(np.linalg.norm(np.diff(p.joints, axis=0), axis=1), b.chain.lengths, rtol=1e-12)
    # vertices the chain's joints do not move never move
    fixed = np.setdiff1d(np.arange(len(p.positions)), rig.moved_vertices)
    assert fixed.size > 0
    np.testing.assert_array_equal(p.positions[fixed], rig.rest_positions[fixed])
    # the limb's tip follows the solved tip joint (the tip's own vertices ride on it)
    assert tip_lag(rig, p, 0) < 2e-3 * L
    # the spline path runs along the solved chain
    d = np.min(np.linalg.norm(p.path[:, None] - p.joints[None], axis=2), axis=0)
    assert d.max() < 0.05 * L
    assert np.all(np.isfinite(p.normals))
    np.testing.assert_allclose(np.linalg.norm(p.normals, axis=1), 1.0, atol=1e-12)


def test_more_keys_fit_the_chain_better():
    c = tentacle_character()
    target = [1.2, 0.9, 0.3]
    resid = []
    for k in (3, 5, 13):  # 13 = max_keys(6 bones): interpolation of every fit sample
        rig = Rig(c, tentacle_spec(keys=k))
        resid.append(rig.pose(target).fit_residual)
    assert resid[0] > resid[1] > resid[2]
    assert resid[2] < 1e-12
    with pytest.raises(RigError, match=r"keys = 14 but a chain of 6 bone\(s\) allows at most 13; set keys = 13"):
        Rig(c, tentacle_spec(keys=14))


@pytest.mark.parametrize("stretch,reach", [(None, 1.0), (StretchSpec(), 1.0), (StretchSpec(), 1.3)])
@pytest.mark.parametrize("deformer,tol", [("harmonic", 1e-12), ("spline", 1e-6)])
def test_global_rigid_motion_is_covariant(deformer, tol, stretch, reach):
    """Moving the whole character and target rigidly moves the posed mesh by the same motion
    (to rounding; the spline path's tabulated fast path is within its 5e-7·diagonal bound,
    and its grid adapts to an axis-aligned box, so two placements differ within twice that)."""
    base = tentacle_character()
    g = Motor.from_rotvec([0.3, -1.1, 0.4], [2.0, -1.0, 0.5])
    moved = moved_rigidly(base, g)
    spec = tentacle_spec(keys=4, deformer=deformer, stretch=stretch)
    a, b = Rig(base, spec), Rig(moved, spec)
    # within reach (a stretchy chain stays rigid) and beyond it (it stretches by 1.3)
    target = np.array([1.0, 1.0, -0.4]) * (1.0 if reach == 1.0 else reach * 2.0 / np.linalg.norm([1.0, 1.0, -0.4]))
    pa = a.pose(target)
    pb = b.pose(g.apply(target))
    assert pa.chains[0].scale == pytest.approx(reach, rel=1e-12)
    np.testing.assert_allclose(pb.joints, g.apply(pa.joints), atol=1e-12)
    np.testing.assert_allclose(pb.positions, g.apply(pa.positions), rtol=0, atol=tol * base.diagonal)


@pytest.mark.parametrize("stretchy", [False, True])
def test_warm_start_gives_continuous_motion(tentacle_rig, stretchy_rig, stretchy):
    rig = stretchy_rig if stretchy else tentacle_rig
    t = np.linspace(0, 1, 60)
    # a stretchy chain's target goes out past reach (to 1.4 x) and back, across the boundary
    out = 0.8 * np.sin(np.pi * t) if stretchy else 0.0
    targets = np.stack([2.0 - 0.8 * t + out, 0.9 * np.sin(np.pi * t), 0.3 * t], axis=1)
    prev, pose = rig.rest_positions, None
    steps = []
    for tgt in targets:
        pose = rig.pose(tgt, warm=pose)
        steps.append(np.abs(pose.positions - prev).max())
        prev = pose.positions
    target_step = np.linalg.norm(np.diff(targets, axis=0), axis=1).max()
    assert max(steps[1:]) < 4 * target_step
    # the rig keeps no state: the same call gives the same pose
    again = rig.pose(targets[-1], warm=None)
    np.testing.assert_array_equal(again.positions, rig.pose(targets[-1]).positions)


def test_several_chains_pose_together_and_the_skeleton_follows(creature_rig):
    rig = creature_rig
    rest = rig.rest_targets
    L = {b.name: b.chain.length for b in rig.bindings}
    neck = rig.binding("neck")  # a single bone: its target swings about the neck's root
    turn = Motor.from_rotvec([0.0, 0.25, 0.05])  # the head turns 15 degrees
    targets = {
        "tail": rest["tail"] + L["tail"] * np.array([0.05, 0.3, 0.15]),
        "neck": neck.rest_points[0] + turn.apply(rest["neck"] - neck.rest_points[0]),
    }
    p = rig.pose(targets)
    assert p.chain("tail").error < 2e-3 * L["tail"] and p.chain("neck").error < 2e-3 * L["neck"]
    sk = rig.character.skeleton
    # the chains not posed stay at rest, and so do the joints no chain moves
    for leg in ("front_leg_L", "hind_leg_R"):
        np.testing.assert_allclose(p.chain(leg).points, rig.binding(leg).rest_points, atol=1e-12)
    spine = sk.index("spine_02")
    np.testing.assert_allclose(p.skeleton[spine], sk.rest_world[spine], atol=1e-12)
    # the posed skeleton keeps every bone's length
    parents = sk.parents
    has = parents >= 0
    rest_len = np.linalg.norm(sk.rest_positions[has] - sk.rest_positions[parents[has]], axis=1)
    posed = p.skeleton[:, :3, 3]
    np.testing.assert_allclose(np.linalg.norm(posed[has] - posed[parents[has]], axis=1), rest_len, atol=1e-12)
    # each chain's tip rides on its solved tip joint; no edge stretches past 2x
    for i in range(2):
        assert tip_lag(rig, p, i) < 2e-3 * rig.bindings[i].chain.length
    lo, hi = edge_ratios(rig.character, p.positions)
    assert lo > 0.5 and hi < 2.0
    with pytest.raises(RigError, match="no chain named 'paw'"):
        rig.pose({"paw": rest["tail"]})


def test_a_chain_below_another_is_carried_by_it():
    """Two chains in a row: posing the first carries the second, which keeps its rest pose
    relative to it when it has no target of its own."""
    c = tentacle_character()
    spec = RigSpec(chains=(ChainSpec(name="base", root="t0", tip="t3"), ChainSpec(name="end", root="t3", tip="t6")))
    rig = Rig(c, spec)
    rest = rig.rest_targets
    p = rig.pose({"base": rest["base"] + [-0.1, 0.3, 0.0]})
    carrier = p.chain("end").carrier
    np.testing.assert_allclose(p.chain("end").points, carrier.apply(rig.binding("end").rest_points), atol=1e-12)
    assert np.linalg.norm(p.chain("end").points[0] - p.chain("base").points[-1]) < 1e-12
    lo, hi = edge_ratios(c, p.positions)
    assert lo > 0.5 and hi < 2.0
    # with a target of its own the second chain reaches it from where the first put it
    q = rig.pose({"base": rest["base"] + [-0.1, 0.3, 0.0], "end": rest["end"] + [-0.5, 0.9, 0.2]})
    assert q.chain("end").error < 2e-3 * rig.binding("end").chain.length
    np.testing.assert_allclose(q.chain("end").points[0], q.chain("base").points[-1], atol=1e-12)
    # chains that share bones are solved together as one tree; the shared bones move once
    both = Rig(c, RigSpec(chains=(ChainSpec(name="a", root="t0", tip="t4"), ChainSpec(name="b", root="t2", tip="t6"))))
    assert [g.members for g in both.groups] == [(0, 1)]
    assert not set(both.binding("a").bones) & set(both.binding("b").bones)
    r = both.pose({"a": both.rest_targets["a"] + [-0.1, 0.1, 0.0], "b": both.rest_targets["b"] + [-0.2, 0.25, 0.0]})
    assert r.error < 2e-3 * both.binding("b").chain.length
    np.testing.assert_allclose(r.chain("a").points[2:], r.chain("b").points[:3], atol=1e-12)


def test_seam_copies_stay_together_on_a_split_surface():
    """The same tube cut open along a UV seam (the vertices of one column duplicated for the
    faces on one side): the fields are solved on the welded surface, so the copies move together."""
    c = tentacle_character()
    V, F = c.vertices, c.faces.copy()
    seam = np.flatnonzero((np.abs(V[:, 2]) < 1e-12) & (V[:, 1] > 0))  # the column at angle 0
    copy_of = {int(v): len(V) + k for k, v in enumerate(seam)}
    for k, face in enumerate(F):
        if np.isin(face, seam).any() and (V[face, 2] < -1e-9).any():  # faces just below the seam
            F[k] = [copy_of.get(int(v), int(v)) for v in face]
    split = Character(
        vertices=np.vstack([V, V[seam]]),
        faces=F,
        skeleton=c.skeleton,
        joints=np.vstack([c.joints, c.joints[seam]]),
        weights=np.vstack([c.weights, c.weights[seam]]),
    )
    assert len(seam_pairs(split)) == len(seam)
    rig = Rig(split, tentacle_spec(stretch=StretchSpec()))
    copies = np.array(list(copy_of.values()))
    for deformer in rig.deformers:
        for target in ([1.2, 0.9, 0.3], [2.2, 0.9, 0.3]):  # within reach, and stretched by 1.19
            p = rig.pose(target, deformer=deformer)
            gap = np.linalg.norm(p.positions[seam] - p.positions[copies], axis=1).max()
            assert gap < 1e-9 * split.diagonal, (deformer, target, gap)


def test_default_demo_track_keeps_its_shape(creature_rig):
    rig = default_rig(0.6)
    frames = rig.bake(fps=12)
    worst_hi, worst_lo, lag = 0.0, 1.0, 0.0
    for f in range(len(frames.times)):
        lo, hi = edge_ratios(rig.character, frames.positions[f])
        worst_hi, worst_lo = max(worst_hi, hi), min(worst_lo, lo)
    pose = None
    for f in range(len(frames.times)):
        pose = rig.pose(dict(zip(rig.chain_names, frames.targets[f], strict=True)), warm=pose)
        lag = max(lag, tip_lag(rig, pose, 0) / rig.bindings[0].chain.length)
    assert worst_hi < 2.0, (worst_lo, worst_hi)  # the bound for the demo (it was 3.9)
    assert worst_lo > 0.3, (worst_lo, worst_hi)
    assert lag < 2e-3, lag
    assert frames.errors.max(axis=0)[:3].max() < 5e-3 * max(b.chain.length for b in rig.bindings)


def test_default_demo_reaches_every_target():
    """The demo's own take: every chain within its IK tolerance in every frame (no note).

    The neck is one bone, whose tip can only be on the sphere its length spans about the
    root: its "swing" track keeps every target on that sphere.
    """
    from rigkit.cli.bake import missed_frames

    rig = default_rig(0.4)
    frames = rig.bake(fps=30)
    assert missed_frames(rig, frames) == []
    neck = rig.binding("neck")
    root, length = neck.rest_points[0], neck.chain.length
    reach = np.linalg.norm(rig.tracks()["neck"].at(np.linspace(0.0, 4.0, 801)) - root, axis=1)
    assert np.abs(reach - length).max() < 1e-12 * length
    assert frames.errors[:, rig.chain_names.index("neck")].max() < 0.1 * neck.tolerance


def test_bake_and_export_validates(tmp_path, creature_rig):
    modules = require_validator()
    from rigkit.gltf.validator import validate

    rig = creature_rig
    track = Track([0.0, 0.5, 1.0], [rig.rest_target, rig.rest_target + np.array([0.1, 0.25, 0.15]), rig.rest_target])
    frames = rig.bake({"tail": track}, fps=10)
    assert frames.positions.shape == (11, rig.character.n_vertices, 3)
    assert frames.targets.shape == (11, len(rig.chain_names), 3) and frames.chains == rig.chain_names
    np.testing.assert_allclose(frames.positions[0], rig.rest_positions, rtol=0, atol=1e-12 * rig.character.diagonal)
    for encoding in ("morph", "pca", "skin"):
        out = tmp_path / f"tail_{encoding}.glb"
        report = rig.export(out, frames, encoding=encoding, max_targets=11)  # pca: up to one per frame
        v = validate(out, modules=modules)
        assert v.ok, (encoding, v.summary())
        assert report.frames == 11
        loaded = load_character(out)
        assert loaded.n_vertices == rig.character.n_vertices


def test_bake_limits_are_checked_before_allocating(tentacle_rig):
    with pytest.raises(RigError, match="more than the limit"):
        tentacle_rig.bake(fps=1e6, duration=10.0)
    with pytest.raises(RigError, match="fps must be a number"):
        tentacle_rig.bake(fps="30")
    with pytest.raises(RigError, match="fps must be a number"):
        tentacle_rig.bake(fps=True)
    with pytest.raises(RigError, match="GiB"):
        tentacle_rig.bake(fps=30, duration=100.0, max_bytes=1 << 20)


def test_bad_rig_inputs_raise_rig_errors(tentacle_rig):
    c = tentacle_character()
    with pytest.raises(RigError, match="tip = 'nope': no joint of that name"):
        Rig(c, RigSpec.single(root="t0", tip="nope"))
    with pytest.raises(RigError, match="not a descendant"):
        Rig(c, RigSpec.single(root="t3", tip="t1"))
    with pytest.raises(RigError, match="tip = 99: joint index outside"):
        Rig(c, RigSpec.single(root="t0", tip=99))
    with pytest.raises(RigError, match="hinge joint 't0' must be an inner joint"):
        Rig(c, RigSpec.single(root="t0", tip="t6", hinge=("t0",)))
    with pytest.raises(RigError, match="straight at rest; give the chain a pole"):
        Rig(c, RigSpec.single(root="t0", tip="t6", hinge=("t3",)))
    with pytest.raises(RigError, match="unknown deformer"):
        tentacle_rig.set_deformer("lbs")
    with pytest.raises(RigError, match="expected an"):
        tentacle_rig.pose("abc")
    with pytest.raises(RigError, match="finite"):
        tentacle_rig.pose([1e154, 0, 0])
    with pytest.raises(RigError, match="unknown deformer"):
        tentacle_rig.pose(deformer="bogus")


@pytest.mark.parametrize(("root", "tip"), [("t0", "nope"), ("nope", "t6"), ("t0", 99)])
def test_a_bad_joint_names_its_chain_once(root, tip):
    with pytest.raises(RigError) as caught:
        Rig(tentacle_character(), RigSpec.single(root=root, tip=tip))
    message = str(caught.value)
    assert message.count("chain 'chain'") == 1, message


def test_pole_and_hinge_choose_the_bend():
    """A hinge with a pole bends the chain toward the pole, on either side."""
    c = tentacle_character()
    for side in (1.0, -1.0):
        rig = Rig(c, RigSpec.single(root="t0", tip="t6", keys=4, hinge=("t3",), pole=(1.0, 0.0, side)))
        p = rig.pose([1.2, 0.0, 0.0])  # pulled toward the root: the chain must fold
        assert p.error < 2e-3 * rig.bindings[0].chain.length
        assert np.sign(p.joints[3, 2]) == side  # the middle joint moved toward the pole


def test_explicit_positions_and_distance_region():
    c = tentacle_character()
    bare = Character(vertices=c.vertices, faces=c.faces)  # no skeleton at all
    pts = tuple(map(tuple, np.stack([np.linspace(0, 2, 6), np.zeros(6), np.zeros(6)], 1)))
    spec = RigSpec.single(positions=pts, region="distance", radius=0.5, keys=4)
    rig = Rig(bare, spec)
    p = rig.pose([1.0, 1.2, 0.0])
    assert p.error < 1e-2 and p.skeleton is None
    outside = np.setdiff1d(np.arange(bare.n_vertices), rig.region)
    np.testing.assert_array_equal(p.positions[outside], bare.vertices[outside])
    with pytest.raises(RigError, match="skinned character"):
        Rig(bare, RigSpec.single(positions=pts))


# ------------------------------------------------------------------------ command line
def run_cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "rigkit", *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=600
    )


def test_cli_bake_rigs_a_skinned_gltf_from_its_skeleton(tmp_path):
    require_validator()
    char = tmp_path / "tentacle.glb"
    save_character(char, tentacle_character())
    rig = tmp_path / "tentacle.rig.toml"
    track = TrackSpec((0.0, 0.5, 1.0), ((0, 0, 0), (-0.8, 0.9, 0.2), (0, 0, 0)))
    RigSpec(
        chains=(ChainSpec(name="tentacle", root="t0", tip="t6", keys=4, track=track),),
        character="tentacle.glb",
        fps=12.0,
        encoding="morph",
    ).save(rig)
    out = tmp_path / "baked.glb"
    frames = tmp_path / "frames.npz"
    r = run_cli("bake", char, "--rig", rig, "--out", out, "--save-frames", frames, "--quiet")
    assert r.returncode == 0, r.stderr
    assert "validator   0 errors, 0 warnings" in r.stdout
    data = np.load(frames)
    assert data["positions"].shape == (13, tentacle_character().n_vertices, 3)
    np.testing.assert_allclose(data["times"], np.arange(13) / 12.0)
    assert data["chains"].tolist() == ["tentacle"] and data["targets"].shape == (13, 1, 3)
    rest_tip = tentacle_character().skeleton.rest_positions[-1]
    np.testing.assert_allclose(data["targets"][6, 0], rest_tip + np.array([-0.8, 0.9, 0.2]), atol=1e-12)
    # the exported file at frame 0 is the rest pose of what was loaded
    np.testing.assert_allclose(data["positions"][0], load_character(char).vertices, atol=1e-6)

    # a failing run leaves the existing output untouched and says why in one line
    before = out.read_bytes()
    bad = tmp_path / "bad.rig.toml"
    bad.write_text("rigkit_rig = 1\n[chain]\nroot = 't0'\ntip = 'missing'\n")
    r = run_cli("bake", char, "--rig", bad, "--out", out)
    assert r.returncode != 0
    assert "missing" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert out.read_bytes() == before
    # outputs may not overwrite inputs or each other
    for args, what in (
        ((char, "--rig", rig, "--out", char), "would overwrite the input"),
        ((char, "--rig", rig, "--out", out, "--save-frames", out), "same file"),
        ((char, "--rig", rig, "--out", out, "--save-frames", rig), "would overwrite the input"),
    ):
        snapshot = {p: p.read_bytes() for p in (char, rig, out)}
        r = run_cli("bake", *args)
        assert r.returncode == 2 and what in r.stderr, r.stderr
        assert all(p.read_bytes() == b for p, b in snapshot.items())


def test_cli_demo_small(tmp_path):
    require_validator()
    r = run_cli(
        "demo",
        "--detail",
        "0.3",
        "--duration",
        "0.5",
        "--fps",
        "8",
        "--encoding",
        "pca",
        "--out",
        tmp_path / "demo.glb",
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    assert "validator   0 errors, 0 warnings" in r.stdout
    assert "'tail'" in r.stdout and "'neck'" in r.stdout
    assert (tmp_path / "demo.glb").stat().st_size > 0


def test_cli_help_for_every_command():
    for cmd in ("demo", "bake", "info", "sample"):
        r = run_cli(cmd, "--help")
        assert r.returncode == 0 and "usage" in r.stdout


def test_cli_output_into_a_closed_pipe_is_not_an_error(tmp_path):
    char = tmp_path / "t.glb"
    save_character(char, tentacle_character())
    # `true` exits without reading: every write of rigkit meets a closed pipe
    p = subprocess.run(
        f"{sys.executable} -m rigkit info {char} | true", shell=True, capture_output=True, text=True, timeout=120
    )
    assert p.returncode == 0 and "error" not in p.stderr.lower()


def test_one_rig_poses_from_several_threads(tentacle_rig):
    """Poses computed at once from two threads equal the same poses computed one by one
    (to the spline path's tabulated bound: its table adapts to each call)."""
    import threading

    rig = tentacle_rig
    t = np.linspace(0, 1, 12)
    paths = [np.stack([2.0 - 0.8 * t, 0.9 * np.sin(np.pi * t), s * 0.3 * t], axis=1) for s in (1.0, -1.0)]
    serial = [[rig.pose(p).positions for p in path] for path in paths]
    out: list[list[np.ndarray]] = [[], []]
    errors: list[BaseException] = []

    def work(k: int) -> None:
        try:
            out[k] = [rig.pose(p).positions for p in paths[k]]
        except BaseException as exc:  # reported below, in the main thread
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in (0, 1)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    for a, b in zip(out, serial, strict=True):
        np.testing.assert_allclose(np.array(a), np.array(b), rtol=0, atol=1e-6 * rig.character.diagonal)


def test_fit_samples_are_the_bone_frames_and_scipys_halfway_rotations():
    """The compiled sample pass against the frames built with scipy: the base frame, each bone's
    frame at its midpoint, the halfway rotation (scipy's rotation vector, halved) on each inner
    joint, the last bone's frame at the tip."""
    from scipy.spatial.transform import Rotation

    from rigkit.rig.frame import fit_samples

    rng = np.random.default_rng(8)
    for m in (1, 2, 5):
        rot = Rotation.random(m + 1, rng=rng).as_matrix()
        rest = Rotation.random(m + 1, rng=rng).as_matrix()
        pos = rng.normal(size=(m + 1, 3))
        frames = rot[:m] @ rest[:m]
        want_r = [rest[0]]
        want_t = [pos[0]]
        for i in range(m):
            want_r.append(frames[i])
            want_t.append(0.5 * (pos[i] + pos[i + 1]))
            if i < m - 1:
                half = Rotation.from_rotvec(0.5 * Rotation.from_matrix(frames[i].T @ frames[i + 1]).as_rotvec())
                want_r.append(frames[i] @ half.as_matrix())
                want_t.append(pos[i + 1])
        want_r.append(frames[-1])
        want_t.append(pos[m])
        got = Motor(fit_samples(rot, pos, rest, m), normalize=False)
        assert got.shape == (2 * m + 1,)
        np.testing.assert_allclose(got.as_matrix()[:, :3, :3], np.array(want_r), atol=1e-13)
        np.testing.assert_allclose(got.translation, np.array(want_t), atol=1e-13)
    # bones turned by nearly a half turn: the halfway frame is half of that turn
    flip = Rotation.from_rotvec([0.0, 0.0, 0.9 * np.pi]).as_matrix()
    rot = np.stack([np.eye(3), flip, flip])
    got = Motor(fit_samples(rot, np.zeros((3, 3)), np.repeat(np.eye(3)[None], 3, axis=0), 2), normalize=False)
    half = Rotation.from_matrix(got.as_matrix()[2, :3, :3]).as_rotvec()
    np.testing.assert_allclose(half, [0.0, 0.0, 0.45 * np.pi], atol=1e-13)
