"""Robot backends: drive the simulated NAO (default) or a real one over NAOqi, safely.

``connect(None)`` gives the simulated robot; ``connect("tcp://nao.local:9559")``
a real NAO (needs the optional ``qi`` package: ``pip install 'knotfield[nao]'``).
Every backend passes commands through a :class:`SafetyFilter` and transmits
nothing until :meth:`RobotBackend.arm`.
"""

from __future__ import annotations

import re

from robots.backends.base import BackendStatus, ConnectionState, RobotBackend
from robots.backends.exceptions import INSTALL_HINT, BackendError, NaoqiUnavailable
from robots.backends.playback import PlaybackReport, Trajectory, dry_run, load_trajectory, play
from robots.backends.safety import ARM_JOINTS, Decision, JointLimits, SafetyFilter
from robots.backends.simulated import SimulatedBackend

DEFAULT_PORT = 9559
SIMULATED = ("sim", "simulated")

_URL = re.compile(r"^(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[^:/\s\[\]?#@]+)"
                  r"(?::(?P<port>[0-9]{1,5}))?/?$")


def parse_robot_url(url: str) -> str:
    """The NAOqi endpoint ``tcp://HOST:PORT`` for ``url``.

    Accepts ``tcp://HOST:PORT``, ``tcps://HOST:PORT``, ``tcp://HOST``, ``HOST:PORT``
    or ``HOST`` (port 9559).

    Raises:
        ValueError: Anything else, saying what is expected.
    """
    expected = "expected tcp://HOST:9559 (e.g. tcp://nao.local:9559)"
    if not isinstance(url, str) or not url.strip():
        raise ValueError(f"empty robot URL: {expected}")
    match = _URL.match(url.strip())
    if match is None:
        raise ValueError(f"malformed robot URL {url!r}: {expected}")
    scheme = (match["scheme"] or "tcp").lower()
    if scheme not in ("tcp", "tcps"):
        raise ValueError(f"unsupported scheme {scheme!r} in robot URL {url!r}: {expected}")
    port = int(match["port"]) if match["port"] else DEFAULT_PORT
    if not 1 <= port <= 65535:
        raise ValueError(f"port {port} out of range in robot URL {url!r}: {expected}")
    return f"{scheme}://{match['host']}:{port}"


def make_backend(url: str | None = None, **options) -> RobotBackend:
    """A backend for ``url``, not yet connected: None or "sim" -> simulated, else NAOqi.

    Raises:
        ValueError: A malformed URL.
        NaoqiUnavailable: A NAOqi URL without the ``qi`` package installed.
    """
    if url is None or url.strip().lower() in SIMULATED:
        naoqi_only = {"heartbeat_period", "heartbeat_timeout", "connect_timeout", "backoff_initial",
                      "backoff_max"}
        return SimulatedBackend(**{k: v for k, v in options.items() if k not in naoqi_only})
    endpoint = parse_robot_url(url)
    from robots.backends.naoqi import NaoqiBackend  # imports qi

    return NaoqiBackend(endpoint, **options)


def connect(url: str | None = None, timeout: float | None = None, **options) -> RobotBackend:
    """:func:`make_backend`, connecting (waiting up to ``timeout`` s); it stays disarmed.

    A NAO that cannot be reached yet is retried in the background with back-off.
    """
    backend = make_backend(url, **options)
    backend.connect(timeout)
    return backend


__all__ = [
    "ARM_JOINTS",
    "INSTALL_HINT",
    "BackendError",
    "BackendStatus",
    "ConnectionState",
    "Decision",
    "JointLimits",
    "NaoqiUnavailable",
    "PlaybackReport",
    "RobotBackend",
    "SafetyFilter",
    "SimulatedBackend",
    "Trajectory",
    "connect",
    "dry_run",
    "load_trajectory",
    "make_backend",
    "parse_robot_url",
    "play",
]
