"""Posture task: a light pull towards a rest posture where the position task leaves freedom."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PostureTask:
    """Pull the arm towards ``rest``, keeping the elbow natural; acts only in the position task's null space.

    Attributes:
        rest: Rest angles (n,) [rad], inside the joint limits.
        gain: Fraction of the distance to ``rest`` covered per iteration [-].
    """

    rest: np.ndarray
    gain: float = 0.05

    def step(self, q: np.ndarray) -> np.ndarray:
        """The joint change this task asks for at ``q`` (n,) [rad]."""
        return self.gain * (self.rest - q)
