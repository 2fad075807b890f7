"""Arm IK on Pinocchio, one concept per module.

- :mod:`robots.ik.arm`: one arm as a reduced Pinocchio model (hand placement, frame Jacobian, joint limits);
- :mod:`robots.ik.tasks`: the position task (primary), the pointing and posture tasks (its null space);
- :mod:`robots.ik.limits`: joint position limits, held exactly;
- :mod:`robots.ik.solver`: damped least squares with task priority, an active set and restarts;
- :mod:`robots.ik.result`, :mod:`robots.ik.exceptions`.

See ``robots/examples/nao_circle.py`` for the robot-level API (``Robot.solve_ik``, ``Robot.track``).
"""

from robots.ik.arm import ArmModel, HandState
from robots.ik.exceptions import ArmModelError, IKError, InvalidTarget
from robots.ik.limits import JointLimits
from robots.ik.result import POSITION_TOLERANCE, IKResult
from robots.ik.solver import MAX_ITERATIONS, SEED_COUNT, ArmSolver
from robots.ik.tasks import PointingTask, PositionTask, PostureTask

__all__ = [
    "MAX_ITERATIONS",
    "POSITION_TOLERANCE",
    "SEED_COUNT",
    "ArmModel",
    "ArmModelError",
    "ArmSolver",
    "HandState",
    "IKError",
    "IKResult",
    "InvalidTarget",
    "JointLimits",
    "PointingTask",
    "PositionTask",
    "PostureTask",
]
