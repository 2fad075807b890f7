"""Biot-Savart kernels: plain functions of arrays, kept apart from the object API.

The field of a straight segment a -> b carrying current I at point x is exact
(Hanson & Hirshman 2002). With r1 = x - a, r2 = x - b and c = r1 x r2:

    B = mu0 I / (4 pi) * c * (|r1| + |r2|) (|r1||r2| - r1.r2) / (|r1||r2| (|c|^2 + (eps L)^2))

which is the familiar ``(|r1|+|r2|) c / (|r1||r2| (|r1||r2| + r1.r2))`` multiplied
through by ``|r1||r2| - r1.r2`` so that no difference of nearly equal numbers
sits in the denominator near the wire. ``eps`` is a core radius [m] and ``L``
the segment length: within ``eps`` of the wire the field falls smoothly to zero
like ``d / (d^2 + eps^2)`` (a wire of finite thickness), so points on or near the
wire give finite values, never NaN or inf. Far from the wire (d >> eps) the
relative change is (eps/d)^2, i.e. nothing at the default 1e-9 m.

Each kernel has two implementations of the same formula: a plain NumPy
reference (``*_numpy``: tests, and what serves while the compiled kernels are
being compiled, see :mod:`field.compiled`) and a numba kernel (parallel over
points where it pays, cached on disk so a second start pays no compile time).
The public functions (:func:`segment_field`, :func:`solid_angle`,
:func:`wire_distance`) pick one.

All take the loop as ``(n, 3)`` vertices, closed implicitly (segment i joins
vertex i to vertex i+1 mod n); fields are B [T] per unit of ``current`` [A].
"""

from __future__ import annotations

import math
import threading

import numba
import numpy as np

from .compiled import use_compiled

MU0 = 4e-7 * math.pi
"""Vacuum permeability [H/m] (the classical value the method is stated in)."""

DEFAULT_CORE_RADIUS = 1e-9
"""Wire core radius [m] used to regularise the field on and near the wire."""

_K = MU0 / (4.0 * math.pi)
_FASTMATH = {"reassoc", "contract", "nsz", "arcp"}  # no nnan/ninf: the guards must stay
_PARALLEL_MIN_POINTS = 256  # below this a thread launch costs more than it saves
_parallel_lock = threading.Lock()  # numba's workqueue layer is not re-entrant across threads


def segment_field_numpy(
    points: np.ndarray,
    vertices: np.ndarray,
    current: float = 1.0,
    core_radius: float = DEFAULT_CORE_RADIUS,
) -> np.ndarray:
    """B [T] at ``points (M, 3)`` [m] of the closed polyline ``vertices (n, 3)`` [m]."""
    return _K * current * unit_field_numpy(points, vertices, core_radius)


def unit_field_numpy(points: np.ndarray, vertices: np.ndarray, core_radius: float) -> np.ndarray:
    """``B / (mu0 I / 4 pi)`` [1/m] at ``points (M, 3)``: the sum the compiled ``_field_at`` accumulates."""
    # Chunked over points so the (M, n, 3) temporaries stay around 100 MB at most.
    chunk = max(1, 2_000_000 // len(vertices))
    if len(points) > chunk:
        return np.concatenate(
            [unit_field_numpy(points[i : i + chunk], vertices, core_radius) for i in range(0, len(points), chunk)]
        )
    a = vertices
    b = np.roll(vertices, -1, axis=0)
    length_sq = np.einsum("ij,ij->i", b - a, b - a)
    r1 = points[:, None, :] - a[None, :, :]
    r2 = points[:, None, :] - b[None, :, :]
    n1 = np.linalg.norm(r1, axis=2)
    n2 = np.linalg.norm(r2, axis=2)
    c = np.cross(r1, r2)
    c_sq = np.einsum("mnk,mnk->mn", c, c)
    dot = np.einsum("mnk,mnk->mn", r1, r2)
    n12 = n1 * n2
    denominator = np.maximum(n12 * (c_sq + core_radius**2 * length_sq[None, :]), 1e-300)
    factor = (n1 + n2) * (n12 - dot) / denominator
    return np.einsum("mn,mnk->mk", factor, c)


@numba.njit(cache=True, fastmath=_FASTMATH, inline="always")
def _field_at(x, y, z, vx, vy, vz, core_sq_len_sq, rx, ry, rz, rn, out, j):
    """Accumulate B/(_K I) at one point into out[j]; r* are scratch of length n."""
    n = vx.shape[0]
    # |x - v_i| once per vertex: segment i reuses it as r1 and segment i-1 as r2.
    for i in range(n):
        dx = x - vx[i]
        dy = y - vy[i]
        dz = z - vz[i]
        rx[i] = dx
        ry[i] = dy
        rz[i] = dz
        rn[i] = math.sqrt(dx * dx + dy * dy + dz * dz)
    bx = 0.0
    by = 0.0
    bz = 0.0
    for i in range(n):
        k = i + 1 if i + 1 < n else 0
        ax, ay, az, n1 = rx[i], ry[i], rz[i], rn[i]
        cx_, cy_, cz_, n2 = rx[k], ry[k], rz[k], rn[k]
        cx = ay * cz_ - az * cy_
        cy = az * cx_ - ax * cz_
        cz = ax * cy_ - ay * cx_
        n12 = n1 * n2
        dot = ax * cx_ + ay * cy_ + az * cz_
        denominator = n12 * (cx * cx + cy * cy + cz * cz + core_sq_len_sq[i])
        if denominator < 1e-300:
            denominator = 1e-300
        f = (n1 + n2) * (n12 - dot) / denominator
        bx += f * cx
        by += f * cy
        bz += f * cz
    out[j, 0] = bx
    out[j, 1] = by
    out[j, 2] = bz


@numba.njit(cache=True, fastmath=_FASTMATH)
def _soa(vertices, core_radius):
    n = vertices.shape[0]
    vx = np.ascontiguousarray(vertices[:, 0])
    vy = np.ascontiguousarray(vertices[:, 1])
    vz = np.ascontiguousarray(vertices[:, 2])
    core = np.empty(n)
    for i in range(n):
        k = i + 1 if i + 1 < n else 0
        dx = vx[k] - vx[i]
        dy = vy[k] - vy[i]
        dz = vz[k] - vz[i]
        core[i] = core_radius * core_radius * (dx * dx + dy * dy + dz * dz)
    return vx, vy, vz, core


@numba.njit(cache=True, fastmath=_FASTMATH)
def _field_serial(points, vertices, scale, core_radius):
    vx, vy, vz, core = _soa(vertices, core_radius)
    n = vx.shape[0]
    m = points.shape[0]
    out = np.empty((m, 3))
    rx = np.empty(n)
    ry = np.empty(n)
    rz = np.empty(n)
    rn = np.empty(n)
    for j in range(m):
        _field_at(points[j, 0], points[j, 1], points[j, 2], vx, vy, vz, core, rx, ry, rz, rn, out, j)
    for j in range(m):
        for d in range(3):
            out[j, d] *= scale
    return out


@numba.njit(cache=True, fastmath=_FASTMATH, parallel=True)
def _field_parallel(points, vertices, scale, core_radius):
    vx, vy, vz, core = _soa(vertices, core_radius)
    n = vx.shape[0]
    m = points.shape[0]
    out = np.empty((m, 3))
    chunk = 64
    n_chunks = (m + chunk - 1) // chunk
    for c in numba.prange(n_chunks):
        rx = np.empty(n)
        ry = np.empty(n)
        rz = np.empty(n)
        rn = np.empty(n)
        stop = min(m, (c + 1) * chunk)
        for j in range(c * chunk, stop):
            _field_at(points[j, 0], points[j, 1], points[j, 2], vx, vy, vz, core, rx, ry, rz, rn, out, j)
            for d in range(3):
                out[j, d] *= scale
    return out


def segment_field(
    points: np.ndarray,
    vertices: np.ndarray,
    current: float = 1.0,
    core_radius: float = DEFAULT_CORE_RADIUS,
) -> np.ndarray:
    """B [T] at ``points (M, 3)`` [m] of the closed polyline ``vertices (n, 3)`` [m], compiled when ready."""
    points, vertices = _f64(points), _f64(vertices)
    if not use_compiled():
        return segment_field_numpy(points, vertices, current, core_radius)
    scale = _K * float(current)
    if points.shape[0] < _PARALLEL_MIN_POINTS:
        return _field_serial(points, vertices, scale, float(core_radius))
    with _parallel_lock:
        return _field_parallel(points, vertices, scale, float(core_radius))


@numba.njit(cache=True, fastmath=_FASTMATH)
def _solid_angle_at(x, y, z, vx, vy, vz, cx, cy, cz):
    """Solid angle [sr] of the fan of triangles (centroid, v_i, v_i+1) seen from a point.

    Van Oosterom & Strackee's formula per triangle. It is continuous except
    across the fan itself, where it jumps by 4 pi: a spanning surface of the
    loop, so a jump means the point passed through the loop.
    """
    n = vx.shape[0]
    ax = cx - x
    ay = cy - y
    az = cz - z
    na = math.sqrt(ax * ax + ay * ay + az * az)
    total = 0.0
    for i in range(n):
        k = i + 1 if i + 1 < n else 0
        bx = vx[i] - x
        by = vy[i] - y
        bz = vz[i] - z
        ex = vx[k] - x
        ey = vy[k] - y
        ez = vz[k] - z
        nb = math.sqrt(bx * bx + by * by + bz * bz)
        ne = math.sqrt(ex * ex + ey * ey + ez * ez)
        triple = ax * (by * ez - bz * ey) + ay * (bz * ex - bx * ez) + az * (bx * ey - by * ex)
        denominator = (
            na * nb * ne
            + (ax * bx + ay * by + az * bz) * ne
            + (ax * ex + ay * ey + az * ez) * nb
            + (bx * ex + by * ey + bz * ez) * na
        )
        total += 2.0 * math.atan2(triple, denominator)
    return total


@numba.njit(cache=True, fastmath=_FASTMATH)
def _wire_distance_at(x, y, z, vx, vy, vz):
    """Shortest distance [m] from a point to the closed polyline."""
    n = vx.shape[0]
    best = np.inf
    for i in range(n):
        k = i + 1 if i + 1 < n else 0
        sx = vx[k] - vx[i]
        sy = vy[k] - vy[i]
        sz = vz[k] - vz[i]
        px = x - vx[i]
        py = y - vy[i]
        pz = z - vz[i]
        t = (px * sx + py * sy + pz * sz) / (sx * sx + sy * sy + sz * sz)
        t = min(1.0, max(0.0, t))
        dx = px - t * sx
        dy = py - t * sy
        dz = pz - t * sz
        best = min(best, dx * dx + dy * dy + dz * dz)
    return math.sqrt(best)


@numba.njit(cache=True)
def _solid_angles(points, vertices):
    vx, vy, vz, _ = _soa(vertices, 0.0)
    cx, cy, cz = vx.mean(), vy.mean(), vz.mean()
    out = np.empty(points.shape[0])
    for j in range(points.shape[0]):
        out[j] = _solid_angle_at(points[j, 0], points[j, 1], points[j, 2], vx, vy, vz, cx, cy, cz)
    return out


@numba.njit(cache=True)
def _wire_distances(points, vertices):
    vx, vy, vz, _ = _soa(vertices, 0.0)
    out = np.empty(points.shape[0])
    for j in range(points.shape[0]):
        out[j] = _wire_distance_at(points[j, 0], points[j, 1], points[j, 2], vx, vy, vz)
    return out


def solid_angle(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Solid angle [sr] subtended by the loop's centroid fan at ``points (M, 3)`` [m]."""
    points, vertices = _f64(points), _f64(vertices)
    return _solid_angles(points, vertices) if use_compiled() else solid_angle_numpy(points, vertices)


def wire_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance [m] from each of ``points (M, 3)`` to the closed polyline ``vertices``."""
    points, vertices = _f64(points), _f64(vertices)
    return _wire_distances(points, vertices) if use_compiled() else wire_distance_numpy(points, vertices)


def solid_angle_numpy(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """NumPy reference of :func:`solid_angle` (Van Oosterom & Strackee per fan triangle)."""
    a = vertices.mean(axis=0) - points  # (M, 3): to the fan's apex, the centroid
    b = vertices[None, :, :] - points[:, None, :]  # (M, n, 3)
    e = np.roll(b, -1, axis=1)
    na = np.linalg.norm(a, axis=1)[:, None]
    nb = np.linalg.norm(b, axis=2)
    ne = np.linalg.norm(e, axis=2)
    triple = np.einsum("mk,mnk->mn", a, np.cross(b, e))
    denominator = (na * nb * ne + np.einsum("mk,mnk->mn", a, b) * ne + np.einsum("mk,mnk->mn", a, e) * nb
                   + np.einsum("mnk,mnk->mn", b, e) * na)
    return 2.0 * np.arctan2(triple, denominator).sum(axis=1)


def wire_distance_numpy(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """NumPy reference of :func:`wire_distance`."""
    s = np.roll(vertices, -1, axis=0) - vertices  # (n, 3)
    p = points[:, None, :] - vertices[None, :, :]  # (M, n, 3)
    t = np.clip(np.einsum("mnk,nk->mn", p, s) / np.einsum("nk,nk->n", s, s), 0.0, 1.0)
    d = p - t[:, :, None] * s
    return np.sqrt(np.einsum("mnk,mnk->mn", d, d).min(axis=1))


def _f64(array) -> np.ndarray:
    return np.ascontiguousarray(array, dtype=np.float64)
