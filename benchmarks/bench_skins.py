"""Harmonic skinning frames against numpy linear blend skinning; cage precomputation cost.

- One harmonic-skinning frame (`skins.HarmonicSkin.pose`) of a 100,000-vertex tube with 8
  ring handles, against float32 numpy LBS with 8 influences on the same mesh (goal ≤ 1.5);
  and with weights truncated to 4 against 4-influence LBS (goal ≤ 1.0). Both in float64
  (rigkit's default) and float32 (``dtype=np.float32``, the same precision as the LBS).
  The goals are against k-influence LBS as a skinning engine writes it — each vertex
  gathers its own k joint matrices (``mats[idx[:, c]]``; the faster of the whole-array and
  the slab form) — the same kind of reference as the spline-path benchmark's ("vs gather
  LBS" rows; docs/architecture.md describes the deformers measured here).
- For context, the same frames against the fastest formulation measured, which only exists
  because every vertex here blends the same K = 8 motors: a dense (12, K)·(K, V) product
  (BLAS) then one FMA pass per term, in cache-sized slabs ("vs dense LBS" rows, no goal).
  rigkit's own blend uses the same dense product for K ≤ 32; its remaining cost is the
  per-vertex exp, which LBS does not have.
- Cage harmonic coordinates for a 290-vertex cage at resolution 48: precomputation time and
  peak memory, measured in a child process (tracemalloc peak of numpy and Python buffers;
  the sparse Cholesky factor lives in C memory and is not included).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from benchmarks._util import best_time, record
from rigkit.shapes import tube

_SLAB = 8192


def _tube(n_vertices: int, sections: int = 24):
    rings = max(n_vertices // sections, 8)
    v, f = tube(rings, sections, radius=1.0, height=10.0)
    return v, f, rings


def _apply_rows(A, p, out):
    """Out (n, 3) = [A as 3×4 rows, component-major (12, n)] · (p, 1), p (3, n): one FMA pass per term."""
    x, y, z = p
    for r in range(3):
        o = A[4 * r] * x
        o += A[4 * r + 1] * y
        o += A[4 * r + 2] * z
        o += A[4 * r + 3]
        out[:, r] = o


def _lbs_dense(points32, wt32, mats32):
    """8-influence LBS: blend the (K, 12) matrices per vertex, apply."""
    V = points32.shape[0]

    def einsum_form():
        A = (wt32.T @ mats32).reshape(V, 3, 4)
        return np.einsum("vij,vj->vi", A[:, :, :3], points32) + A[:, :, 3]

    pt = np.ascontiguousarray(points32.T)
    mt = np.ascontiguousarray(mats32.T)  # (12, K)

    def slab_form():
        out = np.empty((V, 3), np.float32)
        for s in range(0, V, _SLAB):
            sl = slice(s, min(s + _SLAB, V))
            A = mt @ wt32[:, sl]
            _apply_rows(A, pt[:, sl], out[sl])
        return out

    return einsum_form, slab_form


def _lbs_sparse(points32, idx, val32, mats32):
    """k-influence LBS: gather k matrices per vertex, blend, apply."""
    V = points32.shape[0]
    k = idx.shape[1]

    def einsum_form():
        A = val32[:, 0, None] * mats32[idx[:, 0]]
        for c in range(1, k):
            A += val32[:, c, None] * mats32[idx[:, c]]
        A = A.reshape(V, 3, 4)
        return np.einsum("vij,vj->vi", A[:, :, :3], points32) + A[:, :, 3]

    pt = np.ascontiguousarray(points32.T)
    mt = np.ascontiguousarray(mats32.T)
    it, vt = np.ascontiguousarray(idx.T), np.ascontiguousarray(val32.T)

    def slab_form():
        out = np.empty((V, 3), np.float32)
        for s in range(0, V, _SLAB):
            sl = slice(s, min(s + _SLAB, V))
            A = np.take(mt, it[0, sl], axis=1)
            A *= vt[0, sl]
            for c in range(1, k):
                T = np.take(mt, it[c, sl], axis=1)
                T *= vt[c, sl]
                A += T
            _apply_rows(A, pt[:, sl], out[sl])
        return out

    return einsum_form, slab_form


def _cage_child(resolution: int) -> dict:
    code = f"""
import json, time
import numpy as np, trimesh
from skins.cage import cage_harmonic_coordinates
cage = trimesh.creation.uv_sphere(radius=1.0, count=[9, 18])
cage.merge_vertices()
v, f = np.asarray(cage.vertices) * [1.0, 0.6, 1.6], np.asarray(cage.faces)
rng = np.random.default_rng(0)
p = rng.uniform(-1, 1, size=(20000, 3))
p = p[np.linalg.norm(p, axis=1) < 0.85] * [1.0, 0.6, 1.6]
cage_harmonic_coordinates(v, f, p[:10], 6)  # warm imports
import tracemalloc
tracemalloc.start()
t = time.perf_counter()
lam, grid = cage_harmonic_coordinates(v, f, p, {resolution}, return_grid=True)
dt = time.perf_counter() - t
numpy_peak = tracemalloc.get_traced_memory()[1]
tracemalloc.stop()
print(json.dumps(dict(seconds=dt, traced_mb=numpy_peak / 2**20,
      cage_vertices=len(v),
      points=len(p), shape=grid.shape, interior=grid.n_interior, boundary=grid.n_boundary,
      stages=grid.seconds)))
"""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def run(quick: bool) -> list[dict]:
    from rigkit import Motor
    from skins import HarmonicSkin, truncate_weights

    n = 5_000 if quick else 100_000
    repeat = 3 if quick else 7
    v, f, rings = _tube(n)
    V = len(v)
    K = 8
    ring_ids = np.linspace(0, rings - 1, K).round().astype(int)
    handles = [np.arange(r * 24, (r + 1) * 24) for r in ring_ids]
    rng = np.random.default_rng(0)
    z = v[ring_ids * 24, 2]
    rest = Motor.from_translation(np.c_[np.zeros((K, 2)), z])  # handle frames on the axis
    posed = Motor.from_rotvec(rng.normal(scale=0.4, size=(K, 3)), rng.normal(scale=0.3, size=(K, 3))) * rest
    out = []
    skin = HarmonicSkin(v, f, handles, rest)
    mats32 = (posed * rest.inv()).as_matrix()[:, :3, :].reshape(K, 12).astype(np.float32)
    p32 = v.astype(np.float32)
    W = np.asarray(skin.full_weights)
    wt32 = np.ascontiguousarray(W.T, dtype=np.float32)
    a, b = (form() for form in _lbs_dense(p32, wt32, mats32))
    assert np.allclose(a, b, atol=1e-4), "LBS reference forms disagree"
    lbs8 = [best_time(form, repeat=repeat) for form in _lbs_dense(p32, wt32, mats32)]
    t_lbs8 = min(lbs8)
    # conventional 8-influence LBS: per-vertex joint indices (sorted by weight), gathered
    idx8, val8 = truncate_weights(W, K)
    forms8 = _lbs_sparse(p32, idx8.astype(np.int32), val8.astype(np.float32), mats32)
    assert all(np.allclose(form(), a, atol=1e-4) for form in forms8), "gather LBS disagrees"
    gather8 = [best_time(form, repeat=repeat) for form in forms8]
    skin32 = HarmonicSkin(v, f, handles, rest, dtype=np.float32)
    gather_rows = []
    for name, s in (("float64", skin), ("float32", skin32)):
        t = best_time(lambda s=s: s.pose(posed), repeat=repeat)
        out.append(
            record(
                f"skins.harmonic_skin frame {V} verts 8 handles ({name}) vs gather LBS",
                t,
                "s",
                reference="numpy float32 LBS, 8 joints gathered per vertex (mats[idx[:, c]])",
                reference_value=min(gather8),
                goal=1.5,
                lbs_gather_einsum_s=gather8[0],
                lbs_gather_slabs_s=gather8[1],
            )
        )
        gather_rows.append(
            record(
                f"skins.harmonic_skin frame {V} verts 8 handles ({name}) vs dense LBS",
                t,
                "s",
                reference="numpy float32 LBS, dense (12,K)@(K,V) blend of the 8 shared motors",
                reference_value=t_lbs8,
                lbs_einsum_s=lbs8[0],
                lbs_slabs_s=lbs8[1],
            )
        )
    skin4 = HarmonicSkin(v, f, handles, rest, k=4)
    skin4_32 = HarmonicSkin(v, f, handles, rest, k=4, dtype=np.float32)
    idx, val = skin4.influences
    w4 = np.zeros((K, V), np.float32)
    np.add.at(w4, (idx.T, np.arange(V)[None]), val.T.astype(np.float32))
    # k gathers per vertex, or (as rigkit does for few motors) a dense product with zeros
    forms4 = (*_lbs_sparse(p32, idx.astype(np.int32), val.astype(np.float32), mats32), _lbs_dense(p32, w4, mats32)[1])
    a, b, c = (form() for form in forms4)
    assert np.allclose(a, b, atol=1e-4) and np.allclose(a, c, atol=1e-4), "LBS forms disagree"
    lbs4 = [best_time(form, repeat=repeat) for form in forms4]
    t_lbs4 = min(lbs4)
    for name, s in (("float64", skin4), ("float32", skin4_32)):
        t = best_time(lambda s=s: s.pose(posed), repeat=repeat)
        out.append(
            record(
                f"skins.harmonic_skin frame {V} verts k=4 ({name}) vs gather LBS",
                t,
                "s",
                reference="numpy float32 LBS, 4 joints gathered per vertex (mats[idx[:, c]])",
                reference_value=min(lbs4[:2]),
                goal=1.0,
                truncation_error=skin4.truncation_error(posed).max,
                lbs_gather_einsum_s=lbs4[0],
                lbs_gather_slabs_s=lbs4[1],
            )
        )
        gather_rows.append(
            record(
                f"skins.harmonic_skin frame {V} verts k=4 ({name}) vs dense LBS",
                t,
                "s",
                reference="numpy float32 LBS, fastest incl. dense zero-padded blend",
                reference_value=t_lbs4,
                lbs_einsum_s=lbs4[0],
                lbs_slabs_s=lbs4[1],
                lbs_dense_s=lbs4[2],
            )
        )
    out.extend(gather_rows)
    cage = _cage_child(12 if quick else 48)
    out.append(
        record(
            f"skins.cage precompute {cage['cage_vertices']}-vertex cage, grid {'x'.join(map(str, cage['shape']))}",
            cage["seconds"],
            "s",
            points=cage["points"],
            interior=cage["interior"],
            boundary=cage["boundary"],
            stages=cage["stages"],
        )
    )
    out.append(record("skins.cage precompute peak memory (traced numpy buffers)", cage["traced_mb"], "MB"))
    return out
