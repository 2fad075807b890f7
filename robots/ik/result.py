"""The outcome of one IK solve."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

POSITION_TOLERANCE = 1e-4
"""[m] A hand closer than this to its target has reached it."""


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK solve; an unreachable target is reported here, never raised.

    Attributes:
        q: Configuration [rad], within the limits: the arm's angles from
            :class:`~robots.ik.solver.ArmSolver`, the whole robot's (one angle
            per joint of ``Robot.joint_names``) from ``Robot.solve_ik``.
        reached: Whether the hand is within :data:`POSITION_TOLERANCE` of the target.
        error: Distance from the hand to the target [m].
        iterations: IK iterations spent, restarts included.
        pointing_error: Angle between the fingers and the requested direction [rad] (None without one).
    """

    q: np.ndarray
    reached: bool
    error: float
    iterations: int
    pointing_error: float | None = None
