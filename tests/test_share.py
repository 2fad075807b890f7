"""``knotfield share``: the static replay folder, its recording, videos, the app's share buttons, bad input.

The run is the real unknot (``knotfield tie 0_1 --export``, a few seconds). The
browser tests use headless Debian chromium (the session's, see conftest.py) and
serve folders with ``python -m http.server`` on loopback: no knotfield server
runs for the static replay.
"""

from __future__ import annotations

import collections
import io
import json
import socket
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.screenshot import CHROMIUM
from app.share.replay import END_HOLD, FPS, frame_times, knot_camera, knot_caption
from app.timeline.recording import Recording

from .oneline import one_line_error

ROOT = Path(__file__).resolve().parents[1]


def in_browser(test):
    """A real-browser test: skipped, with the reason, where Debian chromium is absent."""
    absent = pytest.mark.skipif(not Path(CHROMIUM).exists(), reason=f"Debian chromium is not installed at {CHROMIUM}")
    return pytest.mark.browser(absent(test))


def knotfield(*argv: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app.cli", *argv], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


def read_viser(data: bytes) -> dict:
    """A ``.viser`` file's messages: 8-byte size, zstd of (8-byte msgpack length, msgpack, buffers)."""
    import msgspec
    import zstandard

    size = int.from_bytes(data[:8], "little")
    inner = zstandard.ZstdDecompressor().decompress(data[8:], max_output_size=size)
    length = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8:8 + length])


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class StaticServer:
    """``python -m http.server`` on a free loopback port, serving ``folder``."""

    def __init__(self, folder: Path) -> None:
        self.port = free_port()
        self.process = subprocess.Popen([sys.executable, "-m", "http.server", str(self.port), "--bind",
                                         "127.0.0.1", "--directory", str(folder)],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.time() + 20
        while time.time() < deadline:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", self.port)) == 0:
                    return
            time.sleep(0.1)
        raise RuntimeError("http.server did not start")

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/"

    def close(self) -> None:
        self.process.terminate()
        self.process.wait(timeout=10)


@pytest.fixture(scope="module")
def run_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("run") / "unknot.json"
    done = knotfield("tie", "0_1", "--export", str(path))
    assert path.exists(), done.stdout + done.stderr
    return path


@pytest.fixture(scope="module")
def recording(run_file) -> Recording:
    return Recording.from_json(run_file.read_bytes())


@pytest.fixture(scope="module")
def robot():
    import robots

    return robots.load_nao()


@pytest.fixture(scope="module")
def folder(run_file, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("share") / "replay"
    done = knotfield("share", str(run_file), "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "python -m http.server -d" in done.stdout
    return out


# ---------------------------------------------------------------- the folder and its recording
def test_captions_name_the_papers_steps_then_the_result(recording):
    assert recording.rows[1].step == "3"
    assert knot_caption(recording, recording.rows[1].start + 0.1) == \
        "0_1 unknot\nStep 3: Arms 1, 2 insert Rf through the anchoring ring"
    last = recording.rows[-1]
    assert knot_caption(recording, recording.duration) == f"0_1 unknot\nStep {last.step}: {last.title}"
    result = "verified" if recording.success else "NOT tied"
    assert knot_caption(recording, recording.duration + 1.0).startswith(f"0_1 unknot: {result}")


def test_the_folder_holds_the_viser_client_a_recording_and_an_index(folder):
    import viser

    assert sorted(p.name for p in folder.iterdir()) == ["README.txt", "index.html", "replay.viser", "viewer.html"]
    client = Path(viser.__file__).parent / "client" / "build" / "index.html"
    assert (folder / "viewer.html").read_bytes() == client.read_bytes()
    index = (folder / "index.html").read_text()
    assert '"viewer.html?playbackPath=replay.viser&initialCameraPosition=' in index
    assert "python -m http.server -d" in (folder / "README.txt").read_text()


def test_the_recording_sends_meshes_once_and_a_caption_per_step(folder, recording):
    data = read_viser((folder / "replay.viser").read_bytes())
    messages = data["messages"]
    meshes = collections.Counter(m["name"] for _, m in messages if m["type"] == "GlbMessage")
    assert len(meshes) >= 20 and set(meshes.values()) == {1}, meshes  # every robot mesh, each once
    times = np.array(sorted({t for t, _ in messages}))
    expected = frame_times(recording.duration + END_HOLD, FPS)
    assert np.min(np.abs(times[:, None] - expected[None]), axis=1).max() < 1e-6  # on the 30 fps frame grid
    during = expected[expected <= recording.duration]
    assert len(times[times <= recording.duration]) >= 0.9 * len(during)  # the scene moves in (nearly) every frame
    assert data["durationSeconds"] == pytest.approx(expected[-1], abs=1e-6)
    captions = [(t, m["updates"]["text"]) for t, m in messages
                if m["type"] == "SceneNodeUpdateMessage" and m["name"] == "/caption" and "text" in m["updates"]]
    shown = [text for _, text in captions]
    steps = list(dict.fromkeys(f"0_1 unknot\nStep {r.step}: {r.title}" for r in recording.rows if r.duration > 0))
    assert [s for s in shown if "Step" in s] == steps
    assert shown[-1].startswith("0_1 unknot: ")
    assert captions[-1][0] == pytest.approx(expected[expected > recording.duration][0], abs=1e-6)
    # the robot moves (joint frames turn) during the run
    turned = {round(t, 3) for t, m in messages if m["type"] == "SetOrientationMessage" and "/robot/" in m["name"]}
    assert len(turned) > 0.5 * len(expected[expected <= recording.duration])


def test_force_replaces_the_replay_and_keeps_other_files(run_file, tmp_path, capsys):
    out = tmp_path / "replay"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "index.html").write_text("old")
    err = one_line_error(["share", str(run_file), "--out", str(out)], capsys)
    assert "exists and is not empty; pass --force" in err
    assert (out / "index.html").read_text() == "old"
    assert main(["share", str(run_file), "--out", str(out), "--force"]) == 0
    assert "playbackPath=replay.viser" in (out / "index.html").read_text()
    assert (out / "notes.txt").read_text() == "mine"
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary files left


# ---------------------------------------------------------------- bad input
def test_bad_input_is_one_line_and_exit_2(run_file, tmp_path, capsys):
    text = run_file.read_text()
    truncated = tmp_path / "truncated.json"
    truncated.write_text(text[: len(text) // 2])
    assert "truncated.json: not valid JSON" in one_line_error(["share", str(truncated), "--out", str(tmp_path / "a")],
                                                              capsys)
    loop = tmp_path / "loop.json"
    loop.write_text(json.dumps({"format": "knotfield.loop", "control_points": [[0, 0, 0]] * 4}))
    err = one_line_error(["share", str(loop), "--out", str(tmp_path / "b")], capsys)
    assert "loop.json: not a knotting export" in err and "'knotfield.loop' is not 'knotfield.knot'" in err
    assert "no such file" in one_line_error(["share", str(tmp_path / "none.json"), "--out", str(tmp_path / "c")],
                                            capsys)
    blocker = tmp_path / "file"
    blocker.write_text("")
    err = one_line_error(["share", str(run_file), "--out", str(blocker / "sub")], capsys)
    assert "cannot write the replay to" in err
    assert "nothing to write" in one_line_error(["share", str(run_file)], capsys)
    assert "--fps must be between 1 and 60" in one_line_error(["share", str(run_file), "--out", str(tmp_path / "d"),
                                                               "--fps", "nan"], capsys)
    assert "must be even" in one_line_error(["share", str(run_file), "--video", str(tmp_path / "v.mp4"),
                                             "--size", "641x480"], capsys)
    assert "expected a .mp4 file name" in one_line_error(["share", str(run_file), "--video",
                                                          str(tmp_path / "v.avi")], capsys)
    existing = tmp_path / "old.mp4"
    existing.write_bytes(b"x")
    assert "exists; pass --force" in one_line_error(["share", str(run_file), "--video", str(existing)], capsys)
    assert existing.read_bytes() == b"x"
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()  # refused before anything was written


def test_a_video_without_chromium_is_refused_in_one_line(run_file, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("app.screenshot.CHROMIUM", str(tmp_path / "no-chromium"))
    err = one_line_error(["share", str(run_file), "--video", str(tmp_path / "v.mp4")], capsys)
    assert "chromium is not installed" in err and "cannot render video" in err
    assert not (tmp_path / "v.mp4").exists()


# ---------------------------------------------------------------- the static replay in a browser
ROPE_MIN_RED_OVER_BLUE = 50  # the rope's colours run from (150, 20, 30) to (255, 150, 40)


def rope_colored(image: np.ndarray) -> np.ndarray:
    return image[..., 0].astype(int) - image[..., 2].astype(int) > ROPE_MIN_RED_OVER_BLUE


def near(mask: np.ndarray, pixels: np.ndarray, radius: int = 3) -> np.ndarray:
    """Per pixel (x, y): whether ``mask`` is set within ``radius`` of it (False outside the image)."""
    h, w = mask.shape
    out = []
    for x, y in np.round(pixels).astype(int):
        if not (0 <= x < w and 0 <= y < h):
            out.append(False)
            continue
        out.append(bool(mask[max(0, y - radius):y + radius + 1, max(0, x - radius):x + radius + 1].any()))
    return np.array(out)


def canvas_shot(page) -> np.ndarray:
    import imageio.v3 as iio

    boxes = [box for box in (c.bounding_box() for c in page.locator("canvas").all()) if box]
    # a clip of the page, not the element's own screenshot: that waits for the canvas to be "stable" over two
    # animation frames, which a starved software-WebGL page playing a recording may not give within its timeout
    return iio.imread(page.screenshot(clip=max(boxes, key=lambda box: box["width"])), extension=".png")[..., :3]


@in_browser
def test_the_static_replay_plays_in_chromium_without_knotfield(browser, folder, recording, robot):
    from robots.base import BasePose

    static = StaticServer(folder)
    context = browser.new_context(viewport={"width": 960, "height": 640})
    try:
        page = context.new_page()
        page.goto(static.url)
        page.wait_for_url("**/viewer.html?playbackPath=replay.viser*", timeout=30_000)
        bar = page.locator('[role="slider"]').first
        bar.wait_for(state="attached", timeout=120_000)  # the recording is loaded and playing (thumb hidden)

        # playback advances: the time bar moves and the scene changes
        shot_a, time_a = canvas_shot(page), float(bar.get_attribute("aria-valuenow"))
        time.sleep(1.0)
        shot_b, time_b = canvas_shot(page), float(bar.get_attribute("aria-valuenow"))
        assert time_b != time_a  # (it may have looped back to 0)
        assert np.abs(shot_a.astype(int) - shot_b).mean() > 0.2

        # paused at t = 1.02 s (frame 30): the rope and the robot are where the run had them
        t = 1.02
        page.keyboard.press("Space")  # pause (the time box is then not redrawn while we type)
        clock = page.locator('input[inputmode="decimal"]').first
        for _ in range(5):
            clock.fill(f"{t}")
            time.sleep(0.5)
            if float(bar.get_attribute("aria-valuenow")) == pytest.approx(t, abs=0.01):
                break
        previous, deadline = None, time.time() + 60
        while time.time() < deadline:  # until the paused scene stops changing
            shot = canvas_shot(page)
            if previous is not None and np.array_equal(shot, previous):
                break
            previous = shot
            time.sleep(0.5)
        assert float(bar.get_attribute("aria-valuenow")) == pytest.approx(t, abs=0.01)
        h, w = shot.shape[:2]
        camera = knot_camera(recording)
        frame_time = np.floor(t * FPS + 1e-9) / FPS
        state = recording.state_at(frame_time)
        mask = rope_colored(shot)
        on_rope = near(mask, camera.project(state.rope, w, h)).mean()
        rope_box = camera.project(state.rope, w, h)
        rng = np.random.default_rng(0)
        elsewhere = rng.uniform((0, 0.3 * h), (w, h), size=(400, 2))
        far = np.min(np.linalg.norm(elsewhere[:, None] - rope_box[None], axis=2), axis=1) > 40
        off_rope = near(mask, elsewhere[far]).mean()
        assert on_rope >= 0.35 and off_rope <= 0.05, (on_rope, off_rope)  # (the hands hide some of it)

        robot.base_pose = BasePose(*state.base)
        q = robot.neutral()
        index = {n: i for i, n in enumerate(recording.joint_names)}
        for i, name in enumerate(robot.joint_names):
            if name in index:
                q[i] = state.q[index[name]]
        body = [robot.frame_position("torso", q), robot.frame_position("Head", q) + (0, 0, 0.05)]
        gray = shot.mean(axis=2)
        for x, y in np.round(camera.project(np.array(body), w, h)).astype(int):
            patch = gray[y - 6:y + 7, x - 6:x + 7]
            assert patch.size and (patch < 240).mean() > 0.6, "no robot drawn there"
        background = gray[int(0.92 * h):, : int(0.1 * w)]  # the floor in a corner, far from the robot
        assert (background < 240).mean() < 0.4
    finally:
        context.close()
        static.close()
        robot.base_pose = BasePose(0.0, 0.0, 0.0)


# ---------------------------------------------------------------- videos
def decode(path: Path) -> np.ndarray:
    import imageio.v3 as iio

    return np.stack([f[..., :3] for f in iio.imiter(path)])


@in_browser
def test_share_renders_an_h264_mp4_and_a_gif(run_file, recording, tmp_path):
    import imageio.v3 as iio

    mp4, gif = tmp_path / "unknot.mp4", tmp_path / "unknot.gif"
    fps = 1.0  # few frames: each takes 0.2-0.8 s to render in software WebGL
    done = knotfield("share", str(run_file), "--video", str(mp4), "--gif", str(gif), "--size", "320x240",
                     "--fps", f"{fps:g}")
    assert done.returncode == 0, done.stderr
    expected = len(frame_times(recording.duration + END_HOLD, fps))
    frames = decode(mp4)
    meta = iio.immeta(mp4)
    assert meta["codec"] == "h264" and meta["fps"] == pytest.approx(fps)
    assert frames.shape == (expected, 240, 320, 3)
    held = int(END_HOLD * fps)  # the still frames at the end
    changes = [np.abs(frames[i].astype(int) - frames[i + 1]).mean() for i in range(0, expected - 1 - held)]
    assert min(changes) > 0.05 and max(changes) > 0.5, changes  # the run moves from frame to frame
    top = frames[:, : 240 // 6].mean(axis=3)  # the caption's band: dark text, where the floor is light grey
    assert ((top < 110).mean(axis=(1, 2)) > 0.001).all()  # the caption is in every frame
    gif_frames = decode(gif)
    assert gif_frames.shape == (expected, 240, 320, 3)  # 1 fps <= the GIF's 15
    assert f"{expected} frames of 320x240 at {fps:g} fps" in done.stdout


# ---------------------------------------------------------------- the app's share buttons
@in_browser
def test_export_video_is_rendered_by_the_users_browser(browser, recording, robot):
    import viser

    from app.scene import RobotView
    from app.share.gui import fit_size
    from app.timeline.panel import add_timeline_panel

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    knot_camera(recording).apply(server)  # the user looks at the knot
    view = RobotView(server, robot)
    panel = add_timeline_panel(server, robot, set_robot_q=view.pose)
    context = browser.new_context(viewport={"width": 640, "height": 400})
    try:
        panel.load(recording)
        page = context.new_page()
        page.goto(f"http://127.0.0.1:{server.get_port()}/?fixedDpr=1")
        page.get_by_role("button", name="Export video (MP4)").wait_for(timeout=60_000)
        client = next(iter(server.get_clients().values()))
        deadline = time.time() + 30
        while time.time() < deadline:
            try:
                fit_size(client.camera.image_width, client.camera.image_height)
                break
            except (AssertionError, ValueError):  # the browser has not sent its camera yet
                time.sleep(0.2)
        time.sleep(3.0)  # the robot's meshes load, the panel docks
        size = fit_size(client.camera.image_width, client.camera.image_height)
        mp4 = panel.share.video(client, fps=1.0)  # few frames: rendering in software WebGL is slow
        import imageio.v3 as iio

        frames = np.stack(list(iio.imiter(mp4, extension=".mp4")))
        assert frames.shape == (len(frame_times(recording.duration + END_HOLD, 1.0)), size[1], size[0], 3)
        assert np.abs(frames[0].astype(int) - frames[len(frames) // 2]).mean() > 0.3
        assert rope_colored(frames[len(frames) // 3]).sum() > 50  # the knot scene is in the frame
        assert panel.messages[-1][0] == "Video exported"
        assert server.scene.get_handle_by_name("/share/caption") is None  # the caption is gone again
    finally:
        context.close()
        panel.close()
        server.stop()


@in_browser
def test_the_apps_replay_exports_download_zips_that_play(browser, url, run_file, tmp_path):
    context = browser.new_context(viewport={"width": 1280, "height": 900}, accept_downloads=True)
    try:
        page = context.new_page()
        page.goto(url)
        page.get_by_text("Knot timeline").first.wait_for(timeout=60_000)
        with page.expect_file_chooser() as chooser:
            page.get_by_role("button", name="Load run (JSON)").click()
        chooser.value.set_files(str(run_file))
        page.get_by_text("Replaying an uploaded run of").first.wait_for(timeout=30_000)
        with page.expect_download(timeout=120_000) as download:
            page.get_by_role("button", name="Export replay (.zip)").click()
        archive = zipfile.ZipFile(io.BytesIO(Path(download.value.path()).read_bytes()))
        assert sorted(archive.namelist()) == sorted(f"knotfield_replay_0_1/{n}" for n in
                                                    ("README.txt", "index.html", "replay.viser", "viewer.html"))
        archive.extractall(tmp_path)

        page.get_by_text("Share", exact=True).first.click()  # the main panel's Share folder
        with page.expect_download(timeout=120_000) as download:
            page.get_by_role("button", name="Export insertion replay (.zip)").click()
        insertion = zipfile.ZipFile(io.BytesIO(Path(download.value.path()).read_bytes()))
        data = read_viser(insertion.read("knotfield_insertion/replay.viser"))
        names = {m.get("name") for _, m in data["messages"]}
        assert {"/field_lines", "/loop/wire", "/insertion/path", "/caption"} <= names
        arm = [t for t, m in data["messages"] if m["type"] == "SetOrientationMessage" and "/robot/" in m["name"]]
        assert len({round(t, 3) for t in arm}) > 3  # the arm plays the insertion
    finally:
        context.close()

    static = StaticServer(tmp_path / "knotfield_replay_0_1")
    page = browser.new_page()
    try:
        page.goto(static.url)
        page.locator('[role="slider"]').first.wait_for(state="attached", timeout=120_000)  # it plays
    finally:
        page.close()
        static.close()
