"""The app's pure state: loop control points, controller parameters, arm choice.

Every GUI callback only changes this state (validated, under a lock) and
signals the recompute worker; the worker reads a consistent
:class:`Snapshot`. Nothing here draws or talks to a browser.

Positions are in the world frame [m]: x forward from the robot, y to its
left, z up from the floor it stands on.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

import numpy as np

from field import PRESETS, InsertionParams, Loop

# Centre [m] and radius [m] of the default loop: in front of NAO's chest, inside
# both arms' reach (about (0.14, 0, 0.095) in the torso frame, torso 0.333 m up).
LOOP_CENTER = (0.14, 0.0, 0.43)
LOOP_RADIUS = 0.09

# The presets are built in their XY plane; this maps local x -> world y,
# local y -> world z, local z -> world x: a frontal loop whose normal (for the
# forward current) points away from the robot.
_FRONTAL = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

# preset name -> (Loop class-method keyword arguments at NAO scale, control points)
_PRESET_SHAPES: dict[str, tuple[dict, int]] = {
    "circle": ({"radius": LOOP_RADIUS}, 8),
    "ellipse": ({"a": 0.1, "b": 0.065}, 10),
    "folded": ({"radius": LOOP_RADIUS}, 12),
    "double": ({"radius": LOOP_RADIUS, "separation": 0.025}, 16),
    "trefoil": ({"radius": 0.1}, 15),
    "saddle": ({"radius": LOOP_RADIUS, "height": 0.03}, 12),
}
assert set(_PRESET_SHAPES) == set(PRESETS)

ARMS = ("right", "left", "both")
CURRENTS = ("forward", "reversed")  # current along the control points, or against
SIDES = ("left", "right")

MAX_CONTROL_POINTS = 64
N_RANGE = (8, 512)
ALPHA_RANGE = (0.01, 5.0)
BETA_RANGE = (0.01, 5.0)
GAMMA_RANGE = (0.001, 0.02)  # [m]
STEPS_RANGE = (10, 1000)
LINES_RANGE = (0, 128)
COORDINATE_LIMIT = 5.0  # [m]: control points farther from the origin are rejected
_DUPLICATE_TOLERANCE = 1e-6  # [m]


def preset_points(name: str, center=LOOP_CENTER) -> np.ndarray:
    """Control points [m] (k, 3) of a shape preset at NAO scale, frontal, around ``center``."""
    if name not in _PRESET_SHAPES:
        raise ValueError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    kwargs, k = _PRESET_SHAPES[name]
    local = getattr(Loop, name)(n=k, **kwargs).vertices
    local = local - local.mean(axis=0)
    return local @ _FRONTAL.T + np.asarray(center, dtype=np.float64)


def validate_points(points) -> np.ndarray:
    """Control points as a finite (k, 3) array [m], or ValueError saying what is wrong."""
    try:
        array = np.array(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("control points must be a list of [x, y, z] numbers") from None
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"control points must have shape (k, 3), got {array.shape}")
    k = len(array)
    if k < 3:
        raise ValueError(f"a loop needs at least 3 control points, got {k}")
    if k > MAX_CONTROL_POINTS:
        raise ValueError(f"at most {MAX_CONTROL_POINTS} control points, got {k}")
    finite = np.all(np.isfinite(array), axis=1)
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        raise ValueError(f"control point {i} is not finite (NaN or infinity)")
    far = np.linalg.norm(array, axis=1) > COORDINATE_LIMIT
    if far.any():
        i = int(np.flatnonzero(far)[0])
        raise ValueError(f"control point {i} lies more than {COORDINATE_LIMIT} m from the origin")
    gaps = np.linalg.norm(array[:, None, :] - array[None, :, :], axis=2)
    i, j = np.nonzero(np.triu(gaps <= _DUPLICATE_TOLERANCE, 1))
    if len(i):
        raise ValueError(f"control points {int(i[0])} and {int(j[0])} coincide (duplicate points)")
    try:
        Loop.from_control_points(array, 16)
    except ValueError as error:
        raise ValueError(f"these control points do not make a loop: {error}") from None
    return array


def clamp(value: float, bounds: tuple[float, float]) -> float:
    """``value`` clamped into ``bounds``; ValueError if it is not a finite number."""
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{value!r} is not a finite number")
    return min(max(number, bounds[0]), bounds[1])


@dataclass(frozen=True)
class Snapshot:
    """A consistent copy of the state for one recompute.

    Attributes:
        control_points: (k, 3) [m].
        n: Loop resolution (vertices).
        alpha, beta: Controller weights [-]; gamma: step length [m].
        max_steps: Step limit of the insertion.
        line_count: Field lines to trace; show_lines: draw them at all.
        arm: "right", "left" or "both".
        current: "forward" (along the control points) or "reversed".
        q: Robot configuration [rad], one value per actuated joint.
        live_loop: The loop as it is now while live mode deforms it, else None.
    """

    control_points: np.ndarray
    n: int
    alpha: float
    beta: float
    gamma: float
    max_steps: int
    line_count: int
    show_lines: bool
    arm: str
    current: str
    q: np.ndarray
    live_loop: Loop | None = None

    def base_loop(self) -> Loop:
        """The loop through the control points (no live disturbance)."""
        return Loop.from_control_points(self.control_points, self.n)

    def loop(self) -> Loop:
        """The loop as it is now: the live one while live mode runs."""
        return self.live_loop if self.live_loop is not None else self.base_loop()

    def sides(self) -> tuple[str, ...]:
        """Hands taking part: the chosen one, or ("right", "left") for both."""
        return ("right", "left") if self.arm == "both" else (self.arm,)

    def current_sign(self, side: str) -> float:
        """Sign of the virtual current for ``side``'s hand.

        With both arms the left hand follows the reversed current: the two
        hands approach the loop from opposite sides (the paper's hand-over).
        """
        sign = 1.0 if self.current == "forward" else -1.0
        return -sign if (self.arm == "both" and side == "left") else sign

    def params(self, side: str) -> InsertionParams:
        return InsertionParams(self.alpha, self.beta, self.gamma, self.current_sign(side))


@dataclass
class AppState:
    """Mutable, locked state shared by the GUI callbacks, the worker and live mode."""

    control_points: np.ndarray = field(default_factory=lambda: preset_points("circle"))
    n: int = 64
    preset: str = "circle"
    alpha: float = 1.0
    beta: float = 1.0
    gamma: float = 0.005
    max_steps: int = 400
    line_count: int = 32
    show_lines: bool = True
    arm: str = "right"
    current: str = "forward"
    q: np.ndarray = field(default_factory=lambda: np.zeros(0))
    live_loop: Loop | None = None
    selected: int | None = None  # the control point dragged last
    lock: threading.RLock = field(default_factory=threading.RLock, repr=False)

    def snapshot(self) -> Snapshot:
        with self.lock:
            return Snapshot(
                self.control_points.copy(), self.n, self.alpha, self.beta, self.gamma,
                self.max_steps, self.line_count, self.show_lines, self.arm, self.current,
                self.q.copy(), self.live_loop,
            )

    # ------------------------------------------------------------ the loop
    def set_points(self, points) -> None:
        """Replace all control points (validated; the state is unchanged on error)."""
        array = validate_points(points)
        with self.lock:
            self.control_points = array
            self.selected = None

    def move_point(self, index: int, position) -> None:
        """Move control point ``index`` to ``position`` [m] (rejected if it breaks the loop)."""
        with self.lock:
            points = self.control_points.copy()
            if not 0 <= index < len(points):
                raise ValueError(f"no control point {index}")
            points[index] = np.asarray(position, dtype=np.float64)
            self.control_points = validate_points(points)
            self.selected = index

    def add_point(self) -> int:
        """Insert a control point on the curve in the middle of the longest gap; its index."""
        with self.lock:
            points = self.control_points
            if len(points) >= MAX_CONTROL_POINTS:
                raise ValueError(f"at most {MAX_CONTROL_POINTS} control points")
            gaps = np.linalg.norm(np.roll(points, -1, axis=0) - points, axis=1)
            i = int(np.argmax(gaps))
            midpoint = 0.5 * (points[i] + points[(i + 1) % len(points)])
            curve = Loop.from_control_points(points, 32 * len(points)).vertices
            on_curve = curve[np.argmin(np.linalg.norm(curve - midpoint, axis=1))]
            self.control_points = validate_points(np.insert(points, i + 1, on_curve, axis=0))
            self.selected = i + 1
            return i + 1

    def remove_point(self) -> int:
        """Remove the control point dragged last (else the last one); its index."""
        with self.lock:
            points = self.control_points
            if len(points) <= 3:
                raise ValueError("a loop needs at least 3 control points")
            i = self.selected if self.selected is not None and self.selected < len(points) else len(points) - 1
            self.control_points = validate_points(np.delete(points, i, axis=0))
            self.selected = None
            return i

    def apply_preset(self, name: str) -> None:
        with self.lock:
            center = self.control_points.mean(axis=0)
            self.control_points = preset_points(name, center)
            self.preset = name
            self.selected = None

    # ------------------------------------------------------------ settings
    def update(self, **changes) -> None:
        """Set scalar settings, clamped into their ranges (ValueError on a bad name or value)."""
        checked = {}
        for name, value in changes.items():
            if name == "n":
                checked[name] = int(round(clamp(value, N_RANGE)))
            elif name in ("alpha", "beta", "gamma"):
                checked[name] = clamp(value, {"alpha": ALPHA_RANGE, "beta": BETA_RANGE, "gamma": GAMMA_RANGE}[name])
            elif name == "max_steps":
                checked[name] = int(round(clamp(value, STEPS_RANGE)))
            elif name == "line_count":
                checked[name] = int(round(clamp(value, LINES_RANGE)))
            elif name == "show_lines":
                checked[name] = bool(value)
            elif name == "arm":
                checked[name] = _choice(value, ARMS, "arm")
            elif name == "current":
                checked[name] = _choice(value, CURRENTS, "current")
            else:
                raise ValueError(f"unknown setting {name!r}")
        with self.lock:
            for name, value in checked.items():
                setattr(self, name, value)

    def set_q(self, q) -> None:
        with self.lock:
            self.q = np.array(q, dtype=np.float64)

    def set_live_loop(self, loop: Loop | None) -> None:
        with self.lock:
            self.live_loop = loop


def _choice(value, options: tuple[str, ...], name: str) -> str:
    if value not in options:
        raise ValueError(f"{name} must be one of {', '.join(options)}, got {value!r}")
    return str(value)


__all__ = ["AppState", "Snapshot", "clamp", "preset_points", "validate_points"]
