"""Randomised trials: each trial's layout is drawn from the batch seed and its index, then tied and typed.

Distributions (independent; ``U(a, b)`` uniform), around the defaults of
:class:`~.scene.SceneSpec`, :class:`~.rope.RopeSpec` and :class:`~.rope.WorldSpec`:

- rope length: nominal x U(0.9, 1.1) (+-10 %);
- ring centre: nominal + U(-0.02, 0.02) m on each of x, y and z (+-2 cm);
- ring tilt: the normal tilted by U(0, 10) degrees about a horizontal axis at a U(0, 360) degree bearing;
- eye radius (the coil the cord lies in on the table, and the tray's rim round it): nominal x U(0.8, 1.2);
  the table top grows with it and NAO keeps 6.5 cm more clearance from the table's centre;
- stiffness (Young's modulus of the cord): nominal x U(0.7, 1.3) (+-30 %);
- grasp points (where each hand holds its end before step 6): nominal + U(-0.01, 0.01) m per axis, each hand.

A trial is a pure function of (knot, disturbance, batch seed, trial index):
the same rows come back from any scheduler. The identification's closures
use the trial's own seed.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from .rope import RopeSpec, WorldSpec
from .scene import SceneSpec

MAX_TRIALS = 10_000
ROBOT_CLEARANCE = 0.065  # NAO's torso axis to the table's edge [m]: chest 4.9 cm, the stand's post, 6 mm


@dataclass(frozen=True)
class Layout:
    """One trial's scene, cord and world."""

    scene: SceneSpec
    rope: RopeSpec
    world: WorldSpec
    draws: dict

    def describe(self) -> dict:
        return dict(self.draws)


def nominal(knot: str = "3_1") -> Layout:
    """The undisturbed, unrandomised layout of ``knot`` (its recipe's layout changes applied)."""
    from .recipes import recipe

    scene = replace(SceneSpec(), **dict(recipe(knot).layout))
    return Layout(scene, RopeSpec(), WorldSpec(), {})


def trial_seed(seed: int, trial: int) -> int:
    """The seed of trial ``trial`` of a batch seeded ``seed`` (identification closures, disturbance phase)."""
    return int(np.random.SeedSequence([int(seed), int(trial)]).generate_state(1)[0])


def randomised(knot: str, seed: int, trial: int) -> Layout:
    """Trial ``trial``'s layout of ``knot`` drawn from the batch ``seed`` (see the module docs)."""
    base = nominal(knot)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(trial), 1]))
    s, r, w = base.scene, base.rope, base.world
    length = s.rope_length * rng.uniform(0.9, 1.1)
    shift = rng.uniform(-0.02, 0.02, size=3)
    tilt = math.radians(rng.uniform(0.0, 10.0))
    bearing = rng.uniform(0.0, 2 * math.pi)
    axis = np.array([math.cos(bearing), math.sin(bearing), 0.0])
    n0 = np.asarray(s.ring_normal, float) / np.linalg.norm(s.ring_normal)
    normal = n0 * math.cos(tilt) + np.cross(axis, n0) * math.sin(tilt) + axis * (axis @ n0) * (1 - math.cos(tilt))
    eye = s.coil_radius * rng.uniform(0.8, 1.2)
    young = r.young * rng.uniform(0.7, 1.3)
    holds = tuple(tuple(float(a + v) for a, v in zip(base_shift, rng.uniform(-0.01, 0.01, size=3)))
                  for base_shift in s.hold_shift)  # around the recipe's own holds
    tray = eye + r.radius + 0.5 * w.margin
    table = tray + w.tray_height + 0.002
    centre = tuple(float(v) for v in np.asarray(s.ring_center) + shift)
    scene = replace(s, rope_length=float(length), ring_center=centre,
                    ring_normal=tuple(float(v) for v in normal), coil_radius=float(eye), hold_shift=holds,
                    base_clearance=float(table + ROBOT_CLEARANCE))
    world = replace(w, tray_radius=float(tray), table_radius=float(table))
    rope = replace(r, young=float(young))
    draws = {"rope_length_m": float(length), "ring_shift_m": shift.tolist(), "ring_tilt_deg": math.degrees(tilt),
             "ring_tilt_bearing_deg": math.degrees(bearing), "eye_radius_m": float(eye), "young_Pa": float(young),
             "hold_shift_m": [list(h) for h in holds]}
    return Layout(scene, rope, world, draws)


@dataclass(frozen=True)
class TrialTask:
    """What one trial runs (picklable: it travels to pool processes and Dask workers).

    Attributes:
        knot: Recipe name.
        disturbance: "none" or a :meth:`~.runner.Disturbance.parse` spec.
        seed: The batch seed.
        trial: Trial index (0-based).
        randomise: Draw the layout (False: the nominal layout, for checks).
        max_time: Simulated time limit [s].
    """

    knot: str
    disturbance: str
    seed: int
    trial: int
    randomise: bool = True
    max_time: float = 150.0


_ROBOT = None


def _robot():
    global _ROBOT  # one NAO model per process (loading and compiling it takes seconds)
    if _ROBOT is None:
        from robots import load_nao

        _ROBOT = load_nao()
    return _ROBOT


def run_trial(task: TrialTask) -> dict:
    """Tie one trial; the row of ``trials.json`` (every field deterministic but ``wall_s``)."""
    from .runner import Disturbance, tie

    layout = randomised(task.knot, task.seed, task.trial) if task.randomise else nominal(task.knot)
    disturb = None if task.disturbance == "none" else Disturbance.parse(task.disturbance)
    seed = trial_seed(task.seed, task.trial)
    result = tie(task.knot, seed=seed, disturb=disturb, max_time=task.max_time, layout=layout.scene,
                 rope=layout.rope, world=layout.world, robot=_robot())
    c = result.clearances
    return {
        "knot": result.knot,
        "disturbance": task.disturbance,
        "trial": task.trial,
        "seed": seed,
        "success": bool(result.success),
        "identified": result.identity.name,
        "certainty": float(result.identity.certainty),
        "sim_s": round(float(result.sim_time), 4),
        "wall_s": round(float(result.wall_time), 3),
        "failed_step": result.failed_step,
        "reason": result.reason,
        "fallbacks": ";".join(f"{f.kind.value}@{f.step}" for f in result.fallbacks),
        "min_self_distance_m": round(float(c.self_distance), 6),
        "min_self_distance_diameters": round(float(c.self_distance / result.rope_diameter), 4),
        "min_self_distance_time_s": round(float(c.self_distance_time), 4),
        "min_self_distance_step": c.self_distance_step,
        "max_edge_stretch": round(float(result.max_stretch), 4),
        "layout": layout.describe(),
    }


def wilson(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval (95 % by default) of a success rate ``successes / n``."""
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def summary(rows: list[dict]) -> list[dict]:
    """One entry per (knot, disturbance): trials, successes, rate, Wilson 95 % interval, median times,
    failures by step and fallbacks fired (counts)."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        groups.setdefault((row["knot"], row["disturbance"]), []).append(row)
    out = []
    for (knot, disturbance), group in groups.items():
        n = len(group)
        k = sum(1 for r in group if r["success"])
        lo, hi = wilson(k, n)
        failures: dict[str, int] = {}
        for r in group:
            if not r["success"]:
                failures[str(r["failed_step"])] = failures.get(str(r["failed_step"]), 0) + 1
        fallbacks: dict[str, int] = {}
        for r in group:
            for f in filter(None, r["fallbacks"].split(";")):
                kind = f.split("@")[0]
                fallbacks[kind] = fallbacks.get(kind, 0) + 1
        out.append({"knot": knot, "disturbance": disturbance, "trials": n, "successes": k, "rate": k / n,
                    "wilson_low": lo, "wilson_high": hi,
                    "median_sim_s": float(np.median([r["sim_s"] for r in group])),
                    "median_wall_s": float(np.median([r["wall_s"] for r in group])),
                    "median_certainty": float(np.median([r["certainty"] for r in group])),
                    "min_self_distance_diameters": float(min(r["min_self_distance_diameters"] for r in group)),
                    "failures_by_step": dict(sorted(failures.items())), "fallbacks": dict(sorted(fallbacks.items()))})
    return out


def settings(knots, disturbances, trials: int, seed: int, scheduler: str) -> dict:
    """The batch settings recorded in ``trials.json``."""
    layout = nominal(knots[0])
    return {"knots": list(knots), "disturbances": list(disturbances), "trials": trials, "seed": seed,
            "scheduler": scheduler, "randomisation": __doc__.split("Distributions")[1].split("A trial is")[0].strip(),
            "nominal": {"scene": asdict(layout.scene), "rope": asdict(layout.rope), "world": asdict(layout.world)}}
