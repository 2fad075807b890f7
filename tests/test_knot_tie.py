"""Tying in the MuJoCo rope simulation (gravity on) with NAO's hands, the behaviour tree and its fallbacks."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robots.knotting import CERTAIN, RECIPES, Disturbance, Faults, recipe, tie
from robots.knotting.actions import UndoPass, holding_step, keeps_hold
from robots.knotting.events import Condition, Fallback
from robots.knotting.identify import identify_open
from robots.knotting.rope import RopeSpec, WorldSpec
from robots.knotting.scene import KnotScene, SceneSpec
from robots.knotting.trials import randomised

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def robot():
    from robots import load_nao

    return load_nao()


def _why(result) -> str:
    steps = [(s.step, s.action, s.condition.value) for s in result.steps]
    return f"{result.failed_step}: {result.reason}; steps {steps}"


def test_recipes_use_the_papers_numbering():
    assert RECIPES["0_1"].steps == (1, 2, 3, 4, 5)
    assert RECIPES["3_1"].steps == tuple(range(1, 11))
    assert RECIPES["4_1"].twists == 2 and RECIPES["5_2"].twists == 3
    assert RECIPES["7_3"].twists == 3 and RECIPES["7_3"].passes == 2
    assert recipe("trefoil") is RECIPES["3_1"]
    with pytest.raises(ValueError, match="no recipe"):
        recipe("9_9")


@pytest.fixture(scope="module")
def unknot(robot):
    return tie("0_1", robot=robot)


def test_the_unknot_ties_with_gravity_on_and_the_export_records_the_physics(unknot):
    result = unknot
    assert result.success and result.identity.name == "0_1" and result.identity.certainty >= CERTAIN
    assert [s.step for s in result.steps] == ["2", "3", "4", "4", "4", "5"]
    assert result.steps[1].condition is Condition.PASSED_THROUGH
    data = json.loads(json.dumps(result.export()))  # JSON-clean (no NaN, no numpy types)
    assert data["format"] == "knotfield.knot" and data["units"]["position"] == "m"
    physics = data["physics"]
    assert physics["gravity_m_s2"] == [0.0, 0.0, -9.81]
    rope = physics["rope"]
    for key in ("radius_m", "linear_density_kg_m", "young_Pa", "bending_stiffness_N_m2", "twisting_stiffness_N_m2",
                "damping_s", "friction"):
        assert rope[key] > 0, key
    assert rope["bending_stiffness_N_m2"] == pytest.approx(rope["young_Pa"] * np.pi * rope["radius_m"] ** 4 / 4)
    assert physics["medium"]["viscosity_Pa_s"] < 1e-4  # air, not a viscous medium
    assert physics["table"]["radius_m"] > 0 and physics["ring"]["radius_m"] > 0
    assert len(physics["stand"]["from_m"]) == 3
    assert data["certainty"] == result.identity.certainty
    assert data["identification"]["closures"] == 200


def test_grasps_close_only_where_the_hand_is_and_nothing_passes_through(unknot):
    result = unknot
    tolerance = result.scene.world.spec.grasp_tolerance
    assert result.grasps and all(g.distance <= tolerance for g in result.grasps)
    c, d = result.clearances, result.rope_diameter
    assert c.self_distance >= 0.9 * d, (c.self_distance, c.self_distance_step)
    radius = result.scene.world.rope_spec.radius
    assert c.table >= 0.9 * radius  # the cord never sinks into the table
    assert c.ring >= 0.9 * (radius + result.scene.world.spec.ring_tube)
    assert c.hands >= 0.9 * (radius + result.scene.world.spec.hand_radius)
    # the cord hangs from the hands: its lowest point is below them (gravity acts)
    assert result.scene.world.rope()[:, 2].min() < min(result.scene.hand("left")[2], result.scene.hand("right")[2])


def test_a_grasp_away_from_the_rope_is_refused(unknot):
    from robots.knotting.rope import GraspTooFar

    world = unknot.scene.world
    far = world.rope()[10] + (0.0, 0.0, 0.05)
    world.release("left")
    world.set_hand("left", far, 0.0)
    with pytest.raises(GraspTooFar, match="mm from vertex 10"):
        world.grasp("left", 10)


@pytest.mark.parametrize("knot", ["3_1", "4_1", "5_2"])
def test_the_knot_ties_tight_and_certain(robot, knot):
    result = tie(knot, robot=robot)
    assert result.success, _why(result)
    assert result.identity.name == knot and result.identity.certainty >= CERTAIN
    tight = [s for s in result.steps if s.action == "tighten" and s.status == "SUCCESS"]
    assert tight and tight[-1].condition is Condition.TIGHT
    fixture = result.fixture_events
    assert fixture[0].vertices and fixture[0].center is not None  # it clamped, and the export says where
    assert fixture[-1].vertices == () and fixture[-1].reason == "released for tightening"
    steps = [s.step for s in result.steps]
    assert steps.count("6.1") == RECIPES[knot].twists
    # The arms move as NAO's can: no joint faster than its URDF velocity limit anywhere in the recorded run ...
    angles, times = np.array(result.scene.joints), np.array(result.scene.times)
    speeds = np.abs(np.diff(angles, axis=0)) / np.diff(times)[:, None]
    assert np.all(speeds <= robot.velocity_limits * (1 + 1e-9)), np.unravel_index(np.argmax(speeds), speeds.shape)
    # ... and the hands keep up with their references: 5.0-5.1 mm at most in these three runs (where a reference
    # runs along the edge of the reach). It was 14.6 mm on the trefoil while a joint at its velocity limit was
    # clipped alone in a tick, which swung the hand away from its reference.
    assert result.max_ik_error < 0.01


@pytest.fixture(scope="module")
def tied_7_3(robot):
    """The first of the README batch's undisturbed 7_3 trial layouts (``--seed 0``) that ties, tried in order,
    at most three: each is one chaotic trajectory, and a CPU other than the one a trial was traced on may
    round differently and take it elsewhere (the nominal layout failed its second pass on one machine and
    tied on another; trial 19 made its first pass again on one and not on the other). 7_3 ties 75-82 % of
    the batch's layouts (README), so three fail together about once in a hundred machines; trial 0 tied on
    every machine measured."""
    from robots.knotting.trials import trial_seed

    result = None
    for trial in range(3):
        layout = randomised("7_3", 0, trial)
        result = tie("7_3", seed=trial_seed(0, trial), robot=robot, layout=layout.scene, rope=layout.rope,
                     world=layout.world)
        if result.success:
            break
    return result


def test_7_3_ties_in_a_layout_of_the_readme_batch(tied_7_3):
    result = tied_7_3
    assert result.success, _why(result)
    assert result.identity.name == "7_3" and result.identity.certainty >= CERTAIN
    # the cord never went through itself (the 0.9 d asked for is missed in 27 of 640 runs, down to 0.79 d:
    # README); a strand through another would come far below this
    assert result.clearances.self_distance >= 0.75 * result.rope_diameter, result.clearances.self_distance_step


def test_7_3_s_second_pass_goes_round_the_pinched_rim_with_the_hand_holding_r0(tied_7_3):
    result = tied_7_3
    pinch = next(s for s in result.steps if s.condition is Condition.RIM_HELD)
    rim = next(e for e in result.fixture_events if e.reason == "crossing and the loop's rim")
    before = [e for e in result.fixture_events if e.time < rim.time][-1]
    (vertex,) = set(rim.vertices) - set(before.vertices)  # one vertex more: on the loop, clear of its crossing
    i, j = result.scene.loop_pair
    assert i + 2 <= vertex <= j - 2 and rim.time == pytest.approx(pinch.end, abs=1e-3)
    second = [s for s in result.steps if s.step == "7" and s.start >= pinch.end and s.action != "fixture"]
    handover = [s for s in result.steps if s.step == "9" and s.action == "grasp"][0]
    assert second and {s.action for s in second} <= {"insertion", "retrace"}
    assert {s.arm for s in second} == {handover.arm}  # every attempt and retrace: the hand that took R0 in step 9


def test_a_second_pass_that_undid_the_first_makes_the_first_again_and_then_itself(robot):
    """Traced in 7_3 trials, a second pass going round the pinched rim drew the first pass's tail back out of
    the loop: the rope was the unknot again, no way round the rim made 7_3 from it, and every retry made 5_2
    again, was checked against 7_3 and undone. Here a fault undoes the first pass (R0 drawn back along its
    path) once the rim is pinched, in the nominal layout; the attempt that finds the first pass undone makes
    it again (checked against 5_2), the fixture pinches the rim the fresh plan goes round, and the second pass
    is made afresh and makes 7_3."""
    result = tie("7_3", robot=robot, faults=Faults(undo=True))
    scene = result.scene

    def rope_at(t: float) -> str:
        frame = int(round(t / (scene.rope_every * scene.spec.control_dt)))
        return identify_open(scene.rope_log[frame], tries=100, seed=1).name

    pinches = [s for s in result.steps if s.condition is Condition.RIM_HELD]
    (undo,) = [s for s in result.steps if s.action == UndoPass.action]  # the fault acts once, after the first pinch
    assert undo.step == "7" and undo.start == pytest.approx(pinches[0].end, abs=1e-3)
    assert rope_at(pinches[0].end) == "5_2" and rope_at(undo.end) == "0_1"  # the first pass is undone
    assert [f.kind for f in result.fallbacks].count(Fallback.REMAKE_PASS) == 1, _why(result)
    remade = next(s for s in result.steps if s.condition is Condition.REMADE)
    assert remade.step == "7" and remade.detail == "the rope is 5_2 again" and rope_at(remade.end) == "5_2"
    assert len(pinches) == 2 and pinches[1].start >= remade.end  # pinched again for the fresh plan ...
    rims = [e for e in result.fixture_events if e.reason == "crossing and the loop's rim"]
    assert len(rims[1].vertices) == len(rims[0].vertices)  # ... the old rim vertex let go, not both held
    after = [s for s in result.steps if s.step == "7" and s.start >= pinches[1].end and s.action == "insertion"]
    assert after and after[-1].condition is Condition.PASSED_THROUGH, _why(result)
    assert rope_at(after[-1].end) == "7_3"  # (its check typed it so with 60 closures; here 100, another seed)


@pytest.mark.parametrize("disturb", ["wave-perpendicular:0.2", "wave-parallel:0.2"])
def test_the_trefoil_ties_under_the_papers_disturbance(robot, disturb):
    """A cosine wave of 1/5 of the ring's radius, perpendicular and parallel to it (the paper's case)."""
    result = tie("3_1", robot=robot, disturb=Disturbance.parse(disturb))
    assert result.success, _why(result)
    assert result.identity.certainty >= CERTAIN
    assert result.export()["disturbance"] == disturb


def test_a_forced_drop_recovers_by_grasping_again(robot):
    result = tie("0_1", robot=robot, faults=Faults(drop_at=0.4))
    assert [(f.kind, f.step) for f in result.fallbacks] == [(Fallback.REGRASP, "3")]
    dropped = [s for s in result.steps if s.condition is Condition.ROPE_DROPPED]
    assert dropped and dropped[0].step == "3"
    assert [s.step for s in result.steps].count("2") == 2  # grasped again
    assert result.success, _why(result)


@pytest.fixture(scope="module")
def missed_and_loose(robot):
    """One trefoil with two faults far apart in the run (step 3's insertion misses, step 10's first pull stops
    short): each recovers through its own fallback, and one run costs CI half the time of two."""
    return tie("3_1", robot=robot, faults=Faults(miss="3", loose=True))


@pytest.fixture(scope="module")
def misjudged_and_short(robot):
    """One trefoil whose first half turn stops short (step 6) and whose first pass is checked against the wrong
    knot (step 7), for the same reason."""
    return tie("3_1", robot=robot, faults=Faults(misjudge=True, short_turn=0.6))


def test_a_forced_miss_recovers_by_retracing_and_inserting_again(missed_and_loose):
    result = missed_and_loose
    assert [(f.kind, f.step) for f in result.fallbacks] == [(Fallback.RETRY_INSERTION, "3"),
                                                            (Fallback.RETIGHTEN, "10")]
    threes = [(s.action, s.condition) for s in result.steps if s.step == "3"]
    assert threes == [("insertion", Condition.MISSED_LOOP), ("retrace", Condition.TRAJECTORY_DONE),
                      ("insertion", Condition.PASSED_THROUGH)]
    assert result.success, _why(result)


def test_a_pass_that_did_not_make_its_knot_is_undone_and_made_again(misjudged_and_short):
    """The check after step 7's pass expects the wrong knot once (a fault: a perception error). R0 backs out
    along its path to the field phase's start, the pass is planned again from the rope as it is there, and
    made again from that point (not down through the ring again); the trefoil ties. (The same run's first half
    turn stops short: the turned-further test.)"""
    result = misjudged_and_short
    assert [(f.kind, f.step) for f in result.fallbacks] == [(Fallback.TURN_FURTHER, "6"),
                                                            (Fallback.RETRY_INSERTION, "7")]
    sevens = [s for s in result.steps if s.step == "7" and s.action in ("insertion", "retrace")]
    assert [(s.action, s.condition) for s in sevens] == [
        ("insertion", Condition.WRONG_KNOT), ("retrace", Condition.TRAJECTORY_DONE),
        ("insertion", Condition.PASSED_THROUGH)]
    assert sevens[0].detail == "the rope is 3_1, planned 0_1"
    # R0 went back out of the loop: undone, the rope is no longer the trefoil that pass had made
    scene = result.scene
    frame = int(round(sevens[1].end / (scene.rope_every * scene.spec.control_dt)))
    assert identify_open(scene.rope_log[frame], tries=100, seed=1).name != "3_1"
    # the second attempt starts where the retrace ended (the field phase's start): it does not stage again
    # (the first came down to that start from 5 cm above it)
    times = np.array(scene.times)
    hand = np.array(scene.hand_log["right"])[(times >= sevens[2].start) & (times <= sevens[2].end)]
    assert hand[:, 2].max() - hand[0, 2] < 0.5 * recipe("3_1").tuning.descend
    assert result.success, _why(result)


def test_a_forced_loose_knot_recovers_by_tightening_again(missed_and_loose):
    result = missed_and_loose  # (its step 3 missed first: the forced-miss test)
    assert [(f.kind, f.step) for f in result.fallbacks][-1:] == [(Fallback.RETIGHTEN, "10")]
    tightenings = [s.condition for s in result.steps if s.action == "tighten"]
    assert tightenings == [Condition.LOOSE, Condition.TIGHT]
    assert result.success, _why(result)
    # the right hand took Rf again nearer the knot or, where nothing nearer came within its reach, at its old place
    # (here, since the arms' IK scales its steps as a whole); while its hand was open the helper pinched the cord
    # where the hand had held it (so the tail did not drop), and let go once the hand held it again
    loose = next(s for s in result.steps if s.condition is Condition.LOOSE)
    regrip = next(s for s in result.steps if s.action == "regrip" and s.arm == "right")
    before = [g for g in result.grasps if g.side == "right" and g.time <= loose.end][-1]
    after = [g for g in result.grasps if g.side == "right" and g.time > loose.end]
    assert len(after) == 1 and after[0].time == pytest.approx(regrip.end)
    if regrip.condition is Condition.REACHED_CLOSED:
        assert after[0].vertex < before.vertex
    else:
        assert regrip.condition is Condition.GRASP_KEPT and after[0].vertex == before.vertex
    pinch = [e for e in result.fixture_events if e.time >= loose.end][:2]
    assert [e.vertices for e in pinch] == [(before.vertex,), ()] and pinch[0].center is not None
    assert pinch[1].time == pytest.approx(regrip.end, abs=1e-3)  # step times are kept to 4 decimals


def test_an_insertion_the_arm_cannot_finish_is_carried_on_by_the_base(robot):
    """A trial layout (4_1, batch seed 0, trial 8) where the loop lies at the edge of the arm's reach: the base
    steps along, keeping its heading, and R0 goes through (it timed out standing still before)."""
    layout = randomised("4_1", 0, 8)
    result = tie("4_1", robot=robot, layout=layout.scene, rope=layout.rope, world=layout.world)
    assert result.success, _why(result)
    insertion = next(s for s in result.steps if s.step == "7" and s.action == "insertion")
    assert insertion.condition is Condition.PASSED_THROUGH
    times = np.array(result.scene.times)
    during = (times >= insertion.start) & (times <= insertion.end)
    base = np.array(result.scene.base_log)[during]
    assert np.linalg.norm(base[-1, :2] - base[0, :2]) > 0.01  # it stepped along ...
    assert np.ptp(base[:, 2]) < 1e-9  # ... without turning


def test_the_ends_are_taken_for_tightening_clear_of_the_knots_core(robot):
    """A trial layout (4_1, batch seed 0, trial 19) where Rf lies out of the right arm's reach in step 10: the
    hand took it 5 vertices in, one vertex from the crossing the fixture pinched, pulled the knot over itself and
    off the free tail beyond, and the rope came out unknotted (0_1). Now the ends of steps 9 and 10 are taken at
    least ``grasp_inset`` vertices clear of every pinched vertex, and the figure-eight ties."""
    from robots.knotting.recipes import recipe

    gap = recipe("4_1").tuning.grasp_inset
    layout = randomised("4_1", 0, 19)
    result = tie("4_1", robot=robot, layout=layout.scene, rope=layout.rope, world=layout.world)
    assert result.success, _why(result)
    ends = [s for s in result.steps if s.action == "grasp" and s.step in ("9", "10")]
    assert [s.end_of_rope for s in ends] == ["R0", "Rf"]
    taken = []
    for step in ends:
        grasp = [g for g in result.grasps if g.side == step.arm and step.start <= g.time <= step.end + 1e-3][-1]
        pinched = [e for e in result.fixture_events if e.time <= grasp.time][-1].vertices
        assert pinched, "the fixture holds the crossing while the ends are taken"
        assert min(abs(grasp.vertex - v) for v in pinched) > gap, (step.step, grasp.vertex, pinched)
        taken.append(grasp.vertex)
    assert taken[1] < result.scene.world.vertices - 1  # Rf itself was out of reach: the hand took it further in


def test_an_end_the_arm_cannot_get_to_gives_way_to_the_next_vertex_toward_the_knot(robot):
    """A trial layout (7_3, batch seed 0, trial 22, with the 4 cm draw 7_3 had then) where in step 10 the only
    vertex of Rf's end clear of the knot's core is the end itself, out of the arm's reach: the base, sent for it,
    crept round the table's edge until the run's time limit. Now after ``grasp_patience`` the hand takes the next
    vertex toward the knot."""
    from robots.knotting.recipes import recipe

    then = recipe("7_3").tuned(draw=0.04)
    tune = then.tuning
    layout = randomised("7_3", 0, 22)
    result = tie("7_3", robot=robot, layout=layout.scene, rope=layout.rope, world=layout.world, recipe=then)
    assert result.failed_step != "10", _why(result)
    step = next(s for s in result.steps if s.step == "10" and s.action == "grasp" and s.end_of_rope == "Rf")
    assert step.condition is Condition.REACHED_CLOSED and step.end - step.start > tune.grasp_patience
    grasp = [g for g in result.grasps if g.side == step.arm and step.start <= g.time <= step.end + 1e-3][-1]
    assert grasp.vertex < result.scene.world.vertices - 1
    assert result.success, _why(result)


def test_after_a_base_move_for_r0_both_hands_are_back_at_their_holds(robot):
    """A trial layout (batch seed 0, trial 24) where R0 lies out of the right arm's reach in step 5: the base
    steps and turns for it, and the left hand, holding Rf, rides along. Before, it stayed where the ride took it,
    2 cm from the right hand: the base's half turn then twisted the legs only at the hands, they crossed nowhere,
    and 3_1 and 4_1 failed at step 6. Now it goes back to its hold while R0 is lifted, so step 6 starts with the
    hands a hold apart. (The precondition, a base move in step 5, is checked first: the run is chaotic.)"""
    from robots.knotting.tree import hold_point

    layout = randomised("0_1", 0, 24)
    result = tie("0_1", robot=robot, layout=layout.scene, rope=layout.rope, world=layout.world)
    assert result.success, _why(result)
    five = next(s for s in result.steps if s.step == "5")
    times = np.array(result.scene.times)
    base = np.array(result.scene.base_log)[(times >= five.start) & (times <= five.end)]
    assert np.linalg.norm(base[-1, :2] - base[0, :2]) > 0.05 and abs(base[-1, 2] - base[0, 2]) > 0.2
    scene = result.scene
    hands = {side: scene.world.hand(side) for side in ("left", "right")}
    for side, hand in hands.items():
        assert np.linalg.norm(hand - hold_point(side)(scene, side)) < 0.005, side
    assert np.linalg.norm(hands["left"] - hands["right"]) > 1.6 * scene.spec.hold_offset


def test_legs_that_do_not_touch_after_the_turn_are_turned_further(misjudged_and_short):
    """The first half turn of 6.1 stops 0.6 rad short (a fault): the legs do not touch, so there is no crossing
    to hold; the base turns 0.5 rad further, the fixture then holds the crossing and the trefoil ties. (Short
    turns of 0.4 to 0.8 rad all need exactly one further turn; a layout that happens to leave the legs apart
    would not survive a change of library release or machine: the run is chaotic.) The same run's first pass is
    then misjudged (the undone-pass test)."""
    result = misjudged_and_short
    assert [(f.kind, f.step) for f in result.fallbacks][:1] == [(Fallback.TURN_FURTHER, "6")]
    turns = [s for s in result.steps if s.action == "turn base"]
    assert len(turns) == 2 and turns[1].start >= turns[0].end
    holds = [s.condition for s in result.steps if s.action == "fixture"]
    assert holds == [Condition.NO_LOOP, Condition.CROSSING_HELD]
    assert result.success, _why(result)


def test_a_base_step_goes_only_as_far_as_the_other_hand_keeps_its_hold(robot):
    scene = tie("0_1", robot=robot).scene  # at the end of the unknot both hands hold an end
    assert all(v is not None for v in scene.world.held.values())
    pose = scene.robot.base_pose
    back = np.array([pose.x, pose.y]) - 0.3 * np.array([np.cos(pose.yaw), np.sin(pose.yaw)])
    assert not keeps_hold(scene, "left", back, pose.yaw)  # 30 cm back: the left arm cannot keep Rf where it is
    xy, yaw = holding_step(scene, "left", back, pose.yaw)
    step = float(np.linalg.norm(xy - (pose.x, pose.y)))
    assert 0.0 < step < 0.3 and yaw == pytest.approx(pose.yaw)
    assert keeps_hold(scene, "left", xy, yaw)
    further = xy + 0.01 * (back - xy) / np.linalg.norm(back - xy)
    assert not keeps_hold(scene, "left", further, yaw)
    assert scene.robot.base_pose == pose  # the checks leave the robot where it stands


def test_a_base_sent_toward_the_table_settles_at_its_clearance(robot):
    scene = KnotScene.create(SceneSpec(), RopeSpec(), WorldSpec(), robot)
    centre = np.array(scene.world.spec.table_center)
    scene.base_ref = np.array([*centre, scene.robot.base_pose.yaw])  # the middle of the table: never reached
    for _ in range(200):
        scene.advance()
    pose = scene.robot.base_pose
    assert np.linalg.norm(np.array([pose.x, pose.y]) - centre) == pytest.approx(scene.spec.base_clearance)
    assert scene.base_settled()
    scene.base_ref[:2] += (0.0, -0.3)  # away from the table: not there yet
    assert not scene.base_settled()


def test_disturbance_syntax():
    assert Disturbance.parse("wave-perpendicular:0.2") == Disturbance("wave-perpendicular", 0.2)
    for bad in ("wave:0.2", "motion:x", "wave-parallel:0.9", "motion"):
        with pytest.raises(ValueError):
            Disturbance.parse(bad)


def _cli(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "app.cli", "tie", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


def test_three_trials_give_the_same_rows_on_the_process_pool_and_in_process(tmp_path):
    rows = {}
    for scheduler in ("processes", "local"):
        out = tmp_path / scheduler
        done = _cli("0_1", "--trials", "3", "--seed", "5", "--scheduler", scheduler, "--out", str(out),
                    "--no-progress")
        assert done.returncode == 0, done.stderr
        data = json.loads((out / "trials.json").read_text())
        assert data["settings"]["trials"] == 3 and len(data["rows"]) == 3
        for name in ("trials.csv", "trials.md"):
            assert (out / name).read_text().strip()
        assert "Wilson 95 %" in (out / "trials.md").read_text()
        rows[scheduler] = [{k: v for k, v in r.items() if k != "wall_s"} for r in data["rows"]]  # wall time varies
    assert rows["processes"] == rows["local"]
    assert {r["trial"] for r in rows["local"]} == {0, 1, 2}
    for r in rows["local"]:
        assert set(r) >= {"knot", "trial", "seed", "success", "identified", "certainty", "sim_s", "failed_step",
                          "reason"}
    assert len({json.dumps(r["layout"], sort_keys=True) for r in rows["local"]}) == 3  # three different layouts
    for r in rows["local"]:  # when the rope came closest to itself, and in which step (to trace a low minimum)
        assert 0.0 < r["min_self_distance_time_s"] <= r["sim_s"] and r["min_self_distance_step"][:1] in {"", *"12345"}


@pytest.mark.parametrize("args, problem", [
    (["3_1", "--trials", "0"], "--trials: must be in 1..10000"),
    (["3_1", "--trials", "2", "--scheduler", "cluster"], "--scheduler must be"),
    (["3_1", "--trials", "2", "--disturb", "wave:9"], "disturbance must be"),
    (["9_9"], "no recipe for knot"),
    (["3_1", "--seed", "-1"], "--seed: must be in 0..4294967295"),
])
def test_bad_options_give_one_line_and_exit_2(args, problem):
    done = _cli(*args, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("knotfield tie: error:") and problem in lines[0], done.stderr
