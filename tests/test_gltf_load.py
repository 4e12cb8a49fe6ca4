"""Loading glTF characters: every variant real files use, checked against the independent evaluator."""

from __future__ import annotations

import numpy as np
import pytest

from rigkit.errors import GLTFError, InputError
from rigkit.gltf import Character, Material, Skeleton, load_character, save_character
from support.gltf_build import skinned_tube, write
from support.gltf_eval import Scene
from support.tooling import require_validator

VARIANTS = {
    "plain": {},
    "z_up": {"z_up": True},
    "unnamed": {"unnamed": True},
    "wrapper": {"wrapper": True},
    "interleaved": {"interleave": True},
    "normalized": {"normalized_uv": True, "weights_u8": True},
    "two_sets": {"two_sets": True},
    "sparse": {"sparse": True},
    "strip": {"mode": 5},
    "fan": {"mode": 6},
}
URIS = ["glb", "data-gltf-buffer", "data-octet", "external"]


def _file(tmp_path, uri="glb", **kw):
    g, data, facts = skinned_tube(**kw)
    return write(g, data, tmp_path / ("in.glb" if uri == "glb" else "in.gltf"), uri=uri), facts


@pytest.mark.parametrize("uri", URIS)
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_rest_pose_matches_independent_evaluator(tmp_path, variant, uri):
    path, facts = _file(tmp_path, uri, **VARIANTS[variant])
    c = load_character(path)
    np.testing.assert_allclose(c.vertices, Scene(path).positions(animation=None), atol=1e-6)
    assert c.n_vertices == facts["V"]
    np.testing.assert_allclose(c.weights.sum(axis=1), 1.0, atol=1e-12)
    dense = c.dense_weights()
    tol = 1 / 255 if variant == "normalized" else 1e-6
    np.testing.assert_allclose(dense, facts["weights"][:, :3], atol=tol)
    np.testing.assert_allclose(c.uvs, facts["uv"], atol=1e-4)
    np.testing.assert_allclose(np.linalg.norm(c.normals, axis=1), 1.0, atol=1e-6)
    assert c.materials[0].base_color_texture == facts["texture"]
    assert c.materials[0].double_sided and c.materials[0].name == "skin"


def test_skeleton_structure(tmp_path):
    c = load_character(_file(tmp_path, wrapper=True)[0])
    sk = c.skeleton
    assert sk.names == ("root", "mid", "tip")
    assert list(sk.parents) == [-1, 0, 1]
    # world rest includes the non-joint "Armature" parent's translation
    np.testing.assert_allclose(sk.rest_positions, [[0.5, 0, -0.25], [0.5, 1, -0.25], [0.5, 2, -0.25]])
    np.testing.assert_allclose(sk.rest_world @ sk.inverse_bind, np.tile(np.eye(4), (3, 1, 1)), atol=1e-6)
    assert sk.chain("root", "tip") == [0, 1, 2]


def test_z_up_root_becomes_y_up(tmp_path):
    c = load_character(_file(tmp_path, z_up=True)[0])
    lo, hi = c.bounds
    assert hi[1] - lo[1] == pytest.approx(2.0, abs=1e-6)  # the tube's length is along world +Y
    np.testing.assert_allclose(c.skeleton.rest_positions[:, 1], [0, 1, 2], atol=1e-6)


def test_unnamed_joints_get_stable_names(tmp_path):
    a = load_character(_file(tmp_path, unnamed=True)[0])
    b = load_character(_file(tmp_path, unnamed=True)[0])
    assert a.skeleton.names == b.skeleton.names == ("joint1", "joint2", "joint3")
    assert any("no name" in n for n in a.notes)


def test_unnormalized_weights_are_normalized_with_a_note(tmp_path):
    c = load_character(_file(tmp_path, weight_scale=0.8)[0])
    np.testing.assert_allclose(c.weights.sum(axis=1), 1.0)
    assert any("not summing to one" in n for n in c.notes)
    ref = load_character(_file(tmp_path / "..", weight_scale=1.0)[0])
    np.testing.assert_allclose(c.vertices, ref.vertices, atol=1e-6)


def test_points_and_lines_are_refused(tmp_path):
    g, data, _ = skinned_tube()
    g.meshes[0].primitives[0].mode = 1
    with pytest.raises(GLTFError, match="LINES"):
        load_character(write(g, data, tmp_path / "lines.glb"))
    g.meshes[0].primitives[0].mode = 0
    with pytest.raises(GLTFError, match="POINTS") as e:
        load_character(write(g, data, tmp_path / "points.glb"))
    assert "points.glb" in str(e.value)


def test_strip_and_fan_triangulation_keeps_winding(tmp_path):
    for mode in (5, 6):
        c = load_character(_file(tmp_path, mode=mode)[0])
        # every face normal points away from the tube axis (outward), as the strip/fan was authored
        v = c.vertices
        f = c.faces
        n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        centre = v[f].mean(axis=1)
        if mode == 5:
            radial = centre.copy()
            radial[:, 1] = 0
            assert np.all(np.einsum("ij,ij->i", n, radial) < 0) or np.all(np.einsum("ij,ij->i", n, radial) > 0)
        else:
            assert np.all(n[:, 1] * n[0, 1] > 0)  # a planar fan: all faces on the same side


@pytest.mark.parametrize("ext", ["glb", "gltf"])
@pytest.mark.parametrize("variant", ["plain", "z_up", "unnamed", "wrapper", "weights"])
def test_save_character_valid_and_loads_back_equal(tmp_path, ext, variant):
    require_validator()
    from rigkit.gltf.validator import validate

    kw = {"weights": {"weight_scale": 0.7}}.get(variant, VARIANTS.get(variant, {}))
    c = load_character(_file(tmp_path, "data-gltf-buffer", **kw)[0])
    out = tmp_path / f"out.{ext}"
    save_character(out, c)
    report = validate(out)
    assert report.ok, report.summary()
    d = load_character(out)
    np.testing.assert_allclose(d.vertices, c.vertices, atol=1e-6)
    np.testing.assert_allclose(d.normals, c.normals, atol=1e-6)
    np.testing.assert_allclose(d.uvs, c.uvs, atol=1e-6)
    np.testing.assert_allclose(d.dense_weights(), c.dense_weights(), atol=1 / 65535)
    np.testing.assert_array_equal(d.faces, c.faces)
    assert d.skeleton.names == c.skeleton.names
    np.testing.assert_array_equal(d.skeleton.parents, c.skeleton.parents)
    np.testing.assert_allclose(d.skeleton.rest_world, c.skeleton.rest_world, atol=1e-6)
    assert d.materials == c.materials


def test_character_built_in_code_round_trips(tmp_path):
    require_validator()
    from rigkit.gltf.validator import validate

    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.2]], float)
    f = np.array([[0, 1, 2], [1, 3, 2]])
    sk = Skeleton(["a", "b"], [-1, 0], np.stack([np.eye(4), np.eye(4)]))
    sk.rest_world  # noqa: B018
    c = Character(
        v,
        f,
        materials=(Material(name="m", base_color_factor=(1, 0, 0, 1)),),
        skeleton=sk,
        joints=np.array([[0, 1]] * 4),
        weights=np.array([[1, 0], [0.5, 0.5], [0.2, 0.8], [0, 3]]),
    )
    save_character(tmp_path / "c.glb", c)
    assert validate(tmp_path / "c.glb").ok
    d = load_character(tmp_path / "c.glb")
    np.testing.assert_allclose(d.vertices, v, atol=1e-7)
    np.testing.assert_allclose(d.dense_weights(), c.dense_weights(), atol=1e-4)
    assert c.uvs is None and d.uvs is None


def test_character_validates_its_arrays():
    v = np.zeros((3, 3))
    with pytest.raises(InputError):
        Character(v, np.array([[0, 1, 3]]))
    with pytest.raises(InputError):
        Character(np.full((3, 3), np.nan), np.array([[0, 1, 2]]))
    sk = Skeleton(["a"], [-1], np.eye(4)[None])
    with pytest.raises(InputError, match="non-negative"):
        Character(v, np.array([[0, 1, 2]]), skeleton=sk, joints=np.zeros((3, 1), int), weights=-np.ones((3, 1)))
    with pytest.raises(InputError, match="topological"):
        Skeleton(["a", "b"], [1, -1], np.tile(np.eye(4), (2, 1, 1)))
    c = Character(v + np.eye(3), np.array([[0, 1, 2]]))
    assert c.vertices.flags.writeable is False
