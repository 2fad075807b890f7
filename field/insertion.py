"""Following the loop's field: one control tick, and whole insertions.

Controller (position based): from the hand's position x, the next reference is
``x + gamma * B_ab(x) / |B_ab(x)|`` with ``B_ab = alpha B_parallel + beta B_normal``
relative to the loop's best-fit plane.

Stopping rules (``stopping=``):

- ``"paper"``: stop as soon as |B| along the path decreases (the field peaks
  inside the loop). Simple, but it stops at once from a start where |B| first
  falls, and early when noise makes |B| fluctuate.
- ``"robust"`` (default): stop once the path has passed through the loop
  (topological test below) and |B| has since fallen ``hysteresis`` (a fraction)
  below its peak after the crossing. Noise before the crossing cannot stop it,
  and small fluctuations after it cannot either.

Both also stop on reaching the wire (closer than ``wire_tolerance``), on a
vanishing field, and after ``max_steps``.

Passing through is decided topologically: the solid angle subtended by the
loop's centroid fan jumps by 4 pi whenever the path crosses that spanning
surface; the signed count of jumps is the linking number of the path with the
loop (for any loop shape, planar or not; 2 through a two-turn loop).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np

from . import checks
from .compiled import use_compiled
from .field import biot_savart
from .kernels import (
    _FASTMATH,
    _K,
    DEFAULT_CORE_RADIUS,
    _field_at,
    _soa,
    _solid_angle_at,
    _wire_distance_at,
    solid_angle_numpy,
    unit_field_numpy,
    wire_distance_numpy,
)
from .loop import Loop
from .params import InsertionParams

StoppingRule = Literal["paper", "robust"]
LoopProvider = Callable[[int], Loop]


class StopReason(enum.StrEnum):
    """Why an insertion ended."""

    FIELD_PEAK = "field_peak"  # |B| stopped increasing (the switching condition)
    MAX_STEPS = "max_steps"
    WIRE = "wire"  # came within wire_tolerance of the wire
    ZERO_FIELD = "zero_field"  # the (weighted) field vanished: no direction to follow


_REASONS = (None, StopReason.FIELD_PEAK, StopReason.MAX_STEPS, StopReason.WIRE, StopReason.ZERO_FIELD)
_RULES = {"paper": 0, "robust": 1}

# state vector layout for the compiled stepper
_PEAK, _LINKING, _CROSS_INDEX, _CROSS_X, _CROSS_Y, _CROSS_Z = range(6)
_STATE_SIZE = 6


@dataclass(frozen=True)
class Insertion:
    """One insertion: the path the hand followed and why it stopped.

    Attributes:
        path: Hand positions [m], shape (K, 3); ``path[0]`` is the start and
            ``path[-1]`` the stop point.
        field_magnitude: |B| [T] at each path point, shape (K,).
        stop_reason: Why it stopped; None for a controller's result taken
            while it is still going.
        linking_number: Signed count of passes through the loop's spanning
            surface (+-1 through a simple loop, +-2 through a two-turn loop).
        crossing_point: Where the path last passed through [m], or None.
        crossing_index: Index of the first path point past that crossing, or None.
    """

    path: np.ndarray
    field_magnitude: np.ndarray
    stop_reason: StopReason | None
    linking_number: int
    crossing_point: np.ndarray | None
    crossing_index: int | None

    @property
    def stop_index(self) -> int:
        """Index of the stop point in ``path`` (the number of steps taken)."""
        return len(self.path) - 1

    @property
    def steps(self) -> int:
        return self.stop_index

    @property
    def stop_point(self) -> np.ndarray:
        return self.path[-1]

    @property
    def passed_through(self) -> bool:
        """The path passed through the loop (non-zero linking number)."""
        return self.linking_number != 0


@numba.njit(cache=True, fastmath=_FASTMATH)
def _weighted_direction(bx, by, bz, nx, ny, nz, alpha, beta):
    normal_part = bx * nx + by * ny + bz * nz
    wx = alpha * (bx - normal_part * nx) + beta * normal_part * nx
    wy = alpha * (by - normal_part * ny) + beta * normal_part * ny
    wz = alpha * (bz - normal_part * nz) + beta * normal_part * nz
    norm = math.sqrt(wx * wx + wy * wy + wz * wz)
    return wx, wy, wz, norm


@numba.njit(cache=True, fastmath=_FASTMATH)
def _fan_crossing(p, q, vx, vy, vz, cx, cy, cz, out):
    """Where the segment p -> q crosses the centroid fan (Moller-Trumbore); midpoint if none."""
    dx, dy, dz = q[0] - p[0], q[1] - p[1], q[2] - p[2]
    best_t = 2.0
    n = vx.shape[0]
    for i in range(n):
        k = i + 1 if i + 1 < n else 0
        e1x, e1y, e1z = vx[i] - cx, vy[i] - cy, vz[i] - cz
        e2x, e2y, e2z = vx[k] - cx, vy[k] - cy, vz[k] - cz
        hx = dy * e2z - dz * e2y
        hy = dz * e2x - dx * e2z
        hz = dx * e2y - dy * e2x
        det = e1x * hx + e1y * hy + e1z * hz
        if abs(det) < 1e-300:
            continue
        sx, sy, sz = p[0] - cx, p[1] - cy, p[2] - cz
        u = (sx * hx + sy * hy + sz * hz) / det
        if u < 0.0 or u > 1.0:
            continue
        qx = sy * e1z - sz * e1y
        qy = sz * e1x - sx * e1z
        qz = sx * e1y - sy * e1x
        v = (dx * qx + dy * qy + dz * qz) / det
        if v < 0.0 or u + v > 1.0:
            continue
        t = (e2x * qx + e2y * qy + e2z * qz) / det
        if 0.0 <= t <= 1.0 and t < best_t:
            best_t = t
    if best_t > 1.0:
        best_t = 0.5
    out[0] = p[0] + best_t * dx
    out[1] = p[1] + best_t * dy
    out[2] = p[2] + best_t * dz


@numba.njit(cache=True, fastmath=_FASTMATH)
def _step(k, path, bmag, omega, state, vx, vy, vz, core, normal, scale, alpha, beta, gamma,
          rule, hysteresis, wire_tolerance, max_steps, scratch):
    """Judge path[k] against the loop as it is at tick k; write path[k+1] or return a stop code.

    Returns 0 to go on, else 1 field peak, 2 max steps, 3 wire, 4 zero field.
    """
    x, y, z = path[k, 0], path[k, 1], path[k, 2]
    cx, cy, cz = vx.mean(), vy.mean(), vz.mean()
    _field_at(x, y, z, vx, vy, vz, core, scratch[0], scratch[1], scratch[2], scratch[3], scratch[4:5, :3], 0)
    bx, by, bz = scratch[4, 0] * scale, scratch[4, 1] * scale, scratch[4, 2] * scale
    bmag[k] = math.sqrt(bx * bx + by * by + bz * bz)
    omega[k] = _solid_angle_at(x, y, z, vx, vy, vz, cx, cy, cz)
    if k > 0:
        jump = omega[k] - omega[k - 1]
        if abs(jump) > 2.0 * math.pi:
            state[_LINKING] -= round(jump / (4.0 * math.pi))
            state[_CROSS_INDEX] = k
            _fan_crossing(path[k - 1], path[k], vx, vy, vz, cx, cy, cz, state[_CROSS_X:_CROSS_Z + 1])
            state[_PEAK] = max(bmag[k - 1], bmag[k])
        state[_PEAK] = max(state[_PEAK], bmag[k])
    if _wire_distance_at(x, y, z, vx, vy, vz) < wire_tolerance:
        return 3
    if k > 0:
        if rule == 0 and bmag[k] < bmag[k - 1]:
            return 1
        if rule == 1 and state[_LINKING] != 0 and bmag[k] < (1.0 - hysteresis) * state[_PEAK]:
            return 1
    if k >= max_steps:
        return 2
    wx, wy, wz, norm = _weighted_direction(bx, by, bz, normal[0], normal[1], normal[2], alpha, beta)
    if not norm > 0.0 or not math.isfinite(norm):
        return 4
    path[k + 1, 0] = x + gamma * wx / norm
    path[k + 1, 1] = y + gamma * wy / norm
    path[k + 1, 2] = z + gamma * wz / norm
    return 0


@numba.njit(cache=True)
def _follow_static(path, bmag, omega, state, vertices, core_radius, normal, scale, alpha, beta, gamma,
                   rule, hysteresis, wire_tolerance, max_steps):
    vx, vy, vz, core = _soa(vertices, core_radius)
    scratch = np.empty((5, vx.shape[0]))
    for k in range(max_steps + 1):
        code = _step(k, path, bmag, omega, state, vx, vy, vz, core, normal, scale, alpha, beta, gamma,
                     rule, hysteresis, wire_tolerance, max_steps, scratch)
        if code != 0:
            return k, code
    return max_steps, 2


def _fan_crossing_numpy(p, q, vertices, centroid) -> np.ndarray:
    """NumPy reference of :func:`_fan_crossing` (all fan triangles at once)."""
    d = q - p
    e1 = vertices - centroid
    e2 = np.roll(vertices, -1, axis=0) - centroid
    h = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, h)
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = np.where(np.abs(det) < 1e-300, np.nan, 1.0 / det)
        s = p - centroid
        u = (h @ s) * inverse
        qv = np.cross(s, e1)
        v = (qv @ d) * inverse
        t = np.einsum("ij,ij->i", e2, qv) * inverse
        hit = (u >= 0.0) & (u <= 1.0) & (v >= 0.0) & (u + v <= 1.0) & (t >= 0.0) & (t <= 1.0)
    best = float(t[hit].min()) if hit.any() else 0.5
    return p + best * d


def _step_numpy(k, path, bmag, omega, state, vertices, core_radius, normal, scale, alpha, beta, gamma,
                rule, hysteresis, wire_tolerance, max_steps) -> int:
    """NumPy reference of :func:`_step` on the loop's ``vertices`` (same stop codes, same buffers)."""
    x = path[k]
    point = x[None, :]
    b = unit_field_numpy(point, vertices, core_radius)[0] * scale
    bmag[k] = math.sqrt(float(b @ b))
    omega[k] = solid_angle_numpy(point, vertices)[0]
    if k > 0:
        jump = omega[k] - omega[k - 1]
        if abs(jump) > 2.0 * math.pi:
            state[_LINKING] -= round(jump / (4.0 * math.pi))
            state[_CROSS_INDEX] = k
            state[_CROSS_X:_CROSS_Z + 1] = _fan_crossing_numpy(path[k - 1], x, vertices, vertices.mean(axis=0))
            state[_PEAK] = max(bmag[k - 1], bmag[k])
        state[_PEAK] = max(state[_PEAK], bmag[k])
    if wire_distance_numpy(point, vertices)[0] < wire_tolerance:
        return 3
    if k > 0:
        if rule == 0 and bmag[k] < bmag[k - 1]:
            return 1
        if rule == 1 and state[_LINKING] != 0 and bmag[k] < (1.0 - hysteresis) * state[_PEAK]:
            return 1
    if k >= max_steps:
        return 2
    normal_part = float(b @ normal)
    w = alpha * (b - normal_part * normal) + beta * normal_part * normal
    norm = math.sqrt(float(w @ w))
    if not norm > 0.0 or not math.isfinite(norm):
        return 4
    path[k + 1] = x + gamma * w / norm
    return 0


def _new_buffers(start: np.ndarray, max_steps: int):
    path = np.empty((max_steps + 2, 3))
    path[0] = start
    return path, np.zeros(max_steps + 2), np.zeros(max_steps + 2), np.zeros(_STATE_SIZE)


def insert(
    loop: Loop | LoopProvider,
    start,
    params: InsertionParams = InsertionParams(),
    max_steps: int = 400,
    stopping: StoppingRule = "robust",
    hysteresis: float = 0.05,
    wire_tolerance: float | None = None,
    core_radius: float = DEFAULT_CORE_RADIUS,
) -> Insertion:
    """Follow the loop's (weighted) field from ``start`` [m] until a stopping rule fires.

    Args:
        loop: The target loop, or a callable ``step -> Loop`` giving the loop
            as it is at each control tick (moving or deforming loops).
        start: Start position [m], shape (3,).
        params: Controller weights and step length.
        max_steps: Most control ticks to take.
        stopping: ``"robust"`` (default) or ``"paper"``; see the module docs.
        hysteresis: Fraction [-] by which |B| must fall below its post-crossing
            peak before the robust rule stops.
        wire_tolerance: Stop when closer than this to the wire [m]; default
            ``gamma / 4``.
        core_radius: Wire core radius [m] regularising the field near the wire.
    """
    start = _check_point(start, "start")
    core_radius = checks.positive("core_radius", core_radius)
    if not isinstance(params, InsertionParams):
        raise ValueError(f"params must be InsertionParams, got {type(params).__name__}")
    if isinstance(loop, Loop):
        max_steps = _check_max_steps(max_steps)
        path, bmag, omega, state = _new_buffers(start, max_steps)
        settings = (float(_K * params.current), float(params.alpha), float(params.beta), float(params.gamma),
                    _RULES[_check_rule(stopping)], _check_hysteresis(hysteresis),
                    _wire_tolerance(wire_tolerance, params), max_steps)
        normal = np.ascontiguousarray(loop.plane().normal, dtype=np.float64)
        if use_compiled():
            stop, code = _follow_static(path, bmag, omega, state, loop.vertices, float(core_radius), normal,
                                        *settings)
        else:
            stop, code = max_steps, 2
            for k in range(max_steps + 1):
                code = _step_numpy(k, path, bmag, omega, state, loop.vertices, float(core_radius), normal, *settings)
                if code != 0:
                    stop = k
                    break
        return _result(path, bmag, state, stop, code)
    if not callable(loop):
        raise ValueError(f"loop must be a Loop or a callable step -> Loop, got {type(loop).__name__}")
    controller = InsertionController(params, stopping, hysteresis, wire_tolerance, max_steps, core_radius)
    reference = start
    step = 0
    while reference is not None:
        reference = controller.step(reference, _provided(loop, step))
        step += 1
    return controller.result()


class InsertionController:
    """The insertion controller tick by tick, closing the loop on the hand's measured position.

    Call :meth:`step` every control tick with where the hand is now and the
    loop as it is now; it returns the next reference [m], or None once a
    stopping rule fired (then :attr:`stop_reason` says which). The rules and
    their state are exactly those of :func:`insert`, which runs on this for
    moving loops.
    """

    def __init__(
        self,
        params: InsertionParams = InsertionParams(),
        stopping: StoppingRule = "robust",
        hysteresis: float = 0.05,
        wire_tolerance: float | None = None,
        max_steps: int = 400,
        core_radius: float = DEFAULT_CORE_RADIUS,
    ) -> None:
        if not isinstance(params, InsertionParams):
            raise ValueError(f"params must be InsertionParams, got {type(params).__name__}")
        self.params = params
        self._rule = _RULES[_check_rule(stopping)]
        self._hysteresis = _check_hysteresis(hysteresis)
        self._wire_tolerance = _wire_tolerance(wire_tolerance, params)
        self._max_steps = _check_max_steps(max_steps)
        self._core_radius = checks.positive("core_radius", core_radius)
        self._path, self._bmag, self._omega, self._state = _new_buffers(np.zeros(3), self._max_steps)
        self._k = 0
        self._code = 0
        self._scratch = np.empty((5, 3))

    @property
    def steps(self) -> int:
        """Ticks judged so far."""
        return self._k

    @property
    def stop_reason(self) -> StopReason | None:
        """Why it stopped, or None while it is still going."""
        return _REASONS[self._code]

    @property
    def passed_through(self) -> bool:
        return self._state[_LINKING] != 0

    def step(self, position, loop: Loop) -> np.ndarray | None:
        """Judge ``position`` [m] against ``loop`` (this tick's); the next reference [m] or None."""
        if self._code != 0:
            return None
        if not isinstance(loop, Loop):
            raise ValueError(f"loop must be a Loop, got {type(loop).__name__}")
        k = self._k
        self._path[k] = _check_point(position, "position")
        p = self.params
        settings = (float(_K * p.current), float(p.alpha), float(p.beta), float(p.gamma), self._rule,
                    self._hysteresis, self._wire_tolerance, self._max_steps)
        normal = np.ascontiguousarray(loop.plane().normal, dtype=np.float64)
        buffers = (k, self._path, self._bmag, self._omega, self._state)
        if use_compiled():
            vx, vy, vz, core = _soa(loop.vertices, self._core_radius)
            if self._scratch.shape[1] != len(vx):
                self._scratch = np.empty((5, len(vx)))
            self._code = _step(*buffers, vx, vy, vz, core, normal, *settings, self._scratch)
        else:
            self._code = _step_numpy(*buffers, loop.vertices, self._core_radius, normal, *settings)
        self._k = k + 1
        return None if self._code != 0 else self._path[k + 1].copy()

    def result(self) -> Insertion:
        """The path judged so far (measured positions) and, once stopped, why."""
        return _result(self._path, self._bmag, self._state, max(self._k - 1, 0), self._code)


class LoopProviderError(RuntimeError):
    """A ``step -> Loop`` provider raised; the message names the step, the cause is chained."""


def _provided(provider: LoopProvider, step: int) -> Loop:
    try:
        loop = provider(step)
    except Exception as error:
        raise LoopProviderError(f"the loop provider failed at step {step}: {type(error).__name__}: {error}") \
            from error
    if not isinstance(loop, Loop):
        raise ValueError(f"the loop provider returned {type(loop).__name__} at step {step}, not a Loop")
    return loop


def _result(path, bmag, state, stop: int, code: int) -> Insertion:
    linking = int(state[_LINKING])
    return Insertion(
        path=path[: stop + 1].copy(),
        field_magnitude=bmag[: stop + 1].copy(),
        stop_reason=_REASONS[code],
        linking_number=linking,
        crossing_point=state[_CROSS_X:_CROSS_Z + 1].copy() if linking != 0 else None,
        crossing_index=int(state[_CROSS_INDEX]) if linking != 0 else None,
    )


def _check_max_steps(max_steps) -> int:
    return checks.integer("max_steps", max_steps, 1, checks.MAX_STEPS)


def _check_rule(stopping) -> str:
    return checks.choice("stopping", stopping, sorted(_RULES))


def _check_hysteresis(hysteresis) -> float:
    return checks.number("hysteresis", hysteresis, 0.0, 1.0, high_open=True)


def _wire_tolerance(wire_tolerance, params: InsertionParams) -> float:
    if wire_tolerance is None:
        return params.gamma / 4.0
    return checks.number("wire_tolerance", wire_tolerance, 0.0, unit="m")


def weighted_field(points, loop: Loop, params: InsertionParams = InsertionParams(),
                   core_radius: float = DEFAULT_CORE_RADIUS) -> np.ndarray:
    """``alpha B_parallel + beta B_normal`` [T] at ``points`` (3,) or (M, 3) [m]."""
    b = biot_savart(points, loop, params.current, core_radius)
    normal = loop.plane().normal
    b_normal = (b @ normal)[..., None] * normal
    return params.alpha * (b - b_normal) + params.beta * b_normal


def next_reference(position, loop: Loop, params: InsertionParams = InsertionParams(),
                   core_radius: float = DEFAULT_CORE_RADIUS) -> np.ndarray:
    """One control tick: the next hand reference ``x + gamma B_ab / |B_ab|`` [m], shape (3,).

    Pure: pass the loop as it is at this tick. Where the weighted field
    vanishes there is no direction to follow and the position itself is
    returned (the hand holds still).
    """
    position = _check_point(position, "position")
    if not isinstance(loop, Loop):
        raise ValueError(f"loop must be a Loop, got {type(loop).__name__}")
    w = weighted_field(position, loop, params, core_radius)
    norm = float(np.linalg.norm(w))
    if not norm > 0.0 or not math.isfinite(norm):
        return position.copy()
    return position + params.gamma * w / norm


def _check_point(value, name: str) -> np.ndarray:
    return checks.coordinates(name, value, "(3,)")
