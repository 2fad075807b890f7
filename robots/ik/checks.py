"""Checks of the values handed to the IK: shape and finiteness, with the value's name in the message."""

from __future__ import annotations

import math

import numpy as np

from robots.ik.exceptions import InvalidTarget


def finite_vector(value, name: str, size: int) -> np.ndarray:
    """``value`` as a new float array of shape (size,).

    Raises:
        InvalidTarget: Another shape, or a NaN or infinite entry.
    """
    array = np.array(value, dtype=float)
    if array.shape != (size,):
        raise InvalidTarget(f"{name} must have shape ({size},), got {array.shape}")
    if not math.isfinite(array.sum()):  # NaN and inf propagate through the sum (a cheap check)
        raise InvalidTarget(f"{name} must be finite, got {array.tolist()}")
    return array


def unit_direction(value, name: str = "pointing") -> np.ndarray:
    """``value`` (3,) scaled to unit length [-].

    Raises:
        InvalidTarget: Not a finite 3-vector, or zero.
    """
    direction = finite_vector(value, name, 3)
    norm = float(np.linalg.norm(direction))
    if norm == 0.0:
        raise InvalidTarget(f"{name} must be a non-zero direction")
    return direction / norm
