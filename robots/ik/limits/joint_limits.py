"""Joint position limits, held exactly: every iterate is clamped, and a joint at a limit is locked.

Clamping alone would let a joint pressed against its limit absorb the step
the other joints should have taken. A joint at a limit whose step points out
of its range is therefore taken out of the step (an active set) and the step is
recomputed with the others.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_AT_LIMIT = 1e-12  # [rad] closer than this to a limit is at it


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

    def fraction_inside(self, q: np.ndarray, step: np.ndarray) -> float:
        """The largest fraction in [0, 1] of ``step`` (n,) [rad] that keeps ``q`` (n,) [rad] inside the limits.

        A step scaled as a whole keeps its direction; clipping joint by joint would not. With the box of a
        control tick's velocity limits that matters: the step balances the posture pull against the hand's
        position, and a clipped joint loses its share of that, so the next iterate swings the hand away.
        """
        # plain floats: called once per IK iteration, on five joints, where numpy's per-call cost dominates
        fraction = 1.0
        for angle, delta, low, high in zip(q.tolist(), step.tolist(), self.lower.tolist(), self.upper.tolist()):
            room = high - angle if delta > 0.0 else low - angle  # signed, the way the joint steps
            # a joint already at its limit (within rounding) does not stop the others: clamping holds it there
            if delta != 0.0 and abs(room) > _AT_LIMIT:
                fraction = min(fraction, room / delta)
        return max(0.0, fraction)

    def around(self, q: np.ndarray, reach: np.ndarray) -> JointLimits:
        """These limits narrowed to ``q`` +- ``reach`` (n,) [rad], e.g. as far as velocity limits allow in a tick."""
        return JointLimits(np.maximum(self.lower, q - reach), np.minimum(self.upper, q + reach))

    def interior(self, fractions: np.ndarray) -> np.ndarray:
        """Configurations (..., n) [rad] at ``fractions`` (..., n) [-] of each joint's range."""
        return self.lower + fractions * (self.upper - self.lower)
