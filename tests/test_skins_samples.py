"""The deformer samples run and report what they claim (harmonic handles, FFD twist, cage bend)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

SAMPLES = Path(__file__).resolve().parent.parent / "samples"


def _run(name, *args):
    res = subprocess.run([sys.executable, str(SAMPLES / name), *args], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    return res.stdout


def _number(pattern, text):
    m = re.search(pattern, text)
    assert m, f"{pattern!r} not in output:\n{text}"
    return float(m.group(1))


def test_harmonic_handles_sample():
    out = _run("harmonic_handles.py", "--rings", "31", "--sections", "16")
    assert _number(r"handle rigidity error: (\S+)", out) < 1e-10
    assert _number(r"k=1: max error (\S+),", out) > 0.01


def test_ffd_twist_sample():
    out = _run("ffd_twist.py", "--n", "6")
    cga = _number(r"worst distortion: CGA-FFD (\S+),", out)
    classic = _number(r"classic FFD (\S+)$", out.strip())
    assert cga < 1e-12 < 0.1 < classic


def test_ffd_twist_sample_reads_a_mesh_file(tmp_path):
    import trimesh

    bar = trimesh.creation.box(extents=[1.0, 1.0, 4.0]).subdivide().subdivide()
    path = tmp_path / "bar.obj"
    bar.export(path)
    out = _run("ffd_twist.py", "--mesh", str(path))
    assert f"{len(bar.vertices)} vertices" in out
    cga = _number(r"worst edge distortion: CGA-FFD (\S+),", out)
    classic = _number(r"classic FFD (\S+)$", out.strip())
    assert cga < classic  # classic FFD shrinks the middle of the twisted bar
    bad = tmp_path / "bar.txt"
    bad.write_text("not a mesh")
    res = subprocess.run(
        [sys.executable, str(SAMPLES / "ffd_twist.py"), "--mesh", str(bad)], capture_output=True, text=True, timeout=120
    )
    assert res.returncode != 0 and "bar.txt" in res.stderr


@pytest.mark.parametrize("resolution", ["24"])
def test_cage_bend_sample(resolution):
    out = _run("cage_bend.py", "--resolution", resolution)
    assert _number(r"row sum - 1\| <= (\S+),", out) < 1e-12
    assert "posed" in out
