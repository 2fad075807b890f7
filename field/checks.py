"""Input checks of the field package: one place, one wording, one size limit per kind of size.

Numbers are Python or NumPy integers and floats (``np.float32(1.0)`` is a
number; ``True`` is not); whole numbers may also be given as integral floats
(``64.0``). Every check raises ``ValueError`` naming the argument, the bound
and the value given.

Size limits, refused before anything is allocated:

- :data:`MAX_VERTICES` vertices per loop (and per resampling);
- :data:`MAX_STEPS` control ticks per insertion, and steps per field line;
- :data:`MAX_LINES` field lines per call;
- :data:`MAX_COORDINATE` [m] on any coordinate: the segment formula's
  intermediate products grow like distance^6 and would overflow float64
  beyond about 1e51 m; 1e9 m (a million kilometres) is beyond any robot and
  keeps every intermediate finite.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

MAX_VERTICES = 100_000
MAX_STEPS = 1_000_000
MAX_LINES = 10_000
MAX_COORDINATE = 1e9  # [m]


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _show(bound: float) -> str:
    return str(int(bound)) if float(bound).is_integer() and abs(bound) < 1e15 else f"{bound:g}"


def _bounds(low, high, low_open: bool, high_open: bool) -> str:
    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{_show(low)}, {_show(high)}{')' if high_open else ']'}"
    if low is not None:
        return f"{'>' if low_open else '>='} {_show(low)}"
    return f"{'<' if high_open else '<='} {_show(high)}"


def number(name: str, value, low: float | None = None, high: float | None = None, *, low_open: bool = False,
           high_open: bool = False, unit: str = "") -> float:
    """``value`` as a finite float within the bounds, or ValueError naming ``name``."""
    unit = f" {unit}" if unit else ""
    if not _is_number(value) or not math.isfinite(float(value)):
        raise ValueError(f"{name} must be a finite number{unit}, got {value!r}")
    x = float(value)
    below = low is not None and (x <= low if low_open else x < low)
    above = high is not None and (x >= high if high_open else x > high)
    if below or above:
        raise ValueError(f"{name} must be {_bounds(low, high, low_open, high_open)}{unit}, got {value!r}")
    return x


def positive(name: str, value, unit: str = "m") -> float:
    """A finite number > 0 (a length [m] unless ``unit`` says otherwise)."""
    return number(name, value, 0.0, low_open=True, unit=unit)


def integer(name: str, value, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an int within [low, high] (integral floats accepted), or ValueError naming ``name``."""
    whole = isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))
    if not whole and _is_number(value) and math.isfinite(float(value)) and float(value).is_integer():
        whole = True
    if not whole:
        raise ValueError(f"{name} must be a whole number, got {value!r}")
    n = int(value)
    if (low is not None and n < low) or (high is not None and n > high):
        raise ValueError(f"{name} must be a whole number {_bounds(low, high, False, False)}, got {value!r}")
    return n


def choice(name: str, value, options) -> str:
    """``value`` if it is one of ``options``, or ValueError listing them."""
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"{name} must be one of {', '.join(repr(o) for o in options)}, got {value!r}")
    return value


def coordinates(name: str, value, shape: str = "(M, 3)") -> np.ndarray:
    """``value`` as a float64 array of 3-vectors [m]: finite, within :data:`MAX_COORDINATE`.

    ``shape`` is ``"(3,)"``, a stack such as ``"(M, 3)"``, or ``"(3,) or (M, 3)"``
    (the array is returned as given).
    """
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers of shape {shape} [m]") from None
    allowed = (1,) if shape == "(3,)" else (1, 2) if " or " in shape else (2,)
    if array.ndim not in allowed or array.shape[-1:] != (3,):
        raise ValueError(f"{name} must have shape {shape} [m], got {array.shape}")
    rows = array.reshape(-1, 3)
    finite = np.all(np.isfinite(rows), axis=1)
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        where = "" if array.ndim == 1 else f"[{i}]"
        raise ValueError(f"{name}{where} must be finite, got {rows[i].tolist()}")
    far = np.max(np.abs(rows), axis=1) > MAX_COORDINATE
    if far.any():
        i = int(np.flatnonzero(far)[0])
        where = "" if array.ndim == 1 else f"[{i}]"
        raise ValueError(f"{name}{where} lies beyond {MAX_COORDINATE:g} m from the origin, where the field "
                         f"cannot be computed reliably: got {rows[i].tolist()}")
    return array
