"""The paper's stopping experiment (Sec. V-A-1, Fig. 2): static loops, the |B|-drop stop.

Paths start on a ring on the side of each loop from which its field enters
(``-normal``, the normal oriented by the current's right-hand rule), follow B
and stop by the paper's rule (the first decrease of |B|). Reported per path:
where it stopped relative to the loop (distance from the centroid over the
mean radius) and whether it passed through (topological linking test,
independent of |B|).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..field_lines import FieldLines, field_lines
from ..insertion import Insertion, insert
from ..loop import Loop
from ..params import InsertionParams

SHAPES = ("planar", "folded", "double")


def study_loop(shape: str) -> Loop:
    """The paper's three static loops (radius 1 m): planar, folded by 90 degrees, two turns."""
    if shape == "planar":
        return Loop.circle(1.0, n=64)
    if shape == "folded":
        return Loop.folded(1.0, math.pi / 2, n=64)
    if shape == "double":
        return Loop.double(1.0, n=128)
    raise ValueError(f"unknown loop shape {shape!r}; choose from {SHAPES}")


def ring_starts(loop: Loop, count: int, height: float, ring_radius: float) -> np.ndarray:
    """``count`` starts on a ring ``height`` mean radii on the field's entry side, ``ring_radius`` mean radii wide."""
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise ValueError(f"the number of starts must be an integer >= 1, got {count!r}")
    for name, value in (("height", height), ("ring radius", ring_radius)):
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"start {name} must be a finite number >= 0 (in mean radii), got {value!r}")
    if height == 0:
        raise ValueError("start height must be > 0: starts in the loop's plane have no side")
    plane = loop.plane()
    size = loop.mean_radius
    phi = 2 * math.pi * np.arange(count) / count
    ring = np.cos(phi)[:, None] * plane.axis1 + np.sin(phi)[:, None] * plane.axis2
    return plane.centroid - height * size * plane.normal + ring_radius * size * ring


@dataclass(frozen=True)
class StoppingResult:
    """One loop's stopping paths and field lines."""

    shape: str
    loop: Loop
    starts: np.ndarray
    insertions: list[Insertion]
    lines: FieldLines

    def stop_ratios(self) -> np.ndarray:
        """Stop-point distance from the centroid over the mean radius [-], per path."""
        c, r = self.loop.centroid, self.loop.mean_radius
        return np.array([np.linalg.norm(i.stop_point - c) / r for i in self.insertions])


def stopping_study(
    shapes=SHAPES,
    starts: int = 8,
    height: float = 1.0,
    ring_radius: float = 0.6,
    gamma: float = 0.02,
    max_steps: int = 1000,
    lines: int = 24,
) -> list[StoppingResult]:
    """Run the stopping experiment on each of ``shapes`` (see module docs)."""
    params = InsertionParams(gamma=gamma)
    out = []
    for shape in shapes:
        loop = study_loop(shape)
        points = ring_starts(loop, starts, height, ring_radius)
        runs = [insert(loop, p, params, max_steps=max_steps, stopping="paper") for p in points]
        out.append(StoppingResult(shape, loop, points, runs, field_lines(loop, count=lines, max_steps=800)))
    return out
