"""The behaviour tree (py_trees) of the paper's Fig. 8, built from a recipe, with its fallbacks.

    Parallel "knot" (succeeds when the steps succeed)
      1 approach loop                             (kept RUNNING throughout)
      Sequence* "steps"
        Recover "2-3" (re-grasp after a drop)     Sequence* [2 grasp Rf, Recover (retry a missed insertion)
                                                             Sequence* [retrace, 3 insert Rf through the ring]]
        Sequence* "4" [bring Rf to arm 1, grasp Rf, release Rf]
        5 grasp R0 (lifted up through the ring)
        Sequence* "6" [Selector* [6.1 turn base, 6.2 twist rope],                              (first 6)
                       Recover (turn further while the legs do not touch)
                         Sequence* [Selector* [found a crossing, 6.1 turn further], fixture holds the crossing]]
        Selector* "6" [6.1 turn base, 6.2 twist rope]                                          (each further 6)
        Sequence* "7" [(fixture also holds the twists), face the loop,
                       Recover (retry a miss or a wrong knot)
                         Sequence* [retrace, insert R0 through the rope loop, then check the knot planned]]
        Sequence* "8" [lower Rf out of the ring (the way farthest from the knot), release Rf]
        Sequence* "9" [grasp R0, release R0]
        Sequence* "10" [grasp Rf, Recover (re-tighten a loose knot)
                        Sequence* [Selector* [not loose, re-grasp nearer], tighten]]

Star = memory (resume at the running child). Every number the steps use is
in the recipe's :class:`~.recipes.Tuning` or the scene's
:class:`~.scene.SceneSpec` (with units), nothing inline. Which arm acts is
chosen when a step starts (``Action(choose=...)``): e.g. whichever hand holds
R0 then.

How the knots come about (all from the simulated rope; nothing scripts its
vertices): both legs hang from the hands through the ring in a U (steps 3 and
5). The first step 6 turns the base by pi about the hands' midpoint: the legs
cross below the ring and the bottom of the U hangs from that crossing as the
rope's own loop; the fixture (the helper of the paper's NAO trefoil) pinches
the crossing so further turns twist the legs above it instead of eating the
loop. Before step 7 the pass is planned by a topological look-ahead
(:func:`~.actions.plan_pass`: which way down through the ring and which side
of the loop make the knot asked for), the robot walks round the table until
the loop is edge-on in front of it with that side toward the inserting hand
(:class:`~.actions.FaceLoop`), and R0 goes through with the field controller
(target: the sub-chain between the crossing's vertices, at its current
positions every tick). Random closures then type the rope: if it is not the
knot planned (the tail slid back out, or a strand went through with it), R0
backs out (:class:`~.actions.Retrace`) and the pass is planned and made again. The clasp
plus n half twists make the twist knots 3_1 (n=1), 4_1 (n=2), 5_2 (n=3). 7_3
makes a second pass after three turns (7 8 9 again), planned the same way round
the loop's rim (:func:`~.actions.plan_around`), through the loop where the
look-ahead finds the most room to make 7_3 (:class:`~.actions.LoopPoint`). A
second pass that undid the first (the rope is as it was before the first pass,
and no way round the rim makes 7_3 from it) makes the first pass again, from
where the hand is, and then the second afresh (:attr:`~.events.Fallback.REMAKE_PASS`).
Step 10 lifts the knot off the table, lets the fixture open and draws both
ends apart until the cord's tension at both hands reaches the tuning's
``tension``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
import py_trees
from py_trees.common import Status

from field import InsertionParams

from .actions import (
    OTHER,
    PLAN_CLOSURES,
    After,
    ApproachLoop,
    Carry,
    FaceLoop,
    Grasp,
    HoldCrossing,
    Insertion,
    PinchRim,
    Recover,
    Regrip,
    Release,
    Retrace,
    Tighten,
    TurnBase,
    Twist,
    UndoPass,
    plan_around,
    plan_pass,
    rope_loop,
)
from .events import Condition, EventLog, Fallback, Target
from .geometry import polyline_distance
from .identify import identify_open
from .recipes import Recipe
from .scene import KnotScene


def holder_of(end: str, fallback: str) -> Callable[[KnotScene], str]:
    return lambda scene: scene.holder(end) or fallback


def free_arm(fallback: str) -> Callable[[KnotScene], str]:
    def choose(scene: KnotScene) -> str:
        for side in ("left", "right"):
            if scene.world.held[side] is None:
                return side
        return fallback
    return choose


def _turned(scene: KnotScene, offset) -> np.ndarray:
    """``offset`` [m] given in the start heading, turned with the robot's heading now."""
    yaw = scene.robot.base_pose.yaw
    c, s = np.cos(yaw), np.sin(yaw)
    o = np.asarray(offset, float)
    return np.array([c * o[0] - s * o[1], s * o[0] + c * o[1], o[2]])


def above_ring(scene: KnotScene, side: str) -> np.ndarray:
    """Above the ring's centre as it is now, a little toward ``side``'s hold (a lifted end goes through here)."""
    ring = scene.ring().plane()
    x = scene.spec.above_ring(side)
    return ring.centroid + _turned(scene, np.asarray(x) - np.asarray(scene.spec.ring_center))


def handover_point(scene: KnotScene, side: str) -> np.ndarray:
    """Where one hand hands an end to the other: in front of the robot's middle (where both arms reach), a
    ``lift_clearance`` above the ring."""
    tune_x, tune_y = scene.spec.handover
    point = scene.robot.to_world(np.array([[tune_x, tune_y, 0.0]]))[0]
    point[2] = scene.ring().plane().centroid[2] + scene.spec.lift_clearance
    return point


def hold_point(which: str):
    """``which`` hand's hold before step 6: above the ring as it is now, to that hand's side of the robot as it
    stands now (the layout's ``hold`` turned with the robot's heading)."""
    def point(scene: KnotScene, side: str) -> np.ndarray:
        spec = scene.spec
        centre = np.asarray(spec.ring_center, float)
        ring = scene.ring().plane().centroid
        return np.r_[ring[:2], centre[2]] + _turned(scene, np.asarray(spec.hold(which), float) - centre)
    return point


def knot_centre(scene: KnotScene) -> np.ndarray:
    """Where the knot is [m]: the centroid of what the fixture pinches (the crossing), else of the rope's loop
    (else of the rope)."""
    rope = scene.world.rope()
    if scene.world.clamped:
        return rope[scene.world.clamped].mean(axis=0)
    loop = rope_loop(rope, pair=scene.loop_pair)
    return rope.mean(axis=0) if loop is None else loop.vertices.mean(axis=0)


def below_ring(scene: KnotScene, side: str) -> np.ndarray:
    """Just below the ring's centre: a hand going down through the ring passes here."""
    ring = scene.ring().plane()
    return ring.centroid - (0.0, 0.0, scene.spec.lift_clearance)


def candidate_routes(scene: KnotScene, side: str, offset: float = 0.5, directions: int = 8) -> list[list[np.ndarray]]:
    """Ways for a hand above the ring down through it to below the ring (first through its centre, then
    ``offset`` times its radius off the centre toward each of ``directions`` bearings), for
    :func:`~.actions.plan_pass`."""
    ring = scene.ring().plane()
    radius = offset * float(np.mean(np.linalg.norm(scene.ring().vertices - ring.centroid, axis=1)))
    top, bottom = above_ring(scene, side), below_ring(scene, side)
    routes = [[top, bottom]]
    for angle in np.linspace(0.0, 2 * np.pi, directions, endpoint=False):
        offset = radius * np.array([np.cos(angle), np.sin(angle), 0.0])
        routes.append([ring.centroid + offset + (0.0, 0.0, scene.spec.lift_clearance), bottom + offset])
    return routes


def _sequence(name: str, *children) -> py_trees.composites.Sequence:
    return py_trees.composites.Sequence(name, memory=True, children=list(children))


def build_tree(recipe: Recipe, scene: KnotScene, log: EventLog, turn_base: bool = True,
               nudge: dict[str, Callable] | None = None, pull_limit: Callable[[], float] | None = None,
               short_turn: float = 0.0, misjudge: bool = False, undo: bool = False) -> py_trees.behaviour.Behaviour:
    """The recipe's behaviour tree (see the module docs). ``turn_base`` enables 6.1.

    ``nudge`` (step -> function of the insertion), ``pull_limit``,
    ``short_turn`` [rad], ``misjudge`` and ``undo`` are the forced faults of
    :func:`~.runner.tie` (a disturbance pushing a hand off its path; a
    tightening cut short; a first half turn of the base stopped short; the
    first pass's check expecting the wrong knot; the first pass undone just
    before the second).
    """
    tune = recipe.tuning
    spec = scene.spec
    nudge = nudge or {}
    approach = ApproachLoop("1 approach loop", scene, "1", "base", log)
    steps: list[py_trees.behaviour.Behaviour] = []
    count: dict[int, int] = {}
    plan: dict[str, object] = {}  # the pass direction planned at the first step 7
    misjudged: list[bool] = []  # the misjudge fault has acted (it acts once)
    passes: list[Insertion] = []  # step 7's insertions, pass by pass (the undo fault undoes the one before)
    hold_l = hold_point("left")
    hold_r = hold_point("right")
    grasp_for = functools.partial(Grasp, timeout=tune.grasp_timeout)  # every grasp of the tree, the recipe's limit

    def label(step: int) -> str:
        count[step] = count.get(step, 0) + 1
        return f"{step}" if count[step] == 1 else f"{step}#{count[step]}"

    def insertion_with_retry(name: str, insertion: Insertion) -> Recover:
        retrace = Retrace(f"{name} retrace", scene, insertion.step, insertion.arm, log, insertion)
        return Recover(f"{name} (retry if missed)", _sequence(f"{name} attempt", retrace, insertion), log, scene,
                       Fallback.RETRY_INSERTION, {Condition.MISSED_LOOP, Condition.WRONG_KNOT, Condition.BLOCKED},
                       tune.insertion_retries)

    for step in recipe.steps:
        if step == 1:
            continue
        name = label(step)
        if step == 2:
            grasp = grasp_for(f"{name} grasp Rf (arm 2)", scene, "2", "right", log, target="Rf", reach=tune.reach,
                              base=approach)
            insert = Insertion("3 insert Rf through ring", scene, "3", "right", log, end="Rf", target=Target.RING,
                               hysteresis=tune.ring_hysteresis, nudge=nudge.get("3"))
            pair = _sequence("2,3", grasp, insertion_with_retry("3", insert))
            steps.append(Recover("2-3 (re-grasp if dropped)", pair, log, scene, Fallback.REGRASP,
                                 {Condition.ROPE_DROPPED}, tune.regrasps))
        elif step == 3:
            continue  # inside the 2-3 fallback
        elif step == 4:
            steps.append(_sequence(
                "4 hand-over Rf",
                Carry(f"{name} bring Rf to arm 1", scene, "4", "right", log, end="Rf", via=(handover_point,)),
                grasp_for(f"{name} grasp Rf (arm 1)", scene, "4", "left", log, target="Rf", lift=(hold_l,)),
                Release(f"{name} release Rf (arm 2)", scene, "4", "right", log, away=tune.backoff_4)))
        elif step == 5:
            steps.append(grasp_for(f"{name} grasp R0 (arm 2)", scene, "5", "right", log, target="R0",
                                   reach=tune.reach, base=approach, via=(above_ring, below_ring),
                                   lift=(below_ring, above_ring, hold_r), other_lift=hold_l))
        elif step == 6:
            build = py_trees.composites.Selector(f"{name} rope loop", memory=True, children=[
                TurnBase(f"{name}.1 turn base", scene, "6.1", "base", log, approach=approach,
                         enabled=lambda: turn_base, sign=spec.turn_sign,
                         angle=(lambda scene: spec.turn_sign * (np.pi - short_turn))
                         if short_turn and count[6] == 1 else None),
                Twist(f"{name}.2 twist rope", scene, "6.2", "both", log)])
            if count[6] == 1:
                further = TurnBase(f"{name}.1 turn further", scene, "6.1", "base", log, approach=approach,
                                   enabled=lambda: turn_base,
                                   angle=lambda scene: spec.turn_sign * tune.turn_further)
                hold = _sequence(f"{name} hold crossing", py_trees.composites.Selector(
                    f"{name} crossing?", memory=True, children=[
                        After(f"{name} found a crossing", log, {Condition.NO_LOOP}), further]),
                    HoldCrossing(f"{name} fixture holds crossing", scene, "6", "fixture", log))
                steps.append(_sequence(f"{name} loop and crossing", build,
                                       Recover(f"{name} (turn further if the legs do not touch)", hold, log, scene,
                                               Fallback.TURN_FURTHER, {Condition.NO_LOOP}, tune.further_turns)))
            else:
                steps.append(build)
        elif step == 7:
            again = count[7] > 1
            target = recipe.stage(count[7] - 1)
            previous = recipe.stage(count[7] - 2) if again else None  # what the pass before this made
            before = recipe.stage(count[7] - 3) if count[7] > 2 else "0_1"  # ... and what the rope was before it

            def planned(scene, key, memo=plan, target=target):
                """The pass planned from the rope as it is (``key`` "face": before turning to face the loop;
                "pass": at the start of the insertion, with the hands where the turn left them). Later passes
                go through the same way as the first."""
                if key not in memo:
                    routes = candidate_routes(scene, scene.holder("R0") or "right", tune.route_offset,
                                              tune.route_directions)
                    memo[key] = plan_pass(scene, target, routes, tune.descend, tune.rope_approach)
                return memo[key]

            # (each function takes this pass's helpers as defaults: a closure would see the last pass's)
            def face_entry(scene, planned=planned):
                p = planned(scene, "face")
                return None if p is None else p.entry

            def plan_round(scene, target=target):
                return plan_around(scene, target, "R0", tune.rope_approach_again, tune.rim_again)

            def around(scene, memo=plan, plan_round=plan_round):
                if "around" not in memo:
                    memo["around"] = plan_round(scene)
                return memo["around"]

            def entry_of(scene, again=again, planned=planned, around=around):
                if again:
                    p = around(scene)
                    if p is not None:
                        return p.entry
                p = planned(scene, "pass") or planned(scene, "face")
                return None if p is None else p.entry

            def rim_of(scene, around=around):
                p = around(scene)
                return None if p is None else p.rim

            def aim_of(scene, around=around):
                p = around(scene)
                return None if p is None else p.aim

            def expected(scene, again=again, planned=planned, around=around, target=target, memo=plan,
                         previous=previous):
                """The knot this pass was planned to make (without a plan, the knot the recipe wants after it: a
                pass made blind is checked all the same, and a wrong knot is undone and made again; remaking the
                pass before, the knot that pass made)."""
                if again and memo.get("remake"):
                    return previous
                p = around(scene) if again else planned(scene, "pass") or planned(scene, "face")
                if p is None:
                    return target
                if misjudge and not again and not misjudged:
                    misjudged.append(True)
                    return "0_1" if p.knot != "0_1" else "3_1"
                return p.knot

            def replan(scene, side, memo=plan, again=again, target=target, plan_round=plan_round, before=before):
                """After a retrace the rope is not as it was planned on: plan again from where the hand is (a
                second pass keeps its plan, and its check, when no way round the rim types as the knot now; when
                the rope is then as it was before the pass before, that pass came undone, and the next attempt
                makes it again: traced in 7_3 trials, the tail of the first pass came back out during a second
                pass or as the hand went back along a missed path, and every retry then made 5_2 again and was
                undone)."""
                if again:
                    fresh = plan_round(scene)
                    if fresh is not None:
                        memo["around"] = fresh
                        memo["remake"] = False
                    else:  # the attempt made from here (the same way in as the last) remakes the pass before
                        rope = scene.world.rope()
                        memo["remake"] = identify_open(rope, tries=PLAN_CLOSURES, seed=1).name == before
                    return
                p = plan_pass(scene, target, [[scene.hand(side)]], 0.0, tune.rope_approach)
                if p is not None:
                    memo["pass"] = p

            def remade(scene, memo=plan):
                """The attempt made its knot: True if it was the pass before made again (the pass itself is still
                to be made, planned afresh from the rope as it is now)."""
                if not memo.pop("remake", False):
                    return False
                memo.pop("around", None)
                return True

            def route_of(scene, side, again=again, planned=planned):
                if again:
                    return ()
                p = planned(scene, "pass")
                return p.route if p is not None else (above_ring(scene, side), below_ring(scene, side))

            gamma = spec.hand_speed * spec.control_dt
            insert = Insertion(
                f"{name} insert R0 through rope loop", scene, "7", "right", log, end="R0", target=Target.ROPE,
                entry=entry_of, via=route_of,
                descend=0.0 if again else tune.descend,
                approach=tune.rope_approach_again if again else tune.rope_approach, hysteresis=tune.rope_hysteresis,
                rim=tune.rim_again if again else tune.rim, rim_side="away" if again else "hand",
                rim_dir=rim_of if again else None, aim=aim_of if again else None,
                patience=tune.again_patience if again else tune.staging_patience,
                params=InsertionParams(1.0, 1.0, tune.again_speed * gamma) if again else None,
                reach=tune.reach if again else None, follow=tune.reach, follow_patience=tune.follow_patience,
                blocked=tune.blocked_patience if again else None,
                follow_ahead=tune.follow_ahead, base=approach, choose=holder_of("R0", "right"),
                draw=tune.draw, expect=expected, replan=replan, settle=(tune.settle_speed, tune.settle_patience),
                remade=remade if again else None, nudge=nudge.get(name))
            passes.append(insert)
            children = []
            if recipe.twists > 1 and not again:
                children.append(HoldCrossing(f"{name} fixture holds twists", scene, "7", "fixture", log, keep=True,
                                             twists=True, gap=tune.twist_gap))
            if not again:
                children.append(FaceLoop(f"{name} face the loop", scene, "7", "base", log, entry=face_entry,
                                         side=holder_of("R0", "right"), approach=approach,
                                         enabled=lambda: turn_base))
            if again:  # the pinch and the pass afresh after the pass before was made again
                pinch = PinchRim(f"{name} fixture pinches the rim", scene, "7", "fixture", log, rim=rim_of)
                faulted = [UndoPass(f"{name} undo the pass before (fault)", scene, "7", "right", log, passes[-2])] \
                    if undo and len(passes) == 2 else []
                children.append(Recover(f"{name} (remake the pass before if undone)",
                                        _sequence(f"{name} pinch and pass", pinch, *faulted,
                                                  insertion_with_retry(name, insert)),
                                        log, scene, Fallback.REMAKE_PASS, {Condition.REMADE}, tune.remakes))
            else:
                children.append(insertion_with_retry(name, insert))
            steps.append(_sequence(f"{name} pass R0", *children))
        elif step == 8:
            drop_plan: dict = {}

            def clear_route(scene, side, memo=drop_plan):
                """Rf's way out of the ring: down through it (one of :func:`candidate_routes`), out level with
                the route's end until ``drop_clearance`` (horizontally) from the knot, then down to ``lower_to``
                below the ring's centre, where Rf is let go. Of the routes whose last point the other hand
                reaches (it takes Rf there in step 10), the one farthest from the knot (the rope from R0 to the
                crossing): an end swept through the knot's strands would change the knot."""
                if "route" not in memo:
                    rope = scene.world.rope()
                    pair = scene.loop_pair
                    knot = rope[:pair[1] + 1] if pair is not None else rope[:-6]
                    centre = knot_centre(scene)
                    robot, other = scene.robot, OTHER[side]
                    best = None
                    for top, bottom in candidate_routes(scene, side, tune.route_offset, tune.route_directions):
                        away = bottom[:2] - centre[:2]
                        out = bottom.copy()
                        if float(np.linalg.norm(away)) < tune.drop_clearance:
                            if float(np.linalg.norm(away)) < 1e-3:  # right above it: out toward the robot
                                pose = robot.base_pose
                                away = np.array([pose.x, pose.y]) - centre[:2]
                            out[:2] = centre[:2] + tune.drop_clearance * away / float(np.linalg.norm(away))
                        drop = out.copy()
                        drop[2] = scene.ring().plane().centroid[2] - tune.lower_to
                        route = [top, bottom, out, drop]
                        placed = robot.hand_position(other, robot.solve_ik(other, drop, scene.q).q)
                        reached = float(np.linalg.norm(placed - drop)) <= scene.world.spec.grasp_tolerance
                        score = (reached, polyline_distance(np.stack(route), knot))
                        if best is None or score > best[0]:
                            best = (score, route)
                    memo["route"] = best[1]
                return memo["route"]

            release = Release(f"{name} release Rf", scene, "8", "left", log, away=(0.0, 0.0, tune.backoff_up),
                              end="Rf")
            if count[8] == 1:  # first take Rf down out of the ring (later passes find it out already)
                lower = Carry(f"{name} lower Rf out of ring", scene, "8", "left", log, end="Rf",
                              via=(above_ring, *(lambda scene, side, k=k: clear_route(scene, side)[k]
                                                 for k in range(4))),
                              choose=holder_of("Rf", "left"))
                steps.append(_sequence(f"{name} lower and release Rf", lower, release))
            else:
                steps.append(release)
        elif step == 9:
            inserter: dict[str, str] = {}

            def choose_grasp(scene, memo=inserter):
                memo["from"] = scene.holder("R0") or "right"
                return OTHER[memo["from"]]

            steps.append(_sequence(
                f"{name} hand-over R0",
                grasp_for(f"{name} grasp R0", scene, "9", "left", log, target="R0", inset=tune.handover_inset,
                          within=tune.reach_within, core_gap=tune.grasp_inset, patience=tune.grasp_patience,
                          reach=tune.reach, base=approach, detour=True, ride=False, choose=choose_grasp),
                Release(f"{name} release R0", scene, "9", "right", log, away=(0.0, 0.0, tune.backoff_up),
                        choose=lambda scene, memo=inserter: memo["from"])))
        elif step == 10:
            regrip = _sequence(
                f"{name} re-grasp nearer",
                Regrip(f"{name} re-grasp Rf nearer", scene, "10", "right", log, end="Rf", inset=tune.grasp_inset,
                       patience=tune.regrip_patience),
                Regrip(f"{name} re-grasp R0 nearer", scene, "10", "left", log, end="R0", inset=tune.grasp_inset,
                       patience=tune.regrip_patience))
            tighten = Tighten(f"{name} tighten", scene, "10", "both", log, tension=tune.tension,
                              speed=tune.pull_speed, limit=pull_limit or tune.pull_limit, timeout=tune.tighten_timeout)
            retry = py_trees.composites.Selector(f"{name} loose?", memory=True, children=[
                After(f"{name} not loose", log, {Condition.LOOSE}), regrip])
            steps.append(_sequence(
                f"{name} grasp Rf, tighten",
                grasp_for(f"{name} grasp Rf", scene, "10", "right", log, target="Rf", within=tune.reach_within,
                          core_gap=tune.grasp_inset, patience=tune.grasp_patience, reach=tune.reach, base=approach,
                          detour=True, ride=False, choose=free_arm("right")),
                Recover(f"{name} (re-tighten if loose)", _sequence(f"{name} pull", retry, tighten), log, scene,
                        Fallback.RETIGHTEN, {Condition.LOOSE}, tune.retightens)))
        else:
            raise ValueError(f"unknown step {step} in recipe {recipe.knot}")
    sequence = py_trees.composites.Sequence("steps", memory=True, children=steps)
    return py_trees.composites.Parallel(
        "knot " + recipe.knot, policy=py_trees.common.ParallelPolicy.SuccessOnSelected([sequence]),
        children=[approach, sequence])


def render(root: py_trees.behaviour.Behaviour) -> str:
    """The tree as text (with current statuses)."""
    return py_trees.display.unicode_tree(root, show_status=True)


def structure(root: py_trees.behaviour.Behaviour) -> list[tuple[int, str]]:
    """``(depth, name)`` of every node, in display order (the typed form of :func:`render`)."""
    out: list[tuple[int, str]] = []

    def walk(node, depth):
        out.append((depth, node.name))
        for child in node.children:
            walk(child, depth + 1)

    walk(root, 0)
    return out


_NAMES = {status: status.name for status in Status}


class StatusReader:
    """Node name -> status name of every node of a tree, read cheaply every tick (the structure is fixed)."""

    def __init__(self, root: py_trees.behaviour.Behaviour) -> None:
        self.nodes = list(root.iterate())
        self.names = [node.name for node in self.nodes]

    def __call__(self) -> dict[str, str]:
        return dict(zip(self.names, [_NAMES[node.status] for node in self.nodes]))


def statuses(root: py_trees.behaviour.Behaviour) -> dict[str, str]:
    """Node name -> status name, for every node."""
    return StatusReader(root)()
