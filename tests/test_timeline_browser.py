"""Timeline panel in a real browser: headless Debian chromium (playwright) against a real
``knotfield serve`` (fixtures in conftest.py)."""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import pytest

from app.screenshot import CHROMIUM

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not Path(CHROMIUM).exists(), reason=f"Debian chromium is not installed at {CHROMIUM}"),
]
pytest.importorskip("playwright.sync_api", reason="the browser tests need playwright: pip install '.[test]'")

STEP_7 = "7 Arm 1 passes R0 through the rope loop"


@pytest.fixture(scope="module")
def page(browser, url):
    context = browser.new_context(viewport={"width": 1280, "height": 900}, accept_downloads=True)
    page = context.new_page()
    page.goto(url)
    page.get_by_text("Knot timeline").first.wait_for(timeout=60_000)
    yield page
    context.close()


def row_input(page, label: str, kind: str = "input"):
    """The input (or ``[role=slider]``) in the GUI row labelled ``label``."""
    inner = "//input" if kind == "input" else '//*[@role="slider"]'
    return page.locator(f'xpath=//label[normalize-space(text())="{label}"]/ancestor::div[.{inner}][1]{inner}').first


def select(page, label: str, option: str, exact: bool = True) -> None:
    row_input(page, label).click()
    page.get_by_role("option", name=option, exact=exact).first.click()


def highlighted(page) -> list[str]:
    return [t.strip() for t in page.locator("td strong").all_inner_texts() if "▶" in t]


def test_tie_3_1_scrub_to_step_7_and_export(page):
    select(page, "Knot", "3_1 trefoil")
    autoplay = row_input(page, "Play when a run finishes")
    if autoplay.is_checked():
        autoplay.click()  # scrub a still scene: no playback racing the slider below
    page.get_by_role("button", name="Run", exact=True).click()
    # the result badge ("VERIFIED · 3_1 trefoil: verified ..." or a clear failure message), not the run status
    # line, which also names the knot
    badge = page.get_by_text(re.compile(r"(VERIFIED|NOT TIED) · 3_1 trefoil: ")).first
    badge.wait_for(timeout=180_000)
    outcome = badge.inner_text()

    select(page, "Go to step", f"{STEP_7} · insertion", exact=False)
    deadline = time.time() + 20
    while time.time() < deadline and highlighted(page) != [f"▶ {STEP_7}"]:
        time.sleep(0.2)
    assert highlighted(page) == [f"▶ {STEP_7}"]
    slider = row_input(page, "Time [s]", kind="slider")
    before, deadline = None, time.time() + 10
    while time.time() < deadline:  # the browser's slider has caught up with the jump to step 7
        value = float(slider.get_attribute("aria-valuenow"))
        if value == before:
            break
        before = value
        time.sleep(0.3)
    slider.focus()
    slider.press("ArrowRight")  # one control tick later: still step 7
    deadline = time.time() + 10
    while time.time() < deadline and float(slider.get_attribute("aria-valuenow")) == before:
        time.sleep(0.1)
    assert float(slider.get_attribute("aria-valuenow")) > before
    time.sleep(0.5)
    assert highlighted(page) == [f"▶ {STEP_7}"]
    assert page.get_by_text("insertion target: the rope's own loop").first.is_visible()

    with page.expect_download(timeout=60_000) as download:
        page.get_by_role("button", name="Export run (JSON)").click()
    data = json.loads(Path(download.value.path()).read_text())
    from app.timeline.recording import Recording

    run = Recording.from_export(data)  # validates the whole file
    assert run.knot == "3_1" and data["knot"] == "3_1"
    assert any(r.step == "7" and r.action == "insertion" for r in run.rows)
    assert set(data) >= {"knot", "identified", "success", "steps", "joint_trajectory", "hand_paths",
                         "rope_final", "rope_states", "timeline"}
    with page.expect_download(timeout=60_000) as download:
        page.get_by_role("button", name="Export steps (CSV)").click()
    assert Path(download.value.path()).read_text().startswith("index,step,name,action")

    assert "3_1 trefoil: verified" in outcome, f"the trefoil was not verified: {outcome}"
