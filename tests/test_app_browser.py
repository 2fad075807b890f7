"""Real-browser tests: headless Debian chromium (playwright) against a real
``knotfield serve`` subprocess on a free local port.

The server is shared by the whole session: every test puts back what it changes.
"""

from __future__ import annotations

import json
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from app.screenshot import CHROMIUM

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not Path(CHROMIUM).exists(), reason=f"Debian chromium is not installed at {CHROMIUM}"),
]
pytest.importorskip("playwright.sync_api", reason="the browser tests need playwright: pip install '.[test]'")

SETTLE = 30.0  # [s] generous bound for the app to commit and re-send (a busy 2-core machine; the bench times it)


def open_page(browser, url, width: int = 800, height: int = 600, draw: bool = True):
    """A page with the app loaded. ``draw=False``: from then on it acts as a background tab.

    Software WebGL in every extra page would starve a 2-core machine (measured:
    a fourth drawing page took 75 s to load). Pages that only check the GUI
    report themselves hidden and get no animation frames, as a background tab;
    the viser client then applies every incoming message at once (its path
    for hidden tabs, ``enqueueMessages`` in viser's client), so their GUI stays live.
    """
    context = browser.new_context(viewport={"width": width, "height": height}, accept_downloads=True)
    page = context.new_page()
    page.goto(url)
    page.get_by_text("Recompute").first.wait_for(timeout=120_000)
    if not draw:
        page.evaluate("""() => {
            Object.defineProperty(document, "hidden", {get: () => true});
            Object.defineProperty(document, "visibilityState", {get: () => "hidden"});
            window.requestAnimationFrame = () => 0;
        }""")
    return page


@pytest.fixture
def page(browser, url):
    """A page for the GUI tests: it draws until the app is loaded, then acts as a background tab (its GUI stays
    live; software WebGL drawing an 800x600 scene it never looks at cost the suite about a sixth of this module's
    time). The drawn scene is checked where it matters: the reconnect test here, the timeline and share tests."""
    page = open_page(browser, url, draw=False)
    yield page
    page.context.close()


def export_json(page) -> dict:
    with page.expect_download(timeout=30_000) as download:
        page.get_by_role("button", name="JSON", exact=True).click()
    return json.loads(Path(download.value.path()).read_text())


def number_box(page, label: str):
    """The input in the GUI row labelled ``label`` (the label's ``for`` does not name the input in viser 1.1.1)."""
    return page.locator(f'xpath=//label[normalize-space(.)="{label}"]/ancestor::div[.//input][1]//input').last


def type_into(page, label: str, text: str) -> None:
    box = number_box(page, label)
    box.click()
    box.press("Control+a")
    box.type(text, delay=20)


def readout(page) -> str:
    return page.locator("table", has_text="crossing from centre").first.inner_text()


def eventually(predicate, timeout: float = SETTLE) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.1)
    return predicate()


def test_page_shows_the_gui_with_alpha_beta_gamma(page):
    for label in ("α (in-plane)", "β (normal)", "γ step [m]", "Step limit", "Play insertion", "Reset loop",
                  "Reset start"):
        assert page.get_by_text(label, exact=True).first.is_visible()


def test_typed_alpha_changes_the_exported_trajectory_which_matches_the_schema(page):
    jsonschema = pytest.importorskip("jsonschema")
    from app.export import TRAJECTORY_SCHEMA

    before = export_json(page)
    jsonschema.validate(before, TRAJECTORY_SCHEMA)
    try:
        type_into(page, "α (in-plane)", "1.4")
        assert eventually(lambda: export_json(page)["parameters"]["alpha"] == 1.4)
        after = export_json(page)
        jsonschema.validate(after, TRAJECTORY_SCHEMA)
        assert [s["hand"] for s in after["arms"][0]["samples"]] != [s["hand"] for s in before["arms"][0]["samples"]]
    finally:
        type_into(page, "α (in-plane)", "1.0")
        assert eventually(lambda: export_json(page)["parameters"]["alpha"] == 1.0)


def test_bad_numbers_are_refused_with_the_range_and_every_page_shows_the_previous_value(page, browser, url):
    other = open_page(browser, url, 640, 480, draw=False)
    try:
        before = readout(page)
        for label, text, previous in (
            ("Resolution n", "100000", "64"), ("Resolution n", "4", "64"), ("Resolution n", "1e9", "64"),
            ("Step limit", "2.5", "400"), ("γ step [m]", "-0.01", "0.005"), ("α (in-plane)", "abc", "1.0"),
        ):
            type_into(page, label, text)
            notification = page.locator(".mantine-Notification-root", has_text=f"{label}: not applied").filter(
                has_text=repr(text)).first
            notification.wait_for(timeout=SETTLE * 1000)
            message = notification.inner_text()
            assert " from " in message and " to " in message, message  # the range
            assert eventually(lambda label=label, previous=previous:
                              number_box(page, label).input_value() == previous), label
            assert eventually(lambda label=label, previous=previous:
                              number_box(other, label).input_value() == previous), label
            assert readout(page) == before
    finally:
        other.context.close()


def test_a_second_page_sees_a_change_made_in_the_first(page, browser, url):
    other = open_page(browser, url, 640, 480, draw=False)
    try:
        type_into(page, "Step limit", "120")
        assert eventually(lambda: number_box(other, "Step limit").input_value() == "120")
        assert eventually(lambda: readout(other) == readout(page))
    finally:
        type_into(page, "Step limit", "400")
        assert eventually(lambda: number_box(other, "Step limit").input_value() == "400")
        other.context.close()


def test_pages_editing_at_once_all_converge_to_the_server_state(browser, url):
    pages = [open_page(browser, url, 640, 480, draw=False) for _ in range(4)]
    try:
        for round_ in range(3):  # each page types its own alpha and gamma three times in a row, interleaved
            for i, p in enumerate(pages):
                number_box(p, "α (in-plane)").fill(f"{1.1 + i + 0.2 * round_:.1f}")
                number_box(p, "γ step [m]").fill(f"{0.004 + 0.001 * i + 0.0002 * round_:.4f}")
        last_edit = time.monotonic()

        def values(label):
            return [number_box(p, label).input_value() for p in pages]

        def number(text: str) -> float | None:
            # Two pages typing at once can merge texts in a box ("3.54.5": another page's value arrived
            # between fill's select-all and its insert); the server refuses that and puts the value back.
            try:
                return float(text)
            except ValueError:
                return None

        def converged():  # every page shows the server's values (the export reads the server's state)
            truth = export_json(pages[0])["parameters"]
            return (all(number(v) == truth["alpha"] for v in values("α (in-plane)"))
                    and all(number(v) == truth["gamma"] for v in values("γ step [m]")))

        assert eventually(converged), (values("α (in-plane)"), values("γ step [m]"))
        took = time.monotonic() - last_edit
        truth = export_json(pages[0])["parameters"]
        assert eventually(lambda: len({readout(p) for p in pages}) == 1)
        print(f"4 pages converged {took:.2f} s after the last edit (alpha {truth['alpha']}, "
              f"gamma {truth['gamma']})")
    finally:
        def put_back(label: str, text: str) -> bool:
            # The server re-sends every value 0.5 s after the last edit; one arriving inside this fill merges
            # with it (as above), the server refuses the merged text and restores its value: type it again.
            if number_box(pages[0], label).input_value() != text:
                number_box(pages[0], label).fill(text)
            return all(number_box(p, label).input_value() == text for p in pages)

        restored = eventually(lambda: put_back("α (in-plane)", "1.0")) and eventually(
            lambda: put_back("γ step [m]", "0.005"))
        for p in pages:
            p.context.close()
        assert restored, "the pages did not come back to alpha 1.0 and gamma 0.005"


def test_reload_keeps_the_state_without_drift(page, browser, url):
    before = readout(page), number_box(page, "Resolution n").input_value()
    for _ in range(3):
        page.reload()
        page.get_by_text("Recompute").first.wait_for(timeout=60_000)
        assert eventually(lambda: (readout(page), number_box(page, "Resolution n").input_value()) == before)


def test_play_turns_into_stop_and_reports_next_to_it(page):
    before = readout(page)
    type_into(page, "Hand speed cap [m/s]", "0.02")  # a slow play: about 6 s
    try:
        assert eventually(lambda: number_box(page, "Hand speed cap [m/s]").input_value() == "0.02")
        # the server has the slower cap (the readout's times grew) before Play: a click that overtook the
        # typed value played at the old cap, and that short play could end before the panel showed Stop
        assert eventually(lambda: readout(page) != before, 60)
        page.get_by_role("button", name="Play insertion").click()
        page.get_by_role("button", name="Stop", exact=True).wait_for(timeout=SETTLE * 1000)
        page.get_by_text("playing:").first.wait_for(timeout=SETTLE * 1000)  # the report may come a message later
        page.get_by_role("button", name="Play insertion").wait_for(timeout=120_000)
        assert page.get_by_text("played:").first.is_visible()
    finally:
        type_into(page, "Hand speed cap [m/s]", "0.1")
        assert eventually(lambda: number_box(page, "Hand speed cap [m/s]").input_value() == "0.1")
    assert eventually(lambda: readout(page) == before)  # playing changed nothing


def test_malformed_loop_upload_is_reported_and_the_server_still_answers(page, url):
    with page.expect_file_chooser() as chooser:
        page.get_by_role("button", name="Import loop (JSON)").click()
    chooser.value.set_files(
        files=[{"name": "bad.json", "mimeType": "application/json", "buffer": b'{"control_points": [[0, 0, 0]]'}])
    page.get_by_text("Not imported").first.wait_for(timeout=20_000)
    assert page.get_by_text("not valid JSON").first.is_visible()
    # over the 1 MB limit: refused when the browser announces the size, and the button works again
    with page.expect_file_chooser() as chooser:
        page.get_by_role("button", name="Import loop (JSON)").click()
    chooser.value.set_files(files=[{"name": "big.json", "mimeType": "application/json", "buffer": b" " * 3_000_000}])
    page.get_by_text("over the limit of 1.0 MB; nothing was read").first.wait_for(timeout=20_000)
    assert eventually(lambda: page.get_by_role("button", name="Import loop (JSON)").is_enabled())
    assert urllib.request.urlopen(url, timeout=10).status == 200
    assert export_json(page)["format"] == "knotfield.trajectory"  # the app still computes


def test_importing_a_loop_shows_custom_and_reset_loop_brings_the_default_back(page):
    from app.export import loop_json
    from app.state import preset_points

    before = readout(page)
    points = preset_points("trefoil") + np.array([0.0, 0.0, 0.02])
    with page.expect_file_chooser() as chooser:
        page.get_by_role("button", name="Import loop (JSON)").click()
    chooser.value.set_files(files=[{"name": "loop.json", "mimeType": "application/json",
                                    "buffer": loop_json(points, 96)}])
    page.get_by_text("Loop imported").first.wait_for(timeout=20_000)
    preset = number_box(page, "Preset")
    assert eventually(lambda: preset.input_value() == "custom")
    assert eventually(lambda: number_box(page, "Resolution n").input_value() == "96")
    page.get_by_role("button", name="Reset loop").click()
    assert eventually(lambda: preset.input_value() == "circle" and readout(page) == before)
    assert number_box(page, "Resolution n").input_value() == "64"


def field_line_pixels(page) -> int:
    """Pixels of the 3D view in the field lines' colours (the bluish part of the log |B| palette).

    Nothing else in the scene is bluish and saturated; grey (uncoloured) lines count nothing.
    """
    import io

    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")).astype(int)
    spread = image.max(axis=-1) - image.min(axis=-1)
    return int(((spread > 25) & (image[..., 2] >= image[..., 0])).sum())


def settled_field_line_pixels(page, timeout: float = 90.0) -> int:
    """:func:`field_line_pixels` once software WebGL has drawn the scene: over 1000, and two screenshots a
    second apart within 5 % of each other (a page still drawing gives a growing count)."""
    deadline = time.monotonic() + timeout
    last = field_line_pixels(page)
    while time.monotonic() < deadline:
        time.sleep(1.0)
        now = field_line_pixels(page)
        if now > 1000 and abs(now - last) <= 0.05 * now:
            return now
        last = now
    raise AssertionError(f"the fresh page's field lines never settled: {last} pixels after {timeout:g} s")


def hide_panels(page) -> None:
    """Hide everything but the 3D view (panels, text, notifications) so the screenshot shows the scene alone."""
    page.add_style_tag(content="* { visibility: hidden !important; } canvas { visibility: visible !important; }")


def test_a_page_reconnecting_after_a_server_restart_gets_the_full_scene(browser, tmp_path):
    """The restarted server compiles its field kernels afresh (as after an install), so its scene is drawn
    long after it was created while the page has already reconnected: the case where the field lines
    came back grey and the path was missing."""
    import os

    from tests.conftest import Served, free_port

    port = free_port()
    served = Served(port)
    served.wait_ready()
    page = None
    try:
        page = open_page(browser, served.url, 900, 700)
        type_into(page, "α (in-plane)", "2.0")
        assert eventually(lambda: export_json(page)["parameters"]["alpha"] == 2.0)
        served.stop()
        served = Served(port, env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)})  # the page reconnects itself
        served.wait_ready(180)
        assert eventually(lambda: number_box(page, "α (in-plane)").input_value() == "1.0", 120)  # replayed
        hide_panels(page)
        fresh_page = open_page(browser, served.url, 900, 700)
        hide_panels(fresh_page)
        fresh = settled_field_line_pixels(fresh_page)
        fresh_page.context.close()
        # the reconnected page had the whole wait for the fresh one to draw; grey lines (the bug) stay about a tenth
        assert eventually(lambda: field_line_pixels(page) > 0.6 * fresh, 20)
        print(f"field-line pixels: reconnected page {field_line_pixels(page)}, fresh page {fresh}")
    finally:
        if page is not None:
            page.context.close()
        served.stop()
