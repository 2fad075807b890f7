"""Replays as viser recordings: a knotting run, or the live scene's insertion, drawn frame by frame.

A replay is drawn on a viser server by the app's own drawing code (the robot by
:class:`app.scene.RobotView`, the knot scene by :class:`app.timeline.scene.TimelineScene`,
the insertion by :class:`app.scene.InsertionScene`) plus a caption label, and recorded with
``ViserServer.get_scene_serializer()``: the scene as it is after the first frame
(meshes included, once), then every later scene message with ``insert_sleep``
between frames. The same drawing feeds the video renderer (:mod:`.video`).

Frames are taken at :data:`FPS` (30 per second of run time, about 3x fewer than
the 100 Hz control ticks and as smooth as the 60 Hz browser can show a rope
that moves at most a few mm per frame). GUI messages are not recorded, so the
step caption is a scene label placed at the top centre of the initial view.
"""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

FPS = 30.0  # frames per second of replay time [1/s]
MAX_FPS = 60.0
END_HOLD = 2.0  # the last frame, with the result, is held this long before the replay loops [s]
MAX_DURATION = 600.0  # longest run a replay or video is made of [s] (18,000 frames at 30 fps)
CAPTION_SCALE = 1.6  # caption font size in a browser: 12 px x this
_UP = np.array([0.0, 0.0, 1.0])


# ---------------------------------------------------------------- camera and caption
@dataclass(frozen=True)
class Camera:
    """A perspective camera looking from ``position`` at ``look_at`` (world frame [m]), z up.

    Attributes:
        position: Camera centre [m].
        look_at: The point at the centre of the view [m].
        fov: Vertical field of view [rad].
    """

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    fov: float

    def axes(self) -> np.ndarray:
        """Columns: right, down, forward (OpenCV convention, as ``get_render`` takes it)."""
        forward = np.subtract(self.look_at, self.position).astype(float)
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, _UP)
        if np.linalg.norm(right) < 1e-9:  # looking straight down or up
            right = np.array([1.0, 0.0, 0.0])
        right /= np.linalg.norm(right)
        return np.stack([right, np.cross(forward, right), forward], axis=1)

    @property
    def wxyz(self) -> np.ndarray:
        """Orientation of the camera frame in the world (w, x, y, z), OpenCV convention."""
        from viser.transforms import SO3

        return SO3.from_matrix(self.axes()).wxyz

    def project(self, points: np.ndarray, width: int, height: int) -> np.ndarray:
        """Pixel coordinates (N, 2) (x right, y down) of world ``points`` (N, 3) in a ``width`` x ``height`` view."""
        local = (np.asarray(points, float) - np.asarray(self.position)) @ self.axes()
        focal = 0.5 * height / math.tan(self.fov / 2)
        return np.stack([0.5 * width + focal * local[:, 0] / local[:, 2],
                         0.5 * height + focal * local[:, 1] / local[:, 2]], axis=1)

    def caption_point(self) -> np.ndarray:
        """Where the caption label goes: the top centre of the view, at the look-at distance [m]."""
        distance = float(np.linalg.norm(np.subtract(self.look_at, self.position)))
        right, down, forward = self.axes().T
        return np.asarray(self.position) + distance * (forward - 0.88 * math.tan(self.fov / 2) * down)

    def query(self) -> str:
        """URL parameters of the viser client that start the view here."""
        def vec(v) -> str:
            return ",".join(f"{float(x):.4f}" for x in v)

        return (f"initialCameraPosition={vec(self.position)}&initialCameraLookAt={vec(self.look_at)}"
                f"&initialCameraUp=0,0,1&initialCameraFov={self.fov:.4f}")

    def apply(self, server) -> None:
        """Make this the server's initial camera (also the client's "reset view")."""
        server.initial_camera.position = self.position
        server.initial_camera.look_at = self.look_at
        server.initial_camera.up = tuple(_UP)
        server.initial_camera.fov = self.fov


def caption_scale(height: int) -> float:
    """Caption font scale for a video ``height`` [px] tall: lines about 1/36 of the frame."""
    return max(0.5, height / 432.0)


class Caption:
    """A text label at the top centre of a camera's view (sent only when its text changes).

    Args:
        server: A viser server or client.
        camera: The view it is placed in.
        scale: Font size, 12 px x ``scale`` (constant on screen; see :func:`caption_scale` for videos).
        name: Scene node name.
    """

    def __init__(self, server, camera: Camera, scale: float = CAPTION_SCALE, name: str = "/caption") -> None:
        self.handle = server.scene.add_label(name, " ", position=camera.caption_point(), anchor="top-center",
                                             font_screen_scale=scale)
        self.text = " "

    def show(self, text: str) -> bool:
        """Show ``text``; True if it changed (a browser draws a new label text one frame late)."""
        if text == self.text:
            return False
        self.text = text
        self.handle.text = text
        return True

    def remove(self) -> None:
        self.handle.remove()


def knot_caption(recording, t: float) -> str:
    """The caption at replay time ``t`` [s]: the knot, then the paper's step number and name
    (after the end: the result)."""
    from app.timeline.recording import knot_label

    title = knot_label(recording.knot)
    if t > recording.duration + 1e-9:
        result = "verified" if recording.success else f"NOT tied: the rope is {knot_label(recording.identified)}"
        return f"{title}: {result}"
    index = recording.step_at(t)
    if index is None:
        return f"{title}\nStep 1: Approach the loop with the base"
    row = recording.rows[index]
    return f"{title}\nStep {row.step.split('#')[0]}: {row.title}"


def describe_run(recording) -> tuple[str, str]:
    """Title and one-sentence description of a knotting run, for the replay's page."""
    from app.timeline.recording import knot_label

    name = knot_label(recording.knot)
    title = f"knotfield: {name} ({'verified' if recording.success else 'not tied'})"
    subtitle = (f"NAO ties the {name} in a MuJoCo rope simulation, step by step as in Marzinotto & Stork "
                f"(Humanoids 2016): {recording.identity_text}; {recording.duration:.1f} s of simulated time.")
    return title, subtitle


def knot_camera(recording) -> Camera:
    """A view of the whole knot scene: from the robot's right, in front and above, at the rope."""
    rope = recording.rope.reshape(-1, 3)
    lo, hi = rope.min(axis=0), rope.max(axis=0)
    target = 0.5 * (lo + hi) - (0.0, 0.0, 0.03)  # a little below the rope: the robot's body too
    span = float(np.max(hi - lo))
    distance = 0.65 + 1.5 * max(span - 0.2, 0.0)
    direction = np.array([0.3, -0.7, 0.72])
    direction /= np.linalg.norm(direction)
    position = target + distance * direction
    return Camera(tuple(map(float, position)), tuple(map(float, target)), math.radians(50.0))


# ---------------------------------------------------------------- servers and recording
@contextlib.contextmanager
def quiet_server():
    """A viser server on a free loopback port for drawing a replay (its banner kept off stdout)."""
    import viser

    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield server
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def frame_times(duration: float, fps: float) -> np.ndarray:
    """Frame times [s] from 0 to ``duration`` every 1/``fps`` s, the last at ``duration``."""
    if not (0 < fps <= MAX_FPS):
        raise ValueError(f"fps must be in (0, {MAX_FPS:g}], got {fps}")
    count = int(math.floor(duration * fps + 1e-9))
    times = np.arange(count + 1) / fps
    return times if times[-1] >= duration - 1e-9 else np.append(times, duration)


def record(server, draw: Callable[[float], object], times: np.ndarray) -> bytes:
    """The ``.viser`` recording of ``draw(t)`` at ``times`` [s] (increasing) on ``server``."""
    draw(float(times[0]))
    serializer = server.get_scene_serializer()  # the scene after the first frame: meshes once
    for previous, t in zip(times[:-1], times[1:]):
        serializer.insert_sleep(float(t - previous))
        draw(float(t))
    return serializer.serialize()


def add_ground(server) -> None:
    """The app's floor grid (as in :class:`app.scene.InsertionScene`)."""
    server.scene.set_up_direction("+z")
    server.scene.add_grid("/ground", width=2.0, height=2.0, cell_size=0.1, section_size=0.5, plane="xy",
                          cell_color=(200, 200, 200), section_color=(140, 140, 140))


# ---------------------------------------------------------------- a knotting run
class KnotReplay:
    """A knotting :class:`~app.timeline.recording.Recording` drawn on ``server``: the robot at its
    recorded base pose and joint angles, the timeline's knot scene (rope, ring, grasp and fixture
    markers, the active insertion's target loop, field lines and path) and the step caption.

    Args:
        server: A viser server, or one client of it (``ClientHandle``: drawn on that client's scene).
        robot: The ``robots.Robot`` the run was made with (joint names must match).
        recording: The run.
        camera: The view (default :func:`knot_camera`); the caption sits at its top centre.
        caption: The caption's font scale (see :class:`Caption`).
    """

    def __init__(self, server, robot, recording, camera: Camera | None = None,
                 caption: float = CAPTION_SCALE) -> None:
        from app.scene import RobotView
        from app.timeline.panel import RootPlacer
        from app.timeline.scene import TimelineScene

        unknown = [n for n in recording.joint_names if n not in robot.joint_names]
        if unknown:
            raise ValueError(f"joint names unknown to this robot: {', '.join(unknown[:5])}")
        if recording.duration > MAX_DURATION:
            raise ValueError(f"the run lasts {recording.duration:.0f} s; replays take at most {MAX_DURATION:.0f} s")
        self.server, self.recording = server, recording
        self.camera = camera or knot_camera(recording)
        add_ground(server)
        self.robot = RobotView(server, robot)
        self._place = RootPlacer(robot)
        index = {n: i for i, n in enumerate(recording.joint_names)}
        self._joint_map = np.array([index.get(n, -1) for n in robot.joint_names])
        self._neutral = robot.neutral()
        self.knot = TimelineScene(server)
        self.knot.visible = True
        self.caption = Caption(server, self.camera, caption)

    @property
    def duration(self) -> float:
        """Replay length [s]: the run, then :data:`END_HOLD` on the result."""
        return self.recording.duration + END_HOLD

    def show(self, t: float) -> bool:
        """Draw replay time ``t`` [s] (past the run's end: its last state, with the result).

        Returns True when the caption changed.
        """
        rec = self.recording
        state = rec.state_at(min(t, rec.duration))
        q = self._neutral.copy()
        known = self._joint_map >= 0
        q[known] = state.q[self._joint_map[known]]
        self.knot.show(rec, state)
        self.robot.pose(q)
        self.robot.place(*self._place(state.base))
        return self.caption.show(knot_caption(rec, t))


def record_run(recording, robot, fps: float = FPS) -> tuple[bytes, Camera]:
    """The ``.viser`` replay of a knotting run and the camera it starts from."""
    with quiet_server() as server:
        replay = KnotReplay(server, robot, recording)
        replay.camera.apply(server)
        return record(server, replay.show, frame_times(replay.duration, fps)), replay.camera


# ---------------------------------------------------------------- the live scene's insertion
def insertion_pose(robot, q0: np.ndarray, trajectories, t: float) -> np.ndarray:
    """The pose [rad] at ``t`` [s] while the arms follow ``trajectories`` from ``q0`` (as *Play insertion*)."""
    q = np.array(q0, dtype=float)
    for trajectory in trajectories:
        times = np.concatenate([[0.0], trajectory.times])
        positions = np.vstack([q0, trajectory.positions])
        for name in robot.arm_joint_names(trajectory.side):
            j = robot.joint_names.index(name)
            q[j] = np.interp(t, times, positions[:, j])
    return q


def insertion_caption(snapshot, solution, done: bool) -> str:
    """``Insertion by the virtual magnetic field`` and, per hand, its parameters or its outcome."""
    lines = ["Insertion by the virtual magnetic field"]
    for plan in solution.plans:
        p = snapshot.params(plan.side)
        sign = "+I" if plan.sign > 0 else "-I"
        if done:
            through = "passed through" if plan.insertion.passed_through else "did NOT pass through"
            lines.append(f"{plan.side} hand ({sign}): {through}, {plan.insertion.steps} steps")
        else:
            lines.append(f"{plan.side} hand ({sign}): alpha {p.alpha:.2f}, beta {p.beta:.2f}, "
                         f"gamma {1e3 * p.gamma:.1f} mm")
    return "\n".join(lines)


def record_insertion(robot, snapshot, solution, fps: float = FPS) -> tuple[bytes, Camera]:
    """The ``.viser`` replay of the live scene's current insertion: the loop with its current
    arrows, field lines, the path and its markers, and the arm(s) playing the joint trajectory."""
    from app.scene import InsertionScene

    plans = [p for p in solution.plans if len(p.trajectory.times)]
    if not plans:
        raise ValueError("no insertion to export: no hand has a path (check the arm and the loop)")
    duration = max(float(p.trajectory.times[-1]) for p in plans)
    if duration > MAX_DURATION:
        raise ValueError(f"the insertion lasts {duration:.0f} s; replays take at most {MAX_DURATION:.0f} s")
    with quiet_server() as server:
        scene = InsertionScene(server, robot, on_point_moved=lambda *_: None, on_start_moved=lambda *_: None,
                               on_target_moved=lambda *_: None)
        scene.show(snapshot, solution)
        # the drag handles (loop points, insertion starts) and the Remove marker do nothing in a replay
        for handle in [*scene.handles, *scene.starts.values(), scene.remove_marker]:
            handle.visible = False
        camera = Camera(tuple(server.initial_camera.position), tuple(server.initial_camera.look_at),
                        float(server.initial_camera.fov))  # the app's own view
        camera.apply(server)
        caption = Caption(server, camera)
        trajectories = [p.trajectory for p in plans]

        def draw(t: float) -> bool:
            scene.set_robot(insertion_pose(robot, snapshot.q, trajectories, t))
            return caption.show(insertion_caption(snapshot, solution, done=t > duration + 1e-9))

        return record(server, draw, frame_times(duration + END_HOLD, fps)), camera
