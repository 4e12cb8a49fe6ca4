"""Inverse kinematics solvers for rigkit (FABRIK).

FABRIK (Aristidou & Lasenby 2011) on joint positions, with joint limits, several end
effectors and joint motors for the deformers::

    import ik
    chain = ik.Chain(rest_positions, constraints={1: ik.Hinge((1, 0, 0), (0, 2.5))})
    result = chain.solve(target)            # .positions .error .iterations .reached
    Q = result.joint_motors()               # rigkit.Motor (n+1,): posed × inverse rest
    batch = ik.solve_batch(positions, targets)   # many independent chains at once
"""

from ik.batch import BatchResult, solve_batch
from ik.chain import Chain, IKResult
from ik.constraints import BallSocket, Hinge, TwistLimit
from ik.tree import Tree, TreeResult

__all__ = [
    "BallSocket",
    "BatchResult",
    "Chain",
    "Hinge",
    "IKResult",
    "Tree",
    "TreeResult",
    "TwistLimit",
    "solve_batch",
]
