"""Real-browser tests: headless Debian chromium (playwright) against a real
``knotfield serve`` subprocess on a free local port."""

from __future__ import annotations

import json
import time
import urllib.request
from pathlib import Path

import pytest

from app.screenshot import CHROMIUM

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not Path(CHROMIUM).exists(), reason=f"Debian chromium is not installed at {CHROMIUM}"),
]
pytest.importorskip("playwright.sync_api", reason="the browser tests need playwright: pip install '.[test]'")

@pytest.fixture
def page(browser, url):
    context = browser.new_context(viewport={"width": 800, "height": 600}, accept_downloads=True)
    page = context.new_page()
    page.goto(url)
    page.get_by_text("Recompute").first.wait_for(timeout=60_000)
    yield page
    context.close()


def export_json(page) -> dict:
    with page.expect_download(timeout=30_000) as download:
        page.get_by_role("button", name="JSON", exact=True).click()
    return json.loads(Path(download.value.path()).read_text())


def number_box(page, label: str):
    """The number input in the GUI row labelled ``label``."""
    return page.locator(f'xpath=//*[normalize-space(text())="{label}"]/ancestor::div[.//input][1]//input').last


def test_page_shows_the_gui_with_alpha_beta_gamma(page):
    for label in ("α (in-plane)", "β (normal)", "γ step [m]", "Step limit", "Play insertion"):
        assert page.get_by_text(label, exact=True).first.is_visible()


def test_alpha_slider_changes_the_exported_trajectory_which_matches_the_schema(page):
    jsonschema = pytest.importorskip("jsonschema")
    from app.export import TRAJECTORY_SCHEMA

    before = export_json(page)
    jsonschema.validate(before, TRAJECTORY_SCHEMA)
    slider = page.locator('xpath=//label[normalize-space(.)="α (in-plane)"]/ancestor::div[.//*[@role="slider"]][1]'
                          '//*[@role="slider"]').first
    slider.focus()
    for _ in range(40):  # 0.01 per key press
        slider.press("ArrowRight")
    deadline = time.time() + 20
    after = before
    while time.time() < deadline and after["parameters"]["alpha"] == before["parameters"]["alpha"]:
        time.sleep(0.3)
        after = export_json(page)
    jsonschema.validate(after, TRAJECTORY_SCHEMA)
    assert after["parameters"]["alpha"] > before["parameters"]["alpha"]
    assert [s["hand"] for s in after["arms"][0]["samples"]] != [s["hand"] for s in before["arms"][0]["samples"]]


def test_malformed_loop_upload_is_reported_and_the_server_still_answers(page, url):
    with page.expect_file_chooser() as chooser:
        page.get_by_role("button", name="Import loop (JSON)").click()
    chooser.value.set_files(
        files=[{"name": "bad.json", "mimeType": "application/json", "buffer": b'{"control_points": [[0, 0, 0]]'}])
    page.get_by_text("Not applied").first.wait_for(timeout=20_000)
    assert page.get_by_text("not valid JSON").first.is_visible()
    assert urllib.request.urlopen(url, timeout=10).status == 200
    assert export_json(page)["format"] == "knotfield.trajectory"  # the app still computes


def test_a_second_page_sees_a_change_made_in_the_first(page, browser, url):
    other = browser.new_page(viewport={"width": 640, "height": 480})
    other.goto(url)
    other.get_by_text("Recompute").first.wait_for(timeout=60_000)
    limit = number_box(page, "Step limit")
    limit.fill("120")
    limit.press("Enter")
    theirs = number_box(other, "Step limit")
    deadline = time.time() + 20
    while time.time() < deadline and theirs.input_value() != "120":
        time.sleep(0.2)
    assert theirs.input_value() == "120"
    other.close()
