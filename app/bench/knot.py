"""``knotfield bench knot``: wall time and real-time ratio of tying knots in simulation."""

from __future__ import annotations

import time


def main(quick: bool = False) -> int:
    from robots import load_nao
    from robots.knotting import tie

    robot = load_nao()
    robot.solve_ik("left", [0.13, 0.03, 0.45], robot.neutral())  # compile once, outside the timing
    knots = ("0_1", "3_1") if quick else ("0_1", "3_1", "4_1", "5_2", "7_3")
    print(f"{'knot':<6} {'identified':<10} {'ok':<4} {'sim [s]':>8} {'wall [s]':>9} {'x real time':>12} {'stretch':>8}"
          f" {'self-dist [mm]':>15} {'ring-dist [mm]':>15}")
    total = time.perf_counter()
    for knot in knots:
        r = tie(knot, robot=robot, max_time=80)
        print(f"{knot:<6} {r.identity.name:<10} {'yes' if r.success else 'no':<4} {r.sim_time:8.2f} "
              f"{r.wall_time:9.2f} {r.sim_time / r.wall_time:12.1f} {r.max_stretch:8.3f}"
              f" {1000 * r.min_self_distance:15.1f} {1000 * r.min_ring_distance:15.1f}")
    print(f"total wall {time.perf_counter() - total:.1f} s")
    return 0
