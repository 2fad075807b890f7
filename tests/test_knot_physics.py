"""The knotting world's physics and the knotting package's parts, without a whole knot."""

import math

import mujoco
import numpy as np
import pytest
from py_trees.common import Status

from robots.knotting.rope import RopeSpec, RopeWorld, WorldSpec, ring_polyline, straighten_rest_shape


def _rod(points, gravity=0.0):
    vs = " ".join(f"{v:.6f}" for v in np.asarray(points).ravel())
    el = " ".join(f"{i} {i + 1}" for i in range(len(points) - 1))
    xml = f"""<mujoco><option timestep="0.002" integrator="discrete" gravity="0 0 {-gravity}"/><worldbody>
      <flexcomp name="r" type="direct" dim="1" radius="0.004" mass="0.02" point="{vs}" element="{el}">
        <edge equality="true"/><elasticity young="3e5" poisson="0.3" damping="0.004"/></flexcomp>
      </worldbody></mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


def _turning(points):
    d = np.diff(points, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.arccos(np.clip(np.sum(d[:-1] * d[1:], axis=1), -1, 1))


def test_a_cord_compiled_bent_is_straight_at_rest():
    """MuJoCo takes a rod's rest curvature from its compiled shape; the world straightens it (a soft cord has no
    memory of the coil it lay in)."""
    t = np.linspace(0.0, 2.0, 12)
    arc = np.stack([0.1 * np.cos(t), 0.1 * np.sin(t), np.zeros_like(t)], axis=1)
    model = _rod(arc)
    start = model.flex_bendingadr[0]
    rest = model.flex_bending[start + 1 + 6::10]
    assert np.all(rest > 0.1)  # compiled bent: MuJoCo's rest curvature 2 tan(phi/2)
    straighten_rest_shape(model)
    assert np.all(model.flex_bending[start + 1 + 6::10] == 0.0)
    data = mujoco.MjData(model)
    before = _turning(data.flexvert_xpos.copy() if data.flexvert_xpos.any() else arc)
    for _ in range(2000):  # no gravity, no contact: the bent rod relaxes toward straight
        mujoco.mj_step(model, data)
    after = _turning(data.flexvert_xpos)
    assert after.mean() < 0.3 * before.mean()


def test_straight_compiled_rods_are_left_alone():
    line = np.stack([np.linspace(0, 0.2, 8), np.zeros(8), np.zeros(8)], axis=1)
    model = _rod(line)
    before = model.flex_bending.copy()
    straighten_rest_shape(model)
    np.testing.assert_array_equal(model.flex_bending, before)


def test_the_coiled_cord_lies_still_in_its_tray():
    from robots.knotting.scene import SceneSpec, initial_rope

    spec, world, rope = SceneSpec(), WorldSpec(), RopeSpec()
    points = initial_rope(spec, world, rope)
    ring = ring_polyline(spec.ring_center, spec.ring_normal, world.ring_radius, world.ring_segments)
    w = RopeWorld.build(points, ring, rope, world, {"left": np.array([0.15, 0.06, 0.55]),
                                                     "right": np.array([0.15, -0.06, 0.55])})
    assert w.physics()["gravity_m_s2"] == [0.0, 0.0, -world.gravity]
    w.step(1500)  # 3 s
    moved = np.linalg.norm(w.rope() - points, axis=1)
    assert moved.max() < 0.02  # it settles against the rim; it does not spring off the table
    assert w.rope()[:, 2].min() > world.table_height  # on the table, not through it
    assert math.isclose(float(np.sum(np.linalg.norm(np.diff(w.rope(), axis=0), axis=1))), w.length, rel_tol=0.02)


def _contacts(points: np.ndarray, world: WorldSpec) -> list:
    """(dist [m], margin in use [m], between the cord and itself?) of each contact of the cord laid along ``points``
    (the ring and the hands out of the way)."""
    ring = ring_polyline((0.155, 0.0, 1.5), (0.0, 0.0, 1.0), world.ring_radius, world.ring_segments)
    w = RopeWorld.build(points, ring, RopeSpec(), world, {"left": np.array([0.0, 0.3, 1.2]),
                                                          "right": np.array([0.0, -0.3, 1.2])})
    mujoco.mj_forward(w.model, w.data)
    return [(float(c.dist), float(c.includemargin), bool(c.flex[0] == c.flex[1] == 0))
            for c in w.data.contact[:w.data.ncon]]


def _hairpin(gap: float) -> np.ndarray:
    """A cord folded in the air into two parallel legs ``gap`` [m] apart, surface to surface."""
    rope = RopeSpec()
    x = np.arange(6) * rope.spacing
    return np.vstack([np.stack([x, np.zeros(6), np.full(6, 0.8)], axis=1),
                      np.stack([x[::-1], np.full(6, 2 * rope.radius + gap), np.full(6, 0.8)], axis=1)])


def test_mujoco_gives_the_cord_s_own_strands_no_contact_margin():
    """What the README says of the contacts: the margin acts against the table, but MuJoCo (4.2.0) gives a flex's
    contacts with itself none: they start only once the capsules overlap. If this fails, MuJoCo has changed
    that, and the README's account of the rope's self-distance (and perhaps the contact tuning) is out of date."""
    world, rope = WorldSpec(), RopeSpec()
    apart = 0.5 * world.margin  # within the margin
    cx, cy = world.table_center
    flat = np.stack([cx - 0.04 + np.arange(6) * rope.spacing, np.full(6, cy),
                     np.full(6, world.table_height + rope.radius + apart)], axis=1)
    on_table = _contacts(flat, world)
    assert on_table and all(abs(d - apart) < 1e-4 and m == pytest.approx(world.margin) and not own
                            for d, m, own in on_table)
    assert _contacts(_hairpin(apart), world) == []  # as near, but between the cord's own strands: no contact
    overlapping = _contacts(_hairpin(-0.2e-3), world)
    assert overlapping and all(own and d == pytest.approx(-0.2e-3, abs=1e-5) and m == 0.0
                               for d, m, own in overlapping)


def test_the_rope_parameters_are_those_of_a_soft_cord():
    r = RopeSpec()
    assert 0.03 <= r.linear_density <= 0.05  # kg/m, an 8 mm cotton cord
    assert 0.03 <= r.bending_length() <= 0.1  # m: droops within centimetres
    assert r.twisting_stiffness < r.bending_stiffness


def test_the_insertion_controller_grows_its_buffers_instead_of_allocating_max_steps():
    import field

    controller = field.InsertionController(field.InsertionParams(1.0, 1.0, 0.001), max_steps=None)
    assert len(controller._path) < 100  # no 10**9-step buffers (private: the allocation is the point)
    loop = field.Loop(ring_polyline((0, 0, 0), (0, 0, 1), 0.05))
    x = np.array([0.0, 0.0, -0.12])
    steps = 0
    while (ref := controller.step(x, loop)) is not None:
        x, steps = ref, steps + 1
    assert controller.stop_reason is field.StopReason.FIELD_PEAK and steps > 64  # grew past its first buffer
    assert len(controller._path) < 4 * steps
    limited = field.InsertionController(field.InsertionParams(1.0, 1.0, 0.002), max_steps=10)
    x = np.array([0.0, 0.0, -0.08])
    while (ref := limited.step(x, loop)) is not None:
        x = ref
    assert limited.stop_reason is field.StopReason.MAX_STEPS


def test_one_stall_rule():
    from robots.knotting.actions import Stall

    stall = Stall(patience=0.1, min_progress=0.001)
    assert not any(stall.update(gap, 0.02) for gap in (0.05, 0.04, 0.03, 0.02))  # getting closer
    assert [stall.update(0.02, 0.02) for _ in range(6)][-1]  # no progress for > 0.1 s


def test_an_interrupted_action_cleans_up_in_terminate():
    from robots import load_nao
    from robots.knotting.actions import Tighten
    from robots.knotting.events import EventLog
    from robots.knotting.scene import KnotScene

    scene = KnotScene.create(robot=load_nao())
    log = EventLog.empty()
    action = Tighten("tighten", scene, "10", "both", log)
    action.tick_once()  # both hands are open: it fails at once, and cleans up
    assert action.status == Status.FAILURE and scene.active is None
    scene.world.set_hand("left", scene.world.rope()[0], 0.0)
    scene.world.grasp("left", 0)
    scene.world.set_hand("right", scene.world.rope()[-1], 0.0)
    scene.world.grasp("right", scene.world.vertices - 1)
    action.tick_once()
    assert action.status == Status.RUNNING and scene.active is not None and scene.active.action == "tighten"
    action.phase = "spread"  # as after the fixture let go: the hands are rigid while the force is the criterion
    action.origin = {s: scene.hand(s) for s in ("left", "right")}
    scene.rigid.update(("left", "right"))
    action.stop(Status.INVALID)  # a parent interrupts it
    assert scene.rigid == set() and scene.active is None


def test_two_point_closures_agree_with_topoly_on_a_tight_trefoil():
    topoly = pytest.importorskip("topoly")
    from robots.knotting.identify import identify_open

    t = np.linspace(0.0, 2 * np.pi, 90, endpoint=False)
    core = np.stack([np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t), -np.sin(3 * t)], axis=1)
    cut = int(np.argmax(core[:, 2]))  # open the trefoil at its top and pull both tails straight up, far
    open_core = np.roll(core, -cut - 1, axis=0)
    top = open_core[[0, -1]]
    tails = [top[0] + np.linspace(6, 0, 20)[:, None] * [0, 0, 1], top[1] + np.linspace(0, 6, 20)[:, None] * [0, 0, 1]]
    rope = np.vstack([tails[0][:-1], open_core, tails[1][1:]])
    ours = identify_open(rope, seed=3)
    theirs = topoly.alexander(rope.tolist(), closure=topoly.Closure.TWO_POINTS, tries=200, max_cross=40)
    dominant = max(theirs.items(), key=lambda kv: kv[1])
    assert ours.name == dominant[0] == "3_1"
    assert ours.certainty >= 0.8 and dominant[1] >= 0.8
    assert abs(ours.certainty - dominant[1]) < 0.15


def test_the_hand_aims_at_the_centroid_where_it_fits_and_else_at_the_opening():
    from field import Loop
    from robots.knotting.actions import pass_point
    from tests.shapes import teardrop

    # a teardrop hanging from its crossing (bulb radius 3 cm, a 12 cm neck), standing in the xz plane
    loop = Loop(teardrop()[:, [0, 2, 1]])
    room = loop.room(loop.centroid)
    assert 0.02 < room < loop.opening().clearance - 0.005
    np.testing.assert_allclose(pass_point(loop, room - 1e-3), loop.centroid)  # the hand fits at the centroid
    aimed = pass_point(loop, room + 1e-3)  # it does not: the bulb's centre
    np.testing.assert_allclose(aimed, loop.opening().point)
    assert np.linalg.norm(aimed - np.zeros(3)) < 0.005


def test_a_retrace_backs_straight_off_a_loop_it_did_not_go_through_and_else_goes_back_along_its_path():
    """A loop can slide ahead of the hand: the hand ends on the side it came from, and the path it recorded now
    runs through the loop where it has moved. Going back along it would take the end through the loop."""
    from robots import load_nao
    from robots.knotting.actions import Insertion, Retrace
    from robots.knotting.events import EventLog
    from robots.knotting.scene import KnotScene

    scene = KnotScene.create(robot=load_nao())
    log = EventLog.empty()
    insertion = Insertion("insert", scene, "3", "right", log, approach=0.04)
    plane = scene.ring().plane()
    insertion.entry = plane.normal
    c, n, u = plane.centroid, plane.normal, plane.axis1
    path = np.array([c + 0.04 * n, c + 0.02 * n, c - 0.005 * n, c - 0.01 * n])

    def way_back(hand):
        scene.world.set_hand("right", hand, 0.0)
        insertion.failed_path = path
        retrace = Retrace("retrace", scene, "3", "right", log, insertion)
        retrace.start()
        assert insertion.retraced and insertion.failed_path is None
        return np.array(retrace.points)

    entry_side = c + 0.01 * n + 0.01 * u
    np.testing.assert_allclose(way_back(entry_side), [entry_side + 0.03 * n], atol=1e-12)
    far_side = c - 0.01 * n
    back = way_back(far_side)
    np.testing.assert_allclose(back[0], path[-1])
    np.testing.assert_allclose(back[-1], path[0])

    # the hand that made the attempt retraces, and the records say so (7_3's second pass: built for the right
    # arm, made by the left after the hand-over); the retrace's record named the right arm before
    insertion.side = "left"
    scene.world.set_hand("left", far_side, 0.0)
    insertion.failed_path = path
    retrace = Retrace("retrace", scene, "7", "right", log, insertion)
    retrace.initialise()
    assert retrace.side == "left" and scene.active.arm == "left"
    retrace.points = [scene.hand("left")]  # already there: it finishes this tick
    assert retrace.run() == Status.SUCCESS and log.steps[-1].arm == "left"


def test_a_retry_waits_for_the_loop_to_come_to_rest_before_it_plans_again():
    from field import Loop
    from robots import load_nao
    from robots.knotting.actions import Insertion
    from robots.knotting.events import EventLog
    from robots.knotting.scene import KnotScene

    scene = KnotScene.create(robot=load_nao())
    replans = []
    insertion = Insertion("insert", scene, "7", "right", EventLog.empty(), settle=(0.01, 1.0),
                          replan=lambda scene, side: replans.append(side))
    insertion.retraced = True
    insertion.start()
    assert insertion.settling and replans == []  # no plan yet: the loop is still swinging
    ring = scene.ring().vertices
    dt = insertion.dt
    ticks = int(0.5 / dt)
    assert not any(insertion.at_rest(Loop(ring + (0.0, 0.0, 0.02 * dt * k))) for k in range(ticks))  # 2 cm/s
    assert insertion.at_rest(Loop(ring + (0.0, 0.0, 0.02 * dt * (ticks - 1) + 0.005 * dt)))  # then 5 mm/s
    insertion.start()
    assert all(insertion.at_rest(Loop(ring + (0.0, 0.0, 0.02 * dt * k))) is (k * dt >= 1.0 - 1e-9)
               for k in range(1, int(1.2 / dt)))  # never at rest: it waits 1 s at most
    insertion.retraced = True
    insertion.settle = None
    insertion.start()
    assert not insertion.settling and replans == ["right"]  # without settle: planned at once


def test_a_second_pass_has_the_fixture_also_pinch_the_loop_s_rim_where_the_end_goes_round():
    """7_3's second pass: R0 goes round the rim of a loop it is already through; a free rim is dragged along."""
    from robots import load_nao
    from robots.knotting.actions import PinchRim
    from robots.knotting.events import Condition, EventLog
    from robots.knotting.scene import KnotScene

    scene = KnotScene.create(robot=load_nao())
    log = EventLog.empty()
    world = scene.world
    crossing = [5, 6, 7, 20, 21, 22]
    scene.loop_pair = (6, 21)
    world.clamp(crossing, "crossing")
    rope = world.rope()
    centroid = rope[6:22].mean(axis=0)
    inner = np.arange(8, 20)
    direction = rope[12] - centroid
    direction /= np.linalg.norm(direction)
    farthest = int(inner[np.argmax((rope[inner] - centroid) @ direction)])

    def pinch(rim):
        action = PinchRim("pinch", scene, "7", "fixture", log, rim=rim)
        action.tick_once()
        assert action.status == Status.SUCCESS
        return log.steps[-1]

    assert pinch(lambda s: None).condition is Condition.HOLD_KEPT and world.clamped == crossing  # no plan
    record = pinch(lambda s: direction)
    assert record.condition is Condition.RIM_HELD and record.detail == f"vertex {farthest}"
    assert world.clamped == sorted(crossing + [farthest])  # the crossing stays held
    event = world.fixture_events[-1]
    assert event.vertices == tuple(sorted(crossing + [farthest])) and event.reason == "crossing and the loop's rim"


def _ring(radius: float = 0.04, count: int = 16) -> np.ndarray:
    t = np.linspace(0.0, 2 * np.pi, count, endpoint=False)
    return np.stack([radius * np.cos(t), radius * np.sin(t), np.zeros_like(t)], axis=1)


def test_a_loop_point_moves_with_the_loop():
    from field import Loop
    from robots.knotting.actions import LoopPoint

    rope = np.vstack([np.zeros((3, 3)) + (0.0, -0.1, 0.0), _ring(), np.zeros((3, 3)) + (0.0, 0.1, 0.0)])
    point = LoopPoint(3, 7, 0.3, -0.2)  # c + 0.3 (rope[3] - c) - 0.2 (rope[7] - c), c the loop's centroid
    loop = Loop(rope[3:19])
    np.testing.assert_allclose(point.at(rope, loop), 0.3 * rope[3] - 0.2 * rope[7], atol=1e-12)
    angle = 1.1  # the loop turns about x and moves: the point stays where it was on it
    cos, sin = math.cos(angle), math.sin(angle)
    turn = np.array([[1.0, 0.0, 0.0], [0.0, cos, -sin], [0.0, sin, cos]])
    moved = rope @ turn.T + (0.01, 0.02, 0.03)
    np.testing.assert_allclose(point.at(moved, Loop(moved[3:19])), (0.3 * rope[3] - 0.2 * rope[7]) @ turn.T
                               + (0.01, 0.02, 0.03), atol=1e-12)


def test_a_second_pass_aims_well_inside_the_part_of_the_loop_that_makes_the_knot():
    """The look-ahead types a grid of the loop's disk and aims where every strand and every point that would
    make another knot is farthest: here a curve that is a trefoil when the hand goes through at x > 5 mm and an
    unknot elsewhere (real typing by random closures)."""
    from field import Loop
    from robots import load_nao
    from robots.knotting.actions import AIM_GRID, _robust_aim
    from robots.knotting.identify import identify_open
    from robots.knotting.scene import KnotScene

    t = np.linspace(0.0, 2 * np.pi, 60, endpoint=False)
    knot = np.stack([np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t), -np.sin(3 * t)], axis=1)
    knot = np.roll(knot, -int(np.argmax(np.hypot(knot[:, 0], knot[:, 1]))), axis=0)  # cut at a lobe's tip ...
    out = knot[0] / np.linalg.norm(knot[0])  # ... and both ends drawn far out from there
    trefoil = 0.02 * np.vstack([knot[0] + 10 * out + (0, 0, 1), knot[1:-1], knot[-1] + 10 * out - (0, 0, 1)])
    circle = 0.05 * np.stack([np.cos(t[5:]), np.sin(t[5:]), np.zeros(len(t) - 5)], axis=1)
    assert identify_open(trefoil, tries=60, seed=1).name == "3_1"
    assert identify_open(circle, tries=60, seed=1).name == "0_1"
    scene = KnotScene.create(robot=load_nao())
    scene.loop_pair = (3, 18)
    rope = np.vstack([np.zeros((3, 3)), _ring(0.025), np.zeros((3, 3))])
    loop = Loop(rope[3:19])
    typed = []

    def curve_through(point):
        typed.append(point)
        return trefoil if point[0] > 0.005 else circle

    normal, rim = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    aim = _robust_aim(scene, loop, normal, rim, "3_1", curve_through, 20)
    assert len(typed) > 20 and all(np.hypot(*p[:2]) < 0.025 for p in typed)  # a grid inside the loop
    x = aim.at(rope, loop)
    assert x[0] > 0.005 + AIM_GRID  # well inside the part that makes the trefoil ...
    assert 0.025 - np.hypot(*x[:2]) > AIM_GRID  # ... and off the loop's strands
    assert _robust_aim(scene, loop, normal, rim, "4_1", curve_through, 20) is None  # nowhere makes a figure-eight


def test_a_second_pass_that_wanders_off_round_the_outside_of_the_loop_has_missed_it():
    """Traced in a 7_3 trial: the hand followed a field line round the outside of the loop, never crossed its
    plane and waited out the timeout, which is not retried. Round the rim, 2 loop radii off is a miss, and the
    retry stages again from where the hand is (nothing to undo); a first pass keeps the plane-crossing test."""
    from robots import load_nao
    from robots.knotting.actions import WANDERED, Insertion, Retrace
    from robots.knotting.events import EventLog
    from robots.knotting.scene import KnotScene

    scene = KnotScene.create(robot=load_nao())
    log = EventLog.empty()
    loop = scene.ring()
    plane = loop.plane()
    radius = float(np.max(np.linalg.norm(loop.vertices - plane.centroid, axis=1)))
    beside = plane.centroid + 0.01 * plane.normal + 1.1 * WANDERED * radius * plane.axis1  # off, never crossing
    near = plane.centroid + 0.01 * plane.normal + 0.9 * WANDERED * radius * plane.axis1
    for rim_dir, missed in ((lambda s: plane.axis1, True), (None, False)):
        insertion = Insertion("insert", scene, "7", "right", log, end="Rf", rim_dir=rim_dir)
        insertion.start()
        insertion.entry = plane.normal
        assert not insertion._missed(loop, near)
        assert insertion._missed(loop, beside) is missed
    scene.world.set_hand("right", beside, 0.0)
    insertion.rim_dir = lambda s: plane.axis1
    insertion.failed_path = np.array([plane.centroid + 0.03 * plane.normal, beside])
    retrace = Retrace("retrace", scene, "7", "right", log, insertion)
    retrace.start()
    assert retrace.points == [] and not insertion.retraced  # the next attempt stages again


def test_a_second_pass_keeps_its_rim_waypoint_while_the_base_walks_to_where_the_pass_was_planned_from():
    """Traced in 7_3 trials: the base was still walking to where the second pass was planned from when the hand
    stalled at a rim waypoint out of reach from the base on its way; the hand gave it up after the patience, cut
    through the loop's disk for the start point and undid the first pass. Round the rim the patience runs only
    once the base stands where it was sent; a first pass gives a waypoint up after the patience all the same."""
    from robots import BasePose, load_nao
    from robots.knotting.actions import Insertion
    from robots.knotting.events import EventLog
    from robots.knotting.scene import KnotScene

    scene = KnotScene.create(robot=load_nao())
    loop = scene.ring()
    plane = loop.plane()
    stuck = plane.centroid - 0.03 * plane.normal + 0.06 * plane.axis1  # far side, making no headway
    pose = scene.robot.base_pose
    walk_to = np.array([pose.x - 0.3 * np.cos(pose.yaw), pose.y - 0.3 * np.sin(pose.yaw), pose.yaw])  # back off
    ticks = int(round(0.45 / scene.spec.control_dt))  # 0.45 s: beyond the patience (0.3 s), short of twice it

    def stalled_at_rim(rim_dir):
        insertion = Insertion("insert", scene, "7", "left", EventLog.empty(), end="R0", rim_dir=rim_dir,
                              patience=0.3)
        insertion.start()
        insertion.entry, insertion.side_dir, insertion.route = plane.normal, plane.axis1, []
        insertion.detour = [(0.08, -0.03), (0.08, 0.03)]  # round the rim: the far side, then the entry side
        scene.base_ref = walk_to.copy()
        insertion.base_goal = walk_to.copy()
        for _ in range(ticks):
            insertion._stage(loop, stuck)
        return insertion

    assert len(stalled_at_rim(None).detour) == 1  # a first pass: given up after the patience
    assert not scene.base_settled()
    second = stalled_at_rim(lambda s: plane.axis1)
    assert len(second.detour) == 2  # kept: the base is still on its way
    scene.robot.base_pose = BasePose(*map(float, walk_to))
    assert scene.base_settled()
    for _ in range(ticks):
        second._stage(loop, stuck)
    assert len(second.detour) == 1  # the base stands where it was sent: out of reach still, given up


def test_a_second_pass_held_at_the_loop_s_middle_is_retried_once_blocked_and_its_retrace_stops_where_held():
    """Traced in 7_3 trials: a second pass's hand at the loop's middle, on its reference, pressed on the cord of the
    first pass and made no headway for 14-15 s until the 20 s timeout, which the tree does not retry (in one the
    base, stepping along, walked 1.4 m off). With ``blocked`` [s] such a field phase fails as blocked, which the
    tree retries, and its retrace stops where the cord holds the hand; a pass without it (every first pass) runs
    on, and so does its retrace."""
    from robots import load_nao
    from robots.knotting.actions import Insertion, Recover, Retrace
    from robots.knotting.events import Condition, EventLog, Fallback
    from robots.knotting.recipes import recipe
    from robots.knotting.scene import KnotScene
    from robots.knotting.tree import build_tree

    scene = KnotScene.create(robot=load_nao())
    world = scene.world
    rf = world.vertices - 1
    world.set_hand("right", world.rope()[rf], 0.0)
    world.grasp("right", rf)
    plane = scene.ring().plane()
    world.set_hand("right", plane.centroid + 0.005 * plane.normal, 0.0)  # at the middle, never getting through
    ticks = int(round(1.2 / scene.spec.control_dt))  # 1.2 s: beyond a patience of 1 s

    def pressed(blocked):
        """How the pass ends and after how many ticks (None: still running after 1.2 s)."""
        log = EventLog.empty()
        insertion = Insertion("insert", scene, "7", "right", log, receiver=False, blocked=blocked)
        insertion.start()
        for tick in range(ticks):
            status = insertion.run()
            if status != Status.RUNNING:
                return status, tick, insertion, log
        return None, ticks, insertion, log

    status, tick, insertion, log = pressed(1.0)
    assert status == Status.FAILURE and log.steps[-1].condition is Condition.BLOCKED
    assert tick * scene.spec.control_dt == pytest.approx(1.0, abs=0.05)
    assert insertion.failed_path is not None  # for the retrace
    assert pressed(None)[0] is None

    # its retrace: held by the cord on the far side, the hand stops after the patience instead of being given each
    # of its 68 waypoints back in turn (0.3 s each: the 20 s timeout, traced in a 7_3 trial)
    far = plane.centroid - 0.03 * plane.normal
    world.set_hand("right", far, 0.0)
    path = np.linspace(plane.centroid + 0.03 * plane.normal, far, 200)

    def held_back(blocked):
        log = EventLog.empty()
        insertion = Insertion("insert", scene, "7", "right", log, receiver=False, blocked=blocked)
        insertion.start()
        insertion.failed_path = path
        retrace = Retrace("retrace", scene, "7", "right", log, insertion)
        retrace.start()
        assert len(retrace.points) == 68
        for tick in range(ticks):
            if retrace.run() != Status.RUNNING:
                return tick, log.steps[-1]
        return None, None

    tick, record = held_back(1.0)
    assert tick * scene.spec.control_dt == pytest.approx(1.0, abs=0.05)
    assert record.condition is Condition.TRAJECTORY_DONE and record.detail == "stopped 60 mm short"
    assert held_back(None) == (None, None)

    tune = recipe("7_3").tuning
    root = build_tree(recipe("7_3"), KnotScene.create(robot=load_nao()), EventLog.empty())
    passes = [node for node in root.iterate() if isinstance(node, Insertion) and node.step == "7"]
    assert [node.blocked for node in passes] == [None, tune.blocked_patience]
    retried = {node.kind: node for node in root.iterate() if isinstance(node, Recover) and passes[1] in node.iterate()}
    assert set(retried) == {Fallback.RETRY_INSERTION, Fallback.REMAKE_PASS}  # (the remake: its own test)
    assert Condition.BLOCKED in retried[Fallback.RETRY_INSERTION].conditions
    assert retried[Fallback.REMAKE_PASS].conditions == {Condition.REMADE}


def test_a_pass_without_a_plan_is_checked_against_the_knot_the_recipe_wants_after_it():
    """With no rope loop to plan on (no way through types as the knot), a pass is made blind; its check then
    expects the recipe's stage, so a wrong knot is undone and made again (traced in a 7_3 trial: a second pass with
    no way round the rim made 3_1 unchecked, and the run failed only at the final identification)."""
    from robots import load_nao
    from robots.knotting.actions import Insertion
    from robots.knotting.events import EventLog
    from robots.knotting.recipes import recipe
    from robots.knotting.scene import KnotScene
    from robots.knotting.tree import build_tree

    robot = load_nao()
    for knot, wanted in (("3_1", ["3_1"]), ("7_3", ["5_2", "7_3"])):
        scene = KnotScene.create(robot=robot)
        assert scene.loop_pair is None  # the cord lies in its tray: there is no loop to plan a pass through
        root = build_tree(recipe(knot), scene, EventLog.empty())
        passes = [node for node in root.iterate() if isinstance(node, Insertion) and node.step == "7"]
        assert [node.expect(scene) for node in passes] == wanted


def test_every_grasp_gives_up_after_its_recipes_grasp_timeout():
    """In 6 of 160 randomised 7_3 trials step 10's grasp of Rf timed out at 20 s (the base, stepping only as far
    as R0's hand keeps its hold, walks round the table for it); given the time they closed after 20.2-25.8 s.
    7_3's recipe gives every grasp 45 s; the other knots keep 20 s. No grasp of the tree keeps a timeout of its own."""
    from robots import load_nao
    from robots.knotting.actions import Grasp
    from robots.knotting.events import EventLog
    from robots.knotting.recipes import recipe
    from robots.knotting.scene import KnotScene
    from robots.knotting.tree import build_tree

    robot = load_nao()
    assert recipe("7_3").tuning.grasp_timeout >= 25.8 > recipe("3_1").tuning.grasp_timeout
    for knot in ("3_1", "7_3"):
        root = build_tree(recipe(knot), KnotScene.create(robot=robot), EventLog.empty())
        grasps = [node for node in root.iterate() if isinstance(node, Grasp)]
        assert {node.step for node in grasps} == {"2", "4", "5", "9", "10"}
        assert {node.timeout for node in grasps} == {recipe(knot).tuning.grasp_timeout}, knot
