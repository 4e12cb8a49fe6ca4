"""Mesh deformers driven by CGA motors: spline path, harmonic skinning, FFD, cage, ARAP."""

from skins.arap import ARAPDeformer, ARAPResult
from skins.bases import Basis, averaging_knots, bezier, bspline, clamped_uniform_knots, greville, lagrange, linear
from skins.cage import CageDeformer, CageGrid, cage_harmonic_coordinates
from skins.ffd import FreeFormDeformer, bernstein, ffd_weights, lattice_coordinates
from skins.fit import KeyFitter, SplineFit, chord_parameters, fit_key_motors, path_motions, unwrap_logs
from skins.harmonic_skin import HarmonicSkin, handles_from_greville, harmonic_skin_weights
from skins.horn import horn_matrix, optimal_quaternions, optimal_rotations
from skins.spline_path import SplinePathDeformer
from skins.weighted import MotorLike, TruncationError, WeightedDeformer, as_motors, normalize_weights, truncate_weights

__all__ = [
    "ARAPDeformer",
    "ARAPResult",
    "Basis",
    "CageDeformer",
    "CageGrid",
    "FreeFormDeformer",
    "HarmonicSkin",
    "KeyFitter",
    "MotorLike",
    "SplineFit",
    "SplinePathDeformer",
    "TruncationError",
    "WeightedDeformer",
    "as_motors",
    "averaging_knots",
    "bernstein",
    "bezier",
    "bspline",
    "cage_harmonic_coordinates",
    "chord_parameters",
    "clamped_uniform_knots",
    "ffd_weights",
    "fit_key_motors",
    "greville",
    "handles_from_greville",
    "harmonic_skin_weights",
    "horn_matrix",
    "lagrange",
    "lattice_coordinates",
    "linear",
    "normalize_weights",
    "optimal_quaternions",
    "optimal_rotations",
    "path_motions",
    "truncate_weights",
    "unwrap_logs",
]
