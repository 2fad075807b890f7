"""Parameters of the insertion controller ``x + gamma B_ab / |B_ab|`` (Marzinotto & Stork, Humanoids 2016,
Sec. "Virtual Magnetic Field-based Rope Insertion": gamma in "Adapting the Biot Savart Law for Control",
alpha and beta in "Parametrization for Planar Loops")."""

from __future__ import annotations

from dataclasses import dataclass

from field import checks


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
        # Stored as plain floats: NumPy scalars are accepted, and the kernels get one type.
        object.__setattr__(self, "alpha", checks.number("alpha", self.alpha, 0.0))
        object.__setattr__(self, "beta", checks.number("beta", self.beta, 0.0))
        object.__setattr__(self, "gamma", checks.positive("gamma (step length)", self.gamma))
        object.__setattr__(self, "current", checks.number("current", self.current, unit="A"))
        if self.alpha == 0 and self.beta == 0:
            raise ValueError("alpha and beta cannot both be 0: the weighted field would vanish")
        if self.current == 0:
            raise ValueError("current must be non-zero: a loop without current has no field")
