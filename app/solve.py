"""One recompute: from a state snapshot to everything the scene draws.

A thin composition of the ``field`` package (field lines, insertion) and the
``robots`` package (hand positions, IK along the path); no physics here.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

import field

from .state import Snapshot


@dataclass(frozen=True)
class ArmPlan:
    """The insertion of one hand and the joint trajectory that follows it.

    Attributes:
        side: "left" or "right".
        sign: Sign of the virtual current this hand follows.
        insertion: The field-following path from the hand's current position.
        trajectory: ``robots`` JointTrajectory along ``insertion.path``.
        reached: Per path point, whether IK reached it, shape (K,).
        crossing_distance: Distance from the loop's centroid to the crossing [m], or None.
    """

    side: str
    sign: float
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
        plans: One :class:`ArmPlan` per hand taking part.
        compute_ms: Wall time of :func:`solve` [ms].
    """

    loop: field.Loop
    segments: np.ndarray
    magnitude: np.ndarray
    plans: tuple[ArmPlan, ...]
    compute_ms: float


def solve(snapshot: Snapshot, robot) -> Solution:
    """Field lines, the insertion of each chosen hand, and IK along each path."""
    started = time.perf_counter()
    loop = snapshot.loop()
    if snapshot.show_lines and snapshot.line_count > 0:
        segments, magnitude = field.field_lines(loop, snapshot.line_count, 400).segments()
    else:
        segments, magnitude = np.zeros((0, 2, 3)), np.zeros((0, 2))
    plans = tuple(plan_arm(snapshot, robot, loop, side) for side in snapshot.sides())
    return Solution(loop, segments, magnitude, plans, 1e3 * (time.perf_counter() - started))


def plan_arm(snapshot: Snapshot, robot, loop: field.Loop, side: str) -> ArmPlan:
    """Insertion from ``side``'s hand as it is in ``snapshot.q``, then IK along the path."""
    start = robot.hand_position(side, snapshot.q)
    params = snapshot.params(side)
    insertion = field.insert(loop, start, params, snapshot.max_steps)
    trajectory = robot.track(side, insertion.path, snapshot.q)
    reached = np.asarray(trajectory.reached, dtype=bool)
    crossing = insertion.crossing_point
    distance = None if crossing is None else float(np.linalg.norm(crossing - loop.centroid))
    return ArmPlan(side, params.current, insertion, trajectory, reached, distance)
