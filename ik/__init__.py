"""Inverse kinematics solvers for rigkit (FABRIK)."""
