"""Screenshot of the default scene with headless Debian chromium (playwright).

``python -m app.screenshot [OUT.png]`` starts the app in-process on a free
local port, opens it in chromium with software WebGL, waits for the GUI and
the scene, and writes the PNG (default ``docs/screenshot.png``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def capture(url: str, out: Path, width: int = 1680, height: int = 900, settle: float = 6.0) -> None:
    """Open ``url`` and save a screenshot of the page to ``out``."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": width, "height": height})
        page.goto(url)
        page.get_by_text("Recompute").first.wait_for(timeout=60_000)
        time.sleep(settle)  # let software WebGL draw the robot meshes
        for close in page.locator(".mantine-Notification-closeButton").all():
            close.click()
        time.sleep(0.5)
        page.screenshot(path=str(out))
        browser.close()


def main(out: str = "docs/screenshot.png") -> int:
    from .serve import start

    server, app = start(port=0)
    app.worker.signal()  # a warm recompute, so the status shows a typical time
    app.worker.wait()
    try:
        capture(f"http://127.0.0.1:{server.get_port()}", Path(out))
    finally:
        app.close()
        server.stop()
    print(f"wrote {out} ({Path(out).stat().st_size / 1024:.0f} KB)")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
