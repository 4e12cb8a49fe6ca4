"""``rigkit info`` on huge and deep skeletons: linear work, no recursion on the input's depth."""

from __future__ import annotations

import base64
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rigkit.cli import info
from rigkit.cli.main import main
from rigkit.gltf import Limits
from rigkit.gltf.accessors import BufferBuilder


def skeleton_file(path: Path, parents: list[int]) -> Path:
    """A skinned triangle on a skeleton of one node per joint (``parents[j] < j`` or −1)."""
    b = BufferBuilder()
    pos = b.add_accessor(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32), minmax=True)
    joints = b.add_accessor(np.array([[0, 0, 0, 0], [1, 0, 0, 0], [min(2, len(parents) - 1), 0, 0, 0]], np.uint16))
    weights = b.add_accessor(np.tile(np.float32([1, 0, 0, 0]), (3, 1)))
    nodes: list[dict] = [{"name": f"j{j}", "translation": [0.0, 0.01, 0.0]} for j in range(len(parents))]
    for j, p in enumerate(parents):
        if p >= 0:
            nodes[p].setdefault("children", []).append(j)
    n = len(nodes)
    nodes.append({"mesh": 0, "skin": 0})
    blob = b.blob()
    doc = {
        "asset": {"version": "2.0"},
        "meshes": [{"primitives": [{"attributes": {"POSITION": pos, "JOINTS_0": joints, "WEIGHTS_0": weights}}]}],
        "nodes": nodes,
        "skins": [{"joints": list(range(n))}],
        "scenes": [{"nodes": [j for j, p in enumerate(parents) if p < 0] + [n]}],
        "buffers": [{"byteLength": len(blob), "uri": "data:;base64," + base64.b64encode(blob).decode()}],
        "bufferViews": b.views,
        "accessors": b.accessors,
    }
    path.write_text(json.dumps(doc))
    return path


def limbs(n: int, arm: int = 5) -> list[int]:
    """A root with arms of ``arm`` joints: many runs, branch points and leaves."""
    return [-1] + [0 if (j - 1) % arm == 0 else j - 1 for j in range(1, n)]


def test_a_joint_chain_deeper_than_the_recursion_limit(tmp_path, capsys):
    path = skeleton_file(tmp_path / "deep.gltf", [j - 1 for j in range(1100)])
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(150)  # far below the chain's 1,100 levels: any recursion on depth fails
    try:
        code = main(["info", str(path)])
    finally:
        sys.setrecursionlimit(limit)
    out = capsys.readouterr().out
    assert code == 0
    assert re.search(r"j0 → j1099 +1100 ", out)
    lines = out.splitlines()
    deepest = next(line for line in lines if line.endswith("] j1099"))
    assert deepest.startswith(" " * (2 + 2 * info.MAX_INDENT) + "(depth 1099) [")  # indented, then labelled


def _events(path: Path) -> int:
    """Python and C calls made by ``describe`` + ``format_summary``: a count of work, not a time."""
    count = 0

    def profile(frame, event, arg):
        nonlocal count
        if event in ("call", "c_call"):
            count += 1

    sys.setprofile(profile)
    try:
        info.format_summary(info.describe(path, limits=Limits(joints=100_000)))
    finally:
        sys.setprofile(None)
    return count


def test_info_work_grows_linearly_with_the_joints(tmp_path):
    """Ten times the joints costs about ten times the calls (it was quadratic: 100,000 joints took 162 s)."""
    small = _events(skeleton_file(tmp_path / "small.gltf", limbs(1_000)))
    large = _events(skeleton_file(tmp_path / "large.gltf", limbs(10_000)))
    assert large / small < 11.0, (small, large)


def test_100k_joints_are_described(tmp_path):
    """The issue's case: a 100,000-joint skeleton is listed joint by joint (it took 162 s)."""
    n = 100_000
    parents = limbs(n)
    s = info.describe(skeleton_file(tmp_path / "huge.gltf", parents), limits=Limits(joints=n, nodes=n + 1))
    assert len(s["joints"]) == n
    assert [j["parent"] for j in s["joints"]] == parents
    assert len(s["chains"]) == 2 * -(-(n - 1) // 5)  # each arm from the root and from its own first joint
    lines = info.format_summary(s).splitlines()
    assert sum(line.endswith(("] j0", "] j99999")) for line in lines) == 2  # every joint is listed


@pytest.mark.parametrize("kind", ["fifo", "device", "folder"])
def test_the_main_file_must_be_a_regular_file(tmp_path, kind):
    """``rigkit info`` and the document reader refuse a FIFO (without waiting for a writer), a device, a folder."""
    if kind == "fifo":
        path = tmp_path / "pipe.glb"
        os.mkfifo(path)
    else:
        path = Path("/dev/zero") if kind == "device" else tmp_path
    code = "from rigkit.gltf.container import read_document; read_document(__import__('sys').argv[1])"
    for argv in (["-m", "rigkit", "info", str(path)], ["-c", code, str(path)]):
        r = subprocess.run([sys.executable, *argv], capture_output=True, text=True, timeout=120)
        assert r.returncode != 0
        assert "is not a regular file" in r.stderr.strip().splitlines()[-1]
    r = subprocess.run([sys.executable, "-m", "rigkit", "info", str(path)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and r.stderr.startswith("rigkit: error: ")
