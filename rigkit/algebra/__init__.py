"""The motor algebra: rigid motions as even multivectors of conformal geometric algebra.

:class:`Motor` is the batched, immutable motor type; :mod:`rigkit.algebra.kernels`
holds its closed-form exp, log, product and sandwich on plain arrays, and
:mod:`rigkit.algebra.screw` the fused exp-and-apply kernel the deformers run per frame;
:class:`Similarity` is a motor after a uniform dilation (stretchy chains).
This is the bottom layer of rigkit: it imports nothing of the project but its errors.
"""

from rigkit.algebra.motor import Motor
from rigkit.algebra.rigid import rigid_matrix
from rigkit.algebra.similarity import Similarity

__all__ = ["Motor", "Similarity", "rigid_matrix"]
