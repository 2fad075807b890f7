"""Playback and scrubbing on one thread: the latest requested time is drawn, nothing queues.

The time source is a monotonic clock (by default the wall clock,
``time.perf_counter``): while playing, each frame shows
``t = anchor + (now - anchor_wall) * speed``, so a slow frame is simply
skipped (frames are dropped, the replay never falls behind). Seeks
(:meth:`Player.seek`) collapse: a fast scrub draws only the latest time.
All drawing happens on this thread, so two frames are never drawn at once.
"""

from __future__ import annotations

import collections
import threading
import time
import traceback
from collections.abc import Callable


class Player:
    """Draws ``render(t, playing)`` for the current time, playing at ``speed`` x real time.

    Args:
        render: Draws the scene at ``t`` [s]; called on the player's thread only.
        fps: Frames per second while playing (an upper bound).
        on_playing: Called with the new playing state when playback starts or stops
            (also when it reaches the end without looping).
        clock: The time source [s]; monotonic. Tests pass a clock they advance by hand.
    """

    def __init__(self, render: Callable[[float, bool], None], fps: float = 30.0,
                 on_playing: Callable[[bool], None] | None = None,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self._render, self._period, self._on_playing = render, 1.0 / fps, on_playing
        self._clock = clock
        self._lock = threading.Condition()
        self._wake = threading.Event()
        self._time = 0.0
        self._duration = 0.0
        self._speed = 1.0
        self._loop = False
        self._playing = False
        self._anchor = (0.0, 0.0)  # (time [s], wall clock [s]) at the last (re)start
        self._requested = 0
        self._rendered = 0
        self._stopping = False
        self.frames = 0
        self.lag: collections.deque[float] = collections.deque(maxlen=2000)  # [s] behind the clock per frame
        self.render_ms: collections.deque[float] = collections.deque(maxlen=2000)
        self._thread = threading.Thread(target=self._run, name="timeline-player", daemon=True)
        self._thread.start()

    # ---------------------------------------------------------------- properties
    @property
    def time(self) -> float:
        with self._lock:
            return self._time

    @property
    def duration(self) -> float:
        return self._duration

    @duration.setter
    def duration(self, value: float) -> None:
        with self._lock:
            self._duration = max(0.0, float(value))
            self._time = min(self._time, self._duration)

    @property
    def playing(self) -> bool:
        return self._playing

    @property
    def speed(self) -> float:
        return self._speed

    @speed.setter
    def speed(self, value: float) -> None:
        if not (value > 0):
            raise ValueError(f"speed must be positive, got {value!r}")
        with self._lock:
            self._rebase()
            self._speed = float(value)

    @property
    def loop(self) -> bool:
        return self._loop

    @loop.setter
    def loop(self, value: bool) -> None:
        self._loop = bool(value)

    # ---------------------------------------------------------------- control
    def _rebase(self) -> None:
        if self._playing:
            self._time = self._clock_time(self._clock())
        self._anchor = (self._time, self._clock())

    def _clock_time(self, now: float) -> float:
        return self._anchor[0] + (now - self._anchor[1]) * self._speed

    def seek(self, t: float) -> int:
        """Show time ``t`` [s] (clamped); playing continues from there. Returns the draw generation."""
        with self._lock:
            self._time = min(max(float(t), 0.0), self._duration)
            self._anchor = (self._time, self._clock())
            self._requested += 1
            generation = self._requested
        self._wake.set()
        return generation

    def play(self) -> None:
        with self._lock:
            if self._playing:
                return
            if self._time >= self._duration:  # at the end: start over
                self._time = 0.0
            self._playing = True
            self._anchor = (self._time, self._clock())
            self._requested += 1
        self._wake.set()
        self._notify(True)

    def pause(self) -> None:
        with self._lock:
            if not self._playing:
                return
            self._time = min(self._clock_time(self._clock()), self._duration)
            self._playing = False
            self._requested += 1
        self._wake.set()
        self._notify(False)

    def wait(self, generation: int | None = None, timeout: float = 5.0) -> bool:
        """Until the frame of ``generation`` (default: the latest request) is drawn; False on timeout."""
        with self._lock:
            target = self._requested if generation is None else generation
            return self._lock.wait_for(lambda: self._rendered >= target, timeout)

    def close(self) -> None:
        self._stopping = True
        self._wake.set()
        self._thread.join(timeout=5.0)

    def _notify(self, playing: bool) -> None:
        if self._on_playing is not None:
            try:
                self._on_playing(playing)
            except Exception:
                traceback.print_exc()

    # ---------------------------------------------------------------- the thread
    def _run(self) -> None:
        deadline = time.perf_counter()
        while not self._stopping:
            ended = False
            with self._lock:
                generation = self._requested
                playing = self._playing
                if playing:
                    t = self._clock_time(self._clock())
                    if t >= self._duration:
                        if self._loop and self._duration > 0:
                            t %= self._duration
                            self._anchor = (t, self._clock())
                        else:
                            t, self._playing, ended = self._duration, False, True
                    self._time = t
                need = playing or self._rendered < generation
                t = self._time
                anchor, speed = self._anchor, self._speed
            if need:
                began = time.perf_counter()
                try:
                    self._render(t, playing and not ended)
                except Exception:
                    traceback.print_exc()
                shown = time.perf_counter()
                self.frames += 1
                self.render_ms.append(1e3 * (shown - began))
                if playing and not ended:
                    self.lag.append(max(0.0, anchor[0] + (self._clock() - anchor[1]) * speed - t) / speed)
            with self._lock:
                self._rendered = max(self._rendered, generation)
                self._lock.notify_all()
            if ended:
                self._notify(False)
            if playing and not ended:
                deadline = max(deadline + self._period, time.perf_counter())  # behind: drop, never catch up
                self._wake.wait(max(0.0, deadline - time.perf_counter()))
            else:
                self._wake.wait(0.5)
            self._wake.clear()
