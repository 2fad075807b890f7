"""Knots as data: recipes are step sequences in the paper's numbering, with the tree's tuning numbers.

Steps (paper, Sec. "Tying Knots"; R0 and Rf are the rope's ends; arm 1 is the
left hand, arm 2 the right hand at the start):

1 approach the anchoring ring with the base (kept running throughout);
2 arm 2 grasps Rf; 3 insert Rf through the ring; 4 arm 1 grasps Rf, arm 2
releases it; 5 arm 2 grasps R0; 6 construct a rope loop: turn base (6.1) or
twist rope (6.2); 7 pass R0 through the rope loop; 8 release Rf; 9 the other
arm grasps R0, the inserting arm releases it; 10 grasp Rf again (and draw the
ends out until the knot is tight).

Adding a knot is adding an entry to :data:`RECIPES`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace


@dataclass(frozen=True)
class Tuning:
    """The behaviour tree's numbers (units in brackets); a recipe may change some.

    Attributes:
        reach: Where a hand reaching for a rope end or loop wants it, in the torso frame (x, |y|) [m];
            the base moves (rate limited) when it is not within the arm's reach.
        backoff_4: How far the right hand backs off after handing Rf over (torso frame) [m].
        backoff_up: How far a hand backs off (up) after the releases of steps 8 and 9 [m].
        ring_hysteresis: Fraction [-] by which |B| falls below its peak before an insertion through the
            ring stops (it has passed through).
        rope_hysteresis: The same for an insertion through the rope's own loop [-].
        rope_approach: Distance [m] off the rope loop's pass point (`actions.pass_point`), on the entry side,
            where the field phase of step 7 starts.
        rope_approach_again: The same for a second pass (7_3) [m].
        descend: Height [m] above the start point from which the hand of step 7 comes down to it (on the
            entry side, clear of the crossing).
        rim: Clearance [m] outside the loop's largest radius when going round its rim to the entry side.
        rim_again: The same for a second pass [m].
        again_speed: Speed of a second pass's field phase, as a fraction of the hand speed [-] (the tail
            slides round the first wrap).
        settle_speed: A retried pass through the rope's loop first waits until the loop's centroid moves
            slower than this [m/s] (the failed attempt pushed the loop; it swings back) ...
        settle_patience: ... or for at most this long [s].
        twist_gap: Vertices beyond the crossing before a touching pair of legs counts as a twist [-].
        grasp_inset: A re-grasp for re-tightening closes this many vertices outside the knot's core, and steps
            9 and 10 take their ends more than this many vertices from any the fixture pinches [-].
        handover_inset: Step 9 takes R0 this many vertices in from its end [-].
        reach_within: Steps 9 and 10 take their end at the first of this many further vertices toward the knot
            that the arm reaches (when the end itself is out of reach) [-].
        draw: After passing through the rope's loop, the hand draws R0 on this far [m] straight out of the
            loop (a tail for the other hand to take, long enough not to slip back while tightening).
        lower_to: Step 8 first takes Rf down through the ring to this far [m] below the ring's centre (beside
            the knot), so the ring is not in the way when the knot is pulled tight.
        drop_clearance: Least horizontal distance [m] from the knot (the fixture's pinch) of where step 8 lets Rf
            go.
        tension: The tightening criterion: cord tension at each hand [N].
        pull_speed: Speed at which the hands draw the ends apart while tightening [m/s].
        pull_limit: Farthest each hand pulls in one tightening [m].
        staging_patience: How long [s] a hand going to a staging waypoint of step 7 may make no headway
            before it goes on to the next (the arm's reach).
        again_patience: The same for a second pass [s].
        follow_patience: How long [s] the hand of step 7 may make no headway through the loop (the arm's
            reach) before the base steps along.
        blocked_patience: How long [s] the hand of a second pass (7_3) may gain less than
            ``actions.BLOCKED_HEADWAY`` through the loop, the base stepping along or not, before the pass counts
            as blocked and is retried; its retrace stops where it gets no nearer for as long (traced: hands held
            at the loop's middle by the cord for 14-15 s until the 20 s timeout; the longest such wait in the 19
            second-pass field phases of 12 undisturbed trials, 11 of which tied, was 2.4 s; 6 s tied 112 of the
            README's 160 randomised trials against 115 with 4 s).
        follow_ahead: The base then brings the point this far [m] on along the field path within the arm's
            reach (at ``reach``).
        regrip_patience: How long [s] a hand re-grasping nearer the knot may make no headway toward a
            vertex before it tries the next one out.
        grasp_patience: How long [s] steps 9 and 10 try for a vertex of a rope end before they take the next
            one toward the knot (the arm and the base may never get there).
        grasp_timeout: Longest a grasp may take [s], from setting out to holding its end where the step needs it.
        tighten_timeout: Longest a tightening may take [s].
        route_offset: Candidate ways down through the ring pass this fraction of its radius off its centre [-].
        route_directions: How many such offset ways (evenly round the ring) the pass planner tries [-].
        turn_further: How much further [rad] the base turns when after step 6.1 the legs do not touch (no
            crossing to hold); the twist between them tightens, the crossing stays the one crossing.
        further_turns: How many such further turns [-].
        regrasps: Re-grasps after a drop (step 3) [-].
        insertion_retries: Retries of an insertion that missed its loop or did not make the knot it planned [-].
        retightens: Re-tightenings of a loose knot [-].
        remakes: How often a second pass (7_3) that undid the first makes the first again and then itself afresh
            [-] (each time with its ``insertion_retries`` again).
    """

    reach: tuple[float, float] = (0.14, 0.03)
    backoff_4: tuple[float, float, float] = (0.0, -0.03, 0.0)
    backoff_up: float = 0.02
    ring_hysteresis: float = 0.3
    rope_hysteresis: float = 0.25
    rope_approach: float = 0.035
    rope_approach_again: float = 0.03
    descend: float = 0.05
    rim: float = 0.02
    rim_again: float = 0.015
    again_speed: float = 0.4
    settle_speed: float = 0.01
    settle_patience: float = 2.0
    twist_gap: int = 0
    grasp_inset: int = 3
    handover_inset: int = 0
    reach_within: int = 8
    draw: float = 0.04
    lower_to: float = 0.06
    drop_clearance: float = 0.05
    tension: float = 0.6
    pull_speed: float = 0.04
    pull_limit: float = 0.25
    staging_patience: float = 1.0
    again_patience: float = 0.3
    follow_patience: float = 0.4
    blocked_patience: float = 4.0
    follow_ahead: float = 0.02
    regrip_patience: float = 1.0
    grasp_patience: float = 15.0
    grasp_timeout: float = 20.0
    tighten_timeout: float = 30.0
    route_offset: float = 0.5
    route_directions: int = 8
    turn_further: float = 0.5
    further_turns: int = 2
    regrasps: int = 3
    insertion_retries: int = 2
    retightens: int = 3
    remakes: int = 2


@dataclass(frozen=True)
class Recipe:
    """A knot's step sequence.

    Attributes:
        knot: Knot name ("0_1" for the unknot, "3_1", ...).
        steps: Paper step numbers in execution order (1 first).
        layout: Changes to the scene's :class:`~.scene.SceneSpec` this knot needs, as (field, value) pairs.
        tuning: The tree's numbers for this knot.
        stages: The knot the rope is to be after each pass of step 7 (what the pass is planned for);
            default: the knot itself after every pass.
    """

    knot: str
    steps: tuple[int, ...]
    layout: tuple[tuple[str, object], ...] = ()
    tuning: Tuning = field(default_factory=Tuning)
    stages: tuple[str, ...] = ()

    def stage(self, index: int) -> str:
        """The knot the rope should be after pass ``index`` (0-based) of step 7."""
        return self.stages[index] if index < len(self.stages) else self.knot

    @property
    def twists(self) -> int:
        """How many times step 6 (construct a rope loop) is executed."""
        return self.steps.count(6)

    @property
    def passes(self) -> int:
        """How many times step 7 (insertion through the rope loop) is executed."""
        return self.steps.count(7)

    def tuned(self, **changes) -> Recipe:
        return replace(self, tuning=replace(self.tuning, **changes))


_R0_HIGHER = ((0.0, 0.0, -0.02), (0.0, 0.0, 0.02))  # left (Rf) hold 2 cm lower, right (R0) 2 cm higher [m]

RECIPES: dict[str, Recipe] = {
    "0_1": Recipe("0_1", (1, 2, 3, 4, 5)),
    # on the 1 ms step the cord's strands sit shallower in each other and slide more readily: with a 4 cm draw a
    # trefoil came apart while being pulled tight in 4 of 40 randomised trials; a 10 cm tail holds
    "3_1": Recipe("3_1", (1, 2, 3, 4, 5, 6, 7, 8, 9, 10), tuning=Tuning(draw=0.1)),
    # two turns take up rope in the legs' twists: on a short cord a 4 cm draw left R0 one or two vertices past the
    # knot, and the loose knot slid off that end when the fixture let go for tightening; a 10 cm draw leaves a tail
    "4_1": Recipe("4_1", (1, 2, 3, 4, 5, 6, 6, 7, 8, 9, 10), tuning=Tuning(draw=0.1)),
    # three turns take up rope in the legs' twists: R0's hand holds 4 cm higher than Rf's, so R0's leg keeps the
    # length to reach the rope's loop
    "5_2": Recipe("5_2", (1, 2, 3, 4, 5, 6, 6, 6, 7, 8, 9, 10), layout=(("hold_shift", _R0_HIGHER),)),
    # the second pass goes round the (pinched) rim 3 cm out: with the pinch let go after the pass, that tied 3 of
    # randomised trials 0-7, against 1 at 1.5 cm and 2 at 4.5 cm; six retries, not two: in 40 undisturbed trials
    # 16 second passes were retried: 6 tied at the first retry, none at the second or third, 1 at the fourth; of
    # the 34 of 160 randomised runs that failed at step 7 after four retries, a fifth and sixth tied 3. A
    # 7 cm draw: with 4 cm the wrap came off as step 10's grasp let R0's hand creep toward the knot (of 40
    # undisturbed trials of seed 1, 8 failed at the identification after a checked second pass, 6 of them 5_2;
    # 2 with 7 cm, 1 with 10 cm, but 10 cm leaves too little cord for the wrap: 23, 27 and 23 of those 40 tied
    # with 4, 7 and 10 cm)
    # 45 s for a grasp, not 20: after the second pass the base, stepping only as far as R0's hand keeps its hold,
    # walks further round the table for Rf; in 6 of 160 randomised trials step 10's grasp timed out at 20 s, and
    # given the time it closed after 20.2-25.8 s (4 of the 6 then tied). A vertex of an end is given 5 s, not 15:
    # each of those small base steps drags R0's hand up to 5 mm, and over a 25-30 cm walk for Rf's far end (traced
    # in undisturbed trials 3 and 20) R0's hand ended 78-106 mm from where it held R0 and the wrap came off;
    # taking the next vertex toward the knot sooner ties 121 of the README's 160 randomised runs against 118
    # (on batch seed 1, 26 of 40 undisturbed against 27: within the chaos, README)
    "7_3": Recipe("7_3", (1, 2, 3, 4, 5, 6, 6, 6, 7, 8, 9, 7, 8, 9, 10), stages=("5_2", "7_3"),
                  layout=(("hold_shift", _R0_HIGHER),),
                  tuning=Tuning(rim_again=0.03, insertion_retries=6, draw=0.07, grasp_timeout=45.0,
                                grasp_patience=5.0)),
}
ALIASES = {"unknot": "0_1", "trefoil": "3_1", "figure-eight": "4_1", "figure8": "4_1"}


def recipe(name: str) -> Recipe:
    """The recipe for ``name`` (a knot name or alias); ValueError names the known ones."""
    key = ALIASES.get(name, name)
    if key not in RECIPES:
        known = ", ".join(sorted(RECIPES) + sorted(ALIASES))
        raise ValueError(f"no recipe for knot {name!r}; known: {known}")
    return RECIPES[key]
