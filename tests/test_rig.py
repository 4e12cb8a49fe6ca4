"""The rig end to end: target → FABRIK → fit → deformer → glTF, from Python and the CLI."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from rigkit import Motor, RigError
from rigkit.gltf import Character, Skeleton, load_character, save_character
from rigkit.rig import Rig, default_rig
from rigkit.rig.spec import RigSpec
from rigkit.shapes import skinned_tentacle
from rigkit.rig.track import Track
from support.tooling import require_validator


def tentacle_character() -> Character:
    return skinned_tentacle()


@pytest.fixture(scope="module")
def tentacle_rig():
    return Rig(tentacle_character(), RigSpec(chain_root="t0", chain_tip="t6", keys=5))


@pytest.fixture(scope="module")
def creature_rig():
    return default_rig(0.4)


def test_rest_pose_is_exact(tentacle_rig, creature_rig):
    for rig in (tentacle_rig, creature_rig):
        for deformer in rig.deformers:
            p = rig.pose(rig.rest_target, deformer=deformer, warm=False)
            diag = rig.character.diagonal
            np.testing.assert_allclose(p.positions, rig.rest_positions, rtol=0, atol=1e-12 * diag)
            np.testing.assert_allclose(p.joints, rig.chain.positions, atol=1e-15)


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
    assert np.all(np.diff(ring_means[:-2]) > 0)  # the tip handle itself is rigid (u = 1)
    # and follows the chord parameter of the chain closely on a uniform tube
    x = rig.rest_positions[reg, 0]
    assert np.abs(u[reg] - np.clip(x / 2.0, 0, 1)).max() < 0.12
    # the map's purpose: on a tapering limb λ runs ahead of the chain parameter; u does not
    assert np.abs(u[reg] - np.clip(x / 2.0, 0, 1)).mean() < 0.5 * np.abs(lam[reg] - np.clip(x / 2.0, 0, 1)).mean()
    hw = np.stack([f[k] for k in f if k.startswith("harmonic_")], axis=1)
    np.testing.assert_allclose(hw.sum(axis=1), 1.0, atol=1e-10)


def test_monotone_map_degenerate_field_falls_back_to_lambda():
    from rigkit.rig.rig import _monotone_map

    f = _monotone_map(np.zeros(50), np.linspace(0, 1, 50))
    np.testing.assert_allclose(f(np.array([0.0, 0.3, 1.0])), [0.0, 0.3, 1.0])


@pytest.mark.parametrize("deformer", ["spline", "harmonic"])
def test_pose_follows_target(tentacle_rig, deformer):
    rig = tentacle_rig
    target = np.array([1.2, 0.9, 0.3])
    p = rig.pose(target, deformer=deformer, warm=False)
    L = rig.chain.length
    assert p.error <= rig.spec.tolerance * L + 1e-12
    np.testing.assert_allclose(np.linalg.norm(np.diff(p.joints, axis=0), axis=1), rig.chain.lengths, rtol=1e-12)
    # vertices outside the region never move
    fixed = np.setdiff1d(np.arange(len(p.positions)), rig.region)
    np.testing.assert_array_equal(p.positions[fixed], rig.rest_positions[fixed])
    # the deformed tip ring surrounds the solved tip joint
    tip_ring = rig.rest_positions[:, 0] > 1.99
    centre = p.positions[tip_ring].mean(axis=0)
    assert np.linalg.norm(centre - p.joints[-1]) < 0.05 * L
    # the spline path runs along the solved chain
    d = np.min(np.linalg.norm(p.path[:, None] - p.joints[None], axis=2), axis=0)
    assert d.max() < 0.05 * L
    assert np.all(np.isfinite(p.normals))
    np.testing.assert_allclose(np.linalg.norm(p.normals, axis=1), 1.0, atol=1e-12)


def test_more_keys_fit_the_chain_better():
    c = tentacle_character()
    target = [1.2, 0.9, 0.3]
    resid = []
    for k in (3, 5, 8):  # 8 = every fit sample: interpolation
        rig = Rig(c, RigSpec(chain_root="t0", chain_tip="t6", keys=k))
        p = rig.pose(target, warm=False)
        resid.append(p.fit_residual)
        tip = rig.rest_positions[:, 0] > 1.99
        tip_miss = np.linalg.norm(p.positions[tip].mean(axis=0) - p.joints[-1])
    assert resid[0] > resid[1] > resid[2]
    assert resid[2] < 1e-12 and tip_miss < 1e-12


@pytest.mark.parametrize("deformer,tol", [("harmonic", 1e-12), ("spline", 1e-6)])
def test_global_rigid_motion_is_covariant(deformer, tol):
    """Moving the whole character and target rigidly moves the posed mesh by the same motion
    (to rounding; the spline path's tabulated fast path is within its 5e-7·diagonal bound,
    and its grid adapts to an axis-aligned box, so two placements differ within twice that)."""
    base = tentacle_character()
    g = Motor.from_rotvec([0.3, -1.1, 0.4], [2.0, -1.0, 0.5])
    sk = base.skeleton
    moved = Character(vertices=g.apply(base.vertices), faces=base.faces, uvs=base.uvs, materials=base.materials,
                      skeleton=Skeleton(sk.names, sk.parents, g.as_matrix() @ sk.rest_world),
                      joints=base.joints, weights=base.weights)
    spec = RigSpec(chain_root="t0", chain_tip="t6", keys=4, deformer=deformer)
    a, b = Rig(base, spec), Rig(moved, spec)
    target = np.array([1.0, 1.0, -0.4])
    pa = a.pose(target, warm=False)
    pb = b.pose(g.apply(target), warm=False)
    np.testing.assert_allclose(pb.joints, g.apply(pa.joints), atol=1e-12)
    np.testing.assert_allclose(pb.positions, g.apply(pa.positions), rtol=0, atol=tol * base.diagonal)


def test_warm_start_gives_continuous_motion(tentacle_rig):
    rig = tentacle_rig
    rig.reset()
    t = np.linspace(0, 1, 60)
    targets = np.stack([2.0 - 0.8 * t, 0.9 * np.sin(np.pi * t), 0.3 * t], axis=1)
    prev = rig.rest_positions
    steps = []
    for tgt in targets:
        p = rig.pose(tgt)
        steps.append(np.abs(p.positions - prev).max())
        prev = p.positions
    target_step = np.linalg.norm(np.diff(targets, axis=0), axis=1).max()
    assert max(steps[1:]) < 4 * target_step


def test_bake_and_export_validates(tmp_path, creature_rig):
    modules = require_validator()
    from rigkit.gltf.validator import validate

    rig = creature_rig
    track = Track([0.0, 0.5, 1.0], [rig.rest_target, rig.rest_target + [0.1, 0.25, 0.15], rig.rest_target])
    frames = rig.bake(track, fps=10)
    assert frames.positions.shape == (11, rig.character.n_vertices, 3)
    np.testing.assert_allclose(frames.positions[0], rig.rest_positions, rtol=0, atol=1e-12 * rig.character.diagonal)
    for encoding in ("morph", "pca", "skin"):
        out = tmp_path / f"tail_{encoding}.glb"
        report = rig.export(out, frames, encoding=encoding)
        v = validate(out, modules=modules)
        assert v.ok, (encoding, v.summary())
        assert report.frames == 11
        loaded = load_character(out)
        assert loaded.n_vertices == rig.character.n_vertices


def test_bad_rig_inputs_raise_rig_errors():
    c = tentacle_character()
    with pytest.raises(RigError, match="no joint named"):
        Rig(c, RigSpec(chain_root="t0", chain_tip="nope"))
    with pytest.raises(RigError, match="not a descendant|single joint"):
        Rig(c, RigSpec(chain_root="t3", chain_tip="t1"))
    with pytest.raises(RigError, match="keys"):
        Rig(c, RigSpec(chain_root="t0", chain_tip="t2", keys=9))
    rig = Rig(c, RigSpec(chain_root="t0", chain_tip="t6"))
    with pytest.raises(RigError, match="unknown deformer"):
        rig.set_deformer("lbs")


def test_explicit_positions_and_distance_region():
    c = tentacle_character()
    bare = Character(vertices=c.vertices, faces=c.faces)  # no skeleton at all
    spec = RigSpec(chain_positions=tuple(map(tuple, np.stack([np.linspace(0, 2, 6), np.zeros(6), np.zeros(6)], 1))),
                   region="distance", radius=0.5, keys=4)
    rig = Rig(bare, spec)
    p = rig.pose([1.0, 1.2, 0.0], warm=False)
    assert p.error < 1e-2
    with pytest.raises(RigError, match="skinned character"):
        Rig(bare, RigSpec(chain_positions=spec.chain_positions))


# ------------------------------------------------------------------------ command line
def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "rigkit", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


def test_cli_bake_rigs_a_skinned_gltf_from_its_skeleton(tmp_path):
    require_validator()
    char = tmp_path / "tentacle.glb"
    save_character(char, tentacle_character())
    rig = tmp_path / "tentacle.rig.toml"
    RigSpec(character="tentacle.glb", chain_root="t0", chain_tip="t6", keys=4,
            track_times=(0.0, 0.5, 1.0), track_targets=((0, 0, 0), (-0.8, 0.9, 0.2), (0, 0, 0)),
            fps=12.0, encoding="morph").save(rig)
    out = tmp_path / "baked.glb"
    frames = tmp_path / "frames.npz"
    r = run_cli("bake", char, "--rig", rig, "--out", out, "--save-frames", frames, "--quiet")
    assert r.returncode == 0, r.stderr
    assert "validator   0 errors, 0 warnings" in r.stdout
    data = np.load(frames)
    assert data["positions"].shape == (13, tentacle_character().n_vertices, 3)
    np.testing.assert_allclose(data["times"], np.arange(13) / 12.0)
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


def test_cli_demo_small(tmp_path):
    require_validator()
    r = run_cli("demo", "--detail", "0.3", "--duration", "0.5", "--fps", "8", "--encoding", "pca", "--out",
                tmp_path / "demo.glb", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "validator   0 errors, 0 warnings" in r.stdout
    assert (tmp_path / "demo.glb").stat().st_size > 0


def test_cli_help_for_every_command():
    for cmd in ("demo", "bake", "info", "sample"):
        r = run_cli(cmd, "--help")
        assert r.returncode == 0 and "usage" in r.stdout


def test_cli_output_into_a_closed_pipe_is_not_an_error(tmp_path):
    char = tmp_path / "t.glb"
    save_character(char, tentacle_character())
    # `true` exits without reading: every write of rigkit meets a closed pipe
    p = subprocess.run(f"{sys.executable} -m rigkit info {char} | true", shell=True, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0 and "error" not in p.stderr.lower()
