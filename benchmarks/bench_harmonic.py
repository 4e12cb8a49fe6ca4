"""Harmonic weights (rigkit.geometry.harmonic) against libigl's ``igl.harmonic(V, F, b, bc, 1)``.

Icospheres with two handle columns (the caps |z| > 0.9), same mesh, same run, timed in
alternation so that load from other processes hits both alike:

- first solve: ``harmonic_weights(..., weighting="cotangent")`` from scratch (Laplacian,
  components, factorization, solve) against ``igl.harmonic`` (which is cotangent), at 10,242
  and 40,962 vertices (2,562 and 10,242 with ``--quick``), goal ≤ 1.0 at both;
- re-solve: ``HarmonicSolver.solve_vertex_values`` with new per-vertex boundary values on a
  prebuilt solver, against libigl's prefactored solve of the same problem
  (``min_quad_with_fixed_precompute`` once, then ``min_quad_with_fixed_solve``) given the
  same values array, goal ≤ 0.4;
- mean-value and SciPy-fallback first solves, reported against the same reference;
- peak memory: the rise of the resident set's high-water mark over each first solve
  (reset through /proc/self/clear_refs), in a fresh child process after one warm-up call
  of each on a small mesh — this sees SuperLU's, CHOLMOD's and Eigen's memory, which
  tracemalloc does not; tracemalloc where /proc is absent.
"""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from benchmarks._util import best_interleaved, record


def _problem(subdivisions: int):
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    f = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    handles = [np.flatnonzero(v[:, 2] > 0.9), np.flatnonzero(v[:, 2] < -0.9)]
    b = np.concatenate(handles)
    bc = np.zeros((len(b), 2))
    bc[: len(handles[0]), 0] = 1.0
    bc[len(handles[0]) :, 1] = 1.0
    return v, f, handles, b, bc


def _status_kib(key: str) -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key):
                return int(line.split()[1])
    raise KeyError(key)


def _peak_mib(fn) -> float:
    """Rise of the resident set's high-water mark during ``fn()``, in MiB."""
    gc.collect()
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")  # resets VmHWM to the current resident set
    before = _status_kib("VmRSS:")
    fn()
    return (_status_kib("VmHWM:") - before) / 1024


def _memory_child(subdivisions: int) -> None:
    """Run in a fresh process: print the peak memory of both first solves as JSON."""
    import igl

    from rigkit.geometry.harmonic import harmonic_weights

    # one call of each on a small mesh first: the first call in a process loads the
    # compiled kernels (numba's LLVM, ~45 MiB once), which is not the memory of a solve
    small = _problem(1)
    harmonic_weights(small[0], small[1], small[2], weighting="cotangent")
    igl.harmonic(small[0], small[1], small[3], small[4], 1)
    v, f, handles, b, bc = _problem(subdivisions)
    ours = _peak_mib(lambda: harmonic_weights(v, f, handles, weighting="cotangent"))
    ref = _peak_mib(lambda: igl.harmonic(v, f, b, bc, 1))
    print(json.dumps({"ours": ours, "igl": ref}))


def _peak_memory(subdivisions: int) -> tuple[float | None, float | None, str]:
    """Peak memory of both first solves, measured in a child process.

    A fresh process with glibc's mmap threshold pinned gives freed large buffers back to
    the system at once, so the high-water mark of one call is not hidden by heap memory
    left over from an earlier one. Falls back to tracemalloc (NumPy/Python heap only,
    CHOLMOD's and Eigen's memory unseen) where /proc is missing.
    """
    if os.path.exists("/proc/self/clear_refs"):
        env = dict(os.environ, MALLOC_MMAP_THRESHOLD_="65536", MALLOC_TRIM_THRESHOLD_="0")
        proc = subprocess.run(
            [
                sys.executable,
                "-c",
                f"from benchmarks.bench_harmonic import _memory_child; _memory_child({subdivisions})",
            ],
            cwd=Path(__file__).resolve().parents[1],
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        if proc.returncode == 0:
            out = json.loads(proc.stdout.strip().splitlines()[-1])
            return out["ours"], out["igl"], "peak RSS rise (child process)"
    from rigkit.geometry.harmonic import harmonic_weights

    v, f, handles, _, _ = _problem(subdivisions)
    tracemalloc.start()
    try:
        harmonic_weights(v, f, handles, weighting="cotangent")
        return tracemalloc.get_traced_memory()[1] / 2**20, None, "tracemalloc peak"
    finally:
        tracemalloc.stop()


def _one_shot_backend() -> str:
    """The backend ``harmonic_weights`` factors with (``SPDSolver(..., solves="one")``)."""
    from rigkit.geometry.linsolve import SPDSolver

    return SPDSolver(sp.identity(1, format="csr"), solves="one").backend


def run(quick: bool) -> list[dict]:
    try:
        import igl
    except ImportError:
        return []
    from rigkit.geometry.harmonic import HarmonicSolver, harmonic_weights
    from rigkit.geometry.linsolve import available_backends

    records = []
    rng = np.random.default_rng(0)
    for sub in [4, 5] if quick else [5, 6]:
        v, f, handles, b, bc = _problem(sub)
        n = len(v)
        goal = (lambda g: None) if quick else (lambda g: g)
        # best of alternated rounds: on the shared 2-core machine single runs of either side
        # vary by ±15 %
        rounds = 2 if quick else 7

        def ref():
            return igl.harmonic(v, f, b, bc, 1)

        def ours():
            return harmonic_weights(v, f, handles, weighting="cotangent")

        err = float(np.abs(ours() - ref()).max())
        t_ours, t_ref = best_interleaved(ours, ref, rounds)
        backend = _one_shot_backend()  # what harmonic_weights factors with
        records.append(
            record(
                f"harmonic first solve cotangent, {n} vertices, 2 cols",
                t_ours,
                "s",
                reference="igl.harmonic k=1",
                reference_value=t_ref,
                goal=goal(1.0),
                backend=backend,
                max_abs_diff_vs_igl=err,
            )
        )

        # libigl's re-solve: the same Dirichlet problem (min ½xᵀ(−L)x, x_b fixed) prefactored,
        # its fixed vertices listed in the order solve_vertex_values takes them, so that both
        # sides get the very same (C, 2) array of per-vertex boundary values
        solver = HarmonicSolver(v, f, handles, weighting="cotangent")
        fixed_at = solver.constrained_vertices
        data = igl.min_quad_with_fixed_data()
        igl.min_quad_with_fixed_precompute(
            (-igl.cotmatrix(v, f)).tocsc(), fixed_at.astype(np.int64), sp.csc_matrix((0, n)), True, data
        )
        zeros, no_eq = np.zeros((n, 2)), np.zeros((0, 2))
        in_set = np.isin(fixed_at, handles[1]).astype(np.intp)  # each fixed vertex's handle
        fixed = [rng.uniform(size=(2, 2))[in_set] for _ in range(5)]
        diff = max(
            float(np.abs(solver.solve_vertex_values(y) - igl.min_quad_with_fixed_solve(data, zeros, y, no_eq)).max())
            for y in fixed
        )
        t_re, t_re_ref = best_interleaved(
            lambda: [solver.solve_vertex_values(y) for y in fixed],
            lambda: [igl.min_quad_with_fixed_solve(data, zeros, y, no_eq) for y in fixed],
            rounds * 2,
        )
        records.append(
            record(
                f"harmonic re-solve new boundary values, {n} vertices, 2 cols",
                t_re / len(fixed),
                "s",
                reference="igl min_quad_with_fixed_solve, prefactored",
                reference_value=t_re_ref / len(fixed),
                goal=goal(0.4),
                backend=solver.backend,
                max_abs_diff_vs_igl=diff,
            )
        )

        t_mv, t_ref_mv = best_interleaved(lambda: harmonic_weights(v, f, handles), ref, 1 if quick else 2)
        records.append(
            record(
                f"harmonic first solve mean-value, {n} vertices, 2 cols",
                t_mv,
                "s",
                reference="igl.harmonic k=1 (cotangent)",
                reference_value=t_ref_mv,
                backend=backend,
            )
        )
        for other in (b for b in available_backends() if b != backend):  # the other backend, forced
            t_sp, t_ref_sp = best_interleaved(
                lambda other=other: harmonic_weights(v, f, handles, weighting="cotangent", backend=other), ref, 1
            )
            records.append(
                record(
                    f"harmonic first solve cotangent, {other} backend, {n} vertices",
                    t_sp,
                    "s",
                    reference="igl.harmonic k=1",
                    reference_value=t_ref_sp,
                    backend=other,
                )
            )

        if not quick or sub == 5:
            m_ours, m_ref, how = _peak_memory(sub)
            records.append(
                record(
                    f"harmonic first solve peak memory, {n} vertices",
                    m_ours,
                    "MiB",
                    reference="igl.harmonic k=1",
                    reference_value=m_ref,
                    method=how,
                )
            )
    return records
