"""The hybrid controller loop: tick the behaviour tree, advance the scene, identify, export.

:func:`tie` runs a recipe headless: every control tick the tree is ticked once
(the actions write references), then the scene advances the robot and the
physics. After the last step the open rope is typed by random two-point
closures (:func:`~.identify.identify_open`); the run succeeds only when the
tree succeeded and the dominant type is the requested knot with certainty at
least :data:`~.identify.CERTAIN`.
"""

from __future__ import annotations

import json
import time as _time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import numpy as np
from py_trees.common import Status

from field import Loop, deformations

from .events import CONDITION_TEXT, EventLog, FallbackEvent, FixtureEvent, StepRecord
from .identify import CERTAIN, CLOSURES, OpenKnotIdentity, identify_open, ring_passes
from .recipes import Recipe
from .recipes import recipe as get_recipe
from .rope import GraspRecord, RopeSpec, WorldSpec
from .scene import Clearances, KnotScene, SceneSpec
from .tree import StatusReader, build_tree, render, structure

KNOT_FORMAT = "knotfield.knot"
KNOT_VERSION = 2
KNOT_UNITS = {"time": "s", "position": "m", "angle": "rad", "force": "N", "stretch": "1", "certainty": "1",
              "angular_speed": "rad/s"}


@dataclass(frozen=True)
class Disturbance:
    """A disturbance of the anchoring ring (paper, in-context experiments).

    Attributes:
        kind: "wave-perpendicular", "wave-parallel" or "motion".
        value: Amplitude/radius ratio [-] for waves; translation amplitude [m] for motion.
    """

    kind: str
    value: float

    KINDS = ("wave-perpendicular", "wave-parallel", "motion")

    @classmethod
    def parse(cls, text: str) -> Disturbance:
        kind, sep, value = str(text).partition(":")
        if kind not in cls.KINDS or not sep:
            raise ValueError(f"disturbance must be KIND:VALUE with KIND one of {', '.join(cls.KINDS)}, got {text!r}")
        try:
            number = float(value)
        except ValueError:
            raise ValueError(f"disturbance value must be a number, got {value!r}") from None
        limit = 0.5 if kind.startswith("wave") else 0.05
        if not (0.0 <= number <= limit):
            raise ValueError(f"{kind} value must lie in [0, {limit}], got {number}")
        return cls(kind, number)

    @property
    def text(self) -> str:
        return f"{self.kind}:{self.value:g}"

    def provider(self, ring: Loop, dt: float) -> Callable[[int], Loop]:
        if self.kind.startswith("wave"):
            return deformations.CosineWave(ring, self.value, self.kind.split("-")[1], dt=dt)
        return deformations.RigidMotion(ring, amplitude=(self.value, self.value, 0.0), angle_amplitude=0.1,
                                        period=6.0, dt=dt)


@dataclass(frozen=True)
class Faults:
    """Faults forced on a run, to exercise the tree's fallbacks (tests, demonstrations).

    Attributes:
        drop_at: The inserting hand drops the rope this long [s] into step 3.
        miss: A step label ("3", "7") whose first insertion is pushed sideways off its loop (it misses).
        loose: The first tightening stops after 1 cm of pull (the knot comes out loose).
        short_turn: The first turn of step 6.1 stops this far [rad] short of its half turn (the legs may then
            not touch).
        misjudge: The check after the first pass of step 7 takes the knot planned for another (a perception
            error): the rope does not match it, so the pass is undone and made again.
        undo: Once the fixture has pinched the rim for step 7's second pass, the hand holding R0 goes back along
            the first pass's path (:class:`~.actions.UndoPass`): the first pass comes undone, and the second
            pass's first check finds the rope as it was before it.
    """

    drop_at: float | None = None
    miss: str | None = None
    loose: bool = False
    short_turn: float = 0.0
    misjudge: bool = False
    undo: bool = False


@dataclass
class TieResult:
    """Outcome of one run.

    Attributes:
        knot: Requested knot.
        identity: What the final rope is (dominant type of the random closures, with its certainty).
        success: The tree finished and the rope is the requested knot with certainty >= 0.8.
        log: Steps and fallbacks (typed records).
        failed_step: Why it failed: the step that failed last ("identify" when the steps finished but the rope
            is not the knot; "time" when the time limit stopped it); None on success.
        reason: That failure in words; "" on success.
        sim_time, wall_time: Simulated and wall-clock time [s].
        max_stretch: Largest edge length / rest length seen [-].
        max_ik_error: Largest distance between hand reference and reached hand [m].
        clearances: Smallest gaps seen (rope to itself, ring, hands, table, stand) [m].
        max_turn_rate: Largest base angular speed seen [rad/s].
        ring_passes: How often the open rope passes through the ring's disk, at the start and at the end.
        scene: The scene at the end (trajectories, rope states).
        tree_text: The tree rendered as text at the end.
        tree_nodes: ``(depth, name)`` of every tree node.
        status_log: Node statuses, one dict per recorded tick (every ``scene.record_every``) and one at the end.
        timing: Wall time [s] spent in the behaviour tree's ticks (``tree_s``), in the control tick's own work
            (references, IK, measurements: ``control_s``), in MuJoCo's steps (``physics_s``), in the
            ``on_tick`` callback (``callback_s``) and in the identification (``identify_s``).
    """

    knot: str
    identity: OpenKnotIdentity
    success: bool
    log: EventLog
    failed_step: str | None
    reason: str
    sim_time: float
    wall_time: float
    max_stretch: float
    max_ik_error: float
    clearances: Clearances
    max_turn_rate: float
    ring_passes: tuple[int, int]
    scene: KnotScene
    tree_text: str
    tree_nodes: list[tuple[int, str]]
    disturbance: Disturbance | None = None
    status_log: list[dict[str, str]] = field(default_factory=list)
    timing: dict[str, float] = field(default_factory=dict)

    @property
    def steps(self) -> list[StepRecord]:
        return self.log.steps

    @property
    def fallbacks(self) -> list[FallbackEvent]:
        return self.log.fallbacks

    @property
    def grasps(self) -> list[GraspRecord]:
        return self.scene.world.grasps

    @property
    def fixture_events(self) -> list[FixtureEvent]:
        return self.scene.world.fixture_events

    @property
    def min_self_distance(self) -> float:
        return self.clearances.self_distance

    @property
    def rope_diameter(self) -> float:
        return 2 * self.scene.world.rope_spec.radius

    def export(self) -> dict:
        """JSON-ready dictionary (``knotfield tie --export``; see the module docs of :mod:`app.tie`)."""
        sc = self.scene
        names = list(sc.robot.joint_names)
        c = self.clearances
        return {
            "format": KNOT_FORMAT,
            "version": KNOT_VERSION,
            "units": dict(KNOT_UNITS),
            "knot": self.knot,
            "identified": self.identity.name,
            "certainty": self.identity.certainty,
            "certainty_threshold": CERTAIN,
            "identification": self.identity.to_dict(),
            "alexander": list(self.identity.alexander),
            "determinant": self.identity.determinant,
            "success": self.success,
            "failed_step": self.failed_step,
            "reason": self.reason,
            "disturbance": None if self.disturbance is None else self.disturbance.text,
            "physics": sc.world.physics(),
            "layout": asdict(sc.spec),
            "steps": [s.to_dict() for s in self.log.steps],
            "fallbacks": [f.to_dict() for f in self.log.fallbacks],
            "grasps": [asdict(g) for g in sc.world.grasps],
            "releases": [asdict(r) for r in sc.world.releases],
            "fixture": [e.to_dict() for e in sc.world.fixture_events],
            "clearances": {
                "rope_diameter_m": self.rope_diameter,
                "min_rope_self_distance_m": c.self_distance,
                "min_rope_self_distance_time_s": c.self_distance_time,
                "min_rope_self_distance_diameters": c.self_distance / self.rope_diameter,
                "min_rope_ring_distance_m": c.ring,
                "min_rope_hand_distance_m": c.hands,
                "min_rope_height_over_table_m": c.table,
                "min_rope_stand_distance_m": c.stand,
            },
            "sim_time": self.sim_time,
            "wall_time": self.wall_time,
            "max_edge_stretch": self.max_stretch,
            "max_ik_error": self.max_ik_error,
            "max_turn_rate": self.max_turn_rate,
            "ring_passes": list(self.ring_passes),
            "joint_trajectory": {"time": sc.times, "joint_names": names,
                                 "angles": [q.tolist() for q in sc.joints]},
            "hand_paths": {"time": sc.times, **{s: [p.tolist() for p in v] for s, v in sc.hand_log.items()}},
            "base_path": {"time": sc.times, "pose": [list(p) for p in sc.base_log]},
            "rope_final": sc.world.rope().tolist(),
            "rope_states": {"dt": sc.rope_every * sc.spec.control_dt, "vertices": [r.tolist() for r in sc.rope_log]},
            "tree": self.tree_text,
            "tree_nodes": [[d, n] for d, n in self.tree_nodes],
            "statuses": self.status_log,
        }


def _nudge_once(step: str, log: EventLog, speed: float) -> Callable:
    """During the first attempt of ``step``, push the hand out past the loop's rim and on through the loop's
    plane there (a disturbance shoving the arm aside): the insertion misses."""
    def nudge(insertion, x: np.ndarray, reference: np.ndarray) -> np.ndarray:
        if any(f.step == step for f in log.fallbacks):
            return reference
        loop = insertion.last_loop
        plane = loop.plane()
        rel = x - plane.centroid
        height = float(rel @ plane.normal)
        out = rel - height * plane.normal
        norm = float(np.linalg.norm(out))
        out = out / norm if norm > 1e-9 else plane.axis1
        radius = loop.outer_radius
        ahead = -np.sign(height) * plane.normal if height != 0 else plane.normal  # toward the plane
        push = ahead if norm > radius + 0.02 else out
        return x + speed * push  # the push replaces the field's step
    return nudge


def tie(knot: str, seed: int = 0, disturb: Disturbance | None = None, turn_base: bool = True,
        max_time: float = 120.0, layout: SceneSpec | None = None, rope: RopeSpec | None = None,
        world: WorldSpec | None = None, robot=None, on_tick: Callable[[KnotScene, dict], None] | None = None,
        faults: Faults | None = None, closures: int = CLOSURES, recipe: Recipe | None = None) -> TieResult:
    """Tie ``knot`` in simulation and identify what was tied.

    Args:
        knot: Recipe name ("0_1"/"unknot", "3_1", "4_1", "5_2", "7_3").
        seed: Seed of the identification's random closures and of the ring disturbance.
        disturb: Optional ring disturbance.
        turn_base: Use step 6.1 (turn base, the default); otherwise 6.1 fails and 6.2 (twist) runs.
        max_time: Give up after this much simulated time [s] (at most 600).
        layout: The scene; by default :class:`SceneSpec` with the recipe's ``layout`` changes.
        rope, world: The cord and the world (defaults: :class:`RopeSpec`, :class:`WorldSpec`).
        on_tick: Called after every control tick with the scene and the tree's statuses.
        faults: Forced faults (see :class:`Faults`).
        closures: Random closures of the identification.
        recipe: Use this recipe instead of the named one's (its ``knot`` must be ``knot``'s).
    """
    if not (0 < max_time <= 600):
        raise ValueError(f"max_time must lie in (0, 600] s, got {max_time}")
    wall = _time.perf_counter()
    rcp: Recipe = recipe or get_recipe(knot)
    if layout is None:
        layout = replace(SceneSpec(), **dict(rcp.layout))
    faults = faults or Faults()
    scene = KnotScene.create(layout, rope or RopeSpec(), world or WorldSpec(), robot)
    if disturb is not None:
        scene.ring_provider = disturb.provider(scene.ring(), layout.control_dt)
    link0 = ring_passes(scene.world.rope(), scene.ring().vertices)[1]
    log = EventLog.empty()
    gamma = layout.hand_speed * layout.control_dt
    nudge = {faults.miss: _nudge_once(faults.miss, log, gamma)} if faults.miss else None
    pull_limit = None
    if faults.loose:
        def pull_limit() -> float:
            return 0.01 if not any(f.kind.value == "retighten" for f in log.fallbacks) else rcp.tuning.pull_limit
    root = build_tree(rcp, scene, log, turn_base=turn_base, nudge=nudge, pull_limit=pull_limit,
                      short_turn=faults.short_turn, misjudge=faults.misjudge, undo=faults.undo)
    root.setup_with_descendants()
    statuses = StatusReader(root)
    dropped = faults.drop_at is None
    status_log: list[dict[str, str]] = []
    status = Status.RUNNING
    tree_s = advance_s = callback_s = 0.0
    clock = _time.perf_counter
    while scene.time < max_time:
        started = clock()
        root.tick_once()
        status = root.status
        recorded = scene.tick % scene.record_every == 0 or status != Status.RUNNING
        if recorded or on_tick is not None:
            now = statuses()
            if recorded:
                status_log.append(now)
        tree_s += clock() - started
        if status != Status.RUNNING:
            break
        if not dropped:
            active = scene.active
            if active is not None and active.step == "3" and active.action == "insertion" \
                    and scene.time - active.started > faults.drop_at:
                scene.world.release(active.arm)
                dropped = True
        started = clock()
        scene.advance()
        advance_s += clock() - started
        if on_tick is not None:
            started = clock()
            on_tick(scene, now)
            callback_s += clock() - started
    final = scene.world.rope()
    started = clock()
    identity = identify_open(final, tries=closures, seed=seed)
    timing = {"tree_s": tree_s, "control_s": advance_s - scene.physics_seconds, "physics_s": scene.physics_seconds,
              "callback_s": callback_s, "identify_s": clock() - started}
    finished = status == Status.SUCCESS
    success = finished and identity.is_certainly(rcp.knot)
    failed_step, reason = None, ""
    if not finished:
        failures = [s for s in log.steps if s.status == "FAILURE" and s.step != "6.1"]
        if status == Status.RUNNING:
            active = scene.active
            failed_step = active.step if active is not None else "time"
            reason = f"simulated time limit {max_time:g} s reached"
        elif failures:
            failed_step, reason = failures[-1].step, failures[-1].text
        else:
            failed_step, reason = "tree", "the behaviour tree failed"
    elif not success:
        failed_step = "identify"
        reason = (f"the rope is {identity.name} with certainty {identity.certainty:.2f} "
                  f"(needs {rcp.knot} with at least {CERTAIN:.2f})")
    link = (link0, ring_passes(final, scene.ring().vertices)[1])
    return TieResult(rcp.knot, identity, success, log, failed_step, reason, scene.time,
                     _time.perf_counter() - wall, scene.stretch_max, scene.ik_error_max, scene.clearances,
                     scene.yaw_rate_max, link, scene, render(root), structure(root), disturb, status_log, timing)


def write_export(result: TieResult, path: str) -> None:
    with open(path, "w") as handle:
        json.dump(result.export(), handle)


__all__ = ["CONDITION_TEXT", "Disturbance", "Faults", "TieResult", "tie", "write_export"]
