"""Counter-based Gaussian noise: the same numbers for a (seed, stream, step) anywhere.

Every sample is a pure function of its key and index (splitmix64 hashing and
Box-Muller), so a noisy trajectory is reproducible bit for bit whatever the
order, chunking, thread or machine that computes it. Compiled kernels (the
studies) call :func:`fill_normals` directly.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from . import checks
from .compiled import use_compiled

_U64 = numba.uint64
_TWO_PI = 2.0 * math.pi


@numba.njit(cache=True, inline="always")
def _mix(x):
    x = (x ^ (x >> _U64(30))) * _U64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> _U64(27))) * _U64(0x94D049BB133111EB)
    return x ^ (x >> _U64(31))


@numba.njit(cache=True)
def noise_key(seed, stream, step):
    """Key of one block of samples (one loop at one step of one trajectory)."""
    k = _mix(_U64(seed) + _U64(0x9E3779B97F4A7C15))
    k = _mix(k ^ (_U64(stream) * _U64(0xD1B54A32D192ED03)))
    return _mix(k ^ (_U64(step) * _U64(0x8CB92BA72F3D8DD7)))


@numba.njit(cache=True, inline="always")
def _uniform(key, i):
    """Uniform on (0, 1), never 0 (log-safe)."""
    bits = _mix(key + _U64(i) * _U64(0x9E3779B97F4A7C15)) >> _U64(11)
    return (float(bits) + 0.5) * (1.0 / 9007199254740992.0)


@numba.njit(cache=True)
def fill_normals(key, out):
    """Fill the 1-D array ``out`` with standard normal samples of block ``key``."""
    m = out.shape[0]
    for i in range((m + 1) // 2):
        radius = math.sqrt(-2.0 * math.log(_uniform(key, 2 * i)))
        angle = _TWO_PI * _uniform(key, 2 * i + 1)
        out[2 * i] = radius * math.cos(angle)
        if 2 * i + 1 < m:
            out[2 * i + 1] = radius * math.sin(angle)


@numba.njit(cache=True)
def _fill_block(seed, stream, step, out):
    fill_normals(noise_key(seed, stream, step), out)


def standard_normal(seed: int, stream: int, step: int, shape) -> np.ndarray:
    """Standard normal samples of block (seed, stream, step), reshaped to ``shape``."""
    for name, value in (("seed", seed), ("stream", stream), ("step", step)):
        checks.integer(name, value, 0, 2**63 - 1)
    out = np.empty(int(np.prod(shape)))
    if use_compiled():
        _fill_block(int(seed), int(stream), int(step), out)
    else:
        _fill_block_numpy(int(seed), int(stream), int(step), out)
    return out.reshape(shape)


# NumPy reference of the kernels above: the same integer hashing (exact), the
# same Box-Muller (equal to rounding in the last place at most).
_MASK = (1 << 64) - 1


def _mix_int(x: int) -> int:
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK
    return x ^ (x >> 31)


def _mix_array(x: np.ndarray) -> np.ndarray:
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


def _fill_block_numpy(seed: int, stream: int, step: int, out: np.ndarray) -> None:
    """NumPy reference of :func:`_fill_block`."""
    k = _mix_int((seed + 0x9E3779B97F4A7C15) & _MASK)
    k = _mix_int(k ^ ((stream * 0xD1B54A32D192ED03) & _MASK))
    key = _mix_int(k ^ ((step * 0x8CB92BA72F3D8DD7) & _MASK))
    m = out.shape[0]
    i = np.arange(2 * ((m + 1) // 2), dtype=np.uint64)
    bits = _mix_array(np.uint64(key) + i * np.uint64(0x9E3779B97F4A7C15)) >> np.uint64(11)
    uniform = (bits.astype(np.float64) + 0.5) * (1.0 / 9007199254740992.0)
    radius = np.sqrt(-2.0 * np.log(uniform[0::2]))
    angle = _TWO_PI * uniform[1::2]
    out[0::2] = (radius * np.cos(angle))[: (m + 1) // 2]
    out[1::2] = (radius * np.sin(angle))[: m // 2]
