"""Per-control-tick capture of a knotting run, for an exact replay (the export's ``"timeline"`` block).

The knotting export samples joints every 5 ticks and the rope every 25, and has
no ring, grasp or target-loop states. :class:`Capture` is passed to
``tie(on_tick=...)`` and records, after every control tick: time, joint angles,
base pose, hands, rope vertices, ring vertices, which rope vertex each hand and
the fixture hold, the active insertion's target (the ring, or the rope's own
loop as a vertex span) and the behaviour tree's node statuses (the active insertion's target is
found from them when the block is built).

It also reports progress (``on_progress(fraction, text)``, at most ~5 times a
second) and can stop the run (:meth:`cancel`: the next tick raises
:class:`Cancelled` out of ``tie``).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from .recording import SIDES, STATUS_CODES, TIMELINE_FORMAT, TIMELINE_VERSION, active_target, find_rope_span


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
        self.fixed: list[int] = []
        self.nodes: list[str] = []
        self.statuses: list[dict[str, str]] = []
        self.pairs: list[tuple[int, int] | None] = []
        self.control_dt = 0.01
        self._cancelled = False
        self._last_report = 0.0
        self._done_best = 0.0

    def __len__(self) -> int:
        return len(self.times)

    def __bool__(self) -> bool:  # ``tie`` tests ``if on_tick:``; an empty capture is still a callback
        return True

    def cancel(self) -> None:
        self._cancelled = True

    def __call__(self, scene, statuses: dict[str, str]) -> None:
        if self._cancelled:
            raise Cancelled("run cancelled")
        world = scene.world
        self.control_dt = float(scene.spec.control_dt)
        rope = world.rope()
        self.times.append(float(scene.time))
        self.q.append(np.array(scene.q, dtype=float))
        pose = scene.robot.base_pose
        self.base.append((pose.x, pose.y, pose.yaw))
        for side in SIDES:
            self.hands[side].append(world.hand(side))
        self.rope.append(rope)
        self.ring.append(np.asarray(scene.ring_provider(max(scene.tick - 1, 0)).vertices, dtype=float))
        held = tuple(-1 if world.held[s] is None else int(world.held[s]) for s in SIDES)
        self.held.append(held)
        self.fixed.append(-1 if world.fixed is None else int(world.fixed))
        pair = getattr(scene, "loop_pair", None)  # the crossing the step-7 insertion closes its loop with
        self.pairs.append(None if pair is None else (int(pair[0]), int(pair[1])))
        self.statuses.append(dict(statuses))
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

    def block(self, final_statuses: dict[str, str] | None = None) -> dict:
        """The ``"timeline"`` block of the export (JSON-ready, lengths rounded to 1 um)."""
        # on_tick k gets the statuses of the tree tick *before* its physics step; the state it
        # records is what the next tree tick sees: sample k shows the statuses of tick k + 1
        # (the last sample: the final statuses, whose tick advanced nothing).
        statuses = self.statuses[1:] + [dict(final_statuses or (self.statuses[-1] if self.statuses else {}))]
        for name in statuses[-1]:
            if name not in self.nodes:
                self.nodes.append(name)
        targets, last = [], None
        for rope, pair, s in zip(self.rope, self.pairs, statuses):
            kind = active_target(s)
            if kind == "rope":
                last = pair or find_rope_span(rope) or last
                targets.append(None if last is None else {"kind": "rope", "span": list(last)})
            else:
                last = None
                targets.append(None if kind is None else {"kind": "ring"})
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
            "fixed": list(self.fixed),
            "target": targets,
            "nodes": list(self.nodes),
            "statuses": ["".join(STATUS_CODES.get(s.get(n, "INVALID"), "I") for n in self.nodes) for s in statuses],
        }
