"""Damped least-squares arm IK with task priority and a joint-limit active set.

Each iteration reads the hand's placement and Jacobian from Pinocchio
(:class:`~robots.ik.arm.ArmModel`) and takes one step:

1. the :class:`~robots.ik.tasks.PositionTask` step ``J^T (J J^T + lambda^2 I)^-1 e``;
2. in the null space ``N = I - J^T (J J^T + lambda^2 I)^-1 J`` of that task,
   either a :class:`~robots.ik.tasks.PointingTask` (task priority: the
   direction's Jacobian projected by ``N`` corrects what the position step
   leaves of its error) or else the light :class:`~robots.ik.tasks.PostureTask`
   pull ``N z``;
3. :class:`~robots.ik.limits.JointLimits`: a joint at a limit whose step points
   outwards is locked and the step recomputed without it; a step that would
   take another joint past its limit is scaled as a whole, so it keeps its
   direction (in a control tick the limits are those the joints' velocities
   reach); every iterate is clamped, so limits hold exactly.

A cold start that fails is retried from fixed seeds spread over the joint
ranges; an unreachable target returns the configuration that came closest,
with ``reached`` False. Warm-started tracking keeps each solution on the branch
of the previous one.
"""

from __future__ import annotations

import math
import threading

import numpy as np

from robots.ik.arm import ArmModel, HandState
from robots.ik.checks import finite_vector, unit_direction
from robots.ik.exceptions import InvalidTarget
from robots.ik.limits import JointLimits
from robots.ik.result import POSITION_TOLERANCE, IKResult
from robots.ik.tasks import PointingTask, PositionTask, PostureTask
from robots.ik.tasks.position_task import distance

MAX_ITERATIONS = 40
"""Iterations per start."""
TICK_ITERATIONS = 8
"""Iterations per control tick of :meth:`ArmSolver.follow`: a target the arm cannot quite reach would take
all :data:`MAX_ITERATIONS` creeping closer by microns; the next tick goes on from where this one stopped."""
SEED_COUNT = 12
"""Restarts after the first start fails."""

_STOP_FRACTION = 0.1  # iterate to this fraction of the tolerance: it costs about one iteration
_MAX_STEP = 0.5  # [rad] largest joint change per iteration
_POINTING_SETTLED = 1e-4  # [rad] once reached, stop when the pointing step is this small
# An unreachable target stalls the error at its closest distance; iterating on
# would only wander through the singular directions of the stretched arm.
_STALL_IMPROVEMENT = 1e-7  # [m] an iteration gaining less than this has stalled
_STALL_LIMIT = 3  # stop after this many stalled iterations in a row


def halton(count: int, dimension: int) -> np.ndarray:
    """The first ``count`` points (count, dimension) of the Halton sequence in [0, 1)."""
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
    """Position IK of one arm, in the frame of its :class:`~robots.ik.arm.ArmModel`.

    Safe to call from several threads: each thread gets its own Pinocchio data.

    Args:
        arm: The arm.
        rest: Rest posture (n,) the posture task pulls towards [rad].
    """

    def __init__(self, arm: ArmModel, rest: np.ndarray) -> None:
        self.arm = arm
        self.limits = JointLimits(arm.lower, arm.upper)
        self.posture = PostureTask(self.limits.clamp(np.asarray(rest, dtype=float)))
        # Seeds stay off the limits, where the active set would lock joints at once.
        self.seeds = self.limits.interior(0.1 + 0.8 * halton(SEED_COUNT, len(arm.joint_names)))
        self.seeds.setflags(write=False)
        self._local = threading.local()

    def _data(self):
        data = getattr(self._local, "data", None)
        if data is None:
            data = self._local.data = self.arm.new_data()
        return data

    def hand_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hand position (3,) [m] and finger direction (3,) [-] at arm angles ``q`` (n,) [rad]."""
        return self.arm.hand_pose(q, self._data())

    def solve(self, target, q0, pointing=None) -> IKResult:
        """Arm angles putting the hand at ``target`` (3,) [m], from ``q0`` (n,) [rad].

        ``pointing`` is an optional unit direction (3,) for the fingers.

        Raises:
            InvalidTarget: A target, start or direction of the wrong shape or not finite.
        """
        position = PositionTask(finite_vector(target, "target", 3))
        task = None if pointing is None else PointingTask(unit_direction(pointing))
        data = self._data()
        q, error, iterations = self._solve(position, task, self._start(q0), False, data)
        pointing_error = None if task is None else task.angle(self.arm.hand_state(q, data))
        return IKResult(q, error <= POSITION_TOLERANCE, error, iterations, pointing_error)

    def follow(self, target, q, dt: float) -> IKResult:
        """One control tick of ``dt`` [s]: a short descent from ``q`` (n,) [rad] towards ``target`` (3,) [m].

        No joint moves further than its velocity limit allows in ``dt`` (the
        limits bound every iterate, as position limits do), and there are no
        restarts, which could land on another branch: consecutive ticks give a
        motion a real arm can make. At most :data:`TICK_ITERATIONS` iterations;
        a target too far or out of reach leaves the hand as close as that
        gets, and the next tick goes on from there.

        Raises:
            InvalidTarget: A target or configuration of the wrong shape or not finite, or ``dt`` not positive.
        """
        if not (math.isfinite(dt) and dt > 0.0):
            raise InvalidTarget(f"dt must be a positive number of seconds, got {dt!r}")
        position = PositionTask(finite_vector(target, "target", 3))
        q = self.limits.clamp(self._start(q))
        limits = self.limits.around(q, self.arm.velocity * dt)
        # Within the tolerance is enough for a tick: the next one starts from there.
        q, error, iterations = self._descend(position, None, q, self._data(), limits, TICK_ITERATIONS,
                                             POSITION_TOLERANCE)
        return IKResult(q, error <= POSITION_TOLERANCE, error, iterations, None)

    def _start(self, q0) -> np.ndarray:
        return finite_vector(q0, "q0", len(self.seeds[0]))

    def track(self, targets, q0, pointing=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Warm-started solves along ``targets`` (T, 3) [m], each from the previous solution.

        ``pointing`` is None or unit directions (T, 3). Through unreachable
        stretches the hand gets as close as it can from the previous point.
        Returns arm angles (T, n) [rad], errors (T,) [m] and hand positions (T, 3) [m].
        """
        targets = np.asarray(targets, dtype=float)
        if targets.ndim != 2 or targets.shape[1] != 3 or not np.all(np.isfinite(targets)):
            raise InvalidTarget(f"targets must be finite with shape (T, 3), got shape {targets.shape}")
        directions = [None] * len(targets) if pointing is None else [unit_direction(d) for d in pointing]
        q = self._start(q0)
        data = self._data()
        angles = np.empty((len(targets), len(q)))
        errors = np.empty(len(targets))
        hands = np.empty((len(targets), 3))
        for k, (target, direction) in enumerate(zip(targets, directions)):
            task = None if direction is None else PointingTask(direction)
            q, errors[k], _ = self._solve(PositionTask(target), task, q, True, data)
            angles[k] = q
            hands[k] = self.arm.hand_pose(q, data)[0]
        return angles, errors, hands

    def _solve(self, position: PositionTask, pointing: PointingTask | None, q0: np.ndarray, keep_start: bool,
               data) -> tuple[np.ndarray, float, int]:
        """Solve from ``q0`` then, if that fails, from each seed.

        Returns the first configuration that reaches the target, else the
        closest one found, or with ``keep_start`` the one found from the start
        (a path stays continuous through its unreachable stretches); with its
        error [m] and the iterations spent.
        """
        start = self.limits.clamp(q0)
        q, error, iterations = self._descend(position, pointing, start, data)
        if error <= POSITION_TOLERANCE:
            return q, error, iterations
        closest, closest_error = q, error
        # Restarts from the seeds, then, if the pointing task kept the hand from
        # the target, the start again with position only: position comes first.
        restarts = [(seed, pointing) for seed in self.seeds]
        if pointing is not None:
            restarts.append((start, None))
        for seed, task in restarts:
            q, error, spent = self._descend(position, task, seed.copy(), data)
            iterations += spent
            if error <= POSITION_TOLERANCE or (error < closest_error and not keep_start):
                closest, closest_error = q, error
            if error <= POSITION_TOLERANCE:
                break
        return closest, closest_error, iterations

    def _descend(self, position: PositionTask, pointing: PointingTask | None, q: np.ndarray,
                 data, limits: JointLimits | None = None, max_iterations: int = MAX_ITERATIONS,
                 stop: float = _STOP_FRACTION * POSITION_TOLERANCE) -> tuple[np.ndarray, float, int]:
        """Iterate from ``q``: the final (or, with pointing, the last reaching) configuration, its error, iterations.

        ``limits``: the box every iterate stays in (default: the joints' position limits).
        ``max_iterations``: the budget; ``stop``: the error [m] that ends it.
        """
        limits = self.limits if limits is None else limits
        reached: tuple[np.ndarray, float] | None = None
        previous, stalled, iterations = np.inf, 0, 0
        for iteration in range(max_iterations + 1):
            hand = self.arm.hand_state(q, data)
            error = position.error(hand)
            error_norm = distance(error)
            if error_norm <= stop:
                reached = (q, error_norm)
                if pointing is None:
                    return q, error_norm, iterations
            stalled = stalled + 1 if error_norm > previous - _STALL_IMPROVEMENT else 0
            previous = error_norm
            if iteration == max_iterations or (reached is None and stalled >= _STALL_LIMIT):
                break
            iterations += 1
            step = self._step(hand, q, position, error, error_norm, pointing, limits)
            largest = max(map(abs, step.tolist()))
            if reached is not None and largest < _POINTING_SETTLED:
                break
            if largest > _MAX_STEP:
                step *= _MAX_STEP / largest
            q = limits.clamp(q + limits.fraction_inside(q, step) * step)
        if reached is not None and error_norm > stop:
            # The pointing task drifted the hand off the target: keep the last reaching iterate.
            return reached[0], reached[1], iterations
        return q, error_norm, iterations

    def _step(self, hand: HandState, q: np.ndarray, position: PositionTask, error: np.ndarray, error_norm: float,
              pointing: PointingTask | None, limits: JointLimits) -> np.ndarray:
        """One joint step [rad]: position first, the secondary task in its null space, joints at a limit locked."""
        error, damping = position.steering(error, error_norm)
        jacobian = position.jacobian(hand)
        at_limits = limits.at_limits(q)
        free = None  # None: every joint free
        while True:
            masked = jacobian if free is None else jacobian * free
            if pointing is None:
                step = self._with_posture(masked, error, damping, q, free)
            else:
                step = _with_pointing(masked, error, damping, hand, pointing, free)
            if at_limits is None:
                return step
            blocked = limits.blocking(at_limits, step)
            if free is not None:
                blocked &= free
            if not np.count_nonzero(blocked):
                return step
            free = ~blocked if free is None else free & ~blocked

    def _with_posture(self, jacobian: np.ndarray, error: np.ndarray, damping: float, q: np.ndarray,
                      free: np.ndarray | None) -> np.ndarray:
        """``J+ e + N z`` with ``z`` the posture step, as ``J^T A^-1 (e - J z) + z``: one 3x3 solve."""
        z = self.posture.step(q)
        if free is not None:
            z *= free
        return jacobian.T @ _solve_gram(jacobian, damping, error - jacobian @ z) + z


def _with_pointing(jacobian: np.ndarray, error: np.ndarray, damping: float, hand: HandState,
                   pointing: PointingTask, free: np.ndarray | None) -> np.ndarray:
    """The position step, plus the pointing step through the position task's null-space projector."""
    weighted = _solve_gram(jacobian, damping, np.column_stack([error, jacobian]))  # A^-1 [e, J]
    primary = jacobian.T @ weighted[:, 0]
    projector = (np.eye(len(primary)) if free is None else np.diag(free * 1.0)) - jacobian.T @ weighted[:, 1:]
    turning = pointing.jacobian(hand)
    remaining = pointing.gain * pointing.error(hand) - turning @ primary
    projected = turning @ projector
    return primary + projected.T @ _solve_gram(projected, pointing.damping, remaining)


def _solve_gram(jacobian: np.ndarray, damping: float, rhs: np.ndarray) -> np.ndarray:
    """``(J J^T + damping I)^-1 rhs`` for a (3, n) ``jacobian``; ``rhs`` (3,) or (3, k).

    The damped Gram matrix is symmetric positive definite; at this size its
    closed-form inverse (cofactors over the determinant) in plain floats costs
    a fraction of a LAPACK call.
    """
    (a, b, c), (_, d, f), (_, _, g) = (jacobian @ jacobian.T).tolist()
    a += damping
    d += damping
    g += damping
    c00, c01, c02 = d * g - f * f, c * f - b * g, b * f - c * d
    c11, c12, c22 = a * g - c * c, b * c - a * f, a * d - b * b
    scale = 1.0 / (a * c00 + b * c01 + c * c02)
    if rhs.ndim == 1:
        x, y, z = rhs.tolist()
        return np.array([(c00 * x + c01 * y + c02 * z) * scale, (c01 * x + c11 * y + c12 * z) * scale,
                         (c02 * x + c12 * y + c22 * z) * scale])
    return np.array([[c00, c01, c02], [c01, c11, c12], [c02, c12, c22]]) @ rhs * scale
