"""Knots as data: recipes are step sequences in the paper's numbering.

Steps (paper, Sec. "Tying Knots"; R0 and Rf are the rope's ends; arm 1 is the
left hand, arm 2 the right hand at the start):

1 approach the anchoring ring with the base (kept running throughout);
2 arm 2 grasps Rf; 3 insert Rf through the ring; 4 arm 1 grasps Rf, arm 2
releases it; 5 arm 2 grasps R0; 6 construct a rope loop: turn base (6.1) or
twist rope (6.2); 7 pass R0 through the rope loop; 8 release Rf; 9 the other
arm grasps R0, the inserting arm releases it; 10 grasp Rf again.

Adding a knot is adding an entry to :data:`RECIPES`.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Recipe:
    """A knot's step sequence.

    Attributes:
        knot: Knot name ("0_1" for the unknot, "3_1", ...).
        steps: Paper step numbers in execution order (1 first).
        layout: Changes to the scene's :class:`~.scene.SceneSpec` this knot needs, as (field, value)
            pairs (7_3: a longer R0 leg, the slack its second wrap takes up).
    """

    knot: str
    steps: tuple[int, ...]
    layout: tuple[tuple[str, float], ...] = ()

    @property
    def twists(self) -> int:
        """How many times step 6 (construct a rope loop) is executed."""
        return self.steps.count(6)

    @property
    def passes(self) -> int:
        """How many times step 7 (insertion through the rope loop) is executed."""
        return self.steps.count(7)


RECIPES: dict[str, Recipe] = {
    "0_1": Recipe("0_1", (1, 2, 3, 4, 5)),
    "3_1": Recipe("3_1", (1, 2, 3, 4, 5, 6, 7, 8, 9, 10)),
    "4_1": Recipe("4_1", (1, 2, 3, 4, 5, 6, 6, 7, 8, 9, 10)),
    "5_2": Recipe("5_2", (1, 2, 3, 4, 5, 6, 6, 6, 7, 8, 9, 10)),
    "7_3": Recipe("7_3", (1, 2, 3, 4, 5, 6, 6, 6, 7, 8, 9, 7, 8, 9, 10), layout=(("r0_extra", 0.06),)),
}
ALIASES = {"unknot": "0_1", "trefoil": "3_1", "figure-eight": "4_1", "figure8": "4_1"}


def recipe(name: str) -> Recipe:
    """The recipe for ``name`` (a knot name or alias); ValueError names the known ones."""
    key = ALIASES.get(name, name)
    if key not in RECIPES:
        known = ", ".join(sorted(RECIPES) + sorted(ALIASES))
        raise ValueError(f"no recipe for knot {name!r}; known: {known}")
    return RECIPES[key]
