"""The hybrid controller loop: tick the behaviour tree, advance the scene, verify, export.

:func:`tie` runs a recipe headless: every control tick the tree is ticked once
(the actions write references), then the scene advances the robot and the
physics. After the last step the rope's ends are closed far away and the knot
is identified from the rope's simulated shape; success means it is the knot
that was asked for.
"""

from __future__ import annotations

import json
import time as _time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

from py_trees.common import Status

from field import Loop, deformations

from .actions import StepRecord
from .identify import KnotIdentity, identify, ring_passes
from .recipes import Recipe
from .recipes import recipe as get_recipe
from .rope import RopeSpec
from .scene import Scene, SceneSpec
from .tree import build_tree, render, statuses


@dataclass(frozen=True)
class Disturbance:
    """A disturbance of the anchoring ring (paper, in-context experiments).

    Attributes:
        kind: "wave-perpendicular", "wave-parallel" or "motion".
        value: Amplitude/radius ratio [-] for waves; translation amplitude [m] for motion.
    """

    kind: str
    value: float

    @classmethod
    def parse(cls, text: str) -> Disturbance:
        kinds = ("wave-perpendicular", "wave-parallel", "motion")
        kind, sep, value = text.partition(":")
        if kind not in kinds or not sep:
            raise ValueError(f"disturbance must be KIND:VALUE with KIND one of {', '.join(kinds)}, got {text!r}")
        try:
            number = float(value)
        except ValueError:
            raise ValueError(f"disturbance value must be a number, got {value!r}") from None
        limit = 0.5 if kind.startswith("wave") else 0.05
        if not (0.0 <= number <= limit):
            raise ValueError(f"{kind} value must lie in [0, {limit}], got {number}")
        return cls(kind, number)

    def provider(self, ring: Loop, dt: float) -> Callable[[int], Loop]:
        if self.kind.startswith("wave"):
            return deformations.CosineWave(ring, self.value, self.kind.split("-")[1], dt=dt)
        return deformations.RigidMotion(ring, amplitude=(self.value, self.value, 0.0), angle_amplitude=0.1,
                                        period=6.0, dt=dt)


@dataclass
class TieResult:
    """Outcome of one run.

    Attributes:
        knot: Requested knot.
        identity: What the rope's final shape is.
        success: The identified knot equals the requested one.
        steps: The step log.
        sim_time: Simulated time [s].
        wall_time: Wall-clock time [s].
        max_stretch: Largest edge length / rest length seen [-].
        max_ik_error: Largest distance between hand reference and reached hand [m].
        min_self_distance: Smallest distance between non-adjacent rope edges (capsule axes) seen [m];
            >= about the rope diameter means the rope never passed through itself.
        min_ring_distance: Smallest distance between rope and ring axes seen [m].
        max_turn_rate: Largest base angular speed seen [rad/s].
        ring_passes: How often the open rope passes through the ring's disk, at the start and at the end
            (unsigned; step 3 threading Rf through the ring adds one).
        scene: The scene at the end (trajectories, rope states).
        tree_text: The tree rendered as text at the end.
        status_log: Node statuses, one dict per control tick.
    """

    knot: str
    identity: KnotIdentity
    success: bool
    steps: list[StepRecord]
    sim_time: float
    wall_time: float
    max_stretch: float
    max_ik_error: float
    min_self_distance: float
    min_ring_distance: float
    max_turn_rate: float
    ring_passes: tuple[int, int]
    scene: Scene
    tree_text: str
    status_log: list[dict[str, str]] = field(default_factory=list)

    def export(self) -> dict:
        """JSON-ready dictionary (see the CLI's --export)."""
        sc = self.scene
        names = list(sc.robot.joint_names)
        return {
            "knot": self.knot,
            "identified": self.identity.name,
            "alexander": list(self.identity.alexander),
            "determinant": self.identity.determinant,
            "success": self.success,
            "steps": [asdict(s) for s in self.steps],
            "sim_time": self.sim_time,
            "wall_time": self.wall_time,
            "max_edge_stretch": self.max_stretch,
            "min_rope_self_distance": self.min_self_distance,
            "min_rope_ring_distance": self.min_ring_distance,
            "max_turn_rate": self.max_turn_rate,
            "ring_passes": list(self.ring_passes),
            "joint_trajectory": {"time": sc.times, "joint_names": names,
                                 "angles": [q.tolist() for q in sc.joints]},
            "hand_paths": {"time": sc.times, **{s: [p.tolist() for p in v] for s, v in sc.hand_log.items()}},
            "base_path": {"time": sc.times, "pose": [list(p) for p in sc.base_log]},
            "rope_final": sc.world.rope().tolist(),
            "rope_states": {"dt": sc.rope_every * sc.spec.control_dt, "vertices": [r.tolist() for r in sc.rope_log]},
            "tree": self.tree_text,
            "statuses": self.status_log[:: sc.record_every],
        }


def tie(knot: str, seed: int = 0, disturb: Disturbance | None = None, turn_base: bool = True,
        drop_at: float | None = None, max_time: float = 120.0, scene_spec: SceneSpec | None = None,
        rope_spec: RopeSpec = RopeSpec(), robot=None, on_tick: Callable[[Scene, dict], None] | None = None
        ) -> TieResult:
    """Tie ``knot`` in simulation and identify what was tied.

    Args:
        knot: Recipe name ("0_1"/"unknot", "3_1", "4_1", "5_2", "7_3").
        seed: Seed of the identification's random projections and of the ring disturbance.
        disturb: Optional ring disturbance.
        turn_base: Use step 6.1 (turn base, the default: the hands hold the rope ends too far apart
            for the arms to swap them); otherwise 6.1 fails and 6.2 (twist) runs.
        drop_at: Force the inserting hand to drop the rope this long [s] into step 3.
        max_time: Give up after this much simulated time [s].
        scene_spec: The scene; by default :class:`SceneSpec` with the recipe's ``layout`` changes.
    """
    wall = _time.perf_counter()
    rcp: Recipe = get_recipe(knot)
    if scene_spec is None:
        scene_spec = replace(SceneSpec(), **dict(rcp.layout))
    scene = Scene.create(scene_spec, rope_spec, robot)
    if disturb is not None:
        scene.ring_provider = disturb.provider(scene.ring(), scene_spec.control_dt)
    link0 = ring_passes(scene.world.rope(), scene.ring().vertices)[1]
    log: list[StepRecord] = []
    root = build_tree(rcp, scene, log, turn_base=turn_base)
    root.setup_with_descendants()
    dropped = {"done": drop_at is None}
    status_log: list[dict[str, str]] = []
    status = Status.RUNNING
    while scene.time < max_time:
        root.tick_once()
        status = root.status
        status_log.append(statuses(root))
        if status != Status.RUNNING:
            break
        if not dropped["done"]:
            running = [n for n in root.iterate() if n.status == Status.RUNNING and n.name.startswith("3 insert")]
            if running and scene.time - running[0].started > drop_at:
                scene.world.release("right")
                dropped["done"] = True
        scene.advance()
        if on_tick:
            on_tick(scene, status_log[-1])
    final = scene.world.rope()
    identity = identify(final, seed=seed, closure="tangent")
    success = status == Status.SUCCESS and identity.name == rcp.knot
    link = (link0, ring_passes(final, scene.ring().vertices)[1])
    return TieResult(rcp.knot, identity, success, log, scene.time, _time.perf_counter() - wall,
                     scene.stretch_max, scene.ik_error_max, scene.self_distance_min, scene.ring_distance_min,
                     scene.yaw_rate_max, link, scene, render(root), status_log)


def write_export(result: TieResult, path: str) -> None:
    with open(path, "w") as handle:
        json.dump(result.export(), handle)
