"""rigkit.geometry.mesh: input coercion, welding, components, dirty-mesh detectors, vertex normals."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from rigkit.errors import MeshError
from rigkit.geometry.mesh import (
    WELD_RTOL,
    as_mesh,
    connected_components,
    degenerate_faces,
    face_normals,
    load_mesh,
    unreferenced_vertices,
    vertex_face_incidence,
    vertex_normals,
    weld,
    weld_tolerance,
)
from support.mesh_cases import grid, icosphere, split_seam

# --- as_mesh -------------------------------------------------------------------------


def test_as_mesh_accepts_trimesh_and_arrays():
    m = trimesh.creation.icosphere(subdivisions=1)
    v1, f1 = as_mesh(m)
    v2, f2 = as_mesh(m.vertices.tolist(), m.faces.astype(np.int32))
    assert v1.dtype == np.float64 and f1.dtype == np.int64
    np.testing.assert_array_equal(v1, v2)
    np.testing.assert_array_equal(f1, f2)
    # integral float faces are accepted (some loaders produce them)
    np.testing.assert_array_equal(as_mesh(v1, f1.astype(float))[1], f1)


@pytest.mark.parametrize(
    "vertices, faces, match",
    [
        (np.zeros((4, 2)), [[0, 1, 2]], r"vertices must have shape \(V, 3\)"),
        (np.zeros((4, 3)), [[0, 1, 2, 3]], r"triangles"),
        (np.zeros((4, 3)), [[0, 1, 4]], r"face 0 = \[0, 1, 4\] indexes outside the 4 vertices"),
        (np.zeros((4, 3)), [[0, 1, 2], [0, -1, 2]], r"face 1"),
        (np.zeros((4, 3)), [[0, 1.5, 2]], r"integer"),
        ([[0, 0, 0], [1, np.nan, 0], [0, 1, 0]], [[0, 1, 2]], r"vertex 1 has a non-finite"),
        ([["a", "b", "c"]], [[0, 0, 0]], r"not numeric"),
    ],
)
def test_as_mesh_rejects_bad_input(vertices, faces, match):
    with pytest.raises(MeshError, match=match):
        as_mesh(vertices, faces)


def test_as_mesh_without_faces_is_an_error():
    with pytest.raises(MeshError, match="faces missing"):
        as_mesh(np.zeros((3, 3)))


# --- weld ----------------------------------------------------------------------------


def test_weld_undoes_a_uv_seam_split():
    v, f = icosphere(2)
    v2, f2, copy_of = split_seam(v, f)
    assert len(v2) > len(v)
    w = weld(v2, f2)
    assert len(w.vertices) == len(v)
    # every original vertex maps to a welded vertex at the same position
    np.testing.assert_array_equal(w.vertices[w.index], v2)
    np.testing.assert_array_equal(w.vertices[w.index[w.first]], v2[w.first])
    # copies of the same original vertex land on the same welded vertex, and only they
    assert len(np.unique(np.stack([copy_of, w.index], 1), axis=0)) == len(v)
    # welding keeps face order, so through copy_of the welded faces are the original ones
    np.testing.assert_array_equal(copy_of[w.first][w.faces], f)
    assert connected_components(w.faces, len(w.vertices))[0] == 1


def test_weld_with_tolerance_merges_near_duplicates_transitively():
    v = np.array([[0, 0, 0], [1e-9, 0, 0], [2e-9, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    f = np.array([[0, 3, 4], [2, 4, 3]])
    assert len(weld(v, f).vertices) == 5
    w = weld(v, f, tol=1.5e-9)
    assert len(w.vertices) == 3
    assert w.index[0] == w.index[1] == w.index[2]
    with pytest.raises(MeshError, match="tolerance"):
        weld(v, f, tol=-1)


def test_weld_among_merges_only_those_vertices():
    v, f = icosphere(2)
    v2, f2, _ = split_seam(v, f)
    full = weld(v2, f2)
    # every copy lies on the open boundary of its piece: merging among them gives the full weld
    n_faces = np.bincount(f2.reshape(-1), minlength=len(v2))
    counts = np.zeros(len(v2), dtype=np.int64)
    edges = np.unique(np.sort(f2[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    np.add.at(counts, edges.reshape(-1), 1)
    boundary = n_faces != counts
    part = weld(v2, f2, among=boundary)
    np.testing.assert_array_equal(part.index, full.index)
    np.testing.assert_array_equal(part.faces, full.faces)
    # nothing merges outside 'among', and a mesh with nothing to merge comes back unchanged
    none = weld(v2, f2, among=~boundary)
    np.testing.assert_array_equal(none.index, np.arange(len(v2)))
    np.testing.assert_array_equal(none.faces, f2)
    with pytest.raises(MeshError, match="among"):
        weld(v2, f2, among=np.ones(3, dtype=bool))


def test_weld_tolerance_scales_with_the_diagonal():
    v = np.array([[0.0, 0, 0], [3, 4, 0]])
    assert weld_tolerance(v) == pytest.approx(5 * WELD_RTOL)
    assert weld_tolerance(1e3 * v, rtol=0.1) == pytest.approx(500.0)
    assert weld_tolerance(np.zeros((0, 3))) == 0.0


# --- files ---------------------------------------------------------------------------


@pytest.mark.parametrize("ext", ["ply", "off", "obj"])
def test_load_mesh_keeps_vertex_order(tmp_path, ext):
    v, f = icosphere(1)
    rng = np.random.default_rng(1)
    order = rng.permutation(len(v))  # a numbering no processing step would produce
    rank = np.empty_like(order)
    rank[order] = np.arange(len(v))
    v2, f2 = v[order], rank[f]
    path = tmp_path / f"mesh.{ext}"
    trimesh.Trimesh(v2, f2, process=False).export(path)
    lv, lf = load_mesh(path)
    assert lv.dtype == np.float64 and lf.dtype == np.int64
    np.testing.assert_allclose(lv, v2, atol=1e-6)  # text formats round the coordinates
    np.testing.assert_array_equal(lf, f2)


def test_load_mesh_stl_is_a_triangle_soup_that_welds_back(tmp_path):
    v, f = icosphere(1)
    path = tmp_path / "mesh.stl"
    trimesh.Trimesh(v, f, process=False).export(path)
    lv, lf = load_mesh(path)
    np.testing.assert_allclose(lv[lf], v[f], atol=1e-6)  # STL stores float32 corners
    w = weld(lv, lf, tol=weld_tolerance(lv))
    assert len(w.vertices) == len(v)


def test_load_mesh_errors_name_the_file(tmp_path):
    with pytest.raises(MeshError, match=r"missing\.obj: no such file"):
        load_mesh(tmp_path / "missing.obj")
    bad = tmp_path / "mesh.xyz"
    bad.write_text("1 2 3")
    with pytest.raises(MeshError, match=r"mesh\.xyz: unsupported mesh file type 'xyz'"):
        load_mesh(bad)
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing here\n")
    with pytest.raises(MeshError, match=r"empty\.obj"):
        load_mesh(empty)
    broken = tmp_path / "broken.ply"
    broken.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 99\n")
    with pytest.raises(MeshError, match=r"broken\.ply"):
        load_mesh(broken)


# --- detectors -----------------------------------------------------------------------


def test_components_and_unreferenced_vertices():
    v, f = icosphere(1)
    v2 = np.concatenate([v, v + np.array([3, 0, 0]), [[9.0, 9, 9]]])
    f2 = np.concatenate([f, f + len(v)])
    count, labels = connected_components(f2, len(v2))
    assert count == 3
    assert len(set(labels[: len(v)])) == 1 and len(set(labels[len(v) : 2 * len(v)])) == 1
    assert labels[0] != labels[len(v)] != labels[-1]
    unref = unreferenced_vertices(f2, len(v2))
    assert unref.sum() == 1 and unref[-1]


def test_degenerate_faces():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [0.5, 0, 0]], float)
    f = np.array(
        [
            [0, 1, 2],  # fine
            [0, 1, 3],  # collinear
            [0, 0, 2],  # repeated index
            [1, 4, 0],  # collinear, point in the middle of an edge
            [2, 2, 2],
        ]
    )
    np.testing.assert_array_equal(degenerate_faces(v, f), [False, True, True, True, True])
    # a thin but honest triangle is not degenerate
    v[2] = [0.5, 1e-5, 0]
    assert not degenerate_faces(v, f)[0]


# --- vertex normals ------------------------------------------------------------------


def _normals_oracle(v, f):
    """Straightforward per-face accumulation (independent of the vectorized code)."""
    acc = np.zeros_like(v)
    for tri in f:
        p0, p1, p2 = v[tri]
        n = np.cross(p1 - p0, p2 - p0)
        for i in tri:
            acc[i] += n
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.where(norm > 0, acc / np.where(norm > 0, norm, 1), 0)


def test_vertex_normals_match_the_oracle_and_point_outwards():
    v, f = icosphere(2)
    rng = np.random.default_rng(0)
    v = v * rng.uniform(0.7, 1.3, size=(len(v), 1))  # bumpy, so weighting matters
    n = vertex_normals(v, f)
    np.testing.assert_allclose(n, _normals_oracle(v, f), atol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-13)
    assert (np.einsum("ij,ij->i", n, v) > 0).all()
    # on the clean sphere the normals are close to radial
    v0, _ = icosphere(3)
    f0 = icosphere(3)[1]
    assert np.einsum("ij,ij->i", vertex_normals(v0, f0), v0 / np.linalg.norm(v0, axis=1, keepdims=True)).min() > 0.999


def test_vertex_normals_batched_rotated_and_with_incidence():
    v, f = icosphere(2)
    rots = Rotation.random(4, random_state=1)
    frames = np.stack([r.apply(v) + np.array([1.0, 2.0, 3.0]) for r in rots]).reshape(2, 2, len(v), 3)
    nb = vertex_normals(frames, f)
    assert nb.shape == frames.shape
    n0 = vertex_normals(v, f)
    for k, r in enumerate(rots):
        np.testing.assert_allclose(nb.reshape(4, len(v), 3)[k], r.apply(n0), atol=1e-12)
    inc = vertex_face_incidence(f, len(v))
    np.testing.assert_allclose(vertex_normals(v, f, incidence=inc), n0, atol=1e-14)
    np.testing.assert_allclose(vertex_normals(frames, f, incidence=inc), nb, atol=1e-14)


def test_vertex_normals_dirty_mesh_has_no_nan():
    v, f = grid(4, 4)
    v = np.concatenate([v, [[5.0, 5, 5], [0.1, 0, 0], [0.2, 0, 0]]])  # stray + a flat sliver
    s = len(v)
    f = np.concatenate([f, [[0, s - 2, s - 1], [1, 1, 2]]])
    n = vertex_normals(v, f)
    assert np.isfinite(n).all()
    np.testing.assert_array_equal(n[s - 3], 0.0)  # in no face
    np.testing.assert_allclose(n[:16], np.tile([0, 0, 1.0], (16, 1)), atol=1e-14)
    assert np.isfinite(face_normals(v, f)).all()


def test_vertex_normals_bad_shapes():
    with pytest.raises(MeshError):
        vertex_normals(np.zeros((3, 2)), [[0, 1, 2]])
    with pytest.raises(MeshError):
        vertex_normals(np.zeros((3, 3)), [0, 1, 2])


def test_components_match_trimesh_on_shuffled_parts():
    import trimesh

    parts = [icosphere(1), icosphere(2)]
    v = np.concatenate([parts[0][0], parts[1][0] + 3, [[9.0, 9, 9]]])
    f = np.concatenate([parts[0][1], parts[1][1] + len(parts[0][0])])
    rng = np.random.default_rng(4)
    new = rng.permutation(len(v))  # vertex numbering that interleaves the parts
    v2, f2 = np.empty_like(v), new[f]
    v2[new] = v
    count, labels = connected_components(f2, len(v2))
    groups = trimesh.graph.connected_components(trimesh.Trimesh(v2, f2, process=False).edges, nodes=np.arange(len(v2)))
    assert count == len(groups) == 3
    for g in groups:
        assert len(set(labels[g])) == 1
    # labels are numbered by each part's lowest vertex index
    firsts = sorted(int(np.min(g)) for g in groups)
    np.testing.assert_array_equal(labels[firsts], np.arange(3))
