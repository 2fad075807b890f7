"""Fixtures shared by the real-browser tests: one ``knotfield serve`` and one chromium per session."""

from __future__ import annotations

import collections
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
START_TIMEOUT = 90.0  # [s] for `knotfield serve` to say it is ready


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Served:
    """A ``knotfield serve`` subprocess whose output is drained by a thread (the pipe never fills)."""

    def __init__(self, port: int, env: dict | None = None) -> None:
        self.url = f"http://127.0.0.1:{port}"
        self.output: collections.deque[str] = collections.deque(maxlen=200)
        self._ready = threading.Event()
        self.process = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--port", str(port)], cwd=ROOT,
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
        threading.Thread(target=self._drain, daemon=True).start()

    def _drain(self) -> None:
        for line in self.process.stdout:
            self.output.append(line)
            if "ready" in line:
                self._ready.set()

    def wait_ready(self, timeout: float = START_TIMEOUT) -> None:
        """Until the server says it is ready; fails (with its output) on exit or after ``timeout`` [s]."""
        deadline = time.monotonic() + timeout
        while not self._ready.wait(0.2):
            exited = self.process.poll() is not None
            if exited or time.monotonic() > deadline:
                self.stop()
                state = f"exited ({self.process.returncode})" if exited else f"was not ready within {timeout:.0f} s"
                pytest.fail(f"knotfield serve {state}; its output:\n{''.join(self.output)}")

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=10)


@pytest.fixture(scope="session")
def url():
    """A real ``knotfield serve`` subprocess on a free loopback port, until the session ends."""
    served = Served(free_port())
    served.wait_ready()
    yield served.url
    served.stop()


@pytest.fixture(scope="session")
def browser():
    """Headless Debian chromium driven by playwright (never a downloaded browser)."""
    from playwright.sync_api import sync_playwright

    from app.screenshot import CHROMIUM, CHROMIUM_ARGS

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()
