"""NAO's walking base: a pose in the ground plane."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class BasePose:
    """Where the robot stands: position on the ground and heading.

    Attributes:
        x: Forward position of the torso in the world [m].
        y: Leftward position of the torso in the world [m].
        yaw: Heading about the world's z axis [rad]; 0 faces world +x.
    """

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (self.x, self.y, self.yaw)):
            raise ValueError(f"base pose must be finite, got x={self.x}, y={self.y}, yaw={self.yaw}")

    def moved(self, forward: float = 0.0, left: float = 0.0, turn: float = 0.0) -> BasePose:
        """The pose after walking ``forward`` and ``left`` [m] in the robot's own frame, then turning by ``turn`` [rad].

        The same convention as NAOqi's ``ALMotion.moveTo(x, y, theta)``.
        """
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        yaw = math.remainder(self.yaw + turn, math.tau)
        return BasePose(self.x + c * forward - s * left, self.y + s * forward + c * left, yaw)
