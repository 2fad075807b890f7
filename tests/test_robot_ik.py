"""Arm IK, hand tracking, timing and reachability of our NAO."""

from __future__ import annotations

import math

import numpy as np
import pytest

import robots
from robots import BasePose, assign_sides, front_loop, load_nao, reaching_sides
from robots.ik.limits import JointLimits

TOLERANCE = 1e-4  # [m] "reached" in the issue: 0.1 mm


@pytest.fixture(scope="module")
def nao():
    return load_nao()


def arm_index(nao, side):
    return np.array([nao.joint_names.index(name) for name in nao.arm_joint_names(side)])


def random_arm_configurations(nao, side, count, seed):
    rng = np.random.default_rng(seed)
    index = arm_index(nao, side)
    q = np.repeat(nao.neutral()[None, :], count, axis=0)
    q[:, index] = rng.uniform(nao.limits[index, 0], nao.limits[index, 1], size=(count, len(index)))
    return q


def assert_within_limits(nao, q):
    assert np.all(q >= nao.limits[:, 0]) and np.all(q <= nao.limits[:, 1])


def test_arm_joints_are_the_five_published_ones(nao):
    assert nao.arm_joint_names("left") == ("LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll", "LWristYaw")
    assert nao.arm_joint_names("right")[0] == "RShoulderPitch"


def test_reaches_random_reachable_targets_from_neutral(nao):
    reached = 0
    for side, seed in (("left", 10), ("right", 11)):
        for q_true in random_arm_configurations(nao, side, 500, seed):
            target = nao.hand_position(side, q_true)
            result = nao.solve_ik(side, target)
            assert_within_limits(nao, result.q)
            error = np.linalg.norm(nao.hand_position(side, result.q) - target)
            assert result.error == pytest.approx(error, abs=1e-12)
            assert result.reached == (error <= TOLERANCE)
            reached += result.reached
    assert reached / 1000 >= 0.995


def test_targets_on_the_workspace_boundary_are_reached_with_the_limits_held_exactly(nao):
    # Hand positions with one or two joints exactly at a limit: the solution must press those
    # joints against their limits (the active set) without ever stepping past them.
    rng = np.random.default_rng(15)
    reached = 0
    for k in range(200):
        side = ("left", "right")[k % 2]
        index = arm_index(nao, side)
        q_true = random_arm_configurations(nao, side, 1, 100 + k)[0]
        for joint in rng.choice(index, size=1 + k % 2, replace=False):
            q_true[joint] = nao.limits[joint, rng.integers(2)]
        result = nao.solve_ik(side, nao.hand_position(side, q_true))
        assert_within_limits(nao, result.q)
        reached += result.reached
    assert reached / 200 >= 0.99


def test_frame_jacobians_from_pinocchio_match_finite_differences(nao):
    from robots.ik import PointingTask

    rng = np.random.default_rng(16)
    for side in ("left", "right"):
        solver = nao.arm_solver(side)
        data = solver.arm.new_data()
        for _ in range(20):
            q = solver.limits.interior(rng.uniform(0.05, 0.95, 5))
            hand = solver.arm.hand_state(q, data)
            position = hand.position.copy()
            direction = hand.direction.copy()
            pointing = PointingTask.jacobian(hand)
            for i in range(5):
                dq = np.zeros(5)
                dq[i] = 1e-7
                moved_position, moved_direction = solver.hand_pose(q + dq)
                np.testing.assert_allclose((moved_position - position) / 1e-7, hand.jacobian[:3, i], atol=1e-6)
                np.testing.assert_allclose((moved_direction - direction) / 1e-7, pointing[:, i], atol=1e-6)


def test_solves_from_several_threads_agree_with_serial_ones(nao):
    from concurrent.futures import ThreadPoolExecutor

    targets = [nao.hand_position("left", q) for q in random_arm_configurations(nao, "left", 40, 17)]
    serial = [nao.solve_ik("left", t).q for t in targets]
    with ThreadPoolExecutor(4) as pool:
        threaded = list(pool.map(lambda t: nao.solve_ik("left", t).q, targets))
    np.testing.assert_array_equal(np.array(threaded), np.array(serial))


def test_only_the_solved_arm_moves(nao):
    q0 = nao.neutral()
    q0[nao.joint_names.index("HeadYaw")] = 0.4
    target = nao.hand_position("right", q0) + [0.03, 0.0, 0.04]
    result = nao.solve_ik("right", target, q0=q0)
    assert result.reached
    moved = np.flatnonzero(result.q != q0)
    assert set(np.array(nao.joint_names)[moved]) <= set(nao.arm_joint_names("right"))


def test_warm_start_at_the_solution_needs_no_iteration(nao):
    q_true = random_arm_configurations(nao, "left", 1, 12)[0]
    result = nao.solve_ik("left", nao.hand_position("left", q_true), q0=q_true)
    assert result.reached and result.iterations == 0
    np.testing.assert_array_equal(result.q, q_true)


def test_unreachable_target_returns_the_closest_configuration(nao):
    shoulder = nao.frame_position("LShoulder", nao.neutral())
    direction = np.array([1.0, 0.3, 0.2]) / np.linalg.norm([1.0, 0.3, 0.2])
    target = shoulder + 0.6 * direction
    result = nao.solve_ik("left", target)
    assert not result.reached
    assert_within_limits(nao, result.q)
    assert np.all(np.isfinite(result.q))
    # The arm is 0.22 m long and can point this way: the hand gets within 0.6 - 0.21 m.
    assert result.error < 0.6 - 0.21
    for far in ([-5.0, -5.0, 5.0], [1e200, 0.0, 0.0]):
        result = nao.solve_ik("right", far)
        assert not result.reached and np.all(np.isfinite(result.q))
        assert result.error == pytest.approx(math.dist(far, nao.hand_position("right", result.q)))
        assert_within_limits(nao, result.q)


def test_follow_moves_the_arm_continuously_into_and_past_the_edge_of_its_reach(nao):
    # The knotting control tick: the hand reference moves 1.6 mm per tick (0.08 m/s at 50 Hz) along a line
    # from a reachable point to 0.3 m beyond the arm's reach; each tick is one descent from the last q.
    q = nao.neutral()
    q[nao.joint_names.index("HeadYaw")] = 0.3
    start = nao.hand_position("left", q)
    direction = np.array([1.0, 0.6, 0.1]) / np.linalg.norm([1.0, 0.6, 0.1])
    index = arm_index(nao, "left")
    errors, reached = [], []
    for k in range(1, 300):
        target = start + 0.0016 * k * direction
        result = nao.follow_ik("left", target, q, 0.02)
        assert_within_limits(nao, result.q)
        others = np.setdiff1d(np.arange(len(q)), index)
        assert np.all(result.q[others] == q[others])
        # no joint faster than its velocity limit (NAO's URDF: 7.2-24.6 rad/s for the arm)
        assert np.all(np.abs(result.q - q) <= nao.velocity_limits * 0.02 + 1e-12)
        assert result.error == pytest.approx(np.linalg.norm(nao.hand_position("left", result.q) - target), abs=1e-12)
        errors.append(result.error)
        reached.append(result.reached)
        q = result.q
    assert all(reached[:20])  # the first 3 cm are within reach
    assert not reached[-1] and errors[-1] > 0.1  # the last point is far outside it
    assert np.all(np.isfinite(errors))


def test_a_follow_tick_does_not_swing_the_hand_away_from_a_reference_it_has_nearly_reached(nao):
    # A joint stopped by its velocity limit in a tick used to be clipped alone, which bent the step that balanced
    # the posture pull against the hand's position; the next iterate then swung the hand away. Recorded in 5_2
    # trial 38 (seed 0), step 8's carry: a reference 2.9 mm away ended 7.3 mm away, tick after tick (the hand
    # went 5 cm the wrong way at up to 0.5 m/s and shook the knot loose). Steps are now scaled as a whole.
    nao.base_pose = BasePose(0.16107217923550485, -0.1683051816473776, -10.641191862520309)
    try:
        q = np.zeros(len(nao.joint_names))  # as recorded: head and legs at 0, hands half open
        q[2:8] = (-0.45884213431349585, -0.314159, -0.8212293578872523, -0.3026157886213478, -0.06872503065554676,
                  0.3)
        q[8:14] = (0.36624109604393984, 0.314159, 0.6985774109070656, 0.8679772082376348, -0.07558843708107274,
                   0.3)
        target = np.array([0.09071654683872747, -0.01443949652961382, 0.5353418104293024])
        start = float(np.linalg.norm(nao.hand_position("left", q) - target))
        result = nao.follow_ik("left", target, q, 0.02)
        assert start == pytest.approx(0.00285, abs=1e-5)
        assert result.error < 0.001
    finally:
        nao.base_pose = BasePose(0.0, 0.0, 0.0)
    # From random arm configurations toward a reference 1.6 mm away (0.08 m/s at 50 Hz) in any direction, a
    # tick may give up a little of its gain to the posture pull, never centimetres (clipped: 5 of these 600
    # ticks ended farther than they started, up to 2.5 mm).
    rng = np.random.default_rng(0)
    worse = []
    for side in ("left", "right"):
        for q in random_arm_configurations(nao, side, 300, {"left": 21, "right": 22}[side]):
            hand = nao.hand_position(side, q)
            direction = rng.normal(size=3)
            target = hand + 0.0016 * direction / np.linalg.norm(direction)
            result = nao.follow_ik(side, target, q, 0.02)
            assert result.error == pytest.approx(np.linalg.norm(nao.hand_position(side, result.q) - target),
                                                 abs=1e-12)
            if result.error > 0.0016 + 0.00025:
                worse.append(result.error)
    assert not worse, f"{len(worse)} of 600 ticks ended over 0.25 mm farther away, up to {max(worse) * 1000:.1f} mm"


def test_a_step_scaled_to_stay_inside_the_limits_keeps_its_direction():
    limits = JointLimits(np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0]))
    q = np.array([0.9, 0.0, -1.0])
    # the first joint has 0.1 rad of room: the whole step is scaled to a quarter; the third is at its limit
    # already (clamping holds it) and does not stop the others
    assert limits.fraction_inside(q, np.array([0.4, 0.2, -0.3])) == pytest.approx(0.25)
    assert limits.fraction_inside(q, np.array([-0.4, 0.2, 0.0])) == 1.0
    assert limits.fraction_inside(q, np.zeros(3)) == 1.0
    assert limits.fraction_inside(np.array([1.0, 0.0, 0.0]), np.array([0.5, 0.0, 0.0])) == 1.0


def test_follow_at_the_solution_needs_no_iteration_and_checks_its_input(nao):
    q_true = random_arm_configurations(nao, "right", 1, 13)[0]
    result = nao.follow_ik("right", nao.hand_position("right", q_true), q_true, 0.02)
    assert result.reached and result.iterations == 0
    np.testing.assert_array_equal(result.q, q_true)
    with pytest.raises(ValueError, match="target must be finite"):
        nao.follow_ik("right", [np.nan, 0.0, 0.3], q_true, 0.02)
    with pytest.raises(ValueError, match="q0 must be finite"):
        nao.follow_ik("right", [0.1, 0.0, 0.3], np.full(len(q_true), np.inf), 0.02)
    for dt in (0.0, -0.02, np.nan):
        with pytest.raises(ValueError, match="dt must be a positive number of seconds"):
            nao.follow_ik("right", [0.1, 0.0, 0.3], q_true, dt)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"target": [np.nan, 0.0, 0.3]}, "target must be finite"),
        ({"target": [0.1, 0.1]}, r"target must have shape \(3,\)"),
        ({"target": [0.1, 0.1, 0.4], "pointing": [0.0, 0.0, 0.0]}, "non-zero"),
        ({"target": [0.1, 0.1, 0.4], "pointing": [np.inf, 0.0, 0.0]}, "pointing must be finite"),
        ({"target": [0.1, 0.1, 0.4], "q0": np.full(25, np.nan)}, "q0 must be finite"),
    ],
)
def test_bad_input_is_a_value_error(nao, kwargs, message):
    with pytest.raises(ValueError, match=message):
        nao.solve_ik("left", **kwargs)


def test_unknown_side_is_a_value_error(nao):
    with pytest.raises(ValueError, match="side"):
        nao.solve_ik("middle", [0.1, 0.0, 0.4])


def test_out_of_limit_start_gives_an_in_limit_result(nao):
    q0 = np.zeros(len(nao.joint_names))  # elbow rolls outside their ranges
    result = nao.solve_ik("left", nao.hand_position("left", nao.neutral()), q0=q0)
    assert result.reached
    assert_within_limits(nao, result.q)


def test_pointing_is_followed_without_giving_up_the_position(nao):
    pointing_errors = []
    for q_true in random_arm_configurations(nao, "left", 100, 13):
        target = nao.hand_position("left", q_true)
        # The hand points along its forearm (wrist yaw turns about that axis): elbow to wrist.
        forearm = nao.frame_position("l_wrist", q_true) - nao.frame_position("LElbow", q_true)
        result = nao.solve_ik("left", target, pointing=forearm)
        assert result.reached
        assert_within_limits(nao, result.q)
        pointing_errors.append(result.pointing_error)
    assert np.median(pointing_errors) < 1e-3
    assert np.mean(np.array(pointing_errors) < 0.05) >= 0.95
    # An impossible direction (the fingers towards the chest, far in front) is only pursued.
    target = nao.hand_position("left", nao.neutral()) + [0.05, 0.0, 0.05]
    result = nao.solve_ik("left", target, pointing=[-1.0, 0.0, 0.0])
    assert result.reached and result.pointing_error > 0.5


def test_ik_in_a_moved_and_turned_base():
    nao = load_nao()
    q_true = random_arm_configurations(nao, "left", 1, 14)[0]
    at_origin = nao.solve_ik("left", nao.hand_position("left", q_true))
    nao.base_pose = BasePose(1.0, 2.0, 2.5)
    moved = nao.solve_ik("left", nao.hand_position("left", q_true))
    assert moved.reached
    np.testing.assert_allclose(moved.q, at_origin.q, atol=1e-9)


def circle_arcs(nao, radius=0.08, count=400):
    """The frontal circle, split into each hand's own side (left first), each arc in order."""
    loop = front_loop(nao, radius=radius, count=count)
    lateral = nao.to_torso(loop)[:, 1]
    left = loop[lateral >= 0.0]
    right = np.roll(loop, -int(np.argmax(lateral < 0.0)), axis=0)[: int(np.sum(lateral < 0.0))]
    return left, right


def test_full_circle_in_front_of_the_chest_tracks_with_every_point_reached(nao):
    left, right = circle_arcs(nao)
    assert len(left) + len(right) == 400
    for side, arc in (("left", left), ("right", right)):
        trajectory = nao.track(side, arc, q0=nao.neutral())
        assert trajectory.all_reached, f"{side}: {np.sum(~trajectory.reached)} points missed"
        assert_within_limits(nao, trajectory.positions)
        np.testing.assert_allclose(trajectory.hand_path, arc, atol=TOLERANCE)
        for k in (0, len(arc) // 2, len(arc) - 1):
            reached_at_k = nao.hand_position(side, trajectory.positions[k])
            np.testing.assert_allclose(reached_at_k, trajectory.hand_path[k], atol=1e-12)
        # Warm starts keep the arm on one branch: neighbouring points differ by small joint steps.
        assert np.max(np.abs(np.diff(trajectory.positions, axis=0))) < 0.1


def test_track_timing_respects_every_velocity_limit(nao):
    left, _ = circle_arcs(nao, count=120)
    q0 = nao.neutral()
    trajectory = nao.track("left", left, q0=q0)
    steps = np.abs(np.diff(np.vstack([q0, trajectory.positions]), axis=0))
    durations = np.diff(np.concatenate([[0.0], trajectory.times]))
    assert np.all(durations >= 0.0) and np.all(durations > 0.0)
    speeds = steps / durations[:, None]
    assert np.all(speeds <= nao.velocity_limits * (1 + 1e-9))
    # Each segment is as short as the limits allow: its slowest joint runs at its limit.
    np.testing.assert_allclose(np.max(speeds / nao.velocity_limits, axis=1), 1.0)
    slower = nao.track("left", left, q0=q0, speed_fraction=0.25)
    np.testing.assert_allclose(slower.times, 4.0 * trajectory.times)
    with pytest.raises(ValueError, match="speed_fraction"):
        nao.track("left", left, q0=q0, speed_fraction=1.5)


def test_track_reports_unreachable_points(nao):
    start = nao.hand_position("left", nao.neutral())
    path = start + np.linspace(0.0, 1.0, 50)[:, None] * np.array([0.4, 0.0, 0.0])  # leaves the workspace
    trajectory = nao.track("left", path)
    assert trajectory.reached[0] and not trajectory.reached[-1]
    assert np.all(np.diff(trajectory.reached.astype(int)) <= 0)  # once out of reach, it stays out
    assert_within_limits(nao, trajectory.positions)
    # Out of reach, the hand still gets as close as a 0.22 m arm can.
    shoulder = nao.frame_position("LShoulder", nao.neutral())
    gaps = np.linalg.norm(trajectory.hand_path - path, axis=1)
    assert np.all(gaps <= np.maximum(np.linalg.norm(path - shoulder, axis=1) - 0.21, TOLERANCE))
    with pytest.raises(ValueError, match="path must be finite"):
        nao.track("left", np.full((3, 3), np.nan))


def test_reachability_both_hands_share_only_a_thin_slab(nao):
    centre = nao.to_world(robots.reachability.FRONT_LOOP_CENTRE)
    assert reaching_sides(nao, centre) == ("left", "right")
    assert reaching_sides(nao, centre + [0.0, 0.08, 0.0]) == ("left",)
    assert reaching_sides(nao, centre + [0.0, -0.08, 0.0]) == ("right",)
    assert reaching_sides(nao, centre + [1.0, 0.0, 0.0]) == ()
    # Across the chest, both hands reach only where |y| <= 0.035 (ShoulderRoll stops 18 deg inward).
    lateral = np.linspace(-0.08, 0.08, 33)
    points = nao.to_world(np.column_stack([np.full(33, 0.14), lateral, np.full(33, 0.095)]))
    mask = robots.reach_mask(nao, points)
    both = lateral[mask.all(axis=1)]
    assert both.size > 0 and np.max(np.abs(both)) <= 0.04
    assert np.all(mask.any(axis=1))


def test_assign_sides_gives_each_hand_its_own_side_of_the_loop():
    nao = load_nao()
    nao.base_pose = BasePose(0.3, -0.1, math.pi / 3)
    loop = front_loop(nao, radius=0.08, count=40)
    sides = assign_sides(nao, loop)
    lateral = nao.to_torso(loop)[:, 1]
    assert all(side == ("left" if y >= 0 else "right") for side, y in zip(sides, lateral))
    assert assign_sides(nao, [nao.to_world([1.0, 0.0, 0.0])]) == [None]
