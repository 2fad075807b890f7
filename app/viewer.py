"""The app: state, scene, panels, the recompute worker and the motion ticker, wired together.

Every user action goes through :meth:`App.guarded` (errors become a
notification for the user who caused them) and ends in
:meth:`Worker.signal`; only the worker recomputes (:meth:`App.recompute`).
"""

from __future__ import annotations

import collections
import time

import numpy as np
import viser

from robots.reachability import FRONT_LOOP_CENTRE

from . import export
from .guard import guarded
from .gui import Panels
from .live import Motion
from .scene import Scene
from .solve import solve
from .state import AppState, preset_points
from .worker import Worker

# Where each hand waits before an insertion, torso frame [m], by the sign of the
# current it follows: on the side the field enters the default loop from (behind
# it for the forward current, in front of it for the reversed one), placed so the
# whole default insertion stays within reach.
READY_HANDS = {
    ("right", 1.0): (0.10, -0.06, -0.033), ("left", 1.0): (0.10, 0.06, -0.033),
    ("right", -1.0): (0.185, -0.05, 0.0), ("left", -1.0): (0.185, 0.05, 0.0),
}


def ready_signs(snapshot) -> dict[str, float]:
    """Current sign per hand: the chosen hands' own, and the idle hand on the far side, ready to receive."""
    signs = {side: snapshot.current_sign(side) for side in snapshot.sides()}
    first = next(iter(signs.values()))
    return {side: signs.get(side, -first) for side in ("right", "left")}


def ready_pose(robot, signs: dict[str, float]) -> np.ndarray:
    """Standing pose with each hand at its :data:`READY_HANDS` point."""
    q = robot.neutral()
    for side, sign in signs.items():
        q = robot.solve_ik(side, robot.to_world(np.array(READY_HANDS[side, sign])), q0=q).q
    return q


class App:
    """The whole browser app on one viser server (shared by every connected browser).

    Args:
        server: A running ``viser.ViserServer``.
        robot: A ``robots.Robot`` (see ``robots.load_nao``).
    """

    def __init__(self, server: viser.ViserServer, robot) -> None:
        self.server = server
        self.robot = robot
        self.messages: collections.deque[tuple[str, str]] = collections.deque(maxlen=100)
        centre = robot.to_world(np.array(FRONT_LOOP_CENTRE))
        self.state = AppState(control_points=preset_points("circle", centre), q=robot.neutral())
        self.state.set_q(ready_pose(robot, ready_signs(self.state.snapshot())))
        self.last = None  # (Snapshot, Solution) of the latest recompute
        self.scene = Scene(server, robot, self.on_point_moved, self.on_target_moved)
        self.panels = Panels(server, self)
        self.scene.set_robot(self.state.q)
        self.worker = Worker(self.recompute, lambda error: self.notify(None, "Recompute failed", str(error), True))
        self.motion = Motion(self)
        self.worker.signal()

    def close(self) -> None:
        self.motion.shutdown()
        self.worker.stop()

    # ------------------------------------------------------ plumbing
    def guarded(self, callback):
        """``callback(event)`` with any error reported to ``event.client`` as a notification."""

        return guarded(callback, self.notify)

    def notify(self, client, title: str, body: str, error: bool = False) -> None:
        """A notification for ``client`` (kept in :attr:`messages` too; None: log only)."""
        self.messages.append((title, body))
        if client is not None:
            client.add_notification(title, body, color="red" if error else "blue",
                                    auto_close_seconds=8.0 if error else 4.0)

    def recompute(self) -> None:
        """The worker's job: field lines, insertion and IK from the latest state, drawn, flushed."""
        started = time.perf_counter()
        snapshot = self.state.snapshot()
        solution = solve(snapshot, self.robot)
        legend = self.scene.show(snapshot, solution)
        self.panels.show(snapshot, solution, legend, 1e3 * (time.perf_counter() - started), self.robot)
        self.last = (snapshot, solution)
        self.server.flush()

    def latest(self):
        """(Snapshot, Solution) including every change made so far."""
        self.worker.wait()
        return self.last

    # ------------------------------------------------------ editing
    def set(self, **changes) -> None:
        self.state.update(**changes)
        self.worker.signal()

    def apply_preset(self, name: str) -> None:
        self.state.apply_preset(name)
        self.worker.signal()

    def add_point(self) -> None:
        self.state.add_point()
        self.worker.signal()

    def remove_point(self) -> None:
        self.state.remove_point()
        self.worker.signal()

    def on_point_moved(self, index: int, position: np.ndarray, client) -> None:
        try:
            self.state.move_point(index, position)
        except ValueError as error:
            self.notify(client, "Point not moved", str(error), error=True)
        self.worker.signal()  # also puts a rejected handle back where the point is

    def on_target_moved(self, side: str, position: np.ndarray) -> None:
        self.motion.set_target(side, position)

    # ------------------------------------------------------ files
    def download_loop(self, client) -> None:
        snapshot = self.state.snapshot()
        client.send_file_download("knotfield_loop.json", export.loop_json(snapshot.control_points, snapshot.n),
                                  save_immediately=True)

    def upload_loop(self, client, content: bytes) -> None:
        """Replace the loop by an uploaded one; a bad file leaves the loop as it is (ValueError)."""
        points, n = export.parse_loop(content)
        self.state.set_points(points)
        if n is not None:
            self.panels.n.value = n  # fires set(n=...)
        self.worker.signal()
        self.notify(client, "Loop imported", f"{len(points)} control points")

    def download_trajectory(self, client, kind: str) -> None:
        snapshot, solution = self.latest()
        if kind == "CSV":
            client.send_file_download("knotfield_insertion.csv", export.trajectory_csv(snapshot, solution),
                                      save_immediately=True)
        else:
            client.send_file_download("knotfield_insertion.json", export.trajectory_json(snapshot, solution),
                                      save_immediately=True)

    # ------------------------------------------------------ motion
    def play(self, client) -> None:
        self._end_teleop()
        snapshot, solution = self.latest()
        columns = {side: [self.robot.joint_names.index(n) for n in self.robot.arm_joint_names(side)]
                   for side in ("left", "right")}
        self.motion.start("play", q0=snapshot.q, trajectories=[p.trajectory for p in solution.plans],
                          columns=columns)
        missed = sum(int(np.count_nonzero(~p.reached)) for p in solution.plans)
        if missed:
            self.notify(client, "Partly out of reach",
                        f"{missed} path point(s) cannot be reached (drawn in red); the arm stops short there.")

    def toggle_live(self, client) -> None:
        if self.motion.mode == "live":
            self.motion.stop("stopped by the user")
            return
        self._start_live()

    def _start_live(self) -> None:
        self._end_teleop()
        self.scene.set_trail(None)
        self.motion.start("live", done=set(), trail={}, controllers={})
        self.panels.live.label = "Stop live mode"
        self.panels.live_readout.content = "live: following the field…"

    def motion_stopped(self, mode: str, reason: str | None) -> None:
        rate = self.motion.ticks_per_second()
        if mode == "live":
            self.panels.live.label = "Start live mode"
        if reason:
            self.panels.live_readout.content = f"{mode}: {reason} ({self.motion.ticks} ticks, {rate:.0f} ticks/s)"

    def set_teleop(self, enabled: bool) -> None:
        if enabled:
            q = self.state.snapshot().q
            self.motion.start("teleop")
            self.scene.show_targets({s: self.robot.hand_position(s, q) for s in ("left", "right")})
        else:
            if self.motion.mode == "teleop":
                self.motion.stop()
            self.scene.show_targets(None)

    def _end_teleop(self) -> None:
        if self.panels.teleop.value:
            self.panels.teleop.value = False  # fires set_teleop(False)

    def follow_field(self, client) -> None:
        """Hand the arm(s) from the teleoperation targets to the field controller (live mode)."""
        if self.motion.mode != "live":
            self._start_live()

    def set_hand(self, side: str, open_: bool) -> None:
        q = self.state.snapshot().q
        q[self.robot.joint_names.index("LHand" if side == "left" else "RHand")] = 1.0 if open_ else 0.0
        self.state.set_q(q)
        self.scene.set_robot(q)
        self.worker.signal()

    def reset_pose(self) -> None:
        self.motion.stop()
        self._end_teleop()
        q = ready_pose(self.robot, ready_signs(self.state.snapshot()))
        self.state.set_q(q)
        self.state.set_live_loop(None)
        self.scene.place_robot()
        self.scene.set_robot(q)
        self.scene.set_trail(None)
        self.worker.signal()
