"""Typed records of a knotting run: steps, switching conditions, grasps, releases, fixture and fallbacks.

The behaviour tree writes these; the runner, the export, the timeline's
recording and its capture read them. Nothing downstream parses a node's name
or a condition's wording: rewording :data:`CONDITION_TEXT` changes what people
read, never what a replay or an export means.
"""

from __future__ import annotations

import enum
from dataclasses import asdict, dataclass


class Condition(enum.StrEnum):
    """Which switching condition ended a step."""

    REACHED_CLOSED = "reached_closed"  # grasp: target reached, gripper closed
    CARRIED = "carried"  # grasp: ... and carried to the hold pose
    OPENED = "opened"  # release: gripper opened
    BACKED_OFF = "backed_off"  # release: ... and backed off
    TRAJECTORY_DONE = "trajectory_done"  # twist / turn base
    TURNING_DISABLED = "turning_disabled"  # 6.1 off: the selector falls back to 6.2
    PASSED_THROUGH = "passed_through"  # insertion: passed through and |B| dropped
    INSERTION_STOPPED = "insertion_stopped"  # insertion: the field controller stopped otherwise
    MISSED_LOOP = "missed_loop"  # insertion: the field peaked but the hand never passed through
    WRONG_KNOT = "wrong_knot"  # insertion: through the loop, but the rope is not the knot the pass was planned for
    BLOCKED = "blocked"  # insertion round the rim: the hand made no headway through the loop for its patience
    REMADE = "remade"  # insertion: an earlier pass that came undone is made again (this pass is still to be made)
    ROPE_DROPPED = "rope_dropped"  # the hand no longer holds the end it carries
    NO_LOOP = "no_loop"  # no target loop could be found
    CROSSING_HELD = "crossing_held"  # fixture: clamped the rope's crossing
    HOLD_KEPT = "hold_kept"  # fixture: a further pass keeps the hold
    RIM_HELD = "rim_held"  # fixture: also pinched the rope loop's rim where a second pass goes round it
    GRASP_KEPT = "grasp_kept"  # regrip: nothing nearer the knot came within reach, the hand holds its old place
    TIGHT = "tight"  # step 10: the knot is tight
    LOOSE = "loose"  # step 10: the ends are out as far as the arms reach and the knot is still loose
    TIMEOUT = "timeout"


CONDITION_TEXT: dict[Condition, str] = {
    Condition.REACHED_CLOSED: "target reached, gripper closed",
    Condition.CARRIED: "target reached, gripper closed, carried to hold pose",
    Condition.OPENED: "gripper opened",
    Condition.BACKED_OFF: "gripper opened, backed off",
    Condition.TRAJECTORY_DONE: "trajectory completed",
    Condition.TURNING_DISABLED: "turning disabled",
    Condition.PASSED_THROUGH: "passed through, |B| dropped",
    Condition.INSERTION_STOPPED: "insertion stopped",
    Condition.MISSED_LOOP: "missed the loop",
    Condition.WRONG_KNOT: "passed through, not the knot planned",
    Condition.BLOCKED: "no headway through the loop",
    Condition.REMADE: "passed through, the earlier pass made again",
    Condition.ROPE_DROPPED: "rope dropped",
    Condition.NO_LOOP: "no target loop",
    Condition.CROSSING_HELD: "crossing held",
    Condition.HOLD_KEPT: "hold kept",
    Condition.RIM_HELD: "loop's rim held",
    Condition.GRASP_KEPT: "nothing nearer in reach, grasp kept",
    Condition.TIGHT: "knot tight",
    Condition.LOOSE: "knot still loose",
    Condition.TIMEOUT: "timeout",
}


class Target(enum.StrEnum):
    """What an insertion goes through."""

    RING = "ring"  # the anchoring ring
    ROPE = "rope"  # the rope's own loop


@dataclass(frozen=True)
class StepRecord:
    """One finished step.

    Attributes:
        step: Paper step number ("3", "6.1", ...); a repeat of a step has the same number.
        action: Action kind ("grasp", "release", "insertion", "turn base", "twist rope", "fixture", "tighten").
        arm: "left", "right", "both", "base" or "fixture".
        start: Start time [s] (simulation).
        end: End time [s].
        condition: The switching condition that ended it.
        status: "SUCCESS" or "FAILURE".
        target: For an insertion, what it went through; else None.
        end_of_rope: For a grasp or an insertion, the rope end it concerns ("R0" or "Rf"); else None.
        detail: Words for people (e.g. which vertices the fixture holds); never parsed.
    """

    step: str
    action: str
    arm: str
    start: float
    end: float
    condition: Condition
    status: str
    target: Target | None = None
    end_of_rope: str | None = None
    detail: str = ""

    @property
    def text(self) -> str:
        """The condition in words (plus the detail)."""
        words = CONDITION_TEXT[self.condition]
        return f"{words} ({self.detail})" if self.detail else words

    def to_dict(self) -> dict:
        data = asdict(self)
        data["condition"] = self.condition.value
        data["target"] = None if self.target is None else self.target.value
        data["condition_text"] = self.text
        return data


@dataclass(frozen=True)
class ActiveStep:
    """The step running now (for the live view, the capture and forced faults).

    Attributes:
        step: Paper step number.
        action: Action kind (as :attr:`StepRecord.action`).
        arm: The arm(s) it uses.
        started: Start time [s].
        target: For an insertion, what it goes through.
        loop_span: For an insertion through the rope's own loop, the vertices (i, j) closing it.
    """

    step: str
    action: str
    arm: str
    started: float
    target: Target | None = None
    loop_span: tuple[int, int] | None = None


@dataclass(frozen=True)
class FixtureEvent:
    """The fixture (the paper's helper) clamps or lets go.

    Attributes:
        time: Simulation time [s].
        vertices: Rope vertices held from now on (empty: released).
        center: Where the fixture pinches [m] (None when released).
        reason: Why ("crossing", "twists", "released for tightening", ...).
    """

    time: float
    vertices: tuple[int, ...]
    center: tuple[float, float, float] | None
    reason: str

    def to_dict(self) -> dict:
        return {"time": self.time, "vertices": list(self.vertices),
                "center_m": None if self.center is None else list(self.center), "reason": self.reason}


class Fallback(enum.StrEnum):
    """A recovery the tree made before giving up."""

    REGRASP = "regrasp"  # the rope was dropped during an insertion: grasp it again
    RETRY_INSERTION = "retry_insertion"  # an insertion missed the loop or made the wrong knot: back off, insert again
    RETIGHTEN = "retighten"  # the knot came out loose: grasp the ends again and pull once more
    TURN_FURTHER = "turn_further"  # after step 6.1 the legs do not touch: turn the base a little further
    REMAKE_PASS = "remake_pass"  # a later pass undid an earlier one: make that again, then the later pass afresh


@dataclass(frozen=True)
class FallbackEvent:
    """A fallback fired.

    Attributes:
        time: Simulation time [s].
        kind: Which fallback.
        step: The step that failed and is retried.
        attempt: Which retry (1 = the first).
    """

    time: float
    kind: Fallback
    step: str
    attempt: int

    def to_dict(self) -> dict:
        return {"time": self.time, "kind": self.kind.value, "step": self.step, "attempt": self.attempt}


@dataclass
class EventLog:
    """Everything the tree reports while it runs, in order."""

    steps: list[StepRecord]
    fallbacks: list[FallbackEvent]

    @classmethod
    def empty(cls) -> EventLog:
        return cls([], [])
