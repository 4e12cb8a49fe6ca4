"""Mesh deformers driven by CGA motors: spline path, harmonic skinning, FFD, cage, ARAP."""

from .weighted import TruncationError, WeightedDeformer, normalize_weights, truncate_weights
from .bases import Basis, averaging_knots, bezier, bspline, clamped_uniform_knots, greville, lagrange, linear
from .fit import KeyFitter, SplineFit, chord_parameters, fit_key_motors, unwrap_logs
from .spline_path import SplinePathDeformer
from .ffd import FreeFormDeformer, bernstein, ffd_weights, lattice_coordinates
from .cage import CageDeformer, CageGrid, cage_harmonic_coordinates
from .harmonic_skin import HarmonicSkin, handles_from_greville, harmonic_skin_weights
from .arap import ARAPDeformer, ARAPResult
from .horn import horn_matrix, optimal_quaternions, optimal_rotations
