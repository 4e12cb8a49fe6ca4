"""Mesh geometry: clean-up and welding, Laplacians, harmonic fields, sparse SPD solves.

Bottom layer beside :mod:`rigkit.algebra`: plain arrays in, plain arrays out.
"""

from rigkit.geometry.harmonic import HarmonicSolver, harmonic_field, harmonic_weights
from rigkit.geometry.laplacian import edge_weights, laplacian
from rigkit.geometry.linsolve import SPDSolver
from rigkit.geometry.mesh import vertex_normals

__all__ = [
    "HarmonicSolver",
    "SPDSolver",
    "edge_weights",
    "harmonic_field",
    "harmonic_weights",
    "laplacian",
    "vertex_normals",
]
