"""``biot_savart``: the loop's field at any points, validated, in tesla."""

from __future__ import annotations

import math

import numpy as np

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
    try:
        array = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("points must be numbers, shape (3,) or (M, 3)") from None
    single = array.ndim == 1
    batch = array[None, :] if single else array
    if batch.ndim != 2 or batch.shape[1] != 3:
        raise ValueError(f"points must have shape (3,) or (M, 3), got {array.shape}")
    if not np.all(np.isfinite(batch)):
        raise ValueError("points must be finite (found NaN or inf)")
    if isinstance(current, bool) or not math.isfinite(current):
        raise ValueError(f"current must be a finite number [A], got {current!r}")
    if not (math.isfinite(core_radius) and core_radius > 0.0):
        raise ValueError(f"core_radius must be a positive length [m], got {core_radius!r}")
    b = segment_field(batch, loop.vertices, current, core_radius)
    return b[0] if single else b
