"""``biot_savart``: the loop's field at any points, validated, in tesla."""

from __future__ import annotations

import numpy as np

from . import checks
from .kernels import DEFAULT_CORE_RADIUS, segment_field
from .loop import Loop


def biot_savart(points, loop: Loop, current: float = 1.0, core_radius: float = DEFAULT_CORE_RADIUS) -> np.ndarray:
    """Magnetic flux density B [T] of ``current`` [A] flowing along ``loop``.

    Exact for the polyline (finite straight segments, mu0 = 4 pi 1e-7 H/m).
    Within ``core_radius`` [m] of the wire the field falls smoothly to 0, so
    points on the wire give finite values (see :mod:`field.kernels`).

    Args:
        points: One point (3,) or many (M, 3) [m].
        loop: The loop carrying the current, in the direction of its vertices.

    Returns:
        B with the shape of ``points``.
    """
    if not isinstance(loop, Loop):
        raise ValueError(f"loop must be a field.Loop, got {type(loop).__name__}")
    array = checks.coordinates("points", points, "(3,) or (M, 3)")
    single = array.ndim == 1
    batch = array[None, :] if single else array
    current = checks.number("current", current, unit="A")
    core_radius = checks.positive("core_radius", core_radius)
    b = segment_field(batch, loop.vertices, current, core_radius)
    return b[0] if single else b
