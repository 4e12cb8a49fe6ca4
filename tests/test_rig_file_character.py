"""A rig file's ``character`` is resolved like a glTF URI: inside the rig file's folder only."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rigkit.errors import GLTFError, RigError
from rigkit.gltf import save_character
from rigkit.rig import ChainSpec, Rig, RigSpec
from rigkit.shapes import skinned_tentacle


def rig_file(folder: Path, character: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "tentacle.rig.toml"
    RigSpec(chains=(ChainSpec(name="tentacle", root="t0", tip="t6", keys=4),), character=character).save(path)
    return path


@pytest.fixture(scope="module")
def model(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("models") / "tentacle.glb"
    save_character(path, skinned_tentacle())
    return path


def test_a_character_in_the_rig_files_folder_or_below_loads(tmp_path, model):
    (tmp_path / "rigs" / "chars").mkdir(parents=True)
    os.link(model, tmp_path / "rigs" / "chars" / "t.glb")
    rig = Rig.from_file(None, rig_file(tmp_path / "rigs", "chars/t.glb"))
    assert rig.chain_names == ("tentacle",)


@pytest.mark.parametrize(
    ("character", "why"),
    [
        ("../models/tentacle.glb", "leaves the file's folder"),
        ("a/../../tentacle.glb", "leaves the file's folder"),
        ("/dev/zero", "is an absolute path"),
        ("link.glb", "resolves outside the file's folder"),  # a symlink out of the folder
    ],
)
def test_a_character_outside_the_folder_is_refused_naming_the_rig_file(tmp_path, model, character, why):
    rigs = tmp_path / "rigs"
    rigs.mkdir()
    (rigs / "link.glb").symlink_to(model)
    path = rig_file(rigs, character)
    with pytest.raises(RigError) as err:
        Rig.from_file(None, path)
    message = str(err.value)
    assert message.startswith(f"{path}: character ") and why in message and "\n" not in message
    # given on the command line, the same character is used: the rig file's entry is ignored
    assert Rig.from_file(model, path).chain_names == ("tentacle",)


def test_a_fifo_or_a_folder_named_as_the_character_is_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "pipe.glb")
    path = rig_file(tmp_path, "pipe.glb")
    code = f"from rigkit.rig import Rig; Rig.from_file(None, {str(path)!r})"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)  # a hang fails
    assert r.returncode == 1 and "is not a regular file" in r.stderr.splitlines()[-1]
    (tmp_path / "folder.glb").mkdir()
    with pytest.raises(GLTFError, match="is not a regular file"):
        Rig.from_file(None, rig_file(tmp_path, "folder.glb"))
