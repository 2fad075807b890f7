"""A real NAO over NAOqi (the ``qi`` package, imported only when a backend is made).

One supervisor thread connects, measures and reconnects:

- connect to ``tcp://HOST:9559`` (bounded by ``connect_timeout``), get ``ALMotion``;
- every ``heartbeat_period`` s ask ``ALMotion.getAngles(joints, True)`` (the
  measured angles) with a timeout: its round trip is the latency; an error or
  a timeout, or the session's ``disconnected`` signal, means the connection is
  lost (within ``heartbeat_period`` plus the timeout). The timeout is
  ``heartbeat_timeout`` when given, else it adapts to the link:
  :data:`LATENCY_FACTOR` times the slowest of the recent round trips, at least
  :data:`MIN_HEARTBEAT_TIMEOUT` (0.45 s to detect a hung robot on a LAN; a slow
  but alive robot behind a 0.3 s link is not reported lost);
- a lost connection disarms the backend, and reconnection is retried after
  ``backoff_initial`` s, doubling up to ``backoff_max`` s. Re-arming is left to the user.

Commands go out as ``ALMotion.setAngles(names, angles, speed_fraction)``,
asynchronously but one at a time: the stream sends the next command only once
the last one has returned, so a stalled robot never accumulates a backlog that
would arrive after a disarm (the disarm cancels the one under way). Hands as
``openHand``/``closeHand("LHand" | "RHand")``, stiffness as
``setStiffnesses(["LArm", "RArm"], value)``.
"""

from __future__ import annotations

import collections
import socket
import threading
import time

from robots.backends.base import HAND_JOINTS, ConnectionState, RobotBackend
from robots.backends.exceptions import BackendError, NaoqiUnavailable
from robots.backends.safety import JointLimits

ARM_CHAINS = ["LArm", "RArm"]
MIN_HEARTBEAT_TIMEOUT = 0.25  # [s] the adaptive timeout never goes below this
MAX_HEARTBEAT_TIMEOUT = 10.0  # [s] ... nor above this
LATENCY_FACTOR = 4.0  # adaptive timeout = this x the slowest recent round trip
_LATENCY_WINDOW = 20  # round trips remembered for the adaptive timeout


def import_qi():
    """The ``qi`` module, or :class:`NaoqiUnavailable` with the install hint."""
    try:
        import qi  # noqa: PLC0415 - optional extra
    except ImportError as error:
        raise NaoqiUnavailable(str(error)) from error
    return qi


class NaoqiBackend(RobotBackend):
    """A NAO reached at ``url`` (``tcp://HOST:PORT``) through NAOqi's ``ALMotion``.

    Args:
        url: The NAOqi endpoint, e.g. ``tcp://nao.local:9559`` (see :func:`robots.backends.parse_robot_url`).
        limits, speed_fraction, max_jump, rate_hz: As for :class:`RobotBackend`.
        heartbeat_period: Time between measurements [s].
        heartbeat_timeout: Longest wait for a measurement before the connection counts as lost [s];
            None (default): adapt to the measured latency (see the module docs).
        connect_timeout: Longest wait for one connection attempt [s] (libqi's handshake takes several
            round trips: about 2 s behind a 0.15 s link).
        backoff_initial: First wait before reconnecting [s]; doubles after each failure...
        backoff_max: ...up to this [s].
    """

    def __init__(self, url: str, limits: JointLimits | None = None, *, heartbeat_period: float = 0.2,
                 heartbeat_timeout: float | None = None, connect_timeout: float = 10.0,
                 backoff_initial: float = 0.25, backoff_max: float = 5.0, **options) -> None:
        self._qi = import_qi()
        super().__init__(url, limits, **options)
        for label, value, upper in [("heartbeat_period", heartbeat_period, 10.0),
                                    ("heartbeat_timeout", heartbeat_timeout, 60.0),
                                    ("connect_timeout", connect_timeout, 120.0),
                                    ("backoff_initial", backoff_initial, 60.0), ("backoff_max", backoff_max, 600.0)]:
            if value is None and label == "heartbeat_timeout":
                continue
            if not (isinstance(value, (int, float)) and 0 < value <= upper):
                raise ValueError(f"{label} must be in (0, {upper:g}] s, got {value!r}")
        self.url = url
        self.heartbeat_period = heartbeat_period
        self.fixed_heartbeat_timeout = heartbeat_timeout
        self._round_trips: collections.deque[float] = collections.deque(maxlen=_LATENCY_WINDOW)
        self.connect_timeout = connect_timeout
        self.backoff_initial = backoff_initial
        self.backoff_max = max(backoff_max, backoff_initial)
        self._session = None
        self._motion = None
        self._wake = threading.Event()
        self._supervisor: threading.Thread | None = None
        self._ever_connected = False
        self._pending = None  # the last command's future
        self._disconnect_reason: str | None = None

    # Transport

    def _open(self) -> None:
        self._update(state=ConnectionState.CONNECTING)
        self._supervisor = threading.Thread(target=self._supervise, name="NaoqiBackend-supervisor", daemon=True)
        self._supervisor.start()

    def _close_transport(self) -> None:
        self._wake.set()
        if self._supervisor is not None and self._supervisor is not threading.current_thread():
            self._supervisor.join(timeout=self.connect_timeout + self.heartbeat_timeout + 1.0)
        self._drop_session()

    @property
    def heartbeat_timeout(self) -> float:
        """The current heartbeat timeout [s]: the fixed one, or adapted to the recent round trips."""
        if self.fixed_heartbeat_timeout is not None:
            return self.fixed_heartbeat_timeout
        slowest = max(self._round_trips, default=0.0)
        return min(max(MIN_HEARTBEAT_TIMEOUT, LATENCY_FACTOR * slowest), MAX_HEARTBEAT_TIMEOUT)

    def _transport_ready(self) -> bool:
        pending = self._pending
        if pending is None:
            return True
        if not pending.isFinished():
            return False
        self._check_pending()  # raises (a lost connection) if it failed
        self._pending = None
        return True

    def _cancel_pending(self) -> None:
        pending, self._pending = self._pending, None
        if pending is not None and not pending.isFinished():
            pending.cancel()

    def _tick(self) -> None:
        try:
            super()._tick()
        except BackendError as error:  # the last command failed on the robot's side
            self._connection_failed(f"command failed: {error}")

    def _transmit(self, command: dict[str, float]) -> None:
        motion = self._require_motion()
        names = list(command)
        self._pending = motion.setAngles(names, [float(command[n]) for n in names], self.speed_fraction,
                                         _async=True)

    def _read_measured(self) -> dict[str, float]:
        motion = self._require_motion()
        names = list(self.joint_names)
        try:
            values = motion.getAngles(names, True, _async=True).value(int(self.heartbeat_timeout * 1000) * 4)
        except Exception as error:  # noqa: BLE001
            raise BackendError(f"{self.url}: cannot read the measured angles: {error}") from error
        if len(values) != len(names):
            raise BackendError(f"{self.url}: getAngles returned {len(values)} angles for {len(names)} joints")
        return {name: float(v) for name, v in zip(names, values)}

    def _hand(self, side: str, open_: bool) -> None:
        motion = self._require_motion()
        name = HAND_JOINTS[side]
        (motion.openHand if open_ else motion.closeHand)(name, _async=True)
        if name in self.filter.joint_names:
            self.filter.hold(name, 1.0 if open_ else 0.0)

    def _stiffness(self, value: float) -> None:
        self._require_motion().setStiffnesses(ARM_CHAINS, float(value), _async=True)

    # Supervision

    def _require_motion(self):
        motion = self._motion
        if motion is None:
            raise BackendError(f"{self.url}: not connected")
        return motion

    def _check_pending(self) -> None:
        pending = self._pending
        if pending is not None and pending.isFinished() and pending.hasError():
            self._pending = None
            raise BackendError(pending.error())

    def _supervise(self) -> None:
        backoff = self.backoff_initial
        while not self._closed.is_set():
            reason, self._disconnect_reason = self._disconnect_reason, None
            if reason is not None and self._motion is not None:
                self._connection_failed(f"connection lost: {reason}")
                self._drop_session()
            if self._motion is None:
                if self._try_connect():
                    backoff = self.backoff_initial
                    continue
                self._wake.wait(backoff)
                self._wake.clear()
                backoff = min(backoff * 2.0, self.backoff_max)
                continue
            self._heartbeat()
            self._wake.wait(self.heartbeat_period)
            self._wake.clear()

    def _probe(self) -> None:
        """Fail fast with a plain reason when nothing listens at the URL.

        (With Pinocchio imported before ``qi``, libqi's own connection errors
        come out garbled and as timeouts; a TCP probe keeps them clear and quick.)
        """
        host, _, port = self.url.split("://", 1)[1].rpartition(":")
        with socket.create_connection((host.strip("[]"), int(port)), timeout=self.connect_timeout):
            pass

    def _try_connect(self) -> bool:
        try:
            self._probe()
        except OSError as error:
            self._connection_failed(f"cannot connect to {self.url}: {error.strerror or error}")
            return False
        session = self._qi.Session()
        try:
            session.connect(self.url, _async=True).value(int(self.connect_timeout * 1000))
            motion = session.service("ALMotion", _async=True).value(int(self.connect_timeout * 1000))
            session.disconnected.connect(lambda reason=None, s=session: self._on_disconnected(s, reason))
        except Exception as error:  # noqa: BLE001
            self._close_session(session)
            self._connection_failed(f"cannot connect to {self.url}: {error}")
            return False
        if self._closed.is_set():
            self._close_session(session)
            return False
        self._disconnect_reason = None
        self._session, self._motion = session, motion
        try:
            start = time.monotonic()
            measured = self._read_measured()
            self._record_round_trip(time.monotonic() - start)
            self._set_measured(measured, time.monotonic() - start)
        except BackendError as error:
            self._connection_failed(str(error))
            self._drop_session()
            return False
        reconnects = self.status.reconnects + (1 if self._ever_connected else 0)
        self._ever_connected = True
        self._update(state=ConnectionState.CONNECTED, last_error=None, reconnects=reconnects,
                     connected_at=time.monotonic())
        return True

    def _heartbeat(self) -> None:
        motion = self._motion
        session = self._session
        names = list(self.joint_names)
        start = time.monotonic()
        try:
            if session is None or not session.isConnected():
                raise BackendError("session disconnected")
            values = motion.getAngles(names, True, _async=True).value(int(self.heartbeat_timeout * 1000))
            self._check_pending()
        except Exception as error:  # noqa: BLE001
            if self._closed.is_set():
                return
            self._connection_failed(f"connection lost: {error}")
            self._drop_session()
            return
        round_trip = time.monotonic() - start
        self._record_round_trip(round_trip)
        self._set_measured({n: float(v) for n, v in zip(names, values)}, round_trip)

    def _record_round_trip(self, seconds: float) -> None:
        self._round_trips.append(seconds)

    def _on_disconnected(self, session, reason=None) -> None:
        # Called on a libqi thread: take no lock here (libqi may hold its own),
        # only wake the supervisor, which marks the loss at once.
        if session is not self._session:
            return  # a session already dropped
        self._disconnect_reason = str(reason or "disconnected")
        self._wake.set()

    def _drop_session(self) -> None:
        with self._lock:
            self._cancel_pending()
            session, self._session, self._motion = self._session, None, None
            self._round_trips.clear()  # a new connection may take another route
        if session is not None:
            self._close_session(session)

    @staticmethod
    def _close_session(session) -> None:
        try:
            session.close()
        except Exception:  # noqa: BLE001
            pass
