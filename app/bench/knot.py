"""``knotfield bench knot``: the trefoil's real-time factor on one core, where the control tick's time goes,
and trials per minute on the process pool.

- Real-time factor: simulated time / wall time of whole ``tie("3_1")`` runs (the
  nominal layout), with this process pinned to one core (Linux). Target: >= 8x.
  The split: MuJoCo's steps, the behaviour tree's ticks, the control tick's own
  work (references, IK, the clearance measurements) and the identification.
  The baseline measured in the same run is the bare physics: MuJoCo stepping the
  same world (cord at rest in its tray, table, ring, stand) with nothing controlling it.
- Trials per minute: randomised trefoil trials on the local process pool (one
  worker per core), as ``knotfield tie 3_1 --trials N`` runs them.
"""

from __future__ import annotations

import os
import statistics
import time


def _pin_to_one_core() -> str:
    try:
        core = sorted(os.sched_getaffinity(0))[0]
        os.sched_setaffinity(0, {core})
        return f"pinned to core {core}"
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return "not pinned (no sched_setaffinity here)"


def _bare_physics(seconds: float) -> float:
    """Real-time factor of MuJoCo stepping the default world at its start (the cord at rest in its tray)."""
    from robots import load_nao
    from robots.knotting.scene import KnotScene

    scene = KnotScene.create(robot=load_nao())
    world = scene.world
    steps = int(round(seconds / world.spec.timestep))
    started = time.perf_counter()
    world.step(steps)
    return seconds / (time.perf_counter() - started)


def main(quick: bool = False) -> int:
    from app.study.runner import execute
    from robots import load_nao
    from robots.knotting import tie
    from robots.knotting.trials import TrialTask, run_trial

    pinned = _pin_to_one_core()
    robot = load_nao()
    tie("0_1", robot=robot, max_time=2.0)  # compile the kernels outside the timing
    repeats = 1 if quick else 3
    rows = []
    for _ in range(repeats):
        r = tie("3_1", robot=robot)
        rows.append((r.sim_time, r.wall_time, r.timing, r.success))
    bare = _bare_physics(5.0 if quick else 20.0)
    rtf = [s / w for s, w, _, _ in rows]
    print(f"trefoil, one core ({pinned}), {repeats} run(s), {rows[0][0]:.1f} s simulated each; "
          f"all tied: {all(ok for *_, ok in rows)}")
    print(f"  real-time factor: median {statistics.median(rtf):.1f}x (target >= 8x); runs "
          + ", ".join(f"{x:.1f}x" for x in rtf))
    timing = rows[len(rows) // 2][2]
    wall = rows[len(rows) // 2][1]
    for key, label in (("physics_s", "MuJoCo steps"), ("tree_s", "behaviour tree ticks"),
                       ("control_s", "control tick (refs, IK, clearances)"), ("identify_s", "identification")):
        print(f"  {label:<38} {timing[key]:6.2f} s ({100 * timing[key] / wall:4.1f} % of the wall time)")
    print(f"  baseline, bare physics of the same world: {bare:.1f}x real time "
          f"(the run's own physics: {rows[0][0] / timing['physics_s']:.1f}x)")
    # trials per minute on the pool: unpinned again, one worker per core
    try:
        os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))
    except (AttributeError, OSError):  # pragma: no cover
        pass
    n = 2 * (os.cpu_count() or 1) if quick else 4 * (os.cpu_count() or 1)
    tasks = [TrialTask("3_1", "none", 0, i) for i in range(n)]
    started = time.perf_counter()
    results = execute(run_trial, tasks, "processes", progress=False)
    seconds = time.perf_counter() - started
    ok = sum(r["success"] for r in results)
    print(f"trials on the process pool ({os.cpu_count()} workers): {n} randomised trefoil trials in {seconds:.1f} s "
          f"= {60 * n / seconds:.1f} trials/min ({ok}/{n} tied; includes starting the workers)")
    return 0
