"""``rigkit sample`` and ``rigkit info``: the default character as a valid GLB, and what info reports."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rigkit.cli.main import main
from rigkit.creature import DEFAULT_CHAIN, default_character
from rigkit.gltf import load_character
from support.tooling import require_validator

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args, cwd=None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "RIGKIT_TRACEBACK"}
    return subprocess.run(
        [sys.executable, "-m", "rigkit", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd or ROOT,
        env=env,
        timeout=120,
        check=False,
    )


@pytest.fixture(scope="module")
def sample(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sample") / "salamander.glb"
    assert main(["sample", "--out", str(out)]) == 0
    return out


def test_sample_passes_the_khronos_validator(sample):
    modules = require_validator()
    from rigkit.gltf.validator import validate

    report = validate(sample, modules=modules)
    assert report.errors == 0 and report.warnings == 0, report.summary()


def test_sample_loads_back_as_the_generated_character(sample):
    ref = default_character()
    got = load_character(sample)
    assert got.n_vertices == ref.n_vertices and got.n_faces == ref.n_faces
    np.testing.assert_array_equal(got.faces, ref.faces)
    tol = {"rtol": 0, "atol": 2e-6}  # float32 storage of metre-scale coordinates
    np.testing.assert_allclose(got.vertices, ref.vertices, **tol)
    np.testing.assert_allclose(got.uvs, ref.uvs, **tol)
    np.testing.assert_allclose(got.normals, ref.normals, atol=1e-5)
    assert got.skeleton.names == ref.skeleton.names
    np.testing.assert_array_equal(got.skeleton.parents, ref.skeleton.parents)
    np.testing.assert_allclose(got.skeleton.rest_world, ref.skeleton.rest_world, **tol)
    np.testing.assert_allclose(got.skeleton.inverse_bind, ref.skeleton.inverse_bind, atol=1e-5)
    # weights are stored as normalized unsigned shorts: compare the dense joint weights
    np.testing.assert_allclose(got.dense_weights(), ref.dense_weights(), atol=2e-5)
    assert got.materials[0].base_color_texture == ref.materials[0].base_color_texture
    assert got.materials[0].roughness_factor == pytest.approx(ref.materials[0].roughness_factor)


def test_sample_is_byte_identical_across_processes(sample, tmp_path):
    again = tmp_path / "again.glb"
    proc = _cli("sample", "--out", again)
    assert proc.returncode == 0, proc.stderr
    assert again.read_bytes() == sample.read_bytes()


def test_sample_detail_and_prints_what_it_wrote(tmp_path, capsys):
    out = tmp_path / "small.glb"
    assert main(["sample", "--out", str(out), "--detail", "0.5"]) == 0
    line = capsys.readouterr().out.strip()
    assert str(out) in line and "tail_00" in line
    assert 5_000 < load_character(out).n_vertices < 12_000


def test_info_lists_the_chain(sample, capsys):
    assert main(["info", str(sample)]) == 0
    text = capsys.readouterr().out
    for i in range(12):
        assert f"tail_{i:02d}" in text
    assert f"{DEFAULT_CHAIN[0]} → {DEFAULT_CHAIN[1]}" in text
    chain_rows = text.split("\nchains (")[1].split("\nmesh pieces:")[0].splitlines()[2:]
    assert any(row.split()[0] == "tail" and f"{DEFAULT_CHAIN[0]} → {DEFAULT_CHAIN[1]}" in row for row in chain_rows)
    assert "mesh pieces:" in text
    assert f"{default_character().n_vertices:,} vertices" in text
    # the tree is indented by depth: each tail joint one step deeper than its parent
    indent = {
        ln.strip().split("] ")[1]: len(ln) - len(ln.lstrip())
        for ln in text.splitlines()
        if "] tail_" in ln and "→" not in ln
    }
    assert [indent[f"tail_{i:02d}"] for i in range(12)] == sorted(indent.values())
    assert len(set(indent.values())) == 12


def test_info_json_matches_the_character(sample, capsys):
    assert main(["info", "--json", str(sample)]) == 0
    info = json.loads(capsys.readouterr().out)
    ref = default_character()
    sk = ref.skeleton
    assert [j["name"] for j in info["joints"]] == list(sk.names)
    assert [j["parent"] for j in info["joints"]] == sk.parents.tolist()
    assert info["meshes"][0]["primitives"][0]["vertices"] == ref.n_vertices
    assert info["meshes"][0]["primitives"][0]["triangles"] == ref.n_faces
    assert info["skins"][0]["joints"] == len(sk)
    tail = next(c for c in info["chains"] if c["suggestion"] == "tail")
    assert (tail["root"], tail["tip"], tail["joints"]) == (*DEFAULT_CHAIN, 12)
    assert tail["root_index"] == sk.index(DEFAULT_CHAIN[0])
    assert tail["path"] == [sk.names[j] for j in sk.chain(*DEFAULT_CHAIN)]
    # every chain is a path down the skeleton, and its counts agree with that path
    for c in info["chains"]:
        assert sk.chain(c["root"], c["tip"]) == [sk.index(n) for n in c["path"]]
        assert c["bones"] == c["joints"] - 1 + (c["end_site"] is not None)
        assert c["works"] == (c["problem"] is None)
    # pieces: the salamander is one welded surface, and its tail chain alone reaches it
    pieces = info["pieces"]
    assert pieces["welded"] <= pieces["stored"] and pieces["untouched"] == 0
    assert info["animations"] == []
    assert info["character"]["vertices"] == ref.n_vertices


def test_info_reports_animations(tmp_path, capsys):
    """An exported morph animation shows up with its channel and duration."""
    from rigkit.gltf import export_animation

    ref = default_character(detail=0.3)
    times = np.array([0.0, 0.5, 1.25])
    positions = ref.vertices[None] + np.array([0.0, 0.01, 0.02])[:, None, None]
    out = tmp_path / "anim.glb"
    export_animation(out, ref, times, positions, encoding="morph")
    assert main(["info", "--json", str(out)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert len(info["animations"]) == 1
    anim = info["animations"][0]
    assert anim["duration"] == pytest.approx(1.25)
    assert {c["path"] for c in anim["channels"]} == {"weights"}
    assert main(["info", str(out)]) == 0
    assert "1.250 s" in capsys.readouterr().out


def _one_line_error(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode != 0
    err = proc.stderr.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert err.startswith("rigkit: error:")
    return err


def test_info_on_bad_files_fails_with_one_line(tmp_path):
    garbage = tmp_path / "garbage.glb"
    garbage.write_bytes(b"this is not a glTF file at all")
    assert "garbage.glb" in _one_line_error(_cli("info", garbage))
    assert "missing.glb" in _one_line_error(_cli("info", tmp_path / "missing.glb"))
    broken = tmp_path / "broken.gltf"
    broken.write_text('{"asset": {"version": "2.0"}, "meshes": [{"primitives": "no"}]')
    assert "broken.gltf" in _one_line_error(_cli("info", broken))


def test_sample_failures_leave_nothing_behind(tmp_path):
    existing = tmp_path / "keep.glb"
    existing.write_bytes(b"precious")
    assert "detail" in _one_line_error(_cli("sample", "--out", existing, "--detail", "0"))
    assert existing.read_bytes() == b"precious"
    _one_line_error(_cli("sample", "--out", tmp_path / "no" / "such" / "dir.glb"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.glb"]


@pytest.mark.parametrize("cmd, option", [("sample", "--detail"), ("info", "--json"), ("init", "--force")])
def test_help(cmd, option):
    proc = _cli(cmd, "--help")
    assert proc.returncode == 0 and f"rigkit {cmd}" in proc.stdout and option in proc.stdout


_MUTATIONS = [
    ("animations", lambda j: j["animations"][0]["channels"][0].__setitem__("target", "x")),
    ("animations", lambda j: j["animations"][0].__setitem__("channels", 5)),
    ("animations", lambda j: j["animations"][0]["samplers"][0].__setitem__("input", 999)),
    ("animations", lambda j: j["animations"][0].__setitem__("samplers", [7])),
    ("animations", lambda j: j.__setitem__("animations", {"a": 1})),
    ("materials", lambda j: j["materials"][0]["pbrMetallicRoughness"].__setitem__("metallicFactor", "shiny")),
    ("materials", lambda j: j["materials"].__setitem__(0, "x")),
    ("meshes", lambda j: j["meshes"][0]["primitives"][0].__setitem__("targets", 3)),
    ("skins", lambda j: (j.__setitem__("skins", [{"joints": "x"}]), j["nodes"][0].__setitem__("skin", 0))),
    ("asset", lambda j: j.__setitem__("asset", 7)),
    ("nodes", lambda j: j["nodes"][0].__setitem__("name", 5)),
]


@pytest.fixture(scope="module")
def animated_gltf(tmp_path_factory) -> Path:
    """A small animated .gltf (JSON + .bin) to mutate."""
    from rigkit.gltf import export_animation

    ref = default_character(detail=0.3)
    src = tmp_path_factory.mktemp("animated") / "anim.gltf"
    export_animation(src, ref, np.array([0.0, 1.0]), np.stack([ref.vertices, ref.vertices + 0.01]), encoding="morph")
    return src


@pytest.mark.parametrize("k", range(len(_MUTATIONS)))
def test_info_on_malformed_json_reports_or_refuses_cleanly(animated_gltf, capsys, k):
    """Odd field types either read as absent or give a one-line error naming the file."""
    doc = json.loads(animated_gltf.read_text())
    _MUTATIONS[k][1](doc)
    bad = animated_gltf.with_name(f"mutated{k}.gltf")
    bad.write_text(json.dumps(doc))
    code = main(["info", str(bad)])
    captured = capsys.readouterr()
    if code == 0:
        assert "animations (" in captured.out
    else:
        assert code == 2 and bad.name in captured.err and len(captured.err.strip().splitlines()) == 1


def test_info_names_an_unnamed_clip_as_a_rig_file_calls_it(capsys):
    from support.models import model_path

    # CesiumMan's one animation has no name: a rig's [track] base calls it "animation_0"
    assert main(["info", str(model_path("CesiumMan.glb"))]) == 0
    line = next(s for s in capsys.readouterr().out.splitlines() if s.startswith("  [0]") and "channels" in s)
    assert '"animation_0"' in line, line
