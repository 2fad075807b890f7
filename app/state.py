"""The app's pure state: loop control points, controller and motion settings, the insertion start.

Every GUI callback only changes this state (checked, under a lock) and
signals the recompute worker; the worker reads a consistent
:class:`Snapshot`. Nothing here draws or talks to a browser. A value that is
out of range or not a number is refused (ValueError naming the setting and
its range); nothing is clamped or rounded silently.

Positions are in the world frame [m]: x forward from the robot, y to its
left, z up from the floor it stands on.
"""

from __future__ import annotations

import math
import numbers
import threading
from dataclasses import dataclass, field

import numpy as np

from field import PRESETS, InsertionParams, Loop

# Centre [m] and radius [m] of the default loop: in front of NAO's chest, inside
# both arms' reach (about (0.14, 0, 0.095) in the torso frame, torso 0.333 m up).
LOOP_CENTER = (0.14, 0.0, 0.43)
LOOP_RADIUS = 0.09

# Where each hand waits before an insertion, torso frame [m], by hand and by the
# sign of the current it follows: on the side the field enters the default loop
# from (behind it for the forward current, in front of it for the reversed
# one), placed so the whole default insertion stays within reach.
READY_HANDS = {
    ("right", 1.0): (0.10, -0.06, -0.033), ("left", 1.0): (0.10, 0.06, -0.033),
    ("right", -1.0): (0.185, -0.05, 0.0), ("left", -1.0): (0.185, 0.05, 0.0),
}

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
CUSTOM = "custom"  # the Preset shown for a loop that is no preset (imported or edited)
PRESET_CHOICES = (*PRESETS, CUSTOM)

ARMS = ("right", "left", "both")
CURRENTS = ("forward", "reversed")  # current along the control points, or against
SIDES = ("left", "right")

MAX_CONTROL_POINTS = 64
COORDINATE_LIMIT = 5.0  # [m]: control points and starts farther from the origin are refused
_DUPLICATE_TOLERANCE = 1e-6  # [m]


@dataclass(frozen=True)
class NumberSetting:
    """A numeric setting: its GUI label, closed range and unit.

    Attributes:
        label: The control's label (named in every refusal).
        low, high: The allowed range, both ends included.
        unit: SI unit, "" for dimensionless.
        integer: Whether only whole numbers are allowed.
    """

    label: str
    low: float
    high: float
    unit: str = ""
    integer: bool = False

    def describe(self) -> str:
        """The range in words, e.g. "a number from 0.001 to 0.02 m"."""
        kind = "a whole number" if self.integer else "a number"
        unit = f" {self.unit}" if self.unit else ""
        return f"{kind} from {self.format(self.low)} to {self.format(self.high)}{unit}"

    def check(self, value, typed: str | None = None) -> float | int:
        """``value`` as a float (int for whole-number settings), or ValueError naming the setting and range.

        ``typed``: the text the value was read from, quoted in the message.
        """
        shown = repr(typed) if typed is not None else repr(value)
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
            raise ValueError(f"{self.label} must be {self.describe()}; got {shown}")
        number = float(value)
        if self.integer and not number.is_integer():
            raise ValueError(f"{self.label} must be {self.describe()}; {shown} is not a whole number")
        if not self.low <= number <= self.high:
            raise ValueError(f"{self.label} must be {self.describe()}; {shown} is out of range")
        return int(number) if self.integer else number

    def parse(self, text: str) -> float | int:
        """The value typed as ``text`` (checked), or ValueError saying why it is refused."""
        stripped = str(text).strip()
        if not stripped:
            raise ValueError(f"{self.label} must be {self.describe()}; the box is empty")
        try:
            number = float(stripped)
        except ValueError:
            raise ValueError(f"{self.label} must be {self.describe()}; {stripped!r} is not a number") from None
        if not math.isfinite(number):
            raise ValueError(f"{self.label} must be {self.describe()}; {stripped!r} is not a finite number")
        return self.check(number, stripped)

    def format(self, value) -> str:
        """Canonical text of ``value`` (shortest form that reads back as the same number)."""
        return str(int(value)) if self.integer else repr(float(value))


NUMBERS: dict[str, NumberSetting] = {
    "n": NumberSetting("Resolution n", 8, 512, integer=True),
    "alpha": NumberSetting("α (in-plane)", 0.01, 5.0),
    "beta": NumberSetting("β (normal)", 0.01, 5.0),
    "gamma": NumberSetting("γ step [m]", 0.001, 0.02, "m"),
    "max_steps": NumberSetting("Step limit", 10, 1000, integer=True),
    "line_count": NumberSetting("Lines", 0, 128, integer=True),
    "speed_fraction": NumberSetting("Joint speed [× vmax]", 0.05, 1.0),
    "hand_speed": NumberSetting("Hand speed cap [m/s]", 0.01, 0.5, "m/s"),
    "noise_sigma": NumberSetting("σ iso [m]", 0.0, 0.01, "m"),
    "cylindrical_sigma": NumberSetting("σ cyl [m]", 0.0, 0.01, "m"),
    "wave_ratio": NumberSetting("Wave amplitude / radius", 0.0, 0.5),
    "translation": NumberSetting("Translation [m]", 0.0, 0.05, "m"),
    "rotation": NumberSetting("Rotation [rad]", 0.0, 0.5, "rad"),
}
"""Every numeric setting of the app, by state attribute name: one place for labels and ranges."""

FLAGS = ("show_lines", "noise", "cylindrical", "wave", "motion")
CHOICES: dict[str, tuple[str, ...]] = {"arm": ARMS, "current": CURRENTS}
LIVE_SETTINGS = ("noise", "noise_sigma", "cylindrical", "cylindrical_sigma", "wave", "wave_ratio", "motion",
                 "translation", "rotation")


def disturbance_amplitudes(settings: dict) -> dict:
    """Live-mode amplitudes from the :data:`LIVE_SETTINGS`, 0 where switched off: noise, cylindrical [m],
    wave [-] (of the loop radius), translation [m], rotation [rad]."""
    moving = settings["motion"]
    return {
        "noise": settings["noise_sigma"] if settings["noise"] else 0.0,
        "cylindrical": settings["cylindrical_sigma"] if settings["cylindrical"] else 0.0,
        "wave": settings["wave_ratio"] if settings["wave"] else 0.0,
        "translation": settings["translation"] if moving else 0.0,
        "rotation": settings["rotation"] if moving else 0.0,
    }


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


def validate_position(position, what: str) -> np.ndarray:
    """A finite point (3,) [m] within :data:`COORDINATE_LIMIT` of the origin, or ValueError."""
    try:
        point = np.array(position, dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be an [x, y, z] point, got {position!r}") from None
    if not np.all(np.isfinite(point)):
        raise ValueError(f"{what} is not finite (NaN or infinity)")
    if np.linalg.norm(point) > COORDINATE_LIMIT:
        raise ValueError(f"{what} lies more than {COORDINATE_LIMIT} m from the origin")
    return point


@dataclass(frozen=True)
class Snapshot:
    """A consistent copy of the state for one recompute.

    Attributes:
        control_points: (k, 3) [m]; preset: the preset they came from, or "custom".
        removal_index: The control point "Remove" takes (the one dragged or added last, else the last one).
        n: Loop resolution (vertices).
        alpha, beta: Controller weights [-]; gamma: step length [m].
        max_steps: Step limit of the insertion.
        line_count: Field lines to trace; show_lines: draw them at all.
        arm: "right", "left" or "both".
        current: "forward" (along the control points) or "reversed".
        speed_fraction: Fraction of each joint's velocity limit the played and exported insertion reaches.
        hand_speed: Largest hand speed of the played and exported insertion [m/s].
        live_settings: Live-mode disturbance switches and amplitudes (:data:`LIVE_SETTINGS`).
        q: Robot configuration shown [rad], one value per actuated joint.
        starts: Insertion start per hand (both hands) [m]: the dragged one, else the ready point.
        moved_starts: The hands whose start was dragged away from their ready point.
        live_loop: The loop as it is now while live mode deforms it, else None.
    """

    control_points: np.ndarray
    preset: str
    removal_index: int
    n: int
    alpha: float
    beta: float
    gamma: float
    max_steps: int
    line_count: int
    show_lines: bool
    arm: str
    current: str
    speed_fraction: float
    hand_speed: float
    live_settings: dict
    q: np.ndarray
    starts: dict
    moved_starts: frozenset
    live_loop: Loop | None = None

    @property
    def disturbances(self) -> dict:
        """Live-mode disturbance amplitudes, 0 where switched off (:func:`disturbance_amplitudes`)."""
        return disturbance_amplitudes(self.live_settings)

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
    """Mutable, locked state shared by the GUI callbacks, the worker and the motion ticker.

    Args:
        home: Centre [m] of the default loop and of every preset: in front of the robot's chest.
        ready: World point [m] where each hand waits before an insertion, by ``(side, current sign)``.
    """

    home: np.ndarray = field(default_factory=lambda: np.array(LOOP_CENTER))
    ready: dict = field(default_factory=dict)
    control_points: np.ndarray | None = None  # default: the preset around home
    preset: str = "circle"
    n: int = 64
    alpha: float = 1.0
    beta: float = 1.0
    gamma: float = 0.005
    max_steps: int = 400
    line_count: int = 32
    show_lines: bool = True
    arm: str = "right"
    current: str = "forward"
    speed_fraction: float = 0.25  # as the robot backends' default (robots.backends.safety)
    hand_speed: float = 0.1  # [m/s]
    noise: bool = False
    noise_sigma: float = 0.002
    cylindrical: bool = False
    cylindrical_sigma: float = 0.002
    wave: bool = True
    wave_ratio: float = 0.2
    motion: bool = False
    translation: float = 0.02
    rotation: float = 0.2
    q: np.ndarray = field(default_factory=lambda: np.zeros(0))
    moved_starts: dict = field(default_factory=dict)  # side -> dragged start [m]
    live_loop: Loop | None = None
    selected: int | None = None  # the control point dragged or added last
    lock: threading.RLock = field(default_factory=threading.RLock, repr=False)

    def __post_init__(self) -> None:
        self.home = validate_position(self.home, "the home loop centre")
        if self.control_points is None:
            self.control_points = preset_points(self.preset, self.home)
        self.control_points = validate_points(self.control_points)

    @classmethod
    def for_robot(cls, robot) -> AppState:
        """The default state for ``robot``: loop and ready points in front of its chest (torso frame)."""
        from robots.reachability import FRONT_LOOP_CENTRE

        ready = {key: robot.to_world(np.array(point)) for key, point in READY_HANDS.items()}
        return cls(home=robot.to_world(np.array(FRONT_LOOP_CENTRE)), ready=ready, q=robot.neutral())

    def snapshot(self) -> Snapshot:
        with self.lock:
            points = self.control_points.copy()
            partial = Snapshot(points, self.preset, self.removal_index(), self.n, self.alpha, self.beta,
                               self.gamma, self.max_steps, self.line_count, self.show_lines, self.arm,
                               self.current, self.speed_fraction, self.hand_speed,
                               {name: getattr(self, name) for name in LIVE_SETTINGS},
                               self.q.copy(), {}, frozenset(self.moved_starts), self.live_loop)
            starts = {}
            if self.ready:
                first = partial.current_sign(partial.sides()[0])
                for side in ("right", "left"):
                    # the idle hand waits on the far side, ready to receive (the hand-over)
                    sign = partial.current_sign(side) if side in partial.sides() else -first
                    starts[side] = self.moved_starts.get(side, self.ready[side, sign]).copy()
            partial.starts.update(starts)
            return partial

    # ------------------------------------------------------------ the loop
    def set_points(self, points) -> None:
        """Replace all control points (validated; the state is unchanged on error). The loop is "custom"."""
        array = validate_points(points)
        with self.lock:
            self.control_points = array
            self.preset = CUSTOM
            self.selected = None

    def move_point(self, index: int, position) -> None:
        """Move control point ``index`` to ``position`` [m] (refused if it breaks the loop)."""
        with self.lock:
            points = self.control_points.copy()
            if not 0 <= index < len(points):
                raise ValueError(f"no control point {index}")
            points[index] = np.asarray(position, dtype=np.float64)
            self.control_points = validate_points(points)
            self.preset = CUSTOM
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
            self.preset = CUSTOM
            self.selected = i + 1
            return i + 1

    def removal_index(self) -> int:
        """The control point :meth:`remove_point` takes: the one dragged or added last, else the last one."""
        with self.lock:
            k = len(self.control_points)
            return self.selected if self.selected is not None and self.selected < k else k - 1

    def remove_point(self) -> int:
        """Remove the control point :meth:`removal_index` names; its index."""
        with self.lock:
            points = self.control_points
            if len(points) <= 3:
                raise ValueError("a loop needs at least 3 control points")
            i = self.removal_index()
            self.control_points = validate_points(np.delete(points, i, axis=0))
            self.preset = CUSTOM
            self.selected = None
            return i

    def apply_preset(self, name: str) -> None:
        """The preset shape in front of the chest (:attr:`home`); "custom" keeps the loop as it is."""
        if name == CUSTOM:
            with self.lock:
                self.preset = CUSTOM
            return
        points = preset_points(name, self.home)  # ValueError for an unknown name
        with self.lock:
            self.control_points = points
            self.preset = name
            self.selected = None

    def reset_loop(self) -> None:
        """The default loop: a circle in front of the chest at the default resolution."""
        points = preset_points("circle", self.home)
        with self.lock:
            self.control_points = points
            self.preset = "circle"
            self.n = type(self).n
            self.selected = None

    # ------------------------------------------------------------ the insertion start
    def move_start(self, side: str, position) -> None:
        """Start ``side``'s insertions from ``position`` [m] instead of its ready point."""
        if side not in SIDES:
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        point = validate_position(position, f"the {side} start")
        with self.lock:
            self.moved_starts[side] = point

    def reset_starts(self) -> None:
        """Every hand starts from its ready point again."""
        with self.lock:
            self.moved_starts = {}

    # ------------------------------------------------------------ settings
    def update(self, **changes) -> None:
        """Set settings (:data:`NUMBERS`, :data:`FLAGS`, :data:`CHOICES`); all or nothing.

        Raises:
            ValueError: An unknown name, or a value out of range or of the wrong kind
                (the message names the setting and its range); nothing is changed.
        """
        checked = {}
        for name, value in changes.items():
            if name in NUMBERS:
                checked[name] = NUMBERS[name].check(value)
            elif name in FLAGS:
                if not isinstance(value, (bool, np.bool_)):
                    raise ValueError(f"{name} must be true or false, got {value!r}")
                checked[name] = bool(value)
            elif name in CHOICES:
                if value not in CHOICES[name]:
                    raise ValueError(f"{name} must be one of {', '.join(CHOICES[name])}, got {value!r}")
                checked[name] = str(value)
            else:
                raise ValueError(f"unknown setting {name!r}")
        with self.lock:
            for name, value in checked.items():
                setattr(self, name, value)

    def set_q(self, q) -> None:
        with self.lock:
            self.q = np.array(q, dtype=np.float64)

    def set_joints(self, indices, values) -> np.ndarray:
        """Set only the joints at ``indices`` to ``values`` [rad] (others keep what they are now); the new q.

        For a writer that moved some joints while another changed others (an arm tracking a target while a
        hand closes): neither change is lost.
        """
        with self.lock:
            q = self.q.copy()
            q[np.asarray(indices, dtype=np.int64)] = values
            self.q = q
            return q.copy()

    def set_live_loop(self, loop: Loop | None) -> None:
        with self.lock:
            self.live_loop = loop


__all__ = ["CUSTOM", "NUMBERS", "AppState", "NumberSetting", "Snapshot", "preset_points", "validate_points"]
