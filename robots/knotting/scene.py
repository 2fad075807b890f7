"""The knotting scene: rope world + NAO + references, advanced one control tick at a time.

Every control tick (``control_dt`` [s]) the actions write hand references
(world frame [m]) and the base reference; :meth:`Scene.advance` then

1. limits each hand reference to ``hand_speed`` [m/s] from the current hand and,
   when the rope the hand pulls on is stretched beyond ``yield_stretch``,
   drops the part of the step along the pull (a force-limited grip; hands
   following the field in an insertion keep to their path),
2. solves the arm's IK (warm-started) and places the hand's mocap body at the
   arm's forward kinematics (so an unreachable reference leaves the hand where
   the arm can get, never where it was asked to be),
3. moves the base toward its reference (bounded speed),
4. places the anchoring ring as the disturbance provider says,
5. steps the physics ``control_dt / timestep`` times and records the state.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from field import Loop

from .rope import HANDS, RopeSpec, RopeWorld, ring_polyline


@dataclass(frozen=True)
class SceneSpec:
    """Geometry of the scene (robot at the origin facing +x at the start).

    The rope lies as a lasso: both legs come down through the (large,
    horizontal) anchoring ring to a *neck* below it, and the rope between
    the legs is a horizontal *eye* (a circle) beside the neck, on the +y
    side. Step 6 turns the base about the vertical through the neck, which
    crosses the legs at the neck and closes the eye into the rope's own loop;
    step 7 passes R0 down through it.

    Attributes:
        ring_center: Anchoring ring centre [m] (world); the neck is below it.
        ring_normal: Ring normal (the insertion direction through it).
        hold_height: Height at which both hands hold the rope ends [m].
        hold_offset: Half the distance between the holding hands (along y) [m].
        neck_height: Height of the neck and of the eye's plane [m].
        eye_radius: Radius of the eye [m].
        control_dt: Control tick [s].
        hand_speed: Largest hand speed [m/s].
        base_speed: Largest base speed [m/s].
        turn_speed: Largest base angular speed [rad/s] (TurnBase is rate limited to it).
        turn_sign: Sense of the turns of step 6 (+1 counter-clockwise seen from above).
        yield_stretch: Rope stretch (edge / rest length) above which a holding hand stops pulling
            further along the rope (a force-limited grip).
        loop_entry: Side from which R0 enters the rope's own loop in step 7 (world direction) after an
            odd number of turns of step 6; the opposite side after an even number.
        r0_extra: Extra length [m] of the R0 leg (it bulges out, -y, above the ring); 0 for the
            standard lasso. 7_3's second wrap of R0 round the loop needs the slack.
    """

    ring_center: tuple[float, float, float] = (0.14, -0.02, 0.45)
    ring_normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    hold_height: float = 0.50
    hold_offset: float = 0.06
    neck_height: float = 0.40
    eye_radius: float = 0.04
    control_dt: float = 0.01
    hand_speed: float = 0.08
    base_speed: float = 0.1
    turn_speed: float = 0.6
    turn_sign: float = -1.0
    yield_stretch: float = 1.15
    loop_entry: tuple[float, float, float] = (0.0, 0.0, 1.0)
    r0_extra: float = 0.0

    def hold(self, side: str) -> tuple[float, float, float]:
        """Where ``side`` holds its rope end before step 6 [m] (either side of the neck)."""
        cx, cy, _ = self.ring_center
        sign = 1.0 if side == "left" else -1.0
        return (cx, cy + sign * self.hold_offset, self.hold_height)


def initial_rope(spec: SceneSpec, spacing: float = 0.0125) -> np.ndarray:
    """Initial rope shape [m] from R0 to Rf (the lasso, see :class:`SceneSpec`).

    R0 floats just below the right hold pose, its leg comes down through the
    ring to the neck, the eye lies horizontally on the +y side of the neck,
    and the Rf leg lies slack under the ring, its end Rf pointing up below the
    ring for step 2.
    """
    from scipy.interpolate import CubicSpline  # scipy comes with the field/robot stack

    cx, cy, cz = spec.ring_center
    zn, r = spec.neck_height, spec.eye_radius
    h = spec.hold_offset
    e = spec.r0_extra
    ctrl = [(cx, cy - 0.9 * h, spec.hold_height - 0.01)]
    if e > 0:  # a longer R0 leg: it bulges out (-y) above the ring before coming down through it
        ctrl.append((cx + 0.015, cy - 0.9 * h - e, spec.hold_height - 0.005))
    ctrl += [(cx + 0.01, cy - 0.5 * h, 0.5 * (spec.hold_height + zn)),
            (cx + 0.012, cy - 0.004, zn + 0.006)]
    for a in np.linspace(-0.5 * math.pi, 1.5 * math.pi, 13)[2:-2]:
        ctrl.append((cx + r * math.cos(a), cy + r + r * math.sin(a), zn))
    ctrl += [(cx - 0.012, cy - 0.004, zn + 0.006), (cx - 0.04, cy - 0.015, zn + 0.01),
             (cx - 0.065, cy + 0.01, zn + 0.015), (cx - 0.06, cy + 0.045, zn + 0.02),
             (cx - 0.03, cy + 0.05, cz - 0.025), (cx - 0.012, cy + 0.025, cz - 0.02),
             (cx - 0.005, cy + 0.005, cz - 0.018)]
    ctrl = np.array(ctrl)
    t = np.r_[0, np.cumsum(np.linalg.norm(np.diff(ctrl, axis=0), axis=1))]
    dense = CubicSpline(t, ctrl)(np.linspace(0, t[-1], 4000))
    s = np.r_[0, np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))]
    n = int(round(s[-1] / spacing)) + 1
    return np.stack([np.interp(np.linspace(0, s[-1], n), s, dense[:, k]) for k in range(3)], axis=1)


def _segment_distances(a0, a1, b0, b1) -> np.ndarray:
    """Closest distances between segments a0-a1 and b0-b1 (broadcast arrays (..., 3)) [m]."""
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0
    a = np.einsum("...i,...i", d1, d1)
    e = np.einsum("...i,...i", d2, d2)
    f = np.einsum("...i,...i", d2, r)
    c = np.einsum("...i,...i", d1, r)
    b = np.einsum("...i,...i", d1, d2)
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-18, np.clip((b * f - c * e) / denom, 0, 1), 0.0)
        t = (b * s + f) / np.maximum(e, 1e-18)
        s = np.where(t < 0, np.clip(-c / np.maximum(a, 1e-18), 0, 1), np.where(t > 1, np.clip((b - c) / np.maximum(a, 1e-18), 0, 1), s))
        t = np.clip(t, 0, 1)
    p = a0 + s[..., None] * d1
    q = b0 + t[..., None] * d2
    return np.linalg.norm(p - q, axis=-1)


def rope_self_distance(points: np.ndarray, skip: int = 2) -> float:
    """Smallest distance between rope edges (capsule axes) at least ``skip`` edges apart [m].

    With rope radius r, a value >= ~2r means no capsule overlaps another
    (no tunnelling); adjacent edges (which share a vertex) are skipped.
    """
    p = np.asarray(points, float)
    i, j = np.triu_indices(len(p) - 1, k=skip)
    return float(np.min(_segment_distances(p[i], p[i + 1], p[j], p[j + 1])))


def polyline_distance(a: np.ndarray, b: np.ndarray, closed_b: bool = False) -> float:
    """Smallest distance between the edges of polyline ``a`` and polyline ``b`` [m]."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    b1 = np.roll(b, -1, axis=0) if closed_b else b[1:]
    b0 = b if closed_b else b[:-1]
    return float(np.min(_segment_distances(a[:-1, None], a[1:, None], b0[None], b1[None])))


@dataclass
class Scene:
    """Everything the actions read and command.

    Attributes:
        world: The MuJoCo rope world.
        robot: The NAO model (``robots.Robot``), base pose included.
        q: Current joint angles [rad] in ``robot.joint_names`` order.
        refs: Hand references [m] (world) written by the actions this tick.
        base_ref: Base reference (x [m], y [m], yaw [rad]).
        ring_provider: ``tick -> Loop`` (the ring as it is now).
        tick: Control ticks so far.
    """

    spec: SceneSpec
    world: RopeWorld
    robot: object
    q: np.ndarray
    refs: dict[str, np.ndarray]
    base_ref: np.ndarray
    ring_provider: Callable[[int], Loop]
    tick: int = 0
    loop_pair: tuple[int, int] | None = None
    rigid: set = field(default_factory=set)
    ik_error_max: float = 0.0
    stretch_max: float = 1.0
    self_distance_min: float = float("inf")
    ring_distance_min: float = float("inf")
    yaw_rate_max: float = 0.0
    record_every: int = 5
    times: list[float] = field(default_factory=list)
    joints: list[np.ndarray] = field(default_factory=list)
    hand_log: dict[str, list[np.ndarray]] = field(default_factory=lambda: {h: [] for h in HANDS})
    base_log: list[tuple[float, float, float]] = field(default_factory=list)
    rope_log: list[np.ndarray] = field(default_factory=list)
    rope_every: int = 25
    hooks: list[Callable[[Scene], None]] = field(default_factory=list)

    @classmethod
    def create(cls, spec: SceneSpec = SceneSpec(), rope: RopeSpec | None = None, robot=None,
               ring_provider: Callable[[int], Loop] | None = None) -> Scene:
        """Build the world and place the robot's hands where its neutral arms put them."""
        if robot is None:
            from robots import load_nao

            robot = load_nao()
        from robots import BasePose

        robot.base_pose = BasePose(0.0, 0.0, 0.0)
        points = initial_rope(spec)
        rope = rope or RopeSpec()
        rope = RopeSpec(**{**rope.__dict__, "length": float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1))),
                           "vertices": len(points)})
        ring = ring_polyline(spec.ring_center, spec.ring_normal, rope.ring_radius, rope.ring_segments)
        ring_loop = Loop(ring)
        provider = ring_provider or (lambda tick: ring_loop)
        q = robot.neutral()
        starts = {"left": np.array(spec.hold("left")), "right": points[-1]}
        for side in HANDS:
            q = robot.solve_ik(side, starts[side], q).q
        hands = {side: robot.hand_position(side, q) for side in HANDS}
        world = RopeWorld.build(points, provider(0).vertices, rope, hands)
        return cls(spec, world, robot, q, dict(hands), np.zeros(3), provider)

    # ----------------------------------------------------------- helpers
    @property
    def time(self) -> float:
        return self.world.time

    def ring(self) -> Loop:
        """The anchoring ring as it is now."""
        return self.ring_provider(self.tick)

    def hand(self, side: str) -> np.ndarray:
        return self.world.hand(side)

    def end_index(self, end: str) -> int:
        """Vertex index of rope end ``"R0"`` or ``"Rf"``."""
        return 0 if end == "R0" else self.world.spec.vertices - 1

    def holder(self, end: str) -> str | None:
        """Which hand holds rope end ``end`` (None if neither)."""
        index = self.end_index(end)
        for side in HANDS:
            if self.world.held[side] == index:
                return side
        return None

    def base_pose(self):
        return self.robot.base_pose

    def tension(self, side: str) -> tuple[float, np.ndarray] | None:
        """Stretch of the rope the hand pulls on, and the pull direction (unit), or None when the hand is open.

        The stretch is the largest edge length / rest length between the held
        vertex and the nearest vertex held elsewhere (the fixture or the other
        hand) along the rope; the direction points from the held vertex's
        neighbour (on that side) to the hand.
        """
        v = self.world.held[side]
        if v is None:
            return None
        p = self.world.data.flexvert_xpos
        n = len(p)
        anchors = set(self.world.clamped) | {h for s, h in self.world.held.items() if s != side and h is not None}
        step = 1 if v < n // 2 else -1  # toward the rope's middle
        u = v + step
        j = u
        while 0 <= j < n and j not in anchors:
            j += step
        j = min(max(j, 0), n - 1)
        lo, hi = sorted((v, j))
        stretch = float(np.max(np.linalg.norm(np.diff(p[lo:hi + 1], axis=0), axis=1))) / self.world.spec.spacing
        d = self.world.hand(side) - p[u]
        return stretch, d / max(float(np.linalg.norm(d)), 1e-12)

    def yield_to_tension(self, side: str, hand: np.ndarray, target: np.ndarray) -> np.ndarray:
        """A compliant grip: when the rope the hand pulls on is stretched beyond ``spec.yield_stretch``,
        the hand does not move further along the pull (it still moves across it). Hands in ``rigid``
        (an insertion following the field) keep to their path."""
        t = None if side in self.rigid else self.tension(side)
        if t is None or t[0] <= self.spec.yield_stretch:
            return target
        step = target - hand
        along = float(step @ t[1])
        return target - along * t[1] if along > 0 else target

    # ----------------------------------------------------------- the tick
    def advance(self) -> None:
        """Apply this tick's references and step the physics (see module docs)."""
        from robots import BasePose

        spec = self.spec
        dt = spec.control_dt
        # base toward its reference (bounded)
        pose = self.robot.base_pose
        cur = np.array([pose.x, pose.y, pose.yaw])
        delta = self.base_ref - cur
        delta[2] = (delta[2] + math.pi) % (2 * math.pi) - math.pi
        lin = np.linalg.norm(delta[:2])
        lim = spec.base_speed * dt
        if lin > lim:
            delta[:2] *= lim / lin
        delta[2] = float(np.clip(delta[2], -spec.turn_speed * dt, spec.turn_speed * dt))
        self.yaw_rate_max = max(self.yaw_rate_max, abs(float(delta[2])) / dt)
        new = cur + delta
        self.robot.base_pose = BasePose(float(new[0]), float(new[1]), float(new[2]))
        for side in HANDS:
            hand = self.world.hand(side)
            step = self.refs[side] - hand
            norm = float(np.linalg.norm(step))
            target = hand + step * min(1.0, spec.hand_speed * dt / norm) if norm > 1e-12 else hand
            target = self.yield_to_tension(side, hand, target)
            result = self.robot.solve_ik(side, target, self.q)
            self.q = result.q
            placed = self.robot.hand_position(side, self.q)
            self.ik_error_max = max(self.ik_error_max, float(np.linalg.norm(placed - target)))
            self.world.set_hand(side, placed)
        self.world.set_ring(self.ring_provider(self.tick).vertices)
        for hook in self.hooks:
            hook(self)
        self.world.step(max(1, int(round(dt / self.world.spec.timestep))))
        self.tick += 1
        self.stretch_max = max(self.stretch_max, self.world.edge_stretch())
        rope_now = self.world.rope()
        self.self_distance_min = min(self.self_distance_min, rope_self_distance(rope_now))
        self.ring_distance_min = min(self.ring_distance_min,
                                     polyline_distance(rope_now, self.ring_provider(self.tick).vertices, closed_b=True))
        if self.tick % self.record_every == 0:
            self.times.append(self.time)
            self.joints.append(self.q.copy())
            for side in HANDS:
                self.hand_log[side].append(self.world.hand(side))
            p = self.robot.base_pose
            self.base_log.append((p.x, p.y, p.yaw))
        if self.tick % self.rope_every == 0:
            self.rope_log.append(self.world.rope())
