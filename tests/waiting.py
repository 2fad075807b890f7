"""Bounded polling for tests that watch threads or other processes."""

from __future__ import annotations

import time


def wait_for(predicate, timeout: float) -> float | None:
    """Seconds until ``predicate()`` holds, or None after ``timeout`` [s]."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if predicate():
            return time.monotonic() - start
        time.sleep(0.002)
    return None
