"""Per-control-tick capture of a knotting run, for an exact replay (the export's ``"timeline"`` block) and the
live view while the run goes on.

The knotting export samples joints every few ticks and the rope less often.
:class:`Capture` is passed to ``tie(on_tick=...)`` and records, after every
control tick: time, joint angles, base pose, hands, rope vertices, ring
vertices, which rope vertex each hand holds, the vertices the fixture holds,
the running insertion's target (from the scene's typed ``active`` step: the
ring, or the rope's own loop as the vertex span the fixture closes) and the
behaviour tree's node statuses. :meth:`Capture.latest` is the state now, for
drawing the run live.

It also reports progress (``on_progress(fraction, text)``, at most ~5 times a
second) and can stop the run (:meth:`cancel`: the next tick raises
:class:`Cancelled` out of ``tie``).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np

from .recording import SIDES, STATUS_CODES, TIMELINE_FORMAT, TIMELINE_VERSION, TimelineState, find_rope_span


class Cancelled(Exception):
    """Raised from ``on_tick`` to stop a run the user cancelled."""


def _r(array: np.ndarray, digits: int = 6) -> list:
    return np.round(np.asarray(array, dtype=float), digits).tolist()


class Capture:
    """Records a run tick by tick (call it as ``tie(..., on_tick=capture)``)."""

    def __init__(self, on_progress: Callable[[float, str], None] | None = None, every: float = 0.2) -> None:
        self.on_progress, self.every = on_progress, every
        self.times: list[float] = []
        self.q: list[np.ndarray] = []
        self.base: list[tuple[float, float, float]] = []
        self.hands: dict[str, list[np.ndarray]] = {s: [] for s in SIDES}
        self.rope: list[np.ndarray] = []
        self.ring: list[np.ndarray] = []
        self.held: list[tuple[int, int]] = []
        self.clamped: list[tuple[int, ...]] = []
        self.nodes: list[str] = []
        self.statuses: list[dict[str, str]] = []
        self.targets: list[tuple[str, tuple[int, int] | None] | None] = []
        self.control_dt = 0.02
        self.physics: dict | None = None  # the run's physics block (table, ring, stand), read at its first tick
        self._cancelled = False
        self._last_report = 0.0
        self._done_best = 0.0
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self.times)

    def cancel(self) -> None:
        self._cancelled = True

    def __call__(self, scene, statuses: dict[str, str]) -> None:
        if self._cancelled:
            raise Cancelled("run cancelled")
        world = scene.world
        self.control_dt = float(scene.spec.control_dt)
        if self.physics is None:
            self.physics = world.physics()
        rope = world.rope()
        active = scene.active
        target = None
        if active is not None and active.target is not None:
            kind = active.target.value
            target = (kind, scene.loop_pair if kind == "rope" else None)
        pose = scene.robot.base_pose
        with self._lock:
            self.times.append(float(scene.time))
            self.q.append(np.array(scene.q, dtype=float))
            self.base.append((pose.x, pose.y, pose.yaw))
            for side in SIDES:
                self.hands[side].append(world.hand(side))
            self.rope.append(rope)
            self.ring.append(world.ring_vertices())
            self.held.append(tuple(-1 if world.held[s] is None else int(world.held[s]) for s in SIDES))
            self.clamped.append(tuple(world.clamped))
            self.targets.append(target)
            self.statuses.append(statuses)
            if len(self.nodes) < len(statuses):
                for name in statuses:
                    if name not in self.nodes:
                        self.nodes.append(name)
        if self.on_progress is not None:
            now = time.perf_counter()
            if now - self._last_report >= self.every:
                self._last_report = now
                self.on_progress(self.progress(statuses), f"simulated {scene.time:.2f} s")

    def progress(self, statuses: dict[str, str]) -> float:
        """Fraction [0, 1) of tree nodes finished (never decreasing): the run's progress."""
        done = sum(1 for s in statuses.values() if s in ("SUCCESS", "FAILURE"))
        total = max(len(statuses) - 1, 1)  # the root finishes last
        self._done_best = max(self._done_best, min(done / total, 0.99))
        return self._done_best

    def latest(self) -> TimelineState | None:
        """The run as it is now (the last tick), or None before the first tick."""
        with self._lock:
            if not self.times:
                return None
            rope, ring = self.rope[-1], self.ring[-1]
            held = {s: (None if h < 0 else h) for s, h in zip(SIDES, self.held[-1])}
            clamped = self.clamped[-1]
            kind, span = self.targets[-1] if self.targets[-1] is not None else (None, None)
            loop = ring if kind == "ring" else (rope[span[0]:span[1] + 1] if kind == "rope" and span else None)
            return TimelineState(self.times[-1], len(self.times) - 1, self.q[-1].copy(), self.base[-1],
                                 {s: self.hands[s][-1] for s in SIDES}, rope, ring, held,
                                 clamped[0] if clamped else None, kind, loop, None, dict(self.statuses[-1]), clamped)

    def block(self, final_statuses: dict[str, str] | None = None) -> dict:
        """The ``"timeline"`` block of the export (JSON-ready, lengths rounded to 1 um)."""
        # on_tick k gets the statuses of the tree tick *before* its physics step; the state it
        # records is what the next tree tick sees: sample k shows the statuses of tick k + 1
        # (the last sample: the final statuses, whose tick advanced nothing).
        statuses = self.statuses[1:] + [dict(final_statuses or (self.statuses[-1] if self.statuses else {}))]
        for name in statuses[-1]:
            if name not in self.nodes:
                self.nodes.append(name)
        # the same for the running insertion's target: sample k shows the step tick k + 1 runs
        shifted = self.targets[1:] + [None]
        targets, last = [], None
        for rope, target in zip(self.rope, shifted):
            if target is None:
                last = None
                targets.append(None)
            elif target[0] == "rope":
                last = target[1] or find_rope_span(rope) or last
                targets.append(None if last is None else {"kind": "rope", "span": [int(v) for v in last]})
            else:
                last = None
                targets.append({"kind": "ring"})
        rings = np.array(self.ring)
        static = bool(len(rings)) and bool(np.all(rings == rings[:1]))
        return {
            "format": TIMELINE_FORMAT,
            "version": TIMELINE_VERSION,
            "control_dt": self.control_dt,
            "time": [round(t, 6) for t in self.times],
            "q": _r(self.q),
            "base": _r(self.base),
            "hands": {s: _r(self.hands[s]) for s in SIDES},
            "rope": _r(self.rope),
            "ring": _r(rings[0]) if static else _r(rings),
            "held": [list(h) for h in self.held],
            "fixed": [c[0] if c else -1 for c in self.clamped],
            "clamped": [list(c) for c in self.clamped],
            "target": targets,
            "nodes": list(self.nodes),
            "statuses": ["".join(STATUS_CODES.get(s.get(n, "INVALID"), "I") for n in self.nodes) for s in statuses],
        }
