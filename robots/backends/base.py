"""The robot backend interface: connection state, arming, and a rate-limited command stream.

A :class:`RobotBackend` owns a :class:`~robots.backends.safety.SafetyFilter`
and one stream thread. :meth:`RobotBackend.send` only hands a goal to the
filter (clamped, jump-checked); the stream thread, at ``rate_hz``, steps the
filter towards the goal and transmits the commanded angles, and only while the
backend is armed and connected. Commands given while disarmed or not connected
are dropped and counted, never queued. Losing the connection disarms.

Subclasses implement the transport: ``_open``, ``_close_transport``,
``_transmit``, ``_read_measured``, ``_hand`` and ``_stiffness``.
"""

from __future__ import annotations

import abc
import enum
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

from robots.backends.exceptions import BackendError
from robots.backends.safety import (
    DEFAULT_MAX_DT,
    DEFAULT_MAX_JUMP,
    DEFAULT_SPEED_FRACTION,
    Decision,
    JointLimits,
    SafetyFilter,
)

SIDES = ("left", "right")
HAND_JOINTS = {"left": "LHand", "right": "RHand"}


class ConnectionState(enum.StrEnum):
    """Where a backend's connection stands."""

    DISCONNECTED = "disconnected"  # never connected, or closed
    CONNECTING = "connecting"  # first attempt under way
    CONNECTED = "connected"
    LOST = "lost"  # was connected; retrying with back-off


@dataclass(frozen=True)
class BackendStatus:
    """A snapshot of a backend.

    Attributes:
        name: What the backend drives ("simulated" or the NAOqi URL).
        state: The connection state.
        armed: Whether commands are transmitted.
        latency: Round trip of the last measurement request [s] (None before one).
        last_error: The last connection or command error, if any.
        last_refusal: The reason the last refused goal was refused, if any.
        sent: Commands transmitted since creation.
        dropped: Commands dropped because the backend was disarmed or not connected.
        refused: Goals refused by the safety filter.
        reconnects: Successful reconnections after a loss.
        lost_at: When the connection was last found lost (``time.monotonic()``), or None.
        connected_at: When the connection was last (re)established (``time.monotonic()``), or None.
    """

    name: str
    state: ConnectionState = ConnectionState.DISCONNECTED
    armed: bool = False
    latency: float | None = None
    last_error: str | None = None
    last_refusal: str | None = None
    sent: int = 0
    dropped: int = 0
    refused: int = 0
    reconnects: int = 0
    lost_at: float | None = None
    connected_at: float | None = None

    @property
    def connected(self) -> bool:
        return self.state is ConnectionState.CONNECTED


class RobotBackend(abc.ABC):
    """A robot that takes arm joint goals, safely.

    Args:
        name: Shown in the status.
        limits: Controlled joints and their limits (default: NAO's arms and hands).
        speed_fraction: Fraction of each joint's velocity limit commands may reach, (0, 1].
        max_jump: Largest accepted change of a joint's goal at once [rad].
        rate_hz: Rate of the command stream [Hz].
    """

    def __init__(self, name: str, limits: JointLimits | None = None,
                 speed_fraction: float = DEFAULT_SPEED_FRACTION, max_jump: float = DEFAULT_MAX_JUMP,
                 rate_hz: float = 50.0) -> None:
        if not 1.0 <= rate_hz <= 500.0:
            raise ValueError(f"rate_hz must be in [1, 500], got {rate_hz}")
        self.limits = limits if limits is not None else JointLimits.nao()
        self.filter = SafetyFilter(self.limits, speed_fraction, max_jump,
                                   max_dt=max(DEFAULT_MAX_DT, 2.0 / rate_hz))
        self.rate_hz = float(rate_hz)
        self._lock = threading.RLock()
        self._status = BackendStatus(name)
        self._measured: dict[str, float] = {}
        self._commanded: dict[str, float] = {}
        self._closed = threading.Event()
        self._stream: threading.Thread | None = None
        self._listeners: list[Callable[[BackendStatus], None]] = []

    # Public API

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.limits.names

    @property
    def speed_fraction(self) -> float:
        """Fraction of each joint's velocity limit commands may reach (also NAOqi's ``fractionMaxSpeed``)."""
        return self.filter.speed_fraction

    @speed_fraction.setter
    def speed_fraction(self, value: float) -> None:
        with self._lock:
            self.filter.speed_fraction = value

    @property
    def status(self) -> BackendStatus:
        with self._lock:
            return self._status

    @property
    def armed(self) -> bool:
        return self.status.armed

    def on_status(self, callback: Callable[[BackendStatus], None]) -> None:
        """Call ``callback(status)`` (from a backend thread) whenever the state or arming changes."""
        self._listeners.append(callback)

    def connect(self, timeout: float | None = None) -> bool:
        """Start connecting (and the command stream); wait up to ``timeout`` s for the connection.

        Returns whether it is connected. A backend that cannot connect keeps
        retrying in the background with back-off until :meth:`close`.
        """
        if self._closed.is_set():
            raise BackendError(f"{self._status.name}: backend is closed")
        if self._stream is None:
            self._stream = threading.Thread(target=self._stream_loop, name=f"{type(self).__name__}-stream",
                                            daemon=True)
            self._stream.start()
            self._open()
        if timeout:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline and not self.status.connected:
                time.sleep(0.01)
        return self.status.connected

    def close(self) -> None:
        """Disarm, stop the stream and the connection. Idempotent."""
        self.disarm()
        self._closed.set()
        if self._stream is not None and self._stream is not threading.current_thread():
            self._stream.join(timeout=2.0)
        self._close_transport()
        self._update(state=ConnectionState.DISCONNECTED)

    def arm(self) -> None:
        """Allow commands; the safety filter restarts from the freshly measured angles.

        Raises:
            BackendError: Not connected, or the measurement failed.
        """
        with self._lock:
            if not self._status.connected:
                raise BackendError(f"{self._status.name}: cannot arm, {self._status.state.value}")
        measured = self._read_measured()  # outside the lock: may wait on the network
        with self._lock:
            if not self._status.connected:
                raise BackendError(f"{self._status.name}: cannot arm, {self._status.state.value}")
            start = {name: measured.get(name, self._commanded.get(name, self._neutral(name)))
                     for name in self.joint_names}
            self._measured.update(measured)
            self.filter.reset(start)
            self._commanded = dict(self.filter.position)
            self._last_step = time.monotonic()
            self._update_locked(armed=True, last_refusal=None)

    def disarm(self) -> None:
        """Stop commands at once: after this returns nothing more is transmitted.

        The goal is dropped and a command still under way is cancelled; at most
        one command is ever under way (the stream waits for it before the next),
        so nothing issued before the disarm can be delivered after it except
        that one, when it is already on the wire.
        """
        with self._lock:
            self.filter.clear_goal()
            self._cancel_pending()
            if self._status.armed:
                self._update_locked(armed=False)

    def move_to(self, targets: Mapping[str, float]) -> Decision:
        """Like :meth:`send` but without the jump refusal: an explicit "go to this pose slowly".

        Still clamped and rate-limited; still only while armed and connected.
        """
        return self.send(targets, _allow_jump=True)

    def send(self, targets: Mapping[str, float], _allow_jump: bool = False) -> Decision:
        """Head for ``targets`` {joint: angle [rad]}: clamped, jump-checked, then rate-limited by the stream.

        Joints the backend does not control are ignored. Dropped (and counted)
        while disarmed or not connected; refused (and counted, with the
        reason in the status) if a joint would jump more than ``max_jump``.
        """
        with self._lock:
            if not (self._status.armed and self._status.connected):
                why = "disarmed" if not self._status.armed else self._status.state.value
                self._update_locked(dropped=self._status.dropped + 1)
                return Decision(False, reason=f"dropped: {why}")
            decision = self.filter.accept(targets, allow_jump=_allow_jump)
            if not decision.accepted:
                self._update_locked(refused=self._status.refused + 1, last_refusal=decision.reason)
            return decision

    def open_hand(self, side: str) -> bool:
        """Open the ``side`` hand; False (dropped) unless armed and connected."""
        return self._hand_command(side, True)

    def close_hand(self, side: str) -> bool:
        """Close the ``side`` hand; False (dropped) unless armed and connected."""
        return self._hand_command(side, False)

    def stiffen(self) -> bool:
        """Stiffen both arms; False (dropped) unless armed and connected."""
        return self._guarded(lambda: self._stiffness(1.0))

    def relax(self) -> bool:
        """Relax both arms (they fall under gravity); False (dropped) unless armed and connected."""
        return self._guarded(lambda: self._stiffness(0.0))

    def measured(self) -> dict[str, float]:
        """The last measured angles {joint: angle [rad]} (empty before the first measurement)."""
        with self._lock:
            return dict(self._measured)

    def commanded(self) -> dict[str, float]:
        """The last transmitted (or, after arming, the start) angles {joint: angle [rad]}."""
        with self._lock:
            return dict(self._commanded)

    def __enter__(self) -> RobotBackend:
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # The stream

    def _stream_loop(self) -> None:
        period = 1.0 / self.rate_hz
        next_tick = time.monotonic()
        self._last_step = next_tick
        while not self._closed.is_set():
            next_tick += period
            now = time.monotonic()
            if next_tick < now:  # fell behind: do not try to catch up
                next_tick = now + period
            self._closed.wait(max(0.0, next_tick - now))
            self._tick()

    def _tick(self) -> None:
        with self._lock:
            now = time.monotonic()
            if not (self._status.armed and self._status.connected):
                self._last_step = now
                return
            if not self._transport_ready():
                return  # the last command is still under way: the next one waits (never a queue)
            dt, self._last_step = now - self._last_step, now
            command = self.filter.step(dt)
            if not command or all(self._commanded.get(k) == v for k, v in command.items()):
                return
            try:
                # Under the lock, so that disarm() returning means nothing more goes out.
                self._transmit(command)
            except Exception as error:  # noqa: BLE001 - a transport error means a lost connection
                self._connection_failed(f"command failed: {error}")
                return
            self._commanded.update(command)
            self._update_locked(sent=self._status.sent + 1)

    # Helpers for subclasses

    def _hand_command(self, side: str, open_: bool) -> bool:
        if side not in SIDES:
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        return self._guarded(lambda: self._hand(side, open_))

    def _guarded(self, action: Callable[[], None]) -> bool:
        with self._lock:
            if not (self._status.armed and self._status.connected):
                self._update_locked(dropped=self._status.dropped + 1)
                return False
            try:
                action()
            except Exception as error:  # noqa: BLE001
                self._connection_failed(f"command failed: {error}")
                return False
            self._update_locked(sent=self._status.sent + 1)
            return True

    def _neutral(self, name: str) -> float:
        i = self.limits.names.index(name)
        return min(max(0.0, self.limits.lower[i]), self.limits.upper[i])

    def _set_measured(self, measured: Mapping[str, float], latency: float | None) -> None:
        with self._lock:
            self._measured.update(measured)
            if latency is not None:
                self._status = replace(self._status, latency=latency)

    def _connection_failed(self, reason: str) -> None:
        """Mark the connection lost (disarming); subclasses retry."""
        with self._lock:
            self.filter.clear_goal()
            self._cancel_pending()
            was = self._status.state
            state = ConnectionState.LOST if was in (ConnectionState.CONNECTED, ConnectionState.LOST) \
                else ConnectionState.DISCONNECTED if self._closed.is_set() else was
            lost_at = time.monotonic() if was is ConnectionState.CONNECTED else self._status.lost_at
            self._update_locked(state=state, armed=False, last_error=reason, lost_at=lost_at)

    def _update(self, **changes) -> None:
        with self._lock:
            self._update_locked(**changes)

    def _update_locked(self, **changes) -> None:
        old = self._status
        self._status = replace(old, **changes)
        if (old.state, old.armed) != (self._status.state, self._status.armed):
            status = self._status
            for callback in list(self._listeners):
                try:
                    callback(status)
                except Exception:  # noqa: BLE001 - a listener must not break the backend
                    pass

    # Transport

    def _transport_ready(self) -> bool:
        """Whether the next command may go out now (False while the last one is under way). Under the lock."""
        return True

    def _cancel_pending(self) -> None:
        """Cancel a command still under way, if the transport has such a thing. Under the lock."""
        return None

    @abc.abstractmethod
    def _open(self) -> None:
        """Start connecting (may return before connected; set the state with ``_update``)."""

    @abc.abstractmethod
    def _close_transport(self) -> None:
        """Stop connecting and drop the connection."""

    @abc.abstractmethod
    def _transmit(self, command: dict[str, float]) -> None:
        """Send joint angles {name: angle [rad]}; raise on a transport error. Called under the lock."""

    @abc.abstractmethod
    def _read_measured(self) -> dict[str, float]:
        """The robot's measured angles of the controlled joints now; raise BackendError if impossible."""

    @abc.abstractmethod
    def _hand(self, side: str, open_: bool) -> None:
        """Open or close a hand; raise on a transport error. Called under the lock."""

    @abc.abstractmethod
    def _stiffness(self, value: float) -> None:
        """Set both arms' stiffness (0 relaxed, 1 stiff); raise on a transport error. Called under the lock."""
