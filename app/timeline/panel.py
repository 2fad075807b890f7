"""The knot-sequence timeline panel: a separate dockable viser panel to pick a knot, tie it in
the background, and replay, scrub, step through and export the run.

Callbacks only change state and hand work on: a Run goes to the :class:`~.runner.Runner`
thread, every time change to the :class:`~.player.Player` thread, which alone
draws (scene nodes, robot, the step table and the behaviour tree). Scrubbing
never reruns the physics. Errors become a notification for the user who
caused them.

While a run (or a batch of trials) goes on, the knot scene shows it live (rope, ring,
robot as they are now). While the knot scene is shown, the app's interactive target
loop, its gizmos and field lines are hidden (``show_interactive(False)``) and come back
when it is hidden; leaving the knot scene (unticking it, Cancel, a new run) puts the
interactive robot back (``interactive_q()`` and the robot's own base pose).

Wiring (the app calls this once at startup)::

    from app.timeline import add_timeline_panel
    timeline = add_timeline_panel(server, robot, set_robot_q=app.scene.set_robot,
                                  show_interactive=..., interactive_q=lambda: app.state.snapshot().q)
    ...
    timeline.close()
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

import numpy as np
import viser

from ..guard import guarded
from ..guard import notify as notify_client
from ..share.gui import add_timeline_share
from ..uploads import add_limited_upload
from .player import Player
from .recording import Recording, knot_label, step_title
from .runner import DISTURBANCES, MAX_PANEL_TRIALS, Runner, RunSettings
from .scene import TimelineScene

SPEEDS = {"0.25×": 0.25, "0.5×": 0.5, "1×": 1.0, "2×": 2.0, "4×": 4.0}
NO_STEP = "(jump to a step)"
MAX_UPLOAD_BYTES = 64_000_000  # a knotting run export [bytes]
_WORDS = {"RUNNING": "running", "SUCCESS": "success", "FAILURE": "failure", "INVALID": "idle"}
_MARKS = {"RUNNING": "▶", "SUCCESS": "+", "FAILURE": "x", "INVALID": "·"}  # plain glyphs: no emoji font needed
FOLLOW_YAW = 0.05  # [rad] the view turns with the base in steps this small (smoothly, only while it turns)


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _yaw_matrix(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = (x, y, z)
    return m


def _quat_matrix(wxyz) -> np.ndarray:
    w, x, y, z = np.asarray(wxyz, float) / np.linalg.norm(wxyz)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _default_turn_base() -> bool:
    """The knotting package's own default for building the rope loop (6.1 turn base or 6.2 twist)."""
    import inspect

    from robots.knotting import tie

    default = inspect.signature(tie).parameters.get("turn_base")
    return bool(default.default) if default is not None and default.default is not inspect.Parameter.empty else False


class RootPlacer:
    """Where the robot's URDF root goes for a base pose (x, y, yaw), from the robot's public API.

    The root's pose relative to the torso is fixed, so it is read once from
    ``robot.torso_pose()`` and ``robot.root_placement()`` (the robot is never moved).
    """

    def __init__(self, robot) -> None:
        torso = robot.torso_pose()
        position, wxyz = robot.root_placement()
        root = np.eye(4)
        root[:3, :3], root[:3, 3] = _quat_matrix(wxyz), position
        self._offset = np.linalg.inv(torso) @ root
        self._height = float(torso[2, 3])

    def __call__(self, base: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
        pose = _yaw_matrix(base[0], base[1], self._height, base[2]) @ self._offset
        yaw = math.atan2(pose[1, 0], pose[0, 0])
        return pose[:3, 3].copy(), np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


class TimelinePanel:
    """The panel, its runner, player and scene. Build with :func:`add_timeline_panel`."""

    def __init__(self, server: viser.ViserServer, robot, set_robot_q: Callable[[np.ndarray], None] | None = None,
                 robot_root: str | None = "/robot", tie: Callable | None = None, fps: float = 30.0,
                 show_interactive: Callable[[bool], None] | None = None,
                 interactive_q: Callable[[], np.ndarray] | None = None) -> None:
        self.server, self.robot, self._set_q = server, robot, set_robot_q
        self._show_interactive, self._interactive_q = show_interactive, interactive_q
        self._draw_lock = threading.Lock()  # the player's frames and the live frames of a run never interleave
        self._camera_yaw: float | None = None
        self._robot_moved = False
        self._root_name = robot_root
        self._place = RootPlacer(robot) if robot is not None else None
        self.recording: Recording | None = None
        self.settings_of_recording: RunSettings | None = None
        self.messages: list[tuple[str, str]] = []
        self._quiet = threading.local()
        self._run_client = None
        self._shown_step: object = ()
        self._shown_codes: object = ()
        self._current: tuple[Recording | None, np.ndarray | None] = (None, None)
        self._neutral = robot.neutral() if robot is not None else None
        self.scene = TimelineScene(server)
        self.runner = Runner(self._on_progress, self._on_done, tie=tie)
        self.player = Player(self._render, fps=fps, on_playing=self._on_playing)
        self._build_gui()

    # ------------------------------------------------------------------ GUI
    def _build_gui(self) -> None:
        gui = self.server.gui
        self.panel = gui.add_panel()
        from robots.knotting import RECIPES

        self._knots = {knot_label(k): k for k in RECIPES}
        with self.panel.add_tab("Knot timeline", viser.Icon.TIMELINE):
            with gui.add_folder("Run"):
                self.knot = gui.add_dropdown("Knot", tuple(self._knots), initial_value=knot_label("3_1"),
                                             hint="Every recipe of the knotting package")
                self.disturbance = gui.add_dropdown("Ring disturbance", DISTURBANCES, initial_value="none")
                self.amount = gui.add_number("Disturbance amount", 0.0, min=0.0, max=0.5, step=0.01,
                                             hint="Amplitude/radius (waves, 0..0.5) or translation [m] "
                                                  "(motion, 0..0.05)")
                self.turn_base = gui.add_checkbox("Turn base (6.1)", _default_turn_base(),
                                                  hint="Build the rope loop by turning the base (6.1) "
                                                       "instead of twisting the rope (6.2)")
                self.seed = gui.add_number("Seed", 0, min=0, max=10_000, step=1)
                self.trials = gui.add_number("Trials", 1, min=1, max=MAX_PANEL_TRIALS, step=1,
                                             hint="1: one run; more: that many randomised layouts, one after "
                                                  "another, with the success rate at the end")
                self.run = gui.add_button("Run", icon=viser.Icon.PLAYER_PLAY, hint="Tie the knot in simulation")
                self.cancel = gui.add_button("Cancel run", icon=viser.Icon.PLAYER_STOP, visible=False)
                self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
                self.run_status = gui.add_markdown("Pick a knot and press **Run**.")
                self.badge = gui.add_markdown("")
            with gui.add_folder("Playback"):
                self.play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY, disabled=True)
                self.stepper = gui.add_button_group("Step", ("« Step", "◀ Tick", "Tick ▶", "Step »"))
                self.time = gui.add_slider("Time [s]", 0.0, 1.0, 0.01, 0.0, disabled=True)
                self.goto = gui.add_dropdown("Go to step", (NO_STEP,), initial_value=NO_STEP)
                self.speed = gui.add_dropdown("Speed", tuple(SPEEDS), initial_value="1×")
                self.loop = gui.add_checkbox("Loop", False)
                self.autoplay = gui.add_checkbox("Play when a run finishes", True)
                self.show_scene = gui.add_checkbox("Show knot scene", True,
                                                   hint="While shown, the interactive loop and its field lines "
                                                        "are hidden")
                self.follow = gui.add_checkbox("Turn the view with the robot", True,
                                               hint="When the base turns (step 6.1), the view turns with it and "
                                                    "keeps facing the hands")
                self.frame = gui.add_button("Frame the knot", icon=viser.Icon.FOCUS_CENTERED,
                                            hint="Point your camera at the rope")
                self.now = gui.add_markdown("")
            with gui.add_folder("Steps"):
                self.steps = gui.add_markdown(self._recipe_table("3_1"))
            with gui.add_folder("Behaviour tree"):
                self.tree = gui.add_markdown("")
            with gui.add_folder("Files"):
                self.export_json = gui.add_button("Export run (JSON)", icon=viser.Icon.DOWNLOAD)
                self.export_csv = gui.add_button("Export steps (CSV)", icon=viser.Icon.DOWNLOAD)
                self.upload = add_limited_upload(
                    self.server, gui, "Load run (JSON)", MAX_UPLOAD_BYTES, self.load_upload,
                    lambda client, message: self.notify(client, "Not loaded", message, error=True),
                    icon=viser.Icon.UPLOAD, mime_type="application/json",
                    hint=f"A knotting run exported as JSON, at most {MAX_UPLOAD_BYTES // 1_000_000} MB")
                self.share = add_timeline_share(self)  # Export replay (.zip), Export video (MP4)
        self.panel.dock_left()
        self.panel.set_width(430)

        g = self._guarded
        self.run.on_click(g(lambda e: self.request_run(e.client)))
        self.cancel.on_click(g(lambda e: self.runner.cancel()))
        self.knot.on_update(g(lambda e: None if self._is_quiet() else self._settings_changed()))  # upload: keep it
        for handle in (self.disturbance, self.amount, self.turn_base, self.seed, self.trials):
            handle.on_update(g(lambda e: self._settings_changed()))
        self.frame.on_click(g(lambda e: self.frame_knot(e.client)))
        self.play.on_click(g(lambda e: self.toggle_play()))
        self.stepper.on_click(g(lambda e: self.step(e.target.value)))
        self.time.on_update(g(lambda e: None if self._is_quiet() else self.seek(e.target.value, pause=False)))
        self.goto.on_update(g(lambda e: None if self._is_quiet() else self._goto(e.target.value)))
        self.speed.on_update(g(lambda e: setattr(self.player, "speed", SPEEDS[e.target.value])))
        self.loop.on_update(g(lambda e: setattr(self.player, "loop", bool(e.target.value))))
        self.show_scene.on_update(g(lambda e: self._show_scene(bool(e.target.value))))
        self.export_json.on_click(g(lambda e: self.download(e.client, "json")))
        self.export_csv.on_click(g(lambda e: self.download(e.client, "csv")))

    def _guarded(self, callback):
        return guarded(callback, self.notify)

    def notify(self, client, title: str, body: str, error: bool = False) -> None:
        """A notification for ``client`` (kept in :attr:`messages`; None: log only): :func:`app.guard.notify`."""
        notify_client(client, title, body, error=error, log=self.messages)

    def _is_quiet(self) -> bool:
        return bool(getattr(self._quiet, "on", False))

    def _set_quietly(self, handle, value) -> None:
        """Assign a GUI value without running our own callbacks for it (this thread only)."""
        self._quiet.on = True
        try:
            handle.value = value
        finally:
            self._quiet.on = False

    # ------------------------------------------------------------------ settings and runs
    def settings(self) -> RunSettings:
        """The run settings the GUI shows (clamped)."""
        kind = self.disturbance.value
        limit = 0.05 if kind == "motion" else 0.5
        value = min(max(float(self.amount.value or 0.0), 0.0), limit)
        trials = int(min(max(int(self.trials.value or 1), 1), MAX_PANEL_TRIALS))
        return RunSettings(self._knots[self.knot.value], kind, value if kind != "none" else 0.0,
                           bool(self.turn_base.value), int(max(0, self.seed.value or 0)), trials)

    def _settings_changed(self) -> None:
        settings = self.settings()
        if settings == self.settings_of_recording:
            return
        kept = self.runner.cached(settings)
        if kept is not None:
            self.load(kept, settings, autoplay=False)
            self.run_status.content = f"Replaying the kept run ({settings.text()}); **Run** is not needed."
            return
        self.unload()
        self.steps.content = self._recipe_table(settings.knot)
        self.run_status.content = f"**{knot_label(settings.knot)}**: not run with these settings yet; press **Run**."

    def request_run(self, client=None) -> bool:
        """Run the GUI's settings in the background; refuse politely while a run is going."""
        settings = self.settings()
        if self.runner.busy:
            current = self.runner.current
            self.notify(client, "Run refused",
                        f"A run ({current.text() if current else '?'}) is already going "
                        f"({100 * self.runner.progress:.0f} % done): wait for it or cancel it.")
            return False
        if settings == self.settings_of_recording and self.recording is not None:
            self.notify(client, "Already computed", f"{settings.text()}: replaying the kept run from memory.")
            self.player.seek(0.0)
            if self.autoplay.value:
                self.player.play()
            return True
        kept = self.runner.cached(settings)
        if kept is not None:
            self.load(kept, settings)
            self.notify(client, "Already computed", f"{settings.text()}: replaying the kept run from memory.")
            return True
        self.player.pause()
        self._leave_knot_scene()  # the previous run's pose goes; the live view shows the new run
        if not self.runner.start(settings):
            self.notify(client, "Run refused", "A run is already going.")
            return False
        self._run_client = client
        self.progress.value = 0.0
        self.progress.visible = True
        self.cancel.visible = True
        self.run_status.content = f"Running **{settings.text()}**… (the app keeps working meanwhile)"
        return True

    def _on_progress(self, fraction: float, text: str) -> None:
        self.progress.value = float(min(max(100.0 * fraction, 0.0), 100.0))
        current = self.runner.current
        self.run_status.content = f"Running **{current.text() if current else ''}**: {100 * fraction:.0f} % · {text}"
        self.draw_live()

    def draw_live(self) -> bool:
        """Draw the running run as it is now (rope, ring, robot); False when no run goes on or the scene is off."""
        state = self.runner.live()
        if state is None or not self.show_scene.value:
            return False
        with self._draw_lock:
            self.scene.visible = True
            self._hide_interactive(True)
            self.scene.show(None, state, self.runner.live_physics())
            self._pose_robot(state.q if len(state.q) == len(self.robot.joint_names) else None, state.base)
            self._follow_camera(state)
            self.now.content = f"live: t = **{state.time:.2f} s** (simulating)"
        self.server.flush()
        return True

    def _on_done(self, settings: RunSettings, recording: Recording | None, error: str | None) -> None:
        client, self._run_client = self._run_client, None
        self.progress.visible = False
        self.cancel.visible = False
        if recording is None:
            self.run_status.content = f"Run **{settings.text()}** stopped: {error}"
            self.notify(client, "Run stopped" if error == "cancelled" else "Run failed", str(error),
                        error=error != "cancelled")
            if self.recording is None or not self.show_scene.value:
                self._leave_knot_scene()  # the cancelled run's pose does not stay in the interactive scene
            else:
                self.player.seek(self.player.time)  # the kept run again, where it was
            return
        batch = self._batch_text(settings) if settings.trials > 1 else ""
        if self.settings() != settings:  # the user changed the settings meanwhile: keep it, do not show it
            self.run_status.content = f"Finished {settings.text()} (kept; select those settings to replay it)."
            self.notify(client, "Run finished", f"{settings.text()}: {recording.identity_text}")
            return
        self.load(recording, settings, autoplay=bool(self.autoplay.value))
        self.run_status.content = f"Finished **{settings.text()}**: {len(recording)} ticks recorded." + batch
        self.notify(client, "Run finished", recording.identity_text, error=not recording.success)

    def _batch_text(self, settings: RunSettings) -> str:
        """The batch's success rate with its Wilson 95 % interval, and each trial (the last one is replayed)."""
        from robots.knotting.trials import wilson

        rows = self.runner.batch_rows
        k, n = sum(r["success"] for r in rows), len(rows)
        lo, hi = wilson(k, n)
        lines = ["| trial | result | certainty | failed step |", "|---|---|---|---|"]
        for r in rows:
            lines.append(f"| {r['trial']} | {'tied' if r['success'] else 'not tied: ' + r['identified']} | "
                         f"{r['certainty']:.2f} | {r['failed_step'] or ''} |")
        return (f"\n\n**{k}/{n} tied** ({100 * k / max(n, 1):.0f} %, Wilson 95 % {100 * lo:.0f}-{100 * hi:.0f} %); "
                f"replaying the last trial.\n\n" + "\n".join(lines))

    # ------------------------------------------------------------------ loading
    def load(self, recording: Recording, settings: RunSettings | None = None, autoplay: bool = False) -> None:
        """Show ``recording`` (paused at 0 unless ``autoplay``); replays need no physics."""
        if self.robot is not None:
            unknown = [n for n in recording.joint_names if n not in self.robot.joint_names]
            if unknown:
                raise ValueError(f"joint names unknown to this robot: {', '.join(unknown[:5])}")
        self.player.pause()
        self._set_recording(recording)
        self._shown_step, self._shown_codes = (), ()  # redraw the step table and the tree for it
        self.settings_of_recording = settings
        self.player.duration = recording.duration
        self.time.max = max(recording.duration, 0.01)
        self.time.step = recording.control_dt
        self._set_quietly(self.time, 0.0)
        self.time.disabled = False
        self.play.disabled = False
        options = [NO_STEP] + [self._goto_label(r) for r in recording.rows]
        self._set_quietly(self.goto, NO_STEP)
        self.goto.options = options
        badge = ("**VERIFIED** · " if recording.success else "**NOT TIED** · ") + recording.identity_text
        if recording.derived:
            badge += "\n\n_Replay derived from a plain export: " + "; ".join(recording.derived) + "._"
        self.badge.content = badge
        self.scene.visible = bool(self.show_scene.value)
        self._hide_interactive(bool(self.show_scene.value))
        self._camera_yaw = None
        self.player.seek(0.0)
        if autoplay:
            self.player.play()

    def unload(self) -> None:
        self.player.pause()
        self._set_recording(None)
        self.settings_of_recording = None
        self._leave_knot_scene()
        self.time.disabled = True
        self.play.disabled = True
        self.badge.content = ""
        self.tree.content = ""
        self.now.content = ""
        self._set_quietly(self.goto, NO_STEP)
        self.goto.options = (NO_STEP,)

    def load_upload(self, client, content: bytes) -> Recording:
        """Replay an uploaded export; a wrong or corrupt file is rejected (ValueError) and changes nothing."""
        if len(content) > MAX_UPLOAD_BYTES:
            raise ValueError(f"file too large ({len(content) / 1e6:.0f} MB; "
                             f"at most {MAX_UPLOAD_BYTES // 1_000_000} MB)")
        try:
            recording = Recording.from_json(content)
            self.load(recording, None)
        except ValueError as error:
            raise ValueError(f"Upload rejected: {error}") from None
        # the controls show the run that is loaded (a Run with them would tie that run again)
        self._set_quietly(self.knot, knot_label(recording.knot))
        kind, value = recording.disturbance
        self._set_quietly(self.disturbance, kind)
        self._set_quietly(self.amount, value)
        self.run_status.content = f"Replaying an uploaded run of **{knot_label(recording.knot)}**."
        self.notify(client, "Run loaded", f"{knot_label(recording.knot)}: {len(recording)} samples, "
                                          f"{recording.duration:.2f} s")
        return recording

    def download(self, client, kind: str) -> None:
        if self.recording is None:
            raise ValueError("no run to export yet: press Run first")
        knot = self.recording.knot
        if kind == "json":
            client.send_file_download(f"knotfield_run_{knot}.json", self.recording.to_json(), save_immediately=True)
        else:
            client.send_file_download(f"knotfield_steps_{knot}.csv", self.recording.steps_csv().encode(),
                                      save_immediately=True)

    # ------------------------------------------------------------------ transport
    def toggle_play(self) -> None:
        if self.recording is None:
            raise ValueError("no run loaded: press Run first")
        self.player.pause() if self.player.playing else self.player.play()

    def _on_playing(self, playing: bool) -> None:
        self.play.label = "Pause" if playing else "Play"
        self.play.icon = viser.Icon.PLAYER_PAUSE if playing else viser.Icon.PLAYER_PLAY

    def seek(self, t: float, pause: bool = True) -> int:
        """Show time ``t`` [s] (pausing playback unless ``pause`` is False); returns the draw generation."""
        if self.recording is None:
            raise ValueError("no run loaded: press Run first")
        if pause:
            self.player.pause()
        t = self.recording.clamp(t)
        if pause or not self.player.playing:
            self._set_quietly(self.time, round(t, 6))
        return self.player.seek(t)

    def step(self, which: str) -> int:
        """One of the step buttons: by control tick or by knot step (pauses playback)."""
        rec = self.recording
        if rec is None:
            raise ValueError("no run loaded: press Run first")
        self.player.pause()
        t = self.player.time
        if which in ("◀ Tick", "Tick ▶"):
            ticks = round(t / rec.control_dt) + (1 if which == "Tick ▶" else -1)
            return self.seek(ticks * rec.control_dt)
        starts = rec.step_times()
        if which == "Step »":
            later = starts[starts > t + 1e-6]
            return self.seek(later[0] if len(later) else rec.duration)
        earlier = starts[starts < t - 1e-6]
        return self.seek(earlier[-1] if len(earlier) else 0.0)

    def goto_step(self, index: int) -> int:
        """Jump to the start of step row ``index`` (pauses playback)."""
        rec = self.recording
        if rec is None:
            raise ValueError("no run loaded: press Run first")
        return self.seek(rec.rows[index].start)

    def _goto(self, label: str) -> None:
        if label == NO_STEP or self.recording is None:
            return
        labels = [self._goto_label(r) for r in self.recording.rows]
        if label in labels:
            self.goto_step(labels.index(label))

    @staticmethod
    def _goto_label(row) -> str:
        return f"{row.label} · {row.action} ({row.arm}) @ {row.start:.2f} s"

    def _show_scene(self, on: bool) -> None:
        if on and self.recording is not None:
            self.scene.visible = True
            self._hide_interactive(True)
            self.player.seek(self.player.time)  # draw the knot scene's robot again
        elif not on:
            self._leave_knot_scene()

    # ------------------------------------------------------------------ the interactive scene
    def _hide_interactive(self, hidden: bool) -> None:
        if self._show_interactive is not None:
            self._show_interactive(not hidden)

    def _leave_knot_scene(self) -> None:
        """Hide the knot scene, bring back the interactive loop and put the interactive robot back."""
        with self._draw_lock:
            self.scene.visible = False
            self._hide_interactive(False)
            if self._robot_moved and self.robot is not None:
                q = self._interactive_q() if self._interactive_q is not None else self._neutral
                if self._set_q is not None:
                    self._set_q(np.asarray(q, float))
                root = self.server.scene.get_handle_by_name(self._root_name) if self._root_name else None
                if root is not None:
                    position, wxyz = self.robot.root_placement()
                    with self.server.atomic():
                        root.position, root.wxyz = position, wxyz
                self._robot_moved = False
            self._camera_yaw = None

    def _pose_robot(self, q: np.ndarray | None, base) -> None:
        """Pose the drawn robot at ``q`` (the robot's joint order) and put its root at ``base`` (x, y, yaw)."""
        if self.robot is None:
            return
        if q is not None and self._set_q is not None:
            self._set_q(q)
        root = self.server.scene.get_handle_by_name(self._root_name) if self._root_name else None
        if root is not None:
            position, wxyz = self._place(base)
            with self.server.atomic():
                root.position, root.wxyz = position, wxyz
        self._robot_moved = True

    def _follow_camera(self, state) -> None:
        """When the base has turned by more than FOLLOW_YAW since the view was last turned, turn every
        client's camera about the hands' midpoint by as much (it keeps facing the hands after step 6.1)."""
        if not self.follow.value:
            return
        yaw = float(state.base[2])
        if self._camera_yaw is None:
            self._camera_yaw = yaw
            return
        turn = math.remainder(yaw - self._camera_yaw, math.tau)
        if abs(turn) < FOLLOW_YAW:
            return
        self._camera_yaw = yaw
        centre = 0.5 * (np.asarray(state.hands["left"]) + np.asarray(state.hands["right"]))
        c, s = math.cos(turn), math.sin(turn)
        for client in self.server.get_clients().values():
            camera = client.camera
            offset = np.asarray(camera.position, float) - centre
            camera.position = centre + np.array([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1],
                                                 offset[2]])
            camera.look_at = centre

    def frame_knot(self, client) -> None:
        """Point ``client``'s camera at the rope as shown now (from behind the robot's shoulder)."""
        if client is None:
            return
        rec = self.recording
        state = self.runner.live() if self.runner.busy else (rec.state_at(self.player.time) if rec else None)
        if state is None:
            raise ValueError("no knot scene to frame: press Run first")
        rope = np.asarray(state.rope, float)
        centre = 0.5 * (rope.min(axis=0) + rope.max(axis=0))
        size = float(np.max(rope.max(axis=0) - rope.min(axis=0)))
        yaw = float(state.base[2])
        back = np.array([-math.cos(yaw), -math.sin(yaw), 0.0])
        side = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
        distance = max(2.2 * size, 0.25)
        client.camera.position = centre + distance * (0.75 * back + 0.35 * side + np.array([0.0, 0.0, 0.55]))
        client.camera.look_at = centre

    # ------------------------------------------------------------------ drawing (player thread)
    def _set_recording(self, recording: Recording | None) -> None:
        """Swap the shown recording and its joint map together (the player reads both at once)."""
        joint_map = None
        if recording is not None and self.robot is not None:
            index = {n: i for i, n in enumerate(recording.joint_names)}
            joint_map = np.array([index.get(n, -1) for n in self.robot.joint_names])
        self._current = (recording, joint_map)
        self.recording = recording

    @property
    def _joint_map(self) -> np.ndarray | None:
        return self._current[1]

    def robot_q(self, q: np.ndarray, joint_map: np.ndarray | None = None) -> np.ndarray:
        """Recording joint angles in the robot's joint order (unrecorded joints at neutral)."""
        joint_map = self._joint_map if joint_map is None else joint_map
        out = self._neutral.copy()
        ok = joint_map >= 0
        out[ok] = q[joint_map[ok]]
        return out

    def _render(self, t: float, playing: bool) -> None:
        rec, joint_map = self._current
        if rec is None or self.runner.busy:  # while a run goes on, the scene shows it live
            return
        state = rec.state_at(t)
        with self._draw_lock:
            if self.show_scene.value:
                self.scene.show(rec, state)
                if self.robot is not None:
                    self._pose_robot(self.robot_q(state.q, joint_map), state.base)
                self._follow_camera(state)
        self._texts(rec, state)
        if playing:
            self._set_quietly(self.time, round(state.time, 3))
        self.server.flush()

    def _texts(self, rec: Recording, state) -> None:
        row = rec.rows[state.step] if state.step is not None else None
        def grip(v: int | None) -> str:
            if v is None:
                return "open"
            return "holds " + ("R0" if v == 0 else "Rf" if v == len(state.rope) - 1 else f"vertex {v}")

        holds = ", ".join(f"{s} {grip(v)}" for s, v in state.held.items())
        current = f"**▶ {row.label}** — {row.action} ({row.arm})" if row else "before the first step"
        target = {"ring": "anchoring ring", "rope": "the rope's own loop", None: "none"}[state.target_kind]
        self.now.content = (f"t = **{state.time:.2f} s** of {rec.duration:.2f} s · tick "
                            f"{int(round(state.time / rec.control_dt))}\n\n{current}\n\n"
                            f"hands: {holds}; insertion target: {target}")
        key = (id(rec), state.step)  # the recording too: a new run may have equal step indices
        if key != self._shown_step:
            self._shown_step = key
            self.steps.content = self.steps_table(rec, state.step)
        codes = (id(rec), rec.status_key(state.sample))
        if codes != self._shown_codes:
            self._shown_codes = codes
            self.tree.content = self.tree_text(rec, state.statuses)

    @staticmethod
    def steps_table(rec: Recording, current: int | None) -> str:
        """The recipe's steps as a markdown table, the current one marked ▶ and bold."""
        lines = ["| step | action (arm) | duration | ended by |", "|---|---|---|---|",
                 f"| 1 {step_title('1')} | approach (base) | whole run | runs throughout |"]
        for r in rec.rows:
            if r.index == current:
                label = f"**▶ {_cell(r.label)}**"
            else:
                label = ("x " if r.status == "FAILURE" else "") + _cell(r.label)
            lines.append(f"| {label} | {_cell(r.action)} ({_cell(r.arm)}) | {r.duration:.2f} s | "
                         f"{_cell(r.condition)}{'' if r.status == 'SUCCESS' else ' (' + r.status.lower() + ')'} |")
        for s in rec.pending:
            lines.append(f"| {s} {_cell(step_title(s))} | | | not reached |")
        return "\n".join(lines)

    @staticmethod
    def _recipe_table(knot: str) -> str:
        from robots.knotting import recipe

        lines = ["| step | name |", "|---|---|"]
        for s in recipe(knot).steps:
            lines.append(f"| {s} | {_cell(step_title(str(s)))} |")
        return f"Recipe of **{knot_label(recipe(knot).knot)}** (not run yet):\n\n" + "\n".join(lines)

    @staticmethod
    def tree_text(rec: Recording, statuses: dict[str, str]) -> str:
        """The behaviour tree with every node's status at this time (a text tree)."""
        lines = []
        for depth, name in rec.tree:
            status = statuses.get(name, "INVALID")
            lines.append(f"{'  ' * depth}{_MARKS[status]} {name}: {_WORDS[status]}")
        return "```\n" + "\n".join(lines) + "\n```"

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        self.runner.cancel()
        self.player.close()
        self.runner.wait(timeout=10.0)


def add_timeline_panel(server: viser.ViserServer, robot, set_robot_q: Callable[[np.ndarray], None] | None = None,
                       robot_root: str | None = "/robot", tie: Callable | None = None,
                       show_interactive: Callable[[bool], None] | None = None,
                       interactive_q: Callable[[], np.ndarray] | None = None) -> TimelinePanel:
    """Add the knot-sequence timeline panel to ``server`` (a separate, dockable panel).

    Args:
        server: The viser server.
        robot: The app's ``robots.Robot`` (read only: joint order, neutral pose, root placement).
        set_robot_q: Poses the drawn robot: ``q`` in ``robot.joint_names`` order (e.g. the
            app's ``Scene.set_robot``). None: the robot is not moved.
        robot_root: Scene node holding the robot (moved with the recorded base pose); None: not moved.
        tie: The knotting ``tie`` (tests may inject one); default ``robots.knotting.tie``.
        show_interactive: ``(visible)``: show or hide the app's interactive target loop, its gizmos and field
            lines (hidden while the knot scene is shown). None: they are left alone.
        interactive_q: The interactive robot's joint angles now (``robot.joint_names`` order), put back when
            the knot scene is left. None: the neutral pose.
    """
    return TimelinePanel(server, robot, set_robot_q, robot_root, tie, show_interactive=show_interactive,
                         interactive_q=interactive_q)
