"""Robot motion at a fixed tick: playing an insertion, live mode and teleoperation.

One ticker thread runs at :data:`TICK_HZ` while something moves the robot:

- ``play``: the arm(s) first move from where they are to the insertion start,
  then follow the insertion's joint trajectory, interpolated in time (timed
  at the state's fraction of the velocity limits and hand-speed cap).
- ``live``: the paper's NAO experiment. Each tick the loop is disturbed
  (``field.deformations``: noise, cosine wave, rigid motion, as switched in
  the state), the next reference ``x + gamma B/|B|`` is computed from the
  hand's actual position and the loop as it is now, IK moves the arm there
  (each joint within its velocity limit), and ``field.InsertionController``'s
  robust switching rule (passed through, then |B| fell below its post-crossing
  peak) stops it. Started from the panel it first moves to the insertion
  start; "Follow field" takes over from wherever teleoperation left the hand.
- ``teleop``: each hand chases its draggable target through IK.

The ticker writes only the robot pose, the live loop and the trail, and keeps
a :class:`MotionStatus` (what runs, the latest report per mode) that the
panels show; ``changed()`` asks the recompute worker to redraw.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import field
from field import deformations
from robots.trajectory import velocity_limited_times

TICK_HZ = 40.0  # the paper's NAO loop needs >= 30


def disturbed(base: field.Loop, settings: dict, dt: float):
    """``step -> Loop``: ``base`` with the switched-on disturbances composed (amplitudes in ``settings``)."""
    provider = base
    if settings["noise"] > 0:
        provider = deformations.IsotropicNoise(provider, settings["noise"], dt=dt)
    if settings["cylindrical"] > 0:
        provider = deformations.CylindricalNoise(provider, settings["cylindrical"], stream=1, dt=dt)
    if settings["wave"] > 0:
        provider = deformations.CosineWave(provider, settings["wave"], dt=dt)
    if settings["translation"] > 0 or settings["rotation"] > 0:
        a = settings["translation"]
        provider = deformations.RigidMotion(provider, (0.3 * a, a, a), settings["rotation"], dt=dt)
    return provider if callable(provider) else (lambda step: base)


@dataclass(frozen=True)
class MotionStatus:
    """What moves the robot now, and the latest report of each mode (for the panel of that mode).

    Attributes:
        mode: None, "play", "live" or "teleop".
        reports: mode -> latest message, e.g. ``{"play": "played: 24 steps in 2.31 s ..."}``.
    """

    mode: str | None
    reports: dict


@dataclass(frozen=True)
class Timeline:
    """Where the robot is at time t of a play: from ``q_from`` to ``q_start``, then along the trajectories.

    Attributes:
        q_from: The pose when playing began [rad].
        q_start: The insertion start pose [rad].
        approach: Duration [s] of the move to ``q_start`` (velocity-limited).
        trajectories: ``robots`` JointTrajectory per hand, each timed from ``q_start`` at t = 0.
        columns: side -> indexes into q of that hand's arm joints.
    """

    q_from: np.ndarray
    q_start: np.ndarray
    approach: float
    trajectories: tuple
    columns: dict

    @classmethod
    def build(cls, robot, q_from, q_start, trajectories, speed_fraction: float) -> Timeline:
        q_from, q_start = np.asarray(q_from, float), np.asarray(q_start, float)
        approach = float(velocity_limited_times(q_from, q_start[None], robot.velocity_limits, speed_fraction)[-1])
        columns = {side: robot.arm_joint_indices(side).tolist() for side in ("left", "right")}
        return cls(q_from, q_start, approach, tuple(trajectories), columns)

    @property
    def moved(self) -> list[int]:
        """Indexes into q of the joints a play moves: both arms' (a hand opened or closed meanwhile stays so)."""
        return sorted(j for columns in self.columns.values() for j in columns)

    @property
    def duration(self) -> float:
        """Approach plus the longest trajectory [s]."""
        return self.approach + max((t.duration for t in self.trajectories), default=0.0)

    def at(self, t: float) -> np.ndarray:
        """The configuration at time ``t`` [s] (clamped to the ends)."""
        if t < self.approach:
            return self.q_from + (t / self.approach) * (self.q_start - self.q_from)
        q = self.q_start.copy()
        for trajectory in self.trajectories:
            times = np.concatenate([[0.0], trajectory.times])
            positions = np.vstack([self.q_start, trajectory.positions])
            for j in self.columns[trajectory.side]:
                q[j] = np.interp(t - self.approach, times, positions[:, j])
        return q


class Motion:
    """The ticker thread.

    Args:
        robot: The ``robots`` Robot.
        state: The :class:`~app.state.AppState` (pose, live loop and settings).
        scene: The :class:`~app.scene.InsertionScene` (robot pose and trail).
        changed: Asks for a redraw of the panels and scene.
    """

    def __init__(self, robot, state, scene, changed: Callable[[], object]) -> None:
        self.robot, self.state, self.scene, self._changed = robot, state, scene, changed
        self.mode: str | None = None  # None, "play", "live", "teleop"
        self.ticks = 0  # ticks run in the current mode
        self.tick_ms: list[float] = []  # compute time of the recent ticks [ms]
        self._reports: dict[str, str] = {}
        self._started = time.perf_counter()
        self._stopped: float | None = None
        self.targets: dict[str, np.ndarray] = {}
        self._data: dict = {}
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stopping = False
        self._thread = threading.Thread(target=self._run, name="knotfield-motion", daemon=True)
        self._thread.start()

    # ----------------------------------------------------------- control
    def status(self) -> MotionStatus:
        with self._lock:
            return MotionStatus(self.mode, dict(self._reports))

    def report(self, mode: str, message: str) -> None:
        with self._lock:
            self._reports[mode] = message
        self._changed()

    def play(self, timeline: Timeline, summary: str) -> None:
        """Play ``timeline``; ``summary`` (e.g. "24 steps, all reached") goes into the reports."""
        self._start("play", timeline=timeline, summary=summary,
                    report=f"playing: {timeline.duration:.2f} s (moving to the start: {timeline.approach:.2f} s)")

    def live(self, approach: Timeline | None) -> None:
        """Live mode; with ``approach``, first move along it (to the insertion start)."""
        self._start("live", approach=approach, done=set(), trail={}, controllers={}, steps=0,
                    report="live: following the field…")

    def teleop(self) -> None:
        self._start("teleop", report="teleoperation: drag a hand's target")

    def _start(self, mode: str, report: str, **data) -> None:
        previous = self.mode
        if previous is not None and previous != mode:
            self.stop(f"stopped: {mode} started")
        with self._lock:
            self.mode = mode
            self.ticks = 0
            self._data = data
            self._started = time.perf_counter()
            self._stopped = None
            self._reports[mode] = report
            if mode == "teleop":
                self.targets = {}
        self._wake.set()
        self._changed()

    def stop(self, reason: str | None = None) -> None:
        """Stop what runs; ``reason`` (e.g. "stopped by the user") goes into its report."""
        with self._lock:
            was, self.mode = self.mode, None
            if was is not None:
                self._stopped = time.perf_counter()
                elapsed = self._stopped - self._started
                if reason:
                    self._reports[was] = f"{was}: {reason} after {elapsed:.2f} s"
        if was == "live":
            self.state.set_live_loop(None)
        if was is not None:
            self._changed()

    def shutdown(self) -> None:
        self._stopping = True
        self.mode = None
        self._wake.set()
        self._thread.join(timeout=5.0)

    def ticks_per_second(self) -> float:
        """Ticks per second in the current (or the last) mode."""
        elapsed = (self._stopped or time.perf_counter()) - self._started
        return self.ticks / elapsed if elapsed > 0 else 0.0

    def set_target(self, side: str, position: np.ndarray, replace: bool = True) -> None:
        """Where ``side``'s hand should go [m]; ``replace=False`` keeps a newer target already set."""
        with self._lock:
            if replace or side not in self.targets:
                self.targets[side] = np.asarray(position, dtype=np.float64)

    # ------------------------------------------------------------- loop
    def _run(self) -> None:
        period = 1.0 / TICK_HZ
        due = time.perf_counter()
        while not self._stopping:
            if self.mode is None:
                self._wake.wait(0.5)
                self._wake.clear()
                due = time.perf_counter()
                continue
            started = time.perf_counter()
            mode = self.mode
            try:
                tick = {"play": self._play_tick, "live": self._live_tick, "teleop": self._teleop_tick}[mode]
                finished = tick()
                self.ticks += 1
                self.tick_ms = self.tick_ms[-299:] + [1e3 * (time.perf_counter() - started)]
                if finished:
                    with self._lock:
                        if self.mode == mode:
                            self.mode = None
                            self._stopped = time.perf_counter()
                            self._reports[mode] = finished
                    if mode == "live":
                        self.state.set_live_loop(None)
                    self._changed()
            except Exception as error:  # report, stop the motion, keep serving
                traceback.print_exc()
                self.stop(f"stopped by an error ({error})")
            due = max(due + period, time.perf_counter() - period)  # fixed rate; no catch-up burst
            time.sleep(max(0.0, due - time.perf_counter()))

    def _play_tick(self) -> str | None:
        timeline: Timeline = self._data["timeline"]
        t = self.ticks / TICK_HZ
        moved = timeline.moved
        # the pose is the app's state while it plays (a connected robot follows it)
        q = self.state.set_joints(moved, timeline.at(t)[moved])
        self.scene.set_robot(q)
        if t >= timeline.duration:
            return f"played: {self._data['summary']}; {timeline.duration:.2f} s in all"
        return None

    def _live_tick(self) -> str | None:
        data = self._data
        snapshot = self.state.snapshot()
        dt = 1.0 / TICK_HZ
        approach: Timeline | None = data["approach"]
        if approach is not None and self.ticks * dt < approach.approach:
            moved = approach.moved
            q = self.state.set_joints(moved, approach.at(self.ticks * dt)[moved])
            self.scene.set_robot(q)
            return None
        loop = disturbed(snapshot.base_loop(), snapshot.disturbances, dt)(data["steps"])
        data["steps"] += 1
        q = snapshot.q
        robot = self.robot
        for side in snapshot.sides():
            if side in data["done"]:
                continue
            controller = data["controllers"].get(side)
            if controller is None:
                controller = data["controllers"][side] = field.InsertionController(
                    snapshot.params(side), max_steps=snapshot.max_steps)
            x = robot.hand_position(side, q)
            reference = controller.step(x, loop)  # closed loop: judged from where the hand really is
            if reference is None:
                data["done"].add(side)
                continue
            q = robot.follow_ik(side, reference, q, dt).q  # one velocity-limited descent: the arm never jumps
            data["trail"].setdefault(side, [x]).append(robot.hand_position(side, q))
        moved = np.concatenate([robot.arm_joint_indices(side) for side in snapshot.sides()])
        q = self.state.set_joints(moved, q[moved])
        self.state.set_live_loop(loop)
        self.scene.set_robot(q)
        self.scene.set_trail([np.array(path) for path in data["trail"].values()])
        self._changed()
        if data["done"] >= set(snapshot.sides()):
            return f"live: passed through, |B| fell after the crossing ({data['steps']} steps)"
        if data["steps"] >= snapshot.max_steps:
            return f"live: step limit ({snapshot.max_steps}) reached"
        return None

    def _teleop_tick(self) -> str | None:
        with self._lock:
            targets, self.targets = self.targets, {}
        if not targets:
            return None
        q = self.state.snapshot().q
        step_limit = self.robot.velocity_limits / TICK_HZ
        misses, chasing = [], False
        for side, target in targets.items():
            result = self.robot.solve_ik(side, target, q0=q)
            q = q + np.clip(result.q - q, -step_limit, step_limit)
            if not result.reached:
                misses.append(f"{side} target out of reach ({1e3 * result.error:.0f} mm off)")
            if not np.allclose(result.q, q):  # not there yet (velocity limit): keep chasing next tick
                self.set_target(side, target, replace=False)
                chasing = True
        # only the arms moved here: a hand opened or closed meanwhile keeps its new value
        moved = np.concatenate([self.robot.arm_joint_indices(side) for side in targets])
        q = self.state.set_joints(moved, q[moved])
        self.scene.set_robot(q)
        report = "; ".join(misses) or ("moving to the target" if chasing else "targets reached")
        with self._lock:
            self._reports["teleop"] = f"teleoperation: {report}"
        self._changed()
        return None
