"""Pointing task: turn the fingers (the hand frame's x axis) towards a direction.

Five arm joints leave about one free parameter at a fixed hand position (the
elbow swivel), so pointing is a soft task: it acts only in the null space of
the position task and is pursued as far as that freedom allows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robots.ik.arm import HandState


@dataclass(frozen=True)
class PointingTask:
    """Point the fingers along ``direction``.

    Attributes:
        direction: Unit direction (3,) in the arm model's frame [-].
        gain: Fraction of the direction error corrected per iteration [-].
        damping: Damping of the least-squares step in the position task's null space [-].
    """

    direction: np.ndarray
    gain: float = 1.0
    damping: float = 1e-3

    def error(self, hand: HandState) -> np.ndarray:
        """Requested minus current finger direction (3,) [-]."""
        return self.direction - hand.direction

    @staticmethod
    def jacobian(hand: HandState) -> np.ndarray:
        """Derivative of the finger direction by the joint angles (3, n) [1/rad].

        Joint ``i`` turns the hand at angular velocity ``w_i`` (the Jacobian's
        angular rows), which moves the direction ``d`` at ``w_i x d``.
        """
        return np.cross(hand.jacobian[3:].T, hand.direction).T

    def angle(self, hand: HandState) -> float:
        """Angle between the fingers and the requested direction [rad]."""
        return math.acos(min(1.0, max(-1.0, float(hand.direction @ self.direction))))
