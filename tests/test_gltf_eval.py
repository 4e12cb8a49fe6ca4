"""The test evaluator itself: STEP / LINEAR / CUBICSPLINE sampling and node transforms by hand."""

from __future__ import annotations

import numpy as np
import pygltflib
import pytest

from rigkit.gltf import load_character
from support.gltf_eval import Scene


def _animated_triangle(tmp_path, interpolation, values, times=(0.0, 1.0, 2.0), path="translation", **node):
    blob = bytearray()
    views, accs = [], []

    def add(arr, atype, minmax=False):
        arr = np.ascontiguousarray(arr, np.float32)
        views.append(pygltflib.BufferView(buffer=0, byteOffset=len(blob), byteLength=arr.nbytes))
        blob.extend(arr.tobytes())
        a = pygltflib.Accessor(bufferView=len(views) - 1, componentType=5126, count=len(arr), type=atype)
        if minmax:
            a.min, a.max = (
                [float(x) for x in arr.reshape(len(arr), -1).min(0)],
                [float(x) for x in arr.reshape(len(arr), -1).max(0)],
            )
        accs.append(a)
        return len(accs) - 1

    pos = add(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]]), "VEC3", True)
    tin = add(np.array(times), "SCALAR", True)
    width = 4 if path == "rotation" else 3
    tout = add(np.asarray(values).reshape(-1, width), "VEC4" if width == 4 else "VEC3")
    g = pygltflib.GLTF2(
        scene=0,
        scenes=[pygltflib.Scene(nodes=[0])],
        nodes=[pygltflib.Node(mesh=0, **node)],
        meshes=[pygltflib.Mesh(primitives=[pygltflib.Primitive(attributes=pygltflib.Attributes(POSITION=pos))])],
        animations=[
            pygltflib.Animation(
                samplers=[pygltflib.AnimationSampler(input=tin, output=tout, interpolation=interpolation)],
                channels=[
                    pygltflib.AnimationChannel(sampler=0, target=pygltflib.AnimationChannelTarget(node=0, path=path))
                ],
            )
        ],
        accessors=accs,
        bufferViews=views,
        buffers=[pygltflib.Buffer(byteLength=len(blob))],
    )
    g.set_binary_blob(bytes(blob))
    p = tmp_path / "tri.glb"
    p.write_bytes(b"".join(g.save_to_bytes()))
    return p


def test_step_and_linear(tmp_path):
    vals = [[0, 0, 0], [1, 0, 0], [3, 0, 0]]
    step = Scene(_animated_triangle(tmp_path, "STEP", vals))
    assert step.positions(0.99)[0, 0] == pytest.approx(0.0)
    assert step.positions(1.5)[0, 0] == pytest.approx(1.0)
    assert step.positions(5.0)[0, 0] == pytest.approx(3.0)
    lin = Scene(_animated_triangle(tmp_path, "LINEAR", vals))
    assert lin.positions(1.5)[0, 0] == pytest.approx(2.0)
    assert lin.positions(-1.0)[0, 0] == pytest.approx(0.0)


def test_cubicspline_hermite(tmp_path):
    # keys (in-tangent, value, out-tangent); with zero tangents the midpoint is the average
    vals = [[0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [2, 0, 0], [0, 0, 0], [0, 0, 0], [2, 0, 0], [0, 0, 0]]
    s = Scene(_animated_triangle(tmp_path, "CUBICSPLINE", vals))
    assert s.positions(0.5)[0, 0] == pytest.approx(1.0)
    assert s.positions(0.25)[0, 0] == pytest.approx(2 * (3 * 0.25**2 - 2 * 0.25**3))
    # out-tangent 4 at t=0 (td = 1): p(u) = (u³ − 2u² + u)·4 + (−2u³ + 3u²)·2
    vals[2] = [4, 0, 0]
    s = Scene(_animated_triangle(tmp_path, "CUBICSPLINE", vals))
    u = 0.5
    assert s.positions(u)[0, 0] == pytest.approx((u**3 - 2 * u**2 + u) * 4 + (-2 * u**3 + 3 * u**2) * 2)


def test_linear_rotation_is_slerp(tmp_path):
    q0 = [0, 0, 0, 1]
    q1 = [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)]  # 90° about z
    s = Scene(_animated_triangle(tmp_path, "LINEAR", [q0, q1], times=(0.0, 1.0), path="rotation"))
    p = s.positions(0.5)[1]  # vertex (1, 0, 0) rotated by 45°
    np.testing.assert_allclose(p, [np.cos(np.pi / 4), np.sin(np.pi / 4), 0], atol=1e-6)


def test_node_trs_and_mirroring_agree_with_loader(tmp_path):
    p = _animated_triangle(
        tmp_path,
        "LINEAR",
        [[0, 0, 0], [0, 0, 0]],
        times=(0.0, 1.0),
        scale=[-2.0, 1.0, 1.0],
        rotation=[0, np.sin(0.3), 0, np.cos(0.3)],
        translation=[1.0, 2.0, 3.0],
    )
    c = load_character(p)
    np.testing.assert_allclose(c.vertices, Scene(p).positions(animation=None), atol=1e-6)
    # The triangle's front side is local +z. Under the mirroring node it maps to M⁻ᵀ z; the
    # loader must flip the winding so the (counter-clockwise) face normal still points there.
    from scipy.spatial.transform import Rotation

    lin = Rotation.from_quat([0, np.sin(0.3), 0, np.cos(0.3)]).as_matrix() @ np.diag([-2.0, 1, 1])
    front = np.linalg.inv(lin).T @ [0, 0, 1]
    f = c.faces[0]
    n = np.cross(c.vertices[f[1]] - c.vertices[f[0]], c.vertices[f[2]] - c.vertices[f[0]])
    assert np.dot(n, front) > 0
