"""Tying in the MuJoCo rope simulation with NAO's hands, the behaviour tree and its fallback."""

import pytest

from robots.knotting import RECIPES, recipe, tie
from robots.knotting.runner import Disturbance


@pytest.fixture(scope="module")
def robot():
    from robots import load_nao

    return load_nao()


def test_recipes_use_the_papers_numbering():
    assert RECIPES["0_1"].steps == (1, 2, 3, 4, 5)
    assert RECIPES["3_1"].steps == tuple(range(1, 11))
    assert RECIPES["4_1"].twists == 2 and RECIPES["5_2"].twists == 3
    assert RECIPES["7_3"].twists == 3 and RECIPES["7_3"].passes == 2
    assert recipe("trefoil") is RECIPES["3_1"]
    with pytest.raises(ValueError, match="no recipe"):
        recipe("9_9")


def test_unknot_ties_and_verifies(robot):
    result = tie("0_1", robot=robot)
    assert result.success and result.identity.name == "0_1"
    assert [s.step for s in result.steps] == ["2", "3", "4", "4", "5"]
    assert result.steps[1].condition == "passed through, |B| dropped"
    assert result.max_stretch < 1.2
    # no tunnelling: non-adjacent rope capsules stay about a diameter apart, rope clear of the ring tube
    radius = result.scene.world.spec.radius
    assert result.min_self_distance > 1.2 * radius
    assert result.min_ring_distance > 0.8 * (radius + result.scene.world.spec.ring_tube)
    assert result.ring_passes[1] == result.ring_passes[0] + 1  # step 3 threaded Rf through the ring
    data = result.export()
    for key in ("knot", "identified", "success", "steps", "joint_trajectory", "hand_paths", "rope_final",
                "rope_states"):
        assert key in data
    assert len(data["rope_final"]) == result.scene.world.spec.vertices
    assert len(data["joint_trajectory"]["joint_names"]) == len(data["joint_trajectory"]["angles"][0])


def test_dropped_rope_falls_back_to_regrasp(robot):
    result = tie("0_1", robot=robot, drop_at=0.2)
    steps = [(s.step, s.status, s.condition) for s in result.steps]
    assert ("3", "FAILURE", "rope dropped") in steps
    assert [s[0] for s in steps].count("2") == 2  # grasped again
    assert result.success


@pytest.mark.parametrize("turn_base", [False, True])
def test_step_6_by_twist_or_turn_base_completes(robot, turn_base):
    result = tie("3_1", robot=robot, turn_base=turn_base, max_time=40)
    six = [s for s in result.steps if s.step.startswith("6")]
    done = [s for s in six if s.status == "SUCCESS"]
    assert done and done[0].step == ("6.1" if turn_base else "6.2")
    assert done[0].condition == "trajectory completed"
    if turn_base:  # rate limited: the base never turns faster than the scene's bound
        assert 0.0 < result.max_turn_rate <= result.scene.spec.turn_speed + 1e-9


@pytest.mark.parametrize("disturb", ["wave-perpendicular:0.2", "wave-parallel:0.2", "motion:0.01"])
def test_unknot_with_the_papers_ring_disturbances(robot, disturb):
    result = tie("0_1", robot=robot, disturb=Disturbance.parse(disturb))
    assert result.success and result.identity.name == "0_1"


@pytest.mark.parametrize("disturb", ["wave-perpendicular:0.2", "wave-parallel:0.2", "motion:0.01"])
def test_trefoil_with_the_papers_ring_disturbances(robot, disturb):
    """Waves of amplitude/radius 1/5 "must always succeed"; the ring keeps moving through all ten steps."""
    result = tie("3_1", robot=robot, disturb=Disturbance.parse(disturb), max_time=60)
    assert result.success and result.identity.name == "3_1", [(s.step, s.condition) for s in result.steps]
    spec = result.scene.world.spec
    assert result.min_self_distance > 1.2 * spec.radius
    assert result.max_stretch < 1.6


@pytest.mark.parametrize("knot, disturb",
                         [("4_1", "wave-parallel:0.2"), ("4_1", "motion:0.01"), ("5_2", "motion:0.01")])
def test_twist_knots_with_a_disturbed_ring(robot, knot, disturb):
    result = tie(knot, robot=robot, disturb=Disturbance.parse(disturb), max_time=60)
    assert result.success and result.identity.name == knot, [(s.step, s.condition) for s in result.steps]
    spec = result.scene.world.spec
    assert result.min_self_distance > 1.2 * spec.radius
    assert result.max_stretch < 1.6


@pytest.mark.parametrize("knot", ["3_1", "4_1", "5_2", "7_3"])
def test_recipe_ties_the_requested_knot(robot, knot):
    """The knot comes from the simulated rope: turns of the base, fixture at the crossing, field insertion."""
    result = tie(knot, robot=robot, max_time=60)
    assert result.success, (result.identity, [(s.step, s.condition) for s in result.steps])
    steps = [s.step for s in result.steps]
    assert steps.count("6.1") == RECIPES[knot].twists and steps.count("7") == 2 * RECIPES[knot].passes
    seven = [s for s in result.steps if s.step == "7"]
    assert seven[0].condition.startswith("crossing") and seven[1].condition == "passed through, |B| dropped"
    spec = result.scene.world.spec
    assert result.min_self_distance > 1.2 * spec.radius  # capsules never more than 40 % into each other
    assert result.min_ring_distance > 0.8 * (spec.radius + spec.ring_tube)
    assert result.max_stretch < 1.6
    assert result.max_ik_error < 0.005  # the hands are where the arms' kinematics put them


def test_disturbance_syntax():
    assert Disturbance.parse("wave-perpendicular:0.2") == Disturbance("wave-perpendicular", 0.2)
    for bad in ("wave:0.2", "motion:x", "wave-parallel:0.9", "motion"):
        with pytest.raises(ValueError):
            Disturbance.parse(bad)
