"""Target tracks and rig description files."""

from __future__ import annotations

import numpy as np
import pytest

from rigkit import InputError, Motor, RigError
from rigkit.rig.spec import FORMAT_VERSION, RigSpec
from rigkit.rig.track import Track
from skins.fit import fit_key_motors


def test_track_interpolations_hit_keys_and_hold_ends():
    times = np.array([0.0, 1.0, 2.5])
    pts = np.array([[0, 0, 0], [1, 2, 3], [-1, 0, 2]], float)
    for kind in ("linear", "step", "cubic"):
        tr = Track(times, pts, kind)
        np.testing.assert_allclose(tr.at(times), pts, atol=1e-12)
        np.testing.assert_allclose(tr.at(-1.0), pts[0])
        np.testing.assert_allclose(tr.at(10.0), pts[-1], atol=1e-12)
    np.testing.assert_allclose(Track(times, pts, "linear").at(0.5), [0.5, 1, 1.5])
    np.testing.assert_allclose(Track(times, pts, "step").at(0.99), pts[0])
    assert Track(times, pts).at(np.zeros((4, 2))).shape == (4, 2, 3)


def test_track_frame_times():
    tr = Track([0, 2.0], [[0, 0, 0], [1, 1, 1]])
    ft = tr.frame_times(30)
    assert len(ft) == 61 and ft[-1] == pytest.approx(2.0)
    assert np.all(np.diff(ft) > 0)


@pytest.mark.parametrize("times,targets,kind,match", [
    ([0, 0], [[0, 0, 0], [1, 1, 1]], "linear", "strictly increasing"),
    ([0, 1], [[0, 0, 0]], "linear", "one time per target"),
    ([0, 1], [[0, 0, 0], [np.nan, 0, 0]], "linear", "finite"),
    ([0, 1], [[0, 0], [1, 1]], "linear", "shape"),
    ([0, 1], [[0, 0, 0], [1, 1, 1]], "bezier", "interpolation"),
])
def test_track_rejects_bad_input(times, targets, kind, match):
    with pytest.raises(InputError, match=match):
        Track(times, targets, kind)


def test_rig_file_round_trip(tmp_path):
    spec = RigSpec(character="creature.glb", chain_root="tail_00", chain_tip=11, keys=6, degree=3,
                   deformer="harmonic", track_times=(0.0, 1.0, 2.0),
                   track_targets=((0, 0, 0), (0.1, 0.2, 0.3), (0, 0, 0)), fps=24.0, duration=1.5,
                   encoding="pca")
    path = tmp_path / "tail.rig.toml"
    spec.save(path)
    back = RigSpec.load(path)
    assert back == spec
    assert back.resolve_character() == tmp_path / "creature.glb"
    tr = back.track(rest_tip=np.array([1.0, 0, 0]))
    np.testing.assert_allclose(tr.at(1.0), [1.1, 0.2, 0.3])
    assert path.read_text().startswith(f"rigkit_rig = {FORMAT_VERSION}")


@pytest.mark.parametrize("text,match", [
    ("[chain]\nroot='a'\ntip='b'\n", "format version"),
    ("rigkit_rig = 2\n[chain]\nroot='a'\ntip='b'\n", "version 2 is not supported"),
    ("rigkit_rig = 1\n[chain]\nroot='a'\n", "both root and tip"),
    ("rigkit_rig = 1\n", r"\[chain\] needs"),
    ("rigkit_rig = 1\n[chain]\nroot='a'\ntip='b'\n[spline]\nkeyz=3\n", "unknown key"),
    ("rigkit_rig = 1\n[chain]\nroot='a'\ntip='b'\n[deformer]\nkind='lbs'\n", "deformer.kind"),
    ("rigkit_rig = 1\n[chain]\nroot='a'\ntip='b'\n[spline]\nkeys='five'\n", "spline.keys"),
    ("rigkit_rig = 1\n[chain]\npositions=[[0,0,0],[1,2]]\n", "chain.positions"),
    ("rigkit_rig = 1\n[chain\n", "invalid TOML"),
])
def test_rig_file_errors_name_file_and_field(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(RigError, match=match) as info:
        RigSpec.load(path)
    assert str(path) in str(info.value)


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
