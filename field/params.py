"""Parameters of the insertion controller ``x + gamma B_ab / |B_ab|`` (Marzinotto & Stork, Humanoids 2016,
Sec. "Virtual Magnetic Field-based Rope Insertion": gamma in "Adapting the Biot Savart Law for Control",
alpha and beta in "Parametrization for Planar Loops")."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class InsertionParams:
    """How the hand follows the loop's virtual field.

    Attributes:
        alpha: Weight [-] of the field components parallel to the loop's plane.
            ``alpha > beta`` moves the hand more along the plane before it
            crosses: it crosses closer to the centre and takes longer.
        beta: Weight [-] of the component normal to the loop's plane.
            ``beta > alpha`` crosses sooner, farther from the centre.
        gamma: Step length [m] per control tick (constant approach speed).
        current: Virtual current [A]. Only its sign changes the path (it
            flips the side of approach); its size scales |B| [T].
    """

    alpha: float = 1.0
    beta: float = 1.0
    gamma: float = 0.01
    current: float = 1.0

    def __post_init__(self) -> None:
        for name in ("alpha", "beta", "gamma", "current"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        if self.alpha < 0 or self.beta < 0:
            raise ValueError(f"alpha and beta must be >= 0, got alpha={self.alpha}, beta={self.beta}")
        if self.alpha == 0 and self.beta == 0:
            raise ValueError("alpha and beta cannot both be 0: the weighted field would vanish")
        if self.gamma <= 0:
            raise ValueError(f"gamma (step length) must be > 0 m, got {self.gamma}")
        if self.current == 0:
            raise ValueError("current must be non-zero: a loop without current has no field")
