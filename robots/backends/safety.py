"""The safety filter every command passes through: joint limits, rate limits, jump refusal.

Pure Python and numbers, no robot connection: a :class:`SafetyFilter` holds the
last commanded angle of each joint and the goal it is heading to.

- :meth:`SafetyFilter.accept` takes a new goal: each angle is clamped to its
  joint limits; if any clamped angle lies more than ``max_jump`` [rad] from the
  previous goal of that joint (right after :meth:`SafetyFilter.reset`: from the
  measured angle), the whole goal is refused with a reason and nothing changes.
  The hands (open fraction 0..1) are exempt: a gripper opens or closes at once.
- :meth:`SafetyFilter.step` moves the commanded angles towards the goal by at
  most ``speed_fraction * vmax * dt`` per joint, ``dt`` capped at ``max_dt``
  so a stalled caller cannot produce a large step.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

# The joints a teleoperation backend drives: both arms and the hands (open fraction).
ARM_JOINTS: tuple[str, ...] = (
    "LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll", "LWristYaw", "LHand",
    "RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll", "RWristYaw", "RHand",
)

DEFAULT_SPEED_FRACTION = 0.25
DEFAULT_MAX_JUMP = 0.5  # rad
DEFAULT_MAX_DT = 0.1  # s
# Grippers open and close in one go: their goals are clamped and rate-limited, never refused as jumps.
JUMP_EXEMPT: tuple[str, ...] = ("LHand", "RHand")


@dataclass(frozen=True)
class JointLimits:
    """Position limits [rad] and velocity limits [rad/s] of named joints.

    Attributes:
        names: Joint names (NAOqi's).
        lower: Lower position limit of each joint [rad] (hands: open fraction).
        upper: Upper position limit of each joint [rad].
        velocity: Velocity limit of each joint [rad/s], > 0.
    """

    names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    velocity: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.names)
        if not (len(self.lower) == len(self.upper) == len(self.velocity) == n) or n == 0:
            raise ValueError("names, lower, upper and velocity must be non-empty and of equal length")
        if len(set(self.names)) != n:
            raise ValueError(f"duplicate joint names in {self.names}")
        for name, lo, hi, v in zip(self.names, self.lower, self.upper, self.velocity):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"{name}: bad position limits {lo}..{hi}")
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: velocity limit must be > 0, got {v}")

    @classmethod
    def nao(cls, names: Iterable[str] = ARM_JOINTS) -> JointLimits:
        """NAO H25 V5 limits of ``names`` from the published figures (:mod:`robots.nao.figures`)."""
        from robots.nao.figures import JOINTS

        table = {joint.name: joint for joint in JOINTS}
        names = tuple(names)
        unknown = [name for name in names if name not in table]
        if unknown:
            raise ValueError(f"not NAO joints: {unknown}")
        rows = [table[name] for name in names]
        return cls(names, tuple(r.lower for r in rows), tuple(r.upper for r in rows),
                   tuple(r.velocity for r in rows))

    @classmethod
    def from_robot(cls, robot, names: Iterable[str] = ARM_JOINTS) -> JointLimits:
        """Limits of ``names`` from a :class:`robots.Robot` (``joint_names``, ``limits``, ``velocity_limits``)."""
        index = {name: i for i, name in enumerate(robot.joint_names)}
        names = tuple(names)
        unknown = [name for name in names if name not in index]
        if unknown:
            raise ValueError(f"not joints of the robot: {unknown}")
        rows = [index[name] for name in names]
        return cls(names, tuple(float(robot.limits[i, 0]) for i in rows),
                   tuple(float(robot.limits[i, 1]) for i in rows),
                   tuple(float(robot.velocity_limits[i]) for i in rows))

    def clamp(self, name: str, angle: float) -> float:
        """``angle`` moved inside the limits of ``name``."""
        i = self.names.index(name)
        return min(max(angle, self.lower[i]), self.upper[i])


@dataclass(frozen=True)
class Decision:
    """What the safety filter made of one goal.

    Attributes:
        accepted: Whether the goal was taken (False: nothing changes).
        goal: The clamped goal of the controlled joints {name: angle [rad]} (empty if refused).
        clamped: Joints moved inside their limits {name: (requested, clamped)} [rad].
        ignored: Names given that the filter does not control (other joints, typos).
        reason: Why it was refused (None if accepted).
    """

    accepted: bool
    goal: dict[str, float] = field(default_factory=dict)
    clamped: dict[str, tuple[float, float]] = field(default_factory=dict)
    ignored: tuple[str, ...] = ()
    reason: str | None = None


class SafetyFilter:
    """Clamp to joint limits, rate-limit to ``speed_fraction`` of the velocity limits, refuse jumps.

    Args:
        limits: The controlled joints and their limits.
        speed_fraction: Fraction of each joint's velocity limit a command may reach, in (0, 1].
        max_jump: Largest change of a joint's goal accepted at once [rad], > 0.
        max_dt: Longest time step :meth:`step` credits [s], > 0.
        jump_exempt: Joints never refused for a jump (the hands: open fraction 0..1).
    """

    def __init__(self, limits: JointLimits, speed_fraction: float = DEFAULT_SPEED_FRACTION,
                 max_jump: float = DEFAULT_MAX_JUMP, max_dt: float = DEFAULT_MAX_DT,
                 jump_exempt: Iterable[str] = JUMP_EXEMPT) -> None:
        self.speed_fraction = speed_fraction
        if not (math.isfinite(max_jump) and max_jump > 0):
            raise ValueError(f"max_jump must be > 0 [rad], got {max_jump}")
        if not (math.isfinite(max_dt) and max_dt > 0):
            raise ValueError(f"max_dt must be > 0 [s], got {max_dt}")
        self.limits = limits
        self.jump_exempt = frozenset(jump_exempt)
        self.max_jump = float(max_jump)
        self.max_dt = float(max_dt)
        self._index = {name: i for i, name in enumerate(limits.names)}
        self._position: dict[str, float] = {}
        self._goal: dict[str, float] = {}
        self._reference: dict[str, float] = {}

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.limits.names

    @property
    def speed_fraction(self) -> float:
        """Fraction of each joint's velocity limit a command may reach, in (0, 1]; may be changed any time."""
        return self._speed_fraction

    @speed_fraction.setter
    def speed_fraction(self, value: float) -> None:
        value = float(value)
        if not 0.0 < value <= 1.0:
            raise ValueError(f"speed_fraction must be in (0, 1], got {value}")
        self._speed_fraction = value

    def max_speed(self, name: str) -> float:
        """Highest speed a command of ``name`` may reach [rad/s]."""
        return self.speed_fraction * self.limits.velocity[self._index[name]]

    @property
    def position(self) -> dict[str, float]:
        """The last commanded angle of each joint [rad] (from :meth:`reset`, then :meth:`step`)."""
        return dict(self._position)

    @property
    def goal(self) -> dict[str, float]:
        """The accepted goal, only the joints given since the last :meth:`reset` [rad]."""
        return dict(self._goal)

    @property
    def settled(self) -> bool:
        """Whether every goal joint has been reached."""
        return all(self._position[name] == angle for name, angle in self._goal.items())

    def reset(self, current: Mapping[str, float]) -> None:
        """Start from ``current`` angles (the robot's measured ones) with no goal.

        Every controlled joint must be given; values outside the limits are
        clamped (only as the start of the next steps, nothing is sent).
        """
        missing = [name for name in self.limits.names if name not in current]
        if missing:
            raise ValueError(f"current angles missing for {missing}")
        position = {}
        for name in self.limits.names:
            angle = float(current[name])
            if not math.isfinite(angle):
                raise ValueError(f"current angle of {name} is not finite: {angle}")
            position[name] = self.limits.clamp(name, angle)
        self._position = position
        self._reference = dict(position)
        self._goal = {}

    def clear_goal(self) -> None:
        """Forget the goal: :meth:`step` stops moving (the commanded angles stay)."""
        self._goal = {}
        self._reference = dict(self._position)

    def hold(self, name: str, angle: float) -> None:
        """``name`` was moved outside the filter (a hand opened or closed): continue from ``angle``, no goal."""
        angle = self.limits.clamp(name, float(angle))
        self._position[name] = angle
        self._reference[name] = angle
        self._goal.pop(name, None)

    def accept(self, targets: Mapping[str, float], allow_jump: bool = False) -> Decision:
        """Take ``targets`` {name: angle [rad]} as the new goal, clamped, unless a joint would jump.

        ``allow_jump`` (an explicit "go there slowly" by the user) skips the
        jump check; the goal is still clamped and rate-limited.
        """
        if not self._position:
            return Decision(False, reason="no start angles (reset the filter first)")
        goal: dict[str, float] = {}
        clamped: dict[str, tuple[float, float]] = {}
        ignored = []
        for name, value in targets.items():
            if name not in self._index:
                ignored.append(name)
                continue
            try:
                angle = float(value)
            except (TypeError, ValueError):
                return Decision(False, ignored=tuple(ignored), reason=f"{name}: angle {value!r} is not a number")
            if not math.isfinite(angle):
                return Decision(False, ignored=tuple(ignored), reason=f"{name}: angle {angle} is not finite")
            inside = self.limits.clamp(name, angle)
            if inside != angle:
                clamped[name] = (angle, inside)
            goal[name] = inside
        ignored_t = tuple(ignored)
        if not goal:
            return Decision(False, ignored=ignored_t, reason="no controlled joint in the command")
        for name, angle in goal.items():
            jump = abs(angle - self._reference[name])
            if jump > self.max_jump and not allow_jump and name not in self.jump_exempt:
                return Decision(
                    False, clamped=clamped, ignored=ignored_t,
                    reason=f"refused: {name} would jump {jump:.3f} rad from {self._reference[name]:.3f} "
                    f"to {angle:.3f} (max_jump {self.max_jump:.3f} rad)",
                )
        self._goal.update(goal)
        self._reference.update(goal)
        return Decision(True, goal=goal, clamped=clamped, ignored=ignored_t)

    def step(self, dt: float) -> dict[str, float]:
        """Move towards the goal for ``dt`` seconds; the new commanded angles of the goal joints.

        Empty when there is no goal. Each joint moves at most
        ``speed_fraction * vmax * min(dt, max_dt)``.
        """
        if not self._goal:
            return {}
        dt = min(max(float(dt), 0.0), self.max_dt)
        command = {}
        for name, target in self._goal.items():
            current = self._position[name]
            limit = self.max_speed(name) * dt
            delta = min(max(target - current, -limit), limit)
            # Land exactly on the target once within reach (no round-off creep).
            new = target if abs(target - current) <= limit else current + delta
            self._position[name] = new
            command[name] = new
        return command
