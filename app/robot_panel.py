"""The "Real robot" panel: drive a (real or simulated) NAO from the virtual one, safely.

:func:`add_robot_panel` adds one GUI folder and two threads to a viser server:

- a stream thread that, while the backend is armed, sends the virtual robot's
  configuration (``get_commanded_q()``) to the backend whenever it changes; the
  backend clamps, refuses jumps and rate-limits (:mod:`robots.backends`);
- a status thread that shows the connection state, the latency, the counters
  and the commanded vs measured angles a few times per second.

Nothing moves until someone presses "Arm". "Disarm", a lost connection, the
arming browser tab closing, or the last tab closing disarm at once (and stop
a playback). An exported trajectory can be uploaded (at most
:data:`MAX_TRAJECTORY_BYTES`, refused before it is read) and played (or
dry-run) on the robot; "Stop playback" cancels it.

viser is imported by the caller; this module only uses the handles it is given.
"""

from __future__ import annotations

import threading
import traceback
from collections.abc import Callable, Mapping

from app.guard import notify
from app.uploads import add_limited_upload
from robots.backends import (
    SIMULATED,
    BackendError,
    ConnectionState,
    NaoqiUnavailable,
    RobotBackend,
    dry_run,
    load_trajectory,
    make_backend,
    play,
)

MAX_TRAJECTORY_BYTES = 20_000_000  # [bytes] a knotting export with its timeline is about 5 MB
STATE_BADGES = {
    ConnectionState.CONNECTED: "🟢 connected",
    ConnectionState.CONNECTING: "🟡 connecting…",
    ConnectionState.LOST: "🔴 connection lost, retrying",
    ConnectionState.DISCONNECTED: "⚪ disconnected",
}


def status_markdown(backend: RobotBackend) -> str:
    """One status paragraph for ``backend``."""
    s = backend.status
    latency = "–" if s.latency is None else f"{s.latency * 1e3:.1f} ms"
    armed = "**ARMED**: the robot follows the virtual NAO" if s.armed else "disarmed: nothing is sent"
    lines = [f"**{s.name}**: {STATE_BADGES[s.state]} · latency {latency}", armed,
             f"sent {s.sent} · dropped {s.dropped} · refused {s.refused} · reconnects {s.reconnects} · "
             f"speed ≤ {backend.speed_fraction:.0%} of vmax · max jump {backend.filter.max_jump:.2f} rad"]
    if s.last_refusal:
        lines.append(f"⚠️ {s.last_refusal}")
    if s.last_error and s.state is not ConnectionState.CONNECTED:
        lines.append(f"❌ {s.last_error}")
    return "  \n".join(lines)


def angles_markdown(backend: RobotBackend, virtual: Mapping[str, float]) -> str:
    """Table: joint, virtual (wanted), commanded (sent) and measured angles [rad]."""
    commanded, measured = backend.commanded(), backend.measured()

    def cell(values, name):
        return f"{values[name]:+.3f}" if name in values else "–"

    rows = ["| joint | virtual | sent | measured |", "|---|---:|---:|---:|"]
    rows += [f"| {name} | {cell(virtual, name)} | {cell(commanded, name)} | {cell(measured, name)} |"
             for name in backend.joint_names]
    return "\n".join(rows)


class RobotPanel:
    """The GUI and threads of :func:`add_robot_panel` (use that)."""

    def __init__(self, server, backend_factory: Callable[[str | None], RobotBackend],
                 get_commanded_q: Callable[[], Mapping[str, float]], url: str | None = None,
                 rate_hz: float = 25.0, status_hz: float = 4.0) -> None:
        self.server = server
        self.backend_factory = backend_factory
        self.get_commanded_q = get_commanded_q
        self.rate_hz = rate_hz
        self.status_hz = status_hz
        self.messages: list[str] = []
        self._lock = threading.RLock()
        self._closed = threading.Event()
        self._armed_by: int | None = None  # client id of who armed
        self._last_sent: dict[str, float] | None = None
        self._playback: threading.Thread | None = None
        self._playback_stop = threading.Event()
        self.backend: RobotBackend = backend_factory(url)
        self.backend.connect()

        gui = server.gui
        with gui.add_folder("Real robot", expand_by_default=False):
            self.status = gui.add_markdown(status_markdown(self.backend))
            self.url = gui.add_text("Robot URL", url or "",
                                    hint="tcp://nao.local:9559 for a real NAO; empty for the simulated one")
            self.connect_button = gui.add_button("Connect", hint="Disarms, then connects to the URL above")
            self.arm_button = gui.add_button("Arm", color="red",
                                             hint="Let the robot follow the virtual NAO (clamped, rate-limited)")
            self.move_button = gui.add_button("Move robot to the virtual pose (slow)",
                                              hint="When a jump was refused: go there at the rate limit")
            self.speed = gui.add_slider("Speed (fraction of vmax)", 0.05, 1.0, 0.05,
                                        round(self.backend.speed_fraction, 2))
            self.stiffness = gui.add_button_group("Arm stiffness", ("Stiffen", "Relax"))
            self.play_speed = gui.add_slider("Playback speed", 0.1, 3.0, 0.1, 1.0)
            self.dry = gui.add_checkbox("Dry run (send nothing)", True)
            self.upload = add_limited_upload(
                server, gui, "Play trajectory (JSON)", MAX_TRAJECTORY_BYTES, self._play_uploaded,
                lambda client, message: self.notify(client, "Not played", message, error=True),
                mime_type="application/json",
                hint=f"An app or knotting export (at most {MAX_TRAJECTORY_BYTES // 1_000_000} MB), "
                "played through the same clamps")
            self.stop_button = gui.add_button("Stop playback", hint="Cancel a trajectory that is playing")
            self.report = gui.add_markdown("")
            self.angles = gui.add_markdown("")

        self.connect_button.on_click(self._guard(lambda e: self.connect(self.url.value.strip() or None, e.client)))
        self.arm_button.on_click(self._guard(lambda e: self.toggle_arm(e.client)))
        self.move_button.on_click(self._guard(lambda e: self.move_to_virtual(e.client)))
        self.speed.on_update(self._guard(lambda e: self.set_speed(self.speed.value)))
        self.stiffness.on_click(self._guard(lambda e: self.set_stiffness(self.stiffness.value == "Stiffen",
                                                                         e.client)))
        self.stop_button.on_click(self._guard(lambda e: self.stop_playback("stopped by the user")))
        server.on_client_disconnect(self._on_client_disconnect)

        self._threads = [threading.Thread(target=self._stream_loop, name="robot-panel-stream", daemon=True),
                         threading.Thread(target=self._status_loop, name="robot-panel-status", daemon=True)]
        for thread in self._threads:
            thread.start()

    # Actions (also callable from Python and tests)

    def connect(self, url: str | None, client=None) -> None:
        """Replace the backend by one for ``url`` (None: simulated): the old one is disarmed and closed first.

        A malformed URL (or NAOqi missing) is reported and the old backend stays as it is.
        """
        try:
            backend = self.backend_factory(url)
        except (ValueError, NaoqiUnavailable) as error:
            self.notify(client, "Cannot connect", str(error), error=True)
            return
        self.stop_playback()
        with self._lock:
            old = self.backend
            old.disarm()
            self._armed_by = None
            self._last_sent = None
            backend.speed_fraction = self.speed.value
            self.backend = backend
        old.close()
        backend.connect()
        self.messages.append(f"connecting to {backend.status.name}")
        self._refresh()

    def arm(self, client=None) -> None:
        """Arm the backend (raises BackendError when not connected)."""
        with self._lock:
            self.backend.arm()
            self._armed_by = getattr(client, "client_id", None)
            self._last_sent = None  # the stream sends the virtual pose at once
        self._refresh()

    def disarm(self, reason: str = "") -> None:
        """Stop commands at once (and any playback)."""
        self._playback_stop.set()
        with self._lock:
            self.backend.disarm()
            self._armed_by = None
        if reason:
            self.messages.append(f"disarmed: {reason}")
        self._refresh()

    def toggle_arm(self, client=None) -> None:
        if self.backend.armed:
            self.disarm("by the user")
            return
        try:
            self.arm(client)
        except BackendError as error:
            self.notify(client, "Not armed", str(error), error=True)

    def move_to_virtual(self, client=None) -> None:
        """Send the virtual pose without the jump refusal (still clamped, rate-limited, armed only)."""
        decision = self.backend.move_to(dict(self.get_commanded_q()))
        if not decision.accepted:
            self.notify(client, "Not moved", decision.reason or "refused", error=True)

    def set_speed(self, fraction: float) -> None:
        self.backend.speed_fraction = min(max(float(fraction), 0.05), 1.0)

    def set_stiffness(self, stiff: bool, client=None) -> None:
        done = self.backend.stiffen() if stiff else self.backend.relax()
        if not done:
            self.notify(client, "Not sent", "Arm the robot first", error=True)

    def stop_playback(self, reason: str = "") -> bool:
        """Cancel a playing trajectory (the robot stays armed); whether one was playing."""
        playback = self._playback
        if playback is None or not playback.is_alive():
            return False
        self._playback_stop.set()
        playback.join(timeout=2.0)
        if reason:
            self.messages.append(f"playback {reason}")
        return True

    def play_upload(self, client, content: bytes) -> None:
        """Play (or dry-run) an uploaded trajectory; the stream pauses meanwhile."""
        if len(content) > MAX_TRAJECTORY_BYTES:
            raise ValueError(f"trajectory file over {MAX_TRAJECTORY_BYTES // 1_000_000} MB")
        try:
            text = content.decode("utf-8")
        except UnicodeDecodeError as error:
            raise ValueError(f"the trajectory file is not UTF-8 text ({error.reason} at byte {error.start})") from None
        trajectory = load_trajectory(text)
        del text, content
        speed = float(self.play_speed.value)
        backend = self.backend
        if self.dry.value:
            report = dry_run(trajectory, speed, backend.limits, backend.speed_fraction, backend.filter.max_jump,
                             backend.rate_hz, start=backend.measured() or None)
            self.report.content = "```\n" + report.summary() + "\n```"
            return
        if not backend.armed:
            raise ValueError("arm the robot first (or tick 'Dry run')")
        if self._playback is not None and self._playback.is_alive():
            raise ValueError("a trajectory is already playing")
        self._playback_stop.clear()

        def run() -> None:
            try:
                report = play(backend, trajectory, speed, stop=self._playback_stop, record=False)
                self.report.content = "```\n" + report.summary() + "\n```"
            except Exception as error:  # noqa: BLE001
                self.report.content = f"❌ playback failed: {error}"
            finally:
                with self._lock:
                    self._last_sent = None  # hand back to the virtual robot: it is compared anew

        self._playback = threading.Thread(target=run, name="robot-panel-playback", daemon=True)
        self._playback.start()
        self.report.content = "playing…"

    def close(self) -> None:
        """Disarm, stop the threads and the backend."""
        self._closed.set()
        self._playback_stop.set()
        self.backend.close()
        for thread in self._threads:
            thread.join(timeout=2.0)

    # Plumbing

    def notify(self, client, title: str, body: str, error: bool = False) -> None:
        self.messages.append(f"{title}: {body}")
        notify(client, title, body, error)

    def _play_uploaded(self, client, content: bytes) -> None:
        self._reported(client, "Not played", lambda: self.play_upload(client, content))

    def _guard(self, action):
        """A GUI callback running ``action(event)`` with any error reported to the user who caused it."""
        return lambda event: self._reported(getattr(event, "client", None), "Robot", lambda: action(event))

    def _reported(self, client, title: str, action) -> None:
        try:
            action()
        except Exception as error:  # noqa: BLE001 - reported to the user who clicked
            if not isinstance(error, (ValueError, BackendError)):
                traceback.print_exc()
            self.notify(client, title, str(error), error=True)

    def _on_client_disconnect(self, client) -> None:
        remaining = [cid for cid in self.server.get_clients() if cid != client.client_id]
        if self.backend.armed and (client.client_id == self._armed_by or not remaining):
            self.disarm("the browser tab that armed it closed" if client.client_id == self._armed_by
                        else "the last browser tab closed")

    def _playing(self) -> bool:
        return self._playback is not None and self._playback.is_alive()

    def _stream_loop(self) -> None:
        period = 1.0 / self.rate_hz
        while not self._closed.wait(period):
            try:
                self._stream_once()
            except Exception:  # noqa: BLE001 - keep streaming
                traceback.print_exc()

    def _stream_once(self) -> None:
        with self._lock:
            backend = self.backend
            if not backend.armed or self._playing():
                return
            q = dict(self.get_commanded_q())
            if q == self._last_sent:
                return
            decision = backend.send(q)
            # A refused goal is retried only once the virtual pose changes.
            self._last_sent = q
        del decision

    def _status_loop(self) -> None:
        period = 1.0 / self.status_hz
        while not self._closed.wait(period):
            try:
                self._refresh()
            except Exception:  # noqa: BLE001
                traceback.print_exc()

    def _refresh(self) -> None:
        backend = self.backend
        self.status.content = status_markdown(backend)
        self.arm_button.label = "Disarm" if backend.armed else "Arm"
        self.arm_button.color = "green" if backend.armed else "red"
        try:
            virtual = dict(self.get_commanded_q())
        except Exception:  # noqa: BLE001
            virtual = {}
        self.angles.content = angles_markdown(backend, virtual)


def add_robot_panel(server, get_commanded_q: Callable[[], Mapping[str, float]], url: str | None = None,
                    backend_factory: Callable[[str | None], RobotBackend] | None = None,
                    speed_fraction: float = 0.25, max_jump: float = 0.5, heartbeat_timeout: float | None = None,
                    **options) -> RobotPanel:
    """Add the "Real robot" folder to ``server``'s GUI; returns the panel (call ``close()`` at shutdown).

    Args:
        server: The ``viser.ViserServer``.
        get_commanded_q: The virtual robot's configuration now, {joint name: angle [rad]}
            (e.g. ``lambda: robot.to_cfg(app.state.snapshot().q)``).
        url: ``--robot``: a NAOqi URL, or None for the simulated robot.
        backend_factory: ``url -> RobotBackend`` (default :func:`robots.backends.make_backend`
            with ``speed_fraction``, ``max_jump`` and ``heartbeat_timeout`` [s], None: adaptive).

    Raises:
        ValueError: A malformed ``url``.
        NaoqiUnavailable: A NAOqi ``url`` without ``qi`` installed (the message says how to install it).
    """
    if backend_factory is None:
        def backend_factory(u):
            # The simulated robot starts where the virtual one is.
            start = {"start": dict(get_commanded_q())} if u is None or u.strip().lower() in SIMULATED else {}
            return make_backend(u, speed_fraction=speed_fraction, max_jump=max_jump,
                                heartbeat_timeout=heartbeat_timeout, **start)
    return RobotPanel(server, backend_factory, get_commanded_q, url, **options)
