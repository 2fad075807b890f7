"""Robot motion at a fixed tick: playing an insertion, live mode and teleoperation.

One ticker thread runs at :data:`TICK_HZ` while something moves the robot:

- ``play``: the arm(s) follow the joint trajectory of the last insertion,
  interpolated in time (the trajectory's timing respects the velocity limits).
- ``live``: the paper's NAO experiment. Each tick the loop is disturbed
  (``field.deformations``: noise, cosine wave, rigid motion, as switched in
  the GUI), the next reference ``x + gamma B/|B|`` is computed from the hand's
  actual position and the loop as it is now, IK moves the arm there (each
  joint within its velocity limit), and ``field.InsertionController``'s robust
  switching rule (passed through, then |B| fell below its post-crossing peak)
  stops it.
- ``teleop``: each hand chases its draggable target through IK.

The ticker only writes the robot pose, the live loop and the trail; the
recompute worker redraws the rest from the state.
"""

from __future__ import annotations

import threading
import time
import traceback

import numpy as np

import field
from field import deformations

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


class Motion:
    """The ticker thread. ``app`` gives it the robot, state, scene, worker and panels."""

    def __init__(self, app) -> None:
        self.app = app
        self.mode: str | None = None  # None, "play", "live", "teleop"
        self.ticks = 0  # ticks run in the current mode
        self.tick_ms: list[float] = []  # compute time of the recent ticks [ms]
        self._started = time.perf_counter()
        self._stopped: float | None = None
        self.targets: dict[str, np.ndarray] = {}
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stopping = False
        self._thread = threading.Thread(target=self._run, name="knotfield-motion", daemon=True)
        self._thread.start()

    # ----------------------------------------------------------- control
    def start(self, mode: str, **data) -> None:
        with self._lock:
            self.mode = mode
            self.ticks = 0
            self._data = data
            self._started = time.perf_counter()
            self._stopped = None
        self._wake.set()

    def stop(self, reason: str | None = None) -> None:
        with self._lock:
            was, self.mode = self.mode, None
            if was is not None:
                self._stopped = time.perf_counter()
        if was == "live":
            self.app.state.set_live_loop(None)
            self.app.worker.signal()
        if was is not None:
            self.app.motion_stopped(was, reason)

    def shutdown(self) -> None:
        self._stopping = True
        self.mode = None
        self._wake.set()
        self._thread.join(timeout=5.0)

    def ticks_per_second(self) -> float:
        """Ticks per second in the current (or the last) mode."""
        elapsed = (self._stopped or time.perf_counter()) - self._started
        return self.ticks / elapsed if elapsed > 0 else 0.0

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
                done = {"play": self._play_tick, "live": self._live_tick, "teleop": self._teleop_tick}[mode]()
                self.ticks += 1
                self.tick_ms = self.tick_ms[-299:] + [1e3 * (time.perf_counter() - started)]
                if done:
                    self.stop(done)
            except Exception as error:  # report, stop the motion, keep serving
                traceback.print_exc()
                self.stop(f"stopped by an error: {error}")
            due = max(due + period, time.perf_counter() - period)  # fixed rate; no catch-up burst
            time.sleep(max(0.0, due - time.perf_counter()))

    def _play_tick(self) -> str | None:
        app, data = self.app, self._data
        t = self.ticks / TICK_HZ
        q = data["q0"].copy()
        finished = True
        for trajectory in data["trajectories"]:
            times = np.concatenate([[0.0], trajectory.times])
            positions = np.vstack([data["q0"], trajectory.positions])
            columns = data["columns"][trajectory.side]
            for j in columns:
                q[j] = np.interp(t, times, positions[:, j])
            finished &= t >= times[-1]
        app.state.set_q(q)  # the pose is the app's state while it plays (a connected robot follows it)
        app.scene.set_robot(q)
        if finished:
            app.worker.signal()
            return "finished"
        return None

    def _live_tick(self) -> str | None:
        app, data = self.app, self._data
        snapshot = app.state.snapshot()
        dt = 1.0 / TICK_HZ
        loop = disturbed(snapshot.base_loop(), app.panels.disturbances(), dt)(self.ticks)
        q = snapshot.q
        robot = app.robot
        step_limit = robot.velocity_limits * dt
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
            solution = robot.solve_ik(side, reference, q0=q).q
            q = q + np.clip(solution - q, -step_limit, step_limit)
            data["trail"].setdefault(side, [x]).append(robot.hand_position(side, q))
        app.state.set_q(q)
        app.state.set_live_loop(loop)
        app.scene.set_robot(q)
        app.scene.set_trail([np.array(path) for path in data["trail"].values()])
        app.worker.signal()
        if data["done"] >= set(snapshot.sides()):
            return "passed through: |B| fell after the crossing"
        if self.ticks + 1 >= snapshot.max_steps:
            return f"step limit ({snapshot.max_steps}) reached"
        return None

    def _teleop_tick(self) -> str | None:
        app = self.app
        with self._lock:
            targets, self.targets = self.targets, {}
        if not targets:
            return None
        q = app.state.snapshot().q
        step_limit = app.robot.velocity_limits / TICK_HZ
        misses = []
        for side, target in targets.items():
            result = app.robot.solve_ik(side, target, q0=q)
            q = q + np.clip(result.q - q, -step_limit, step_limit)
            if not result.reached:
                misses.append(f"{side} target out of reach ({1e3 * result.error:.0f} mm off)")
            if not np.allclose(result.q, q):  # not there yet (velocity limit): keep chasing next tick
                self.set_target(side, target, replace=False)
        app.state.set_q(q)
        app.scene.set_robot(q)
        app.panels.live_readout.content = "; ".join(misses) or "teleoperation: targets reached"
        app.worker.signal()
        return None

    def set_target(self, side: str, position: np.ndarray, replace: bool = True) -> None:
        """Where ``side``'s hand should go [m]; ``replace=False`` keeps a newer target already set."""
        with self._lock:
            if replace or side not in self.targets:
                self.targets[side] = np.asarray(position, dtype=np.float64)
