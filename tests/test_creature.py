"""The embedded default character: determinism, mesh quality, skeleton, skin weights, texture."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from rigkit.creature import DEFAULT_CHAIN, creature_arrays, default_character, detail_for_vertices
from rigkit.errors import InputError
from rigkit.geometry.mesh import connected_components, degenerate_faces
from rigkit.images import decode_image
from support.tooling import require_module


@pytest.fixture(scope="module")
def arrays():
    return creature_arrays()


@pytest.fixture(scope="module")
def character():
    return default_character()


def _component_faces(a, name):
    ((start, stop),) = [(s, e) for n, s, e in a.components if n == name]
    keep = (a.faces >= start).all(axis=1) & (a.faces < stop).all(axis=1)
    return a.faces[keep], start, stop


def test_deterministic_to_the_byte(arrays, character):
    again = creature_arrays()
    for field in (
        "vertices",
        "normals",
        "uvs",
        "faces",
        "joint_parents",
        "joint_world",
        "joints",
        "weights",
        "texture",
    ):
        x, y = getattr(arrays, field), getattr(again, field)
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), field
    assert arrays.joint_names == again.joint_names and arrays.components == again.components
    other = default_character()
    assert other.materials[0].base_color_texture == character.materials[0].base_color_texture
    assert other.vertices.tobytes() == character.vertices.tobytes()


def test_size_and_numerics(arrays, character):
    assert character.n_vertices >= 20_000
    assert arrays.vertices.dtype == np.float64 and arrays.weights.dtype == np.float64
    for a in (arrays.vertices, arrays.normals, arrays.uvs, arrays.weights, arrays.joint_world):
        assert np.all(np.isfinite(a))
    assert not degenerate_faces(arrays.vertices, arrays.faces).any()
    np.testing.assert_allclose(np.linalg.norm(arrays.normals, axis=1), 1.0, atol=1e-12)
    assert arrays.uvs.min() >= 0.0 and arrays.uvs.max() <= 1.0
    # standing on the ground plane y = 0, facing +Z
    assert 0.0 <= arrays.vertices[:, 1].min() < 2e-3
    head = arrays.joint_world[arrays.joint_names.index("head"), :3, 3]
    tip = arrays.joint_world[arrays.joint_names.index(DEFAULT_CHAIN[1]), :3, 3]
    assert head[2] > 0.0 > tip[2]


def test_every_component_is_a_closed_outward_surface(arrays):
    """Each tube is a closed 2-manifold of genus 0, oriented outward (positive volume)."""
    names = [n for n, _, _ in arrays.components]
    assert names[0] == "body" and len(names) == 1 + 4 * 5  # body, 4 legs with 4 toes each
    for name in names:
        f, start, stop = _component_faces(arrays, name)
        V = stop - start
        edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        # every directed edge once, and its reverse exactly once: closed and consistently oriented
        key = edges[:, 0] * (stop + 1) + edges[:, 1]
        rkey = edges[:, 1] * (stop + 1) + edges[:, 0]
        assert len(np.unique(key)) == len(key), name
        assert np.array_equal(np.sort(key), np.sort(rkey)), name
        E = len(edges) // 2
        assert V - E + len(f) == 2, name  # Euler characteristic of a sphere
        n_comp, _ = connected_components(f - start, V)
        assert n_comp == 1, name
        v = arrays.vertices
        vol = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6
        assert vol > 0, name


def test_skin_weights_are_valid(arrays, character):
    w, j = arrays.weights, arrays.joints
    assert w.shape == j.shape and w.shape[1] <= 4
    assert (w >= 0).all()
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)
    assert j.min() >= 0 and j.max() < len(arrays.joint_names)
    # a joint at most once among a vertex's non-zero weights; unused slots point at joint 0
    for a in range(4):
        for b in range(a + 1, 4):
            assert not np.any((w[:, a] > 0) & (w[:, b] > 0) & (j[:, a] == j[:, b]))
    assert np.all(j[w == 0] == 0)
    # the Character keeps them unchanged
    np.testing.assert_array_equal(character.joints, j)
    np.testing.assert_allclose(character.weights, w, atol=1e-15)


def test_skeleton_is_rigid_and_the_chain_is_long(character):
    sk = character.skeleton
    R = sk.rest_world[:, :3, :3]
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_allclose(
        sk.inverse_bind @ sk.rest_world, np.broadcast_to(np.eye(4), (*R.shape[:1], 4, 4)), atol=1e-12
    )
    chain = sk.chain(*DEFAULT_CHAIN)
    assert len(chain) >= 8
    assert [sk.names[c] for c in chain] == [f"tail_{i:02d}" for i in range(len(chain))]
    for a, b in itertools.pairwise(chain):
        assert sk.parents[b] == a
    assert sk.children(chain[-1]) == []
    # mostly extended (IK has something to bend) but not a ruler-straight line
    p = sk.rest_positions[chain]
    arc = np.linalg.norm(np.diff(p, axis=0), axis=1).sum()
    chord = np.linalg.norm(p[-1] - p[0])
    assert 0.9 < chord / arc < 0.999
    assert arc > 0.5 * character.diagonal


def test_chain_joints_lie_inside_the_tail(arrays):
    """libigl's generalized winding number of the closed body surface is 1 at every tail joint."""
    igl = require_module("igl")
    f, start, stop = _component_faces(arrays, "body")
    names = arrays.joint_names
    chain = [names.index(f"tail_{i:02d}") for i in range(12)]
    body_axis = [names.index(n) for n in ("root", "spine_01", "spine_02", "spine_03", "neck", "head")]
    points = arrays.joint_world[chain + body_axis, :3, 3]
    wn = np.asarray(
        igl.winding_number(np.ascontiguousarray(arrays.vertices), np.ascontiguousarray(f), np.ascontiguousarray(points))
    )
    np.testing.assert_allclose(wn, 1.0, atol=1e-3)
    # the chain spans the tail: its tip joint sits at the far end of the geometry
    tail_tip = arrays.vertices[start:stop][np.argmin(arrays.vertices[start:stop, 2])]
    assert np.linalg.norm(points[len(chain) - 1] - tail_tip) < 0.01


def test_tail_vertices_follow_the_tail_joints(character):
    sk = character.skeleton
    chain = sk.chain(*DEFAULT_CHAIN)
    W = character.dense_weights()
    on_chain = W[:, chain].sum(axis=1)
    p0 = sk.rest_positions[chain[0]]
    direction = sk.rest_world[chain[0], :3, 1]  # +Y points down the bone
    along = (character.vertices - p0) @ direction
    tail = along > 0.03
    front = along < -0.08
    assert tail.sum() > 0.3 * character.n_vertices
    np.testing.assert_allclose(on_chain[tail], 1.0, atol=1e-12)
    assert np.all(on_chain[front] == 0.0)
    # further down the tail, further down the chain (weighted mean chain index increases)
    mean_index = (W[tail][:, chain] * np.arange(len(chain))).sum(axis=1)
    order = np.argsort(along[tail])
    assert np.corrcoef(along[tail][order], mean_index[order])[0, 1] > 0.99
    # each chain joint moves some vertices, and every vertex it moves is near its bone
    dist = np.linalg.norm(character.vertices[:, None, :] - sk.rest_positions[chain][None], axis=2)
    for k, j in enumerate(chain[:-1]):
        moved = W[:, j] > 0.5
        assert moved.any()
        bone = np.linalg.norm(sk.rest_positions[chain[k + 1]] - sk.rest_positions[j])
        assert np.all(np.minimum(dist[moved, k], dist[moved, k + 1]) < bone + 0.05)


def test_texture_and_material(arrays, character):
    mat = character.materials[0]
    img = decode_image(mat.base_color_texture, where="texture")[..., :3]
    np.testing.assert_array_equal(img, arrays.texture)
    assert img.shape == (512, 1024, 3)
    # black skin and yellow blotches, both in quantity
    lum = img.astype(float).mean(axis=2)
    yellow = (img[..., 0] > 180) & (img[..., 1] > 120) & (img[..., 2] < 90)
    assert (lum < 40).mean() > 0.3 and yellow.mean() > 0.05
    assert mat.metallic_factor == 0.0 and 0.0 < mat.roughness_factor < 1.0
    # regions of the atlas are kept apart by gutters that replicate their edge texels, so
    # texture filtering (REPEAT wrap) never mixes body and legs along the midlines
    H = img.shape[0]
    body_v = arrays.uvs[: arrays.components[0][2], 1]
    limb_v = arrays.uvs[arrays.components[0][2] :, 1]
    hb = round(float(body_v.max() * H))
    assert body_v.min() == 0.0 and hb == 384
    assert limb_v.min() * H >= hb + 8 - 1e-9 and limb_v.max() * H <= H - 8 + 1e-9
    np.testing.assert_array_equal(img[hb : hb + 4], np.broadcast_to(img[hb - 1], (4, *img.shape[1:])))
    np.testing.assert_array_equal(img[H - 4 :], np.broadcast_to(img[0], (4, *img.shape[1:])))
    np.testing.assert_array_equal(img[hb + 4 : hb + 8], np.broadcast_to(img[hb + 8], (4, *img.shape[1:])))
    np.testing.assert_array_equal(img[H - 8 : H - 4], np.broadcast_to(img[H - 9], (4, *img.shape[1:])))
    assert character.primitives[0].material == 0


def test_detail_scales_the_vertex_count():
    small = creature_arrays(0.5)
    assert 0.2 < len(small.vertices) / len(creature_arrays(1.0).vertices) < 0.3
    d = detail_for_vertices(100_000)
    big = creature_arrays(d)
    assert abs(len(big.vertices) - 100_000) < 1_000
    for a in (small, big):
        assert not degenerate_faces(a.vertices, a.faces).any()
        np.testing.assert_allclose(a.weights.sum(axis=1), 1.0, atol=1e-12)
    with pytest.raises(InputError, match="vertices"):
        detail_for_vertices(100)
    with pytest.raises(InputError, match="vertices"):
        detail_for_vertices(10**8)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), 10.0])
def test_bad_detail_is_refused(bad):
    with pytest.raises(InputError, match="detail"):
        creature_arrays(bad)


def test_public_names():
    import rigkit

    assert rigkit.default_character is default_character
    assert rigkit.DEFAULT_CHAIN == DEFAULT_CHAIN
