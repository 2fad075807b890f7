"""The default backend: a simulated NAO that follows the safety-filtered commands exactly."""

from __future__ import annotations

from collections.abc import Mapping

from robots.backends.base import HAND_JOINTS, ConnectionState, RobotBackend
from robots.backends.safety import JointLimits


class SimulatedBackend(RobotBackend):
    """A NAO that is always connected and whose measured angles are the commanded ones.

    Args:
        start: Initial angles {joint: angle [rad]} (default: 0 moved inside the limits).
        limits, speed_fraction, max_jump, rate_hz: As for :class:`RobotBackend`.
    """

    def __init__(self, start: Mapping[str, float] | None = None, limits: JointLimits | None = None,
                 **options) -> None:
        super().__init__("simulated", limits, **options)
        self._state = {name: self._neutral(name) for name in self.joint_names}
        if start:
            for name, angle in start.items():
                if name in self._state:
                    self._state[name] = self.limits.clamp(name, float(angle))
        self._measured = dict(self._state)
        self._commanded = dict(self._state)
        self.stiffness = 1.0
        self.transmitted: list[dict[str, float]] = []  # every command, for inspection
        self.max_log = 100_000

    def _open(self) -> None:
        self._update(state=ConnectionState.CONNECTED, latency=0.0)

    def _close_transport(self) -> None:
        pass

    def _transmit(self, command: dict[str, float]) -> None:
        self._state.update(command)
        self._measured.update(command)
        if len(self.transmitted) < self.max_log:
            self.transmitted.append(dict(command))

    def _read_measured(self) -> dict[str, float]:
        with self._lock:
            return dict(self._state)

    def _hand(self, side: str, open_: bool) -> None:
        name = HAND_JOINTS[side]
        if name in self._state:
            self._state[name] = self._measured[name] = self._commanded[name] = 1.0 if open_ else 0.0
            self.filter.hold(name, self._state[name])

    def _stiffness(self, value: float) -> None:
        self.stiffness = value
