"""Play an exported joint trajectory on a backend, through the same safety filter, or dry-run it.

Accepted documents (a dict, JSON text, or a path to a JSON file):

- :meth:`robots.JointTrajectory.to_dict`: ``{"joint_names": [...], "times": [...], "positions": [[...], ...]}``;
- the app's export ``{"format": "knotfield.trajectory", "arms": [{"side", "joint_names",
  "samples": [{"t", "q"}, ...]}, ...]}``: every arm is played at once, each
  contributing only its own side's joints (``L...`` / ``R...``);
- the knotting export (``knotfield tie --export``): its ``"joint_trajectory"``
  ``{"time": [...], "joint_names": [...], "angles": [[...], ...]}``;
- any ``{"joint_names": [...], "samples" | "frames" | "points": [{"t" | "time": s,
  "q" | "angles" | "positions": [...] or {joint: angle}}, ...]}``.

Times are in seconds, angles in radians; times lie in [0, :data:`MAX_DURATION`]
and a file holds at most :data:`MAX_SAMPLES` time stamps, so the work of a
playback or a dry run is bounded. Between time stamps the goal is
interpolated linearly, sampled at the backend's stream rate; ``speed`` scales
time (2.0 plays twice as fast). The safety filter still clamps and rate-limits
every command, so a trajectory played too fast lags behind rather than
exceeding ``speed_fraction`` of any velocity limit.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robots.backends.exceptions import BackendError
from robots.backends.safety import DEFAULT_MAX_JUMP, DEFAULT_SPEED_FRACTION, JointLimits, SafetyFilter

_TIME_KEYS = ("t", "time")
_ANGLE_KEYS = ("q", "angles", "positions")
_SAMPLE_KEYS = ("samples", "frames", "points")
MAX_SAMPLES = 1_000_000  # time stamps in one trajectory
MAX_DURATION = 1800.0  # [s] latest time stamp accepted (a knot run lasts about a minute)
MIN_SPEED, MAX_SPEED = 0.1, 10.0  # time scale of a playback (2: twice as fast)
_SETTLE_ALLOWANCE = 600.0  # [s] a dry run gives up this long after the last time stamp


@dataclass(frozen=True)
class Trajectory:
    """Joint goals over time.

    Attributes:
        joint_names: The columns of ``positions``.
        times: (T,) non-decreasing time stamps [s].
        positions: (T, n) angles [rad].
    """

    joint_names: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=float)
        positions = np.asarray(self.positions, dtype=float)
        if times.ndim != 1 or len(times) == 0:
            raise ValueError("a trajectory needs at least one time stamp")
        if positions.shape != (len(times), len(self.joint_names)):
            raise ValueError(f"positions must have shape ({len(times)}, {len(self.joint_names)}), "
                             f"got {positions.shape}")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(positions))):
            raise ValueError("trajectory times and angles must be finite")
        if times[0] < 0 or times[-1] > MAX_DURATION:
            raise ValueError(f"trajectory times must lie in [0, {MAX_DURATION:g}] s, got {times[0]:g} .. {times[-1]:g}")
        if np.any(np.diff(times) < 0):
            raise ValueError("trajectory times must be non-decreasing")
        if len(set(self.joint_names)) != len(self.joint_names):
            raise ValueError(f"duplicate joint names {self.joint_names}")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)

    @property
    def duration(self) -> float:
        """Time of the last stamp [s]."""
        return float(self.times[-1])

    def at(self, t: float) -> dict[str, float]:
        """The goal at time ``t`` [s], interpolated linearly (held before the first and after the last stamp).

        O(log T): a binary search, then one blend of two rows.
        """
        times = self.times
        i = int(np.searchsorted(times, t, side="right"))
        if i == 0:
            row = self.positions[0]
        elif i == len(times):
            row = self.positions[-1]
        else:
            span = times[i] - times[i - 1]  # > 0: searchsorted(right) lands after any equal stamps
            row = self.positions[i - 1] + (t - times[i - 1]) / span * (self.positions[i] - self.positions[i - 1])
        return {name: float(v) for name, v in zip(self.joint_names, row)}

    def restricted(self, names) -> Trajectory:
        """Only the columns in ``names``."""
        keep = [j for j, name in enumerate(self.joint_names) if name in set(names)]
        return Trajectory(tuple(self.joint_names[j] for j in keep), self.times, self.positions[:, keep])

    def with_approach(self, start: Mapping[str, float], limits: JointLimits, speed_fraction: float) -> Trajectory:
        """This trajectory preceded by a straight move from ``start`` to its first point.

        The move lasts as long as the slowest joint needs at ``speed_fraction``
        of its velocity limit (times shifted accordingly).
        """
        first = self.positions[0]
        duration = 0.0
        for j, name in enumerate(self.joint_names):
            if name in start and name in limits.names:
                vmax = speed_fraction * limits.velocity[limits.names.index(name)]
                duration = max(duration, abs(first[j] - float(start[name])) / vmax)
        if duration == 0.0:
            return self
        begin = np.array([float(start.get(name, first[j])) for j, name in enumerate(self.joint_names)])
        times = np.concatenate([[0.0], self.times - self.times[0] + duration])
        return Trajectory(self.joint_names, times, np.vstack([begin, self.positions]))


@dataclass
class PlaybackReport:
    """What a playback sent (or, in a dry run, would send).

    Attributes:
        dry_run: Whether nothing was sent.
        speed: Time scale used.
        duration: Wall-clock (dry run: simulated) time from the first to the last command [s].
        commands: (time [s], {joint: angle [rad]}) of every command sent or that would be sent.
        clamped: Joints whose goals were clamped to their limits, with the worst excess [rad].
        max_lag: Largest distance between a commanded angle and the trajectory's goal at that time [rad]
            (the rate limit at work).
        completed: Whether the whole trajectory was played and its last point reached.
        stopped: Why it stopped early (refused jump, disarmed, lost connection, stop request), or None.
        ignored: Trajectory joints the backend does not control.
    """

    dry_run: bool
    speed: float
    duration: float = 0.0
    commands: list[tuple[float, dict[str, float]]] = field(default_factory=list)
    clamped: dict[str, float] = field(default_factory=dict)
    max_lag: float = 0.0
    completed: bool = False
    stopped: str | None = None
    ignored: tuple[str, ...] = ()

    def summary(self) -> str:
        """A few lines for people."""
        mode = "dry run: would send" if self.dry_run else "sent"
        lines = [f"{mode} {len(self.commands)} commands over {self.duration:.2f} s at speed x{self.speed:g}"]
        if self.commands:
            joints = sorted({name for _, c in self.commands for name in c})
            lines.append(f"joints: {', '.join(joints)}")
        if self.clamped:
            lines.append("clamped to limits: " + ", ".join(f"{k} (by up to {v:.3f} rad)"
                                                           for k, v in sorted(self.clamped.items())))
        lines.append(f"largest lag behind the trajectory (rate limit): {self.max_lag:.3f} rad")
        if self.ignored:
            lines.append(f"not controlled, ignored: {', '.join(self.ignored)}")
        lines.append("completed" if self.completed else f"stopped: {self.stopped}")
        return "\n".join(lines)


# Loading

def load_trajectory(source) -> Trajectory:
    """A :class:`Trajectory` from a dict, JSON text or a JSON file path (formats in the module docs).

    Raises:
        ValueError: Unreadable or of no known shape, saying why.
    """
    if isinstance(source, Path) or (isinstance(source, str) and not source.lstrip().startswith(("{", "["))):
        try:
            source = Path(source).read_text(encoding="utf-8")
        except OSError as error:
            raise ValueError(f"cannot read trajectory {source}: {error}") from error
    if isinstance(source, (str, bytes)):
        try:
            source = json.loads(source)
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise ValueError(f"trajectory is not JSON: {error}") from error
        except RecursionError:
            raise ValueError("trajectory JSON is nested too deeply to be a trajectory") from None
    if not isinstance(source, Mapping):
        raise ValueError(f"a trajectory must be a JSON object, got {type(source).__name__}")
    if "arms" in source:
        arms = source["arms"]
        if not isinstance(arms, list) or not arms:
            raise ValueError("'arms' must be a non-empty list")
        parts = []
        for arm in arms:
            part = _from_samples(arm)
            side = arm.get("side") if isinstance(arm, Mapping) else None
            if side in ("left", "right") and len(arms) > 1:
                part = part.restricted([n for n in part.joint_names if n.startswith(side[0].upper())])
            parts.append(part)
        return _merge(parts)
    if "joint_trajectory" in source:
        table = source["joint_trajectory"]
        if not isinstance(table, Mapping) or "time" not in table or "angles" not in table:
            raise ValueError("'joint_trajectory' must hold 'time', 'joint_names' and 'angles'")
        return Trajectory(_names(table), _array(table["time"], "time"), _array(table["angles"], "angles"))
    if "times" in source and "positions" in source:
        return Trajectory(_names(source), _array(source["times"], "times"), _array(source["positions"], "positions"))
    return _from_samples(source)


def _names(doc) -> tuple[str, ...]:
    names = doc.get("joint_names")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise ValueError("'joint_names' must be a non-empty list of strings")
    return tuple(names)


def _array(values, label: str) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"'{label}' must hold numbers: {error}") from error
    if array.size > MAX_SAMPLES * 64:
        raise ValueError(f"'{label}' is too large")
    return array


def _from_samples(doc) -> Trajectory:
    if not isinstance(doc, Mapping):
        raise ValueError("each arm or trajectory must be a JSON object")
    names = _names(doc)
    key = next((k for k in _SAMPLE_KEYS if k in doc), None)
    if key is None:
        raise ValueError("unknown trajectory: expected 'times' + 'positions', 'arms', or one of "
                         f"{list(_SAMPLE_KEYS)} with joint_names")
    samples = doc[key]
    if not isinstance(samples, list) or not samples or len(samples) > MAX_SAMPLES:
        raise ValueError(f"'{key}' must be a non-empty list (at most {MAX_SAMPLES})")
    times, rows = [], []
    for i, sample in enumerate(samples):
        if not isinstance(sample, Mapping):
            raise ValueError(f"{key}[{i}] must be an object")
        t = next((sample[k] for k in _TIME_KEYS if k in sample), None)
        q = next((sample[k] for k in _ANGLE_KEYS if k in sample), None)
        if t is None or q is None:
            raise ValueError(f"{key}[{i}] needs a time ({'/'.join(_TIME_KEYS)}) and angles ({'/'.join(_ANGLE_KEYS)})")
        if isinstance(q, Mapping):
            missing = [n for n in names if n not in q]
            if missing:
                raise ValueError(f"{key}[{i}] lacks angles for {missing}")
            q = [q[n] for n in names]
        times.append(t)
        rows.append(q)
    return Trajectory(names, _array(times, f"{key}[].t"), _array(rows, f"{key}[].q"))


def _merge(parts: list[Trajectory]) -> Trajectory:
    if len(parts) == 1:
        return parts[0]
    names: list[str] = []
    for part in parts:
        names += [n for n in part.joint_names if n not in names]
    times = np.unique(np.concatenate([p.times for p in parts]))
    columns = {}
    for part in parts:
        for j, name in enumerate(part.joint_names):
            columns.setdefault(name, np.interp(times, part.times, part.positions[:, j]))
    return Trajectory(tuple(names), times, np.column_stack([columns[n] for n in names]))


# Playing

def _goals(trajectory: Trajectory, limits: JointLimits) -> tuple[Trajectory, tuple[str, ...], dict[str, float]]:
    controlled = trajectory.restricted(limits.names)
    if not controlled.joint_names:
        raise BackendError(f"the trajectory drives none of the controlled joints {limits.names}")
    ignored = tuple(n for n in trajectory.joint_names if n not in limits.names)
    clamped: dict[str, float] = {}
    for j, name in enumerate(controlled.joint_names):
        i = limits.names.index(name)
        column = controlled.positions[:, j]
        excess = float(max(np.max(limits.lower[i] - column), np.max(column - limits.upper[i]), 0.0))
        if excess > 0:
            clamped[name] = excess
    return controlled, ignored, clamped


def _check_speed(speed: float) -> float:
    speed = float(speed)
    if not (math.isfinite(speed) and MIN_SPEED <= speed <= MAX_SPEED):
        raise ValueError(f"speed must be in [{MIN_SPEED:g}, {MAX_SPEED:g}], got {speed}")
    return speed


def dry_run(trajectory: Trajectory, speed: float = 1.0, limits: JointLimits | None = None,
            speed_fraction: float = DEFAULT_SPEED_FRACTION, max_jump: float = DEFAULT_MAX_JUMP,
            rate_hz: float = 50.0, start: Mapping[str, float] | None = None,
            approach: bool = False) -> PlaybackReport:
    """What :func:`play` would send, simulated with the same filter and stream rate; nothing is sent.

    ``start`` is the robot's pose (default: the trajectory's first point, the
    other controlled joints at 0 moved inside their limits).
    """
    speed = _check_speed(speed)
    limits = limits if limits is not None else JointLimits.nao()
    controlled, ignored, clamped = _goals(trajectory, limits)
    first = controlled.at(0.0)
    pose = {name: float(start[name]) if start and name in start else first.get(name, 0.0)
            for name in limits.names}
    if approach:
        controlled = controlled.with_approach(pose, limits, speed_fraction)
    safety = SafetyFilter(limits, speed_fraction, max_jump, max_dt=max(0.1, 2.0 / rate_hz))
    safety.reset(pose)
    report = PlaybackReport(True, speed, clamped=clamped, ignored=ignored)
    dt = 1.0 / rate_hz
    end = controlled.duration / speed
    t, last = 0.0, safety.position
    max_steps = int(math.ceil((end + _SETTLE_ALLOWANCE) * rate_hz))  # bounded: end <= MAX_DURATION / speed
    for _ in range(max_steps):
        goal = controlled.at(min(t, end) * speed)
        decision = safety.accept(goal)
        if not decision.accepted:
            report.stopped = decision.reason
            break
        t += dt
        command = safety.step(dt)
        report.max_lag = max(report.max_lag, _lag(command, controlled.at(min(t, end) * speed)))
        if any(last.get(k) != v for k, v in command.items()):
            report.commands.append((round(t, 9), command))
            last = dict(safety.position)
        if t >= end and safety.settled:
            report.completed = True
            break
    else:
        report.stopped = "did not settle"
    report.duration = report.commands[-1][0] - report.commands[0][0] if report.commands else 0.0
    return report


def play(backend, trajectory: Trajectory, speed: float = 1.0, stop: threading.Event | None = None,
         approach: bool = False, settle_timeout: float = 10.0, record: bool = True) -> PlaybackReport:
    """Play ``trajectory`` on an armed ``backend`` at ``speed``; blocks until done, refused or stopped.

    Goals are fed at the backend's stream rate; the backend's safety filter
    clamps and rate-limits them. It stops at the first refused goal (e.g. the
    robot is further than ``max_jump`` from the first point: use ``approach``
    to move there first at the rate limit), when the backend is disarmed or
    loses its connection, or when ``stop`` is set.

    Raises:
        BackendError: The backend is not armed.
    """
    speed = _check_speed(speed)
    if not backend.armed:
        raise BackendError("arm the backend before playing a trajectory")
    controlled, ignored, clamped = _goals(trajectory, backend.limits)
    if approach:
        controlled = controlled.with_approach(backend.commanded(), backend.limits, backend.speed_fraction)
    report = PlaybackReport(False, speed, clamped=clamped, ignored=ignored)
    period = 1.0 / backend.rate_hz
    end = controlled.duration / speed
    t0 = time.monotonic()
    last_command: dict[str, float] = {}
    while True:
        if stop is not None and stop.is_set():
            report.stopped = "stop requested"
            break
        t = time.monotonic() - t0
        goal = controlled.at(min(t, end) * speed)
        decision = backend.send(goal)
        if not decision.accepted:
            report.stopped = decision.reason
            break
        commanded = backend.commanded()
        command = {k: commanded[k] for k in controlled.joint_names if k in commanded}
        report.max_lag = max(report.max_lag, _lag(command, goal))
        if record and command != last_command:
            report.commands.append((t, command))
            last_command = command
        if t >= end and all(abs(command.get(k, math.inf) - v) < 1e-9 for k, v in goal.items()):
            report.completed = True
            break
        if t > end + settle_timeout:
            report.stopped = f"last point not reached within {settle_timeout} s"
            break
        time.sleep(period)
    report.duration = time.monotonic() - t0
    return report


def _lag(command: Mapping[str, float], goal: Mapping[str, float]) -> float:
    return max((abs(command[k] - goal[k]) for k in command if k in goal), default=0.0)
