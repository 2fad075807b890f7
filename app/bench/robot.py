"""Robot benchmark: NAO arm IK and hand tracking.

Targets (issue "robots"): IK median under 100 us per cold solve (from the
neutral pose) and under 30 us per warm-started tracking point; a 400-point
track under 15 ms. Kernels are compiled (and cached on disk) before timing.
"""

from __future__ import annotations

import time

import numpy as np

from app.bench.common import median_p95, print_table, timings


def _row(name: str, samples_s: np.ndarray, target_s: float, scale: float, unit: str) -> list[str]:
    median, p95 = median_p95(samples_s)
    verdict = "ok" if median < target_s else "SLOW"
    return [name, f"{median * scale:.1f}", f"{p95 * scale:.1f}", f"< {target_s * scale:.0f} {unit}", verdict]


def main(quick: bool = False) -> int:
    from robots import front_loop, load_nao

    nao = load_nao()
    rng = np.random.default_rng(0)
    cold_count = 200 if quick else 2000
    repeats = 5 if quick else 50

    nao.solve_ik("left", nao.hand_position("left", nao.neutral()))
    nao.track("left", front_loop(nao, count=8)[:4])

    # Cold: targets are the hand positions of random in-limit arm configurations.
    cold, reached = np.empty(cold_count), 0
    for k in range(cold_count):
        side = ("left", "right")[k % 2]
        index = np.array([nao.joint_names.index(name) for name in nao.arm_joint_names(side)])
        q = nao.neutral()
        q[index] = rng.uniform(nao.limits[index, 0], nao.limits[index, 1])
        target = nao.hand_position(side, q)
        start = time.perf_counter()
        result = nao.solve_ik(side, target)
        cold[k] = time.perf_counter() - start
        reached += result.reached

    # The left half of the frontal loop (radius 0.08 m) at 400 points: the left hand reaches it all along.
    loop = front_loop(nao, radius=0.08, count=800)
    path = loop[nao.to_torso(loop)[:, 1] >= 0.0][:400]
    warm = []
    for _ in range(max(1, repeats // 10)):
        q = nao.neutral()
        for point in path:
            start = time.perf_counter()
            q = nao.solve_ik("left", point, q0=q).q
            warm.append(time.perf_counter() - start)
    tracks = timings(lambda: nao.track("left", path), repeats)
    trajectory = nao.track("left", path)

    print_table(
        f"NAO arm IK: {cold_count} cold targets, a {len(path)}-point track x {repeats}",
        ["", "median", "p95", "target", ""],
        [
            _row("cold solve_ik [us]", cold, 100e-6, 1e6, "us"),
            _row("warm solve_ik per point [us]", np.array(warm), 30e-6, 1e6, "us"),
            _row("track, per point [us]", tracks / len(path), 30e-6, 1e6, "us"),
            _row(f"track, {len(path)} points [ms]", tracks, 15e-3, 1e3, "ms"),
        ],
    )
    print(f"cold targets reached: {reached}/{cold_count} ({100 * reached / cold_count:.2f} %); "
          f"track all reached: {trajectory.all_reached}")
    return 0
