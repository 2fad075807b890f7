"""The "Real robot" panel (app/robot_panel.py) on an in-process viser server.

The browser tests (arming and closing the tab, Connect to a NAOqi robot on
loopback, uploads over the size limit) use headless Debian chromium through
playwright; the others drive the panel from Python.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

viser = pytest.importorskip("viser")

import robots  # noqa: E402
from app.robot_panel import add_robot_panel  # noqa: E402
from robots.backends import ConnectionState, SimulatedBackend  # noqa: E402
from tests.loopback_nao import LoopbackNao  # noqa: E402
from tests.waiting import wait_for  # noqa: E402

ROBOT = robots.load_nao()




class Virtual:
    """The virtual robot's configuration, as the app would expose it."""

    def __init__(self) -> None:
        self.q = ROBOT.to_cfg(ROBOT.neutral())

    def __call__(self) -> dict[str, float]:
        return dict(self.q)


class FakeClient:
    def __init__(self, client_id: int) -> None:
        self.client_id = client_id
        self.notes = []

    def add_notification(self, title, body, **_):
        self.notes.append((title, body))


@pytest.fixture
def server():
    from app.access import start_server

    s, _ = start_server("127.0.0.1", 0, verbose=False)  # as knotfield serve does: own pages only
    yield s
    s.stop()


def chromium_page(request):
    from app.screenshot import CHROMIUM

    if not Path(CHROMIUM).exists():
        pytest.skip(f"Debian chromium is not installed at {CHROMIUM}")
    return request.getfixturevalue("browser").new_page()  # the session's chromium (tests/conftest.py)


@pytest.fixture
def panel(server):
    virtual = Virtual()
    p = add_robot_panel(server, virtual, url=None, speed_fraction=0.5)
    p.virtual = virtual
    yield p
    p.close()


def test_the_virtual_robot_drives_the_backend_only_when_armed(panel):
    backend = panel.backend
    assert isinstance(backend, SimulatedBackend) and backend.status.state is ConnectionState.CONNECTED
    panel.virtual.q["LShoulderPitch"] = 1.2
    time.sleep(0.2)
    assert backend.transmitted == [] and not backend.armed
    client = FakeClient(7)
    panel.toggle_arm(client)
    assert backend.armed
    assert wait_for(lambda: backend.measured()["LShoulderPitch"] == 1.2, 2.0) is not None
    panel.virtual.q["LShoulderPitch"] = 1.1
    panel.virtual.q["LKneePitch"] = 1.0  # not an arm joint: never sent
    assert wait_for(lambda: backend.measured()["LShoulderPitch"] == 1.1, 2.0) is not None
    assert all("LKneePitch" not in c for c in backend.transmitted)
    assert "ARMED" in panel.status.content or wait_for(lambda: "ARMED" in panel.status.content, 1.0) is not None
    assert "| LShoulderPitch | +1.100 | +1.100 | +1.100 |" in panel.angles.content or \
        wait_for(lambda: "| LShoulderPitch | +1.100 | +1.100 | +1.100 |" in panel.angles.content, 1.0) is not None
    panel.toggle_arm(client)
    assert not backend.armed
    n = len(backend.transmitted)
    panel.virtual.q["LShoulderPitch"] = 1.3
    time.sleep(0.2)
    assert len(backend.transmitted) == n


def test_a_refused_jump_is_reported_and_move_to_goes_there_slowly(panel):
    backend = panel.backend
    panel.arm(FakeClient(1))
    panel.virtual.q["LShoulderPitch"] = 0.2  # 1.2 rad from the robot
    assert wait_for(lambda: backend.status.refused >= 1, 1.0) is not None
    assert wait_for(lambda: "would jump" in panel.status.content, 1.0) is not None
    assert backend.measured()["LShoulderPitch"] == pytest.approx(ROBOT.to_cfg(ROBOT.neutral())["LShoulderPitch"])
    panel.move_to_virtual()
    assert wait_for(lambda: backend.measured()["LShoulderPitch"] == 0.2, 3.0) is not None


def test_closing_the_arming_tab_or_the_last_tab_disarms(panel, server):
    panel.arm(FakeClient(3))
    panel._on_client_disconnect(FakeClient(4))  # not the arming tab, but no tab remains
    assert not panel.backend.armed and "last browser tab" in panel.messages[-1]
    panel.arm(FakeClient(3))
    panel._on_client_disconnect(FakeClient(3))
    assert not panel.backend.armed and "tab that armed it" in panel.messages[-1]


def test_bad_urls_are_reported_and_the_simulation_keeps_working(panel):
    client = FakeClient(1)
    old = panel.backend
    panel.connect("http://nao.local", client)
    assert panel.backend is old and "tcp://HOST:9559" in client.notes[-1][1]


def test_dry_run_upload_reports_what_would_be_sent(panel):
    trajectory = ROBOT.track("left", ROBOT.hand_position("left", ROBOT.neutral()) + [[0.02, 0.0, 0.03]])
    panel.dry.value = True
    panel.play_upload(FakeClient(1), json.dumps(trajectory.to_dict()).encode())
    assert "would send" in panel.report.content and panel.backend.transmitted == []


def test_upload_playback_plays_on_the_armed_robot(panel):
    trajectory = ROBOT.track("left", ROBOT.hand_position("left", ROBOT.neutral()) + [[0.02, 0.0, 0.03]])
    panel.dry.value = False
    with pytest.raises(ValueError, match="arm"):
        panel.play_upload(FakeClient(1), json.dumps(trajectory.to_dict()).encode())
    panel.arm(FakeClient(1))
    panel.play_upload(FakeClient(1), json.dumps(trajectory.to_dict()).encode())
    assert wait_for(lambda: "completed" in panel.report.content, 5.0) is not None, panel.report.content
    last = ROBOT.to_cfg(trajectory.positions[-1])
    assert panel.backend.measured()["LElbowRoll"] == pytest.approx(last["LElbowRoll"], abs=1e-12)


def test_the_panel_drives_a_naoqi_robot_on_loopback(server):
    pytest.importorskip("qi")
    nao = LoopbackNao()
    virtual = Virtual()
    panel = add_robot_panel(server, virtual, url=nao.url)
    try:
        assert wait_for(lambda: panel.backend.status.connected, 20.0) is not None
        assert wait_for(lambda: "latency" in panel.status.content and "🟢" in panel.status.content, 10.0)
        panel.arm(FakeClient(1))
        virtual.q["RElbowRoll"] = 1.0
        assert wait_for(lambda: nao.angles()["RElbowRoll"] == 1.0, 10.0) is not None
        nao.kill()
        assert wait_for(lambda: "lost" in panel.status.content, 10.0) is not None
        assert not panel.backend.armed
    finally:
        panel.close()
        nao.stop()


def test_stop_playback_cancels_a_playing_trajectory(panel):
    q = ROBOT.neutral()
    start = ROBOT.hand_position("left", q)
    trajectory = ROBOT.track("left", start + np.linspace(0, 1, 40)[:, None] * np.array([0.04, 0.0, 0.06]))
    document = trajectory.to_dict()
    document["times"] = [60.0 * t / document["times"][-1] for t in document["times"]]  # a slow, minute-long play
    panel.dry.value = False
    panel.arm(FakeClient(1))
    panel.play_upload(FakeClient(1), json.dumps(document).encode())
    assert wait_for(lambda: panel._playing(), 5.0) is not None
    assert panel.stop_playback("stopped by the user")
    assert not panel._playing() and panel.backend.armed  # cancelled; still armed for the virtual robot
    assert wait_for(lambda: "stop requested" in panel.report.content, 5.0) is not None


def test_connect_disarms_and_closes_the_old_backend_first(server):
    pytest.importorskip("qi")
    first, second = LoopbackNao(), LoopbackNao()
    virtual = Virtual()
    panel = add_robot_panel(server, virtual, url=first.url)
    try:
        assert wait_for(lambda: panel.backend.status.connected, 20.0) is not None
        old = panel.backend
        panel.arm(FakeClient(1))
        panel.connect(second.url, FakeClient(1))
        assert old.status.state is ConnectionState.DISCONNECTED and not old.armed
        polls = first.ask("polls")
        time.sleep(1.0)
        assert first.ask("polls") == polls  # the old robot is no longer polled
        assert wait_for(lambda: panel.backend.status.connected and panel.backend.url == second.url, 20.0)
        assert not panel.backend.armed  # a new connection starts disarmed
        client = FakeClient(1)
        panel.connect("ftp://nao.local", client)  # malformed: refused, the connection stays
        assert "tcp://HOST:9559" in client.notes[-1][1] and panel.backend.url == second.url
    finally:
        panel.close()
        first.stop()
        second.stop()


@pytest.mark.browser
def test_a_real_browser_arms_and_closing_its_tab_disarms(server, request):
    virtual = Virtual()
    panel = add_robot_panel(server, virtual)
    try:
        page = chromium_page(request)
        page.goto(f"http://127.0.0.1:{server.get_port()}")
        page.get_by_text("Real robot").first.click()
        page.get_by_role("button", name="Arm", exact=True).click()
        assert wait_for(lambda: panel.backend.armed, 30.0) is not None
        virtual.q["LShoulderPitch"] = 1.25
        assert wait_for(lambda: panel.backend.measured()["LShoulderPitch"] == 1.25, 10.0) is not None
        page.get_by_role("button", name="Disarm", exact=True).wait_for(timeout=10_000)
        start = time.monotonic()
        page.close()
        assert wait_for(lambda: not panel.backend.armed, 10.0) is not None
        print(f"\ntab closed -> disarmed in {(time.monotonic() - start) * 1000:.0f} ms")
    finally:
        panel.close()


@pytest.mark.browser
def test_connect_in_a_real_browser_switches_to_a_naoqi_robot(server, request):
    pytest.importorskip("qi")
    nao = LoopbackNao()
    virtual = Virtual()
    panel = add_robot_panel(server, virtual)  # starts on the simulated robot
    simulated = panel.backend
    try:
        page = chromium_page(request)
        page.goto(f"http://127.0.0.1:{server.get_port()}")
        page.get_by_text("Real robot").first.click()
        # viser's label is not tied to its input (for= names another id): find the input in the label's row
        url_box = page.locator("xpath=//label[text()='Robot URL']/ancestor::div[contains(@class,'mantine-Flex-root')]"
                               "[1]//input")
        url_box.fill(nao.url)
        url_box.press("Enter")
        assert wait_for(lambda: panel.url.value == nao.url, 10.0) is not None
        page.get_by_role("button", name="Connect", exact=True).click()
        assert wait_for(lambda: panel.backend is not simulated and panel.backend.status.connected, 30.0) is not None
        assert simulated.status.state is ConnectionState.DISCONNECTED
        page.get_by_text(f"{nao.url}: 🟢 connected").first.wait_for(timeout=20_000)
        page.get_by_role("button", name="Arm", exact=True).click()
        assert wait_for(lambda: panel.backend.armed, 20.0) is not None
        virtual.q["LElbowRoll"] = -1.0
        assert wait_for(lambda: nao.angles()["LElbowRoll"] == -1.0, 20.0) is not None
        page.get_by_role("button", name="Disarm", exact=True).click()
        assert wait_for(lambda: not panel.backend.armed, 10.0) is not None
        sent = len(nao.commands())
        virtual.q["LElbowRoll"] = -0.9
        time.sleep(0.5)
        assert len(nao.commands()) == sent  # Disarm reached the NAOqi backend
        page.close()
    finally:
        panel.close()
        nao.stop()


@pytest.mark.browser
def test_an_upload_over_the_limit_is_refused_before_it_is_read(server, request, tmp_path):
    from app import robot_panel

    virtual = Virtual()
    panel = add_robot_panel(server, virtual)
    big = tmp_path / "huge_run.json"
    with big.open("wb") as f:  # 3x the limit, announced as such by the browser
        f.truncate(3 * robot_panel.MAX_TRAJECTORY_BYTES)
    small = tmp_path / "run.json"
    small.write_text(json.dumps(ROBOT.track("left", [ROBOT.hand_position("left", ROBOT.neutral())]).to_dict()))
    try:
        page = chromium_page(request)
        page.goto(f"http://127.0.0.1:{server.get_port()}")
        page.get_by_text("Real robot").first.click()
        rss = _rss_bytes()
        with page.expect_file_chooser() as chooser:
            page.get_by_role("button", name="Play trajectory (JSON)").click()
        chooser.value.set_files(str(big))
        page.get_by_text("over the limit of 20.0 MB; nothing was read").first.wait_for(timeout=60_000)
        time.sleep(2.0)  # let the refused parts arrive (and be dropped)
        grown = _rss_bytes() - rss
        print(f"\nserver RSS grew {grown / 1e6:.1f} MB while a {big.stat().st_size / 1e6:.0f} MB upload was refused")
        assert grown < robot_panel.MAX_TRAJECTORY_BYTES  # nothing buffered
        with page.expect_file_chooser() as chooser:  # the button works again
            page.get_by_role("button", name="Play trajectory (JSON)").click()
        chooser.value.set_files(str(small))
        assert wait_for(lambda: "would send" in panel.report.content, 30.0) is not None
        assert panel.upload.handle.value.content == b""  # the file is not kept once handled
        page.close()
    finally:
        panel.close()


def _rss_bytes() -> int:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS in /proc/self/status")
