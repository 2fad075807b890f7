"""Position IK of one arm: damped least squares with a joint-limit active set.

The hand position is the primary task. Each step is the damped least-squares
step ``J^T (J J^T + lambda^2 I)^-1 e`` with the damping ``lambda^2`` growing with
the squared error (large steps far away, Gauss-Newton convergence close in).
Joints at a limit whose step points outwards are locked and the step is
recomputed without them (the active set); every iterate is clamped, so limits
hold exactly. A secondary task acts in the null space of the position task:
an optional pointing direction for the hand (task priority through the
projected Jacobian; 5 joints leave about one free parameter at a fixed
position, so pointing is soft and position wins), or else a light pull
towards a rest posture that keeps the elbow natural. A start that fails is retried from
fixed seeds spread over the joint ranges; an unreachable target returns the
configuration that came closest.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
from numba import njit

from robots.kinematics import ArmChain, chain_forward

POSITION_TOLERANCE = 1e-4  # [m] a target closer than this is reached
MAX_ITERATIONS = 40  # per start
SEED_COUNT = 12  # restarts after the first start fails

_STOP_FRACTION = 0.1  # iterate to this fraction of the tolerance: it costs about one iteration
_DAMPING_FLOOR = 1e-7  # [m^2] keeps steps bounded at singular configurations
_DAMPING_GAIN = 1.0  # lambda^2 = floor + gain * |e|^2
_MAX_STEP = 0.5  # [rad] largest joint change per iteration
_MAX_ERROR = 0.2  # [m] longest error the step is computed for
_POSTURE_GAIN = 0.05  # fraction of the distance to the rest posture per iteration
_POINTING_GAIN = 1.0  # fraction of the pointing error corrected per iteration
_POINTING_DAMPING = 1e-3
_POINTING_SETTLED = 1e-4  # [rad] stop once the pointing step is this small
# An unreachable target stalls the error at its closest distance; iterating on
# would only wander through the singular directions of the stretched arm.
_STALL_IMPROVEMENT = 1e-7  # [m] an iteration that gains less than this has stalled
_STALL_LIMIT = 3  # stop after this many stalled iterations in a row


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK solve.

    Attributes:
        q: Full configuration, one angle per joint of ``Robot.joint_names`` [rad]; within the limits.
        reached: Whether the hand is within :data:`POSITION_TOLERANCE` of the target.
        error: Distance from the hand to the target [m].
        iterations: IK iterations spent, restarts included.
        pointing_error: Angle between the hand's direction and the requested pointing direction [rad]
            (None without one).
    """

    q: np.ndarray
    reached: bool
    error: float
    iterations: int
    pointing_error: float | None = None


def _halton(count: int, dimension: int) -> np.ndarray:
    """First ``count`` points (count, dimension) of the Halton sequence in [0, 1)."""
    primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29][:dimension]
    points = np.empty((count, dimension))
    for d, base in enumerate(primes):
        for k in range(count):
            f, i, value = 1.0, k + 1, 0.0
            while i > 0:
                f /= base
                value += f * (i % base)
                i //= base
            points[k, d] = value
    return points


class ArmSolver:
    """IK for one :class:`~robots.kinematics.ArmChain` in the torso frame.

    Safe to call from several threads: each thread gets its own scratch space.

    Args:
        chain: The arm.
        lower: Lower joint limits of the chain's joints [rad].
        upper: Upper joint limits [rad].
        rest: Rest posture the null-space term pulls towards [rad].
    """

    def __init__(self, chain: ArmChain, lower: np.ndarray, upper: np.ndarray, rest: np.ndarray) -> None:
        self.chain = chain
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.rest = np.clip(np.asarray(rest, dtype=float), self.lower, self.upper)
        # Seeds stay off the limits, where the active set would lock joints at once.
        fractions = 0.1 + 0.8 * _halton(SEED_COUNT, len(chain.joint_names))
        self.seeds = np.ascontiguousarray(self.lower + fractions * (self.upper - self.lower))
        # One flat array per argument group: numba's call overhead grows with the argument count.
        self._model = np.concatenate([
            chain.origin_rotations.ravel(), chain.origin_positions.ravel(), chain.axes.ravel(),
            chain.tip_rotation.ravel(), chain.tip_position, self.lower, self.upper, self.rest,
        ])
        self._local = threading.local()
        self._no_direction = np.zeros(3)

    def _workspace(self) -> np.ndarray:
        workspace = getattr(self._local, "workspace", None)
        if workspace is None:
            workspace = self._local.workspace = np.empty(_workspace_size(len(self.lower)))
        return workspace

    def solve(
        self, target: np.ndarray, q0: np.ndarray, pointing: np.ndarray | None = None
    ) -> tuple[np.ndarray, float, int]:
        """Arm angles [rad] reaching ``target`` [m] from ``q0``, the remaining error [m] and iterations.

        ``pointing`` is a unit direction in the torso frame, or None.
        """
        q = np.array(q0, dtype=float)
        direction = self._no_direction if pointing is None else pointing
        error, iterations = _solve_from(self._model, self.seeds, target, direction, pointing is not None,
                                        POSITION_TOLERANCE, MAX_ITERATIONS, q, self._workspace())
        return q, error, iterations

    def track(self, targets: np.ndarray, q0: np.ndarray, pointing: np.ndarray | None = None):
        """Warm-started solves along ``targets`` (T, 3) [m].

        ``pointing`` is None or unit directions (T, 3). Returns arm angles
        (T, n) [rad], errors (T,) [m] and hand positions (T, 3) [m].
        """
        targets = np.ascontiguousarray(targets, dtype=float)
        count, n = len(targets), len(self.lower)
        directions = np.zeros((count, 3)) if pointing is None else np.ascontiguousarray(pointing, dtype=float)
        angles, errors, hands = np.empty((count, n)), np.empty(count), np.empty((count, 3))
        _track(self._model, self.seeds, targets, directions, pointing is not None, POSITION_TOLERANCE,
               MAX_ITERATIONS, np.array(q0, dtype=float), angles, errors, hands, self._workspace())
        return angles, errors, hands


def _workspace_size(n: int) -> int:
    return 7 * 3 * n + n * n + 5 * n + 6 + 18 + 9


@njit(cache=True, nogil=True)
def _model_views(model, n):
    """The chain's arrays and limits, unpacked from ``ArmSolver._model``."""
    origin_rotations = model[: 9 * n].reshape((n, 3, 3))
    at = 9 * n
    origin_positions = model[at: at + 3 * n].reshape((n, 3))
    at += 3 * n
    axes = model[at: at + 3 * n].reshape((n, 3))
    at += 3 * n
    tip_rotation = model[at: at + 9].reshape((3, 3))
    tip_position = model[at + 9: at + 12]
    at += 12
    return (origin_rotations, origin_positions, axes, tip_rotation, tip_position,
            model[at: at + n], model[at + n: at + 2 * n], model[at + 2 * n: at + 3 * n])


@njit(cache=True, nogil=True)
def _workspace_views(workspace, n):
    """Scratch arrays carved out of one flat array (see :func:`_workspace_size`)."""
    at = 0
    views3 = []
    for _ in range(7):
        views3.append(workspace[at: at + 3 * n].reshape((n, 3)))
        at += 3 * n
    nullspace = workspace[at: at + n * n].reshape((n, n))
    at += n * n
    views1 = []
    for _ in range(5):
        views1.append(workspace[at: at + n])
        at += n
    hand = workspace[at: at + 6].reshape((2, 3))
    work = workspace[at + 6: at + 24].reshape((2, 3, 3))
    inverse = workspace[at + 24: at + 33].reshape((3, 3))
    return views3, nullspace, views1, hand, work, inverse


@njit(cache=True, nogil=True)
def _invert_symmetric(m, out):
    """Inverse of the symmetric positive-definite 3x3 matrix ``m`` into ``out``."""
    c00 = m[1, 1] * m[2, 2] - m[1, 2] * m[1, 2]
    c01 = m[0, 2] * m[1, 2] - m[0, 1] * m[2, 2]
    c02 = m[0, 1] * m[1, 2] - m[0, 2] * m[1, 1]
    inv_det = 1.0 / (m[0, 0] * c00 + m[0, 1] * c01 + m[0, 2] * c02)
    out[0, 0] = c00 * inv_det
    out[0, 1] = out[1, 0] = c01 * inv_det
    out[0, 2] = out[2, 0] = c02 * inv_det
    out[1, 1] = (m[0, 0] * m[2, 2] - m[0, 2] * m[0, 2]) * inv_det
    out[1, 2] = out[2, 1] = (m[0, 2] * m[0, 1] - m[0, 0] * m[1, 2]) * inv_det
    out[2, 2] = (m[0, 0] * m[1, 1] - m[0, 1] * m[0, 1]) * inv_det


@njit(cache=True, nogil=True)
def _gram(columns, free, damping, out):
    """``sum_i columns[i] columns[i]^T`` over free ``i``, plus ``damping`` I, into ``out`` (3, 3)."""
    for r in range(3):
        for c in range(3):
            out[r, c] = damping if r == c else 0.0
    for i in range(columns.shape[0]):
        if free[i]:
            for r in range(3):
                for c in range(3):
                    out[r, c] += columns[i, r] * columns[i, c]


@njit(cache=True, nogil=True)
def _descend(origin_rotations, origin_positions, axes, tip_rotation, tip_position, lower, upper, rest,
             target, pointing, has_pointing, stop, max_iterations, q,
             joint_positions, joint_axes, hand, work, jacobian, turning, projected, nullspace, free, step, best,
             inverse):
    """Iterate from ``q`` (updated in place); return the final error [m] and the iterations taken."""
    n = q.shape[0]
    matrix = work[0]
    reached_error = -1.0
    error = 0.0
    previous_error = np.inf
    stalled = 0
    iterations = 0
    for iteration in range(max_iterations + 1):
        chain_forward(origin_rotations, origin_positions, axes, tip_rotation, tip_position, q,
                      joint_positions, joint_axes, hand, work)
        ex, ey, ez = target[0] - hand[0, 0], target[1] - hand[0, 1], target[2] - hand[0, 2]
        # |e| scaled by its largest component, so that no square overflows for far targets.
        largest = max(abs(ex), abs(ey), abs(ez))
        error = 0.0
        if largest > 0.0:
            error = largest * np.sqrt((ex / largest) ** 2 + (ey / largest) ** 2 + (ez / largest) ** 2)
        if error <= stop:
            reached_error = error
            best[:] = q
            if not has_pointing:
                return error, iterations
        stalled = stalled + 1 if error > previous_error - _STALL_IMPROVEMENT else 0
        previous_error = error
        if iteration == max_iterations or (reached_error < 0.0 and stalled >= _STALL_LIMIT):
            break
        iterations += 1
        for i in range(n):
            ux = hand[0, 0] - joint_positions[i, 0]
            uy = hand[0, 1] - joint_positions[i, 1]
            uz = hand[0, 2] - joint_positions[i, 2]
            ax, ay, az = joint_axes[i, 0], joint_axes[i, 1], joint_axes[i, 2]
            jacobian[i, 0] = ay * uz - az * uy
            jacobian[i, 1] = az * ux - ax * uz
            jacobian[i, 2] = ax * uy - ay * ux
        # Steer by at most an arm's length of error: far targets only set the direction.
        if error > _MAX_ERROR:
            shrink = _MAX_ERROR / error
            ex, ey, ez = ex * shrink, ey * shrink, ez * shrink
        error2 = ex * ex + ey * ey + ez * ez
        if has_pointing:
            for i in range(n):
                ax, ay, az = joint_axes[i, 0], joint_axes[i, 1], joint_axes[i, 2]
                dx, dy, dz = hand[1, 0], hand[1, 1], hand[1, 2]
                turning[i, 0] = ay * dz - az * dy
                turning[i, 1] = az * dx - ax * dz
                turning[i, 2] = ax * dy - ay * dx
        damping = _DAMPING_FLOOR + _DAMPING_GAIN * error2
        free[:] = True
        for _ in range(n + 1):
            _gram(jacobian, free, damping, matrix)
            _invert_symmetric(matrix, inverse)
            yx = inverse[0, 0] * ex + inverse[0, 1] * ey + inverse[0, 2] * ez
            yy = inverse[1, 0] * ex + inverse[1, 1] * ey + inverse[1, 2] * ez
            yz = inverse[2, 0] * ex + inverse[2, 1] * ey + inverse[2, 2] * ez
            for i in range(n):
                step[i] = (jacobian[i, 0] * yx + jacobian[i, 1] * yy + jacobian[i, 2] * yz) if free[i] else 0.0
            # Null-space projector of the position task over the free joints.
            for i in range(n):
                for j in range(n):
                    value = 0.0
                    if free[i] and free[j]:
                        for r in range(3):
                            value += jacobian[i, r] * (inverse[r, 0] * jacobian[j, 0] + inverse[r, 1] * jacobian[j, 1]
                                                       + inverse[r, 2] * jacobian[j, 2])
                        value = (1.0 if i == j else 0.0) - value
                    nullspace[i, j] = value
            if has_pointing:
                # Task priority: the direction task acts through the projected Jacobian
                # on what the position step leaves of its error.
                rx = _POINTING_GAIN * (pointing[0] - hand[1, 0])
                ry = _POINTING_GAIN * (pointing[1] - hand[1, 1])
                rz = _POINTING_GAIN * (pointing[2] - hand[1, 2])
                for i in range(n):
                    rx -= turning[i, 0] * step[i]
                    ry -= turning[i, 1] * step[i]
                    rz -= turning[i, 2] * step[i]
                for j in range(n):
                    for r in range(3):
                        value = 0.0
                        for i in range(n):
                            value += turning[i, r] * nullspace[i, j]
                        projected[j, r] = value
                _gram(projected, free, _POINTING_DAMPING, matrix)
                _invert_symmetric(matrix, work[1])
                b = work[1]
                vx = b[0, 0] * rx + b[0, 1] * ry + b[0, 2] * rz
                vy = b[1, 0] * rx + b[1, 1] * ry + b[1, 2] * rz
                vz = b[2, 0] * rx + b[2, 1] * ry + b[2, 2] * rz
                for j in range(n):
                    if free[j]:
                        step[j] += projected[j, 0] * vx + projected[j, 1] * vy + projected[j, 2] * vz
            else:
                for j in range(n):
                    value = 0.0
                    for i in range(n):
                        value += nullspace[j, i] * (rest[i] - q[i])
                    step[j] += _POSTURE_GAIN * value
            locked = False
            for i in range(n):
                if free[i] and ((q[i] <= lower[i] and step[i] < 0.0) or (q[i] >= upper[i] and step[i] > 0.0)):
                    free[i] = False
                    locked = True
            if not locked:
                break
        largest = 0.0
        for i in range(n):
            largest = max(largest, abs(step[i]))
        if reached_error >= 0.0 and largest < _POINTING_SETTLED:
            break
        scale = _MAX_STEP / largest if largest > _MAX_STEP else 1.0
        for i in range(n):
            q[i] = min(max(q[i] + scale * step[i], lower[i]), upper[i])
    if reached_error >= 0.0 and error > stop:
        # The pointing task drifted the hand off the target: keep the last reaching iterate.
        q[:] = best
        return reached_error, iterations
    return error, iterations


@njit(cache=True, nogil=True)
def _solve(origin_rotations, origin_positions, axes, tip_rotation, tip_position, lower, upper, rest, seeds,
           target, pointing, has_pointing, tolerance, max_iterations, keep_start, q,
           joint_positions, joint_axes, hand, work, jacobian, turning, projected, nullspace, free, step, best, inverse,
           start, closest):
    """Solve from ``q`` then, if that fails, from each seed.

    Leaves in ``q`` the first configuration that reaches the target, else the
    closest one found, or with ``keep_start`` the one found from the start
    (a path stays continuous through its unreachable stretches).
    """
    stop = _STOP_FRACTION * tolerance
    start[:] = q
    error, iterations = _descend(origin_rotations, origin_positions, axes, tip_rotation, tip_position, lower, upper,
                                 rest, target, pointing, has_pointing, stop, max_iterations, q,
                                 joint_positions, joint_axes, hand, work, jacobian, turning, projected, nullspace, free,
                                 step, best, inverse)
    if error <= tolerance:
        return error, iterations
    closest[:] = q
    closest_error = error
    # Restarts from the seeds, then, if the pointing task kept the hand from
    # the target, the start again with position only: position comes first.
    for k in range(seeds.shape[0] + (1 if has_pointing else 0)):
        with_pointing = has_pointing and k < seeds.shape[0]
        q[:] = seeds[k] if k < seeds.shape[0] else start
        error, spent = _descend(origin_rotations, origin_positions, axes, tip_rotation, tip_position, lower, upper,
                                rest, target, pointing, with_pointing, stop, max_iterations, q,
                                joint_positions, joint_axes, hand, work, jacobian, turning, projected, nullspace, free,
                                step, best, inverse)
        iterations += spent
        if error <= tolerance or (error < closest_error and not keep_start):
            closest_error = error
            closest[:] = q
        if error <= tolerance:
            break
    q[:] = closest
    return closest_error, iterations


@njit(cache=True, nogil=True)
def _solve_with(model, seeds, target, pointing, has_pointing, tolerance, max_iterations, keep_start, q, workspace):
    """:func:`_solve` on the flat model and workspace arrays, ``q`` first moved inside the limits."""
    n = q.shape[0]
    origin_rotations, origin_positions, axes, tip_rotation, tip_position, lower, upper, rest = _model_views(model, n)
    views3, nullspace, views1, hand, work, inverse = _workspace_views(workspace, n)
    for i in range(n):
        q[i] = min(max(q[i], lower[i]), upper[i])
    return _solve(origin_rotations, origin_positions, axes, tip_rotation, tip_position, lower, upper, rest, seeds,
                  target, pointing, has_pointing, tolerance, max_iterations, keep_start, q,
                  views3[0], views3[1], hand, work, views3[2], views3[3], views3[4], nullspace, views1[0], views1[1],
                  views1[2], inverse, views1[3], views1[4])


@njit(cache=True, nogil=True)
def _solve_from(model, seeds, target, pointing, has_pointing, tolerance, max_iterations, q, workspace):
    """One cold or warm solve from ``q`` (updated in place); returns the error [m] and iterations."""
    return _solve_with(model, seeds, target, pointing, has_pointing, tolerance, max_iterations, False, q, workspace)


@njit(cache=True, nogil=True)
def _track(model, seeds, targets, pointings, has_pointing, tolerance, max_iterations, q, angles, errors, hands,
           workspace):
    """Solve each target warm-started from the previous solution; fill ``angles``, ``errors``, ``hands``."""
    n = q.shape[0]
    origin_rotations, origin_positions, axes, tip_rotation, tip_position, _, _, _ = _model_views(model, n)
    views3, _, _, hand, work, _ = _workspace_views(workspace, n)
    for t in range(targets.shape[0]):
        errors[t], _ = _solve_with(model, seeds, targets[t], pointings[t], has_pointing, tolerance, max_iterations,
                                   True, q, workspace)
        chain_forward(origin_rotations, origin_positions, axes, tip_rotation, tip_position, q,
                      views3[0], views3[1], hand, work)
        angles[t] = q
        hands[t] = hand[0]
