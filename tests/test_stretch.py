"""Stretchy chains: a tube's length and cross-sections under stretch and squash, per volume mode."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rigkit import Motor
from rigkit.algebra import Similarity
from rigkit.errors import InputError, RigError
from rigkit.rig import ChainSpec, Rig, RigSpec, StretchSpec, Track
from rigkit.shapes import skinned_tentacle
from skins.bases import bspline
from skins.spline_path import SplinePathDeformer
from skins.stretch import check_stretch, cross_section_log_scale
from support.models import load_model
from support.rig_checks import edge_ratios
from support.threejs import play, require_threejs
from support.tooling import require_module, require_validator

L, RADIUS, RINGS, AROUND, KEYS = 2.0, 0.3, 41, 24, 5


def tube() -> tuple[np.ndarray, np.ndarray]:
    """A straight tube along z: RINGS rings of AROUND vertices; returns (points, lam)."""
    z = np.linspace(0.0, L, RINGS)
    a = np.linspace(0.0, 2 * np.pi, AROUND, endpoint=False)
    p = np.stack([np.tile(RADIUS * np.cos(a), RINGS), np.tile(RADIUS * np.sin(a), RINGS), np.repeat(z, AROUND)], axis=1)
    return p, p[:, 2] / L


def keys(length: float) -> Motor:
    """Key frames along the z axis at the basis' Greville abscissae, for a path of this length."""
    return Motor.from_translation(np.outer(bspline(KEYS, 3).nodes * length, [0.0, 0.0, 1.0]))


def ring_areas(p: np.ndarray) -> np.ndarray:
    ring = p.reshape(RINGS, AROUND, 3)
    x, y = ring[..., 0], ring[..., 1]
    return 0.5 * np.abs((x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y).sum(axis=1))


def pose(s: float, volume: str, *, exact: bool) -> np.ndarray:
    p, lam = tube()
    d = SplinePathDeformer(p, lam, keys(L), bspline(KEYS, 3), mode="path")
    sigma = np.full(KEYS, cross_section_log_scale(np.log(s), volume))
    return d.pose(keys(s * L), exact=exact, scale_logs=sigma)


@pytest.mark.parametrize("exact", [True, False])
def test_a_tube_stretched_by_1_4_is_longer_and_thinner_in_proportion(exact):
    rest = ring_areas(tube()[0])
    q = pose(1.4, "preserve", exact=exact)
    assert q[:, 2].max() - q[:, 2].min() == pytest.approx(1.4 * L, abs=1e-6)
    np.testing.assert_allclose(ring_areas(q) / rest, 1 / 1.4, rtol=1e-3)
    # the cross-sections stay round and centred on the axis: only their radius changed
    np.testing.assert_allclose(np.hypot(q[:, 0], q[:, 1]), RADIUS / np.sqrt(1.4), rtol=1e-6)


def test_volume_none_keeps_the_cross_sections():
    rest = ring_areas(tube()[0])
    q = pose(1.4, "none", exact=False)
    assert q[:, 2].max() - q[:, 2].min() == pytest.approx(1.4 * L, abs=1e-6)
    np.testing.assert_allclose(ring_areas(q), rest, rtol=1e-6)


def test_a_squashed_tube_swells_without_its_cross_sections_crossing():
    p, _ = tube()
    q = pose(0.7, "preserve", exact=False)
    assert q[:, 2].max() - q[:, 2].min() == pytest.approx(0.7 * L, abs=1e-6)
    np.testing.assert_allclose(ring_areas(q) / ring_areas(p), 1 / 0.7, rtol=1e-3)
    ring = q.reshape(RINGS, AROUND, 3)
    # each cross-section stays planar and in order along the axis, so no two of them meet
    z = ring[..., 2]
    assert np.ptp(z, axis=1).max() < 1e-9
    assert np.diff(z[:, 0]).min() > 0.5 * 0.7 * L / (RINGS - 1)
    # and each one stays a simple convex polygon (its turn never reverses)
    e = np.roll(ring[..., :2], -1, axis=1) - ring[..., :2]
    turn = e[..., 0] * np.roll(e[..., 1], -1, axis=1) - e[..., 1] * np.roll(e[..., 0], -1, axis=1)
    assert turn.min() > 0


def test_bulge_clamps_the_swelling():
    q = pose(0.1, "bulge", exact=False)
    np.testing.assert_allclose(np.hypot(q[:, 0], q[:, 1]), 2.0 * RADIUS, rtol=1e-9)


def test_at_scale_one_the_deformer_is_the_rigid_one_bit_for_bit():
    p, lam = tube()
    d = SplinePathDeformer(
        p, lam, keys(L), bspline(KEYS, 3), mode="path", rest_normals=np.tile([1.0, 0, 0], (len(p), 1))
    )
    bent = keys(L) * Motor.from_rotvec(np.outer(np.linspace(0, 1, KEYS), [0.4, 0.1, 0.0]))
    for exact in (True, False):
        np.testing.assert_array_equal(d.pose(bent, exact=exact, scale_logs=np.zeros(KEYS)), d.pose(bent, exact=exact))
    a, b = d.pose_and_normals(bent), d.pose_and_normals(bent, scale_logs=np.zeros(KEYS))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_offsets_along_the_bones_stretch_with_them():
    """(K, 2) scales: across the frames' x, z and along their y (the bone axis of rigkit's
    frames). A tube along y whose last rings sit past the path's end (at u = 1, as a limb's tip
    cap rides its tip frame) stretches uniformly along its length, cap included."""
    p, _ = tube()
    p = p[:, [0, 2, 1]]  # along y
    inner = 0.8 * L  # the path ends here; the rings beyond ride its last frame
    lam = np.minimum(p[:, 1] / inner, 1.0)
    along_y = Motor.from_translation(np.outer(bspline(KEYS, 3).nodes * inner, [0.0, 1.0, 0.0]))
    d = SplinePathDeformer(p, lam, along_y, bspline(KEYS, 3), mode="path")
    s = 1.4
    stretched = Motor.from_translation(np.outer(bspline(KEYS, 3).nodes * s * inner, [0.0, 1.0, 0.0]))
    sigma = np.tile([cross_section_log_scale(np.log(s)), np.log(s)], (KEYS, 1))
    for exact in (True, False):
        q = d.pose(stretched, exact=exact, scale_logs=sigma)
        np.testing.assert_allclose(q[:, 1], s * p[:, 1], rtol=0, atol=1e-6)
        np.testing.assert_allclose(np.hypot(q[:, 0], q[:, 2]), RADIUS / np.sqrt(s), rtol=1e-6)
    # a uniform dilation (K,) is the (K, 2) one with equal columns
    c = np.full(KEYS, -0.2)
    np.testing.assert_array_equal(d.pose(stretched, scale_logs=c), d.pose(stretched, scale_logs=np.stack([c, c], 1)))


def test_stretch_and_twist_compose_on_one_path():
    """A tube along y (the frames' bone axis) stretched by 1.4 and twisted half a turn: each
    vertex keeps its stretched height and thinned radius, and turns about the axis by π·λ, on the
    fast path and the exact one alike (the twist's turn and the stretch's scale commute)."""
    p, _ = tube()
    p = p[:, [0, 2, 1]]
    lam = p[:, 1] / L
    along_y = Motor.from_translation(np.outer(bspline(KEYS, 3).nodes * L, [0.0, 1.0, 0.0]))
    d = SplinePathDeformer(p, lam, along_y, bspline(KEYS, 3), mode="path")
    s = 1.4
    stretched = Motor.from_translation(np.outer(bspline(KEYS, 3).nodes * s * L, [0.0, 1.0, 0.0]))
    sigma = np.tile([cross_section_log_scale(np.log(s)), np.log(s)], (KEYS, 1))
    turned = np.angle(np.exp(1j * (np.arctan2(p[:, 0], p[:, 2]) + np.pi * lam)))
    for exact in (True, False):
        q = d.pose(stretched, exact=exact, scale_logs=sigma, twist=(0.0, np.pi))
        tol = 1e-9 if exact else d.tolerance * np.linalg.norm(np.ptp(q, axis=0))  # the table's bound
        np.testing.assert_allclose(q[:, 1], s * p[:, 1], rtol=0, atol=max(tol, 1e-6))
        np.testing.assert_allclose(np.hypot(q[:, 0], q[:, 2]), RADIUS / np.sqrt(s), rtol=0, atol=tol)
        got = np.arctan2(q[:, 0], q[:, 2])
        np.testing.assert_allclose(np.angle(np.exp(1j * (got - turned))), 0.0, atol=tol / (RADIUS / np.sqrt(s)))
    # each alone is the same path with the other left out
    np.testing.assert_array_equal(
        d.pose(stretched, scale_logs=sigma, twist=(0.0, 0.0)), d.pose(stretched, scale_logs=sigma)
    )
    np.testing.assert_array_equal(
        d.pose(stretched, scale_logs=np.zeros((KEYS, 2)), twist=(0.0, 1.0)), d.pose(stretched, twist=(0.0, 1.0))
    )


def test_the_fast_path_matches_the_path_similarities():
    p, lam = tube()
    d = SplinePathDeformer(p, lam, keys(L), bspline(KEYS, 3), mode="path")
    bent = keys(1.3 * L) * Motor.from_rotvec(np.outer(np.linspace(0, 1, KEYS), [0.5, -0.2, 0.1]))
    sigma = np.linspace(0.0, -0.3, KEYS)
    v = d.path(bent, lam, scale_logs=sigma)
    assert isinstance(v, Similarity)
    np.testing.assert_allclose(d.pose(bent, scale_logs=sigma, exact=True), v.apply(p), atol=1e-12)
    np.testing.assert_allclose(d.pose(bent, scale_logs=sigma), v.apply(p), atol=d.tolerance)


def test_bad_stretch_settings_and_keys_mode_raise():
    with pytest.raises(InputError, match=r"stretch.volume"):
        check_stretch(1.5, "squish", 2.0)
    with pytest.raises(InputError, match=r"stretch.bulge_max"):
        check_stretch(1.5, "bulge", 0.5)
    p, lam = tube()
    d = SplinePathDeformer(p, lam, keys(L), bspline(KEYS, 3))
    with pytest.raises(InputError, match="mode"):
        d.pose(keys(L), scale_logs=np.full(KEYS, 0.1))
    with pytest.raises(InputError, match="scale_logs"):
        d.pose(keys(L), scale_logs=np.zeros(KEYS + 1))


# ---------------------------------------------------------------- the rig
def tentacle_rig(**stretch) -> Rig:
    spec = RigSpec.single(root="t0", tip="t6", keys=5, stretch=StretchSpec(**stretch) if stretch else None)
    return Rig(skinned_tentacle(), spec)


def mean_radius(points: np.ndarray, rest: np.ndarray, lo: float, hi: float) -> float:
    """Mean distance from the tentacle's axis (x) of the vertices whose rest x is in [lo, hi)."""
    m = (rest[:, 0] >= lo) & (rest[:, 0] < hi)
    return float(np.hypot(points[m, 1], points[m, 2]).mean())


def test_rig_file_stretch_table_round_trips_and_bad_values_name_the_field():
    text = """rigkit_rig = 2
[[chain]]
name = "tail"
root = "t0"
tip = "t6"
stretch = { max = 1.8, volume = "bulge", bulge_max = 1.5 }
"""
    spec = RigSpec.from_toml(text, source="tail.rig.toml")
    assert spec.chains[0].stretch == StretchSpec(max=1.8, volume="bulge", bulge_max=1.5)
    assert RigSpec.from_toml(spec.to_toml()) == spec
    assert (
        RigSpec.from_toml(text.replace('stretch = { max = 1.8, volume = "bulge", bulge_max = 1.5 }\n', ""))
        .chains[0]
        .stretch
        is None
    )
    with pytest.raises(RigError, match=r"tail.rig.toml: chain 'tail': stretch.max: expected a number >= 1, got 0.9"):
        RigSpec.from_toml(text.replace("max = 1.8", "max = 0.9"), source="tail.rig.toml")
    with pytest.raises(RigError, match=r"stretch.volume: expected one of preserve, none, bulge, got 'thin'"):
        RigSpec.from_toml(text.replace('"bulge"', '"thin"'), source="tail.rig.toml")
    with pytest.raises(RigError, match=r"unknown key\(s\) \['squash'\] in stretch"):
        RigSpec.from_toml(text.replace("bulge_max", "squash"), source="tail.rig.toml")
    with pytest.raises(RigError, match=r"stretch: max = 'a' is invalid"):
        RigSpec.from_toml(text.replace("max = 1.8", 'max = "a"'), source="tail.rig.toml")


def test_a_stretchy_chain_within_reach_is_the_rigid_rig_bit_for_bit():
    rigid, stretchy = tentacle_rig(), tentacle_rig(max=1.5)
    for deformer in ("spline", "harmonic"):
        a = rigid.pose([1.2, 0.9, 0.3], deformer=deformer)
        b = stretchy.pose([1.2, 0.9, 0.3], deformer=deformer)
        assert b.chains[0].scale == 1.0 and b.chains[0].scale_logs is None
        np.testing.assert_array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(a.normals, b.normals)
        np.testing.assert_array_equal(a.skeleton, b.skeleton)


@pytest.mark.parametrize("deformer", ["spline", "harmonic"])
@pytest.mark.parametrize("volume,ratio", [("preserve", 1 / np.sqrt(1.3)), ("none", 1.0)])
def test_a_stretched_tentacle_is_longer_and_thinner(deformer, volume, ratio):
    rig = tentacle_rig(max=1.5, volume=volume)
    rest = rig.rest_positions
    p = rig.pose(rig.rest_target * 1.3, deformer=deformer)
    c = p.chains[0]
    assert c.scale == pytest.approx(1.3, rel=1e-12) and c.reached
    L = rig.bindings[0].chain.length
    np.testing.assert_allclose(np.linalg.norm(np.diff(c.points, axis=0), axis=1), 1.3 * rig.bindings[0].chain.lengths)
    assert p.positions[:, 0].max() == pytest.approx(1.3 * rest[:, 0].max(), abs=2e-3 * L)
    # past the root's blend, every cross-section is scaled by the volume mode's factor (the
    # harmonic coordinates spread the first key's ramp a little further along the limb)
    for lo in (0.75, 1.0, 1.25):
        got = mean_radius(p.positions, rest, lo, lo + 0.25) / mean_radius(rest, rest, lo, lo + 0.25)
        assert got == pytest.approx(ratio, rel=1e-3 if deformer == "spline" else 5e-3)
    # the vertices no chain moves stay, the mesh stays whole (no edge torn or collapsed)
    fixed = np.setdiff1d(np.arange(len(rest)), rig.moved_vertices)
    np.testing.assert_array_equal(p.positions[fixed], rest[fixed])
    lo, hi = edge_ratios(rig.character, p.positions)
    assert lo > 0.5 and hi < 2.0
    assert np.isfinite(p.normals).all()


def test_set_stretch_toggles_a_chain():
    rig = tentacle_rig()
    far = rig.rest_target * 1.7
    assert rig.pose(far).chains[0].scale == 1.0
    rig.set_stretch("chain", True)
    assert rig.pose(far).chains[0].scale == pytest.approx(1.5)  # capped at the default max
    rig.set_stretch("chain", StretchSpec(max=2.0, volume="none"))
    assert rig.pose(far).chains[0].scale == pytest.approx(1.7)
    rig.set_stretch("chain", False)
    assert rig.stretch_of("chain") is None and rig.pose(far).chains[0].scale == 1.0
    with pytest.raises(RigError, match=r"stretch\.max"):
        rig.set_stretch("chain", StretchSpec(max=0.5))
    with pytest.raises(RigError, match="no chain named 'tail'"):
        rig.set_stretch("tail", True)


def test_chains_that_share_joints_refuse_stretch():
    two = (ChainSpec(name="base", root="t0", tip="t3"), ChainSpec(name="end", root="t3", tip="t6"))
    rig = Rig(skinned_tentacle(), RigSpec(chains=two))
    assert rig.groups
    with pytest.raises(RigError, match="share joints"):
        rig.set_stretch("end", True)
    with pytest.raises(RigError, match="chain 'end': stretch is not supported yet on chains that share joints"):
        Rig(skinned_tentacle(), RigSpec(chains=(two[0], dataclasses.replace(two[1], stretch=StretchSpec()))))


# ---------------------------------------------------------------- export
@pytest.fixture(scope="module")
def stretched_bake():
    """RiggedSimple's one chain, stretchy, out to 1.4x its reach straight and bent, and back."""
    c = load_model("RiggedSimple.glb")
    rig = Rig(c, RigSpec.single(root="joint2", tip="joint3", keys=3, degree=2, stretch=StretchSpec(max=1.6)))
    root, eff = rig.bindings[0].rest_points[0], rig.rest_target
    side = np.array([3.9412, -1.9318, 0.0129])
    track = Track([0.0, 1.0, 2.0, 3.0], [eff, root + 1.4 * (eff - root), eff + 1.3 * side, eff])
    return rig, rig.bake({"chain": track}, fps=8)


def test_the_posed_skeleton_stretches_its_bones(stretched_bake):
    rig, frames = stretched_bake
    straight = int(np.argmin(np.abs(frames.times - 1.0)))
    sk = frames.skeleton[straight]
    rest = rig.character.skeleton.rest_world
    # the joints move apart by the stretch, and the tip joint's frame scales 1.4 along its bone
    # and 1/sqrt(1.4) across (the file's joint has its local y along the bone, to 1e-5)
    assert np.linalg.norm(sk[1, :3, 3] - sk[0, :3, 3]) == pytest.approx(
        1.4 * np.linalg.norm(rest[1, :3, 3] - rest[0, :3, 3])
    )
    np.testing.assert_allclose(np.linalg.norm(sk[1, :3, :3], axis=0), [1.4**-0.5, 1.4, 1.4**-0.5], rtol=1e-4)


@pytest.mark.parametrize("encoding", ["skin", "skin+morph", "morph"])
def test_three_js_plays_a_stretchy_export_as_baked(stretched_bake, encoding, tmp_path):
    require_threejs()
    modules = require_validator()
    from rigkit.gltf.validator import validate

    rig, frames = stretched_bake
    out = tmp_path / f"stretch-{encoding}.glb"
    report = rig.export(out, frames, encoding=encoding)
    assert validate(out, modules=modules).ok
    # the joints' scale channels: written by the skin encodings, read back by pygltflib
    gl = require_module("pygltflib").GLTF2().load(str(out))
    paths = {ch.target.path for ch in gl.animations[0].channels}
    assert ("scale" in paths) == encoding.startswith("skin")
    played = play(out, frames.times)
    diag = rig.character.diagonal
    gap = float(np.linalg.norm(played.positions - frames.positions, axis=2).max())
    assert float(np.ptp(frames.positions[:, :, 1])) > 1.3 * float(np.ptp(rig.rest_positions[:, 1]))  # it stretched
    if encoding == "skin":
        assert gap <= report.max_error + 1e-6 * diag
    else:
        assert gap <= 1e-5 * diag, gap / diag


def test_a_code_built_stretchy_character_exports_each_encoding(tmp_path):
    """The tentacle has no file: its skin encoding's joints are motors, so a stretched chain
    keeps each joint's rotation and position and the report measures the thinning it misses;
    morph is exact. three.js plays both as reported."""
    require_threejs()
    rig = tentacle_rig(max=1.5)
    e = rig.rest_target
    frames = rig.bake({"chain": Track([0.0, 1.0, 2.0], [e, 1.3 * e, e])}, fps=8)
    diag = rig.character.diagonal
    for encoding in ("skin", "morph"):
        out = tmp_path / f"tentacle-{encoding}.glb"
        report = rig.export(out, frames, encoding=encoding)
        gap = float(np.linalg.norm(play(out, frames.times).positions - frames.positions, axis=2).max())
        assert gap <= report.max_error + 1e-6 * diag
        assert report.max_error < (0.03 if encoding == "skin" else 1e-6) * diag


def test_a_stretched_chain_carries_the_chains_below_it_rigidly():
    """A chain below a stretched one rides on the rigid part of its parent joint's motion.

    Its root stays where the stretched skeleton puts it, its bones keep their lengths and it
    reaches its (carried) target; it used to raise, the scaled joint being no rigid motion.
    """
    chains = (
        ChainSpec(name="lower", root="t0", tip="t2", keys=3, degree=2, stretch=StretchSpec(max=1.6)),
        ChainSpec(name="upper", root="t3", tip="t6", keys=4),
    )
    rig = Rig(skinned_tentacle(), RigSpec(chains=chains))  # its warm-up pose already stretches
    lower, upper = rig.binding("lower"), rig.binding("upper")
    root = lower.rest_points[0]
    far = root + 1.4 * lower.chain.length * (lower.rest_effector - root) / np.linalg.norm(lower.rest_effector - root)
    local = upper.rest_effector + np.array([-0.1, 0.15, 0.05])
    pose = rig.pose({"lower": far, "upper": local}, carried=["upper"])
    assert pose.chain("lower").scale > 1.3 and pose.chain("lower").reached
    up = pose.chain("upper")
    assert up.reached and up.scale == 1.0
    t3 = rig.character.skeleton.index("t3")
    np.testing.assert_allclose(up.points[0], pose.skeleton[t3][:3, 3], atol=1e-12)  # on the stretched skeleton
    rest = np.linalg.norm(np.diff(upper.rest_points, axis=0), axis=1)
    np.testing.assert_allclose(np.linalg.norm(np.diff(up.points, axis=0), axis=1), rest, rtol=1e-12)
    r = up.carrier.as_matrix()[:3, :3]
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.isfinite(pose.positions).all()
