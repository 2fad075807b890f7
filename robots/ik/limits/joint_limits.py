"""Joint position limits, held exactly: every iterate is clamped, and a joint at a limit is locked.

Clamping alone would let a joint pressed against its limit absorb the step
the other joints should have taken. A joint at a limit whose step points out
of its range is therefore taken out of the step (an active set) and the step is
recomputed with the others.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class JointLimits:
    """Position limits of the arm's joints.

    Attributes:
        lower: Lower limits (n,) [rad].
        upper: Upper limits (n,) [rad].
    """

    lower: np.ndarray
    upper: np.ndarray

    def clamp(self, q: np.ndarray) -> np.ndarray:
        """``q`` (n,) [rad] moved inside the limits."""
        return np.minimum(np.maximum(q, self.lower), self.upper)

    def contains(self, q: np.ndarray) -> bool:
        """Whether every angle of ``q`` [rad] is inside its limits."""
        return bool(np.all(q >= self.lower) and np.all(q <= self.upper))

    def at_limits(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Joints (n,) [bool] of ``q`` [rad] at (or beyond) their lower and their upper limits; None if none is."""
        lower, upper = q <= self.lower, q >= self.upper
        return (lower, upper) if np.count_nonzero(lower) or np.count_nonzero(upper) else None

    @staticmethod
    def blocking(at_limits: tuple[np.ndarray, np.ndarray], step: np.ndarray) -> np.ndarray:
        """Joints (n,) [bool] at a limit (from :meth:`at_limits`) whose ``step`` [rad] points out of the range."""
        lower, upper = at_limits
        return (lower & (step < 0.0)) | (upper & (step > 0.0))

    def around(self, q: np.ndarray, reach: np.ndarray) -> JointLimits:
        """These limits narrowed to ``q`` +- ``reach`` (n,) [rad], e.g. as far as velocity limits allow in a tick."""
        return JointLimits(np.maximum(self.lower, q - reach), np.minimum(self.upper, q + reach))

    def interior(self, fractions: np.ndarray) -> np.ndarray:
        """Configurations (..., n) [rad] at ``fractions`` (..., n) [-] of each joint's range."""
        return self.lower + fractions * (self.upper - self.lower)
