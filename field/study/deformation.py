"""The deformation-robustness study (paper Sec. V-A-2): many noisy insertions, compiled.

A circular planar loop (radius R in the nominal plane through ``centre`` with
unit normal ``axis``) is perturbed afresh at every control tick: every vertex
of the *nominal* loop moves by

- ``"isotropic"``: sigma * N(0, 1) along x, y and z, or
- ``"cylindrical"``: sigma * N(0, 1) along its radial direction and sigma *
  N(0, 1) along ``axis``.

From ``start`` the hand follows ``gamma * B_ab / |B_ab|`` of the loop as it is
at that tick, ``B_ab = alpha B_parallel + beta B_normal``. The split plane is
the nominal plane (``plane="nominal"``, the authors' scripts weight the fixed
x, y and z components) or the noisy loop's best-fit plane of that tick
(``plane="fitted"``, what :func:`field.insert` does with a loop provider).

Metrics, all relative to the nominal plane and centre:

- delay: moves until the hand first reaches or crosses the plane (the side of
  ``start`` changes or the signed height is exactly 0);
- quality: distance from ``centre`` of the crossing point, interpolated
  linearly between the two positions that straddle the plane;
- outcome: success (crossed at quality < R), outside (crossed at >= R), no
  crossing within ``max_steps`` moves, or a vanishing field.

Noise is counter-based (:mod:`field.noise`): the sample block of trajectory
``j`` at tick ``k`` is ``noise_key(seed, j, k)``, laid out like
:func:`field.noise.standard_normal` with shape ``(n, 3)`` (isotropic) or
``(n, 2)`` (radial, normal). A trajectory's result is therefore a pure function
of (settings, seed, j), identical in any chunking, process or machine with the
same CPU features. The same streams ``j`` are used at every noise level and
alpha/beta pair (common random numbers): comparisons between settings are
paired, which only makes their independent-sample error bars conservative.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from dataclasses import field as dc_field

import numba
import numpy as np

from .. import checks
from ..insertion import _weighted_direction
from ..kernels import _FASTMATH, DEFAULT_CORE_RADIUS, _field_at
from ..noise import fill_normals, noise_key

NOISE_KINDS = ("isotropic", "cylindrical")
PLANES = ("nominal", "fitted")

SUCCESS, OUTSIDE, NO_CROSSING, ZERO_FIELD = 0, 1, 2, 3
OUTCOMES = ("success", "outside", "no_crossing", "zero_field")


def circle_vertices(radius: float = 1.0, spacing: float = 0.1, clockwise: bool = True) -> np.ndarray:
    """The authors' discretised circle: vertex i at angle -/+ i*spacing for i*spacing <= 2 pi.

    With ``spacing = 0.1`` that is 63 vertices (0, 0.1, ..., 6.2 rad; the
    closing segment spans the remaining 0.083 rad). ``clockwise`` seen from +z
    (the default, as in the authors' scripts) makes B at the centre point -z,
    so a path from a start above the plane is drawn down through the loop.
    """
    checks.number("radius", radius, 0.0, checks.MAX_COORDINATE, low_open=True, unit="m")
    smallest = 2 * math.pi / checks.MAX_VERTICES  # at most MAX_VERTICES vertices
    checks.number("vertex spacing", spacing, smallest, 2 * math.pi / 3, unit="rad")
    count = int(math.floor(2 * math.pi / spacing + 1e-9)) + 1
    if (count - 1) * spacing >= 2 * math.pi - 1e-9:
        count -= 1  # the last angle would repeat the first vertex
    theta = spacing * np.arange(count) * (-1.0 if clockwise else 1.0)
    return np.stack([radius * np.cos(theta), radius * np.sin(theta), np.zeros(count)], axis=1)


@dataclass(frozen=True)
class DeformationSetup:
    """Everything but the per-setting noise and weights; defaults are the authors' scripts."""

    radius: float = 1.0
    spacing: float = 0.1
    clockwise: bool = True
    start: tuple[float, float, float] = (2.0, 0.0, 2.0)
    gamma: float = 0.05
    max_steps: int = 200
    plane: str = "nominal"
    core_radius: float = DEFAULT_CORE_RADIUS

    def __post_init__(self) -> None:
        circle_vertices(self.radius, self.spacing)  # validates both
        start = tuple(float(v) for v in checks.coordinates("start", self.start, "(3,)"))
        if start[2] == 0.0:
            raise ValueError("start must not lie in the loop's plane (z = 0): it has no side to approach from")
        object.__setattr__(self, "start", start)
        checks.positive("gamma (step length)", self.gamma)
        checks.integer("max_steps", self.max_steps, 1, checks.MAX_STEPS)
        checks.choice("plane", self.plane, PLANES)
        checks.positive("core_radius", self.core_radius)

    def vertices(self) -> np.ndarray:
        return circle_vertices(self.radius, self.spacing, self.clockwise)

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Chunk:
    """One independent piece of work: trajectories ``first .. first+count-1`` of one setting."""

    noise: str
    sigma: float
    alpha: float
    beta: float
    first: int
    count: int
    seed: int
    setup: DeformationSetup = dc_field(default_factory=DeformationSetup)

    def __post_init__(self) -> None:
        if self.noise not in NOISE_KINDS:
            raise ValueError(f"noise must be one of {NOISE_KINDS}, got {self.noise!r}")
        if not (math.isfinite(self.sigma) and self.sigma >= 0):
            raise ValueError(f"sigma must be a finite number >= 0 m, got {self.sigma!r}")
        for name in ("alpha", "beta"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.alpha == 0 and self.beta == 0:
            raise ValueError("alpha and beta cannot both be 0")
        for name in ("first", "count", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
        if self.seed >= 2**64:
            raise ValueError(f"seed must be below 2**64, got {self.seed}")


@dataclass(frozen=True)
class ChunkResult:
    """Per-trajectory results of one chunk (index i is trajectory ``chunk.first + i``).

    Attributes:
        outcome: ``SUCCESS``, ``OUTSIDE``, ``NO_CROSSING`` or ``ZERO_FIELD`` (int8).
        delay: Moves until the plane was reached; -1 when it was not (int32).
        quality: Distance [m] of the crossing point from the centre; NaN without crossing.
        crossing: Crossing points [m], shape (count, 3); NaN without crossing.
    """

    chunk: Chunk
    outcome: np.ndarray
    delay: np.ndarray
    quality: np.ndarray
    crossing: np.ndarray


# ------------------------------------------------------------------ kernels
@numba.njit(cache=True, fastmath=_FASTMATH)
def _fitted_normal(vx, vy, vz):
    """Unit normal of the best-fit plane (smallest-eigenvalue eigenvector of the covariance)."""
    n = vx.shape[0]
    mx, my, mz = vx.mean(), vy.mean(), vz.mean()
    a11 = a22 = a33 = a12 = a13 = a23 = 0.0
    for i in range(n):
        dx, dy, dz = vx[i] - mx, vy[i] - my, vz[i] - mz
        a11 += dx * dx
        a22 += dy * dy
        a33 += dz * dz
        a12 += dx * dy
        a13 += dx * dz
        a23 += dy * dz
    off = a12 * a12 + a13 * a13 + a23 * a23
    if off == 0.0:  # already diagonal
        if a11 <= a22 and a11 <= a33:
            return 1.0, 0.0, 0.0
        if a22 <= a33:
            return 0.0, 1.0, 0.0
        return 0.0, 0.0, 1.0
    q = (a11 + a22 + a33) / 3.0
    p = math.sqrt(((a11 - q) ** 2 + (a22 - q) ** 2 + (a33 - q) ** 2 + 2.0 * off) / 6.0)
    b11, b22, b33 = (a11 - q) / p, (a22 - q) / p, (a33 - q) / p
    b12, b13, b23 = a12 / p, a13 / p, a23 / p
    det = b11 * (b22 * b33 - b23 * b23) - b12 * (b12 * b33 - b23 * b13) + b13 * (b12 * b23 - b22 * b13)
    r = min(1.0, max(-1.0, 0.5 * det))
    smallest = q + 2.0 * p * math.cos(math.acos(r) / 3.0 + 2.0 * math.pi / 3.0)
    # Rows of A - smallest I; the largest of their pairwise cross products spans the null space.
    # (Written out: numba types a loop over a tuple of tuples slowly, and compile time is start-up time.)
    u0, u1, u2 = a11 - smallest, a12, a13
    v0, v1, v2 = a12, a22 - smallest, a23
    w0, w1, w2 = a13, a23, a33 - smallest
    bx, by, bz = u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0
    best = bx * bx + by * by + bz * bz
    cx, cy, cz = u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0
    size = cx * cx + cy * cy + cz * cz
    if size > best:
        bx, by, bz, best = cx, cy, cz, size
    cx, cy, cz = v1 * w2 - v2 * w1, v2 * w0 - v0 * w2, v0 * w1 - v1 * w0
    size = cx * cx + cy * cy + cz * cz
    if size > best:
        bx, by, bz, best = cx, cy, cz, size
    norm = math.sqrt(best)
    if not norm > 0.0:
        return 0.0, 0.0, 1.0
    return bx / norm, by / norm, bz / norm


@numba.njit(cache=True, fastmath=_FASTMATH, nogil=True)
def _trajectory(j, seed, kind, sigma, alpha, beta, gamma, max_steps, start, nominal, radial, axis,
                centre, radius, plane_mode, core_radius, vx, vy, vz, core, normals, scratch, path, record):
    """One noisy insertion; returns (outcome, delay, crossing x, y, z, quality)."""
    n = nominal.shape[0]
    core_sq = core_radius * core_radius
    for i in range(n):
        vx[i] = nominal[i, 0]
        vy[i] = nominal[i, 1]
        vz[i] = nominal[i, 2]
    noisy = sigma > 0.0
    x, y, z = start[0], start[1], start[2]
    ax_, ay_, az_ = axis[0], axis[1], axis[2]
    height = (x - centre[0]) * ax_ + (y - centre[1]) * ay_ + (z - centre[2]) * az_
    side = 1.0 if height > 0.0 else -1.0
    if record:
        path[0, 0], path[0, 1], path[0, 2] = x, y, z
    for k in range(max_steps):
        if noisy or k == 0:
            if noisy:
                fill_normals(noise_key(seed, j, k), normals)
                if kind == 0:
                    for i in range(n):
                        vx[i] = nominal[i, 0] + sigma * normals[3 * i]
                        vy[i] = nominal[i, 1] + sigma * normals[3 * i + 1]
                        vz[i] = nominal[i, 2] + sigma * normals[3 * i + 2]
                else:
                    for i in range(n):
                        dr = sigma * normals[2 * i]
                        dn = sigma * normals[2 * i + 1]
                        vx[i] = nominal[i, 0] + dr * radial[i, 0] + dn * ax_
                        vy[i] = nominal[i, 1] + dr * radial[i, 1] + dn * ay_
                        vz[i] = nominal[i, 2] + dr * radial[i, 2] + dn * az_
            for i in range(n):
                m = i + 1 if i + 1 < n else 0
                dx, dy, dz = vx[m] - vx[i], vy[m] - vy[i], vz[m] - vz[i]
                core[i] = core_sq * (dx * dx + dy * dy + dz * dz)
        if plane_mode == 1:
            nx, ny, nz = _fitted_normal(vx, vy, vz)
        else:
            nx, ny, nz = ax_, ay_, az_
        _field_at(x, y, z, vx, vy, vz, core, scratch[0], scratch[1], scratch[2], scratch[3], scratch[4:5, :3], 0)
        wx, wy, wz, norm = _weighted_direction(scratch[4, 0], scratch[4, 1], scratch[4, 2], nx, ny, nz, alpha, beta)
        if not norm > 0.0 or not math.isfinite(norm):
            return 3, -1, np.nan, np.nan, np.nan, np.nan
        px, py, pz = x + gamma * wx / norm, y + gamma * wy / norm, z + gamma * wz / norm
        if record:
            path[k + 1, 0], path[k + 1, 1], path[k + 1, 2] = px, py, pz
        new_height = (px - centre[0]) * ax_ + (py - centre[1]) * ay_ + (pz - centre[2]) * az_
        if side * new_height <= 0.0:
            t = height / (height - new_height)
            cx = x + t * (px - x)
            cy = y + t * (py - y)
            cz = z + t * (pz - z)
            dx, dy, dz = cx - centre[0], cy - centre[1], cz - centre[2]
            quality = math.sqrt(dx * dx + dy * dy + dz * dz)
            return (0 if quality < radius else 1), k + 1, cx, cy, cz, quality
        x, y, z, height = px, py, pz, new_height
    return 2, -1, np.nan, np.nan, np.nan, np.nan


# ------------------------------------------------------------------ Python API
def _kernel_args(chunk_or_setting, setup: DeformationSetup):
    nominal = setup.vertices()
    centre = np.zeros(3)
    axis = np.array([0.0, 0.0, 1.0])
    radial = nominal - centre
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    kind = NOISE_KINDS.index(chunk_or_setting.noise)
    return (
        np.uint64(chunk_or_setting.seed), kind, float(chunk_or_setting.sigma), float(chunk_or_setting.alpha),
        float(chunk_or_setting.beta), float(setup.gamma), int(setup.max_steps), np.array(setup.start, dtype=np.float64),
        nominal, radial, axis, centre, float(setup.radius), PLANES.index(setup.plane), float(setup.core_radius),
    )


class _Scratch:
    """Per-thread scratch arrays of :func:`_trajectory` (``steps`` recorded path points)."""

    def __init__(self, args: tuple, steps: int) -> None:
        n = len(args[8])  # the nominal vertices
        self.arrays = (np.empty(n), np.empty(n), np.empty(n), np.empty(n),
                       np.empty(3 * n if args[1] == 0 else 2 * n), np.empty((5, max(n, 3))), np.empty((steps, 3)))

    def run(self, j: int, args: tuple, record: bool):
        return _trajectory(np.uint64(j), *args, *self.arrays, record)


def run_chunk(chunk: Chunk) -> ChunkResult:
    """Compute one chunk (any process, any machine): the unit of work of every scheduler.

    Its trajectories are split over ``numba.get_num_threads()`` threads (the
    compiled kernel releases the GIL); each is a pure function of its index, so
    the split changes no number.
    """
    args = _kernel_args(chunk, chunk.setup)
    count = int(chunk.count)
    outcome = np.empty(count, dtype=np.int8)
    delay = np.empty(count, dtype=np.int32)
    quality = np.empty(count)
    crossing = np.empty((count, 3))

    def work(block: np.ndarray) -> None:
        scratch = _Scratch(args, 1)
        for t in block.tolist():
            outcome[t], delay[t], crossing[t, 0], crossing[t, 1], crossing[t, 2], quality[t] = \
                scratch.run(chunk.first + t, args, False)

    threads = max(1, min(numba.get_num_threads(), count))
    blocks = np.array_split(np.arange(count), threads)
    if threads == 1:
        work(blocks[0])
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(work, blocks))
    return ChunkResult(chunk, outcome, delay, quality, crossing)


@dataclass(frozen=True)
class Paths:
    """Recorded paths of a few trajectories: ``paths[i, :lengths[i]]`` [m], up to the crossing."""

    paths: np.ndarray
    lengths: np.ndarray
    outcome: np.ndarray
    delay: np.ndarray
    quality: np.ndarray

    def path(self, i: int) -> np.ndarray:
        return self.paths[i, : int(self.lengths[i])]


def trajectory_paths(noise: str, sigma: float, alpha: float, beta: float, indices, seed: int = 0,
                     setup: DeformationSetup = DeformationSetup()) -> Paths:
    """The full paths of trajectories ``indices`` of one setting (same numbers as :func:`run_chunk`)."""
    idx = np.asarray(indices, dtype=np.int64)
    if idx.ndim != 1 or (idx < 0).any():
        raise ValueError("indices must be a 1-D sequence of non-negative integers")
    chunk = Chunk(noise, sigma, alpha, beta, 0, 0, seed, setup)  # validation
    args = _kernel_args(chunk, setup)
    steps = int(setup.max_steps) + 1
    paths = np.full((len(idx), steps, 3), np.nan)
    lengths = np.empty(len(idx), dtype=np.int64)
    outcome = np.empty(len(idx), dtype=np.int8)
    delay = np.empty(len(idx), dtype=np.int32)
    quality = np.empty(len(idx))
    scratch = _Scratch(args, steps)
    path = scratch.arrays[-1]
    for t, j in enumerate(idx.tolist()):
        path[:] = np.nan
        outcome[t], delay[t], _, _, _, quality[t] = scratch.run(j, args, True)
        # Up to the crossing; without one, every recorded point (a vanishing field stops early).
        length = delay[t] + 1 if delay[t] >= 0 else int(np.count_nonzero(~np.isnan(path[:, 0])))
        lengths[t] = length
        paths[t, :length] = path[:length]
    return Paths(paths, lengths, outcome, delay, quality)
