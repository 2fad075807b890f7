"""One knotting run (or one batch of randomised trials) at a time, in the background, with progress and a live
view; finished runs kept in memory.

:meth:`Runner.start` returns False (and starts nothing) while a run is going:
the caller tells the user, nothing is queued. Runs use the runner's own robot
model (``tie`` moves its base), never the app's. Finished recordings are kept
per settings (:meth:`Runner.cached`), so asking again for the same settings
replays from memory. :meth:`Runner.live` is the run as it is now (the latest
control tick), for drawing it while it goes on. A batch (``trials > 1``) ties
randomised layouts one after another (:mod:`robots.knotting.trials`) and keeps
the rows (:attr:`Runner.batch_rows`); its last trial is the recording.
"""

from __future__ import annotations

import collections
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass

from .capture import Cancelled, Capture
from .recording import Recording

DISTURBANCES = ("none", "wave-perpendicular", "wave-parallel", "motion")
MAX_PANEL_TRIALS = 50


@dataclass(frozen=True)
class RunSettings:
    """What a run ties and how (the cache key).

    Attributes:
        knot: Recipe name.
        disturbance: One of :data:`DISTURBANCES`.
        value: Amplitude/radius ratio (waves, 0..0.5) or translation amplitude [m] (motion, 0..0.05).
        turn_base: Build the rope loop by turning the base (6.1) instead of twisting (6.2).
        seed: Seed of the identification (one run) or of the trials' layouts (a batch).
        trials: 1: one run of the nominal layout; more: a batch of randomised trials (at most 50 here).
    """

    knot: str = "3_1"
    disturbance: str = "none"
    value: float = 0.0
    turn_base: bool = True
    seed: int = 0
    trials: int = 1

    def disturb(self):
        """The knotting ``Disturbance`` (None when undisturbed); ValueError for bad settings."""
        from robots.knotting import Disturbance

        if self.disturbance not in DISTURBANCES:
            raise ValueError(f"disturbance must be one of {', '.join(DISTURBANCES)}, got {self.disturbance!r}")
        if not 1 <= self.trials <= MAX_PANEL_TRIALS:
            raise ValueError(f"trials must lie in [1, {MAX_PANEL_TRIALS}], got {self.trials}")
        if self.disturbance == "none":
            return None
        return Disturbance.parse(f"{self.disturbance}:{self.value}")

    def text(self) -> str:
        extra = "" if self.disturbance == "none" else f", {self.disturbance} {self.value:g}"
        batch = f", {self.trials} randomised trials" if self.trials > 1 else ""
        return f"{self.knot}{extra}{', turn base' if self.turn_base else ''}, seed {self.seed}{batch}"


class Runner:
    """Runs ``tie`` on a background thread, one run (or batch) at a time.

    Args:
        on_progress: ``(fraction 0..1, text)`` during a run (from the run's thread).
        on_done: ``(settings, recording or None, error message or None)`` when a run ends.
        tie: The knotting ``tie`` (injectable for tests).
        keep: How many finished recordings to keep.
    """

    def __init__(self, on_progress: Callable[[float, str], None], on_done: Callable[[RunSettings, Recording | None,
                 str | None], None], tie: Callable | None = None, keep: int = 8) -> None:
        self._on_progress, self._on_done, self._tie, self._keep = on_progress, on_done, tie, keep
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._capture: Capture | None = None
        self._robot = None
        self.current: RunSettings | None = None
        self.progress = 0.0
        self.started_at = 0.0
        self.batch_rows: list[dict] = []
        self._cache: collections.OrderedDict[RunSettings, Recording] = collections.OrderedDict()

    @property
    def busy(self) -> bool:
        with self._lock:
            return self._thread is not None

    def cached(self, settings: RunSettings) -> Recording | None:
        with self._lock:
            return self._cache.get(settings)

    def keep(self, settings: RunSettings, recording: Recording) -> None:
        with self._lock:
            self._cache[settings] = recording
            self._cache.move_to_end(settings)
            while len(self._cache) > self._keep:
                self._cache.popitem(last=False)

    def live(self):
        """The running run as it is now (a ``TimelineState``), or None when no run is going."""
        with self._lock:
            capture = self._capture
        return None if capture is None else capture.latest()

    def live_physics(self) -> dict | None:
        """The running run's physics block (table, tray, ring, stand), or None."""
        with self._lock:
            capture = self._capture
        return None if capture is None else capture.physics

    def start(self, settings: RunSettings) -> bool:
        """Start a run; False (nothing started) while one is going. ValueError for bad settings."""
        settings.disturb()  # validate before starting anything
        from robots.knotting import recipe

        recipe(settings.knot)
        with self._lock:
            if self._thread is not None:
                return False
            self.current, self.progress, self.started_at = settings, 0.0, time.perf_counter()
            self._capture = Capture(self._progress)
            self.batch_rows = []
            self._thread = threading.Thread(target=self._run, args=(settings,), name="timeline-run", daemon=True)
            self._thread.start()
        return True

    def cancel(self) -> bool:
        """Stop the running run at its next tick; False when none runs."""
        with self._lock:
            if self._capture is None:
                return False
            self._capture.cancel()
            self._cancelled = True
            return True

    def wait(self, timeout: float = 120.0) -> bool:
        """Until no run is going; False on timeout."""
        thread = self._thread
        if thread is not None:
            thread.join(timeout)
        return not self.busy

    def _progress(self, fraction: float, text: str) -> None:
        settings = self.current
        if settings is not None and settings.trials > 1:
            done = len(self.batch_rows)
            fraction = (done + fraction) / settings.trials
            text = f"trial {done + 1} of {settings.trials}: {text}"
        self.progress = fraction
        self._on_progress(fraction, text)

    def _tie_one(self, settings: RunSettings, capture: Capture, trial: int | None):
        tie = self._tie
        if tie is None:
            from robots.knotting import tie
        if self._robot is None:
            from robots import load_nao

            self._robot = load_nao()
        kwargs = {}
        seed = settings.seed
        if trial is not None:
            from robots.knotting.trials import randomised, trial_seed

            layout = randomised(settings.knot, settings.seed, trial)
            kwargs = {"layout": layout.scene, "rope": layout.rope, "world": layout.world}
            seed = trial_seed(settings.seed, trial)
        return tie(settings.knot, seed=seed, disturb=settings.disturb(), turn_base=settings.turn_base,
                   robot=self._robot, on_tick=capture, **kwargs)

    def _run(self, settings: RunSettings) -> None:
        recording, error = None, None
        self._cancelled = False
        try:
            self._on_progress(0.0, "starting the simulation…")
            trials = range(settings.trials) if settings.trials > 1 else [None]
            for trial in trials:
                capture = self._capture
                result = self._tie_one(settings, capture, trial)
                if trial is not None:
                    self.batch_rows.append({"trial": trial, "success": bool(result.success),
                                            "identified": result.identity.name,
                                            "certainty": float(result.identity.certainty),
                                            "failed_step": result.failed_step, "sim_s": float(result.sim_time)})
                    if len(self.batch_rows) < settings.trials:
                        with self._lock:
                            self._capture = Capture(self._progress)  # the next trial's capture (and live view)
                        continue
                self._on_progress(1.0, "building the recording…")
                recording = Recording.from_result(result, capture)
            self.keep(settings, recording)
        except Cancelled:
            error = "cancelled"
        except Exception as exc:  # reported to the user; the panel keeps working
            traceback.print_exc()
            error = f"{type(exc).__name__}: {exc}"
        finally:
            with self._lock:
                self._thread, self._capture = None, None
        try:
            self._on_done(settings, recording, error)
        except Exception:
            traceback.print_exc()
