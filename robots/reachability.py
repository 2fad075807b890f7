"""Which hand reaches where.

Each hand reaches 0.14-0.22 m from its shoulder and crosses the midline by
only about 3.5 cm, so both hands share a thin slab in front of the chest
(|y| <= 0.035 m in the torso frame). Answers come from the IK itself (cold
solves with restarts), so they hold for the loaded description.
"""

from __future__ import annotations

import numpy as np

from robots.robot import SIDES, Robot

# Centre of a frontal target loop both hands can share, torso frame [m].
FRONT_LOOP_CENTRE = (0.14, 0.0, 0.095)


def reach_mask(robot: Robot, points) -> np.ndarray:
    """(N, 2) booleans: whether the left (column 0) and right (column 1) hand reaches each world point [m]."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    return np.array([[robot.solve_ik(side, p).reached for side in SIDES] for p in points], dtype=bool)


def reaching_sides(robot: Robot, point) -> tuple[str, ...]:
    """The hands ("left", "right") that reach the world ``point`` [m]: none, one or both."""
    mask = reach_mask(robot, point)[0]
    return tuple(side for side, reaches in zip(SIDES, mask) if reaches)


def assign_sides(robot: Robot, points) -> list[str | None]:
    """A hand for each world point [m]: the one on the point's side of the torso midline,
    else the other one if only it reaches, else None."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    mask = reach_mask(robot, points)
    lateral = robot.to_torso(points)[:, 1]
    hands: list[str | None] = []
    for y, (left, right) in zip(lateral, mask):
        own, other = ("left", "right") if y >= 0.0 else ("right", "left")
        reaches = {"left": left, "right": right}
        hands.append(own if reaches[own] else other if reaches[other] else None)
    return hands


def front_loop(robot: Robot, radius: float = 0.08, count: int = 64, centre=FRONT_LOOP_CENTRE) -> np.ndarray:
    """(count, 3) world points [m] of a circle in the frontal (y-z) plane in front of the chest.

    It starts at the top and goes over the left side first; the default centre
    makes a loop of radius up to about 0.09 m reachable all along, each hand
    taking its own side.
    """
    angles = np.linspace(0.0, 2.0 * np.pi, count, endpoint=False)
    circle = np.column_stack([np.zeros(count), radius * np.sin(angles), radius * np.cos(angles)])
    return robot.to_world(np.asarray(centre, dtype=float) + circle)
