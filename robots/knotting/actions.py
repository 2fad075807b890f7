"""The basic knotting actions as py_trees behaviours (paper Sec. "Basic Knotting Actions").

Each action writes hand/base references into the :class:`~robots.knotting.scene.Scene`
every tick and returns RUNNING, SUCCESS or FAILURE from its switching condition:

| action | reference | switching condition |
|---|---|---|
| ApproachLoop (step 1) | base keeps its initial pose relative to the ring | never ends (RUNNING) |
| Grasp | the rope point (vertex) as it is now | hand within ``tolerance`` of it: connect on, SUCCESS |
| Release | the hand's previous reference | connect off (gripper opened): SUCCESS |
| Twist | both hands on a half circle about the vertical axis between them | trajectory done (or the arms reach no further) |
| TurnBase | base rotates about the point between the hands (angular speed <= ``turn_speed``), hands fixed in the torso frame | trajectory done |
| Insertion | ``field.next_reference`` from the target loop as it is now | passed through the loop and |B| fell below (1-h) of its peak |

Insertion fails when the hand no longer holds the rope (dropped) or after a timeout.
Before the field phase an insertion with an ``entry`` side first goes to a
start point on that side (round the loop's rim if the hand is on the other
side, so it never passes through the loop on the way) and, with ``reach``,
moves the base (rate limited) so the loop sits where the arm reaches.
Grasp can likewise move the base for reach (again, when the rope end moves
away and the hand has got no closer for ``restall`` seconds, e.g. a disturbed
ring shaking it), go round the rope when the straight way would sweep through
it (``detour``), and draw both held ends out of the knot along their own
directions after closing (``pull``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import py_trees
from py_trees.common import Status

import field
from field import InsertionParams, Loop

from .scene import Scene, polyline_distance

OTHER = {"left": "right", "right": "left"}


@dataclass
class StepRecord:
    """One entry of the step log.

    Attributes:
        step: Paper step number (e.g. "3", "6.1").
        action: Action name.
        arm: Arm(s) used ("left", "right", "both", "base").
        start: Start time [s] (simulation).
        end: End time [s].
        condition: Which switching condition ended it.
        status: "SUCCESS" or "FAILURE".
    """

    step: str
    action: str
    arm: str
    start: float
    end: float
    condition: str
    status: str


class Action(py_trees.behaviour.Behaviour):
    """Base class: bookkeeping of start/end and the step log."""

    action = "action"

    def __init__(self, name: str, scene: Scene, step: str, arm: str, log: list[StepRecord],
                 timeout: float = 20.0) -> None:
        super().__init__(name)
        self.scene, self.step, self.arm, self.log, self.timeout = scene, step, arm, log, timeout
        self.started = 0.0
        self.condition = ""

    def initialise(self) -> None:
        self.started = self.scene.time
        self.condition = ""
        self.start()

    def start(self) -> None:  # pragma: no cover - overridden
        pass

    def update(self) -> Status:
        if self.scene.time - self.started > self.timeout:
            self.condition = "timeout"
            return self._done(Status.FAILURE)
        status = self.run()
        return self._done(status) if status != Status.RUNNING else status

    def run(self) -> Status:  # pragma: no cover - overridden
        return Status.SUCCESS

    def _done(self, status: Status) -> Status:
        self.log.append(StepRecord(self.step, self.action, self.arm, round(self.started, 4),
                                   round(self.scene.time, 4), self.condition, status.name))
        return status

    def arm_of(self, end: str) -> str:
        return self.scene.holder(end) or self.arm


def reposition_base(scene: Scene, side: str, point: np.ndarray, reach: tuple[float, float],
                    approach: ApproachLoop | None = None, ride: bool = False) -> np.ndarray | None:
    """Send the base (rate limited) where ``point`` sits at torso (``reach[0]``, +-``reach[1]``) for ``side``.

    The yaw is kept. With ``ride``, returns the other hand's torso-frame
    position when it holds the rope (the caller keeps it there, so it rides
    along with the base), else None: the other hand keeps its world reference
    (the arm's IK places it as near as it reaches). Step 1 (``approach``)
    keeps the new pose relative to the ring.
    """
    robot = scene.robot
    pose = robot.base_pose
    local = np.array([reach[0], (-1.0 if side == "right" else 1.0) * reach[1]])
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    xy = np.asarray(point, float)[:2] - np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])
    scene.base_ref = np.array([float(xy[0]), float(xy[1]), float(pose.yaw)])
    if approach is not None:
        approach.shift(xy - scene.ring().centroid[:2])
    other = OTHER[side]
    if ride and scene.world.held[other] is not None:
        return robot.to_torso(scene.hand(other)[None])[0]
    return None


class ApproachLoop(Action):
    """Step 1: the base tracks the anchoring ring (keeps its pose relative to it); always RUNNING."""

    action = "approach loop"

    def __init__(self, name, scene, step, arm, log, **kw) -> None:
        super().__init__(name, scene, step, arm, log, timeout=float("inf"))

    def start(self) -> None:
        ring = self.scene.ring().centroid
        self.offset = self.scene.base_ref[:2] - ring[:2]

    def run(self) -> Status:
        ring = self.scene.ring().centroid
        self.scene.base_ref[:2] = ring[:2] + self.offset
        return Status.RUNNING

    def shift(self, offset_xy) -> None:
        """The base's new pose relative to the ring (TurnBase moves it)."""
        self.offset = np.asarray(offset_xy, float)


class Grasp(Action):
    """Move ``side`` (or the free hand) to rope end/vertex ``target`` and close on it."""

    action = "grasp"

    def __init__(self, name, scene, step, arm, log, target: str = "Rf", tolerance: float = 0.004,
                 lift: tuple[float, float, float] | None = None, reach: tuple[float, float] | None = None,
                 base: ApproachLoop | None = None, detour: bool = False, clearance: float = 0.015,
                 clearance_out: float = 0.04, pull: float = 0.0, soft: bool = False, restall: float = 0.5,
                 **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.target, self.tolerance, self.lift = target, tolerance, lift
        self.reach, self.base = reach, base
        self.detour, self.clearance, self.clearance_out = detour, clearance, clearance_out
        self.pull, self.soft = pull, soft
        self.restall = restall

    def start(self) -> None:
        self.closed = False
        self.lift_target = None
        self.other_local = None
        self.moved = False
        self.via = None
        self.last_x = None
        self.stall, self.best = 0, float("inf")
        if self.soft:
            self.scene.world.hand_contact(self.arm, False)

    def plan_via(self, side: str, point: np.ndarray) -> list[np.ndarray]:
        """Waypoints round the rope when the straight way to ``point`` sweeps through it.

        An open hand still pushes the rope; sweeping through the knot's
        strands could push a free tail round another strand. When the straight
        segment passes closer than ``clearance`` to rope away from the target
        end, the hand first moves out (horizontally, away from the rope's
        centroid) by ``clearance_out``, then over to beside the target, then in.
        """
        rope = self.scene.world.rope()
        index = self.scene.end_index(self.target)
        far = rope[:-6] if index == len(rope) - 1 else rope[6:]
        x = self.scene.hand(side)
        if polyline_distance(np.stack([x, point]), far) > self.clearance:
            return []
        out = np.r_[x[:2] - rope.mean(axis=0)[:2], 0.0]
        norm = float(np.linalg.norm(out))
        out = out / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
        tip = np.r_[point[:2] - rope.mean(axis=0)[:2], 0.0]
        tn = float(np.linalg.norm(tip))
        tip = tip / tn if tn > 1e-9 else out
        return [x + self.clearance_out * out, point + self.clearance_out * tip]

    def run(self) -> Status:
        side = self.arm
        index = self.scene.end_index(self.target)
        if not self.closed:
            point = self.scene.world.rope()[index]
            if self.reach is not None and not self.moved:  # out of the arm's reach: move the base
                self.moved = True
                robot = self.scene.robot
                placed = robot.hand_position(side, robot.solve_ik(side, point, self.scene.q).q)
                if np.linalg.norm(placed - point) > 0.5 * self.tolerance:
                    self.other_local = reposition_base(self.scene, side, point, self.reach, self.base)
            if self.other_local is not None:
                self.scene.refs[OTHER[side]] = self.scene.robot.to_world(self.other_local[None])[0]
            if self.detour and self.via is None:
                self.via = self.plan_via(side, point)
            if self.via:
                self.scene.refs[side] = self.via[0]
                x = self.scene.hand(side)
                stalled = self.last_x is not None and np.linalg.norm(x - self.last_x) < 2e-4  # as near as it reaches
                self.last_x = x
                if np.linalg.norm(x - self.via[0]) < 0.004 or stalled:
                    self.via.pop(0)
                    self.last_x = None
                return Status.RUNNING
            self.scene.refs[side] = point
            x = self.scene.hand(side)
            if self.reach is not None:  # the end moved out of reach (e.g. the disturbed ring shook it): again
                gap = float(np.linalg.norm(x - point))
                if gap < self.best - 1e-3:
                    self.best, self.stall = gap, 0
                else:
                    self.stall += 1
                if self.stall * self.scene.spec.control_dt > self.restall:  # no progress for restall [s]
                    self.stall, self.best = 0, float("inf")
                    base = self.scene.robot.base_pose
                    if np.linalg.norm(self.scene.base_ref[:2] - np.array([base.x, base.y])) < 1e-3:
                        reposition_base(self.scene, side, point, self.reach, self.base)
            if np.linalg.norm(x - point) < self.tolerance:
                self.scene.world.grasp(side, index)
                self.closed = True
                if self.soft:
                    self.scene.world.hand_contact(side, True)
                if self.lift is None and not self.pull:
                    self.condition = "target reached, gripper closed"
                    return Status.SUCCESS
                if self.lift is not None:
                    self.lift_target = {side: np.asarray(self.lift, float)}
                else:  # both hands draw their ends out of the knot, each along its end's own direction
                    rope = self.scene.world.rope()
                    self.lift_target = {}
                    for h in (side, OTHER[side]):
                        v = self.scene.world.held[h]
                        if v is not None:
                            inner = rope[v + 2] if v < len(rope) // 2 else rope[v - 2]
                            away = rope[v] - inner
                            self.lift_target[h] = self.scene.hand(h) + self.pull * away / max(np.linalg.norm(away), 1e-9)
                self.last_x = None
            return Status.RUNNING
        hands = {h: self.scene.hand(h) for h in self.lift_target}
        for h, goal in self.lift_target.items():
            self.scene.refs[h] = goal
        stalled = self.last_x is not None and all(np.linalg.norm(hands[h] - self.last_x[h]) < 2e-4 for h in hands)
        self.last_x = hands
        if all(np.linalg.norm(hands[h] - g) < 0.003 for h, g in self.lift_target.items()) or stalled:
            self.condition = ("target reached, gripper closed, carried to hold pose" if self.lift is not None
                              else "target reached, gripper closed, ends drawn out")
            return Status.SUCCESS
        return Status.RUNNING


class Release(Action):
    """Open ``side``'s hand, holding its previous reference; optionally back off afterwards."""

    action = "release"

    def __init__(self, name, scene, step, arm, log, away=None, **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.away = away

    def start(self) -> None:
        self.opened = False
        self.best, self.still = float("inf"), 0

    def run(self) -> Status:
        side = self.arm
        if not self.opened:
            self.scene.refs[side] = self.scene.hand(side)
            self.scene.world.release(side)
            self.opened = True
            if self.away is None:
                self.condition = "gripper opened"
                return Status.SUCCESS
            self.goal = self.scene.hand(side) + np.asarray(self.away, float)
        self.scene.refs[side] = self.goal
        gap = float(np.linalg.norm(self.scene.hand(side) - self.goal))
        if gap < self.best - 5e-4:
            self.best, self.still = gap, 0
        else:
            self.still += 1
        # backed off: there, or as far as the arm gets (no closer for 0.3 s)
        if gap < 0.003 or self.still * self.scene.spec.control_dt > 0.3:
            self.condition = "gripper opened, backed off"
            return Status.SUCCESS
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
        self.last = None

    def run(self) -> Status:
        u = min(1.0, (self.scene.time - self.started) / self.duration)
        angle = self.sign * math.pi * (0.5 - 0.5 * math.cos(math.pi * u))
        for s, phase in self.phase.items():
            a = phase + angle
            self.scene.refs[s] = self.center + self.radius * np.array([math.cos(a), math.sin(a), 0.0])
        hands = {s: self.scene.hand(s) for s in self.phase}
        still = self.last is not None and all(np.linalg.norm(hands[s] - self.last[s]) < 2e-4 for s in hands)
        self.last = hands
        # done at the end of the trajectory, when the hands are there or as close as the arms reach
        if u >= 1.0 and (still or all(np.linalg.norm(hands[s] - self.scene.refs[s]) < 0.003 for s in hands)):
            self.condition = "trajectory completed"
            return Status.SUCCESS
        return Status.RUNNING


class TurnBase(Action):
    """Step 6.1: the base turns pi about the vertical through the point between the hands.

    The hands keep their places in the torso frame, so the robot's turn carries
    them round each other and twists the rope. Disabled (FAILURE at once) when
    ``enabled`` is false, so the selector falls back to Twist.
    """

    action = "turn base"

    def __init__(self, name, scene, step, arm, log, approach: ApproachLoop | None = None,
                 enabled: Callable[[], bool] = lambda: True, sign: float = 1.0, **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.approach, self.enabled, self.sign = approach, enabled, sign

    def start(self) -> None:
        self.ok = self.enabled()
        if not self.ok:
            return
        left, right = self.scene.hand("left"), self.scene.hand("right")
        self.pivot = 0.5 * (left + right)
        pose = self.scene.robot.base_pose
        self.pose0 = np.array([pose.x, pose.y, pose.yaw])
        self.local = {s: self.scene.robot.to_torso(self.scene.hand(s)[None])[0] for s in ("left", "right")}
        # cosine profile: peak angular speed (pi/2) pi / T kept at 90 % of the scene's bound
        self.duration = math.pi * math.pi / (2 * 0.9 * self.scene.spec.turn_speed)

    def run(self) -> Status:
        from robots import BasePose

        if not self.ok:
            self.condition = "turning disabled"
            return Status.FAILURE
        u = min(1.0, (self.scene.time - self.started) / self.duration)
        angle = self.sign * math.pi * (0.5 - 0.5 * math.cos(math.pi * u))
        c, s = math.cos(angle), math.sin(angle)
        rel = self.pose0[:2] - self.pivot[:2]
        xy = self.pivot[:2] + np.array([c * rel[0] - s * rel[1], s * rel[0] + c * rel[1]])
        # the base reference; Scene.advance moves the base toward it at bounded linear/angular speed
        self.scene.base_ref = np.array([float(xy[0]), float(xy[1]), float(self.pose0[2] + angle)])
        planned = self.scene.robot.base_pose
        self.scene.robot.base_pose = BasePose(*map(float, self.scene.base_ref))
        for side, local in self.local.items():  # hands fixed in the torso frame of the planned pose
            self.scene.refs[side] = self.scene.robot.to_world(local[None])[0]
        self.scene.robot.base_pose = planned
        if u >= 1.0:
            pose = self.scene.robot.base_pose
            if abs(((pose.yaw - self.scene.base_ref[2]) + math.pi) % (2 * math.pi) - math.pi) > 1e-3:
                return Status.RUNNING  # the base has not caught up yet
            if self.approach is not None:
                self.approach.shift(xy - self.scene.ring().centroid[:2])
            self.condition = "trajectory completed"
            return Status.SUCCESS
        return Status.RUNNING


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
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    best = None
    for i in range(0, mid):
        for j in range(max(mid + 1, i + min_vertices), n):
            if d[i, j] < gap and (best is None or j - i < best[1] - best[0]):
                best = (i, j)
    return best


def rope_loop(points: np.ndarray, radius: float = 0.0, gap: float = 0.02, min_vertices: int = 6,
              pair: tuple[int, int] | None = None) -> Loop | None:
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


class Insertion(Action):
    """Steps 3 and 7: the hand holding ``end`` follows the target loop's field through it.

    ``target`` is ``"ring"`` (the anchoring ring as it is now) or ``"rope"`` (the
    rope's own loop, found from its shape every tick). The other hand, when
    free (or ``receiver`` set), approaches from the opposite side with the
    reversed current and stops ``standoff`` [m] before the loop's plane.
    Switching: the hand passed through the loop's spanning surface (solid
    angle jump) and |B| has since dropped ``hysteresis`` below its peak.

    Going to the entry side round the rim (``plan_detour``), the hand keeps
    ``rim`` [m] outside the loop's largest radius, on the hand's side
    (``rim_side="hand"``) or on the side away from the robot (``"away"``,
    where the arm reaches). With ``rigid_staging`` false the hand yields to
    the rope's tension until the field phase starts (it moves on from a
    waypoint it stalls at for 0.3 s); the field phase is always followed as
    it is.
    """

    action = "insertion"

    def __init__(self, name, scene, step, arm, log, end: str = "Rf", target: str = "ring",
                 params: InsertionParams | None = None, hysteresis: float = 0.3, standoff: float = 0.03,
                 receiver: bool = True, reverse: bool = False, entry=None, approach: float = 0.06,
                 reach: tuple[float, float] | None = None, base: ApproachLoop | None = None, rim: float = 0.02,
                 rim_side: str = "hand", rigid_staging: bool = True, **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.reach, self.base, self.rim, self.rim_side = reach, base, rim, rim_side
        self.rigid_staging = rigid_staging
        self.end, self.target, self.hysteresis, self.standoff = end, target, hysteresis, standoff
        self.receiver, self.reverse = receiver, reverse
        self.params = params
        self.entry = None if entry is None else np.asarray(entry, float) / np.linalg.norm(entry)
        self.approach = approach

    def loop(self) -> Loop | None:
        if self.target == "ring":
            return self.scene.ring()
        return rope_loop(self.scene.world.rope(), pair=getattr(self.scene, "loop_pair", None))

    def start(self) -> None:
        gamma = self.scene.spec.hand_speed * self.scene.spec.control_dt
        self.p = self.params or InsertionParams(1.0, 1.0, gamma)
        self.side = self.scene.holder(self.end) or self.arm
        # the field package's stopping rule, tick by tick on the loop as it is now (no wire stop: the
        # hand may brush the rope's own loop; time-outs are the tree's business)
        self.controller = field.InsertionController(self.p, hysteresis=self.hysteresis, wire_tolerance=0.0,
                                                    max_steps=10**9)
        self.last_loop = None
        self.orient = None
        self.staged = self.entry is None
        self.detour = None
        self.base_goal = None
        self.other_local = None
        self.last_x, self.stall = None, 0
        if self.rigid_staging or self.staged:
            self.scene.rigid.add(self.side)  # the field's path is followed as it is (no yielding to the rope)

    def _done(self, status: Status) -> Status:
        self.scene.rigid.discard(self.side)
        return super()._done(status)

    def reposition(self, loop: Loop) -> None:
        """Move the base (rate limited) so the loop's centroid sits at ``reach`` (torso x, |y|) of the hand.

        The other hand keeps its place in the torso frame meanwhile (it rides
        along with the base); step 1 keeps the new pose relative to the ring.
        """
        self.other_local = reposition_base(self.scene, self.side, loop.centroid, self.reach, self.base)
        self.base_goal = self.scene.base_ref.copy()

    def plan_detour(self, loop: Loop, x: np.ndarray) -> list[tuple[float, float]]:
        """Waypoints (side offset, normal offset) [m] round the loop's rim when the hand starts on its far side.

        The hand must not pass through the loop while it goes to the entry
        side: it first moves beside the loop (``rim`` beyond its largest
        radius, on the side of the loop's plane nearer the hand), then across
        the plane there, then in to the start point.
        """
        plane = loop.plane()
        n = plane.normal if float(plane.normal @ self.entry) >= 0 else -plane.normal
        h = float((x - plane.centroid) @ n)
        if h >= 0:
            return []
        radius = float(np.max(np.linalg.norm(loop.vertices - plane.centroid, axis=1)))
        side = x - plane.centroid
        if self.rim_side == "away":  # round the rim on the far side from the robot (where the arm reaches)
            pose = self.scene.robot.base_pose
            side = plane.centroid - np.array([pose.x, pose.y, plane.centroid[2]])
        side -= (side @ n) * n
        norm = float(np.linalg.norm(side))
        self.side_dir = side / norm if norm > 1e-9 else plane.axis1
        rim = radius + self.rim
        return [(rim, h), (rim, self.approach)]

    def waypoint(self, loop: Loop, offsets: tuple[float, float]) -> np.ndarray:
        plane = loop.plane()
        n = plane.normal if float(plane.normal @ self.entry) >= 0 else -plane.normal
        return plane.centroid + offsets[0] * self.side_dir + offsets[1] * n

    def start_point(self, loop: Loop) -> np.ndarray:
        """Where the field phase starts: ``approach`` [m] off the loop's centroid along its normal, entry side."""
        plane = loop.plane()
        n = plane.normal if float(plane.normal @ self.entry) >= 0 else -plane.normal
        return plane.centroid + self.approach * n

    def run(self) -> Status:
        side = self.side
        if self.scene.holder(self.end) != side:
            self.condition = "rope dropped"
            return Status.FAILURE
        loop = self.loop() or self.last_loop
        if loop is None:
            self.condition = "no target loop"
            return Status.FAILURE
        self.last_loop = loop
        x = self.scene.hand(side)
        if not self.staged and self.reach is not None and self.base_goal is None:
            self.reposition(loop)
        if not self.staged and self.other_local is not None:  # the other hand rides along with the base
            self.scene.refs[OTHER[side]] = self.scene.robot.to_world(self.other_local[None])[0]
        if not self.staged:  # move to the entry side of the loop as it is now, then follow the field
            if self.detour is None:
                self.detour = self.plan_detour(loop, x)
            goal = self.start_point(loop) if not self.detour else self.waypoint(loop, self.detour[0])
            self.scene.refs[side] = goal
            stalled = self.last_x is not None and np.linalg.norm(x - self.last_x) < 1e-4
            self.last_x = x
            self.stall = self.stall + 1 if stalled and not self.rigid_staging else 0
            if np.linalg.norm(x - goal) < 0.006 or self.stall * self.scene.spec.control_dt > 0.3:
                self.stall = 0
                if self.detour:
                    self.detour.pop(0)
                else:
                    self.staged = True
                    self.scene.rigid.add(side)
            return Status.RUNNING
        if self.orient is None:  # current direction: field at the hand points through the loop away from it
            plane = loop.plane()
            toward = plane.centroid - x
            self.orient = 1 if float(np.dot(plane.normal, toward)) > 0 else -1
        oriented = loop if self.orient > 0 else loop.reversed()
        if self.reverse:
            oriented = oriented.reversed()
        reference = self.controller.step(x, oriented)
        if reference is None:
            if self.controller.stop_reason is field.StopReason.FIELD_PEAK:
                self.condition = "passed through, |B| dropped"
                return Status.SUCCESS
            self.condition = f"insertion stopped: {self.controller.stop_reason.value}"
            return Status.FAILURE
        self.scene.refs[side] = reference
        other = OTHER[side]
        if self.receiver and self.scene.world.held[other] is None:
            xo = self.scene.hand(other)
            plane = oriented.plane()
            if float(np.dot(xo - plane.centroid, plane.normal)) > self.standoff:
                self.scene.refs[other] = field.next_reference(xo, oriented.reversed(), self.p)
        return Status.RUNNING
