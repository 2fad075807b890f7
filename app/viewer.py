"""The app: it holds the state and wires the scene, the panels, the recompute worker and the motion ticker.

Every user action changes the :class:`~app.state.AppState` (errors become a
notification for the user who caused them, :func:`app.guard.guarded`) and
ends in :meth:`App.changed`; only the worker recomputes and redraws
(:meth:`App.recompute`): the scene, then each panel from one
:class:`~app.panels.View`. Once edits pause, the :class:`~app.controls.Settler`
has every value sent to every client again, so all browsers show the server's state.
"""

from __future__ import annotations

import collections
import threading
import time

import numpy as np
import viser

import field

from .controls import Control, NumberBox, Settler
from .guard import guarded, notify
from .live import Motion, Timeline
from .panels import View, build_panels
from .scene import InsertionScene
from .solve import solve, start_pose
from .state import NUMBERS, AppState
from .worker import Worker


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
        self.state = AppState.for_robot(robot)
        self.last = None  # (Snapshot, Solution) of the latest recompute
        self.recomputes = 0  # recomputes run so far
        self._force = False
        self.scene = InsertionScene(server, robot, self.on_point_moved, self.on_start_moved, self.on_target_moved)
        self.worker = Worker(self.recompute, lambda error: self.notify(None, "Recompute failed", str(error), True))
        self.settler = Settler(self.resend)
        self.motion = Motion(robot, self.state, self.scene, self.changed)
        self.panels = build_panels(self)
        self.status = self.panels[0]
        q, _ = start_pose(self.state.snapshot(), robot)
        self.state.set_q(q)
        self.scene.set_robot(q)
        if not field.compiled_kernels_ready():  # say so at once, and redraw when they take over
            self.status.compiling()
            threading.Thread(target=lambda: field.wait_for_compiled_kernels() and self.changed(),
                             name="knotfield-kernels", daemon=True).start()
        self.changed()

    def close(self) -> None:
        self.motion.shutdown()
        self.settler.stop()
        self.worker.stop()

    # ------------------------------------------------------ plumbing
    def notify(self, client, title: str, body: str, error: bool = False) -> None:
        """A notification for ``client`` (None: nobody), kept in :attr:`messages` too."""
        notify(client, title, body, error=error, log=self.messages)

    def guarded(self, callback):
        """``callback(event)`` with any error reported to ``event.client`` as a notification."""
        return guarded(callback, self.notify)

    def number(self, gui, name: str, hint: str) -> NumberBox:
        """A text box for the numeric setting ``name`` (:data:`~app.state.NUMBERS`)."""
        return NumberBox(self.server, gui, NUMBERS[name], getattr(self.state, name),
                         lambda value: self.set(**{name: value}), self.settler, self.notify, self.changed, hint)

    def choice(self, handle, apply) -> Control:
        """A checkbox or dropdown whose edits go to ``apply(value)`` (ValueError refuses them)."""
        return Control(self.server, handle, apply, self.settler, self.notify, self.changed)

    def changed(self) -> int:
        """The state changed: redraw (latest only). Returns the worker generation that includes it."""
        return self.worker.signal()

    def resend(self) -> None:
        """Send every control's value and every handle's position to every client again (after edits pause)."""
        self._force = True
        self.changed()

    def recompute(self) -> None:
        """The worker's job: field lines, insertion and IK from the latest state; scene and panels drawn, flushed."""
        started = time.perf_counter()
        force, self._force = self._force, False
        compiling = not field.compiled_kernels_ready()
        snapshot = self.state.snapshot()
        solution = solve(snapshot, self.robot)
        legend = self.scene.show(snapshot, solution, force)
        view = View(snapshot, solution, legend, 1e3 * (time.perf_counter() - started), compiling=compiling,
                    motion=self.motion.status())
        for panel in self.panels:
            panel.show(view, force)
        self.last = (snapshot, solution)
        self.recomputes += 1
        self.server.flush()

    def latest(self):
        """(Snapshot, Solution) including every change made so far (numbers still being typed too)."""
        self.settler.commit_typed()
        self.worker.wait()
        return self.last

    def settled(self, timeout: float = 10.0) -> bool:
        """Block until typed values are committed, the state re-sent and redrawn; False on timeout."""
        return self.settler.wait_idle(timeout) and self.worker.wait(timeout=timeout)

    # ------------------------------------------------------ editing
    def set(self, **changes) -> None:
        self.state.update(**changes)
        self.changed()

    def apply_preset(self, name: str) -> None:
        self.state.apply_preset(name)
        self.changed()

    def on_point_moved(self, index: int, position: np.ndarray, client) -> None:
        self.settler.touched()
        try:
            self.state.move_point(index, position)
        except ValueError as error:
            self.notify(client, "Point not moved", str(error), error=True)
        self.changed()  # also puts a refused handle back where the point is

    def on_start_moved(self, side: str, position: np.ndarray, client) -> None:
        self.settler.touched()
        try:
            self.state.move_start(side, position)
        except ValueError as error:
            self.notify(client, "Start not moved", str(error), error=True)
        self.changed()

    def on_target_moved(self, side: str, position: np.ndarray) -> None:
        self.motion.set_target(side, position)

    # ------------------------------------------------------ motion
    def toggle_play(self) -> None:
        """Play the insertion from the start (moving there first), or stop a play that runs."""
        if self.motion.mode == "play":
            self.motion.stop("stopped by the user")
            return
        self._end_teleop()
        snapshot, solution = self.latest()
        timeline = Timeline.build(self.robot, snapshot.q, solution.start_q,
                                  [p.trajectory for p in solution.plans], snapshot.speed_fraction)
        parts = []
        for plan in solution.plans:
            missed = int(np.count_nonzero(~plan.reached))
            reach = ("all path points reached" if not missed else
                     f"{missed} path point(s) out of reach (red): the arm stops short there")
            parts.append(f"{plan.side}: {plan.insertion.steps} steps in {plan.trajectory.duration:.2f} s, {reach}")
        self.motion.play(timeline, "; ".join(parts) + f" (moving to the start took {timeline.approach:.2f} s)")

    def toggle_live(self) -> None:
        """Live mode from the insertion start (moving there first), or stop it."""
        if self.motion.mode == "live":
            self.motion.stop("stopped by the user")
            return
        self._end_teleop()
        snapshot, solution = self.latest()
        self.scene.set_trail(None)
        self.motion.live(Timeline.build(self.robot, snapshot.q, solution.start_q, (), snapshot.speed_fraction))

    def follow_field(self) -> None:
        """Hand the arm(s) from the teleoperation targets to the field controller (live mode, from here)."""
        if self.motion.mode != "live":
            self._end_teleop()
            self.scene.set_trail(None)
            self.motion.live(None)

    def set_teleop(self, enabled: bool) -> None:
        if enabled:
            q = self.state.snapshot().q
            self.motion.teleop()
            self.scene.show_targets({s: self.robot.hand_position(s, q) for s in ("left", "right")})
        else:
            self._end_teleop()

    def _end_teleop(self) -> None:
        if self.motion.mode == "teleop":
            self.motion.stop()
        self.scene.show_targets(None)

    def set_hand(self, side: str, open_: bool) -> None:
        q = self.state.set_joints([self.robot.joint_names.index("LHand" if side == "left" else "RHand")],
                                  [1.0 if open_ else 0.0])
        self.scene.set_robot(q)
        self.changed()

    def reset_pose(self) -> None:
        """Stop any motion and put the robot in the insertion start pose."""
        self.motion.stop()
        self._end_teleop()
        _, solution = self.latest()
        self.state.set_q(solution.start_q)
        self.state.set_live_loop(None)
        self.scene.place_robot()
        self.scene.set_robot(solution.start_q)
        self.scene.set_trail(None)
        self.changed()
