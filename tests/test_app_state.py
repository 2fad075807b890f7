"""The app's state logic without a browser: a real in-process viser server,
GUI handles driven from Python (setting ``handle.value`` fires the callbacks,
as an edit from a browser would)."""

from __future__ import annotations

import csv
import io
import json
import socket
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

viser = pytest.importorskip("viser")
robots = pytest.importorskip("robots")

from app import export  # noqa: E402
from app.panels.controller import ControllerPanel  # noqa: E402
from app.panels.field_lines import FieldLinesPanel  # noqa: E402
from app.panels.insertion import InsertionPanel  # noqa: E402
from app.panels.live_mode import LivePanel  # noqa: E402
from app.panels.loop import LoopPanel  # noqa: E402
from app.panels.teleop import TeleopPanel  # noqa: E402
from app.state import CUSTOM, NUMBERS, AppState, preset_points, validate_points  # noqa: E402
from app.viewer import App  # noqa: E402
from app.worker import Worker  # noqa: E402
from field import PRESETS, Loop  # noqa: E402
from tests.waiting import wait_for  # noqa: E402


@pytest.fixture(scope="module")
def app():
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    application = App(server, robots.load_nao())
    assert application.worker.wait(timeout=120)
    yield application
    application.close()
    server.stop()


def panel(app, kind):
    return next(p for p in app.panels if isinstance(p, kind))


@pytest.fixture(autouse=True)
def _reset(app):
    """Each test starts from the default scene."""
    yield
    app.motion.stop()
    app.set_teleop(False)
    app.state.reset_loop()
    app.state.reset_starts()
    app.set(alpha=1.0, beta=1.0, gamma=0.005, max_steps=400, arm="right", current="forward", line_count=32,
            show_lines=True, speed_fraction=0.25, hand_speed=0.1)
    app.reset_pose()
    assert app.settled()
    app.messages.clear()


def typed(app, box, text: str) -> None:
    """Type ``text`` into a number box (as a browser's keystrokes arrive) and wait until it is committed."""
    box.handle.value = text
    assert app.settled()


def upload(app, content: bytes) -> None:
    """A file arriving at the Import loop button (the browser tests upload through the page)."""
    panel(app, LoopPanel).import_loop.receive(None, content)


def readout(app) -> str:
    app.latest()
    return panel(app, InsertionPanel).readout.content


# ------------------------------------------------------------------ pure state
def test_set_joints_changes_only_those_joints():
    state = AppState.for_robot(robots.load_nao())
    before = state.snapshot().q
    after = state.set_joints([0, 3], [0.1, -0.2])
    assert after[0] == 0.1 and after[3] == -0.2
    others = np.ones(len(before), bool)
    others[[0, 3]] = False
    assert np.array_equal(after[others], before[others]) and np.array_equal(state.snapshot().q, after)


def test_presets_are_frontal_loops_in_front_of_the_chest():
    centre = np.array([0.14, 0.0, 0.43])
    for name in PRESETS:
        loop = Loop.from_control_points(preset_points(name, centre), 64)
        assert np.allclose(loop.centroid, centre, atol=0.02), name
        assert 0.05 < loop.mean_radius < 0.11, name


def test_default_loop_is_reachable_along_its_whole_length():
    robot = robots.load_nao()
    loop = Loop.from_control_points(AppState.for_robot(robot).control_points, 32)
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


def test_settings_out_of_range_are_refused_not_clamped():
    state = AppState()
    for name, value in (("alpha", 100.0), ("gamma", -1.0), ("n", 3), ("max_steps", 5000), ("max_steps", 2.5),
                        ("alpha", float("nan")), ("alpha", True), ("alpha", "2")):
        with pytest.raises(ValueError, match="must be") as refused:
            state.update(**{name: value})
        assert NUMBERS[name].label in str(refused.value)
    assert (state.alpha, state.gamma, state.n, state.max_steps) == (1.0, 0.005, 64, 400)
    with pytest.raises(ValueError, match="arm"):
        state.update(arm="third")
    with pytest.raises(ValueError):
        state.update(alpha=2.0, gamma=1.0)  # all or nothing
    assert state.alpha == 1.0
    state.update(alpha=np.float32(2.5), max_steps=np.int64(120))  # numpy numbers are numbers
    assert (state.alpha, state.max_steps) == (2.5, 120) and type(state.max_steps) is int


@pytest.mark.parametrize("name, text, reason", [
    ("n", "100000", "out of range"), ("n", "4", "out of range"), ("n", "1e9", "out of range"),
    ("max_steps", "2.5", "not a whole number"), ("gamma", "-0.01", "out of range"), ("alpha", "abc", "not a number"),
    ("beta", "", "empty"), ("alpha", "nan", "not a finite number"), ("line_count", "1e400", "not a finite number"),
])
def test_typed_numbers_outside_the_range_are_refused_naming_the_control_and_range(name, text, reason):
    setting = NUMBERS[name]
    with pytest.raises(ValueError) as refused:
        setting.parse(text)
    message = str(refused.value)
    assert setting.label in message and reason in message
    assert f"from {setting.format(setting.low)} to {setting.format(setting.high)}" in message


def test_typed_numbers_in_range_are_read_exactly():
    assert NUMBERS["n"].parse(" 1e2 ") == 100 and NUMBERS["gamma"].parse("0.0125") == 0.0125
    assert NUMBERS["gamma"].format(0.0125) == "0.0125" and NUMBERS["n"].format(100) == "100"


def test_add_and_remove_take_the_marked_point():
    state = AppState()
    k = len(state.control_points)
    assert state.removal_index() == k - 1  # nothing selected: the last one
    i = state.add_point()
    assert len(state.control_points) == k + 1 and state.removal_index() == i
    added = state.control_points[i].copy()
    assert state.remove_point() == i
    assert not any(np.allclose(p, added) for p in state.control_points)
    state.move_point(2, state.control_points[2] + [0.0, 0.0, 0.01])
    third = state.control_points[2].copy()
    assert state.snapshot().removal_index == 2
    state.remove_point()
    assert not any(np.allclose(p, third) for p in state.control_points)
    for _ in range(len(state.control_points) - 3):
        state.remove_point()
    with pytest.raises(ValueError, match="at least 3"):
        state.remove_point()


def test_presets_and_reset_go_in_front_of_the_chest_wherever_the_loop_was():
    state = AppState()
    state.set_points(state.control_points + [0.0, 0.0, 0.2])  # up at head height
    assert state.preset == CUSTOM
    for name in PRESETS:
        state.apply_preset(name)
        assert np.allclose(state.control_points.mean(axis=0), state.home, atol=0.02), name
    state.update(n=200)
    state.set_points(state.control_points[:5] - [0.1, 0.0, 0.0])
    state.reset_loop()
    assert state.preset == "circle" and state.n == 64
    assert np.allclose(state.control_points, preset_points("circle", state.home))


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
    (b"[" * 100_000 + b"]" * 100_000, "nested too deeply"),
    (b'{"control_points": [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], "n": 64.5}', "n"),
])
def test_parse_loop_rejects_with_a_reason(content, reason):
    with pytest.raises(ValueError, match=reason):
        export.parse_loop(content)


def test_loop_json_round_trips():
    points = preset_points("trefoil")
    parsed, n = export.parse_loop(export.loop_json(points, 96))
    assert np.allclose(parsed, points) and n == 96
    document = json.loads(export.loop_json(points, 96))
    document["n"] = 96.0  # a whole number written as a float is still a whole number
    assert export.parse_loop(json.dumps(document).encode())[1] == 96


# ------------------------------------------------------------- the worker
def test_latest_only_worker_collapses_a_burst():
    release = threading.Event()
    runs: list[int] = []
    value = [0]

    def job() -> None:
        release.wait(10)  # the first run is busy while the whole burst arrives
        runs.append(value[0])

    worker = Worker(job, on_error=lambda error: None)
    try:
        generations = []
        for i in range(50):
            value[0] = i
            generations.append(worker.signal())
        release.set()
        assert worker.wait(generations[-1])
        assert 1 <= len(runs) <= 2, runs  # the run in progress, then one for everything that came meanwhile
        assert runs[-1] == 49  # and it saw the latest value
        worker.signal()
        assert worker.wait() and len(runs) <= 3
    finally:
        release.set()
        worker.stop()


def test_the_app_recomputes_latest_only(app):
    app.worker.wait()
    before = app.recomputes
    start = app.state.snapshot().control_points[0]
    generations = []
    for i in range(50):
        app.state.move_point(0, start + [0.0, 0.0, 0.0002 * i])
        generations.append(app.changed())
    assert app.worker.wait(generations[-1])
    assert 1 <= app.recomputes - before <= 50
    assert np.allclose(app.last[0].control_points[0], start + [0.0, 0.0, 0.0098])


# ------------------------------------------------------------- the live app
def test_default_scene_passes_through_within_reach(app):
    snapshot, solution = app.latest()
    (plan,) = solution.plans
    assert plan.side == "right" and plan.insertion.passed_through
    assert plan.reached.all()
    assert np.allclose(plan.start, snapshot.starts["right"], atol=1e-3)  # from the ready point
    assert len(solution.segments) > 1000
    assert "Recompute" in app.status.text.content and "| yes |" in readout(app)


def test_the_double_loop_readout_shows_linking_number_two(app):
    panel(app, LoopPanel).preset.handle.value = "double"
    app.latest()
    assert app.last[1].plans[0].insertion.linking_number == 2
    assert "| yes | 2 |" in readout(app)


@pytest.mark.parametrize("current", ["forward", "reversed"])
def test_both_arms_hand_over_from_opposite_sides_within_reach(app, current):
    controller = panel(app, ControllerPanel)
    controller.arm.handle.value = "both"
    controller.current.handle.value = current
    _, solution = app.latest()
    plans = {plan.side: plan for plan in solution.plans}
    assert set(plans) == {"right", "left"}
    normal = solution.loop.plane().normal
    sides = set()
    for plan in plans.values():
        assert plan.insertion.passed_through and plan.reached.all(), plan.side
        sides.add(np.sign(np.dot(plan.insertion.path[0] - solution.loop.centroid, normal)))
    assert sides == {-1.0, 1.0}  # they start on opposite sides of the loop


def test_typing_alpha_changes_the_path(app):
    _, before = app.latest()
    box = panel(app, ControllerPanel).alpha
    typed(app, box, "3")
    snapshot, after = app.latest()
    assert snapshot.alpha == 3.0 and box.handle.value == "3.0"  # committed and shown in canonical form
    assert len(before.plans[0].insertion.path) != len(after.plans[0].insertion.path) or not np.allclose(
        before.plans[0].insertion.path, after.plans[0].insertion.path)


def test_play_or_export_right_after_typing_uses_the_typed_value(app):
    """Typed numbers are committed after a 0.5 s pause; a click that comes sooner must not overtake them."""
    box = panel(app, InsertionPanel).hand_speed
    box.handle.value = "0.02"  # as the browser's keystrokes arrive
    deadline = time.monotonic() + 5
    while not app.settler.pending(box) and time.monotonic() < deadline:
        time.sleep(0.01)
    snapshot, solution = app.latest()  # what Play, Live and the exports use
    assert snapshot.hand_speed == 0.02
    assert solution.plans[0].trajectory.duration > 0  # and the solution was computed from it
    assert app.settled() and app.latest()[0].hand_speed == 0.02


@pytest.mark.parametrize("panel_kind, name, text", [
    (LoopPanel, "n", "100000"), (LoopPanel, "n", "4"), (LoopPanel, "n", "1e9"),
    (ControllerPanel, "max_steps", "2.5"), (ControllerPanel, "gamma", "-0.01"), (ControllerPanel, "alpha", "abc"),
    (FieldLinesPanel, "line_count", "-1"), (InsertionPanel, "speed_fraction", "1.5"),
    (LivePanel, "noise_sigma", "0.5"),
])
def test_a_refused_number_keeps_the_previous_value_and_says_why(app, panel_kind, name, text):
    owner = panel(app, panel_kind)
    box = owner.amounts[name] if panel_kind is LivePanel else getattr(owner, name)
    before = getattr(app.state.snapshot(), name) if name != "noise_sigma" else app.state.noise_sigma
    previous_text = box.handle.value
    typed(app, box, text)
    after = getattr(app.state.snapshot(), name) if name != "noise_sigma" else app.state.noise_sigma
    assert after == before
    assert box.handle.value == previous_text  # the box shows the previous value again
    title, body = app.messages[-1]
    setting = NUMBERS[name]
    assert setting.label in title and setting.describe() in body
    assert setting.describe() in box.handle.hint  # the range is stated next to the control


def test_each_number_box_states_its_range_in_its_hint(app):
    boxes = [getattr(p, name) for p in app.panels for name in vars(p) if name in NUMBERS]
    boxes += list(panel(app, LivePanel).amounts.values())
    assert {box.setting.label for box in boxes} == {s.label for s in NUMBERS.values()}
    for box in boxes:
        assert box.setting.describe() in box.handle.hint


def test_playing_live_mode_and_teleoperation_never_change_the_readout(app):
    default = readout(app)
    for _ in range(2):
        app.toggle_play()
        assert wait_for(lambda: app.motion.mode is None, 60) is not None
        assert readout(app) == default
    app.toggle_live()
    assert wait_for(lambda: app.motion.mode is None, 60) is not None
    assert readout(app) == default
    app.set_teleop(True)
    q = app.state.snapshot().q
    app.on_target_moved("right", app.robot.hand_position("right", q) + [0.03, 0.0, 0.03])
    assert wait_for(lambda: not np.allclose(app.state.snapshot().q, q), 30) is not None
    assert readout(app) == default


def test_play_moves_to_the_start_then_along_the_trajectory_and_reports_in_the_insertion_panel(app):
    insertion = panel(app, InsertionPanel)
    app.set_teleop(True)
    q = app.state.snapshot().q
    app.on_target_moved("right", app.robot.hand_position("right", q) + [0.0, -0.03, 0.04])
    assert wait_for(lambda: not np.allclose(app.state.snapshot().q, q), 30) is not None  # away from the start
    snapshot, solution = app.latest()
    app.toggle_play()
    app.latest()
    assert app.motion.mode == "play" and insertion.play.label == "Stop"
    assert "playing" in insertion.result.content
    assert wait_for(lambda: app.motion.mode is None, 60) is not None
    app.latest()
    assert insertion.play.label == "Play insertion"
    assert "played" in insertion.result.content and "all path points reached" in insertion.result.content
    assert np.allclose(app.state.snapshot().q, solution.plans[0].trajectory.positions[-1])


def test_stop_ends_a_play_where_it_is(app):
    app.set(hand_speed=0.01)  # slow: 12 s
    app.toggle_play()
    assert wait_for(lambda: app.motion.ticks > 2, 30) is not None
    app.toggle_play()
    app.latest()
    assert app.motion.mode is None and "stopped by the user" in panel(app, InsertionPanel).result.content


def test_a_hand_closed_during_a_play_stays_closed(app):
    hand = app.robot.joint_names.index("RHand")
    app.set(hand_speed=0.01)  # slow: 12 s (the fixture puts everything back)
    app.toggle_play()
    assert wait_for(lambda: app.motion.ticks > 2, 30) is not None
    app.set_hand("right", False)
    ticks = app.motion.ticks
    assert wait_for(lambda: app.motion.ticks > ticks + 10, 30) is not None  # the play went on
    assert app.motion.mode == "play" and app.state.snapshot().q[hand] == 0.0


def test_the_start_is_explicit_draggable_and_resettable(app):
    snapshot, solution = app.latest()
    default = readout(app)
    ready = snapshot.starts["right"]
    assert app.scene.starts["right"].visible and np.allclose(app.scene.starts["right"].position, ready, atol=1e-3)
    moved = ready + [0.0, -0.02, -0.02]
    app.on_start_moved("right", moved, None)
    snapshot, solution = app.latest()
    assert np.allclose(solution.plans[0].start, moved, atol=2e-3)
    assert readout(app) != default and "right: dragged" in panel(app, InsertionPanel).start.content
    app.on_start_moved("right", [np.nan, 0.0, 0.0], None)
    assert "Start not moved" in app.messages[-1][0] and np.allclose(app.latest()[0].starts["right"], moved)
    panel(app, InsertionPanel).reset_start.value = True  # fires its click callback
    assert readout(app) == default


def test_remove_x5_then_presets_stay_in_front_of_the_chest_and_reachable(app):
    default = readout(app)
    loop = panel(app, LoopPanel)
    for _ in range(5):
        loop.points.value = "Remove"
    assert len(app.latest()[0].control_points) == 3
    loop.preset.handle.value = "ellipse"
    loop.preset.handle.value = "circle"
    snapshot, _ = app.latest()
    assert np.allclose(snapshot.control_points.mean(axis=0), app.state.home, atol=1e-9)
    assert readout(app) == default  # the default circle again: 0 of 25 unreachable


def test_the_point_remove_takes_is_marked(app):
    snapshot, _ = app.latest()
    assert np.allclose(app.scene.remove_marker.position, snapshot.control_points[-1])
    app.on_point_moved(3, snapshot.control_points[3] + [0.0, 0.0, 0.01], None)
    snapshot, _ = app.latest()
    assert np.allclose(app.scene.remove_marker.position, snapshot.control_points[3])
    assert "point 4 of 8" in panel(app, LoopPanel).removal.content


def test_reset_loop_brings_back_the_default_loop(app):
    default = readout(app)
    loop = panel(app, LoopPanel)
    app.on_point_moved(0, app.state.snapshot().control_points[0] + [0.0, 0.05, 0.1], None)
    typed(app, loop.n, "200")
    assert readout(app) != default and loop.preset.handle.value == CUSTOM
    loop.reset.value = True
    app.latest()
    assert loop.preset.handle.value == "circle" and loop.n.handle.value == "64"
    assert readout(app) == default


def test_presets_n_and_points_from_the_gui(app):
    loop = panel(app, LoopPanel)
    loop.preset.handle.value = "double"
    snapshot, solution = app.latest()
    assert len(snapshot.control_points) == 16
    typed(app, loop.n, "100")
    assert app.latest()[1].loop.n == 100
    loop.points.value = "Add"
    assert len(app.latest()[0].control_points) == 17
    loop.points.value = "Remove"
    assert len(app.latest()[0].control_points) == 16
    assert len(app.scene.handles) == 16


def test_dragging_a_point_onto_another_is_refused(app):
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
        assert app.messages[-1][0] == "Not imported"
        assert np.array_equal(app.state.snapshot().control_points, before)


def test_good_upload_replaces_the_loop_and_the_controls_show_it(app):
    loop = panel(app, LoopPanel)
    loop.preset.handle.value = "trefoil"
    points = preset_points("saddle", app.state.home)
    upload(app, export.loop_json(points, 80))
    snapshot, solution = app.latest()
    assert np.allclose(snapshot.control_points, points) and solution.loop.n == 80
    assert loop.n.handle.value == "80" and loop.preset.handle.value == CUSTOM


def test_trajectory_json_names_its_frame_units_and_timing(app):
    jsonschema = pytest.importorskip("jsonschema")
    panel(app, ControllerPanel).arm.handle.value = "both"
    snapshot, solution = app.latest()
    document = json.loads(export.trajectory_json(snapshot, solution, app.robot))
    jsonschema.validate(document, export.TRAJECTORY_SCHEMA)
    assert document["frame"]["name"] == "world" and set(document["frame"]["axes"]) == {"x", "y", "z"}
    assert document["frame"]["robot_base"] == {"x": 0.0, "y": 0.0, "yaw": 0.0}
    assert document["timing"]["speed_fraction"] == 0.25
    assert [arm["side"] for arm in document["arms"]] == ["right", "left"]
    assert [arm["current_sign"] for arm in document["arms"]] == [1, -1]  # opposite sides
    vmax = app.robot.velocity_limits
    for arm in document["arms"]:
        assert len(arm["samples"]) == arm["steps"] + 1
        units = dict(zip(arm["joint_names"], arm["joint_units"]))
        assert units["LHand"] == units["RHand"] == "open fraction" and units["RElbowRoll"] == "rad"
        times = np.array([0.0] + [s["t"] for s in arm["samples"]])
        q = np.array([arm["start_q"]] + [s["q"] for s in arm["samples"]])
        hand = np.array([s["hand"] for s in arm["samples"]])
        dt = np.diff(times)
        moving = dt > 0
        assert np.all(np.abs(np.diff(q, axis=0))[moving] <= 0.25 * vmax * dt[moving, None] + 1e-9)
        hand_speed = np.linalg.norm(np.diff(hand, axis=0), axis=1)[moving[1:]] / dt[1:][moving[1:]]
        assert hand_speed.max() <= 0.1 + 1e-9  # the stated cap [m/s]
        assert 0.03 < hand_speed.max()  # and near it where the joints allow


def test_a_lower_speed_fraction_slows_the_export(app):
    _, fast = app.latest()
    typed(app, panel(app, InsertionPanel).speed_fraction, "0.05")
    typed(app, panel(app, InsertionPanel).hand_speed, "0.5")
    _, slow = app.latest()
    assert slow.plans[0].trajectory.duration > fast.plans[0].trajectory.duration


def test_trajectory_csv_has_one_row_per_time_stamp_and_hand_fractions(app):
    snapshot, solution = app.latest()
    rows = list(csv.reader(io.StringIO(export.trajectory_csv(snapshot, solution, app.robot).decode())))
    assert rows[0][:7] == ["arm", "t_s", "hand_x_m", "hand_y_m", "hand_z_m", "B_T", "reached"]
    assert "LHand_open_fraction" in rows[0] and "RShoulderPitch_rad" in rows[0]
    assert not any(name.startswith(("LHand_rad", "RHand_rad")) for name in rows[0])
    assert len(rows) - 1 == len(solution.plans[0].insertion.path)


def test_the_joint_table_gives_hands_as_opening_fractions(app):
    table = panel(app, TeleopPanel).joints.content
    hand_row = next(row for row in table.splitlines() if row.startswith("| LHand "))
    assert "open fraction" in hand_row and "rad" not in hand_row
    assert "| RShoulderPitch |" in table


def test_errors_in_callbacks_become_notifications(app):
    app.guarded(lambda event: app.set(arm="nowhere"))(SimpleNamespace(client=None))
    assert app.messages[-1][0] == "Not applied" and "arm" in app.messages[-1][1]
    app.changed()
    assert app.worker.wait()


def test_live_mode_reads_the_disturbances_from_the_state_and_stops_by_the_switching_rule(app):
    live = panel(app, LivePanel)
    live.switches["wave"].handle.value = True
    typed(app, live.amounts["wave_ratio"], "0.15")
    assert app.state.snapshot().disturbances["wave"] == 0.15
    app.toggle_live()
    app.latest()
    assert app.motion.mode == "live" and live.live.label == "Stop live mode"
    assert wait_for(lambda: app.motion.mode is None, 60) is not None
    app.latest()
    assert "passed through" in live.report.content and live.live.label == "Start live mode"
    assert app.state.snapshot().live_loop is None  # the loop is back to its control points


def test_teleoperation_moves_the_hand_and_reports_in_its_own_panel(app):
    teleop = panel(app, TeleopPanel)
    teleop.teleop.handle.value = True
    assert app.motion.mode == "teleop" and app.scene.targets["right"].visible
    q = app.state.snapshot().q
    target = app.robot.hand_position("right", q) + [0.02, 0.0, 0.02]
    app.on_target_moved("right", target)

    def error():
        return np.linalg.norm(app.robot.hand_position("right", app.state.snapshot().q) - target)

    assert wait_for(lambda: error() < 2e-3, 30) is not None
    assert wait_for(lambda: "targets reached" in teleop.report.content, 30) is not None
    app.on_target_moved("left", app.robot.to_world(np.array([0.6, 0.3, 0.0])))  # far out of reach
    assert wait_for(lambda: "left target out of reach" in teleop.report.content, 30) is not None
    assert "out of reach" not in panel(app, LivePanel).report.content
    teleop.hands["right"].value = "Close"  # its callback runs on viser's thread pool
    hand = app.robot.joint_names.index("RHand")
    assert wait_for(lambda: app.state.snapshot().q[hand] == 0.0, 30) is not None
    teleop.follow.value = True
    app.latest()
    assert app.motion.mode == "live" and teleop.teleop.handle.value is False


def test_the_status_line_says_when_the_field_kernels_are_compiling(app, monkeypatch):
    import field

    assert field.compiled_kernels_ready()  # this process compiled them (or found them cached)
    monkeypatch.setattr(field, "compiled_kernels_ready", lambda: False)  # as during a first start
    app.changed()
    app.latest()
    assert "compiling in the background" in app.status.text.content
    monkeypatch.undo()
    app.changed()
    app.latest()
    assert "compiling" not in app.status.text.content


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

