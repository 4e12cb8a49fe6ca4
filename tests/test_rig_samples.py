"""The rig samples run from a fresh process and produce what they say."""

import re
import subprocess
import sys
from pathlib import Path

from rigkit.gltf import load_character
from support.tooling import require_validator

SAMPLES = Path(__file__).resolve().parent.parent / "samples"


def run_sample(name, *args, cwd):
    res = subprocess.run(
        [sys.executable, str(SAMPLES / name), *map(str, args)], capture_output=True, text=True, timeout=300, cwd=cwd
    )
    assert res.returncode == 0, res.stderr
    return res.stdout


def test_pose_tail_sample(tmp_path):
    modules = require_validator()
    from rigkit.gltf.validator import validate

    out = run_sample("pose_tail.py", tmp_path / "tail.glb", cwd=tmp_path)
    assert "body untouched: True" in out
    assert validate(tmp_path / "tail.glb", modules=modules).ok


def test_spline_vs_harmonic_sample(tmp_path):
    out = run_sample("spline_vs_harmonic.py", "--png", tmp_path, cwd=tmp_path)
    offsets = [float(x) for x in re.findall(r"path-to-joints (\S+) of", out)]
    assert len(offsets) == 2 and max(offsets) < 0.02
    mean = float(re.search(r"spline vs harmonic: mean (\S+),", out).group(1))
    assert 0 < mean < 0.02  # they differ, but both follow the same chain
    from rigkit.images import decode_image

    for name in ("spline", "harmonic"):
        img = decode_image((tmp_path / f"{name}.png").read_bytes(), where=name)
        assert img.shape[:2] == (540, 960)
        assert (img.reshape(-1, img.shape[2]) != img[0, 0]).any(axis=1).mean() > 0.02  # the character shows


def test_rig_from_skeleton_sample(tmp_path):
    modules = require_validator()
    from rigkit.gltf.validator import validate

    out = run_sample("rig_from_skeleton.py", tmp_path, cwd=tmp_path)
    err = float(re.search(r"max error (\S+) of the diagonal", out).group(1))
    assert err < 0.01
    baked = tmp_path / "tentacle-baked.glb"
    assert validate(baked, modules=modules).ok
    assert load_character(baked).n_vertices == load_character(tmp_path / "tentacle.glb").n_vertices


def test_stretchy_tail_sample(tmp_path):
    out = run_sample("stretchy_tail.py", "--png", tmp_path / "tail.png", cwd=tmp_path)
    rows = dict(re.findall(r"^(\w+)\s+stretch (.*)$", out, flags=re.M))
    assert set(rows) == {"rigid", "stretchy", "twisted"}

    def field(label, name):
        return float(re.search(rf"{name} x?(\S+)", rows[label]).group(1))

    assert float(rows["rigid"].split()[0]) == 1.0 and field("rigid", "length") == 1.0
    assert field("rigid", "by") > 0.3  # the rigid tail stops short of the target
    assert float(rows["stretchy"].split()[0]) == 1.4 and field("stretchy", "by") < 1e-3
    assert field("stretchy", "length") == 1.4
    assert abs(field("stretchy", "60%") - 1.4**-0.5) < 0.01  # thinner across, volume kept
    # a twist turns the tail about its length: the same reach, length and thickness as stretchy
    assert float(rows["twisted"].split()[0]) == 1.4 and field("twisted", "by") < 1e-3
    assert field("twisted", "length") == 1.4
    assert abs(field("twisted", "60%") - field("stretchy", "60%")) < 0.01
    from rigkit.images import decode_image

    img = decode_image((tmp_path / "tail.png").read_bytes(), where="tail.png")
    assert img.shape[:2] == (600, 2400)
    for half in (img[:, :800], img[:, 800:1600], img[:, 1600:]):  # each variant shows
        assert (half.reshape(-1, img.shape[2]) != img[0, 0]).any(axis=1).mean() > 0.02
