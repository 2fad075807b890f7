"""Position task: put the hand frame's origin at a target point. The IK's primary task."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robots.ik.arm import HandState


@dataclass(frozen=True)
class PositionTask:
    """Bring the hand to ``target``, solved by damped least squares.

    The damping grows with the squared error (``lambda^2 = damping_floor +
    damping_gain * |e|^2``): long, well-conditioned steps far from the target,
    Gauss-Newton convergence close to it (Sugihara, IEEE T-RO 2011). A far
    target only sets the direction: the error is steered by at most
    ``max_error``.

    Attributes:
        target: Target position (3,) in the arm model's frame [m].
        max_error: Longest error a step is computed for [m].
        damping_floor: Smallest damping, keeping steps bounded at singular configurations [m^2].
        damping_gain: Damping per squared error [-].
    """

    target: np.ndarray
    max_error: float = 0.2
    damping_floor: float = 1e-7
    damping_gain: float = 1.0

    def error(self, hand: HandState) -> np.ndarray:
        """Target minus hand position (3,) [m]."""
        return self.target - hand.position

    @staticmethod
    def jacobian(hand: HandState) -> np.ndarray:
        """Derivative of the hand position by the joint angles (3, n) [m/rad]."""
        return hand.jacobian[:3]

    def steering(self, error: np.ndarray, distance: float) -> tuple[np.ndarray, float]:
        """The error a step corrects (3,) [m] and its damping [m^2], for ``error`` of length ``distance`` [m]."""
        if distance > self.max_error:
            error = error * (self.max_error / distance)
            distance = self.max_error
        return error, self.damping_floor + self.damping_gain * distance * distance


def distance(error: np.ndarray) -> float:
    """Length of ``error`` (3,) [m], without overflow for far targets."""
    return math.hypot(*error.tolist())
