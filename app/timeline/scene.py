"""The timeline's scene nodes: the table with its tray and the ring's stand, rope, ring, the active
insertion's target loop, field lines and path, grasp and fixture markers, all under one frame
(``/timeline``) that can be hidden.

:meth:`TimelineScene.show` first computes every array (field lines are traced
from the recorded target loop with ``field.field_lines``), then assigns them
inside one ``server.atomic()`` block: a browser never sees half a frame.
"""

from __future__ import annotations

import numpy as np
import viser

from ..scene import log_colors, vertex_colors
from .recording import SIDES, Recording, TimelineState

ROPE_R0 = np.array([200, 0, 40], np.float64)  # rope colour at R0 (strong crimson) ...
ROPE_RF = np.array([255, 120, 0], np.float64)  # ... to Rf (strong orange): which end is which stays readable
R0_COLOR = (200, 0, 40)
RF_COLOR = (255, 120, 0)
TABLE_COLOR = (170, 140, 110)
STAND_COLOR = (110, 110, 120)
RING_COLOR = (40, 90, 230)
TARGET_COLOR = (255, 0, 200)
PATH_DONE = (20, 20, 20)
PATH_TODO = (170, 170, 170)
OPEN_COLOR = (150, 150, 150)
CLOSED_COLOR = (20, 190, 60)
FIXTURE_COLOR = (230, 0, 230)
FIELD_LINES = 14  # fewer than the main scene: the knot scene is small and replays fast
FIELD_STEPS = 240


def polyline(points: np.ndarray, closed: bool = False) -> np.ndarray:
    """Segments (S, 2, 3) joining consecutive ``points`` (and the last to the first when ``closed``)."""
    p = np.asarray(points, dtype=np.float32)
    nxt = np.roll(p, -1, axis=0) if closed else p[1:]
    return np.stack([p if closed else p[:-1], nxt], axis=1)


def field_segments(loop_vertices: np.ndarray | None) -> tuple[np.ndarray, np.ndarray] | None:
    """Field lines of the target loop as coloured segments, or None (no or degenerate loop)."""
    if loop_vertices is None or len(loop_vertices) < 3:
        return None
    from field import Loop, field_lines

    try:
        lines = field_lines(Loop(np.asarray(loop_vertices, float)), count=FIELD_LINES, max_steps=FIELD_STEPS)
    except ValueError:
        return None
    segments, magnitude = lines.segments()
    if not len(segments):
        return None
    colors, _, _ = log_colors(magnitude)  # the main scene's log-|B| colours
    return segments.astype(np.float32), colors


class TimelineScene:
    """Scene nodes of the timeline on ``server.scene`` (shared by every browser)."""

    def __init__(self, server: viser.ViserServer, root: str = "/timeline", rope_radius: float = 0.004) -> None:
        self.server = server
        scene = server.scene
        self.root = scene.add_frame(root, show_axes=False, visible=False)
        zero = np.zeros((1, 2, 3), np.float32)
        self.rope = scene.add_line_segments(f"{root}/rope", zero, vertex_colors(ROPE_RF), thickness=2 * rope_radius)
        self.ring = scene.add_line_segments(f"{root}/ring", zero, RING_COLOR, thickness=0.007)
        self.target = scene.add_line_segments(f"{root}/target", zero, TARGET_COLOR, thickness=4.0,
                                              thickness_units="screen", visible=False)
        self.lines = scene.add_line_segments(f"{root}/field_lines", zero, vertex_colors((0, 0, 0)), thickness=1.5,
                                             thickness_units="screen", visible=False)
        self.path_done = scene.add_line_segments(f"{root}/path/done", zero, PATH_DONE, thickness=3.5,
                                                 thickness_units="screen", visible=False)
        self.path_todo = scene.add_line_segments(f"{root}/path/todo", zero, PATH_TODO, thickness=2.0,
                                                 thickness_units="screen", visible=False)
        self.hands = {s: scene.add_icosphere(f"{root}/hands/{s}", radius=0.009, color=OPEN_COLOR, opacity=0.8)
                      for s in SIDES}
        self.fixture = scene.add_point_cloud(f"{root}/fixture", np.zeros((1, 3), np.float32),
                                             np.array([FIXTURE_COLOR], np.uint8), point_size=0.012, visible=False)
        self.end_labels = {e: scene.add_label(f"{root}/labels/{e}", e, font_screen_scale=1.0) for e in ("R0", "Rf")}
        self.end_marks = {e: scene.add_icosphere(f"{root}/ends/{e}", radius=1.6 * rope_radius, color=c)
                          for e, c in (("R0", R0_COLOR), ("Rf", RF_COLOR))}
        self.table = scene.add_cylinder(f"{root}/table/top", radius=0.09, height=0.02, color=TABLE_COLOR,
                                        visible=False)
        self.tray = scene.add_line_segments(f"{root}/table/tray", zero, TABLE_COLOR, thickness=0.008, visible=False)
        self.stand = scene.add_line_segments(f"{root}/stand", zero, STAND_COLOR, thickness=0.01, visible=False)
        self._furniture = None
        self._rope_colors: np.ndarray | None = None
        self._hand_closed = {s: None for s in SIDES}

    @property
    def visible(self) -> bool:
        return bool(self.root.visible)

    @visible.setter
    def visible(self, value: bool) -> None:
        self.root.visible = bool(value)

    def _colors_for(self, n_segments: int) -> np.ndarray:
        if self._rope_colors is None or len(self._rope_colors) != n_segments:
            f = np.linspace(0.0, 1.0, n_segments + 1)[:, None]
            c = ((1 - f) * ROPE_R0 + f * ROPE_RF).astype(np.uint8)
            self._rope_colors = np.stack([c[:-1], c[1:]], axis=1)
        return self._rope_colors

    def show_furniture(self, physics: dict | None) -> None:
        """The table (with its tray's rim) and the ring's stand, from an export's ``physics`` block."""
        if physics is None or physics == self._furniture:
            return
        self._furniture = physics
        try:
            table, stand = physics["table"], physics["stand"]
            centre = np.asarray(table["center_m"], float)
            radius = float(table["radius_m"])
            tray = float(table.get("tray_radius_m") or 0.0)
            post = np.array([stand["from_m"], stand["to_m"]], float)
        except (KeyError, TypeError, ValueError):
            return
        ring = None
        if tray > 0:
            angle = np.linspace(0.0, 2 * np.pi, 49)
            ring = np.stack([centre[0] + tray * np.cos(angle), centre[1] + tray * np.sin(angle),
                             np.full_like(angle, centre[2] + 0.004)], axis=1)
        with self.server.atomic():
            self.table.position = (float(centre[0]), float(centre[1]), float(centre[2] - 0.01))
            self.table.scale = (radius / 0.09, radius / 0.09, 1.0)
            self.table.visible = True
            if ring is not None:
                self.tray.points = polyline(ring)
            self.tray.visible = ring is not None
            self.stand.points = polyline(post)
            self.stand.visible = True

    def show(self, recording: Recording | None, state: TimelineState, physics: dict | None = None) -> None:
        """Draw ``state`` (of ``recording``, or of a run going on when None): computed first, assigned in one
        atomic block."""
        self.show_furniture(physics if recording is None else recording.physics)
        rope = polyline(state.rope)
        rope_colors = self._colors_for(len(rope))
        ring = polyline(state.ring, closed=True)
        target = None if state.target is None else polyline(state.target, closed=True)
        field = field_segments(state.target)
        done = todo = None
        row = recording.rows[state.step] if recording is not None and state.step is not None else None
        if row is not None and row.action == "insertion" and row.arm in SIDES:
            times, hand = recording.times, recording.hands[row.arm]
            lo = int(np.searchsorted(times, row.start - 1e-9, side="left"))
            hi = int(np.searchsorted(times, row.end + 1e-9, side="right"))
            cut = min(max(int(np.searchsorted(times, state.time, side="right")), lo), hi)
            now = state.hands[row.arm][None]
            done = polyline(np.vstack([hand[lo:cut], now])) if cut > lo else None
            todo = polyline(np.vstack([now, hand[cut:hi]])) if hi > cut else None
        clamped = state.clamped or (() if state.fixed is None else (state.fixed,))
        fixture = state.rope[list(clamped)].astype(np.float32) if clamped else None

        with self.server.atomic():
            self.rope.points = rope
            self.rope.colors = rope_colors
            self.ring.points = ring
            self.end_labels["R0"].position = state.rope[0] + (0, 0, 0.014)
            self.end_labels["Rf"].position = state.rope[-1] + (0, 0, 0.014)
            self.end_marks["R0"].position = state.rope[0]
            self.end_marks["Rf"].position = state.rope[-1]
            if target is not None:
                self.target.points = target
            self.target.visible = target is not None
            if field is not None:
                self.lines.points, self.lines.colors = field
            self.lines.visible = field is not None
            for handle, segs in ((self.path_done, done), (self.path_todo, todo)):
                if segs is not None and len(segs):
                    handle.points = segs
                handle.visible = segs is not None and len(segs) > 0
            for side in SIDES:
                self.hands[side].position = state.hands[side]
                closed = state.held[side] is not None
                if self._hand_closed[side] != closed:
                    self._hand_closed[side] = closed
                    self.hands[side].color = CLOSED_COLOR if closed else OPEN_COLOR
            if fixture is not None:
                self.fixture.points = fixture
                self.fixture.colors = np.broadcast_to(np.array(FIXTURE_COLOR, np.uint8), fixture.shape).copy()
            self.fixture.visible = fixture is not None
