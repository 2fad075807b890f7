"""The latest-only recompute worker.

GUI callbacks never compute: they change the state and call
:meth:`Worker.signal`, which only bumps a generation counter and sets an
event. One thread wakes, reads the latest state and runs the job; signals
that arrive meanwhile collapse into one more run, so a fast drag never
builds a backlog.
"""

from __future__ import annotations

import threading
import traceback
from collections.abc import Callable


class Worker:
    """Runs ``job()`` on its own thread whenever signalled, latest-only.

    Args:
        job: The recompute (reads the current state itself).
        on_error: Called with the exception when ``job`` raises; the worker
            keeps running.
    """

    def __init__(self, job: Callable[[], None], on_error: Callable[[BaseException], None]) -> None:
        self._job = job
        self._on_error = on_error
        self._wake = threading.Event()
        self._done = threading.Condition()
        self._requested = 0  # generation asked for
        self._completed = 0  # generation whose run has finished
        self._stopping = False
        self._thread = threading.Thread(target=self._run, name="knotfield-worker", daemon=True)
        self._thread.start()

    def signal(self) -> int:
        """Ask for a recompute; returns the generation that will include this change."""
        with self._done:
            self._requested += 1
            generation = self._requested
        self._wake.set()
        return generation

    def wait(self, generation: int | None = None, timeout: float = 10.0) -> bool:
        """Block until ``generation`` (default: the latest asked for) is done; False on timeout."""
        with self._done:
            target = self._requested if generation is None else generation
            return self._done.wait_for(lambda: self._completed >= target, timeout)

    def stop(self) -> None:
        self._stopping = True
        self._wake.set()
        self._thread.join(timeout=5.0)

    def _run(self) -> None:
        while True:
            self._wake.wait()
            if self._stopping:
                return
            self._wake.clear()
            with self._done:
                generation = self._requested
            try:
                self._job()
            except Exception as error:  # report and keep serving
                traceback.print_exc()
                self._on_error(error)
            with self._done:
                self._completed = generation
                self._done.notify_all()
