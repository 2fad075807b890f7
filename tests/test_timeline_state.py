"""Timeline panel without a browser: a real viser server, the real unknot run, replay from memory."""

from __future__ import annotations

import json
import time
from types import SimpleNamespace

import numpy as np
import pytest

viser = pytest.importorskip("viser")

from app.timeline.panel import NO_STEP, add_timeline_panel  # noqa: E402
from app.timeline.player import Player  # noqa: E402
from app.timeline.recording import Recording  # noqa: E402
from tests.waiting import wait_for  # noqa: E402


class FakeCamera:
    def __init__(self) -> None:
        self.position = (0.6, -0.5, 0.6)
        self.look_at = (0.15, 0.0, 0.4)


class FakeClient:
    def __init__(self) -> None:
        self.notes: list[tuple[str, str]] = []
        self.files: dict[str, bytes] = {}
        self.camera = FakeCamera()

    def add_notification(self, title, body, **kw):
        self.notes.append((title, body))

    def send_file_download(self, name, content, save_immediately=False):
        self.files[name] = content


@pytest.fixture(scope="module")
def robot():
    import robots

    return robots.load_nao()


@pytest.fixture(scope="module")
def server():
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


@pytest.fixture(scope="module")
def panel(server, robot):
    poses: list[np.ndarray] = []
    shown: list[bool] = []
    interactive_q = robot.neutral() + 0.05
    p = add_timeline_panel(server, robot, set_robot_q=lambda q: poses.append(np.array(q)),
                           show_interactive=shown.append, interactive_q=lambda: interactive_q)
    p.poses, p.shown, p.interactive_q = poses, shown, interactive_q
    live: list[bool] = []
    p.live_frames = live
    original = p._on_progress

    def progress(fraction, text):
        original(fraction, text)
        live.append(p.scene.visible and p.runner.busy)

    p.runner._on_progress = progress
    p.autoplay.value = False
    p.knot.value = "0_1 unknot"
    client = FakeClient()
    assert p.request_run(client)
    assert not p.request_run(client)  # a second Run while one is going is refused, not queued
    assert client.notes[-1][0] == "Run refused" and "already going" in client.notes[-1][1]
    assert p.runner.wait(timeout=90)
    deadline = time.time() + 10
    while p.recording is None and time.time() < deadline:
        time.sleep(0.05)
    assert p.recording is not None, p.run_status.content
    assert client.notes[-1][0] == "Run finished"
    yield p
    p.close()


def test_selecting_a_recipe_shows_its_steps(panel):
    panel.knot.value = "4_1 figure-eight knot"
    assert panel.recording is None and "not run yet" in panel.steps.content
    assert panel.steps.content.count("| 6 |") == 2  # 4_1: two rope loops
    panel.knot.value = "0_1 unknot"  # the kept run comes back from memory, no new run
    assert panel.recording is not None and not panel.runner.busy


def test_the_unknot_run_is_verified_and_lists_its_steps(panel):
    rec = panel.recording
    assert rec.success and rec.knot == "0_1"
    assert "0_1 unknot: verified (certainty" in panel.badge.content and "VERIFIED" in panel.badge.content
    assert all(ord(c) < 0x2190 or c in "·" for c in panel.badge.content), panel.badge.content  # no emoji
    assert [r.step for r in rec.rows][:2] == ["2", "3"]
    assert rec.rows[1].label == "3 Arms 1, 2 insert Rf through the anchoring ring"
    assert rec.rows[1].condition == "passed through, |B| dropped"
    assert rec.derived == ()  # every tick recorded: nothing derived
    assert rec.control_dt == pytest.approx(0.02)
    assert rec.certainty == 1.0 and rec.physics["gravity_m_s2"] == [0.0, 0.0, -9.81]
    assert abs(len(rec) - rec.duration / rec.control_dt) <= 1.5  # one sample per control tick


def test_scrubbing_to_each_step_shows_its_step_robot_and_rope(panel, server):
    rec = panel.recording
    for row in rec.rows:
        if row.duration == 0:
            continue
        generation = panel.goto_step(row.index)
        assert panel.player.wait(generation)
        state = rec.state_at(panel.player.time)
        assert state.step == row.index
        assert f"**▶ {row.label}**" in panel.steps.content
        assert panel.steps.content.count("▶") == 1
        i = state.sample
        np.testing.assert_allclose(panel.poses[-1][panel._joint_map], rec.q[i], atol=1e-9)
        np.testing.assert_allclose(state.rope, rec.rope[i], atol=1e-9)
        drawn = np.asarray(panel.scene.rope.points)
        np.testing.assert_allclose(drawn[:, 0], state.rope[:-1], atol=1e-6)
        if row.action == "insertion":
            assert state.target_kind == "ring" and panel.scene.lines.visible and panel.scene.target.visible
            assert panel.scene.path_todo.visible
        assert "running" in panel.tree.content
    panel.seek(rec.duration)
    panel.player.wait()
    assert "+ knot 0_1: success" in panel.tree.content


def test_tick_and_step_buttons(panel):
    rec = panel.recording
    panel.player.wait(panel.seek(1.0))
    panel.player.wait(panel.step("Tick ▶"))
    assert panel.player.time == pytest.approx(1.0 + rec.control_dt)
    panel.player.wait(panel.step("◀ Tick"))
    assert panel.player.time == pytest.approx(1.0)
    panel.player.wait(panel.step("Step »"))
    starts = rec.step_times()
    assert panel.player.time == pytest.approx(starts[starts > 1.0][0])
    panel.player.wait(panel.step("« Step"))
    assert panel.player.time < 1.0


def test_replay_needs_no_physics(panel, monkeypatch):
    import mujoco

    import robots.knotting as knotting

    def forbidden(*a, **k):
        raise AssertionError("replay ran the physics")

    monkeypatch.setattr(mujoco, "mj_step", forbidden)
    monkeypatch.setattr(knotting, "tie", forbidden)
    rec = panel.recording
    for t in np.linspace(0.0, rec.duration, 25):
        panel.player.wait(panel.seek(float(t)))
    assert panel.player.time == pytest.approx(rec.duration)
    assert panel.request_run(FakeClient())  # same settings: replayed from memory
    assert not panel.runner.busy


class HandClock:
    """A clock [s] that moves only when the test says, so playback times are exact."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_playback_follows_the_clock_at_speed_then_pauses_and_loops():
    clock = HandClock()
    drawn: list[tuple[float, bool]] = []
    player = Player(lambda t, playing: drawn.append((t, playing)), fps=100.0, clock=clock)
    try:
        player.duration = 5.0
        player.speed = 2.0
        player.wait(player.seek(1.0))
        player.play()
        clock.now += 0.6
        assert wait_for(lambda: drawn[-1] == (pytest.approx(2.2), True), 10.0) is not None
        player.pause()
        clock.now += 10.0  # paused: the clock moves, the time does not
        player.wait(player.seek(player.time))
        assert player.time == pytest.approx(2.2) and drawn[-1] == (pytest.approx(2.2), False)

        player.play()
        clock.now += 1.5  # 2.2 + 3.0 reaches the end: without loop it stops there
        assert wait_for(lambda: not player.playing, 10.0) is not None
        assert player.time == 5.0 and drawn[-1] == (5.0, False)

        player.loop = True
        player.wait(player.seek(4.8))
        player.play()
        clock.now += 0.4  # 4.8 + 0.8 wraps to 0.6
        assert wait_for(lambda: drawn[-1] == (pytest.approx(0.6), True), 10.0) is not None
        assert player.playing
    finally:
        player.close()


def test_play_and_pause_buttons_follow_the_player(panel):
    panel.player.loop = False
    panel.seek(0.0)
    panel.player.play()
    assert panel.play.label == "Pause"
    assert wait_for(lambda: panel.player.time > 0.0, 10.0) is not None
    panel.player.pause()
    assert panel.play.label == "Play" and not panel.player.playing
    paused_at = panel.player.time
    time.sleep(0.2)
    assert panel.player.time == paused_at


def test_export_json_and_csv_then_upload_replays_identically(panel):
    client = FakeClient()
    panel.download(client, "json")
    panel.download(client, "csv")
    data = json.loads(client.files["knotfield_run_0_1.json"])
    assert data["knot"] == "0_1" and data["success"] is True and "joint_trajectory" in data
    assert data["timeline"]["format"] == "knotfield.timeline"
    csv_lines = client.files["knotfield_steps_0_1.csv"].decode().strip().splitlines()
    assert csv_lines[0].startswith("index,step,name") and len(csv_lines) == 1 + len(panel.recording.rows)
    before = panel.recording
    again = panel.load_upload(client, client.files["knotfield_run_0_1.json"])
    assert client.notes[-1][0] == "Run loaded"
    for t in (0.0, 0.5, 2.0, before.duration):
        a, b = before.state_at(t), again.state_at(t)
        np.testing.assert_array_equal(a.rope, b.rope)
        np.testing.assert_array_equal(a.q, b.q)
        assert a.step == b.step and a.held == b.held and a.statuses == b.statuses


@pytest.mark.parametrize("content, problem", [
    (b"{not json", "not valid JSON"),
    (b"[1, 2]", "expected a JSON object"),
    (b'{"knot": "9_9"}', "no recipe for knot"),
])
def test_wrong_or_corrupt_uploads_are_rejected_with_a_notification(panel, content, problem):
    kept = panel.recording
    client = FakeClient()
    event = SimpleNamespace(client=client, target=SimpleNamespace(value=SimpleNamespace(content=content)))
    panel._guarded(lambda e: panel.load_upload(e.client, e.target.value.content))(event)
    title, body = client.notes[-1]
    assert title == "Not applied" and body.startswith("Upload rejected") and problem in body
    assert panel.recording is kept


def test_a_damaged_export_names_the_problem(panel):
    data = panel.recording.to_export()
    data["timeline"]["rope"][3] = data["timeline"]["rope"][3][:-1]
    with pytest.raises(ValueError, match=r"timeline\.rope: .*ragged"):
        Recording.from_export(data)
    data = panel.recording.to_export()
    data["joint_trajectory"]["angles"][0] = data["joint_trajectory"]["angles"][0][:-2]
    del data["timeline"]
    with pytest.raises(ValueError, match=r"joint_trajectory\.angles"):
        Recording.from_export(data)
    data = panel.recording.to_export()
    data["timeline"]["held"][0] = [999, -1]
    with pytest.raises(ValueError, match=r"timeline\.held"):
        Recording.from_export(data)


@pytest.mark.parametrize("times", ["all equal", "first two equal", "backwards", "negative"])
def test_a_plain_export_with_bad_sample_times_is_refused_by_name(panel, times):
    data = panel.recording.to_export()
    del data["timeline"]
    t = data["joint_trajectory"]["time"]
    if times == "all equal":
        t[:] = [1.0] * len(t)
    elif times == "first two equal":
        t[1] = t[0]
    elif times == "backwards":
        t[5], t[6] = t[6], t[5]
    else:
        t[0] = -1.0
    with pytest.raises(ValueError, match=r"joint_trajectory\.time: sample times must start at 0 s or later and "
                                         r"increase strictly"):
        Recording.from_export(data)


def test_a_plain_knotting_export_replays_with_derived_states(panel):
    data = panel.recording.to_export()
    del data["timeline"]
    plain = Recording.from_export(data)
    assert plain.derived and "grasps and the fixture from the export's events" in plain.derived[-1]
    full = panel.recording
    for t in [r.end - 0.02 for r in full.rows if r.duration > 0.1] + [full.duration]:
        a, b = full.state_at(t), plain.state_at(t)
        assert a.held == b.held
        assert a.step == b.step
        np.testing.assert_allclose(a.q, b.q, atol=0.05)
    panel.load(plain)
    assert "derived" in panel.badge.content
    panel.load(full)


def test_goto_dropdown_jumps_to_the_step(panel):
    rec = panel.recording
    label = panel.goto.options[3]
    panel.goto.value = label
    panel.player.wait()
    assert rec.state_at(panel.player.time).step == 2
    assert NO_STEP in panel.goto.options


def test_a_run_can_be_cancelled_and_the_kept_run_stays(panel):
    panel.knot.value = "3_1 trefoil"
    client = FakeClient()
    assert panel.request_run(client)
    assert panel.progress.visible
    time.sleep(0.5)
    assert panel.runner.cancel()
    assert panel.runner.wait(timeout=30)
    time.sleep(0.1)
    assert "cancelled" in panel.run_status.content and not panel.progress.visible
    assert client.notes[-1][0] == "Run stopped"
    panel.knot.value = "0_1 unknot"
    assert panel.recording is panel.runner.cached(panel.settings()) is not None


def test_the_run_was_shown_live_while_it_went_on(panel):
    assert any(panel.live_frames), "no live frame of the run was drawn"


def test_the_knot_scene_hides_the_interactive_loop_and_leaving_it_restores_the_robot(panel):
    panel.show_scene.value = True
    panel.player.wait(panel.seek(2.0))
    assert panel.scene.visible and panel.shown[-1] is False  # interactive loop, gizmos, field lines hidden
    assert panel._robot_moved
    panel.show_scene.value = False
    assert not panel.scene.visible and panel.shown[-1] is True  # and back
    np.testing.assert_allclose(panel.poses[-1], panel.interactive_q)  # the interactive robot is back
    root = panel.server.scene.get_handle_by_name("/robot")
    if root is not None:
        position, _ = panel.robot.root_placement()
        np.testing.assert_allclose(root.position, position, atol=1e-9)
    panel.show_scene.value = True
    assert panel.scene.visible and panel.shown[-1] is False


def test_frame_the_knot_points_the_camera_at_the_rope(panel):
    client = FakeClient()
    panel.player.wait(panel.seek(panel.recording.duration))
    panel.frame_knot(client)
    rope = panel.recording.state_at(panel.recording.duration).rope
    centre = 0.5 * (rope.min(axis=0) + rope.max(axis=0))
    np.testing.assert_allclose(client.camera.look_at, centre, atol=1e-9)
    assert 0.1 < np.linalg.norm(np.asarray(client.camera.position) - centre) < 1.5


def test_the_view_turns_with_the_base(panel, monkeypatch):
    client = FakeClient()
    monkeypatch.setattr(panel.server, "get_clients", lambda: {0: client})
    state = panel.recording.state_at(1.0)
    panel._camera_yaw = None
    panel._follow_camera(state)  # remembers the heading
    before = np.asarray(client.camera.position, float)
    turned = type(state)(**{**state.__dict__, "base": (state.base[0], state.base[1], state.base[2] + np.pi)})
    panel._follow_camera(turned)
    centre = 0.5 * (state.hands["left"] + state.hands["right"])
    after = np.asarray(client.camera.position, float)
    # turned by pi about the hands: the camera is now on the other side, as far away and as high
    np.testing.assert_allclose(np.linalg.norm((after - centre)[:2]), np.linalg.norm((before - centre)[:2]))
    np.testing.assert_allclose(after[2], before[2])
    np.testing.assert_allclose((after - centre)[:2], -(before - centre)[:2], atol=1e-9)
    np.testing.assert_allclose(client.camera.look_at, centre)


def test_the_run_json_has_format_and_units(panel):
    data = panel.recording.to_export()
    assert data["format"] == "knotfield.knot" and data["version"] == 2
    assert data["units"]["time"] == "s" and data["units"]["force"] == "N"
    assert data["timeline"]["format"] == "knotfield.timeline" and data["timeline"]["version"] == 2
    bad = dict(data, format="something.else")
    with pytest.raises(ValueError, match="export.format"):
        Recording.from_export(bad)


def test_the_load_button_reports_a_refused_file(panel):
    kept, client = panel.recording, FakeClient()
    panel.upload.receive(client, b"{not json")  # as a file arriving at the button (browser tests: the page)
    title, body = client.notes[-1]
    assert title == "Not loaded" and body.startswith("Load run (JSON): Upload rejected") and "not valid JSON" in body
    assert panel.recording is kept


def test_loading_a_run_sets_the_controls_to_that_run(panel):
    client = FakeClient()
    data = panel.recording.to_export()
    data["disturbance"] = "wave-parallel:0.2"
    try:
        panel.load_upload(client, json.dumps(data).encode())
        assert (panel.disturbance.value, panel.amount.value) == ("wave-parallel", pytest.approx(0.2))
        data["disturbance"] = None
        panel.load_upload(client, json.dumps(data).encode())
        assert (panel.disturbance.value, panel.amount.value) == ("none", 0.0)
        data["disturbance"] = "wave-parallel:7"
        with pytest.raises(ValueError, match="export.disturbance"):
            panel.load_upload(client, json.dumps(data).encode())
        assert panel.disturbance.value == "none"  # a refused file changes nothing
    finally:
        panel.load_upload(client, json.dumps(panel.recording.to_export() | {"disturbance": None}).encode())
