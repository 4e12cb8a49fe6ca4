"""Mesh deformers driven by CGA motors: spline path, harmonic skinning, FFD, cage, ARAP."""

from skins.weighted import TruncationError, WeightedDeformer, normalize_weights, truncate_weights
from skins.bases import Basis, averaging_knots, bezier, bspline, clamped_uniform_knots, greville, lagrange, linear
from skins.fit import KeyFitter, SplineFit, chord_parameters, fit_key_motors, unwrap_logs
from skins.spline_path import SplinePathDeformer
from skins.ffd import FreeFormDeformer, bernstein, ffd_weights, lattice_coordinates
from skins.cage import CageDeformer, CageGrid, cage_harmonic_coordinates
from skins.harmonic_skin import HarmonicSkin, handles_from_greville, harmonic_skin_weights
from skins.arap import ARAPDeformer, ARAPResult
from skins.horn import horn_matrix, optimal_quaternions, optimal_rotations
