"""The app's state logic without a browser: a real in-process viser server,
GUI handles driven from Python (setting ``handle.value`` fires the callbacks)."""

from __future__ import annotations

import csv
import io
import json
import socket
import time
from types import SimpleNamespace

import numpy as np
import pytest

viser = pytest.importorskip("viser")
robots = pytest.importorskip("robots")

from app import export  # noqa: E402
from app.state import AppState, preset_points, validate_points  # noqa: E402
from app.viewer import App  # noqa: E402
from field import PRESETS, Loop  # noqa: E402


@pytest.fixture(scope="module")
def app():
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    application = App(server, robots.load_nao())
    assert application.worker.wait(timeout=60)
    yield application
    application.close()
    server.stop()


@pytest.fixture(autouse=True)
def _reset(app):
    """Each test starts from the default scene."""
    yield
    app.motion.stop()
    p = app.panels
    p.teleop.value = False
    p.preset.value = "circle"
    app.state.set_points(preset_points("circle", app.robot.to_world(np.array((0.14, 0.0, 0.095)))))
    for handle, value in ((p.alpha, 1.0), (p.beta, 1.0), (p.gamma, 0.005), (p.max_steps, 400), (p.n, 64),
                          (p.arm, "right"), (p.current, "forward"), (p.line_count, 32), (p.show_lines, True)):
        handle.value = value
    app.reset_pose()
    app.messages.clear()
    app.worker.wait()


def upload(app, content: bytes) -> None:
    """Fire the import button's callbacks as a browser upload would."""
    event = SimpleNamespace(client=None, client_id=None,
                            target=SimpleNamespace(value=SimpleNamespace(name="loop.json", content=content)))
    for callback in app.panels.import_loop._impl.update_cb:
        callback(event)


# ------------------------------------------------------------------ pure state
def test_presets_are_frontal_loops_in_front_of_the_chest():
    centre = np.array([0.14, 0.0, 0.43])
    for name in PRESETS:
        loop = Loop.from_control_points(preset_points(name, centre), 64)
        assert np.allclose(loop.centroid, centre, atol=0.02), name
        assert 0.05 < loop.mean_radius < 0.11, name


def test_default_loop_is_reachable_along_its_whole_length():
    robot = robots.load_nao()
    centre = robot.to_world(np.array(robots.reachability.FRONT_LOOP_CENTRE))
    loop = Loop.from_control_points(preset_points("circle", centre), 32)
    assert all(side is not None for side in robots.assign_sides(robot, loop.vertices))


@pytest.mark.parametrize("points, reason", [
    ([[0, 0, 0], [1, 0, 0]], "at least 3"),
    ([[0, 0, 0], [1, 0, 0], [float("nan"), 0, 0]], "not finite"),
    ([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0, 0]], "duplicate"),
    ([[0, 0], [1, 0], [0, 1]], "shape"),
    ([[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]], "loop"),
])
def test_validate_points_says_why(points, reason):
    with pytest.raises(ValueError, match=reason):
        validate_points(points)


def test_settings_are_clamped_and_checked():
    state = AppState()
    state.update(alpha=100.0, gamma=-1.0, n=3, max_steps=5000)
    assert (state.alpha, state.gamma, state.n, state.max_steps) == (5.0, 0.001, 8, 1000)
    with pytest.raises(ValueError):
        state.update(arm="third")
    with pytest.raises(ValueError):
        state.update(alpha=float("nan"))


def test_add_and_remove_points_keep_the_loop_valid():
    state = AppState()
    k = len(state.control_points)
    i = state.add_point()
    assert len(state.control_points) == k + 1 and state.selected == i
    state.remove_point()
    assert len(state.control_points) == k
    for _ in range(k - 3):
        state.remove_point()
    with pytest.raises(ValueError, match="at least 3"):
        state.remove_point()


# --------------------------------------------------------------------- import
@pytest.mark.parametrize("content, reason", [
    (b"x" * 1_000_001, "limit"),
    (b"\xff\xfe not text", "UTF-8"),
    (b"{not json", "not valid JSON"),
    (b'{"control_points": [[0, 0, NaN], [1, 0, 0], [0, 1, 0]]}', "NaN"),
    (b'{"control_points": [[0, 0, 0], [1, 0, 0]]}', "at least 3"),
    (b'{"control_points": [[0, 0, 0], [1, 0, 0], [1, 0, 0], [0, 1, 0]]}', "duplicate"),
    (b'{"control_points": [[0, 0], [1, 0], [0, 1]]}', "triples"),
    (b'{"points": []}', "control_points"),
    (b'"a string"', "expected"),
])
def test_parse_loop_rejects_with_a_reason(content, reason):
    with pytest.raises(ValueError, match=reason):
        export.parse_loop(content)


def test_loop_json_round_trips():
    points = preset_points("trefoil")
    parsed, n = export.parse_loop(export.loop_json(points, 96))
    assert np.allclose(parsed, points) and n == 96


# ------------------------------------------------------------- the live app
def test_default_scene_passes_through_within_reach(app):
    snapshot, solution = app.latest()
    (plan,) = solution.plans
    assert plan.side == "right" and plan.insertion.passed_through
    assert plan.reached.all()
    assert len(solution.segments) > 1000
    assert "Recompute" in app.panels.status.content and "yes" in app.panels.readout.content


@pytest.mark.parametrize("current", ["forward", "reversed"])
def test_both_arms_hand_over_from_opposite_sides_within_reach(app, current):
    app.panels.arm.value = "both"
    app.panels.current.value = current
    app.reset_pose()  # each hand waits on the side its field enters from
    app.worker.wait()
    _, solution = app.latest()
    plans = {plan.side: plan for plan in solution.plans}
    assert set(plans) == {"right", "left"}
    normal = solution.loop.plane().normal
    sides = set()
    for plan in plans.values():
        assert plan.insertion.passed_through and plan.reached.all(), plan.side
        sides.add(np.sign(np.dot(plan.insertion.path[0] - solution.loop.centroid, normal)))
    assert sides == {-1.0, 1.0}  # they start on opposite sides of the loop


def test_alpha_slider_changes_the_path(app):
    _, before = app.latest()
    app.panels.alpha.value = 3.0
    snapshot, after = app.latest()
    assert snapshot.alpha == 3.0
    assert len(before.plans[0].insertion.path) != len(after.plans[0].insertion.path) or not np.allclose(
        before.plans[0].insertion.path, after.plans[0].insertion.path)


def test_presets_n_and_points_from_the_gui(app):
    app.panels.preset.value = "double"
    snapshot, solution = app.latest()
    assert len(snapshot.control_points) == 16
    app.panels.n.value = 100
    assert app.latest()[1].loop.n == 100
    app.panels.points.value = "Add"
    assert len(app.latest()[0].control_points) == 17
    app.panels.points.value = "Remove"
    assert len(app.latest()[0].control_points) == 16
    assert len(app.scene.handles) == 16


def test_dragging_a_point_onto_another_is_rejected(app):
    before = app.state.snapshot().control_points
    app.on_point_moved(0, before[1], None)
    assert np.array_equal(app.latest()[0].control_points, before)
    assert any("coincide" in body for _, body in app.messages)
    app.on_point_moved(0, before[0] + [0.0, 0.0, 0.01], None)
    assert np.allclose(app.latest()[0].control_points[0], before[0] + [0.0, 0.0, 0.01])


def test_malformed_upload_is_reported_and_leaves_the_loop(app):
    before = app.state.snapshot().control_points
    for content in (b"{oops", b'{"control_points": [[0,0,0],[1,0,0]]}', b"x" * 2_000_000):
        upload(app, content)
        assert app.messages[-1][0] == "Not applied"
        assert np.array_equal(app.state.snapshot().control_points, before)


def test_good_upload_replaces_the_loop(app):
    points = preset_points("saddle", app.state.snapshot().control_points.mean(axis=0))
    upload(app, export.loop_json(points, 80))
    snapshot, solution = app.latest()
    assert np.allclose(snapshot.control_points, points) and solution.loop.n == 80
    assert app.panels.n.value == 80


def test_trajectory_json_is_valid_against_the_schema(app):
    jsonschema = pytest.importorskip("jsonschema")
    app.panels.arm.value = "both"
    snapshot, solution = app.latest()
    document = json.loads(export.trajectory_json(snapshot, solution))
    jsonschema.validate(document, export.TRAJECTORY_SCHEMA)
    assert [arm["side"] for arm in document["arms"]] == ["right", "left"]
    assert [arm["current_sign"] for arm in document["arms"]] == [1, -1]  # opposite sides
    arm = document["arms"][0]
    assert len(arm["samples"]) == arm["steps"] + 1
    times = [s["t"] for s in arm["samples"]]
    assert times == sorted(times)
    assert len(arm["samples"][0]["q"]) == len(arm["joint_names"])


def test_trajectory_csv_has_one_row_per_time_stamp(app):
    snapshot, solution = app.latest()
    rows = list(csv.reader(io.StringIO(export.trajectory_csv(snapshot, solution).decode())))
    assert rows[0][:7] == ["arm", "t_s", "hand_x_m", "hand_y_m", "hand_z_m", "B_T", "reached"]
    assert len(rows) - 1 == len(solution.plans[0].insertion.path)


def test_errors_in_callbacks_become_notifications(app):
    app.guarded(lambda event: app.set(arm="nowhere"))(SimpleNamespace(client=None))
    assert app.messages[-1][0] == "Not applied" and "arm" in app.messages[-1][1]
    app.worker.signal()
    assert app.worker.wait()


def test_latest_only_worker_collapses_a_burst(app):
    app.worker.wait()
    runs_before = app.panels.status.content
    start = app.state.snapshot().control_points[0]
    generations = []
    for i in range(50):
        app.state.move_point(0, start + [0.0, 0.0, 0.0002 * i])
        generations.append(app.worker.signal())
    assert app.worker.wait(generations[-1])
    assert np.allclose(app.last[0].control_points[0], start + [0.0, 0.0, 0.0098])
    assert runs_before != "" and app.worker._completed == generations[-1]


def test_play_moves_the_arm_along_the_trajectory(app):
    snapshot, solution = app.latest()
    final = solution.plans[0].trajectory.positions[-1]
    app.play(None)
    deadline = time.time() + 10
    while app.motion.mode == "play" and time.time() < deadline:
        time.sleep(0.05)
    assert app.motion.mode is None
    assert np.allclose(app.state.snapshot().q, final)


def test_live_mode_follows_the_field_and_stops_by_the_switching_rule(app):
    app.panels.wave.value = True
    app.toggle_live(None)
    assert app.motion.mode == "live"
    deadline = time.time() + 15
    while app.motion.mode == "live" and time.time() < deadline:
        time.sleep(0.05)
    assert app.motion.mode is None
    assert "passed through" in app.panels.live_readout.content
    assert app.motion.ticks_per_second() >= 30
    assert app.state.snapshot().live_loop is None  # the loop is back to its control points


def test_teleoperation_moves_the_hand_to_its_target(app):
    app.panels.teleop.value = True
    assert app.motion.mode == "teleop" and app.scene.targets["right"].visible
    q = app.state.snapshot().q
    target = app.robot.hand_position("right", q) + [0.02, 0.0, 0.02]
    app.on_target_moved("right", target)
    deadline = time.time() + 5
    while time.time() < deadline:
        if np.linalg.norm(app.robot.hand_position("right", app.state.snapshot().q) - target) < 2e-3:
            break
        time.sleep(0.05)
    assert np.linalg.norm(app.robot.hand_position("right", app.state.snapshot().q) - target) < 2e-3
    app.panels.right_hand.value = "Close"
    assert app.state.snapshot().q[app.robot.joint_names.index("RHand")] == 0.0
    assert "RShoulderPitch" in app.panels.joints.content
    app.panels.follow.value = True
    assert app.motion.mode == "live" and not app.panels.teleop.value


def build_serve_args(argv):
    import argparse

    from app import serve

    parser = argparse.ArgumentParser()
    serve.add_arguments(parser)
    return parser.parse_args(argv)


def test_busy_port_is_reported_not_changed(capsys):
    from app import serve

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert "already in use" in serve.bind_error("127.0.0.1", port)
        args = build_serve_args(["--port", str(port)])
        assert serve.run(args) == 2
    assert "already in use" in capsys.readouterr().err
