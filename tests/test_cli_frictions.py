"""The command-line frictions of issue #15, one test each."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rigkit.cli.main import main
from rigkit.gltf import save_character
from rigkit.rig import ChainSpec, Rig, RigSpec
from rigkit.shapes import skinned_tentacle


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rigkit: error: "), err
    return err


@pytest.mark.parametrize("command", ["preview", "render"])
def test_rig_files_are_toml_in_the_help(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = capsys.readouterr().out
    assert "(TOML)" in out and "JSON) for FILE" not in out


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: rigkit") and "COMMAND" in err


def test_a_mistyped_command_suggests_the_closest(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["bakee", "x.glb"])
    assert exit_.value.code == 2
    assert "unknown command 'bakee' (did you mean 'bake'?)" in capsys.readouterr().err


def test_a_mistyped_option_gets_the_commands_usage_and_a_suggestion(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["demo", "--encdoing", "pca"])
    err = capsys.readouterr().err
    assert exit_.value.code == 2
    assert err.startswith("usage: rigkit demo") and "(did you mean '--encoding'?)" in err


def test_preview_of_a_missing_file_says_so(tmp_path, capsys):
    assert main(["preview", str(tmp_path / "nope.glb")]) == 2
    assert "nope.glb: no such file" in one_line_error(capsys)


def test_out_dir_that_does_not_exist_says_so(tmp_path, capsys):
    assert main(["preview", "--out-dir", str(tmp_path / "missing")]) == 2
    assert "no such folder" in one_line_error(capsys)
    (tmp_path / "file").write_text("")
    assert main(["preview", "--out-dir", str(tmp_path / "file")]) == 2
    assert "is a file, not a folder" in one_line_error(capsys)


def _run(argv: list[str], env: dict) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "rigkit", *argv], capture_output=True, text=True, timeout=300, env={**os.environ, **env}
    )


def test_a_display_with_no_server_is_one_line(tmp_path):
    r = _run(["preview"], {"DISPLAY": ":987", "RIGKIT_GL": ""})
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "DISPLAY=:987" in r.stderr and "Traceback" not in r.stderr


def test_x11_render_without_a_display_advises_the_display_not_mesa(tmp_path):
    r = _run(["render", "--out", str(tmp_path / "x.png"), "--size", "32x32"], {"DISPLAY": "", "RIGKIT_GL": "x11"})
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "DISPLAY=unset" in r.stderr and "RIGKIT_GL=egl" in r.stderr and "install Mesa" not in r.stderr


def test_a_chain_typo_names_the_file_and_field_and_suggests_the_joint(tmp_path, capsys):
    char = tmp_path / "tentacle.glb"
    save_character(char, skinned_tentacle())
    rig = tmp_path / "rig.toml"
    RigSpec(chains=(ChainSpec(name="arm", root="t0", tip="t66", keys=4),)).save(rig)
    assert main(["bake", str(char), "--rig", str(rig), "--out", str(tmp_path / "o.glb"), "--quiet"]) == 2
    err = one_line_error(capsys)
    assert f"{rig}: chain 'arm': tip = 't66'" in err and "(did you mean 't6'?)" in err


def test_cheap_checks_come_before_the_work(tmp_path, capsys):
    for argv, what in [
        (["sample", "--out", str(tmp_path / "s.obj")], "must end in .glb or .gltf"),
        (["demo", "--detail", "0.1", "--out", str(tmp_path / "d.glb")], "detail must be a number in [0.25, 4]"),
        (["demo", "--fps", "0", "--out", str(tmp_path / "d.glb")], "--fps must be a positive number"),
        (["demo", "--out", str(tmp_path / "d.obj")], "must end in .glb or .gltf"),
    ]:
        start = time.process_time()
        assert main(argv) == 2
        assert what in one_line_error(capsys)
        # no character was generated: a fraction of the work it takes (counted in CPU time
        # of this process, which a generated mesh would dominate), not a timing of the machine
        assert time.process_time() - start < 0.5, argv
    assert not list(tmp_path.iterdir())


def test_demo_with_duration_zero_says_one_still_pose(tmp_path, capsys):
    assert (
        main(
            [
                "demo",
                "--detail",
                "0.25",
                "--duration",
                "0",
                "--no-validate",
                "--quiet",
                "--out",
                str(tmp_path / "d.glb"),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert re.search(r"^frames +1 \(a still pose at 0 s\)", out, re.M) and "at 0 fps" not in out


def test_a_target_out_of_reach_is_flagged_with_a_note():
    rig = Rig(skinned_tentacle(), RigSpec.single(name="arm", root="t0", tip="t6", keys=4))
    near = rig.pose(rig.rest_target + np.array([-0.3, 0.3, 0.0]))
    assert near.reached and near.notes == () and "MISSED" not in repr(near)
    far = rig.pose(rig.rest_target + np.array([0.0, 40.0, 0.0]))
    assert not far.reached and not far.chain("arm").reached and far.error > 30
    assert far.notes == (f"chain 'arm' missed its target by {far.error:.3g} (out of reach?)",)
    assert "arm error" in repr(far) and "MISSED" in repr(far)


def test_rig_repr_says_what_it_is():
    rig = Rig(skinned_tentacle(), RigSpec.single(name="arm", root="t0", tip="t6", keys=4))
    assert repr(rig) == "Rig('tentacle': 768 vertices, 1 chain(s) 'arm' ('t0' → 't6'); spline deformer)"


def test_the_readmes_python_examples_run_verbatim(tmp_path, monkeypatch):
    """Every Python example of the README (rig, motors, IK, fields, deformers) runs as written."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, re.S)
    assert len(blocks) >= 5
    monkeypatch.chdir(tmp_path)  # the rig example writes take.glb
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {"__name__": "readme"})
    assert (tmp_path / "take.glb").is_file()


def test_the_readme_rig_file_rigs_cesiumman_and_every_chain_reaches_its_targets():
    """The README's rig file, as written, loads and bakes on the character it names."""
    from rigkit.cli.bake import missed_frames
    from rigkit.rig import Rig, RigSpec
    from support.models import load_model

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    (text,) = (b for b in re.findall(r"```toml\n(.*?)```", readme, re.S) if b.startswith("rigkit_rig"))
    spec = RigSpec.from_toml(text)
    assert spec.character == "CesiumMan.glb" and len(spec.chains) >= 3
    rig = Rig(load_model("CesiumMan.glb"), spec)
    frames = rig.bake(fps=10)
    assert missed_frames(rig, frames) == []
    assert np.linalg.norm(frames.positions - rig.rest_positions, axis=2).max() > 0.02 * rig.character.diagonal


@pytest.mark.parametrize("command", ["bake", "preview", "render"])
def test_a_rig_file_given_as_a_second_positional_says_how_to_give_it(command, capsys):
    args = [command, "man.glb", "man.toml"] + (["--out", "x.png"] if command == "render" else [])
    with pytest.raises(SystemExit) as exit_:
        main(args)
    err = capsys.readouterr().err
    assert exit_.value.code == 2
    assert f"a rig file is given with --rig: rigkit {command} man.glb --rig man.toml" in err, err
