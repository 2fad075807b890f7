"""The NAOqi backend against a real libqi service on loopback.

Each test starts its own fake NAO (``tests.fake_nao`` in its own process: a
standalone libqi service directory with an ``ALMotion`` that records every
call and its arrival time); the backend connects to it over the real
protocol, directly or through :class:`tests.loopback_nao.SlowLink` (a relay
that delays every byte, as a slow network does).

Time bounds in these tests are generous (a busy 2-core machine must not trip
them); the measured figures are printed.
"""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest

qi = pytest.importorskip("qi", reason="needs the NAOqi bindings: pip install 'knotfield[nao]'")

import robots  # noqa: E402
from robots.backends import ConnectionState, JointLimits, connect, load_trajectory, play  # noqa: E402
from robots.backends.naoqi import NaoqiBackend  # noqa: E402
from tests.loopback_nao import LoopbackNao, SlowLink  # noqa: E402
from tests.waiting import wait_for  # noqa: E402

LIMITS = JointLimits.nao()
ROBOT = robots.load_nao()
NEUTRAL = ROBOT.to_cfg(ROBOT.neutral())




@pytest.fixture
def nao():
    robot = LoopbackNao()
    yield robot
    robot.stop()


@pytest.fixture
def make(nao):
    made = []

    def factory(url: str | None = None, **options) -> NaoqiBackend:
        backend = connect(url or nao.url, timeout=10.0, **options)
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
    assert wait_for(lambda: backend.status.latency is not None, 5.0) is not None
    assert 0.0 < backend.status.latency < backend.heartbeat_timeout
    print(f"\nloopback latency {backend.status.latency * 1e3:.2f} ms, heartbeat timeout {backend.heartbeat_timeout} s")
    nao.ask("set", angles={"LShoulderPitch": 0.9})  # the robot moved by itself
    assert wait_for(lambda: backend.measured().get("LShoulderPitch") == 0.9, 5.0) is not None


def test_nothing_is_sent_before_arming(nao, make):
    backend = make()
    target = ROBOT.solve_ik("left", ROBOT.hand_position("left", ROBOT.neutral()) + [0.02, 0.0, 0.02])
    assert not backend.send(arm_targets(target.q)).accepted
    assert not backend.open_hand("left") and not backend.close_hand("right")
    assert not backend.stiffen() and not backend.relax()
    time.sleep(0.4)  # heartbeats go on (getAngles), nothing else
    assert nao.moves() == []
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
    assert wait_for(lambda: nao.angles() == expected, 10.0) is not None, (nao.angles(), expected)
    commands = nao.commands()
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
    assert wait_for(lambda: nao.angles() == clamp(goals[-1]), 20.0) is not None
    commands = nao.commands()
    # Every single command moves each joint by at most fraction x vmax x max_dt: the speed limit,
    # whatever the timing (the filter credits at most max_dt per step).
    state = {name: NEUTRAL[name] for name in LIMITS.names}
    for _, _, names, angles, _ in commands:
        for name, angle in zip(names, angles):
            vmax = LIMITS.velocity[LIMITS.names.index(name)]
            assert abs(angle - state[name]) <= fraction * vmax * backend.filter.max_dt + 1e-12
            state[name] = angle
    total = max(abs(goals[-1][n] - NEUTRAL[n]) / (fraction * LIMITS.velocity[LIMITS.names.index(n)])
                for n in LIMITS.names)
    arrival = commands[-1][1] - commands[0][1]
    print(f"\ndrag {drag_time:.2f} s needs {total:.2f} s at {fraction} vmax; the robot got {len(commands)} "
          f"commands over {arrival:.2f} s")
    assert total > drag_time  # the drag really was too fast for the limit


@pytest.mark.parametrize("how", ["close", "unregister"])
def test_a_killed_service_is_detected_and_reconnected(nao, make, how):
    backend = make(backoff_initial=0.1, backoff_max=0.4)
    backend.arm()
    t_kill = time.monotonic()
    nao.kill(how)
    detected = wait_for(lambda: backend.status.state is ConnectionState.LOST, 10.0)
    assert detected is not None, backend.status
    assert not backend.armed and backend.status.last_error  # the loss, then the refused retries
    assert backend.status.lost_at >= t_kill
    assert backend.send({"LShoulderPitch": 1.3}).reason == "dropped: disarmed"
    time.sleep(0.5)  # a few failed attempts with back-off
    assert backend.status.state is ConnectionState.LOST
    nao.restore(how)
    reconnected = wait_for(lambda: backend.status.connected, 20.0)
    assert reconnected is not None, backend.status
    assert backend.status.reconnects == 1 and not backend.armed  # re-arming is the user's call
    print(f"\n{how}: killed service detected in {detected * 1000:.0f} ms; reconnected {reconnected * 1000:.0f} ms "
          "after the restart")
    assert nao.moves() == []
    backend.arm()
    assert backend.send({"LShoulderPitch": 1.3}).accepted
    assert wait_for(lambda: nao.angles()["LShoulderPitch"] == 1.3, 10.0) is not None


def test_a_hung_robot_is_detected(nao, make):
    backend = make(backoff_initial=0.1, backoff_max=0.4)
    backend.arm()
    nao.ask("hang_get", on=True)
    detected = wait_for(lambda: backend.status.state is ConnectionState.LOST, 10.0)
    assert detected is not None, backend.status
    assert not backend.armed and "timeout" in backend.status.last_error.lower()
    print(f"\nunresponsive robot detected in {detected * 1000:.0f} ms (timeout {backend.heartbeat_timeout} s)")
    nao.ask("hang_get", on=False)
    assert wait_for(lambda: backend.status.connected, 20.0) is not None


def test_disarm_stops_commands_at_once(nao, make):
    backend = make(speed_fraction=0.05)
    backend.arm()
    # A slow move: 0.45 rad at 5 % of 8.27 rad/s takes about 1.1 s.
    assert backend.send({"LShoulderPitch": NEUTRAL["LShoulderPitch"] - 0.45}).accepted
    assert wait_for(lambda: len(nao.commands()) >= 5, 10.0) is not None
    backend.disarm()
    t_disarm = time.monotonic()
    sent = backend.status.sent
    time.sleep(0.4)
    commands = nao.commands()
    assert len(commands) == sent and all(c[1] < t_disarm for c in commands)  # nothing after disarm()
    assert nao.angles()["LShoulderPitch"] > NEUTRAL["LShoulderPitch"] - 0.4  # stopped short
    assert not backend.send({"LShoulderPitch": 1.0}).accepted
    assert not backend.open_hand("left")


def test_a_command_issued_before_a_disarm_never_arrives_after_it_even_when_the_robot_stalls(nao, make):
    """setAngles hangs 2 s on the robot: the stream waits for it instead of queueing behind it."""
    backend = make(speed_fraction=0.25)
    backend.arm()
    nao.ask("stall_set", seconds=2.0)
    start = NEUTRAL["LShoulderPitch"]
    for i in range(1, 21):  # 20 goals over 0.4 s, each one accepted by the filter
        assert backend.send({"LShoulderPitch": start - 0.02 * i}).accepted
        time.sleep(0.02)
    backend.disarm()
    t_disarm = time.monotonic()
    time.sleep(4.5)  # the stalled call returns; anything queued would now arrive
    commands = nao.commands()
    late = [c for c in commands if c[1] > t_disarm]
    print(f"\nstalled robot: {len(commands)} command(s) received, {len(late)} after the disarm")
    assert commands and late == []
    nao.ask("stall_set", seconds=0.0)
    backend.arm()  # and the link still works afterwards
    assert backend.send({"LShoulderPitch": start - 0.05}).accepted
    assert wait_for(lambda: nao.angles()["LShoulderPitch"] == pytest.approx(start - 0.05), 20.0) is not None


@pytest.mark.parametrize("delay", [0.15, 0.3])
def test_a_slow_but_alive_robot_is_not_reported_lost(nao, make, delay):
    """Every byte delayed ``delay`` s each way: the heartbeat timeout adapts to the measured latency."""
    link = SlowLink(nao.port, delay)
    try:
        backend = make(link.url, connect_timeout=20.0)
        losses, last = 0, backend.status.state
        end = time.monotonic() + 4.0
        while time.monotonic() < end:
            state = backend.status.state
            losses += state is ConnectionState.LOST and last is not ConnectionState.LOST
            last = state
            time.sleep(0.01)
        print(f"\n{delay} s each way: latency {backend.status.latency:.2f} s, heartbeat timeout "
              f"{backend.heartbeat_timeout:.2f} s, {losses} losses in 4 s")
        assert losses == 0 and backend.status.connected and backend.status.reconnects == 0
        assert backend.status.latency >= 2 * delay
        backend.arm()
        assert backend.send({"RElbowRoll": NEUTRAL["RElbowRoll"] + 0.02}).accepted
        assert wait_for(lambda: nao.angles()["RElbowRoll"] == pytest.approx(NEUTRAL["RElbowRoll"] + 0.02), 20.0)
    finally:
        link.close()


def test_a_fixed_heartbeat_timeout_is_an_option(nao, make):
    link = SlowLink(nao.port, 0.15)
    try:
        backend = make(link.url, connect_timeout=20.0, heartbeat_timeout=0.1)  # shorter than the round trip
        assert backend.heartbeat_timeout == 0.1
        assert wait_for(lambda: backend.status.state is ConnectionState.LOST, 10.0) is not None
    finally:
        link.close()
    with pytest.raises(ValueError, match="heartbeat_timeout"):
        NaoqiBackend(nao.url, heartbeat_timeout=-1.0)


def test_hands_and_stiffness_are_forwarded_when_armed(nao, make):
    backend = make()
    backend.arm()
    assert backend.open_hand("left") and backend.close_hand("right")
    assert backend.stiffen() and backend.relax()
    assert wait_for(lambda: len(nao.moves()) == 4, 10.0) is not None
    moves = nao.moves()
    assert [c[0] for c in moves] == ["openHand", "closeHand", "setStiffnesses", "setStiffnesses"]
    assert moves[0][2] == "LHand" and moves[1][2] == "RHand"
    assert moves[2][2:] == [["LArm", "RArm"], 1.0]
    assert moves[3][2:] == [["LArm", "RArm"], 0.0]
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
    assert wait_for(lambda: all(nao.angles()[n] == pytest.approx(v, abs=1e-12)
                                for n, v in loaded.at(loaded.duration).items() if n in LIMITS.names), 10.0)


def test_unreachable_robot_keeps_retrying_in_the_background():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    backend = connect(f"tcp://127.0.0.1:{port}", timeout=0.3, backoff_initial=0.05, backoff_max=0.1)
    robot = None
    try:
        assert backend.status.state is ConnectionState.CONNECTING
        assert "refused" in backend.status.last_error.lower()
        robot = LoopbackNao(port)
        assert wait_for(lambda: backend.status.connected, 20.0) is not None
        assert backend.status.reconnects == 0
    finally:
        backend.close()
        if robot is not None:
            robot.stop()
