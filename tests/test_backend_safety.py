"""The safety filter, the URL factory, the simulated backend and playback (no qi needed)."""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
import pytest

from robots.backends import (
    ARM_JOINTS,
    BackendError,
    ConnectionState,
    JointLimits,
    NaoqiUnavailable,
    SafetyFilter,
    SimulatedBackend,
    dry_run,
    load_trajectory,
    make_backend,
    parse_robot_url,
    play,
)
from tests import waiting

LIMITS = JointLimits.nao()
NEUTRAL = {"LShoulderPitch": 1.4, "LShoulderRoll": 0.25, "LElbowYaw": -1.2, "LElbowRoll": -0.8, "LWristYaw": 0.0,
           "LHand": 0.3, "RShoulderPitch": 1.4, "RShoulderRoll": -0.25, "RElbowYaw": 1.2, "RElbowRoll": 0.8,
           "RWristYaw": 0.0, "RHand": 0.3}


def wait_for(predicate, timeout: float = 10.0) -> bool:
    return waiting.wait_for(predicate, timeout) is not None


# Limits

def test_nao_limits_match_the_published_figures():
    i = LIMITS.names.index("LElbowRoll")
    assert LIMITS.lower[i] == -1.54462 and LIMITS.upper[i] == -0.0349066 and LIMITS.velocity[i] == 7.19407
    assert LIMITS.names == ARM_JOINTS


def test_limits_from_the_robot_model_agree():
    import robots

    from_robot = JointLimits.from_robot(robots.load_nao())
    assert from_robot.names == LIMITS.names
    np.testing.assert_allclose(from_robot.lower, LIMITS.lower, atol=1e-6)
    np.testing.assert_allclose(from_robot.upper, LIMITS.upper, atol=1e-6)
    np.testing.assert_allclose(from_robot.velocity, LIMITS.velocity, atol=1e-6)


def test_bad_limits_and_options_are_rejected():
    with pytest.raises(ValueError, match="velocity"):
        JointLimits(("a",), (0.0,), (1.0,), (0.0,))
    with pytest.raises(ValueError, match="not NAO joints"):
        JointLimits.nao(["LShoulderPitch", "Nose"])
    for kwargs in ({"speed_fraction": 0.0}, {"speed_fraction": 1.5}, {"max_jump": -1}, {"max_dt": 0}):
        with pytest.raises(ValueError):
            SafetyFilter(LIMITS, **kwargs)


# The filter

def fresh(speed_fraction=0.5, max_jump=0.5) -> SafetyFilter:
    safety = SafetyFilter(LIMITS, speed_fraction=speed_fraction, max_jump=max_jump)
    safety.reset(NEUTRAL)
    return safety


def test_goals_are_clamped_to_the_joint_limits():
    safety = fresh(max_jump=2.0)
    decision = safety.accept({"LElbowRoll": 0.2, "RShoulderRoll": -1.6, "LHand": 0.5})
    assert decision.accepted
    assert decision.goal == {"LElbowRoll": -0.0349066, "RShoulderRoll": -1.32645, "LHand": 0.5}
    assert decision.clamped == {"LElbowRoll": (0.2, -0.0349066), "RShoulderRoll": (-1.6, -1.32645)}
    for _ in range(200):
        safety.step(0.05)
    assert safety.settled
    assert safety.position["LElbowRoll"] == -0.0349066


def test_a_jump_above_the_threshold_is_refused_and_nothing_changes():
    safety = fresh(max_jump=0.5)
    decision = safety.accept({"LShoulderPitch": 1.4 - 0.6, "LElbowRoll": -0.7})
    assert not decision.accepted
    assert "LShoulderPitch" in decision.reason and "0.600" in decision.reason
    assert safety.goal == {} and safety.step(0.1) == {}
    # The clamped value is what counts: LElbowRoll -0.8 -> +1 clamps to -0.0349 (a 0.765 jump).
    assert not safety.accept({"LElbowRoll": 1.0}).accepted
    assert safety.accept({"LShoulderPitch": 1.0}).accepted
    # Jumps are measured from the previous goal, not from the lagging command.
    assert safety.accept({"LShoulderPitch": 0.6}).accepted
    assert not safety.accept({"LShoulderPitch": 0.0}).accepted


def test_non_finite_unknown_and_empty_goals():
    safety = fresh()
    assert not safety.accept({"LShoulderPitch": math.nan}).accepted
    assert not safety.accept({"LShoulderPitch": "x"}).accepted
    decision = safety.accept({"LKneePitch": 1.0, "LShoulderPitch": 1.3})
    assert decision.accepted and decision.ignored == ("LKneePitch",)
    assert not safety.accept({"LKneePitch": 1.0}).accepted
    with pytest.raises(ValueError, match="missing"):
        SafetyFilter(LIMITS).reset({"LShoulderPitch": 0.0})
    assert not SafetyFilter(LIMITS).accept({"LShoulderPitch": 0.0}).accepted


def test_steps_never_exceed_the_speed_fraction_of_the_velocity_limit():
    safety = fresh(speed_fraction=0.3, max_jump=1.0)
    safety.accept({"LShoulderPitch": 0.5, "LWristYaw": 0.9, "RElbowRoll": 1.5})
    previous = safety.position
    for dt in [0.02] * 20 + [0.5, 0.0, -1.0, 0.013] + [0.02] * 200:
        command = safety.step(dt)
        credited = min(max(dt, 0.0), safety.max_dt)
        for name, angle in command.items():
            assert abs(angle - previous[name]) <= safety.max_speed(name) * credited + 1e-12
        previous = safety.position
    assert safety.settled
    assert safety.position["LShoulderPitch"] == 0.5 and safety.position["LWristYaw"] == 0.9


def test_hold_takes_a_joint_out_of_the_goal():
    safety = fresh()
    safety.accept({"LHand": 0.6, "LShoulderPitch": 1.3})
    safety.hold("LHand", 1.0)
    assert "LHand" not in safety.goal and safety.position["LHand"] == 1.0


# URLs and the factory

@pytest.mark.parametrize("url, expected", [
    ("tcp://nao.local:9559", "tcp://nao.local:9559"),
    ("tcp://192.168.1.12", "tcp://192.168.1.12:9559"),
    ("nao.local", "tcp://nao.local:9559"),
    ("10.0.0.2:9000", "tcp://10.0.0.2:9000"),
    ("tcps://nao.local:9503", "tcps://nao.local:9503"),
    ("TCP://[::1]:9559", "tcp://[::1]:9559"),
])
def test_robot_urls(url, expected):
    assert parse_robot_url(url) == expected


@pytest.mark.parametrize("url", ["", "   ", "http://nao.local:9559", "tcp://nao.local:99999", "tcp://:9559",
                                 "tcp://nao.local:port", "tcp://nao local:9559", "tcp://a/b/c", "tcp://u@h:1"])
def test_malformed_robot_urls_are_refused_clearly(url):
    with pytest.raises(ValueError, match="tcp://HOST:9559"):
        make_backend(url)


def test_without_qi_the_naoqi_backend_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "qi", None)  # import qi -> ImportError
    with pytest.raises(NaoqiUnavailable, match=r"pip install 'knotfield\[nao\]'"):
        make_backend("tcp://nao.local:9559")
    assert isinstance(make_backend(None), SimulatedBackend)
    assert isinstance(make_backend("sim"), SimulatedBackend)


# The simulated backend

def test_simulated_backend_moves_only_when_armed_and_within_the_rate_limit():
    backend = SimulatedBackend(start=NEUTRAL, speed_fraction=0.5)
    with backend:
        assert backend.status.state is ConnectionState.CONNECTED and not backend.armed
        assert backend.send({"LShoulderPitch": 1.2}).reason == "dropped: disarmed"
        assert not backend.open_hand("left") and not backend.stiffen()
        time.sleep(0.1)
        assert backend.transmitted == [] and backend.status.dropped == 3
        backend.arm()
        assert backend.send({"LShoulderPitch": 1.2, "LElbowRoll": 5.0}).accepted is False  # clamp -> 0.77 jump
        assert backend.status.refused == 1 and "LElbowRoll" in backend.status.last_refusal
        assert backend.send({"LShoulderPitch": 1.2, "LElbowRoll": -0.5}).accepted
        assert wait_for(lambda: backend.measured()["LShoulderPitch"] == 1.2 and
                        backend.measured()["LElbowRoll"] == -0.5)
        # The rate limit, command by command: no joint moves more than fraction x vmax x max_dt per
        # command, so the 0.3 rad of LElbowRoll took at least that many commands.
        state = dict(NEUTRAL)
        for command in backend.transmitted:
            for name, angle in command.items():
                vmax = LIMITS.velocity[LIMITS.names.index(name)]
                assert abs(angle - state[name]) <= 0.5 * vmax * backend.filter.max_dt + 1e-12
                state[name] = angle
        steps = [c for c in backend.transmitted if "LElbowRoll" in c]
        elbow = LIMITS.velocity[LIMITS.names.index("LElbowRoll")]
        assert len(steps) >= math.ceil(0.3 / (0.5 * elbow * backend.filter.max_dt))
        assert backend.open_hand("left") and backend.measured()["LHand"] == 1.0
        assert backend.relax() and backend.stiffness == 0.0
        backend.disarm()
        n = len(backend.transmitted)
        backend.send({"LShoulderPitch": 1.0})
        time.sleep(0.1)
        assert len(backend.transmitted) == n
    assert backend.status.state is ConnectionState.DISCONNECTED
    with pytest.raises(BackendError):
        backend.arm()


# Playback

def joint_trajectory(speed_fraction: float = 0.2):
    import robots

    robot = robots.load_nao()
    q0 = robot.neutral()
    start = robot.hand_position("left", q0)
    path = start + np.linspace(0.0, 1.0, 40)[:, None] * np.array([0.04, 0.0, 0.06])
    return robot, robot.track("left", path, q0, speed_fraction=speed_fraction)


def app_export(trajectory) -> dict:
    """The shape of the app's knotfield.trajectory export (only what playback reads)."""
    return {"format": "knotfield.trajectory", "version": 1, "arms": [{
        "side": trajectory.side, "joint_names": list(trajectory.joint_names),
        "samples": [{"t": float(t), "q": list(map(float, q)), "hand": [0, 0, 0], "B": 0.0, "reached": True}
                    for t, q in zip(trajectory.times, trajectory.positions)],
    }]}


def test_the_export_formats_load_to_the_same_trajectory(tmp_path):
    _, trajectory = joint_trajectory()
    a = load_trajectory(trajectory.to_dict())
    b = load_trajectory(json.dumps(app_export(trajectory)))
    path = tmp_path / "t.json"
    path.write_text(json.dumps({"joint_names": list(trajectory.joint_names), "frames": [
        {"time": float(t), "angles": dict(zip(trajectory.joint_names, map(float, q)))}
        for t, q in zip(trajectory.times, trajectory.positions)]}))
    c = load_trajectory(path)
    for other in (b, c):
        assert other.joint_names == a.joint_names
        np.testing.assert_array_equal(other.times, a.times)
        np.testing.assert_array_equal(other.positions, a.positions)
    for bad in ({}, {"joint_names": ["a"], "times": [0, 1], "positions": [[0]]}, "[1, 2]", "{no json",
                {"joint_names": ["a"], "samples": [{"t": 0}]}, {"joint_names": ["a"], "times": [1, 0],
                                                                 "positions": [[0], [1]]}):
        with pytest.raises(ValueError):
            load_trajectory(bad)


def test_two_arm_exports_play_both_arms_at_once():
    _, left = joint_trajectory()
    doc = app_export(left)
    right = dict(doc["arms"][0], side="right")
    doc["arms"].append(right)
    merged = load_trajectory(doc)
    assert all(n.startswith(("L", "R")) for n in merged.joint_names)
    assert "LShoulderPitch" in merged.joint_names and "RShoulderPitch" in merged.joint_names


def test_dry_run_reports_what_would_be_sent_within_the_limits():
    robot, trajectory = joint_trajectory(speed_fraction=1.0)  # timed for the full velocity limits
    loaded = load_trajectory(trajectory.to_dict())
    report = dry_run(loaded, speed=1.0, speed_fraction=0.25, rate_hz=50.0)
    assert report.dry_run and report.completed and report.commands
    assert "LKneePitch" in report.ignored and report.max_lag > 0  # 4x too fast: it lags
    times = [t for t, _ in report.commands]
    assert times == sorted(times)
    previous = dict(zip(robot.joint_names, trajectory.positions[0]))
    previous_t = 0.0
    for t, command in report.commands:
        for name, angle in command.items():
            vmax = LIMITS.velocity[LIMITS.names.index(name)]
            assert abs(angle - previous[name]) <= 0.25 * vmax * (t - previous_t) + 1e-9
            assert LIMITS.lower[LIMITS.names.index(name)] <= angle <= LIMITS.upper[LIMITS.names.index(name)]
            previous[name] = angle
        previous_t = t
    last = report.commands[-1][1]
    for name in last:
        assert last[name] == pytest.approx(trajectory.positions[-1][robot.joint_names.index(name)], abs=1e-12)
    assert "would send" in report.summary()


def test_dry_run_refuses_a_start_far_from_the_robot_unless_approaching():
    _, trajectory = joint_trajectory()
    loaded = load_trajectory(trajectory.to_dict())
    far = dict(NEUTRAL, LShoulderPitch=0.0)
    refused = dry_run(loaded, start=far)
    assert not refused.completed and "LShoulderPitch" in refused.stopped and not refused.commands
    approached = dry_run(loaded, start=far, approach=True)
    assert approached.completed and approached.commands[0][1]["LShoulderPitch"] < 0.1


def test_play_on_the_simulated_robot_needs_arming_and_reaches_the_end():
    _, trajectory = joint_trajectory()
    loaded = load_trajectory(trajectory.to_dict())
    backend = SimulatedBackend(start=loaded.at(0.0), speed_fraction=0.5)
    with backend:
        with pytest.raises(BackendError, match="arm"):
            play(backend, loaded)
        backend.arm()
        report = play(backend, loaded, speed=2.0)
        assert report.completed, report.summary()
        for j, name in enumerate(loaded.joint_names):
            if name in backend.joint_names:
                assert backend.measured()[name] == pytest.approx(loaded.positions[-1, j], abs=1e-12)
        with pytest.raises(ValueError):
            play(backend, loaded, speed=0.0)


def test_hands_may_open_and_close_at_once_and_move_to_skips_the_jump_check():
    safety = fresh(max_jump=0.5)
    assert safety.accept({"LHand": 1.0, "RHand": 0.0}).accepted  # 0.3 -> 1.0 / 0.0
    assert not safety.accept({"LShoulderPitch": 0.0}).accepted
    assert safety.accept({"LShoulderPitch": 0.0}, allow_jump=True).accepted
    command = safety.step(0.02)
    assert 1.4 - command["LShoulderPitch"] == pytest.approx(safety.max_speed("LShoulderPitch") * 0.02)
    safety.speed_fraction = 0.1
    assert safety.max_speed("LShoulderPitch") == pytest.approx(0.1 * 8.26797)
    with pytest.raises(ValueError):
        safety.speed_fraction = 0.0


def test_a_real_knotting_export_plays_through_the_dry_run(tmp_path):
    """``knotfield tie --export`` output is a playable trajectory (issue: app or knotting export)."""
    from robots.knotting import tie

    result = tie("0_1")
    path = tmp_path / "unknot.json"
    path.write_text(json.dumps(result.export()))
    loaded = load_trajectory(path)
    exported = result.export()["joint_trajectory"]
    assert loaded.joint_names == tuple(exported["joint_names"])
    np.testing.assert_allclose(loaded.positions, exported["angles"])
    report = dry_run(loaded, speed=1.0, speed_fraction=1.0, rate_hz=50.0)
    assert report.completed and report.commands
    with pytest.raises(ValueError, match="joint_trajectory"):
        load_trajectory({"knot": "3_1", "joint_trajectory": {"joint_names": ["a"]}})


def test_trajectory_times_are_bounded_and_duplicates_interpolate():
    from robots.backends.playback import MAX_DURATION, Trajectory

    for times in ([0.0, MAX_DURATION + 1], [-0.5, 1.0], [0.0, 1e308]):
        with pytest.raises(ValueError, match=r"must lie in \[0, 1800\] s"):
            Trajectory(("LShoulderPitch",), times, [[1.0], [1.2]])
    # Equal stamps (a hold, or a jump at one instant): interpolation takes the later row after the stamp.
    t = Trajectory(("LShoulderPitch",), [0.0, 0.0, 1.0, 1.0, 2.0], [[0.0], [0.1], [0.2], [0.5], [0.7]])
    assert t.at(-1.0)["LShoulderPitch"] == 0.0 and t.at(0.0)["LShoulderPitch"] == pytest.approx(0.1)
    assert t.at(0.5)["LShoulderPitch"] == pytest.approx(0.15) and t.at(1.5)["LShoulderPitch"] == pytest.approx(0.6)
    assert t.at(9.0)["LShoulderPitch"] == 0.7
    flat = Trajectory(("LShoulderPitch",), [3.0, 3.0, 3.0], [[0.0], [0.1], [0.2]])  # all stamps equal
    assert flat.at(3.0)["LShoulderPitch"] == 0.2 and flat.duration == 3.0


def test_the_longest_accepted_dry_run_is_bounded_work():
    """Two points 30 minutes apart: a step per stream tick, never more (no runaway loop)."""
    from robots.backends.playback import MAX_DURATION, Trajectory

    start = NEUTRAL["LShoulderPitch"]
    t = Trajectory(("LShoulderPitch",), [0.0, MAX_DURATION], [[start], [start - 0.4]])
    report = dry_run(t, speed=1.0, rate_hz=50.0, start=NEUTRAL)
    assert report.completed and len(report.commands) <= MAX_DURATION * 50 + 1
    assert report.commands[-1][1]["LShoulderPitch"] == pytest.approx(start - 0.4)
