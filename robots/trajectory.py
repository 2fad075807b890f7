"""Joint trajectories: configurations along a hand path, timed within the velocity limits."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def velocity_limited_times(start: np.ndarray, positions: np.ndarray, velocity_limits: np.ndarray,
                           speed_fraction: float = 1.0) -> np.ndarray:
    """Timestamps [s] of ``positions`` (T, nq) [rad] reached from ``start`` (nq,) at t = 0.

    Each segment lasts as long as its slowest joint needs at ``speed_fraction``
    of its velocity limit [rad/s], so no joint exceeds its limit when the
    configurations are interpolated linearly.
    """
    if not 0.0 < speed_fraction <= 1.0:
        raise ValueError(f"speed_fraction must be in (0, 1], got {speed_fraction}")
    steps = np.abs(np.diff(np.vstack([start, positions]), axis=0))
    durations = np.max(steps / (speed_fraction * velocity_limits), axis=1)
    return np.cumsum(durations)


@dataclass(frozen=True)
class JointTrajectory:
    """One hand following a Cartesian path.

    Attributes:
        side: The hand, "left" or "right".
        joint_names: Names of the columns of ``positions``.
        times: (T,) time of each point [s], counted from the start configuration at t = 0; non-decreasing.
        positions: (T, nq) configuration at each point [rad].
        hand_path: (T, 3) hand position reached at each point, world frame [m].
        targets: (T, 3) requested hand position, world frame [m].
        reached: (T,) whether each target was reached.
    """

    side: str
    joint_names: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray
    hand_path: np.ndarray
    targets: np.ndarray
    reached: np.ndarray

    @property
    def duration(self) -> float:
        """Time of the last point [s]."""
        return float(self.times[-1])

    @property
    def all_reached(self) -> bool:
        """Whether every target was reached."""
        return bool(np.all(self.reached))

    def to_dict(self) -> dict:
        """Plain lists and numbers, ready for ``json.dumps``."""
        return {
            "side": self.side,
            "joint_names": list(self.joint_names),
            "times": self.times.tolist(),
            "positions": self.positions.tolist(),
            "hand_path": self.hand_path.tolist(),
            "targets": self.targets.tolist(),
            "reached": self.reached.tolist(),
        }



def limited_times(start: np.ndarray, positions: np.ndarray, velocity_limits: np.ndarray, speed_fraction: float,
                  hand_steps: np.ndarray, max_hand_speed: float) -> np.ndarray:
    """Timestamps [s] as :func:`velocity_limited_times`, and no faster than ``max_hand_speed`` [m/s] at the hand.

    ``hand_steps`` (T,) [m] is how far the hand moves into each of ``positions``
    (the first from where it is at ``start``); each step lasts at least that
    distance over ``max_hand_speed`` (linear interpolation between points).
    """
    if not max_hand_speed > 0.0:
        raise ValueError(f"max_hand_speed must be > 0 m/s, got {max_hand_speed}")
    joint_times = velocity_limited_times(start, positions, velocity_limits, speed_fraction)
    joint_durations = np.diff(np.concatenate([[0.0], joint_times]))
    return np.cumsum(np.maximum(joint_durations, np.asarray(hand_steps, dtype=float) / max_hand_speed))
