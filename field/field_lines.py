"""Field lines of a loop, traced in one compiled batch, with |B| at every vertex."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numba
import numpy as np

from . import checks
from .compiled import use_compiled
from .kernels import _FASTMATH, _K, DEFAULT_CORE_RADIUS, _field_at, _parallel_lock, _soa, unit_field_numpy
from .loop import Loop

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


class LineEnd(enum.IntEnum):
    """Why a traced half-line ended."""

    CLOSED = 0  # came back to its seed: a closed field line
    LEFT_REGION = 1  # left the bounding box around the loop
    STEP_LIMIT = 2
    ZERO_FIELD = 3


@dataclass(frozen=True)
class FieldLines:
    """A batch of field lines, padded to a common length.

    Attributes:
        points: Vertices [m], shape (L, K, 3); line i uses ``points[i, :lengths[i]]``,
            ordered along B.
        magnitude: |B| [T] at each vertex, shape (L, K).
        lengths: Valid vertices per line, shape (L,).
        seeds: Seed points [m], shape (L, 3).
        ends: ``LineEnd`` codes of the backward and forward halves, shape (L, 2).
    """

    points: np.ndarray
    magnitude: np.ndarray
    lengths: np.ndarray
    seeds: np.ndarray
    ends: np.ndarray

    def __len__(self) -> int:
        return len(self.lengths)

    def line(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Vertices [m] and |B| [T] of line ``i``."""
        k = int(self.lengths[i])
        return self.points[i, :k], self.magnitude[i, :k]

    def segments(self) -> tuple[np.ndarray, np.ndarray]:
        """All lines as segments (S, 2, 3) [m] with |B| at both ends (S, 2) [T], for one draw call."""
        counts = np.maximum(self.lengths - 1, 0)
        if counts.sum() == 0:
            return np.zeros((0, 2, 3)), np.zeros((0, 2))
        line_index = np.repeat(np.arange(len(self.lengths)), counts)
        starts = np.concatenate([np.arange(c) for c in counts])
        a = self.points[line_index, starts]
        b = self.points[line_index, starts + 1]
        return np.stack([a, b], axis=1), np.stack(
            [self.magnitude[line_index, starts], self.magnitude[line_index, starts + 1]], axis=1
        )


@numba.njit(cache=True, fastmath=_FASTMATH)
def _trace_half(seed, sign, step, steps, vx, vy, vz, core, scale, lo, hi, out_points, out_mag, scratch):
    """Midpoint-rule trace along sign*B/|B| from seed; returns (vertices written, end code)."""
    bout = scratch[4:5, :3]
    x, y, z = seed[0], seed[1], seed[2]
    for k in range(steps + 1):
        _field_at(x, y, z, vx, vy, vz, core, scratch[0], scratch[1], scratch[2], scratch[3], bout, 0)
        bx, by, bz = bout[0, 0], bout[0, 1], bout[0, 2]
        norm = math.sqrt(bx * bx + by * by + bz * bz)
        out_points[k, 0] = x
        out_points[k, 1] = y
        out_points[k, 2] = z
        out_mag[k] = norm * scale
        if k > 0:
            if k > 8:
                dx, dy, dz = x - seed[0], y - seed[1], z - seed[2]
                if dx * dx + dy * dy + dz * dz < step * step:
                    out_points[k, 0], out_points[k, 1], out_points[k, 2] = seed[0], seed[1], seed[2]
                    out_mag[k] = out_mag[0]
                    return k + 1, 0
            if x < lo[0] or y < lo[1] or z < lo[2] or x > hi[0] or y > hi[1] or z > hi[2]:
                return k + 1, 1
        if k == steps:
            return k + 1, 2
        if not norm > 0.0:
            return k + 1, 3
        h = 0.5 * step * sign / norm
        mx, my, mz = x + h * bx, y + h * by, z + h * bz
        _field_at(mx, my, mz, vx, vy, vz, core, scratch[0], scratch[1], scratch[2], scratch[3], bout, 0)
        bx, by, bz = bout[0, 0], bout[0, 1], bout[0, 2]
        norm = math.sqrt(bx * bx + by * by + bz * bz)
        if not norm > 0.0:
            return k + 1, 3
        h = step * sign / norm
        x, y, z = x + h * bx, y + h * by, z + h * bz
    return steps + 1, 2


@numba.njit(cache=True, parallel=True)
def _trace(seeds, vertices, core_radius, scale, step, max_steps, lo, hi):
    vx, vy, vz, core = _soa(vertices, core_radius)
    count = seeds.shape[0]
    half = max_steps // 2
    width = 2 * half + 1
    points = np.zeros((count, width, 3))
    magnitude = np.zeros((count, width))
    lengths = np.zeros(count, dtype=np.int64)
    ends = np.zeros((count, 2), dtype=np.int64)
    for i in numba.prange(count):
        scratch = np.empty((5, max(3, vx.shape[0])))
        fwd_p = np.empty((max_steps + 1, 3))
        fwd_m = np.empty(max_steps + 1)
        bwd_p = np.empty((half + 1, 3))
        bwd_m = np.empty(half + 1)
        nf, ef = _trace_half(seeds[i], 1.0, step, half, vx, vy, vz, core, scale, lo, hi, fwd_p, fwd_m, scratch)
        nb = 1
        eb = ef
        if ef != 0:  # an open line: trace it backwards too
            nb, eb = _trace_half(seeds[i], -1.0, step, half, vx, vy, vz, core, scale, lo, hi, bwd_p, bwd_m, scratch)
        j = 0
        for k in range(nb - 1, 0, -1):
            points[i, j] = bwd_p[k]
            magnitude[i, j] = bwd_m[k]
            j += 1
        for k in range(nf):
            points[i, j] = fwd_p[k]
            magnitude[i, j] = fwd_m[k]
            j += 1
        lengths[i] = j
        ends[i, 0] = eb
        ends[i, 1] = ef
    return points, magnitude, lengths, ends


def _trace_half_numpy(seeds, sign, step, steps, vertices, core_radius, scale, lo, hi):
    """NumPy reference of :func:`_trace_half`, all seeds at once: points (L, steps+1, 3), |B|, counts, end codes."""
    count = len(seeds)
    points = np.zeros((count, steps + 1, 3))
    magnitude = np.zeros((count, steps + 1))
    written = np.zeros(count, dtype=np.int64)
    ends = np.full(count, int(LineEnd.STEP_LIMIT), dtype=np.int64)
    x = seeds.copy()
    live = np.arange(count)
    for k in range(steps + 1):
        b = unit_field_numpy(x[live], vertices, core_radius)
        norm = np.sqrt(np.einsum("ij,ij->i", b, b))
        points[live, k] = x[live]
        magnitude[live, k] = norm * scale
        written[live] = k + 1
        done = np.zeros(len(live), dtype=bool)
        if k > 0:
            if k > 8:
                gap = x[live] - seeds[live]
                closed = np.einsum("ij,ij->i", gap, gap) < step * step
                points[live[closed], k] = seeds[live[closed]]
                magnitude[live[closed], k] = magnitude[live[closed], 0]
                ends[live[closed]] = LineEnd.CLOSED
                done |= closed
            outside = ~done & (np.any(x[live] < lo, axis=1) | np.any(x[live] > hi, axis=1))
            ends[live[outside]] = LineEnd.LEFT_REGION
            done |= outside
        if k == steps:
            ends[live[~done]] = LineEnd.STEP_LIMIT
            break
        vanished = ~done & ~(norm > 0.0)
        ends[live[vanished]] = LineEnd.ZERO_FIELD
        done |= vanished
        live, b, norm = live[~done], b[~done], norm[~done]
        if not len(live):
            break
        middle = x[live] + (0.5 * step * sign / norm)[:, None] * b
        b = unit_field_numpy(middle, vertices, core_radius)
        norm = np.sqrt(np.einsum("ij,ij->i", b, b))
        vanished = ~(norm > 0.0)
        ends[live[vanished]] = LineEnd.ZERO_FIELD
        live, b, norm = live[~vanished], b[~vanished], norm[~vanished]
        x[live] = x[live] + (step * sign / norm)[:, None] * b
        if not len(live):
            break
    return points, magnitude, written, ends


def _trace_numpy(seeds, vertices, core_radius, scale, step, max_steps, lo, hi):
    """NumPy reference of :func:`_trace` (same arguments, same results to rounding)."""
    count = len(seeds)
    half = max_steps // 2
    width = 2 * half + 1
    points = np.zeros((count, width, 3))
    magnitude = np.zeros((count, width))
    lengths = np.zeros(count, dtype=np.int64)
    ends = np.zeros((count, 2), dtype=np.int64)
    forward = _trace_half_numpy(seeds, 1.0, step, half, vertices, core_radius, scale, lo, hi)
    backward = _trace_half_numpy(seeds, -1.0, step, half, vertices, core_radius, scale, lo, hi)
    for i in range(count):
        nf, ef = int(forward[2][i]), int(forward[3][i])
        nb, eb = (int(backward[2][i]), int(backward[3][i])) if ef != LineEnd.CLOSED else (1, ef)
        # Backwards half reversed (its seed left out), then the forward half from the seed.
        points[i, : nb - 1] = backward[0][i, nb - 1 : 0 : -1]
        magnitude[i, : nb - 1] = backward[1][i, nb - 1 : 0 : -1]
        points[i, nb - 1 : nb - 1 + nf] = forward[0][i, :nf]
        magnitude[i, nb - 1 : nb - 1 + nf] = forward[1][i, :nf]
        lengths[i] = nb - 1 + nf
        ends[i] = eb, ef
    return points, magnitude, lengths, ends


def seed_points(loop: Loop, count: int) -> np.ndarray:
    """``count`` seeds spread over the loop's centroid fan (a spanning surface).

    Every field line of a loop threads it, so seeds on a spanning surface
    reach every line; golden-ratio spacing spreads them around and out to the wire.
    """
    v = loop.vertices
    c = loop.centroid
    j = np.arange(count)
    position = (j * _GOLDEN) % 1.0 * len(v)
    i = np.floor(position).astype(int)
    t = (position - i)[:, None]
    rim = (1 - t) * v[i] + t * v[(i + 1) % len(v)]
    fraction = (0.1 + 0.85 * np.sqrt((j + 0.5) / count))[:, None]
    return c + fraction * (rim - c)


def field_lines(
    loop: Loop,
    count: int = 32,
    max_steps: int = 400,
    step: float | None = None,
    current: float = 1.0,
    region_scale: float = 2.5,
    core_radius: float = DEFAULT_CORE_RADIUS,
) -> FieldLines:
    """Trace ``count`` field lines of ``loop``, each up to ``max_steps`` steps in all.

    Seeds lie on the loop's spanning fan; each line is traced forwards (along
    B) and, unless it closed on itself, backwards, up to ``max_steps // 2``
    steps each way. A line ends when it returns to its seed, leaves the box
    ``region_scale`` times the loop's extent around its centroid, or runs out
    of steps.

    Args:
        step: Arc length per step [m]; default 1/40 of the loop's mean radius.
    """
    if not isinstance(loop, Loop):
        raise ValueError(f"loop must be a field.Loop, got {type(loop).__name__}")
    count = checks.integer("count", count, 0, checks.MAX_LINES)
    max_steps = checks.integer("max_steps", max_steps, 2, checks.MAX_STEPS)
    if count * max_steps > checks.MAX_STEPS * 10:
        raise ValueError(f"count x max_steps must be at most {checks.MAX_STEPS * 10} line vertices, "
                         f"got {count} x {max_steps}")
    step = checks.positive("step", loop.mean_radius / 40.0 if step is None else step)
    region_scale = checks.positive("region_scale", region_scale, unit="")
    current = checks.number("current", current, unit="A")
    core_radius = checks.positive("core_radius", core_radius)
    if current == 0:
        raise ValueError("current must be non-zero: a loop without current has no field lines")
    seeds = seed_points(loop, int(count))
    c = loop.centroid
    extent = loop.outer_radius
    lo, hi = c - region_scale * extent, c + region_scale * extent
    args = (seeds, loop.vertices, float(core_radius), abs(_K * current), float(step), int(max_steps), lo, hi)
    if use_compiled():
        with _parallel_lock:
            points, magnitude, lengths, ends = _trace(*args)
    else:
        points, magnitude, lengths, ends = _trace_numpy(*args)
    if current < 0:  # the lines are the same curves, ordered the other way
        points, magnitude = _reverse_valid(points, lengths), _reverse_valid(magnitude, lengths)
        ends = ends[:, ::-1].copy()
    return FieldLines(points, magnitude, lengths, seeds, ends)


def _reverse_valid(array: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    out = array.copy()
    for i, k in enumerate(lengths):
        out[i, :k] = array[i, :k][::-1]
    return out
