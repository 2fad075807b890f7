"""The behaviour tree (py_trees) of the paper's Fig. 8, built from a recipe.

    Parallel "knot" (succeeds when the steps succeed)
      1 approach loop                      (kept RUNNING throughout)
      Sequence* "steps"
        Retry "2-3, re-grasp on drop"      (fallback: a drop in 3 restarts at 2)
          Sequence* [2 grasp Rf, 3 insertion through the ring]
        Sequence* "4" [grasp Rf, release Rf]
        5 grasp R0
        Selector* "6" [6.1 turn base, 6.2 twist rope]      (once per 6 in the recipe)
        Sequence* "7" [fixture holds the crossing, insertion through the rope loop]
        8 release Rf
        Sequence* "9" [grasp R0, release R0]
        10 grasp Rf

Star = memory (resume at the running child).

How the knots come about (all from the simulated rope; nothing scripts its
vertices): the rope lies as a lasso (legs through the ring to a neck, a
horizontal eye beside it, see :class:`~.scene.SceneSpec`). Each step 6 turns
the base by pi about the vertical through the neck (6.1, rate limited): the
first turn crosses the legs at the neck, closing the eye into the rope's own
loop, each further turn adds a half twist of the legs. Step 7 passes R0
through that loop with the field controller (target: the sub-chain between
the crossing's vertices, at its current positions every tick), from above
after an odd number of turns and from below after an even one (going round
the loop's rim first): the clasp plus n half twists make the twist knots
3_1 (n=1), 4_1 (n=2), 5_2 (n=3). 7_3 makes a second pass after three turns
(7 8 9 again): R0 goes round the loop's rim (on the side away from the robot,
where the arm reaches) and through the loop the same way again, so it wraps the
loop twice (the clasp's two crossings become four: Conway 3 4, i.e. 7_3). The
wrap needs slack, so 7_3's recipe lays the rope with a longer R0 leg
(``SceneSpec.r0_extra``).

Fixture (the helper's hand of the paper's NAO trefoil): at the start of
step 7 it pinches the crossing (both strands, one vertex either side) and,
for more than one turn, every place where the two legs outside the loop
touch (the twists, which a released end would otherwise unwind); it holds
them where they are until the end of the run. A second step 7 (7_3) keeps
exactly that hold (the crossing and the twists; it does not pinch the first
wrap, whose tail must slide).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import py_trees
from py_trees.common import Status

from field import InsertionParams

from .actions import OTHER, Action, ApproachLoop, Grasp, Insertion, Release, StepRecord, TurnBase, Twist, rope_crossing
from .recipes import Recipe
from .scene import Scene


class FreeArm(Action):
    """Helper: resolve "the free hand" when the step starts (no physics)."""


class HoldCrossing(Action):
    """Fixture (the helper's hand of the paper's NAO trefoil): pinch the rope loop's crossing.

    The crossing is found from the rope's shape (:func:`rope_crossing`); the
    fixture holds both strands there (``span`` vertices either side of each
    crossing vertex, where they are now), so the rope's own loop stays open
    like a second ring while R0 is passed through it. The crossing's vertex
    pair is kept in ``scene.loop_pair``: the insertion's target loop is the
    sub-chain between them, at its current vertex positions every tick.
    With ``keep`` (a further pass) and a hold already in place, the fixture
    keeps holding exactly what it holds.
    """

    action = "fixture holds crossing"

    def __init__(self, name, scene, step, arm, log, span: int = 1, twists: bool = True, gap: int = 3,
                 keep: bool = False, **kw) -> None:
        super().__init__(name, scene, step, arm, log, **kw)
        self.span, self.twists, self.gap, self.keep = span, twists, gap, keep

    def run(self) -> Status:
        world = self.scene.world
        if self.keep and world.clamped and self.scene.loop_pair is not None:
            self.condition = f"crossing {self.scene.loop_pair[0]}-{self.scene.loop_pair[1]} held"
            return Status.SUCCESS
        pair = rope_crossing(world.rope())
        if pair is None:
            self.condition = "no rope loop"
            return Status.FAILURE
        n = world.spec.vertices
        held = {min(max(v + k, 0), n - 1) for v in pair for k in range(-self.span, self.span + 1)}
        if self.twists:  # also the legs' twists: where the two strands outside the loop touch
            p = world.rope()
            d = np.linalg.norm(p[:, None] - p[None], axis=2)
            touch = 1.5 * 2 * world.spec.radius
            for i in range(pair[0] - self.gap):
                for j in range(pair[1] + 1 + self.gap, n):
                    if d[i, j] < touch:
                        held.update((i, j))
        world.clamp(sorted(held))
        self.scene.loop_pair = pair
        self.condition = f"crossing {pair[0]}-{pair[1]} held"
        return Status.SUCCESS


class Dynamic(py_trees.behaviour.Behaviour):
    """Wraps an action whose arm is chosen when it starts (``chooser(scene) -> side``)."""

    def __init__(self, action: Action, chooser: Callable[[Scene], str]) -> None:
        super().__init__(action.name)
        self.inner, self.chooser = action, chooser

    def initialise(self) -> None:
        self.inner.arm = self.chooser(self.inner.scene)
        self.inner.initialise()

    def update(self) -> Status:
        return self.inner.update()


def holder_of(end: str, fallback: str) -> Callable[[Scene], str]:
    return lambda scene: scene.holder(end) or fallback


def free_arm(fallback: str) -> Callable[[Scene], str]:
    def choose(scene: Scene) -> str:
        for side in ("left", "right"):
            if scene.world.held[side] is None:
                return side
        return fallback
    return choose


def build_tree(recipe: Recipe, scene: Scene, log: list[StepRecord], turn_base: bool = True,
               retries: int = 3) -> py_trees.behaviour.Behaviour:
    """The recipe's behaviour tree (see the module docs). ``turn_base`` enables 6.1."""
    approach = ApproachLoop("1 approach loop", scene, "1", "base", log)
    steps: list[py_trees.behaviour.Behaviour] = []
    spec = scene.spec
    hold_r, hold_l = spec.hold("right"), spec.hold("left")
    count = {}
    # R0 enters the (horizontal) rope loop from above after an odd number of turns, from below after
    # an even one (each half turn of the base swaps which side of the loop the clasp must come from)
    entry = tuple(float(c) * (1.0 if recipe.twists % 2 else -1.0) for c in spec.loop_entry)

    def label(step: int) -> str:
        count[step] = count.get(step, 0) + 1
        return f"{step}" if count[step] == 1 else f"{step}#{count[step]}"

    for step in recipe.steps:
        if step == 1:
            continue
        name = label(step)
        if step == 2:
            grasp = Grasp(f"{name} grasp Rf (arm 2)", scene, "2", "right", log, target="Rf")
            insert = Insertion("3 insert Rf through ring", scene, "3", "right", log, end="Rf", target="ring")
            pair = py_trees.composites.Sequence("2,3", memory=True, children=[grasp, insert])
            steps.append(py_trees.decorators.Retry("2-3 re-grasp on drop", pair, retries))
        elif step == 3:
            continue  # inside the 2-3 fallback
        elif step == 4:
            steps.append(py_trees.composites.Sequence("4 hand-over Rf", memory=True, children=[
                Grasp(f"{name} grasp Rf (arm 1)", scene, "4", "left", log, target="Rf", lift=hold_l),
                Release(f"{name} release Rf (arm 2)", scene, "4", "right", log, away=(0.0, -0.03, 0.0))]))
        elif step == 5:
            steps.append(Grasp(f"{name} grasp R0 (arm 2)", scene, "5", "right", log, target="R0", lift=hold_r))
        elif step == 6:
            steps.append(py_trees.composites.Selector(f"{name} rope loop", memory=True, children=[
                TurnBase(f"{name}.1 turn base", scene, "6.1", "base", log, approach=approach,
                         enabled=lambda: turn_base, sign=spec.turn_sign),
                Twist(f"{name}.2 twist rope", scene, "6.2", "both", log)]))
        elif step == 7:
            again = count[7] > 1
            # a further pass wraps R0 once more round the loop's rim, the same way through: the fixture keeps
            # what it holds (the crossing and the twists of the first pass), R0 goes round the rim on the side
            # away from the robot (where the arm reaches), yielding to the rope's tension until it is on the
            # entry side, then follows the field at 0.4 of the speed (the tail slides round the first wrap)
            fast = spec.hand_speed * spec.control_dt
            steps.append(py_trees.composites.Sequence(f"{name} pass R0", memory=True, children=[
                HoldCrossing(f"{name} fixture", scene, "7", "fixture", log, twists=recipe.twists > 1, gap=0,
                             keep=again),
                Dynamic(Insertion(f"{name} insert R0 through rope loop", scene, "7", "left", log, end="R0",
                                  target="rope", entry=entry, approach=0.03 if again else 0.035, hysteresis=0.25,
                                  rim=0.015 if again else 0.02, rim_side="away" if again else "hand",
                                  rigid_staging=not again,
                                  params=InsertionParams(1.0, 1.0, 0.4 * fast) if again else None,
                                  reach=(0.14, 0.03), base=approach),
                        holder_of("R0", "left"))]))
        elif step == 8:
            steps.append(Dynamic(Release(f"{name} release Rf", scene, "8", "right", log, away=(0, 0, 0.02)),
                                 holder_of("Rf", "right")))
        elif step == 9:
            inserter = {}

            def choose_grasp(scene, memo=inserter):
                memo["from"] = scene.holder("R0") or "left"
                return OTHER[memo["from"]]

            steps.append(py_trees.composites.Sequence(f"{name} hand-over R0", memory=True, children=[
                Dynamic(Grasp(f"{name} grasp R0", scene, "9", "right", log, target="R0", tolerance=0.005,
                              reach=(0.14, 0.03), base=approach, detour=True, soft=True),
                        choose_grasp),
                Dynamic(Release(f"{name} release R0", scene, "9", "left", log, away=(0, 0, 0.02)),
                        lambda scene, memo=inserter: memo["from"])]))
        elif step == 10:
            steps.append(Dynamic(Grasp(f"{name} grasp Rf", scene, "10", "left", log, target="Rf", tolerance=0.005,
                                       reach=(0.14, 0.03), base=approach, detour=True, pull=0.03, soft=True),
                                 free_arm("left")))
        else:
            raise ValueError(f"unknown step {step} in recipe {recipe.knot}")
    sequence = py_trees.composites.Sequence("steps", memory=True, children=steps)
    root = py_trees.composites.Parallel(
        "knot " + recipe.knot, policy=py_trees.common.ParallelPolicy.SuccessOnSelected([sequence]),
        children=[approach, sequence])
    return root


def render(root: py_trees.behaviour.Behaviour) -> str:
    """The tree as text (with current statuses)."""
    return py_trees.display.unicode_tree(root, show_status=True)


def statuses(root: py_trees.behaviour.Behaviour) -> dict[str, str]:
    """Node name -> status name, for every node."""
    return {node.name: node.status.name for node in root.iterate()}
