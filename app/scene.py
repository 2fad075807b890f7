"""The insertion scene: the robot, the loop (thick line with current arrows), its
draggable control points, field lines coloured by log |B|, insertion paths,
their draggable start points and markers.

Every update first builds its arrays, then assigns them to the nodes inside
one ``server.atomic()`` block, so a browser never sees half an update.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

import numpy as np
import viser

from .solve import Solution
from .state import Snapshot

LOOP_COLOR = (255, 120, 0)
PATH_COLOR = (15, 15, 15)
UNREACHED_COLOR = (235, 40, 40)
STOP_COLOR = (200, 20, 20)
CROSSING_COLOR = (225, 0, 200)
TRAIL_COLOR = (0, 110, 255)
START_COLOR = (20, 170, 60)
REMOVE_COLOR = (230, 30, 30)
HANDLE_SCALE = 0.035
_ARROWS = 8  # current-direction cones along the loop

# Viridis-like anchors, low |B| -> high |B| (dark violet -> yellow).
_PALETTE = np.array([(68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37)], dtype=np.float64)


def colormap(t: np.ndarray) -> np.ndarray:
    """Colours (..., 3) uint8 for ``t`` in [0, 1] (clipped) along the field-line palette."""
    x = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0) * (len(_PALETTE) - 1)
    i = np.minimum(x.astype(int), len(_PALETTE) - 2)
    f = (x - i)[..., None]
    return ((1 - f) * _PALETTE[i] + f * _PALETTE[i + 1]).round().astype(np.uint8)


def log_colors(magnitude: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Colours of |B| [T] on a log scale, and the range [T] mapped to the palette's ends.

    The range is the 2nd..98th percentile of the drawn values, so a few
    samples near the wire do not wash out the rest.
    """
    if magnitude.size == 0:
        return np.zeros(magnitude.shape + (3,), np.uint8), 0.0, 0.0
    log_b = np.log10(np.maximum(magnitude, 1e-30))
    lo, hi = np.percentile(log_b, [2.0, 98.0])
    hi = max(hi, lo + 1e-6)
    return colormap((log_b - lo) / (hi - lo)), float(10**lo), float(10**hi)


def vertex_colors(color, count: int = 1) -> np.ndarray:
    """One colour per segment end, (count, 2, 3) uint8.

    Line-segment nodes are always given per-vertex colours, also when created:
    viser 1.1.1's client builds a line's material once, and a node created with
    a single (3,) colour kept drawing white or grey when per-vertex colours
    arrived later (checked in chromium, also in a browser that reconnected).
    """
    return np.broadcast_to(np.asarray(color, np.uint8), (count, 2, 3)).copy()


def path_segments(path: np.ndarray, reached: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segments (S, 2, 3) of a path and their colours: unreached points in another colour."""
    segments = np.stack([path[:-1], path[1:]], axis=1)
    ok = reached[:-1] & reached[1:]
    colors = np.where(ok[:, None, None], np.array(PATH_COLOR), np.array(UNREACHED_COLOR)).astype(np.uint8)
    return segments, np.broadcast_to(colors, segments.shape).copy()


def cones(tips: np.ndarray, directions: np.ndarray, length: float, radius: float, sides: int = 12):
    """One mesh of cones pointing along ``directions`` with apexes at ``tips``: (V, 3), (F, 3)."""
    d = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    helper = np.where(np.abs(d[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    u = np.cross(d, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(d, u)
    angles = np.linspace(0.0, 2.0 * math.pi, sides, endpoint=False)
    base = tips - length * d
    ring = (base[:, None, :] + radius * (np.cos(angles)[None, :, None] * u[:, None, :]
                                         + np.sin(angles)[None, :, None] * v[:, None, :]))
    per_cone = sides + 2  # apex, base centre, ring
    vertices = np.concatenate([tips[:, None, :], base[:, None, :], ring], axis=1).reshape(-1, 3)
    j = np.arange(sides)
    k = (j + 1) % sides
    side = np.stack([np.zeros(sides), 2 + j, 2 + k], axis=1)
    cap = np.stack([np.ones(sides), 2 + k, 2 + j], axis=1)
    local = np.concatenate([side, cap]).astype(np.int64)
    offsets = (np.arange(len(tips)) * per_cone)[:, None, None]
    faces = (local[None] + offsets).reshape(-1, 3)
    return vertices.astype(np.float32), faces.astype(np.uint32)


def current_arrows(loop_vertices: np.ndarray, sign: float, count: int = _ARROWS):
    """Cones along the loop pointing the way the current flows (``sign`` -1: against the vertex order)."""
    n = len(loop_vertices)
    index = (np.arange(count) * n) // count
    tangent = np.roll(loop_vertices, -1, axis=0)[index] - np.roll(loop_vertices, 1, axis=0)[index]
    return cones(loop_vertices[index] + 0.009 * sign * tangent / np.linalg.norm(tangent, axis=1, keepdims=True),
                 sign * tangent, 0.022, 0.009)


class RobotView:
    """The robot's meshes (from its URDF) under one scene frame, ``root``.

    Used by the app's :class:`Scene` and by the replays of ``app.share``: one way to
    draw, place and pose the robot.
    """

    def __init__(self, server: viser.ViserServer, robot, root: str = "/robot") -> None:
        from viser.extras import ViserUrdf

        self.server = server
        self.root = server.scene.add_frame(root, show_axes=False)  # ViserUrdf does not create its root
        self.place(*robot.root_placement())
        self.urdf = ViserUrdf(server, urdf_or_path=robot.visual_urdf(), root_node_name=root)
        self._lock = threading.Lock()

    def place(self, position, wxyz) -> None:
        """Put the URDF root at ``position`` [m] with orientation ``wxyz`` (world frame)."""
        self.root.position, self.root.wxyz = position, wxyz

    def pose(self, q: np.ndarray) -> None:
        """Pose the robot at ``q`` [rad], one angle per joint of ``robot.joint_names``.

        ``ViserUrdf.update_cfg`` inside one ``server.atomic()``: viser sends
        only the joint frames whose pose changed, all in one message window.
        """
        with self._lock, self.server.atomic():
            self.urdf.update_cfg(np.asarray(q, dtype=np.float64))


class InsertionScene:
    """All scene nodes of the interactive insertion, shared by every connected browser.

    Args:
        server: The viser server.
        robot: A ``robots`` Robot (drawn from its URDF, its root placed by ``root_placement()``).
        on_point_moved: ``(index, position, client)`` when a control-point handle is dragged.
        on_start_moved: ``(side, position, client)`` when a hand's insertion start is dragged.
        on_target_moved: ``(side, position)`` when a teleoperation target is dragged.
    """

    def __init__(self, server: viser.ViserServer, robot,
                 on_point_moved: Callable[[int, np.ndarray, object], None],
                 on_start_moved: Callable[[str, np.ndarray, object], None],
                 on_target_moved: Callable[[str, np.ndarray], None]) -> None:
        self.server = server
        self._on_point_moved = on_point_moved
        # first: a browser connecting while the rest is built still gets this camera
        server.initial_camera.position = (0.62, -0.52, 0.58)
        server.initial_camera.look_at = (0.12, 0.06, 0.33)
        scene = server.scene
        scene.set_up_direction("+z")
        scene.add_grid("/ground", width=2.0, height=2.0, cell_size=0.1, section_size=0.5,
                       plane="xy", cell_color=(200, 200, 200), section_color=(140, 140, 140))
        self._robot = robot
        self.robot_view = RobotView(server, robot)
        self.robot_root, self.urdf = self.robot_view.root, self.robot_view.urdf
        if tuple(self.urdf.get_actuated_joint_names()) != tuple(robot.joint_names):
            raise ValueError("the drawn URDF's actuated joints differ from the robot model's")

        zero_segment = np.zeros((1, 2, 3))
        self.loop_line = scene.add_line_segments("/loop/wire", zero_segment, vertex_colors(LOOP_COLOR), thickness=0.005)
        v, f = cones(np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0]]), 0.02, 0.008)
        self.arrows = scene.add_mesh_simple("/loop/arrows", v, f, color=LOOP_COLOR, flat_shading=True)
        self.remove_marker = scene.add_icosphere("/loop/remove_marker", radius=0.011, color=REMOVE_COLOR,
                                                 opacity=0.55, visible=False)
        self.lines = scene.add_line_segments("/field_lines", zero_segment, vertex_colors((0, 0, 0)), thickness=1.6,
                                             thickness_units="screen", visible=False)
        self.paths = scene.add_line_segments("/insertion/path", zero_segment, vertex_colors(PATH_COLOR), thickness=3.5,
                                             thickness_units="screen", visible=False)
        self.trail = scene.add_line_segments("/live/trail", zero_segment, vertex_colors(TRAIL_COLOR), thickness=3.0,
                                             thickness_units="screen", visible=False)
        self.stop_markers = [scene.add_icosphere(f"/insertion/stop_{i}", radius=0.007, color=STOP_COLOR,
                                                 visible=False) for i in range(2)]
        self.crossing_markers = [scene.add_icosphere(f"/insertion/crossing_{i}", radius=0.006,
                                                     color=CROSSING_COLOR, visible=False) for i in range(2)]
        self.handles: list[viser.TransformControlsHandle] = []
        self.starts: dict[str, viser.TransformControlsHandle] = {}
        self.targets: dict[str, viser.TransformControlsHandle] = {}
        for side in ("left", "right"):
            start = scene.add_transform_controls(f"/insertion/start_{side}", scale=0.045, disable_rotations=True,
                                                 disable_sliders=True, depth_test=False, opacity=0.7, visible=False)
            scene.add_icosphere(f"/insertion/start_{side}/marker", radius=0.008, color=START_COLOR)
            start.on_update(lambda event, side=side: on_start_moved(side, np.array(event.target.position),
                                                                      event.client))
            self.starts[side] = start
            target = scene.add_transform_controls(f"/teleop/{side}", scale=0.07, disable_rotations=True,
                                                  visible=False)
            target.on_update(lambda event, side=side: on_target_moved(side, np.array(event.target.position)))
            self.targets[side] = target

    # ---------------------------------------------------------------- updates
    def show(self, snapshot: Snapshot, solution: Solution, force: bool = False) -> tuple[float, float]:
        """Draw one recompute: loop, arrows, handles, field lines, paths, starts and markers.

        ``force`` sends the draggable handles' positions to every client again
        (after concurrent drags a client may still show its own). Returns the
        |B| range [T] the field-line colours span (for the legend).
        """
        loop_v = solution.loop.vertices
        wire = np.stack([loop_v, np.roll(loop_v, -1, axis=0)], axis=1)
        sign = 1.0 if snapshot.current == "forward" else -1.0
        arrow_v, arrow_f = current_arrows(loop_v, sign)
        line_colors, lo, hi = log_colors(solution.magnitude)
        parts = [path_segments(p.insertion.path, p.reached) for p in solution.plans if len(p.insertion.path) > 1]
        path_points = np.concatenate([s for s, _ in parts]) if parts else None
        path_colors = np.concatenate([c for _, c in parts]) if parts else None
        starts = {plan.side: plan.start for plan in solution.plans}

        with self.server.atomic():
            self.loop_line.points = wire
            self.loop_line.colors = vertex_colors(LOOP_COLOR, len(wire))
            self.arrows.vertices = arrow_v
            self.arrows.faces = arrow_f
            if len(solution.segments):
                self.lines.points = solution.segments
                self.lines.colors = line_colors
            self.lines.visible = bool(len(solution.segments))
            if path_points is not None:
                self.paths.points = path_points
                self.paths.colors = path_colors
            self.paths.visible = path_points is not None
            for i in range(2):
                plan = solution.plans[i] if i < len(solution.plans) else None
                self.stop_markers[i].visible = plan is not None
                crossing = None if plan is None else plan.insertion.crossing_point
                self.crossing_markers[i].visible = crossing is not None
                if plan is not None:
                    self.stop_markers[i].position = plan.insertion.stop_point
                if crossing is not None:
                    self.crossing_markers[i].position = crossing
            for side, handle in self.starts.items():
                if side in starts:
                    _place(handle, starts[side], force)
                handle.visible = side in starts
            self._sync_handles(snapshot.control_points, force)
            self.remove_marker.position = snapshot.control_points[snapshot.removal_index]
            self.remove_marker.visible = len(snapshot.control_points) > 3
            if force:
                for target in self.targets.values():
                    _place(target, target.position, True)
        return lo, hi

    def _sync_handles(self, points: np.ndarray, force: bool) -> None:
        if len(self.handles) != len(points):
            for handle in self.handles:
                handle.remove()
            self.handles = [self._add_handle(i, p) for i, p in enumerate(points)]
            return
        for handle, p in zip(self.handles, points):
            _place(handle, p, force)

    def _add_handle(self, index: int, position: np.ndarray) -> viser.TransformControlsHandle:
        handle = self.server.scene.add_transform_controls(
            f"/loop/points/{index}", scale=HANDLE_SCALE, disable_rotations=True, disable_sliders=True,
            position=position, depth_test=False, opacity=0.8)

        @handle.on_update
        def _(event) -> None:
            self._on_point_moved(index, np.array(event.target.position), event.client)

        return handle

    def place_robot(self) -> None:
        """Put the whole robot where its base pose says (the knot timeline moves it while replaying)."""
        self.robot_view.place(*self._robot.root_placement())

    def set_robot(self, q: np.ndarray) -> None:
        """Pose the drawn robot at ``q`` [rad]; see :meth:`RobotView.pose`."""
        self.robot_view.pose(q)

    def set_trail(self, paths: list[np.ndarray] | None) -> None:
        """The paths (each (K, 3) [m]) the hands actually took in live mode (None hides them)."""
        paths = [p for p in paths or [] if len(p) >= 2]
        if not paths:
            self.trail.visible = False
            return
        segments = np.concatenate([np.stack([p[:-1], p[1:]], axis=1) for p in paths])
        with self.server.atomic():
            self.trail.points = segments
            self.trail.colors = vertex_colors(TRAIL_COLOR, len(segments))
            self.trail.visible = True

    def show_targets(self, positions: dict[str, np.ndarray] | None) -> None:
        """Teleoperation targets at ``positions`` (side -> [m]), or hidden when None."""
        with self.server.atomic():
            for side, target in self.targets.items():
                if positions is not None and side in positions:
                    target.position = positions[side]
                target.visible = positions is not None


def _place(handle, position, force: bool) -> None:
    """Move a draggable ``handle`` to ``position`` [m] (call inside ``server.atomic()``).

    viser skips a position equal to the one it holds; with ``force`` it is
    sent to every client anyway (nudged and put back: only the latest
    message per node reaches the clients).
    """
    position = np.asarray(position, dtype=np.float64)
    if force:
        handle.position = position + 1e-6
        handle.position = position
    elif not np.allclose(handle.position, position, atol=1e-9):
        handle.position = position
