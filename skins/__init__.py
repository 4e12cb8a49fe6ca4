"""Mesh deformers driven by CGA motors: spline path, harmonic skinning, FFD, cage, ARAP."""
