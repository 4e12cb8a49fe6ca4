"""Tangents through a deformation (rigkit.geometry.tangents) and in the morph exports.

A normal-mapped character's TANGENT must turn with its surface in every encoding, or its
normal map shades a pose with the rest pose's frame. ``deformed_tangents`` is checked
against rotations it must reproduce exactly and a twist whose tangents are known in
closed form; the exports are read back with the tests' own glTF evaluator.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigkit.errors import MeshError, RigkitError
from rigkit.geometry.mesh import vertex_normals
from rigkit.geometry.tangents import deformed_tangents
from rigkit.gltf import load_character
from rigkit.gltf.container import read_document
from rigkit.gltf.rewrite import TANGENT_FLOOR
from rigkit.gltf.validator import validate
from rigkit.rig import Rig, RigSpec
from rigkit.rig.limbs import starter_rig_toml
from support.gltf_build import with_tangents
from support.gltf_eval import Scene
from support.models import model_path
from support.players import check_plays_as_baked
from support.threejs import play, require_threejs
from support.tooling import require_validator


def _cylinder(rings: int = 24, around: int = 32, height: float = 2.0, radius: float = 0.5):
    phi = np.linspace(0.0, 2 * np.pi, around, endpoint=False)
    z = np.linspace(0.0, height, rings)
    P, Z = np.meshgrid(phi, z)
    v = np.stack([radius * np.cos(P), radius * np.sin(P), Z], axis=-1).reshape(-1, 3)
    faces = []
    for r in range(rings - 1):
        for a in range(around):
            i, j = r * around + a, r * around + (a + 1) % around
            faces += [[i, j, j + around], [i, j + around, i + around]]
    circumferential = np.stack([-np.sin(P), np.cos(P), 0 * P], axis=-1).reshape(-1, 3)
    return v, np.array(faces), circumferential, P.reshape(-1), Z.reshape(-1)


def _radial(phi: np.ndarray) -> np.ndarray:
    """The cylinder's exact unit normals at angles ``phi`` about its axis."""
    return np.stack([np.cos(phi), np.sin(phi), 0 * phi], axis=1)


def test_a_rigid_motion_carries_the_tangents_exactly():
    v, f, t, phi, _ = _cylinder()
    n = _radial(phi)
    rng = np.random.default_rng(1)
    for _ in range(5):
        R = Rotation.random(random_state=rng).as_matrix()
        moved = v @ R.T + rng.normal(size=3)
        got = deformed_tangents(v, f, moved, n @ R.T, np.concatenate([t, np.ones((len(t), 1))], axis=1))
        np.testing.assert_allclose(got, t @ R.T, rtol=0, atol=1e-12)


def test_a_twist_turns_the_tangents_with_the_surface_and_keeps_them_unit_and_across_the_normals():
    # a quarter turn about the axis, growing with the height: the circumferential tangent at
    # height z turns with the surface by θ(z) about the axis, however the mesh is cut up
    v, f, t, phi, z = _cylinder()
    assert np.abs(np.einsum("ij,ij->i", vertex_normals(v, f), _radial(phi))).min() > 0.99  # the mesh's own
    theta = 0.5 * np.pi * z / z.max()
    c, s = np.cos(theta), np.sin(theta)
    twisted = np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]], axis=1)
    n = _radial(phi + theta)
    got = deformed_tangents(v, f, twisted, n, t)
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, rtol=0, atol=1e-12)
    assert np.abs(np.einsum("ij,ij->i", got, n)).max() < 1e-12
    expected = np.stack([-np.sin(phi + theta), np.cos(phi + theta), 0 * phi], axis=1)
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", got, expected), -1, 1)))
    assert angle.max() < 2.0, angle.max()  # the triangles' shear at this resolution
    rest = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", t, expected), -1, 1)))
    assert rest.max() > 80.0  # the rest tangent would be off by up to the quarter turn


def test_degenerate_cases_give_unit_tangents_across_the_normal_and_bad_input_a_clear_error():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5], [2, 0, 0]])
    faces = np.array([[0, 1, 2], [0, 1, 4]])  # the second is degenerate (collinear)
    n = np.tile([0.0, 0.0, 1.0], (5, 1))
    t = np.tile([1.0, 0.0, 0.3], (5, 1))  # not across the normal: made so
    got = deformed_tangents(v, faces, v, n, t)
    np.testing.assert_allclose(got, np.tile([1.0, 0.0, 0.0], (5, 1)), atol=1e-12)  # vertex 3: in no face
    onto = deformed_tangents(v, faces, v, n, np.tile([0.0, 0.0, 1.0], (5, 1)))  # along the normal
    assert np.isfinite(onto).all()
    np.testing.assert_allclose(np.linalg.norm(onto, axis=1), 1.0)
    assert np.abs(onto[:, 2]).max() < 1e-12
    with pytest.raises(MeshError, match="tangents must have shape"):
        deformed_tangents(v, faces, v, n, t[:3])
    with pytest.raises(MeshError, match="non-finite"):
        deformed_tangents(v, faces, v * np.nan, n, t)
    with pytest.raises(MeshError, match="face index"):
        deformed_tangents(v, [[0, 1, 9]], v, n, t)


@pytest.fixture(scope="module")
def tangent_man(tmp_path_factory):
    """CesiumMan with a TANGENT attribute, its starter rig's take baked at 6 fps."""
    folder = tmp_path_factory.mktemp("tangents")
    path = with_tangents(model_path("CesiumMan.glb"), folder / "man.glb")
    c = load_character(path)
    rig = Rig(c, RigSpec.from_toml(starter_rig_toml(c, None)))
    return path, c, rig, rig.bake(fps=6.0)


@pytest.mark.parametrize("encoding", ["morph", "skin+morph", "pca"])
def test_the_morph_encodings_keep_the_tangents_and_carry_them_with_the_surface(tangent_man, tmp_path, encoding):
    path, c, rig, frames = tangent_man
    out = tmp_path / f"man-{encoding}.glb"
    options = {"max_targets": 24} if encoding == "pca" else {}
    report = rig.export(out, frames, encoding=encoding, **options)
    v = validate(out, modules=require_validator())
    assert v.errors == 0 and v.warnings == 0, v.summary()
    assert not [n for n in report.notes if "TANGENT" in n]
    src, doc = read_document(path).json, read_document(out).json
    for m_src, m_out in zip(src["meshes"], doc["meshes"], strict=False):
        for p_src, p_out in zip(m_src["primitives"], m_out["primitives"], strict=True):
            if "TANGENT" in p_src["attributes"]:
                assert p_out["attributes"]["TANGENT"] == p_src["attributes"]["TANGENT"]  # its bytes, w included
                assert all("TANGENT" in t for t in p_out.get("targets", []))
    scene, before = Scene(out), Scene(path)
    # the file's own (mesh-space) positions and tangents, which the frames deform
    prims = [p for n in before.mesh_nodes() for p in before.g.meshes[before.g.nodes[n].mesh].primitives]
    base = np.concatenate([before.accessor(p.attributes.POSITION) for p in prims]).astype(np.float64)
    rest_t = np.concatenate([before.accessor(p.attributes.TANGENT)[:, :3] for p in prims]).astype(np.float64)
    assert len(base) == len(c.vertices)
    worst, turned = 0.0, 0.0
    for k in range(0, len(frames.times), 3):
        ti = float(frames.times[k])
        tan, nrm = scene.directions("TANGENT", ti), scene.directions("NORMAL", ti)
        assert np.abs(np.linalg.norm(tan, axis=1) - 1.0).max() < 1e-6
        assert np.abs(np.einsum("ij,ij->i", tan, nrm)).max() < 5e-3  # across the played normal (float32)
        # what the frame's surface does to the file's tangents
        want = deformed_tangents(base, c.faces, frames.positions[k], frames.normals[k], rest_t)
        cos = np.clip(np.einsum("ij,ij->i", tan, want), -1.0, 1.0)
        worst = max(worst, float(np.degrees(np.arccos(cos)).max()))
        if k == 0:
            first = want
        moved = np.clip(np.einsum("ij,ij->i", first, want), -1.0, 1.0)
        turned = max(turned, float(np.degrees(np.arccos(moved)).max()))
    assert turned > 30.0  # the take turns tangents a long way: a stale TANGENT would show
    # exact encodings: within rewrite.TANGENT_FLOOR (a vertex whose skinned tangent is closer
    # gets no corrective) and float32; pca fits normals and tangents to its compressed weights
    limit = 1.0 if encoding == "pca" else TANGENT_FLOOR + 0.05
    assert worst < limit, f"{encoding}: a played tangent is {worst:.2f}° off the surface's"


@pytest.mark.parametrize("encoding", ["morph", "skin+morph"])
def test_threejs_plays_a_tangent_carrying_export_as_baked(tangent_man, tmp_path, encoding):
    """The TANGENT displacements are read by the players that use them and harmless to the
    rest: three.js (which takes positions and normals from targets) plays the take as baked."""
    require_threejs()
    _, _, rig, frames = tangent_man
    out = tmp_path / f"man-{encoding}.glb"
    report = rig.export(out, frames, encoding=encoding)
    played = play(out, frames.times)
    check_plays_as_baked(played.positions, frames, rig, encoding, report, f"three.js, tangents, {encoding}")


def test_a_non_finite_tangent_is_refused_naming_its_accessor_and_nothing_is_written(tangent_man, tmp_path):
    import pygltflib

    path, _, _, _ = tangent_man
    g = pygltflib.GLTF2().load(str(path))
    prim = g.meshes[0].primitives[0]
    acc = g.accessors[prim.attributes.TANGENT]
    view = g.bufferViews[acc.bufferView]
    blob = bytearray(g.binary_blob())
    at = (view.byteOffset or 0) + (acc.byteOffset or 0) + 16 * 7  # vertex 7's x
    blob[at : at + 4] = np.array([np.nan], "<f4").tobytes()
    g.set_binary_blob(bytes(blob))
    bad = tmp_path / "bad.glb"
    g.save_binary(str(bad))
    c = load_character(bad)
    rig = Rig(c, RigSpec.from_toml(starter_rig_toml(c, None)))
    out = tmp_path / "out.glb"
    with pytest.raises(RigkitError, match=rf"accessors\[{prim.attributes.TANGENT}\] holds non-finite values") as e:
        rig.export(out, rig.bake(fps=2.0), encoding="morph")
    assert "\n" not in str(e.value) and not out.exists()
