"""The NAOqi backend against a real libqi session on loopback.

Each test stands up its own standalone service directory on 127.0.0.1 and
registers its own ``ALMotion`` service object (:class:`FakeMotion`, which
records every call); the backend connects to it over the real protocol.
"""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest

qi = pytest.importorskip("qi", reason="needs the NAOqi bindings: pip install 'knotfield[nao]'")

import robots  # noqa: E402
from robots.backends import ConnectionState, JointLimits, connect, load_trajectory, play  # noqa: E402
from robots.backends.naoqi import NaoqiBackend  # noqa: E402
from tests.waiting import wait_for  # noqa: E402

LIMITS = JointLimits.nao()
ROBOT = robots.load_nao()
NEUTRAL = ROBOT.to_cfg(ROBOT.neutral())




class FakeMotion:
    """The test's ALMotion: records calls; a perfect robot (measured = last commanded)."""

    def __init__(self) -> None:
        self.angles = {name: NEUTRAL[name] for name in LIMITS.names}
        self.calls: list[tuple] = []
        self.hang = threading.Event()  # set: getAngles stops answering
        self.lock = threading.Lock()

    def setAngles(self, names, angles, fraction):  # noqa: N802 - NAOqi's names
        with self.lock:
            self.calls.append(("setAngles", time.monotonic(), list(names), list(angles), fraction))
            self.angles.update(zip(names, angles))

    def getAngles(self, names, use_sensors):  # noqa: N802
        while self.hang.is_set():
            time.sleep(0.01)
        with self.lock:
            return [float(self.angles[n]) for n in names]

    def openHand(self, name):  # noqa: N802
        self.calls.append(("openHand", time.monotonic(), name))

    def closeHand(self, name):  # noqa: N802
        self.calls.append(("closeHand", time.monotonic(), name))

    def setStiffnesses(self, names, stiffnesses):  # noqa: N802
        self.calls.append(("setStiffnesses", time.monotonic(), list(names), stiffnesses))

    def commands(self):
        with self.lock:
            return [c for c in self.calls if c[0] == "setAngles"]

    def moves(self):
        return [c for c in self.calls if c[0] != "getAngles"]


class LoopbackNao:
    """A standalone libqi service directory on 127.0.0.1 serving a :class:`FakeMotion`."""

    def __init__(self) -> None:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self.url = f"tcp://127.0.0.1:{self.port}"
        self.session = None
        self.motion = FakeMotion()
        self.start()

    def start(self) -> None:
        if self.session is None:
            self.session = qi.Session()
            self.session.listenStandalone(self.url)
        self.service_id = self.session.registerService("ALMotion", self.motion)

    def kill(self, how: str = "close") -> None:
        """Kill the whole service directory ("close") or only the ALMotion service ("unregister")."""
        if how == "unregister":
            self.session.unregisterService(self.service_id)
            return
        self.session.close()
        self.session = None

    def stop(self) -> None:
        self.motion.hang.clear()
        if self.session is not None:
            self.kill()


@pytest.fixture
def nao():
    server = LoopbackNao()
    yield server
    server.stop()


@pytest.fixture
def make(nao):
    made = []

    def factory(**options) -> NaoqiBackend:
        backend = connect(nao.url, timeout=3.0, **options)
        made.append(backend)
        assert backend.status.connected, backend.status
        return backend

    yield factory
    for backend in made:
        backend.close()


def arm_targets(q) -> dict[str, float]:
    return {name: float(q[ROBOT.joint_names.index(name)]) for name in LIMITS.names}


def clamp(targets):
    return {name: LIMITS.clamp(name, angle) for name, angle in targets.items()}


def test_connects_measures_and_reports_latency(nao, make):
    backend = make()
    assert isinstance(backend, NaoqiBackend) and backend.url == nao.url
    assert wait_for(lambda: backend.status.latency is not None, 1.0) is not None
    assert 0.0 < backend.status.latency < 0.1
    nao.motion.angles["LShoulderPitch"] = 0.9  # the robot moved by itself
    assert wait_for(lambda: backend.measured().get("LShoulderPitch") == 0.9, 1.0) is not None


def test_nothing_is_sent_before_arming(nao, make):
    backend = make()
    target = ROBOT.solve_ik("left", ROBOT.hand_position("left", ROBOT.neutral()) + [0.02, 0.0, 0.02])
    assert not backend.send(arm_targets(target.q)).accepted
    assert not backend.open_hand("left") and not backend.close_hand("right")
    assert not backend.stiffen() and not backend.relax()
    time.sleep(0.4)  # heartbeats go on (getAngles), nothing else
    assert nao.motion.moves() == []
    assert backend.status.dropped == 5 and backend.status.sent == 0


def test_commands_received_equal_the_ik_targets_clamped(nao, make):
    backend = make(speed_fraction=0.5, max_jump=1.0)
    backend.arm()
    target = ROBOT.solve_ik("left", ROBOT.hand_position("left", ROBOT.neutral()) + [0.03, -0.01, 0.04])
    assert target.reached
    goal = arm_targets(target.q)
    goal["RShoulderRoll"] = 0.5  # beyond its upper limit 0.314159
    goal["RElbowRoll"] = 1.6  # beyond 1.54462
    expected = clamp(goal)
    assert expected["RShoulderRoll"] == 0.314159 and expected["RElbowRoll"] == 1.54462
    decision = backend.send(goal)
    assert decision.accepted and set(decision.clamped) == {"RShoulderRoll", "RElbowRoll"}
    assert wait_for(lambda: nao.motion.angles == expected, 2.0) is not None, (nao.motion.angles, expected)
    commands = nao.motion.commands()
    assert commands
    for _, _, names, angles, fraction in commands:
        assert fraction == 0.5
        for name, angle in zip(names, angles):
            i = LIMITS.names.index(name)
            assert LIMITS.lower[i] <= angle <= LIMITS.upper[i]
    last = {}
    for _, _, names, angles, _ in commands:
        last.update(zip(names, angles))
    assert last == expected  # bit for bit over the wire
    assert backend.status.sent == len(commands)


def test_rate_limits_hold_over_a_fast_drag(nao, make):
    fraction = 0.05
    backend = make(speed_fraction=fraction)
    backend.arm()
    # A drag: the hand moves 12 cm in 0.3 s (IK warm-started along the path), goals at 50 Hz.
    q = ROBOT.neutral()
    start = ROBOT.hand_position("left", q)
    path = start + np.linspace(0.0, 1.0, 16)[:, None] * np.array([0.06, -0.02, 0.10])
    goals = []
    for point in path:
        q = ROBOT.solve_ik("left", point, q).q
        goals.append(arm_targets(q))
    t0 = time.monotonic()
    for goal in goals:
        assert backend.send(goal).accepted
        time.sleep(0.02)
    drag_time = time.monotonic() - t0
    assert wait_for(lambda: nao.motion.angles == clamp(goals[-1]), 5.0) is not None
    commands = nao.motion.commands()
    # Per-joint speed implied by the received commands and their arrival times, over windows >= 0.1 s
    # (arrival jitter makes single 20 ms intervals noisy).
    track = {name: [] for name in LIMITS.names}
    state = {name: NEUTRAL[name] for name in LIMITS.names}
    for _, t, names, angles, _ in commands:
        state.update(zip(names, angles))
        for name in LIMITS.names:
            track[name].append((t, state[name]))
    worst = 0.0
    for name, samples in track.items():
        vmax = LIMITS.velocity[LIMITS.names.index(name)]
        times = np.array([t for t, _ in samples])
        angles = np.array([a for _, a in samples])
        for i in range(len(times)):
            j = np.searchsorted(times, times[i] + 0.1)
            if j < len(times):
                speed = abs(angles[j] - angles[i]) / (times[j] - times[i])
                worst = max(worst, speed / vmax)
        steps = np.abs(np.diff(angles))
        assert np.all(steps <= fraction * vmax * backend.filter.max_dt + 1e-12)
    total = max(abs(goals[-1][n] - NEUTRAL[n]) / (fraction * LIMITS.velocity[LIMITS.names.index(n)])
                for n in LIMITS.names)
    print(f"\ndrag {drag_time:.2f} s needs {total:.2f} s at {fraction} vmax; "
          f"max measured speed {worst:.3f} vmax (limit {fraction}) over {len(commands)} commands")
    assert total > drag_time  # the drag really was too fast for the limit
    assert worst <= fraction * 1.1


@pytest.mark.parametrize("how", ["close", "unregister"])
def test_a_killed_service_is_detected_and_reconnected(nao, make, how):
    backend = make(backoff_initial=0.1, backoff_max=0.4)
    backend.arm()
    t_kill = time.monotonic()
    nao.kill(how)
    detected = wait_for(lambda: backend.status.state is ConnectionState.LOST, 1.0)
    assert detected is not None, backend.status
    assert not backend.armed and backend.status.last_error  # the loss, then the refused retries
    assert backend.status.lost_at - t_kill < 1.0
    assert backend.send({"LShoulderPitch": 1.3}).reason == "dropped: disarmed"
    time.sleep(0.5)  # a few failed attempts with back-off
    assert backend.status.state is ConnectionState.LOST
    nao.start()
    reconnected = wait_for(lambda: backend.status.connected, 3.0)
    assert reconnected is not None, backend.status
    assert backend.status.reconnects == 1 and not backend.armed  # re-arming is the user's call
    print(f"\n{how}: killed service detected in {detected * 1000:.0f} ms; reconnected {reconnected * 1000:.0f} ms "
          "after the restart")
    assert nao.motion.moves() == []
    backend.arm()
    assert backend.send({"LShoulderPitch": 1.3}).accepted
    assert wait_for(lambda: nao.motion.angles["LShoulderPitch"] == 1.3, 2.0) is not None


def test_a_hung_robot_is_detected_within_a_second(nao, make):
    backend = make(backoff_initial=0.1, backoff_max=0.4)
    backend.arm()
    nao.motion.hang.set()
    detected = wait_for(lambda: backend.status.state is ConnectionState.LOST, 1.0)
    assert detected is not None, backend.status
    assert not backend.armed and "timeout" in backend.status.last_error.lower()
    print(f"\nunresponsive robot detected in {detected * 1000:.0f} ms")
    nao.motion.hang.clear()
    assert wait_for(lambda: backend.status.connected, 3.0) is not None


def test_disarm_stops_commands_at_once(nao, make):
    backend = make(speed_fraction=0.05)
    backend.arm()
    # A slow move: 0.45 rad at 5 % of 8.27 rad/s takes about 1.1 s.
    assert backend.send({"LShoulderPitch": NEUTRAL["LShoulderPitch"] - 0.45}).accepted
    assert wait_for(lambda: len(nao.motion.commands()) >= 5, 1.0) is not None
    backend.disarm()
    sent = backend.status.sent
    time.sleep(0.4)
    assert len(nao.motion.commands()) == sent  # what was sent before disarm() returned, and nothing after
    assert nao.motion.angles["LShoulderPitch"] > NEUTRAL["LShoulderPitch"] - 0.4  # stopped short
    assert not backend.send({"LShoulderPitch": 1.0}).accepted
    assert not backend.open_hand("left")


def test_hands_and_stiffness_are_forwarded_when_armed(nao, make):
    backend = make()
    backend.arm()
    assert backend.open_hand("left") and backend.close_hand("right")
    assert backend.stiffen() and backend.relax()
    assert wait_for(lambda: len(nao.motion.moves()) == 4, 1.0) is not None
    assert [c[0] for c in nao.motion.moves()] == ["openHand", "closeHand", "setStiffnesses", "setStiffnesses"]
    assert nao.motion.moves()[0][2] == "LHand" and nao.motion.moves()[1][2] == "RHand"
    assert nao.motion.moves()[2][2:] == (["LArm", "RArm"], 1.0)
    assert nao.motion.moves()[3][2:] == (["LArm", "RArm"], 0.0)
    with pytest.raises(ValueError):
        backend.open_hand("middle")


def test_playback_over_the_protocol_matches_the_dry_run_end(nao, make):
    trajectory = ROBOT.track("left", ROBOT.hand_position("left", ROBOT.neutral()) +
                             np.linspace(0, 1, 20)[:, None] * np.array([0.03, 0.0, 0.05]))
    loaded = load_trajectory(trajectory.to_dict())
    backend = make(speed_fraction=0.5)
    backend.arm()
    report = play(backend, loaded, speed=1.0)
    assert report.completed, report.summary()
    assert wait_for(lambda: all(nao.motion.angles[n] == pytest.approx(v, abs=1e-12)
                                for n, v in loaded.at(loaded.duration).items() if n in LIMITS.names), 1.0)


def test_unreachable_robot_keeps_retrying_in_the_background():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    backend = connect(f"tcp://127.0.0.1:{port}", timeout=0.3, backoff_initial=0.05, backoff_max=0.1)
    try:
        assert backend.status.state is ConnectionState.CONNECTING
        assert "refused" in backend.status.last_error.lower()
        server = qi.Session()
        server.listenStandalone(f"tcp://127.0.0.1:{port}")
        server.registerService("ALMotion", FakeMotion())
        try:
            assert wait_for(lambda: backend.status.connected, 3.0) is not None
            assert backend.status.reconnects == 0
        finally:
            server.close()
    finally:
        backend.close()
