"""``knotfield bench robot``: NAO arm IK, ours against pink on the same targets in the same run.

Cold solves: 2000 targets (200 with ``--quick``), the hand positions of random
in-limit arm configurations, alternating left and right, each solved from the
neutral pose by ``Robot.solve_ik`` (world frame, input checks included) and
by pink (``pink.Configuration``, a position-only ``FrameTask``,
``pink.solve_ik(..., solver="daqp")`` and ``integrate_inplace``) on the same
reduced Pinocchio arm model. Pink gets the same budget and strategy as ours:
at most ``MAX_ITERATIONS`` iterations from the neutral pose, then from each of
our restart seeds, stopping as soon as the hand is within
``POSITION_TOLERANCE``. The two solvers take each target in turn, so load on
the machine falls on both alike.

Tracking: the left half of the 0.08 m frontal circle at 400 points, each
point warm-started from the previous solution, and ``Robot.track`` over all of it.

Targets (issue 12): cold median >= 3x faster than pink with at least its
success rate; warm-started point < 50 us median; a 400-point track < 30 ms.
"""

from __future__ import annotations

import time

import numpy as np

from app.bench.common import median_p95, print_table, timings


class PinkArm:
    """Pink on one arm's reduced model, solving position-only targets with restarts."""

    def __init__(self, solver, q_neutral: np.ndarray) -> None:
        import pink
        from pink.tasks import FrameTask

        self._pink = pink
        self.model = solver.arm.model
        self.data = self.model.createData()
        self.frame = solver.arm.hand_frame
        # orientation_cost 0: position only; lm_damping 1: the same error-proportional damping as ours.
        self.task = FrameTask(self.frame, position_cost=1.0, orientation_cost=0.0, lm_damping=1.0)
        self.starts = [q_neutral, *solver.seeds]
        self.limits = None

    def solve(self, target: np.ndarray, tolerance: float, max_iterations: int) -> tuple[bool, np.ndarray]:
        import pinocchio as pin

        self.task.set_target(pin.SE3(np.eye(3), target))
        best_error, best_q = np.inf, self.starts[0]
        for start in self.starts:
            configuration = self._pink.Configuration(self.model, self.data, start)
            if self.limits is None:  # the configuration limit pink attaches to the model on first use
                self.limits = [self.model.configuration_limit]
            for iteration in range(max_iterations + 1):
                error = np.linalg.norm(configuration.get_transform_frame_to_world(self.frame).translation - target)
                if error <= tolerance:
                    return True, configuration.q
                if iteration == max_iterations:
                    break
                # dt = 1 s: the velocity limits (about 8 rad/s) never bind; only the joint limits do.
                velocity = self._pink.solve_ik(configuration, [self.task], 1.0, solver="daqp", limits=self.limits)
                configuration.integrate_inplace(velocity, 1.0)
            if error < best_error:
                best_error, best_q = error, configuration.q
        return False, best_q


def _row(name: str, samples_s: np.ndarray, target: str, scale: float, ok: bool | None) -> list[str]:
    median, p95 = median_p95(samples_s)
    verdict = "" if ok is None else ("ok" if ok else "MISSED")
    return [name, f"{median * scale:.1f}", f"{p95 * scale:.1f}", target, verdict]


def main(quick: bool = False) -> int:
    from robots import POSITION_TOLERANCE, front_loop, load_nao
    from robots.ik import MAX_ITERATIONS

    nao = load_nao()
    rng = np.random.default_rng(0)
    count = 200 if quick else 2000
    repeats = 5 if quick else 30
    sides = ("left", "right")
    index = {side: nao.arm_joint_indices(side) for side in sides}
    solvers = {side: nao.arm_solver(side) for side in sides}
    pinks = {side: PinkArm(solvers[side], nao.neutral()[index[side]]) for side in sides}

    ours, theirs = np.empty(count), np.empty(count)
    ours_reached = theirs_reached = theirs_in_limits = 0
    for k in range(count):
        side = sides[k % 2]
        q = nao.neutral()
        q[index[side]] = rng.uniform(nao.limits[index[side], 0], nao.limits[index[side], 1])
        target = nao.hand_position(side, q)
        started = time.perf_counter()
        result = nao.solve_ik(side, target)
        ours[k] = time.perf_counter() - started
        ours_reached += result.reached
        target_model = nao.to_root(target)  # pink works in the arm model's frame, as our solver does inside
        started = time.perf_counter()
        reached, q_pink = pinks[side].solve(target_model, POSITION_TOLERANCE, MAX_ITERATIONS)
        theirs[k] = time.perf_counter() - started
        theirs_reached += reached
        theirs_in_limits += solvers[side].limits.contains(q_pink)

    loop = front_loop(nao, radius=0.08, count=800)
    path = loop[nao.to_torso(loop)[:, 1] >= 0.0][:400]
    warm = []
    for _ in range(max(1, repeats // 10)):
        q = nao.neutral()
        for point in path:
            started = time.perf_counter()
            q = nao.solve_ik("left", point, q0=q).q
            warm.append(time.perf_counter() - started)
    tracks = timings(lambda: nao.track("left", path), repeats)
    trajectory = nao.track("left", path)

    speedup = float(np.median(theirs) / np.median(ours))
    ours_rate, theirs_rate = ours_reached / count, theirs_reached / count
    cold_ok = speedup >= 3.0 and ours_rate >= theirs_rate
    warm_ok = float(np.median(warm)) < 50e-6
    track_ok = float(np.median(tracks)) < 30e-3
    print_table(
        f"NAO arm IK: {count} cold targets from the neutral pose, a {len(path)}-point track x {repeats}",
        ["", "median", "p95", "target", ""],
        [
            _row("cold, ours [us]", ours, f">= 3x faster than pink: {speedup:.2f}x", 1e6, cold_ok),
            _row("cold, pink + daqp [us]", theirs, "(baseline, same run)", 1e6, None),
            _row("warm solve_ik per point [us]", np.array(warm), "< 50 us", 1e6, warm_ok),
            _row("track, per point [us]", tracks / len(path), "", 1e6, None),
            _row(f"track, {len(path)} points [ms]", tracks, "< 30 ms", 1e3, track_ok),
        ],
    )
    print(f"cold targets reached to {POSITION_TOLERANCE * 1e3:.1f} mm: ours {ours_reached}/{count} "
          f"({100 * ours_rate:.2f} %), pink {theirs_reached}/{count} ({100 * theirs_rate:.2f} %; "
          f"{theirs_in_limits} of its results within the limits); track all reached: {trajectory.all_reached}")
    ok = cold_ok and warm_ok and track_ok and trajectory.all_reached
    print("all targets met" if ok else "TARGET MISSED")
    return 0 if ok or quick else 1
