"""One recompute: from a state snapshot to everything the scene draws.

A thin composition of the ``field`` package (field lines, insertion) and the
``robots`` package (hand positions, IK along the path); no physics here.

Every insertion starts from an explicit, stable place: each hand's start
point in the snapshot (its ready point in front of the robot, unless the user
dragged it), reached by IK from the standing pose. Where the robot happens to
be (after playing, live mode or teleoperation) never changes the insertion.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

import field
from robots.trajectory import limited_times

from .state import Snapshot


@dataclass(frozen=True)
class ArmPlan:
    """The insertion of one hand and the joint trajectory that follows it.

    Attributes:
        side: "left" or "right".
        sign: Sign of the virtual current this hand follows.
        start: Where the insertion starts: the hand in :attr:`Solution.start_q`, world frame [m].
        start_error: Distance [m] from the requested start point to :attr:`start` (IK could not reach it).
        insertion: The field-following path from :attr:`start`.
        trajectory: ``robots`` JointTrajectory along ``insertion.path``, timed from ``Solution.start_q`` at
            ``snapshot.speed_fraction`` of the velocity limits and at most ``snapshot.hand_speed`` at the hand.
        reached: Per path point, whether IK reached it, shape (K,).
        crossing_distance: Distance from the loop's centroid to the crossing [m], or None.
    """

    side: str
    sign: float
    start: np.ndarray
    start_error: float
    insertion: field.Insertion
    trajectory: object
    reached: np.ndarray
    crossing_distance: float | None


@dataclass(frozen=True)
class Solution:
    """Everything drawn after one recompute.

    Attributes:
        loop: The loop as it is now.
        segments: Field-line segments (S, 2, 3) [m]; magnitude: |B| at their ends (S, 2) [T].
        start_q: The configuration every insertion starts from [rad] (each hand at its start point).
        plans: One :class:`ArmPlan` per hand taking part.
        compute_ms: Wall time of :func:`solve` [ms].
    """

    loop: field.Loop
    segments: np.ndarray
    magnitude: np.ndarray
    start_q: np.ndarray
    plans: tuple[ArmPlan, ...]
    compute_ms: float


def start_pose(snapshot: Snapshot, robot) -> tuple[np.ndarray, dict[str, float]]:
    """The standing pose with each hand at its start point, and each hand's distance [m] from it."""
    q = robot.neutral()
    errors = {}
    for side in ("right", "left"):
        result = robot.solve_ik(side, snapshot.starts[side], q0=q)
        q, errors[side] = result.q, result.error
    return q, errors


def solve(snapshot: Snapshot, robot) -> Solution:
    """Field lines, the insertion of each chosen hand from its start, and IK along each path."""
    started = time.perf_counter()
    loop = snapshot.loop()
    if snapshot.show_lines and snapshot.line_count > 0:
        segments, magnitude = field.field_lines(loop, snapshot.line_count, 400).segments()
    else:
        segments, magnitude = np.zeros((0, 2, 3)), np.zeros((0, 2))
    q0, errors = start_pose(snapshot, robot)
    plans = tuple(plan_arm(snapshot, robot, loop, side, q0, errors[side]) for side in snapshot.sides())
    return Solution(loop, segments, magnitude, q0, plans, 1e3 * (time.perf_counter() - started))


def plan_arm(snapshot: Snapshot, robot, loop: field.Loop, side: str, q0: np.ndarray, start_error: float) -> ArmPlan:
    """Insertion from ``side``'s hand in ``q0``, then IK along the path, timed for a real robot."""
    start = robot.hand_position(side, q0)
    params = snapshot.params(side)
    insertion = field.insert(loop, start, params, snapshot.max_steps)
    tracked = robot.track(side, insertion.path, q0)
    # the hand-speed cap holds for both the commanded path and where the hand really goes
    hand_steps = np.maximum(*(np.linalg.norm(np.diff(np.vstack([start, path]), axis=0), axis=1)
                              for path in (insertion.path, tracked.hand_path)))
    times = limited_times(q0, tracked.positions, robot.velocity_limits, snapshot.speed_fraction, hand_steps,
                          snapshot.hand_speed)
    trajectory = dataclasses.replace(tracked, times=times)
    reached = np.asarray(trajectory.reached, dtype=bool)
    crossing = insertion.crossing_point
    distance = None if crossing is None else float(np.linalg.norm(crossing - loop.centroid))
    return ArmPlan(side, params.current, start, float(start_error), insertion, trajectory, reached, distance)
