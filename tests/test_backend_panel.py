"""The "Real robot" panel (app/robot_panel.py) on an in-process viser server.

The arming and tab-closing test uses headless Debian chromium (playwright)
when it is installed; the others drive the GUI handles from Python.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

viser = pytest.importorskip("viser")

import robots  # noqa: E402
from app.robot_panel import add_robot_panel  # noqa: E402
from robots.backends import ConnectionState, SimulatedBackend  # noqa: E402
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
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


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
    from tests.test_backend_naoqi import LoopbackNao

    nao = LoopbackNao()
    virtual = Virtual()
    panel = add_robot_panel(server, virtual, url=nao.url)
    try:
        assert wait_for(lambda: panel.backend.status.connected, 3.0) is not None
        assert wait_for(lambda: "latency" in panel.status.content and "🟢" in panel.status.content, 2.0)
        panel.arm(FakeClient(1))
        virtual.q["RElbowRoll"] = 1.0
        assert wait_for(lambda: nao.motion.angles["RElbowRoll"] == 1.0, 2.0) is not None
        nao.kill()
        assert wait_for(lambda: "lost" in panel.status.content, 1.5) is not None
        assert not panel.backend.armed
    finally:
        panel.close()
        nao.stop()


@pytest.mark.browser
def test_a_real_browser_arms_and_closing_its_tab_disarms(server, request):
    from app.screenshot import CHROMIUM

    if not Path(CHROMIUM).exists():
        pytest.skip(f"Debian chromium is not installed at {CHROMIUM}")
    browser = request.getfixturevalue("browser")  # the session's chromium (tests/conftest.py)
    virtual = Virtual()
    panel = add_robot_panel(server, virtual)
    try:
        page = browser.new_page()
        page.goto(f"http://127.0.0.1:{server.get_port()}")
        page.get_by_text("Real robot").first.click()
        page.get_by_role("button", name="Arm", exact=True).click()
        assert wait_for(lambda: panel.backend.armed, 10.0) is not None
        virtual.q["LShoulderPitch"] = 1.25
        assert wait_for(lambda: panel.backend.measured()["LShoulderPitch"] == 1.25, 3.0) is not None
        page.get_by_role("button", name="Disarm", exact=True).wait_for(timeout=5_000)
        start = time.monotonic()
        page.close()
        assert wait_for(lambda: not panel.backend.armed, 5.0) is not None
        print(f"\ntab closed -> disarmed in {(time.monotonic() - start) * 1000:.0f} ms")
    finally:
        panel.close()
