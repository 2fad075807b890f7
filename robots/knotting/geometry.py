"""Distances between polylines (capsule axes), as compiled kernels: the scene measures them every control tick.

Plain functions of arrays [m]; :func:`segment_distance` is the closest
distance between two segments (the standard clamped solution of the
two-parameter least-squares problem, e.g. Ericson, *Real-Time Collision
Detection*, 5.1.9).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _segment_distance(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz) -> float:
    """Closest distance between segments a-b and c-d [m]."""
    d1x, d1y, d1z = bx - ax, by - ay, bz - az
    d2x, d2y, d2z = dx - cx, dy - cy, dz - cz
    rx, ry, rz = ax - cx, ay - cy, az - cz
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    tiny = 1e-18
    if a <= tiny and e <= tiny:
        s = 0.0
        t = 0.0
    elif a <= tiny:
        s = 0.0
        t = min(max(f / e, 0.0), 1.0)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= tiny:
            t = 0.0
            s = min(max(-c / a, 0.0), 1.0)
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            denom = a * e - b * b
            s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > tiny else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((b - c) / a, 0.0), 1.0)
    px = ax + s * d1x - (cx + t * d2x)
    py = ay + s * d1y - (cy + t * d2y)
    pz = az + s * d1z - (cz + t * d2z)
    return math.sqrt(px * px + py * py + pz * pz)


@numba.njit(cache=True)
def _self_distance(p, skip):
    n = p.shape[0] - 1
    best = np.inf
    for i in range(n):
        for j in range(i + skip, n):
            d = _segment_distance(p[i, 0], p[i, 1], p[i, 2], p[i + 1, 0], p[i + 1, 1], p[i + 1, 2],
                                  p[j, 0], p[j, 1], p[j, 2], p[j + 1, 0], p[j + 1, 1], p[j + 1, 2])
            if d < best:
                best = d
    return best


@numba.njit(cache=True)
def _polyline_distance(a, b, closed_b):
    best = np.inf
    nb = b.shape[0] if closed_b else b.shape[0] - 1
    for i in range(a.shape[0] - 1):
        for j in range(nb):
            k = j + 1 if j + 1 < b.shape[0] else 0
            d = _segment_distance(a[i, 0], a[i, 1], a[i, 2], a[i + 1, 0], a[i + 1, 1], a[i + 1, 2],
                                  b[j, 0], b[j, 1], b[j, 2], b[k, 0], b[k, 1], b[k, 2])
            if d < best:
                best = d
    return best


def self_distance(points: np.ndarray, skip: int = 2) -> float:
    """Smallest distance between edges of the polyline ``points (n, 3)`` at least ``skip`` edges apart [m]."""
    p = np.ascontiguousarray(points, dtype=np.float64)
    return float(_self_distance(p, int(skip))) if len(p) - 1 > skip else math.inf


def polyline_distance(a: np.ndarray, b: np.ndarray, closed_b: bool = False) -> float:
    """Smallest distance between the edges of polyline ``a`` and polyline ``b`` [m] (``b`` closed if asked)."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    if len(a) < 2 or len(b) < 2:
        return math.inf
    return float(_polyline_distance(a, b, bool(closed_b)))
