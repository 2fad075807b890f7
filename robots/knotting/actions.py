"""The basic knotting actions as py_trees behaviours (paper Sec. "Basic Knotting Actions").

Each action writes hand/base references into the :class:`~.scene.KnotScene`
every tick and returns RUNNING, SUCCESS or FAILURE from its switching
condition; it reports how it ended as a typed :class:`~.events.StepRecord`
and cleans up in py_trees' ``terminate()`` (also when a parent interrupts it):

| action | reference | switching condition |
|---|---|---|
| ApproachLoop (step 1) | base keeps its pose relative to the ring | never ends (RUNNING) |
| Grasp | the rope vertex as it is now (``via`` points first) | grip point within tolerance: connect on, then ``lift`` |
| Release | the hand's previous reference | connect off (gripper opened), then ``away`` |
| Twist | both hands on a half circle about the vertical axis between them | trajectory done |
| TurnBase | base rotates about the point between the hands, hands fixed in the torso frame | trajectory done |
| HoldCrossing | the fixture pinches the rope's crossing (and twists) | clamped |
| Insertion | ``field.InsertionController`` on the loop as it is now | passed through, |B| fell (1-h) below its peak |
| Retrace | back along the path of a missed, blocked or wrong-knot pass | back at its start (a second pass: or held) |
| Regrip | the fixture pinches the held end, the hand goes nearer the knot | closed there (or on its old place) |
| Tighten | both hands draw their ends apart | the cord's tension at both hands reaches ``tension`` [N] |

Insertion fails when the hand no longer holds its end (dropped), when the
path crosses the loop's plane outside the loop (missed), when the rope after
the pass is not the knot planned (wrong knot), when a second pass makes no
headway through the loop (blocked) or after a timeout;
where the arm's reach ends the base steps along (``follow``).
Progress toward a goal is judged by one helper, :class:`Stall`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import py_trees
from py_trees.common import Status

import field
from field import InsertionParams, Loop

from .events import ActiveStep, Condition, EventLog, Fallback, FallbackEvent, StepRecord, Target
from .scene import KnotScene, polyline_distance

OTHER = {"left": "right", "right": "left"}


class Stall:
    """No progress toward a goal: the gap [m] has not shrunk by ``min_progress`` for ``patience`` seconds.

    One rule for every action that must notice it got as close as it will
    (the arm's reach, the rope pulling back, a moving ring).
    """

    def __init__(self, patience: float, min_progress: float = 5e-4) -> None:
        self.patience, self.min_progress = patience, min_progress
        self.reset()

    def reset(self) -> None:
        self.best = float("inf")
        self.waited = 0.0

    def update(self, gap: float, dt: float) -> bool:
        """Feed this tick's gap [m]; True once stalled (then it starts over)."""
        if gap < self.best - self.min_progress:
            self.best, self.waited = gap, 0.0
            return False
        self.waited += dt
        if self.waited > self.patience:
            self.reset()
            return True
        return False


class Action(py_trees.behaviour.Behaviour):
    """Base class: start/end bookkeeping, the typed step log, the active step, cleanup in ``terminate``."""

    action = "action"

    def __init__(self, name: str, scene: KnotScene, step: str, arm: str, log: EventLog,
                 timeout: float = 20.0, choose: Callable[[KnotScene], str] | None = None) -> None:
        super().__init__(name)
        self.scene, self.step, self.arm, self.log, self.timeout = scene, step, arm, log, timeout
        self.choose = choose  # picks the arm when the step starts (e.g. whichever hand holds R0 then)
        self.started = 0.0
        self._active: ActiveStep | None = None

    # py_trees hooks
    def initialise(self) -> None:
        self.started = self.scene.time
        if self.choose is not None:
            self.arm = self.choose(self.scene)
        self.start()
        self._active = ActiveStep(self.step, self.action, self.arm, self.started, self.target_kind())
        self.scene.active = self._active

    def update(self) -> Status:
        if self.scene.time - self.started > self.timeout:
            return self.finish(Status.FAILURE, Condition.TIMEOUT)
        return self.run()

    def terminate(self, new_status: Status) -> None:
        self.cleanup()
        if self._active is not None and self.scene.active is self._active:
            self.scene.active = None
        self._active = None

    # for subclasses
    def start(self) -> None:
        pass

    def run(self) -> Status:  # pragma: no cover - overridden
        return Status.SUCCESS

    def cleanup(self) -> None:
        pass

    def target_kind(self) -> Target | None:
        return None

    def end_of_rope(self) -> str | None:
        return None

    def finish(self, status: Status, condition: Condition, detail: str = "") -> Status:
        """Log how the step ended and return ``status``."""
        self.log.steps.append(StepRecord(self.step, self.action, self.arm, round(self.started, 4),
                                         round(self.scene.time, 4), condition, status.name, self.target_kind(),
                                         self.end_of_rope(), detail))
        return status

    @property
    def dt(self) -> float:
        return self.scene.spec.control_dt


def reposition_base(scene: KnotScene, side: str, point: np.ndarray, reach: tuple[float, float],
                    approach: ApproachLoop | None = None, ride: bool = False) -> np.ndarray | None:
    """Send the base (rate limited) where ``point`` sits at torso (``reach[0]``, +-``reach[1]``) for ``side``.

    NAO walks round the table for it: of the headings within +-180 degrees of
    the current one (5 degree steps) the nearest whose pose keeps the torso at
    least ``base_clearance`` from the table's centre is taken. With ``ride``,
    returns the other hand's torso-frame position when it holds the rope (the
    caller keeps it there, so it rides along with the base), else None (the
    other hand keeps its place in the world as far as its arm reaches). Step 1
    (``approach``) keeps the new pose relative to the ring.
    """
    robot = scene.robot
    pose = robot.base_pose
    local = np.array([reach[0], (-1.0 if side == "right" else 1.0) * reach[1]])
    centre = np.asarray(scene.world.spec.table_center, float)
    target = np.asarray(point, float)[:2]
    chosen = None
    for k in sorted(range(-36, 37), key=abs):
        yaw = pose.yaw + math.radians(5.0 * k)
        xy = target - heading_to_world(yaw, local)
        if np.linalg.norm(xy - centre) >= scene.spec.base_clearance - 1e-9:
            chosen = (xy, yaw)
            break
    if chosen is None:
        chosen = (target - heading_to_world(pose.yaw, local), pose.yaw)
    xy, yaw = chosen
    other = OTHER[side]
    if not ride:
        xy, yaw = holding_step(scene, other, xy, yaw)
    scene.base_ref = np.array([float(xy[0]), float(xy[1]), float(yaw)])
    if approach is not None:
        approach.shift(xy - scene.ring().centroid[:2])
    if ride and scene.world.held[other] is not None:
        return robot.to_torso(scene.hand(other)[None])[0]
    return None


def heading_to_world(yaw: float, xy) -> np.ndarray:
    """A horizontal vector ``xy`` [m] given in the frame of a base heading ``yaw`` [rad], in the world."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * xy[0] - s * xy[1], s * xy[0] + c * xy[1]])


def holding_step(scene: KnotScene, side: str, xy: np.ndarray, yaw: float) -> tuple[np.ndarray, float]:
    """The base pose on the way from where the base stands to (``xy`` [m], ``yaw`` [rad]) that goes farthest
    while ``side``'s hand keeps its hold where it is (:func:`keeps_hold`; bisection on the fraction of the way,
    1 mm resolution on a 10 cm step): a base step drags a held end at most the grasp tolerance from where it is
    then. The steps of a long walk add up: traced in 7_3's step 10, R0's hand ended 78-106 mm from where it
    held after walks of 25-30 cm for Rf."""
    if keeps_hold(scene, side, xy, yaw):
        return np.asarray(xy, float), float(yaw)
    pose = scene.robot.base_pose
    start = np.array([pose.x, pose.y])
    turn = math.remainder(float(yaw) - pose.yaw, math.tau)
    lo, hi = 0.0, 1.0
    for _ in range(7):
        mid = 0.5 * (lo + hi)
        if keeps_hold(scene, side, start + mid * (np.asarray(xy, float) - start), pose.yaw + mid * turn):
            lo = mid
        else:
            hi = mid
    return start + lo * (np.asarray(xy, float) - start), pose.yaw + lo * turn


def keeps_hold(scene: KnotScene, side: str, xy: np.ndarray, yaw: float) -> bool:
    """Whether ``side``'s hand, if it holds the rope, still reaches where it is now (within the grasp
    tolerance) with the base at (``xy`` [m], ``yaw`` [rad]): a base step must not drag a held end far (it
    would pull a tail back out of the knot)."""
    from robots import BasePose

    if scene.world.held[side] is None:
        return True
    robot = scene.robot
    here, now = robot.base_pose, scene.hand(side)
    robot.base_pose = BasePose(float(xy[0]), float(xy[1]), float(yaw))
    try:
        placed = robot.hand_position(side, robot.solve_ik(side, now, scene.q).q)
    finally:
        robot.base_pose = here
    return float(np.linalg.norm(placed - now)) <= scene.world.spec.grasp_tolerance


class ApproachLoop(Action):
    """Step 1: the base tracks the anchoring ring (keeps its pose relative to it); always RUNNING."""

    action = "approach loop"

    def __init__(self, name, scene, step, arm, log) -> None:
        super().__init__(name, scene, step, arm, log, timeout=float("inf"))
        self.offset = np.zeros(2)


    def initialise(self) -> None:  # runs throughout: not the "active" step
        self.started = self.scene.time
        self.offset = self.scene.base_ref[:2] - self.scene.ring().centroid[:2]

    def terminate(self, new_status: Status) -> None:
        pass

    def run(self) -> Status:
        self.scene.base_ref[:2] = self.scene.ring().centroid[:2] + self.offset
        return Status.RUNNING

    def shift(self, offset_xy) -> None:
        """The base's new pose relative to the ring (TurnBase and reach moves change it)."""
        self.offset = np.asarray(offset_xy, float)


Waypoint = Callable[[KnotScene, str], np.ndarray]  # (scene, side) -> a point [m]


def fixed_point(point) -> Waypoint:
    p = np.asarray(point, float)
    return lambda scene, side: p


class Grasp(Action):
    """Move ``side``'s hand to a rope vertex and close on it; then carry it along ``lift`` waypoints.

    ``target`` is the rope end ("R0" / "Rf"); ``inset`` vertices in from that
    end (a re-grasp nearer the knot); with ``within`` the first of the next
    ``within`` vertices toward the knot that the arm reaches where it stands, none within ``core_gap`` vertices of
    one the fixture pinches; with ``patience`` [s], a vertex the hand has not closed on in that time gives way
    to the next toward the knot (up to ``within``, the core allowed). ``via`` waypoints are visited first
    (e.g. above the ring's centre, so the hand goes down through the ring, never
    through its tube). With ``reach`` the base moves (rate limited) when the
    vertex is out of the arm's reach, and again whenever the hand stops getting
    closer for ``restall`` [s] (a moving ring shaking the end). With ``detour``
    the hand goes round the rope when the straight way would sweep through it. With ``other_lift``, the other
    hand goes to that waypoint while this one carries its end, when it rode along with a base move for reach (it
    holds the rope, and is no longer where the next step needs it).
    """

    action = "grasp"

    def __init__(self, name, scene, step, arm, log, target: str = "Rf", inset: int = 0,
                 via: Sequence[Waypoint] = (), lift: Sequence[Waypoint] = (), reach: tuple[float, float] | None = None,
                 base: ApproachLoop | None = None, detour: bool = False, clearance: float = 0.015,
                 clearance_out: float = 0.04, restall: float = 0.5, ride: bool = True, within: int = 0,
                 vertex_of: Callable[[KnotScene], int | None] | None = None, other_lift: Waypoint | None = None,
                 core_gap: int = 0, patience: float | None = None, **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.target, self.inset, self.core_gap, self.patience = target, inset, core_gap, patience
        self.other_lift = other_lift
        self.via_points, self.lift_points = tuple(via), tuple(lift)
        self.reach, self.base = reach, base
        self.detour, self.clearance, self.clearance_out = detour, clearance, clearance_out
        self.restall = restall
        self.ride = ride  # when the base moves, the other hand keeps its place in the torso frame (else the world)
        self.within = within
        self.vertex_of = vertex_of  # picks the vertex when the step starts (e.g. next to the knot); None: the end

    def end_of_rope(self) -> str | None:
        return self.target

    def vertex(self) -> int:
        return self.chosen

    def _choose_vertex(self) -> int:
        if self.vertex_of is not None:
            chosen = self.vertex_of(self.scene)
            if chosen is not None:
                return int(chosen)
        return self._end_vertex()

    def _end_vertex(self) -> int:
        """The end's vertex (``inset`` in from it); with ``within`` > 0, of that vertex and the next ``within``
        ones toward the knot the first the arm reaches (IK within half the grasp tolerance), else the nearest;
        none held by the other hand, nor within ``core_gap`` vertices of one the fixture pinches (the knot's
        core: traced in two 4_1 trials, a hand holding Rf one vertex from the pinched crossing pulled the loose
        knot over itself and off the free tail beyond, and the rope came out unknotted)."""
        index = self.scene.end_index(self.target)
        inward = 1 if index == 0 else -1
        first = index + inward * self.inset
        if self.within <= 0:
            return first
        robot, rope, side = self.scene.robot, self.scene.world.rope(), self.arm
        held = self._taken(self.core_gap)
        best, best_gap = first, float("inf")
        for k in range(self.within + 1):
            v = first + inward * k
            if not 0 <= v < len(rope) or v in held:
                break
            gap = float(np.linalg.norm(robot.hand_position(side, robot.solve_ik(side, rope[v], self.scene.q).q)
                                       - rope[v]))
            if gap <= 0.5 * self.scene.world.spec.grasp_tolerance:
                return v
            if gap < best_gap:
                best, best_gap = v, gap
        return best

    def _taken(self, gap: int) -> set[int]:
        """Vertices held by a hand, or within ``gap`` of one the fixture pinches."""
        world = self.scene.world
        return {v for v in world.held.values() if v is not None} | {
            c + k for c in world.clamped for k in range(-gap, gap + 1)}

    def _next_inward(self) -> int | None:
        """The vertex after the chosen one toward the knot, if it is at most ``inset + within`` from the end
        and neither hand nor the fixture holds it; else None."""
        index = self.scene.end_index(self.target)
        v = self.chosen + (1 if index == 0 else -1)
        if abs(v - index) > self.inset + self.within or not 0 <= v < self.scene.world.vertices or v in self._taken(0):
            return None
        return v

    def start(self) -> None:
        self.chosen = self._choose_vertex()
        self.since = self.scene.time
        self.closed = False
        self.route: list[np.ndarray] = []
        self.carry: list[np.ndarray] = []
        self.other_local = None
        self.moved = False
        self.planned = False
        self.reach_stall = Stall(self.restall, 1e-3)
        self.leg_stall = Stall(0.3, 5e-4)

    def plan_via(self, side: str, point: np.ndarray) -> list[np.ndarray]:
        """Waypoints round the rope when the straight way to ``point`` sweeps through it.

        An open hand still pushes the rope; sweeping through the knot's
        strands could push a free tail round another strand. When the straight
        segment passes closer than ``clearance`` to rope away from the target
        end, the hand first moves out (horizontally, away from the rope's
        centroid) by ``clearance_out``, then over to beside the target, then in.
        """
        rope = self.scene.world.rope()
        index = self.vertex()
        far = np.vstack([rope[:max(index - 6, 0)], rope[index + 7:]]) if 0 < index < len(rope) - 1 else (
            rope[:-6] if index == len(rope) - 1 else rope[6:])
        x = self.scene.hand(side)
        if len(far) < 2 or polyline_distance(np.stack([x, point]), far) > self.clearance:
            return []
        centre = rope.mean(axis=0)[:2]
        out = np.r_[x[:2] - centre, 0.0]
        norm = float(np.linalg.norm(out))
        out = out / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
        tip = np.r_[point[:2] - centre, 0.0]
        tn = float(np.linalg.norm(tip))
        tip = tip / tn if tn > 1e-9 else out
        return [x + self.clearance_out * out, point + self.clearance_out * tip]

    def run(self) -> Status:
        side = self.arm
        index = self.vertex()
        scene = self.scene
        if not self.closed:
            if self.patience is not None and scene.time - self.since > self.patience:
                # traced in a 7_3 trial: the only vertex clear of the core was the end, out of reach, and the
                # base crept round the table's edge toward it until the time limit
                inner = self._next_inward()
                self.since = scene.time
                if inner is not None:
                    self.chosen = index = inner
                    self.moved = False  # the base is placed again for it
            point = scene.world.rope()[index]
            if self.reach is not None and not self.moved:  # out of the arm's reach: move the base
                self.moved = True
                robot = scene.robot
                placed = robot.hand_position(side, robot.solve_ik(side, point, scene.q).q)
                if np.linalg.norm(placed - point) > 0.5 * scene.world.spec.grasp_tolerance:
                    self.other_local = reposition_base(scene, side, point, self.reach, self.base, ride=self.ride)
            if self.other_local is not None:
                scene.refs[OTHER[side]] = scene.robot.to_world(self.other_local[None])[0]
            if not self.planned:
                self.planned = True
                self.route = [w(scene, side) for w in self.via_points]
                if self.detour:
                    self.route += self.plan_via(side, point)
            x = scene.hand(side)
            if self.route:  # on the way: each waypoint reached, or as near as the arm gets
                scene.refs[side] = self.route[0]
                gap = float(np.linalg.norm(x - self.route[0]))
                if gap < 0.004 or self.leg_stall.update(gap, self.dt):
                    self.route.pop(0)
                    self.leg_stall.reset()
                return Status.RUNNING
            scene.refs[side] = point
            gap = float(np.linalg.norm(x - point))
            if self.reach is not None and self.reach_stall.update(gap, self.dt):
                if scene.base_settled():
                    reposition_base(scene, side, point, self.reach, self.base)
            if gap <= 0.8 * scene.world.spec.grasp_tolerance:
                scene.world.grasp(side, index)
                self.closed = True
                if not self.lift_points:
                    return self.finish(Status.SUCCESS, Condition.REACHED_CLOSED)
                self.carry = [w(scene, side) for w in self.lift_points]
                other = OTHER[side]
                if self.other_lift is not None and self.other_local is not None:  # it rode with the base
                    scene.refs[other] = self.other_lift(scene, other)
                self.leg_stall.reset()
            return Status.RUNNING
        if scene.world.held[side] != index:
            return self.finish(Status.FAILURE, Condition.ROPE_DROPPED)
        scene.refs[side] = self.carry[0]
        gap = float(np.linalg.norm(scene.hand(side) - self.carry[0]))
        if gap < 0.003 or self.leg_stall.update(gap, self.dt):
            self.carry.pop(0)
            self.leg_stall.reset()
            if not self.carry:
                return self.finish(Status.SUCCESS, Condition.CARRIED)
        return Status.RUNNING


class Release(Action):
    """Open ``side``'s hand, holding its previous reference; optionally back off by ``away`` [m] afterwards.

    With ``end``, the hand that holds that rope end opens; when none holds it
    (a later pass of 7_3 finds Rf let go already) there is nothing to do.
    """

    action = "release"

    def __init__(self, name, scene, step, arm, log, away=None, end: str | None = None, **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.away, self.end = away, end

    def end_of_rope(self) -> str | None:
        return self.end

    def start(self) -> None:
        self.opened = False
        self.stall = Stall(0.3, 5e-4)
        if self.end is not None:
            self.arm = self.scene.holder(self.end) or self.arm

    def run(self) -> Status:
        side = self.arm
        if self.end is not None and self.scene.holder(self.end) is None and not self.opened:
            return self.finish(Status.SUCCESS, Condition.OPENED, f"{self.end} is not held")
        if not self.opened:
            self.scene.refs[side] = self.scene.hand(side)
            self.scene.world.release(side)
            self.opened = True
            if self.away is None:
                return self.finish(Status.SUCCESS, Condition.OPENED)
            self.goal = self.scene.hand(side) + self.scene.robot.to_world(np.asarray(self.away, float)[None])[0] \
                - self.scene.robot.to_world(np.zeros((1, 3)))[0]
        self.scene.refs[side] = self.goal
        gap = float(np.linalg.norm(self.scene.hand(side) - self.goal))
        # backed off: there, or as far as the arm gets
        if gap < 0.003 or self.stall.update(gap, self.dt):
            return self.finish(Status.SUCCESS, Condition.BACKED_OFF)
        return Status.RUNNING


class Carry(Action):
    """Move ``side``'s hand (holding the rope) through ``via`` waypoints (each reached, or as near as the arm
    gets). Used to take Rf down out of the ring before step 8 lets it go."""

    action = "carry"

    def __init__(self, name, scene, step, arm, log, via: Sequence[Waypoint] = (), end: str = "Rf", **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.via_points, self.end = tuple(via), end

    def end_of_rope(self) -> str | None:
        return self.end

    def start(self) -> None:
        self.route = [w(self.scene, self.arm) for w in self.via_points]
        self.stall = Stall(0.3, 5e-4)

    def run(self) -> Status:
        if self.scene.holder(self.end) != self.arm:
            return self.finish(Status.FAILURE, Condition.ROPE_DROPPED)
        if not self.route:
            return self.finish(Status.SUCCESS, Condition.TRAJECTORY_DONE)
        self.scene.refs[self.arm] = self.route[0]
        gap = float(np.linalg.norm(self.scene.hand(self.arm) - self.route[0]))
        if gap < 0.004 or self.stall.update(gap, self.dt):
            self.route.pop(0)
            self.stall.reset()
        return Status.RUNNING


class Twist(Action):
    """Step 6.2: both hands go half a circle about the vertical axis between them."""

    action = "twist rope"

    def __init__(self, name, scene, step, arm, log, sign: float = 1.0, **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.sign = sign

    def start(self) -> None:
        left, right = self.scene.hand("left"), self.scene.hand("right")
        self.center = 0.5 * (left + right)
        self.radius = max(0.5 * float(np.linalg.norm((left - right)[:2])), 0.01)
        self.phase = {s: math.atan2(*(self.scene.hand(s) - self.center)[[1, 0]]) for s in ("left", "right")}
        self.duration = math.pi * self.radius / (0.8 * self.scene.spec.hand_speed)
        self.stall = Stall(0.3, 2e-4)

    def run(self) -> Status:
        u = min(1.0, (self.scene.time - self.started) / self.duration)
        angle = self.sign * math.pi * (0.5 - 0.5 * math.cos(math.pi * u))
        for s, phase in self.phase.items():
            a = phase + angle
            self.scene.refs[s] = self.center + self.radius * np.array([math.cos(a), math.sin(a), 0.0])
        gap = max(float(np.linalg.norm(self.scene.hand(s) - self.scene.refs[s])) for s in self.phase)
        stalled = self.stall.update(gap, self.dt)
        # done at the end of the trajectory, when the hands are there or as close as the arms reach
        if u >= 1.0 and (gap < 0.003 or stalled):
            return self.finish(Status.SUCCESS, Condition.TRAJECTORY_DONE)
        return Status.RUNNING


class TurnBase(Action):
    """Step 6.1: the base turns about the vertical through the point between the hands (by pi unless ``angle``).

    The hands keep their places in the torso frame, so the robot's turn carries
    them round each other and twists the rope. The angular speed follows a
    cosine profile peaking at 90 % of the scene's bound. Disabled (FAILURE at
    once) when ``enabled`` is false, so the selector falls back to Twist.
    ``angle`` may be a function of the scene, evaluated when the turn starts
    (:class:`FaceLoop`).
    """

    action = "turn base"

    def __init__(self, name, scene, step, arm, log, approach: ApproachLoop | None = None,
                 enabled: Callable[[], bool] = lambda: True, sign: float = 1.0,
                 angle: Callable[[KnotScene], float] | None = None, **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.approach, self.enabled, self.sign, self.angle_of = approach, enabled, sign, angle

    def start(self) -> None:
        self.ok = self.enabled()
        if not self.ok:
            return
        left, right = self.scene.hand("left"), self.scene.hand("right")
        self.pivot = 0.5 * (left + right)
        pose = self.scene.robot.base_pose
        self.pose0 = np.array([pose.x, pose.y, pose.yaw])
        self.local = {s: self.scene.robot.to_torso(self.scene.hand(s)[None])[0] for s in ("left", "right")}
        self.total = self.sign * math.pi if self.angle_of is None else float(self.angle_of(self.scene))
        # cosine profile: peak angular speed (pi/2) |angle| / T kept at 90 % of the scene's bound
        self.duration = max(math.pi * abs(self.total) / (2 * 0.9 * self.scene.spec.turn_speed), self.dt)

    def run(self) -> Status:
        from robots import BasePose

        if not self.ok:
            return self.finish(Status.FAILURE, Condition.TURNING_DISABLED)
        u = min(1.0, (self.scene.time - self.started) / self.duration)
        angle = self.total * (0.5 - 0.5 * math.cos(math.pi * u))
        c, s = math.cos(angle), math.sin(angle)
        rel = self.pose0[:2] - self.pivot[:2]
        xy = self.pivot[:2] + np.array([c * rel[0] - s * rel[1], s * rel[0] + c * rel[1]])
        # the base reference; KnotScene.advance moves the base toward it at bounded linear/angular speed
        self.scene.base_ref = np.array([float(xy[0]), float(xy[1]), float(self.pose0[2] + angle)])
        robot = self.scene.robot
        planned = robot.base_pose
        robot.base_pose = BasePose(*map(float, self.scene.base_ref))
        for side, local in self.local.items():  # hands fixed in the torso frame of the planned pose
            self.scene.refs[side] = robot.to_world(local[None])[0]
        robot.base_pose = planned
        if u >= 1.0:
            pose = robot.base_pose
            if abs(((pose.yaw - self.scene.base_ref[2]) + math.pi) % (2 * math.pi) - math.pi) > 1e-3:
                return Status.RUNNING  # the base has not caught up yet
            if self.approach is not None:
                self.approach.shift(xy - self.scene.ring().centroid[:2])
            return self.finish(Status.SUCCESS, Condition.TRAJECTORY_DONE, f"{math.degrees(self.total):.0f} deg")
        return Status.RUNNING


class FaceLoop(TurnBase):
    """Before step 7: walk round the table (a turn about the hands' midpoint) until the rope's own loop is
    edge-on in front of the robot with its entry side toward the inserting hand, so the hand passes through
    it sideways and the other hand can take the end on the far side (both within reach)."""

    action = "face loop"

    def __init__(self, name, scene, step, arm, log, entry: Callable[[KnotScene], np.ndarray | None],
                 side: Callable[[KnotScene], str], **kw) -> None:
        super().__init__(name, scene, step, arm, log, angle=self._angle, **kw)
        self.entry_of, self.side_of = entry, side

    def _angle(self, scene: KnotScene) -> float:
        entry = self.entry_of(scene)
        if entry is None:
            return 0.0
        n = np.asarray(entry, float)[:2]
        n /= max(float(np.linalg.norm(n)), 1e-9)
        # the inserting hand's side (robot frame y: +1 left, -1 right) must point along the entry normal
        lateral = -1.0 if self.side_of(scene) == "right" else 1.0
        # facing yaw psi: the hand's side (-sin psi, cos psi) * lateral = n
        psi = math.atan2(-lateral * n[0], lateral * n[1])
        return math.remainder(psi - scene.robot.base_pose.yaw, math.tau)


def knot_core(points: np.ndarray, diameter: float, gap: int = 3) -> tuple[int, int] | None:
    """The knot's extent along the rope: the first and last vertex touching a part of the rope at least
    ``gap`` vertices away (closer than 1.5 ``diameter``), or None when the rope touches itself nowhere."""
    p = np.asarray(points, float)
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    i, j = np.nonzero(np.triu(d < 1.5 * diameter, k=gap + 1))
    if not len(i):
        return None
    return int(min(i.min(), j.min())), int(max(i.max(), j.max()))


def rope_crossing(points: np.ndarray, gap: float = 0.02, min_vertices: int = 6) -> tuple[int, int] | None:
    """The rope's own crossing: vertex pair (i, j) closing its loop, or None.

    Pairs (i, j), j - i >= ``min_vertices``, closer than ``gap`` [m] and
    enclosing the rope's middle vertex are candidate crossings (the Matlab
    rope's rule: closest non-adjacent particles); the innermost one (smallest
    j - i) closes the loop.
    """
    p = np.asarray(points, float)
    n = len(p)
    mid = n // 2
    i, j = np.meshgrid(np.arange(mid), np.arange(mid + 1, n), indexing="ij")
    ok = (j - i >= min_vertices) & (np.linalg.norm(p[i] - p[j], axis=2) < gap)
    if not np.any(ok):
        return None
    spans = np.where(ok, j - i, n + 1)
    k = np.unravel_index(int(np.argmin(spans)), spans.shape)
    return int(i[k]), int(j[k])


def rope_loop(points: np.ndarray, pair: tuple[int, int] | None = None, gap: float = 0.02,
              min_vertices: int = 6) -> Loop | None:
    """The rope's own loop as it is now: the closed sub-chain between its crossing's vertices.

    ``pair`` (the crossing found earlier, e.g. held by the fixture) fixes which
    vertices close it; otherwise :func:`rope_crossing` finds it in ``points``.
    """
    pair = pair or rope_crossing(points, gap, min_vertices)
    if pair is None:
        return None
    try:
        return Loop(np.asarray(points, float)[pair[0]:pair[1] + 1])
    except ValueError:
        return None


@dataclass(frozen=True)
class PassPlan:
    """How R0 goes through the rope's own loop: the way down to it and the side it enters from.

    Attributes:
        route: Waypoints [m] the hand goes through on its way down to the loop.
        entry: Unit normal of the loop on the side the hand enters from (the field phase starts
            ``approach`` off the loop's :func:`pass_point` along it).
        knot: The knot the look-ahead predicts.
    """

    route: tuple[np.ndarray, ...]
    entry: np.ndarray
    knot: str


def pass_point(loop: Loop, room: float) -> np.ndarray:
    """Where a hand aims to go through ``loop`` [m]: its centroid if it has ``room`` [m] there (from every
    strand, in the loop's plane), else the loop's opening (the centre of the largest circle inside it,
    :meth:`~field.Loop.opening`). A soft loop hanging from a crossing is often a teardrop or a crescent: at its
    centroid the hand would push the strand ahead of it and the loop would slide off the end it carries."""
    centroid = loop.plane().centroid
    return centroid if loop.room(centroid) >= room else loop.opening().point


def hand_room(scene: KnotScene) -> float:
    """The room [m] a hand needs to pass a strand: its collision sphere's radius plus the cord's."""
    return scene.world.spec.hand_radius + scene.world.rope_spec.radius


def _current_rope_loop(scene: KnotScene):
    """``(rope vertices, the rope's own loop as a Loop, its plane)`` now, or None while there is no loop to pass
    through."""
    pair = scene.loop_pair
    if pair is None:
        return None
    rope = scene.world.rope()
    loop = rope_loop(rope, pair=pair)
    return None if loop is None else (rope, loop, loop.plane())


PLAN_CLOSURES = 60  # random closures per look-ahead typing (fewer than the final 200: it runs mid-step)


def plan_pass(scene: KnotScene, knot: str, routes: Sequence[Sequence[np.ndarray]], descend: float = 0.0,
              approach: float = 0.035, closures: int = PLAN_CLOSURES) -> PassPlan | None:
    """Which way down and which side R0 must take through the rope's own loop to make ``knot``, or None.

    A topological look-ahead on the rope as it is (the robot sees the rope;
    nothing is scripted): for each candidate way down (``routes``, tried in
    order) and each side of the loop (closed by ``scene.loop_pair``), the
    curve is the rope with R0 continued along that way, ``descend`` [m] above
    the start point ``approach`` [m] off the loop on that side, the start
    point, through the loop at :func:`pass_point` and on far away, and Rf continued far
    upward. The first (route, side) whose curve random closures type as
    ``knot`` is the plan.
    """
    from .identify import identify_open

    current = _current_rope_loop(scene)
    if current is None:
        return None
    rope, loop, plane = current
    c, n = pass_point(loop, hand_room(scene)), plane.normal
    up = np.array([0.0, 0.0, 1.0])
    for route in routes:
        for sign in (1.0, -1.0):
            d = sign * n
            start = c + approach * d
            way = [c - 0.6 * d, c - approach * d, start, start + descend * up, *reversed(list(route))]
            curve = np.vstack([np.array(way), rope, rope[-1] + 0.6 * up])
            found = identify_open(curve, tries=closures, seed=1)
            if found.name == knot:
                return PassPlan(tuple(np.asarray(p, float) for p in route), d, knot)
    return None


@dataclass(frozen=True)
class LoopPoint:
    """A point of the rope loop's plane that moves with the loop: ``c + a (rope[p] - c) + b (rope[q] - c)``
    with ``c`` the loop's centroid, projected on its plane.

    Attributes:
        p, q: Rope vertices of the loop (not in line with its centroid).
        a, b: Their coefficients [-].
    """

    p: int
    q: int
    a: float
    b: float

    def at(self, rope: np.ndarray, loop: Loop) -> np.ndarray:
        """Where the point is [m] on the rope and loop as they are now."""
        plane = loop.plane()
        c = plane.centroid
        x = c + self.a * (rope[self.p] - c) + self.b * (rope[self.q] - c)
        return x - float((x - c) @ plane.normal) * plane.normal


@dataclass(frozen=True)
class AroundPlan:
    """How an end that is through the rope's loop already goes round its rim and through again.

    Attributes:
        entry: Unit normal of the loop on the side the hand enters from.
        rim: Unit direction in the loop's plane on which side of the rim the hand goes round.
        knot: The knot the look-ahead predicts.
        aim: Where the hand goes through the loop (None: at :func:`pass_point`).
    """

    entry: np.ndarray
    rim: np.ndarray
    knot: str
    aim: LoopPoint | None = None


AIM_GRID = 0.006  # [m] spacing of the points of the loop's disk a second pass's look-ahead types
WANDERED = 2.0  # [loop radii] from its centroid: a second pass's field phase that went this far has missed
BLOCKED_HEADWAY = 0.005  # [m] a second pass's hand gaining less in its blocked patience is blocked (~5 % of its pace)


def rim_vertex(rope: np.ndarray, pair: tuple[int, int], centroid: np.ndarray, direction: np.ndarray) -> int:
    """The loop's vertex farthest out along ``direction`` (clear of the pinched crossing at ``pair``)."""
    i, j = pair
    inner = np.arange(i + 2, j - 1)
    return int(inner[int(np.argmax((rope[inner] - centroid) @ direction))])


def _robust_aim(scene: KnotScene, loop: Loop, d: np.ndarray, u: np.ndarray, knot: str,
                curve_through: Callable[[np.ndarray], np.ndarray], closures: int) -> LoopPoint | None:
    """The point of the loop's disk farthest from every strand and from every point that would not make
    ``knot``: the pass point of a second pass. The R0 strand of the first pass goes through the disk near its
    middle; a hand aimed there pushes it aside to either side, and one side makes another knot (traced: 7_4 or
    5_2 instead of 7_3). The look-ahead types the disk on a grid (:data:`AIM_GRID`) and keeps the aim well
    inside the part that makes the knot."""
    from .identify import identify_open

    c = loop.plane().centroid
    e1 = u - float(u @ d) * d
    e1 /= np.linalg.norm(e1)
    frame = np.stack([e1, np.cross(d, e1)], axis=1)
    flat = (loop.vertices - c) @ frame
    extent = float(np.abs(flat).max())
    axis = np.arange(-extent, extent + 1e-9, AIM_GRID)
    grid = np.array([(a, b) for a in axis for b in axis])
    room = np.array([loop.room(c + frame @ g) for g in grid])  # from the strands; 0 outside the loop
    grid, room = grid[room > 0], room[room > 0]
    if not len(grid):
        return None
    makes = np.array([identify_open(curve_through(c + frame @ g), tries=closures, seed=1).name == knot
                      for g in grid])
    if not makes.any():
        return None
    margin = room[makes]
    if not makes.all():
        others = grid[~makes]
        margin = np.minimum(margin, np.linalg.norm(grid[makes][:, None] - others[None], axis=2).min(axis=1))
    aim = grid[makes][int(np.argmax(margin))]
    i = scene.loop_pair[0]
    p = 0  # the crossing's vertex (the fixture holds it), and the loop vertex most across from it
    q = int(np.argmax(np.abs(flat[p, 0] * flat[:, 1] - flat[p, 1] * flat[:, 0])))
    a, b = np.linalg.solve(np.stack([flat[p], flat[q]], axis=1), aim)
    return LoopPoint(i + p, i + q, float(a), float(b))


def plan_around(scene: KnotScene, knot: str, end: str = "R0", approach: float = 0.03, rim: float = 0.015,
                closures: int = PLAN_CLOSURES) -> AroundPlan | None:
    """A second pass (7_3): which side of the loop's rim and which way through make ``knot``, or None.

    The same look-ahead as :func:`plan_pass`: for each entry side and each of
    eight ways round the rim (along the loop plane's two axes, both senses, then
    the diagonals between them) the rope is continued from the end held now
    round the rim (``rim`` [m] outside the loop's largest radius) to the start
    point ``approach`` [m] off the loop, through it at :func:`pass_point`
    and far away; the first that random closures type as ``knot`` is the plan.
    Then where through the loop: :func:`_robust_aim` (the plan's ``aim``).
    """
    from .identify import identify_open

    current = _current_rope_loop(scene)
    if current is None:
        return None
    rope, loop, plane = current
    c, n = plane.centroid, plane.normal
    through = pass_point(loop, hand_room(scene))  # where the insertion aims, as in plan_pass
    radius = loop.outer_radius + rim
    index = scene.end_index(end)
    x = rope[index]
    body = rope if index == 0 else rope[::-1]  # the moving end first
    up = np.array([0.0, 0.0, 1.0])
    other_end = body[-1]
    diagonals = [(a * plane.axis1 + b * plane.axis2) / math.sqrt(2) for a in (1, -1) for b in (1, -1)]
    rim_directions = [plane.axis1, -plane.axis1, plane.axis2, -plane.axis2, *diagonals]
    for sign in (1.0, -1.0):
        d = sign * n
        h = float((x - c) @ d)
        for u in rim_directions:
            route = [c + radius * u + approach * d] + ([c + radius * u + h * d] if h < 0 else [])

            def curve_through(point, d=d, route=route):
                way = [point - 0.6 * d, point - approach * d, point + approach * d, *route]
                return np.vstack([np.array(way), body, other_end + 0.6 * up])

            if identify_open(curve_through(through), tries=closures, seed=1).name == knot:
                u = np.asarray(u, float)
                return AroundPlan(d, u, knot, _robust_aim(scene, loop, d, u, knot, curve_through, closures))
    return None


class HoldCrossing(Action):
    """Fixture (the helper's hand of the paper's NAO trefoil): pinch the rope loop's crossing.

    The crossing is found from the rope's shape (:func:`rope_crossing`); the
    fixture holds both strands there (``span`` vertices either side of each
    crossing vertex, where they are now), so the rope's own loop stays open
    while further turns twist the legs above it and R0 is passed through it.
    The crossing's vertex pair is kept in ``scene.loop_pair``: the insertion's
    target loop is the sub-chain between them, at its current positions every
    tick. With ``twists`` it also pinches every place where the two legs above
    the crossing touch (the twists, which a released end would otherwise
    unwind). With ``keep`` and a hold already in place, it keeps what it holds.
    """

    action = "fixture"

    def __init__(self, name, scene, step, arm, log, span: int = 1, twists: bool = False, gap: int = 3,
                 keep: bool = False, **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.span, self.twists, self.gap, self.keep = span, twists, gap, keep

    def run(self) -> Status:
        world = self.scene.world
        if self.keep and world.clamped and self.scene.loop_pair is not None:
            i, j = self.scene.loop_pair
            held = set(world.clamped)
            if not self.twists:
                return self.finish(Status.SUCCESS, Condition.HOLD_KEPT, f"crossing {i}-{j}")
        else:
            pair = rope_crossing(world.rope())
            if pair is None:
                return self.finish(Status.FAILURE, Condition.NO_LOOP)
            i, j = pair
            n = world.vertices
            held = {min(max(v + k, 0), n - 1) for v in pair for k in range(-self.span, self.span + 1)}
            self.scene.loop_pair = pair
        reason = "crossing"
        if self.twists:  # also the legs' twists: where the two strands outside the loop touch
            p = world.rope()
            d = np.linalg.norm(p[:, None] - p[None], axis=2)
            touch = 1.5 * 2 * world.rope_spec.radius
            before = len(held)
            for a in range(i - self.gap):
                for b in range(j + 1 + self.gap, world.vertices):
                    if d[a, b] < touch:
                        held.update((a, b))
            if len(held) > before:
                reason = "crossing and twists"
        world.clamp(sorted(held), reason)
        return self.finish(Status.SUCCESS, Condition.CROSSING_HELD, f"crossing {i}-{j}, {len(held)} vertices")


class PinchRim(Action):
    """Fixture, for a second pass round the rope loop's rim (7_3): also pinch the rim where the end goes round it.

    The end goes out past the rim, round it and back through the loop; the
    strand it drags is already through the loop, so a free rim is carried
    along with it and the loop folds up instead of being wrapped, and once
    wrapped a free rim slips out of the wrap. The helper holding the crossing
    also pinches the loop vertex farthest out on the plan's side
    (``rim(scene)``, a unit direction in the loop's plane); the pinch stays
    until the fixture lets go for tightening (step 10). Run again (the pass
    made afresh on a new plan), it moves its pinch to the new plan's rim vertex.
    """

    action = "fixture"

    def __init__(self, name, scene, step, arm, log, rim: Callable[[KnotScene], np.ndarray | None], **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.rim = rim
        self.pinched: int | None = None  # the rim vertex this pinch holds (the crossing's hold is not ours)

    def run(self) -> Status:
        world = self.scene.world
        direction = self.rim(self.scene)
        current = _current_rope_loop(self.scene)
        if direction is None or current is None:
            return self.finish(Status.SUCCESS, Condition.HOLD_KEPT, "no rim planned")
        rope, _, plane = current
        v = rim_vertex(rope, self.scene.loop_pair, plane.centroid, direction)
        held = set(world.clamped) - ({self.pinched} if self.pinched is not None else set())
        world.clamp(sorted(held | {v}), "crossing and the loop's rim")
        self.pinched = v
        return self.finish(Status.SUCCESS, Condition.RIM_HELD, f"vertex {v}")


class Insertion(Action):
    """Steps 3 and 7: the hand holding ``end`` follows the target loop's field through it.

    ``target`` is the anchoring ring or the rope's own loop (the sub-chain
    closed by ``scene.loop_pair``, else found from the rope's shape every
    tick). The other hand, when free and ``receiver``, approaches from the
    opposite side with the reversed current and stops ``standoff`` [m] before
    the loop's plane. Switching: the hand passed through the loop's spanning
    surface (solid angle jump) and |B| has since dropped ``hysteresis`` below
    its peak.

    With an ``entry`` direction the hand first goes through ``via`` waypoints,
    then to a start point ``approach`` [m] off the loop's :func:`pass_point` on that side
    (round the rim, ``rim`` [m] outside the loop's largest radius, if it starts
    on the far side: it never passes through the loop on the way; ``aim`` gives
    the point to go through instead, as a function of the scene); with
    ``reach`` the base moves (rate limited) so the loop sits where the arm
    reaches. Like every holding hand it gives way when the cord pulls or pushes
    it harder than the scene's grip limit (the field controller goes on from
    where the hand is). ``patience`` [s]: how long the hand may make no headway
    toward a staging waypoint before it goes on to the next (round the rim,
    counted only once the base stands where the pass sent it).

    A miss (the path crosses the loop's plane outside the loop) fails with
    :attr:`Condition.MISSED_LOOP`; with ``blocked`` [s], a field phase that has
    made less than ``BLOCKED_HEADWAY`` of headway through the loop for that long
    fails with :attr:`Condition.BLOCKED` (and its retrace stops where it gets
    no nearer the way back's end for that long). With ``expect`` (a function of the scene
    giving the knot the pass was planned to make, or None), a pass whose rope
    random closures then type as another knot fails with
    :attr:`Condition.WRONG_KNOT` (e.g. the tail slid back out, or a strand of
    the loop went through with it). With ``remade`` (a function of the scene, asked when the rope is the
    knot expected), an attempt that only made an earlier pass again (it had come undone) fails with
    :attr:`Condition.REMADE` and no path to retrace: the pass itself is then made afresh. Either way
    :attr:`failed_path` keeps the field phase's path for :class:`Retrace`. The attempt after a retrace
    starts its field phase from where the retrace left the hand (the staging
    route is behind it), after ``replan(scene, side)`` (when given) has planned
    the pass again from the rope as the retrace left it; with ``settle`` (speed
    [m/s], longest wait [s]) the hand first holds still until the loop's
    centroid moves slower than that (the failed attempt pushed it; it swings).
    """

    action = "insertion"

    def __init__(self, name, scene, step, arm, log, end: str = "Rf", target: Target = Target.RING,
                 params: InsertionParams | None = None, hysteresis: float = 0.3, standoff: float = 0.03,
                 receiver: bool = True, entry=None, via: Sequence[Waypoint] = (), approach: float = 0.06,
                 reach: tuple[float, float] | None = None, base: ApproachLoop | None = None, rim: float = 0.02,
                 rim_side: str = "hand", rim_dir: Callable[[KnotScene], np.ndarray | None] | None = None,
                 patience: float = 1.0, descend: float = 0.0, draw: float = 0.0,
                 follow: tuple[float, float] | None = None, follow_patience: float = 0.4,
                 follow_ahead: float = 0.02, blocked: float | None = None,
                 expect: Callable[[KnotScene], str | None] | None = None,
                 replan: Callable[[KnotScene, str], None] | None = None,
                 settle: tuple[float, float] | None = None,
                 remade: Callable[[KnotScene], bool] | None = None,
                 nudge: Callable[[Insertion, np.ndarray, np.ndarray], np.ndarray] | None = None,
                 aim: Callable[[KnotScene], LoopPoint | None] | None = None, **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.reach, self.base, self.rim, self.rim_side, self.rim_dir = reach, base, rim, rim_side, rim_dir
        self.aim = aim
        self.follow, self.follow_patience, self.follow_ahead = follow, follow_patience, follow_ahead
        self.patience, self.blocked = patience, blocked
        self.end, self.target, self.hysteresis, self.standoff = end, Target(target), hysteresis, standoff
        self.receiver = receiver
        self.params = params
        # "near" (the robot's side), "far", a world direction, or a function of the scene giving one
        self.entry_side = entry if isinstance(entry, str) else None
        self.entry_of = entry if callable(entry) else None
        self.fixed_entry = None if entry is None or isinstance(entry, str) or callable(entry) else \
            np.asarray(entry, float)
        self.via_points = via if callable(via) else tuple(via)  # waypoints, or a function (scene, side) -> them
        self.descend = descend
        self.draw = draw  # [m] drawn on through the loop after the switching condition (a tail to take hold of)
        self.approach = approach
        self.nudge = nudge
        self.expect, self.replan, self.settle, self.remade = expect, replan, settle, remade
        self.failed_path: np.ndarray | None = None
        self.retraced = False  # set by Retrace: the next attempt starts at the field phase's start point
        self.last_normal: np.ndarray | None = None  # round the rim: the loop's normal, entry side, last tick
        self.rim_vertex: int | None = None  # round the rim: the pinched rim vertex the hand goes round
        self.side = arm

    def target_kind(self) -> Target | None:
        return self.target

    def end_of_rope(self) -> str | None:
        return self.end

    def loop(self) -> Loop | None:
        if self.target is Target.RING:
            return self.scene.ring()
        return rope_loop(self.scene.world.rope(), pair=self.scene.loop_pair)

    def start(self) -> None:
        gamma = self.scene.spec.hand_speed * self.scene.spec.control_dt
        self.p = self.params or InsertionParams(1.0, 1.0, gamma)
        self.side = self.scene.holder(self.end) or self.arm
        self.arm = self.side
        # the field package's stopping rule, tick by tick on the loop as it is now (no wire stop: the hand
        # may brush the rope's own loop; time-outs are the tree's business); its buffers grow as it goes
        self.controller = field.InsertionController(self.p, hysteresis=self.hysteresis, wire_tolerance=0.0,
                                                    max_steps=None)
        self.last_loop = None
        self.orient = None
        self.detour = None
        self.base_goal = None
        self.other_local = None
        self.stall = Stall(self.patience, 1e-4)
        self.headway = Stall(self.follow_patience, 5e-4)
        self.blocking = None if self.blocked is None else Stall(self.blocked, BLOCKED_HEADWAY)
        self.side_of_plane = None
        self.path: list[np.ndarray] = []
        self.drawing: np.ndarray | None = None
        # a retry first lets the loop the failed attempt pushed come to rest, then plans from the rope at rest
        self.settling = self.retraced and self.settle is not None
        self.waited = 0.0
        self.last_centroid: np.ndarray | None = None
        if not self.settling:
            self.plan()

    def plan(self) -> None:
        """This attempt's entry side and staging (after a retrace: the pass planned again, ``replan``, from
        where the hand is, and no staging route: the field phase starts where the retrace left the hand)."""
        if self.retraced and self.replan is not None:
            self.replan(self.scene, self.side)
        entry = self.fixed_entry if self.entry_of is None else self.entry_of(self.scene)
        if entry is None and self.entry_of is not None:
            self.entry_side = self.entry_side or "near"  # no plan: from the robot's side
        self.entry = None if entry is None else np.asarray(entry, float) / np.linalg.norm(entry)
        self.last_normal = None
        self.rim_vertex = None
        self.staged = self.entry is None and self.entry_side is None
        self.route = [] if self.retraced else None
        self.retraced = False

    def at_rest(self, loop: Loop) -> bool:
        """The loop's centroid moves slower than ``settle[0]`` [m/s], or the hand has waited ``settle[1]`` [s]."""
        centroid = loop.plane().centroid
        last, self.last_centroid = self.last_centroid, centroid
        self.waited += self.dt
        if self.waited >= self.settle[1]:
            return True
        return last is not None and float(np.linalg.norm(centroid - last)) < self.settle[0] * self.dt

    def reposition(self, loop: Loop) -> None:
        """Move the base (rate limited) so the field phase's start point sits at ``reach`` (torso x, |y|) of the
        hand (the base keeps off the table, so it may stop short)."""
        if self.entry is None:
            self.entry = self._entry_from_robot(loop)
        point = self.start_point(loop)
        self.other_local = reposition_base(self.scene, self.side, point, self.reach, self.base, ride=True)
        self.base_goal = self.scene.base_ref.copy()

    def _normal(self, loop: Loop) -> tuple[np.ndarray, np.ndarray]:
        plane = loop.plane()
        if self.rim_dir is None:
            n = plane.normal if float(plane.normal @ self.entry) >= 0 else -plane.normal
            return plane.centroid, n
        # round the rim: the end drags the loop round with it (its normal turned 70 degrees in traced trial 10)
        # and the side it enters from turns with it, so the normal's sign follows the last tick's, not the plan's
        reference = self.entry if self.last_normal is None else self.last_normal
        n = plane.normal if float(plane.normal @ reference) >= 0 else -plane.normal
        self.last_normal = n
        return plane.centroid, n

    def plan_detour(self, loop: Loop, x: np.ndarray) -> list[tuple[float, float]]:
        """Waypoints (side offset, normal offset) [m] round the loop's rim when the hand starts on its far side."""
        centroid, n = self._normal(loop)
        h = float((x - centroid) @ n)
        if h >= 0:
            return []
        radius = loop.outer_radius
        side = x - centroid
        planned = self.rim_dir(self.scene) if self.rim_dir is not None else None
        if planned is not None:  # round the rim where the look-ahead said
            side = np.asarray(planned, float).copy()
        elif self.rim_side == "away":  # round the rim on the far side from the robot (where the arm reaches)
            pose = self.scene.robot.base_pose
            side = centroid - np.array([pose.x, pose.y, centroid[2]])
        side -= (side @ n) * n
        norm = float(np.linalg.norm(side))
        self.side_dir = side / norm if norm > 1e-9 else loop.plane().axis1
        if planned is not None:  # the way round follows the pinched rim vertex as the loop turns
            self.rim_vertex = rim_vertex(self.scene.world.rope(), self.scene.loop_pair, centroid, self.side_dir)
        rim = radius + self.rim
        return [(rim, h), (rim, self.approach)]

    def waypoint(self, loop: Loop, offsets: tuple[float, float]) -> np.ndarray:
        centroid, n = self._normal(loop)
        if self.rim_vertex is not None:
            side = self.scene.world.rope()[self.rim_vertex] - centroid
            side -= (side @ n) * n
            norm = float(np.linalg.norm(side))
            if norm > 1e-9:
                self.side_dir = side / norm
        return centroid + offsets[0] * self.side_dir + offsets[1] * n

    def start_point(self, loop: Loop) -> np.ndarray:
        """Where the field phase starts: ``approach`` [m] off the loop along its normal, entry side, from
        ``aim`` where given, else from :func:`pass_point`."""
        _, n = self._normal(loop)
        aim = self.aim(self.scene) if self.aim is not None else None
        through = pass_point(loop, hand_room(self.scene)) if aim is None else aim.at(self.scene.world.rope(), loop)
        return through + self.approach * n

    def _entry_from_robot(self, loop: Loop) -> np.ndarray:
        """The horizontal direction from the loop toward the robot ("near") or away from it ("far")."""
        pose = self.scene.robot.base_pose
        d = np.array([pose.x, pose.y, 0.0]) - np.r_[loop.centroid[:2], 0.0]
        d /= max(float(np.linalg.norm(d)), 1e-9)
        return d if self.entry_side == "near" else -d

    def _stage(self, loop: Loop, x: np.ndarray) -> None:
        if self.entry is None:
            self.entry = self._entry_from_robot(loop)
        if self.route is None:
            via = self.via_points(self.scene, self.side) if callable(self.via_points) else self.via_points
            self.route = [w(self.scene, self.side) if callable(w) else np.asarray(w, float) for w in via]
            if self.descend > 0:  # then over to above the start point, on the entry side, and down to it
                self.route.append(self.start_point(loop) + (0.0, 0.0, self.descend))
        if self.route:
            goal = self.route[0]
        else:
            if self.detour is None:
                self.detour = self.plan_detour(loop, x)
            goal = self.start_point(loop) if not self.detour else self.waypoint(loop, self.detour[0])
        self.scene.refs[self.side] = goal
        gap = float(np.linalg.norm(x - goal))
        # on from a waypoint the hand stopped getting closer to (the arm's reach, or the rope pulling back); round
        # the rim not while the base still walks to where the pass was planned from (traced in 7_3 trials: a rim
        # waypoint 7 cm out of reach from the base on its way was given up after the patience, and the hand cut
        # through the loop's disk for the start point, which undid the first pass)
        walking = self.rim_dir is not None and self.base_goal is not None and not self.scene.base_settled()
        stalled = not walking and self.stall.update(gap, self.dt)
        if gap < 0.006 or stalled:
            self.stall.reset()
            if self.route:
                self.route.pop(0)
            elif self.detour:
                self.detour.pop(0)
            else:
                self.staged = True

    def _follow(self, loop: Loop, x: np.ndarray, reference: np.ndarray) -> None:
        """The base steps along when the hand has made no headway through the loop for ``follow_patience``
        [s] (the arm's reach): it shifts, keeping its heading, so the point ``follow_ahead`` [m] on along the
        field path sits at torso (``follow[0]``, +-``follow[1]``) of the hand; the scene keeps it off the
        table."""
        if not self.headway.update(self.ahead_of_plane(loop, x), self.dt):
            return
        step = reference - x
        ahead = x + self.follow_ahead * step / max(float(np.linalg.norm(step)), 1e-9)
        robot = self.scene.robot
        local = robot.to_torso(ahead[None])[0]
        want = np.array([self.follow[0], (-1.0 if self.side == "right" else 1.0) * self.follow[1]])
        xy = self.scene.base_ref[:2] + heading_to_world(robot.base_pose.yaw, local[:2] - want)
        xy, yaw = holding_step(self.scene, OTHER[self.side], xy, float(self.scene.base_ref[2]))
        self.scene.base_ref = np.array([float(xy[0]), float(xy[1]), yaw])
        if self.base is not None:
            self.base.shift(xy - self.scene.ring().centroid[:2])

    @staticmethod
    def ahead_of_plane(loop: Loop, x: np.ndarray) -> float:
        """How far [m] the plane of ``loop`` (oriented for this pass) still lies ahead of the hand at ``x``: it
        falls as the hand makes headway through the loop."""
        plane = loop.plane()
        return -float((x - plane.centroid) @ plane.normal)

    def wandered_off(self, loop: Loop, x: np.ndarray) -> bool:
        """Round the rim (a second pass): the hand at ``x`` is more than ``WANDERED`` loop radii from the loop's
        centroid (see :meth:`_missed`)."""
        return self.rim_dir is not None and float(np.linalg.norm(x - loop.centroid)) > WANDERED * loop.outer_radius

    def _missed(self, loop: Loop, x: np.ndarray) -> bool:
        """The hand crossed the loop's plane outside the loop, and has not passed through it; or, round the rim
        (a second pass), it has gone off more than ``WANDERED`` loop radii from the loop's centroid without
        passing through: traced in a 7_3 trial, the hand pressed against the strands, then followed a field line
        round the outside of the loop out to 14 cm, never crossed its plane and waited there for the timeout,
        which is not retried. (The first passes keep the plane-crossing test alone: their rows were measured
        so.)"""
        plane = loop.plane()
        h = float((x - plane.centroid) @ plane.normal)
        side = h > 0
        crossed = self.side_of_plane is not None and side != self.side_of_plane
        self.side_of_plane = side
        if self.controller.passed_through:
            return False
        if self.wandered_off(loop, x):
            return True
        if not crossed:
            return False
        radius = loop.outer_radius
        offset = x - plane.centroid - h * plane.normal
        return float(np.linalg.norm(offset)) > radius

    def run(self) -> Status:
        side = self.side
        scene = self.scene
        if scene.holder(self.end) != side:
            return self.finish(Status.FAILURE, Condition.ROPE_DROPPED)
        loop = self.loop() or self.last_loop
        if loop is None:
            return self.finish(Status.FAILURE, Condition.NO_LOOP)
        self.last_loop = loop
        x = scene.hand(side)
        if self.settling:  # the hand holds where the retrace left it
            if not self.at_rest(loop):
                return Status.RUNNING
            self.settling = False
            self.plan()
        if not self.staged and self.reach is not None and self.base_goal is None:
            self.reposition(loop)
        if not self.staged and self.other_local is not None:  # the other hand rides along with the base
            scene.refs[OTHER[side]] = scene.robot.to_world(self.other_local[None])[0]
        if not self.staged:  # to the entry side of the loop as it is now, then follow the field
            self._stage(loop, x)
            return Status.RUNNING
        if self.drawing is not None:  # through: draw the end on, straight out of the loop
            scene.refs[side] = self.drawing
            gap = float(np.linalg.norm(x - self.drawing))
            if gap < 0.003 or self.stall.update(gap, self.dt):
                return self.through(f"drawn {100 * self.draw:.0f} cm on")
            return Status.RUNNING
        if self.orient is None:  # current direction: field at the hand points through the loop away from it
            plane = loop.plane()
            self.orient = 1 if float(np.dot(plane.normal, plane.centroid - x)) > 0 else -1
        oriented = loop if self.orient > 0 else loop.reversed()
        self.path.append(x)
        if self._missed(oriented, x):
            self.failed_path = np.array(self.path)
            return self.finish(Status.FAILURE, Condition.MISSED_LOOP)
        if self.blocking is not None and self.blocking.update(self.ahead_of_plane(oriented, x), self.dt):
            self.failed_path = np.array(self.path)
            return self.finish(Status.FAILURE, Condition.BLOCKED, f"for {self.blocked:.1f} s")
        reference = self.controller.step(x, oriented)
        if reference is None:
            if self.controller.stop_reason is field.StopReason.FIELD_PEAK:
                if self.draw <= 0:
                    return self.through()
                plane = oriented.plane()
                out = plane.normal if float((x - plane.centroid) @ plane.normal) > 0 else -plane.normal
                self.drawing = x + self.draw * out
                self.stall.reset()
                return Status.RUNNING
            return self.finish(Status.FAILURE, Condition.INSERTION_STOPPED, self.controller.stop_reason.value)
        if self.nudge is not None:  # a forced fault: something shoves the hand (see runner.Faults)
            reference = self.nudge(self, x, reference)
        elif self.follow is not None:
            self._follow(oriented, x, reference)
        scene.refs[side] = reference
        other = OTHER[side]
        if self.receiver and scene.world.held[other] is None:
            xo = scene.hand(other)
            plane = oriented.plane()
            if float(np.dot(xo - plane.centroid, plane.normal)) > self.standoff:
                scene.refs[other] = field.next_reference(xo, oriented.reversed(), self.p)
        return Status.RUNNING

    def through(self, detail: str = "") -> Status:
        """The pass is done: SUCCESS, unless the rope is not the knot ``expect`` planned (same look-ahead
        typing as :func:`plan_pass`)."""
        from .identify import identify_open

        expected = self.expect(self.scene) if self.expect is not None else None
        if expected is not None:
            found = identify_open(self.scene.world.rope(), tries=PLAN_CLOSURES, seed=1).name
            if found != expected:
                self.failed_path = np.array(self.path)
                return self.finish(Status.FAILURE, Condition.WRONG_KNOT, f"the rope is {found}, planned {expected}")
            if self.remade is not None and self.remade(self.scene):
                return self.finish(Status.FAILURE, Condition.REMADE, f"the rope is {found} again")
        return self.finish(Status.SUCCESS, Condition.PASSED_THROUGH, detail)


class Retrace(Action):
    """Fallback of a missed insertion: undo it (nothing if it made no path).

    A hand that went through the loop goes back along its path to where its
    field phase started. A hand still on the entry side of the loop as it is
    now (the loop slid ahead of it) backs straight off the loop along its
    normal, to the insertion's approach distance: the loop has moved since,
    and the recorded path would now take the end through it. After a pass with
    a ``blocked`` patience the hand stops where it has got less than
    ``BLOCKED_HEADWAY`` nearer the way back's end for that long (traced in a 7_3
    trial: the cord held the hand and it was given each of its waypoints in
    turn, 0.3 s each, until the 20 s timeout, which the tree does not retry);
    the next attempt starts from there.
    """

    action = "retrace"

    def __init__(self, name, scene, step, arm, log, insertion: Insertion, **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.insertion = insertion

    def start(self) -> None:
        path = self.insertion.failed_path
        self.insertion.failed_path = None
        self.side = self.arm = self.insertion.side  # the hand that made the attempt (its record says so too)
        self.points = [] if path is None else self.way_back(path)
        self.insertion.retraced = bool(self.points)
        self.stall = Stall(0.3, 5e-4)
        blocked = self.insertion.blocked
        self.blocking = None if blocked is None else Stall(blocked, BLOCKED_HEADWAY)

    def way_back(self, path: np.ndarray) -> list[np.ndarray]:
        """The retrace's waypoints [m] from where the hand is now."""
        insertion = self.insertion
        loop = insertion.loop() or insertion.last_loop
        if loop is not None and insertion.entry is not None:
            centroid, n = insertion._normal(loop)
            x = self.scene.hand(self.side)
            h = float((x - centroid) @ n)
            if insertion.wandered_off(loop, x):
                return []  # wandered off: nothing to undo; the next attempt stages again from where the hand is
            if h > 0:  # on the entry side
                return [x + max(insertion.approach - h, 0.0) * n]
        return self.along_back(path)

    @staticmethod
    def along_back(path: np.ndarray) -> list[np.ndarray]:
        """Waypoints [m] back along a recorded ``path`` (every third point, newest first) to its start."""
        return [*path[::-1][::3], path[0]]

    def run(self) -> Status:
        if not self.points:
            return Status.SUCCESS  # first attempt: nothing to undo (no step record)
        goal = self.points[0]
        self.scene.refs[self.side] = goal
        x = self.scene.hand(self.side)
        short = float(np.linalg.norm(x - self.points[-1]))  # [m] from the way back's end
        if self.blocking is not None and self.blocking.update(short, self.dt):
            return self.finish(Status.SUCCESS, Condition.TRAJECTORY_DONE, f"stopped {1000 * short:.0f} mm short")
        gap = float(np.linalg.norm(x - goal))
        if gap < 0.004 or self.stall.update(gap, self.dt):
            self.points.pop(0)
            self.stall.reset()
            if not self.points:
                return self.finish(Status.SUCCESS, Condition.TRAJECTORY_DONE)
        return Status.RUNNING


class UndoPass(Retrace):
    """A forced fault (tests, demonstrations): the hand holding the end an earlier
    pass inserted goes back along that pass's field path, drawing the end back
    out of the loop it went through, so the pass comes undone. Traced 7_3
    trials saw a second pass do so by accident (the first pass's tail came back
    out of the rope loop); forcing it exercises the remake of the pass before
    in any layout and on any machine. It acts once: run again (a fallback
    repeating its branch), it does nothing and records no step.
    """

    action = "undo pass"

    def __init__(self, name, scene, step, arm, log, insertion: Insertion, **kw) -> None:
        super().__init__(name, scene, step, arm, log, insertion, **kw)
        self.acted = False

    def start(self) -> None:
        done = self.insertion
        self.side = self.arm = self.scene.holder(done.end) or done.side
        path = np.array(done.path) if done.path and not self.acted else None
        self.points = [] if path is None else self.along_back(path)
        self.acted = True
        self.stall = Stall(0.3, 5e-4)
        self.blocking = None


class Regrip(Action):
    """Re-tightening's first move: the hand holding ``end`` takes the cord again nearer the knot.

    The candidates are the vertices from ``inset`` outside the knot's core
    (:func:`knot_core`) out to the one held now, those the arm reaches where
    the robot stands. The fixture (the helper) first pinches the cord where
    the hand holds it, so the tail stays spanned between the knot and the
    pinch instead of dropping when the hand opens; the hand then goes for the
    candidate nearest the knot, then the next one out when it cannot get
    there (:class:`Stall` with ``patience`` [s]), and closes on whichever
    comes within the grasp tolerance; then the helper lets go. When no
    candidate works the hand takes its old place again, which the pinch kept
    where it was; when no candidate is in reach at all the hand keeps what it
    holds at once (both SUCCESS with :attr:`Condition.GRASP_KEPT`).
    """

    action = "regrip"

    def __init__(self, name, scene, step, arm, log, end: str = "Rf", inset: int = 3, patience: float = 1.0,
                 **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.end, self.inset, self.patience = end, inset, patience

    def end_of_rope(self) -> str | None:
        return self.end

    def start(self) -> None:
        scene, world = self.scene, self.scene.world
        self.side = next((s for s, v in world.held.items() if v is not None and
                          (v < world.vertices // 2) == (self.end == "R0")), None)
        self.candidates: list[int] = []
        self.stall = Stall(self.patience, 5e-4)
        if self.side is None:
            return
        held = world.held[self.side]
        core = knot_core(world.rope(), 2 * world.rope_spec.radius)
        if core is None:
            return
        first = max(core[0] - self.inset, 0) if self.end == "R0" else min(core[1] + self.inset, world.vertices - 1)
        outward = -1 if self.end == "R0" else 1
        rope, robot = world.rope(), scene.robot
        for v in range(first, held, outward):  # nearest the knot first
            placed = robot.hand_position(self.side, robot.solve_ik(self.side, rope[v], scene.q).q)
            if np.linalg.norm(placed - rope[v]) <= 0.5 * world.spec.grasp_tolerance:
                self.candidates.append(v)
        if self.candidates:
            self.held = held
            self.candidates.append(held)  # the last resort: its old place, kept by the pinch
            world.clamp([held], f"holds {self.end} while the {self.side} hand takes the cord nearer the knot")
            world.release(self.side)

    def cleanup(self) -> None:
        if self.candidates and self.scene.world.clamped == [self.held]:
            self.scene.world.clamp([], f"lets go of {self.end}")

    def run(self) -> Status:
        if self.side is None:
            return self.finish(Status.FAILURE, Condition.ROPE_DROPPED)
        if not self.candidates:
            return self.finish(Status.SUCCESS, Condition.GRASP_KEPT)
        world = self.scene.world
        goal = self.candidates[0]
        target = world.rope()[goal]
        gap = float(np.linalg.norm(target - self.scene.hand(self.side)))
        if gap <= 0.8 * world.spec.grasp_tolerance:
            world.grasp(self.side, goal)
            world.clamp([], f"lets go of {self.end}: the {self.side} hand holds it again")
            if goal == self.held:
                return self.finish(Status.SUCCESS, Condition.GRASP_KEPT, "the nearer places were out of reach")
            return self.finish(Status.SUCCESS, Condition.REACHED_CLOSED, f"vertex {goal}")
        self.scene.refs[self.side] = target
        if self.stall.update(gap, self.dt):
            if len(self.candidates) == 1:
                return self.finish(Status.FAILURE, Condition.TIMEOUT, "could not take hold of the cord again")
            self.candidates.pop(0)
        return Status.RUNNING


class Tighten(Action):
    """Step 10's end: lift the knot clear of the table, let the fixture go and draw both ends apart.

    First both hands rise to ``lift`` [m] above the knot (the rope between the
    held ends; the fixture still pinches it), so the knot hangs in the air
    between them; then the fixture lets go and each hand moves horizontally
    away from the other at ``speed`` [m/s]. Criterion: the cord's tension at
    each hand (the grasp constraint's force) reaches ``tension`` [N], i.e. the
    knot has closed on itself and the cord pulls back. When the hands stop
    getting farther apart (the arms' reach) before that, or have pulled
    ``limit`` [m] each, the knot is loose: FAILURE with
    :attr:`Condition.LOOSE` (the tree re-grasps nearer the knot and pulls again).
    """

    action = "tighten"

    def __init__(self, name, scene, step, arm, log, tension: float = 1.0, speed: float = 0.04,
                 limit: Callable[[], float] | float = 0.25, lift: float = 0.08, **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.tension, self.speed, self.limit, self.lift = tension, speed, limit, lift

    def start(self) -> None:
        self.stall = Stall(0.4, 5e-4)
        self.peak = 0.0
        self.phase = "lift"  # the hands yield to the cord while they lift it against the fixture
        self.goals: dict[str, np.ndarray] = {}

    def cleanup(self) -> None:
        self.scene.rigid.difference_update(("left", "right"))

    def _knot(self) -> np.ndarray:
        world = self.scene.world
        lo, hi = sorted(v for v in world.held.values() if v is not None)
        return world.rope()[lo:hi + 1].mean(axis=0)

    def run(self) -> Status:
        scene = self.scene
        world = scene.world
        sides = ("left", "right")
        if any(world.held[s] is None for s in sides):
            return self.finish(Status.FAILURE, Condition.ROPE_DROPPED)
        if self.phase == "lift":
            if not self.goals:
                top = self._knot()[2] + self.lift
                self.goals = {s: np.r_[scene.hand(s)[:2], max(scene.hand(s)[2], top)] for s in sides}
            gap = max(float(np.linalg.norm(scene.hand(s) - g)) for s, g in self.goals.items())
            for s, g in self.goals.items():
                scene.refs[s] = g
            if gap < 0.004 or self.stall.update(gap, self.dt):
                self.phase, self.opening = "release", 0
            return Status.RUNNING
        if self.phase == "release":  # the pinch opens over 0.2 s, then lets go
            self.opening += 1
            if world.clamped and self.opening * self.dt < 0.2:
                world.soften_fixture(1.5)
                return Status.RUNNING
            if world.clamped:
                world.clamp([], "released for tightening")
            self.phase, self.origin = "spread", {s: scene.hand(s) for s in sides}
            self.stall.reset()
            scene.rigid.update(sides)  # from now the criterion is the force itself, not the grip yielding
            return Status.RUNNING
        forces = {s: world.grip_force(s) for s in sides}
        self.peak = max(self.peak, min(forces.values()))
        if all(f >= self.tension for f in forces.values()):
            return self.finish(Status.SUCCESS, Condition.TIGHT, f"{min(forces.values()):.2f} N at the hands")
        limit = self.limit() if callable(self.limit) else self.limit
        apart = 0.0
        for s in sides:
            x, other = scene.hand(s), scene.hand(OTHER[s])
            away = np.r_[(x - other)[:2], 0.0]
            away /= max(float(np.linalg.norm(away)), 1e-9)
            travelled = float(np.linalg.norm(x - self.origin[s]))
            scene.refs[s] = x + (self.speed * self.dt * away if travelled < limit else 0.0)
        apart = float(np.linalg.norm(scene.hand("left") - scene.hand("right")))
        if self.stall.update(-apart, self.dt):
            return self.finish(Status.FAILURE, Condition.LOOSE, f"{self.peak:.2f} N at most")
        return Status.RUNNING


class Recover(py_trees.decorators.Decorator):
    """The tree's fallback: when the child fails with one of ``conditions``, record it and run the child again.

    At most ``attempts`` retries; any other failure (or one retry too many) is
    passed up. Which condition ended the child is read from the typed step log.
    """

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, log: EventLog, scene: KnotScene,
                 kind: Fallback, conditions: set[Condition], attempts: int = 2) -> None:
        super().__init__(name=name, child=child)
        self.log, self.scene, self.kind, self.conditions, self.attempts = log, scene, kind, conditions, attempts
        self.used = 0

    def initialise(self) -> None:
        self.used = 0

    def update(self) -> Status:
        if self.decorated.status != Status.FAILURE:
            return self.decorated.status
        last = self.log.steps[-1] if self.log.steps else None
        if last is None or last.condition not in self.conditions or self.used >= self.attempts:
            return Status.FAILURE
        self.used += 1
        self.log.fallbacks.append(FallbackEvent(self.scene.time, self.kind, last.step, self.used))
        return Status.RUNNING  # the child starts afresh on the next tick


class After(py_trees.behaviour.Behaviour):
    """Condition: FAILURE right after a step ended with one of ``conditions`` (so a fallback branch runs), else
    SUCCESS. Reads the typed step log."""

    def __init__(self, name: str, log: EventLog, conditions: set[Condition]) -> None:
        super().__init__(name)
        self.log, self.conditions = log, conditions

    def update(self) -> Status:
        last = self.log.steps[-1] if self.log.steps else None
        return Status.FAILURE if last is not None and last.condition in self.conditions else Status.SUCCESS
