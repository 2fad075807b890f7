"""The knotting scene: the rope world + NAO + references, advanced one control tick at a time.

Every control tick (``control_dt`` [s]) the actions write hand references
(world frame [m]) and the base reference; :meth:`KnotScene.advance` then

1. moves the base toward its reference (bounded linear and angular speed),
   never closer to the table's centre than ``base_clearance`` (NAO stands at
   the table and walks round it, it does not walk through it),
2. limits each hand reference to ``hand_speed`` [m/s] from the current hand,
   keeps the grip point above the table top and, when the cord pulls on the
   hand harder than ``grip_limit`` [N], gives way along the pull (a
   force-limited grip; hands following the field keep to their path),
3. moves each arm by one IK descent from where it is, no joint faster than its
   velocity limit and no restarts (so the arm never jumps to another branch
   between ticks), and places the hand's mocap body at the arm's forward
   kinematics (so an unreachable reference leaves the hand where the arm can
   get, never where it was asked to be),
4. places the anchoring ring as the disturbance provider says,
5. steps the physics ``control_dt / timestep`` times, then measures what a
   reviewer checks (rope self-distance, rope to ring, hands and table) and
   records the state.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from field import Loop

from . import geometry
from .events import ActiveStep
from .rope import HANDS, RopeSpec, RopeWorld, WorldSpec, ring_polyline


@dataclass(frozen=True)
class SceneSpec:
    """Layout and control limits of the scene (robot torso at the origin facing +x at the start).

    The cord lies coiled on a small round table (see :class:`~.rope.WorldSpec`)
    with both ends near the middle, under the anchoring ring, which a post
    clamped to the table's edge holds above the table. Step 3 threads Rf up
    through the ring, step 5 lifts R0 up through it too, so both legs hang from
    the hands through the ring in a U (a lasso). Step 6 turns the base about
    the vertical through the ring's centre: the legs cross below the ring and
    the bottom of the U hangs from that crossing as the rope's own loop.

    Attributes:
        ring_center: Anchoring ring centre [m] (world).
        ring_normal: Ring normal (unit after normalising; +z: horizontal ring).
        rope_length: Length of the cord [m].
        coil_radius: Outer radius of the coil the cord lies in on the table at the start [m] (the tray's rim
            holds it; see :class:`~.rope.WorldSpec`).
        ends_at: Direction (angle about the table's centre, from +x) [rad] toward which both ends lie.
        coil_sense: +1: the coil runs anticlockwise (seen from above) from R0, -1 clockwise.
        hold_height: Height at which both hands hold the rope ends [m].
        hold_offset: Half the distance between the holding hands (along the robot's y) [m].
        hold_shift: Offsets of the left and right hold points [m] (the trial randomisation moves them).
        lift_clearance: Height above the ring at which a lifted end passes over its centre [m].
        handover: Where (torso frame x, y) [m] step 4 hands Rf from one hand to the other.
        control_dt: Control tick [s].
        hand_speed: Largest hand speed [m/s].
        base_speed: Largest base speed [m/s].
        turn_speed: Largest base angular speed [rad/s] (TurnBase is rate limited to it).
        turn_sign: Sense of the turns of step 6 (+1 counter-clockwise seen from above); -1 walks NAO round
            the table's +y side, away from the ring's post.
        base_clearance: Smallest distance from the torso's vertical axis to the table's centre [m]: the
            table's radius and the ring's post beside it (10 cm) plus NAO's chest (4.9 cm in front of the
            torso axis) plus 6 mm.
        grip_limit: Pull [N] of the cord on a holding hand above which the hand gives way (NAO's hand
            holds about 0.3 kg; a stronger pull slides it along the pull rather than tearing the cord).
        grip_compliance: How far [m/N] per control tick a hand gives way per newton above ``grip_limit``.
    """

    ring_center: tuple[float, float, float] = (0.155, 0.0, 0.49)
    ring_normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    rope_length: float = 0.48
    coil_radius: float = 0.075
    ends_at: float = -2.6
    coil_sense: float = 1.0
    hold_height: float = 0.55
    hold_offset: float = 0.06
    hold_shift: tuple[tuple[float, float, float], tuple[float, float, float]] = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    lift_clearance: float = 0.03
    handover: tuple[float, float] = (0.14, 0.0)
    control_dt: float = 0.02
    hand_speed: float = 0.08
    base_speed: float = 0.1
    turn_speed: float = 0.6
    turn_sign: float = -1.0
    base_clearance: float = 0.155
    grip_limit: float = 2.0
    grip_compliance: float = 0.0005

    def hold(self, side: str) -> tuple[float, float, float]:
        """Where ``side`` holds its rope end before step 6 [m] (either side above the ring)."""
        cx, cy, _ = self.ring_center
        sign = 1.0 if side == "left" else -1.0
        shift = self.hold_shift[0 if side == "left" else 1]
        return (cx + shift[0], cy + sign * self.hold_offset + shift[1], self.hold_height + shift[2])

    def above_ring(self, side: str) -> tuple[float, float, float]:
        """A point ``lift_clearance`` above the ring's centre, offset a little toward ``side``'s hold [m]."""
        cx, cy, cz = self.ring_center
        sign = 1.0 if side == "left" else -1.0
        return (cx, cy + 0.3 * sign * self.hold_offset, cz + self.lift_clearance)


def initial_rope(spec: SceneSpec, world: WorldSpec, rope: RopeSpec) -> np.ndarray:
    """The cord at rest on the table [m], R0 to Rf: coiled inside the tray's rim round the ring's axis.

    The coil starts at R0 against the rim (radius ``coil_radius``) and runs
    round (``coil_sense``); when the cord is longer than one turn it
    spirals inward by 2.1 diameters per turn so it never lies on itself. It is
    turned so that both ends lie toward ``ends_at`` (the robot's right front),
    where the right arm reaches down to the table. The cord is stress-free
    straight (:func:`~.rope.straighten_rest_shape`): the rim, not friction,
    keeps the coil from springing open.
    """
    cx, cy, _ = spec.ring_center
    tx, ty = world.table_center
    z = world.table_height + rope.radius + 0.5 * world.margin
    rho = spec.coil_radius
    pitch = 2.1 * 2 * rope.radius  # radius lost per turn [m]
    # arc length of r(t) = rho - pitch t / (2 pi) over t in [0, T]
    k = pitch / (2 * math.pi)
    total = (rho - math.sqrt(max(rho * rho - 2 * k * spec.rope_length, 0.0))) / k
    if not math.isfinite(total) or rho - k * total < 3 * rope.radius:
        raise ValueError(f"a cord of {spec.rope_length} m does not fit in a coil of radius {rho} m")
    t = np.linspace(0.0, total, max(400, int(total * 200)))
    d = total % (2 * math.pi)  # the ends straddle ends_at: the short way between them is centred on it
    sense = 1.0 if spec.coil_sense > 0 else -1.0
    start = spec.ends_at - sense * (0.5 * d + (math.pi if d > math.pi else 0.0))
    angle = start + sense * t
    radius = rho - k * t
    points = np.stack([tx + radius * np.cos(angle), ty + radius * np.sin(angle), np.full_like(t, z)], axis=1)
    s = np.r_[0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    n = max(int(round(s[-1] / rope.spacing)) + 1, 3)
    return np.stack([np.interp(np.linspace(0, s[-1], n), s, points[:, i]) for i in range(3)], axis=1)


def rope_self_distance(points: np.ndarray, skip: int = 2) -> float:
    """Smallest distance between rope edges (capsule axes) at least ``skip`` edges apart [m].

    With rope radius r, a value >= ~2r means no capsule overlaps another
    (no tunnelling); adjacent edges (which share a vertex) are skipped.
    """
    return geometry.self_distance(points, skip)


def polyline_distance(a: np.ndarray, b: np.ndarray, closed_b: bool = False) -> float:
    """Smallest distance between the edges of polyline ``a`` and polyline ``b`` [m]."""
    return geometry.polyline_distance(a, b, closed_b)


@dataclass
class Clearances:
    """The smallest gaps seen at the recorded steps of a run (every ``record_every`` ticks; capsule axes and
    surfaces) [m].

    Attributes:
        self_distance: Between non-adjacent rope edges (axis to axis); the rope's diameter means touching.
        ring: Rope axis to ring tube axis (touching: rope radius + tube radius).
        hands: Rope axis to the hands' collision spheres' centres (touching: rope radius + sphere radius);
            the grasped vertex and its two neighbours on each side are not counted.
        table: Lowest rope vertex over the table top, minus the table height (touching: the rope radius).
        stand: Rope axis to the stand's post axis (touching: rope radius + post radius).
        self_distance_time: When the self-distance was smallest [s].
        self_distance_step: The step running then ("" when none).
    """

    self_distance: float = float("inf")
    ring: float = float("inf")
    hands: float = float("inf")
    table: float = float("inf")
    stand: float = float("inf")
    self_distance_time: float = 0.0
    self_distance_step: str = ""


@dataclass
class KnotScene:
    """Everything the actions read and command.

    Attributes:
        spec: The layout.
        world: The MuJoCo rope world.
        robot: The NAO model (``robots.Robot``), base pose included.
        q: Current joint angles [rad] in ``robot.joint_names`` order.
        refs: Hand references [m] (world) written by the actions this tick.
        base_ref: Base reference (x [m], y [m], yaw [rad]).
        ring_provider: ``tick -> Loop`` (the ring as it is now).
        tick: Control ticks so far.
        active: The step running now (set by the actions).
        loop_pair: The crossing (i, j) closing the rope's own loop, once the fixture holds it.
        rigid: Hands that keep to their reference (no yielding to the rope's tension).
        clearances: Smallest gaps seen (see :class:`Clearances`).
    """

    spec: SceneSpec
    world: RopeWorld
    robot: object
    q: np.ndarray
    refs: dict[str, np.ndarray]
    base_ref: np.ndarray
    ring_provider: Callable[[int], Loop]
    tick: int = 0
    active: ActiveStep | None = None
    loop_pair: tuple[int, int] | None = None
    rigid: set = field(default_factory=set)
    ik_error_max: float = 0.0
    stretch_max: float = 1.0
    clearances: Clearances = field(default_factory=Clearances)
    yaw_rate_max: float = 0.0
    record_every: int = 2
    times: list[float] = field(default_factory=list)
    joints: list[np.ndarray] = field(default_factory=list)
    hand_log: dict[str, list[np.ndarray]] = field(default_factory=lambda: {h: [] for h in HANDS})
    base_log: list[tuple[float, float, float]] = field(default_factory=list)
    rope_log: list[np.ndarray] = field(default_factory=list)
    rope_every: int = 12
    hooks: list[Callable[[KnotScene], None]] = field(default_factory=list)
    physics_seconds: float = 0.0  # wall time spent in MuJoCo's steps [s] (the bench's profile of the tick)
    # per hand, the (target, hand) of a tick whose IK reached it: the same target with the base still needs no IK
    _holding: dict = field(default_factory=dict)

    @classmethod
    def create(cls, spec: SceneSpec | None = None, rope: RopeSpec | None = None, world: WorldSpec | None = None,
               robot=None, ring_provider: Callable[[int], Loop] | None = None) -> KnotScene:
        """Build the world and place the robot's hands: the left at its hold, the right above Rf."""
        spec, rope, world = spec or SceneSpec(), rope or RopeSpec(), world or WorldSpec()
        if robot is None:
            from robots import load_nao

            robot = load_nao()
        from robots import BasePose

        robot.base_pose = BasePose(0.0, 0.0, 0.0)
        points = initial_rope(spec, world, rope)
        ring = ring_polyline(spec.ring_center, spec.ring_normal, world.ring_radius, world.ring_segments)
        ring_loop = Loop(ring)
        provider = ring_provider or (lambda tick: ring_loop)
        q = robot.neutral()
        starts = {"left": np.array(spec.hold("left")), "right": points[-1] + (0.0, 0.0, 0.03)}
        for side in HANDS:
            q = robot.solve_ik(side, starts[side], q).q
        hands = {side: robot.hand_position(side, q) for side in HANDS}
        rope_world = RopeWorld.build(points, provider(0).vertices, rope, world, hands)
        for side in HANDS:
            rope_world.set_hand(side, hands[side], 0.0)
        return cls(spec, rope_world, robot, q, dict(hands), np.zeros(3), provider)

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
        return 0 if end == "R0" else self.world.vertices - 1

    def holder(self, end: str) -> str | None:
        """Which hand holds rope end ``end`` (None if neither)."""
        index = self.end_index(end)
        for side in HANDS:
            if self.world.held[side] == index:
                return side
        return None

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
        stretch = float(np.max(np.linalg.norm(np.diff(p[lo:hi + 1], axis=0), axis=1))) / self.world.spacing
        d = self.world.hand(side) - p[u]
        return stretch, d / max(float(np.linalg.norm(d)), 1e-12)

    def yield_to_tension(self, side: str, hand: np.ndarray, target: np.ndarray) -> np.ndarray:
        """A force-limited grip: when the cord pulls (or pushes) the hand harder than ``spec.grip_limit`` [N],
        the hand makes no further headway against that force and gives way along it by ``grip_compliance``
        [m/N] per newton over the limit (it still moves across it). Hands in ``rigid`` (a tightening, whose
        criterion is the force itself) keep to their path."""
        if side in self.rigid or self.world.held[side] is None:
            return target
        force = self.world.grip_vector(side)
        magnitude = float(np.linalg.norm(force))
        if magnitude <= self.spec.grip_limit:
            return target
        along = force / magnitude  # the way the cord pushes the hand
        step = target - hand
        against = float(step @ along)
        if against < 0:
            target = target - against * along
        return target + self.spec.grip_compliance * (magnitude - self.spec.grip_limit) * along

    def above_table(self, point: np.ndarray) -> np.ndarray:
        """``point`` with its height raised to the table top plus the rope's radius where it is over the table."""
        w = self.world.spec
        cx, cy = w.table_center
        over = math.hypot(point[0] - cx, point[1] - cy) < w.table_radius + w.hand_radius
        floor = w.table_height + self.world.rope_spec.radius
        if over and point[2] < floor:
            point = point.copy()
            point[2] = floor
        return point

    def base_settled(self) -> bool:
        """The base is where its reference takes it (within 1 mm; a reference too near the table counts as
        reached where the base stops at the table's clearance)."""
        pose = self.robot.base_pose
        return float(np.linalg.norm(self._keep_off_table(self.base_ref[:2]) - (pose.x, pose.y))) < 1e-3

    def _keep_off_table(self, xy: np.ndarray) -> np.ndarray:
        cx, cy = self.world.spec.table_center
        d = xy - (cx, cy)
        r = float(np.linalg.norm(d))
        if r >= self.spec.base_clearance:
            return xy
        direction = d / r if r > 1e-9 else np.array([-1.0, 0.0])
        return np.array([cx, cy]) + self.spec.base_clearance * direction

    # ----------------------------------------------------------- the tick
    def advance(self) -> None:
        """Apply this tick's references and step the physics (see module docs)."""
        from robots import BasePose

        spec = self.spec
        dt = spec.control_dt
        pose = self.robot.base_pose
        cur = np.array([pose.x, pose.y, pose.yaw])
        delta = self.base_ref - cur
        delta[2] = (delta[2] + math.pi) % (2 * math.pi) - math.pi
        lin = float(np.linalg.norm(delta[:2]))
        lim = spec.base_speed * dt
        if lin > lim:
            delta[:2] *= lim / lin
        delta[2] = float(np.clip(delta[2], -spec.turn_speed * dt, spec.turn_speed * dt))
        self.yaw_rate_max = max(self.yaw_rate_max, abs(float(delta[2])) / dt)
        new = cur + delta
        new[:2] = self._keep_off_table(new[:2])
        base_moved = bool(np.any(new != cur))
        if base_moved:  # the base stands still most of the time: keep its transforms
            self.robot.base_pose = BasePose(float(new[0]), float(new[1]), float(new[2]))
        before = {side: self.world.hand(side) for side in HANDS}
        self.world.refresh_grip_forces()
        for side in HANDS:
            hand = before[side]
            step = self.refs[side] - hand
            norm = float(np.linalg.norm(step))
            target = hand + step * min(1.0, spec.hand_speed * dt / norm) if norm > 1e-12 else hand
            target = self.above_table(self.yield_to_tension(side, hand, target))
            holding = self._holding.get(side)
            if not base_moved and holding is not None and np.array_equal(holding[0], target):
                placed = holding[1]  # only this method moves the arms: the same target gives the same pose
            else:
                result = self.robot.follow_ik(side, target, self.q, dt)
                self.q = result.q
                placed = self.robot.hand_position(side, self.q)
                self._holding[side] = (target, placed) if result.reached else None
            self.ik_error_max = max(self.ik_error_max, float(np.linalg.norm(placed - target)))
            self.world.set_hand(side, placed, float(new[2]))
        ring_now = self.ring_provider(self.tick).vertices
        self.world.set_ring(ring_now)
        for hook in self.hooks:
            hook(self)
        # the hands move at constant speed through the tick: their mocap bodies follow the straight line from
        # where they were to where the arms put them, substep by substep (no jump at the tick)
        substeps = max(1, int(round(dt / self.world.spec.timestep)))
        mocap = self.world.hands_mocap
        start = np.array([before[side] for side in HANDS])
        fractions = np.arange(1, substeps + 1) / substeps
        path = start + fractions[:, None, None] * (self.world.data.mocap_pos[mocap] - start)
        mocap_pos, physics_step = self.world.data.mocap_pos, self.world.step  # looked up once: 10 substeps a tick
        started = time.perf_counter()
        for hands_now in path:
            mocap_pos[mocap] = hands_now
            physics_step(1)
        self.physics_seconds += time.perf_counter() - started
        self.tick += 1
        if self.tick % self.record_every == 0:  # a recorded step: its stretch and clearances, its state
            self.stretch_max = max(self.stretch_max, self.world.edge_stretch())
            self._measure(ring_now)
            self.times.append(self.time)
            self.joints.append(self.q.copy())
            for side in HANDS:
                self.hand_log[side].append(self.world.hand(side))
            p = self.robot.base_pose
            self.base_log.append((p.x, p.y, p.yaw))
        if self.tick % self.rope_every == 0:
            self.rope_log.append(self.world.rope())

    def _measure(self, ring: np.ndarray) -> None:
        rope = self.world.data.flexvert_xpos
        c = self.clearances
        d = rope_self_distance(rope)
        if d < c.self_distance:
            c.self_distance, c.self_distance_time = d, self.time
            active = self.active
            c.self_distance_step = "" if active is None else f"{active.step} {active.action}"
        c.ring = min(c.ring, polyline_distance(rope, ring, closed_b=True))
        w = self.world.spec
        cx, cy = w.table_center
        over = np.hypot(rope[:, 0] - cx, rope[:, 1] - cy) < w.table_radius
        if np.any(over):
            c.table = min(c.table, float(np.min(rope[over, 2])) - w.table_height)
        post = np.stack(self.world.stand)
        c.stand = min(c.stand, polyline_distance(rope, post))
        spheres = self.world.hand_spheres()
        for k, side in enumerate(HANDS):
            v = self.world.held[side]
            parts = [rope] if v is None else [rope[:max(v - 2, 0)], rope[v + 3:]]
            centre = np.repeat(spheres[k:k + 1], 2, axis=0)
            for part in parts:
                if len(part) >= 2:
                    c.hands = min(c.hands, geometry.polyline_distance(centre, part))
