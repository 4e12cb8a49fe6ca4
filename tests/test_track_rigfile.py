"""Target tracks and rig description files."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigkit import InputError, Motor, RigError
from rigkit.rig.spec import FORMAT_VERSION, ChainSpec, RigSpec, TrackSpec
from rigkit.rig.track import Track
from skins.fit import fit_key_motors


def test_track_interpolations_hit_keys_and_hold_ends():
    times = np.array([0.0, 1.0, 2.5])
    pts = np.array([[0, 0, 0], [1, 2, 3], [-1, 0, 2]], float)
    for kind in ("linear", "step", "cubic", "swing"):
        tr = Track(times, pts, kind, center=[0.5, -1.0, 0.0] if kind == "swing" else None)
        np.testing.assert_allclose(tr.at(times), pts, atol=1e-12)
        np.testing.assert_allclose(tr.at(-1.0), pts[0], atol=1e-12)
        np.testing.assert_allclose(tr.at(10.0), pts[-1], atol=1e-12)
    np.testing.assert_allclose(Track(times, pts, "linear").at(0.5), [0.5, 1, 1.5])
    np.testing.assert_allclose(Track(times, pts, "step").at(0.99), pts[0])
    assert Track(times, pts).at(np.zeros((4, 2))).shape == (4, 2, 3)


@pytest.mark.parametrize("n_keys", [2, 3, 5])
def test_swing_keeps_keys_at_one_distance_on_their_sphere(n_keys):
    """Keys on a sphere about the center stay on it between keys, where a cubic cuts inside."""
    rng = np.random.default_rng(n_keys)
    center, radius = np.array([0.3, -0.2, 1.0]), 2.5
    base = np.array([0.0, 0.0, 1.0])
    # keys within 60° of one direction: a swing of a few tens of degrees per key
    turns = Rotation.from_rotvec(rng.uniform(-0.5, 0.5, size=(n_keys, 3)))
    keys = center + radius * turns.apply(base)
    times = np.cumsum(rng.uniform(0.3, 1.0, size=n_keys)) - 0.3
    t = np.linspace(times[0], times[-1], 2001)
    swing = Track(times, keys, "swing", center=center)
    np.testing.assert_allclose(swing.at(times), keys, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(swing.at(t) - center, axis=1), radius, rtol=1e-13)
    chord = np.linalg.norm(Track(times, keys, "cubic").at(t) - center, axis=1)
    assert np.abs(chord - radius).max() > 1e-3 * radius  # what the swing is for
    # a swing is covariant: turning and moving the keys and center turns and moves the track
    g = Rotation.from_rotvec([0.2, -0.4, 0.9])
    moved = Track(times, g.apply(keys) + 5.0, "swing", center=g.apply(center) + 5.0)
    np.testing.assert_allclose(moved.at(t), g.apply(swing.at(t)) + 5.0, atol=1e-12)


def test_swing_distances_interpolate_between_keys():
    tr = Track([0.0, 1.0], [[1, 0, 0], [0, 3, 0]], "swing", center=[0, 0, 0])
    assert np.linalg.norm(tr.at(0.5)) == pytest.approx(2.0)
    np.testing.assert_allclose(tr.at(0.5) / 2.0, [np.sqrt(0.5), np.sqrt(0.5), 0.0], atol=1e-12)


@pytest.mark.parametrize(
    "targets,center,match",
    [
        ([[1, 0, 0], [0, 1, 0]], None, "needs a center"),
        ([[1, 0, 0], [0, 1, 0]], [0, np.inf, 0], "finite point"),
        ([[0, 0, 0], [0, 1, 0]], [0, 0, 0], "key 0 .* is at its center"),
        ([[1, 0, 0], [-1, 1e-3, 0]], [0, 0, 0], "half a turn"),
    ],
)
def test_swing_rejects_what_has_no_arc(targets, center, match):
    with pytest.raises(InputError, match=match):
        Track([0.0, 1.0], targets, "swing", center=center)
    with pytest.raises(InputError, match="center is for interpolation 'swing'"):
        Track([0.0, 1.0], targets, "cubic", center=[0, 0, 0])


def test_rig_file_swing_track_turns_about_the_chain_root(tmp_path):
    """A rig file's swing track: offsets from the rest effector, arcs about the chain's root."""
    from rigkit.rig import Rig
    from rigkit.shapes import skinned_tentacle

    character = skinned_tentacle()
    text = (
        'rigkit_rig = 2\n[[chain]]\nname = "arm"\nroot = "t5"\ntip = "t6"\nkeys = 3\ndegree = 2\n'
        '[chain.track]\ninterpolation = "swing"\ntimes = [0.0, 1.0]\ntargets = [[0, 0, 0], [-0.1, 0.3, 0]]\n'
    )
    path = tmp_path / "rig.toml"
    path.write_text(text)
    spec = RigSpec.load(path)
    assert spec.chain("arm").track.interpolation == "swing" and RigSpec.from_toml(spec.to_toml()) == spec
    rig = Rig(character, spec)
    b = rig.binding("arm")
    root = b.rest_points[0]
    track = rig.tracks()["arm"]
    reach = np.linalg.norm(track.at(np.linspace(0, 1, 101)) - root, axis=1)
    np.testing.assert_allclose(reach[0], b.chain.length, rtol=1e-12)
    np.testing.assert_allclose(track.at(1.0), b.rest_effector + np.array([-0.1, 0.3, 0]), atol=1e-12)
    assert np.all(np.diff(reach) * np.sign(reach[-1] - reach[0]) >= -1e-12)  # the distance moves one way


def test_track_frame_times():
    tr = Track([0, 2.0], [[0, 0, 0], [1, 1, 1]])
    ft = tr.frame_times(30)
    assert len(ft) == 61 and ft[-1] == pytest.approx(2.0)
    assert np.all(np.diff(ft) > 0)


@pytest.mark.parametrize(
    "times,targets,kind,match",
    [
        ([0, 0], [[0, 0, 0], [1, 1, 1]], "linear", "strictly increasing"),
        ([0, 1], [[0, 0, 0]], "linear", "one time per target"),
        ([0, 1], [[0, 0, 0], [np.nan, 0, 0]], "linear", "finite"),
        ([0, 1], [[0, 0], [1, 1]], "linear", "shape"),
        ([0, 1], [[0, 0, 0], [1, 1, 1]], "bezier", "interpolation"),
    ],
)
def test_track_rejects_bad_input(times, targets, kind, match):
    with pytest.raises(InputError, match=match):
        Track(times, targets, kind)


def test_rig_file_round_trip(tmp_path):
    arm = ChainSpec(
        name="arm",
        root="shoulder",
        tip=11,
        keys=4,
        degree=3,
        deformer="harmonic",
        cone=80.0,
        pole=(0.1, 1.2, -0.3),
        hinge=("elbow",),
        orientation="hold",
        track=TrackSpec((0.0, 1.0, 2.0), ((0, 0, 0), (0.1, 0.2, 0.3), (0, 0, 0)), "linear", "offset"),
    )
    tail = ChainSpec(name="tail", root="tail_00", tip="tail_11", pole="hip", end_site=False)
    spec = RigSpec(
        chains=(arm, tail),
        character="creature.glb",
        tolerance=2e-3,
        weighting="cotan",
        fps=24.0,
        duration=1.5,
        encoding="pca",
    )
    path = tmp_path / "rig.toml"
    spec.save(path)
    text = path.read_text()
    assert text.startswith(f"rigkit_rig = {FORMAT_VERSION}") and text.count("[[chain]]") == 2
    back = RigSpec.load(path)
    assert back == spec
    assert back.resolve_character() == tmp_path / "creature.glb"
    tr = back.chain("arm").track.track(np.array([1.0, 0, 0]), "arm")
    np.testing.assert_allclose(tr.at(1.0), [1.1, 0.2, 0.3])


def test_version_1_files_still_load(tmp_path):
    path = tmp_path / "tail.rig.toml"
    path.write_text("""rigkit_rig = 1
character = "creature.glb"
[chain]
root = "tail_00"
tip = "tail_11"
[region]
source = "skin"
threshold = 0.05
[spline]
keys = 6
[deformer]
kind = "harmonic"
[ik]
cone = 30.0
tolerance = 0.002
[track]
space = "world"
times = [0.0, 1.0]
targets = [[0, 0, 0], [1, 2, 3]]
[bake]
fps = 12
""")
    spec = RigSpec.load(path)
    assert spec.version == 1 and len(spec.chains) == 1
    c = spec.chains[0]
    assert (c.name, c.root, c.tip, c.keys, c.deformer, c.cone, c.threshold) == (
        "chain",
        "tail_00",
        "tail_11",
        6,
        "harmonic",
        30.0,
        0.05,
    )
    assert c.end_site is False and c.track.space == "world" and spec.fps == 12 and spec.tolerance == 0.002
    # saved again, it is a version-2 file that reads back to the same rig
    spec.save(tmp_path / "v2.toml")
    again = RigSpec.load(tmp_path / "v2.toml")
    assert again.chains == spec.chains and again.version == 2


V2 = "rigkit_rig = 2\n[[chain]]\nname = 'a'\nroot = 'r'\ntip = 't'\n"


@pytest.mark.parametrize(
    "text,match",
    [
        ("[chain]\nroot='a'\ntip='b'\n", "format version"),
        ("rigkit_rig = 3\n", "version 3 is not supported"),
        ("rigkit_rig = true\n", "version True is not supported"),
        ("rigkit_rig = 1\n[chain]\nroot='a'\n", "needs root and tip"),
        ("rigkit_rig = 1\n", "needs root and tip"),
        ("rigkit_rig = 2\n", r"no \[\[chain\]\]"),
        ("rigkit_rig = 2\n[chain]\nroot='a'\n", "array of tables"),
        ("rigkit_rig = 1\n[chain]\nroot='a'\ntip='b'\n[spline]\nkeyz=3\n", "unknown key"),
        ("rigkit_rig = 1\n[chain]\nroot='a'\ntip='b'\n[deformer]\nkind='lbs'\n", "deformer"),
        ("rigkit_rig = 1\n[chain]\nroot='a'\ntip='b'\n[spline]\nkeys='five'\n", "keys"),
        ("rigkit_rig = 1\n[chain]\npositions=[[0,0,0],[1,2]]\n", "positions"),
        ("rigkit_rig = 1\n[chain\n", "invalid TOML"),
        (V2 + "keys = 1\n", "keys must be at least 2"),
        (V2 + "cone = true\n", "cone = True is invalid"),
        (V2 + "tip = -1\n", "negative|Cannot overwrite"),
        (V2 + "orientation = 'free'\n", "orientation"),
        (V2 + "bogus = 1\n", "unknown key"),
        (V2 + "[chain.track]\ntimes = [0, 1]\ntargets = [[0, 0, 0]]\n", "as many targets as times"),
        (V2 + "[chain.track]\ntimes = [0, 1]\n", "both times and targets"),
        (V2 + "[[chain]]\nname = 'a'\nroot = 'r'\ntip = 't'\n", "used twice"),
        (V2 + "[bake]\nfps = true\n", "fps = True is invalid"),
        (V2 + "[bake]\nfps = 0\n", "fps must be positive"),
        (V2 + "[chain.region]\nthreshold = -1.0\n", "threshold"),
        (V2 + "pole = [1, 2]\n", "pole"),
        ("rigkit_rig = 2\n" + "a = " + "[" * 2000 + "]" * 2000 + "\n", "invalid TOML|unknown key"),
    ],
)
def test_rig_file_errors_name_file_and_field(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(RigError, match=match) as info:
        RigSpec.load(path)
    assert str(path) in str(info.value)
    assert "\n" not in str(info.value) and len(str(info.value)) < 400


def test_rig_spec_with_changes_every_chain_and_single_builds_one():
    spec = RigSpec.single(root="a", tip="b", keys=4, fps=24.0)
    assert spec.chains[0].keys == 4 and spec.fps == 24.0
    two = RigSpec(chains=(ChainSpec(name="x", root="a", tip="b"), ChainSpec(name="y", root="c", tip="d")))
    changed = two.with_(deformer="harmonic", encoding="skin")
    assert [c.deformer for c in changed.chains] == ["harmonic", "harmonic"] and changed.encoding == "skin"
    assert [c.name for c in changed.chains] == ["x", "y"]
    with pytest.raises(RigError, match="no chain named"):
        two.chain("z")


def test_missing_rig_file_is_a_rig_error(tmp_path):
    with pytest.raises(RigError, match="cannot read"):
        RigSpec.load(tmp_path / "nope.toml")


def test_fit_with_fixed_first_key_holds_it_exactly():
    rng = np.random.default_rng(3)
    q = Motor.exp(rng.normal(size=(9, 6)) * 0.3)
    lam = np.linspace(0, 1, 9)
    free = fit_key_motors(q, 5, parameters=lam)
    held = fit_key_motors(q, 5, parameters=lam, fixed={0: Motor.identity()})
    np.testing.assert_array_equal(held.key_logs[0], 0.0)
    np.testing.assert_allclose(held.evaluate(0.0).as_array(), Motor.identity().as_array(), atol=1e-15)
    # the constrained optimum can only be worse than the free one, and the free keys are optimal:
    assert held.rms >= free.rms - 1e-12
    a = held.basis(lam)
    grad = a[:, 1:].T @ (a @ held.key_logs - held.joint_logs)
    assert np.abs(grad).max() < 1e-10
    with pytest.raises(InputError):
        fit_key_motors(q, 5, parameters=lam, fixed={7: Motor.identity()})


def test_key_fitter_reuses_its_factorization_and_matches_fit_key_motors():
    from skins.bases import bspline
    from skins.fit import KeyFitter

    rng = np.random.default_rng(4)
    lam = np.linspace(0, 1, 10)
    basis = bspline(5, 3)
    fitter = KeyFitter(basis, lam, fixed={0: Motor.identity()})
    for _ in range(3):
        q = Motor.exp(np.cumsum(rng.normal(size=(10, 6)) * 0.2, axis=0))
        a = fitter.fit(q)
        b = fit_key_motors(q, basis=basis, parameters=lam, fixed={0: Motor.identity()})
        np.testing.assert_allclose(a.key_logs, b.key_logs, atol=1e-13)
        assert a.method == b.method == "cholesky"
    with pytest.raises(InputError, match="expected 10 motors"):
        fitter.fit(q[:5])


def test_key_fitter_per_call_fixed_values_hold_exactly():
    from skins.bases import bspline
    from skins.fit import KeyFitter

    rng = np.random.default_rng(5)
    lam = np.linspace(0, 1, 8)
    fitter = KeyFitter(bspline(5, 3), lam, fixed={0: Motor.identity(), 4: Motor.identity()})
    q = Motor.exp(np.cumsum(rng.normal(size=(8, 6)) * 0.2, axis=0))
    fit = fitter.fit(q, fixed={4: q[-1]})
    # a clamped spline ends on its last key: the path ends exactly on the last motor
    assert fit.evaluate(1.0).approx_equal(q[-1], atol=1e-12)
    np.testing.assert_array_equal(fit.key_logs[0], 0.0)
    with pytest.raises(InputError, match="not held"):
        fitter.fit(q, fixed={2: q[3]})
