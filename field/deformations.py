"""The paper's disturbances as per-step loop providers: ``provider(step) -> Loop``.

Each provider is a pure function of the step (random ones of their explicit
seed too), so any step can be recomputed alone, e.g. when a viewer scrubs
back. A provider's ``base`` is a :class:`~field.Loop` or another provider, so
disturbances compose: ``RigidMotion(CosineWave(loop, 0.2), ...)``.

- :class:`IsotropicNoise`: every vertex moves by N(0, sigma^2) in x, y and z,
  afresh every step.
- :class:`CylindricalNoise`: N(0, sigma^2) along each vertex's radial direction
  in the loop's plane and along the plane's normal.
- :class:`CosineWave`: a travelling cosine wave of time-varying frequency,
  perpendicular to the plane or parallel to it (radial), amplitude given as a
  fraction of the loop's mean radius.
- :class:`RigidMotion`: smooth translation and rotation with bounded velocity
  and acceleration (reported by the provider).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal

import numpy as np

from . import checks
from .loop import Loop
from .noise import standard_normal

LoopSource = Loop | Callable[[int], Loop]


def _check_positive(name: str, value: float, allow_zero: bool = False) -> float:
    return checks.number(name, value, 0.0, low_open=not allow_zero)


def _check_seed(seed) -> int:
    return checks.integer("seed", seed, 0, 2**63 - 1)


class _Provider:
    """Shared plumbing: the undisturbed loop at a step, and step validation."""

    def __init__(self, base: LoopSource, dt: float) -> None:
        if not (isinstance(base, Loop) or callable(base)):
            raise ValueError(f"base must be a Loop or a step -> Loop provider, got {type(base).__name__}")
        self.base = base
        self.dt = _check_positive("dt", dt)

    def base_at(self, step: int) -> Loop:
        checks.integer("step", step, 0)
        return self.base if isinstance(self.base, Loop) else self.base(step)

    def __call__(self, step: int) -> Loop:
        loop = self.base_at(step)
        return Loop(loop.vertices + self.displacement(loop, int(step)))

    def displacement(self, loop: Loop, step: int) -> np.ndarray:
        raise NotImplementedError


class _Noise(_Provider):
    """Gaussian vertex noise of std ``sigma`` [m], new every step, from block (seed, stream, step)."""

    def __init__(self, base: LoopSource, sigma: float, seed: int = 0, stream: int = 0, dt: float = 0.05) -> None:
        super().__init__(base, dt)
        self.sigma = _check_positive("sigma", sigma, allow_zero=True)
        self.seed = _check_seed(seed)
        self.stream = _check_seed(stream)

    def _normal(self, step: int, shape) -> np.ndarray:
        return self.sigma * standard_normal(self.seed, self.stream, step, shape)


class IsotropicNoise(_Noise):
    """Isotropic Gaussian vertex noise of std ``sigma`` [m] per axis, new every step."""

    def displacement(self, loop: Loop, step: int) -> np.ndarray:
        return self._normal(step, (loop.n, 3))


class CylindricalNoise(_Noise):
    """Gaussian noise of std ``sigma`` [m] along each vertex's radial direction and the plane normal."""

    def displacement(self, loop: Loop, step: int) -> np.ndarray:
        z = self._normal(step, (loop.n, 2))
        return z[:, :1] * _radial_directions(loop) + z[:, 1:] * loop.plane().normal


class CosineWave(_Provider):
    """A cosine wave travelling around the loop, with a frequency that varies in time.

    Vertex i at arc angle theta_i moves by ``A R cos(mode theta_i - phi(t))``,
    ``A = amplitude_ratio``, ``R`` the loop's mean radius, along the plane's
    normal (``"perpendicular"``) or radially in the plane (``"parallel"``).
    The frequency is ``f(t) = frequency (1 + variation sin(2 pi t / period))``
    [Hz] and ``phi`` its integral, so the wave speeds up and slows down.
    """

    def __init__(
        self,
        base: LoopSource,
        amplitude_ratio: float,
        direction: Literal["perpendicular", "parallel"] = "perpendicular",
        mode: int = 2,
        frequency: float = 0.5,
        variation: float = 0.5,
        period: float = 8.0,
        dt: float = 0.05,
    ) -> None:
        super().__init__(base, dt)
        self.amplitude_ratio = _check_positive("amplitude_ratio", amplitude_ratio, allow_zero=True)
        self.direction = checks.choice("direction", direction, ("perpendicular", "parallel"))
        self.mode = checks.integer("mode (waves around the loop)", mode, 1, 1000)
        self.frequency = _check_positive("frequency", frequency, allow_zero=True)
        self.variation = checks.number("variation", variation, 0.0, 1.0, high_open=True)
        self.period = _check_positive("period", period)

    def phase(self, t: float) -> float:
        """Wave phase [rad] at time ``t`` [s]: the integral of 2 pi f(t)."""
        w = 2.0 * math.pi / self.period
        return 2.0 * math.pi * self.frequency * (t + self.variation * (1.0 - math.cos(w * t)) / w)

    def displacement(self, loop: Loop, step: int) -> np.ndarray:
        arc = np.concatenate([[0.0], np.cumsum(loop.segment_lengths)[:-1]])
        theta = 2.0 * math.pi * arc / loop.length
        size = self.amplitude_ratio * loop.mean_radius * np.cos(self.mode * theta - self.phase(step * self.dt))
        direction = loop.plane().normal if self.direction == "perpendicular" else _radial_directions(loop)
        return size[:, None] * direction


class RigidMotion(_Provider):
    """Smooth rigid motion: sinusoidal translation and rotation about the plane's normal.

    ``translation(t) = amplitude * (sin(w t), sin(w t + pi/2), sin(w t + pi/4))``
    [m] per axis and rotation ``angle(t) = angle_amplitude sin(w t)`` [rad] about
    the base loop's normal through its centroid, ``w = 2 pi / period``. The
    bounds follow: speed <= |amplitude| w, acceleration <= |amplitude| w^2.
    """

    _PHASES = np.array([0.0, math.pi / 2, math.pi / 4])

    def __init__(
        self,
        base: LoopSource,
        amplitude=(0.05, 0.05, 0.0),
        angle_amplitude: float = 0.2,
        period: float = 6.0,
        dt: float = 0.05,
    ) -> None:
        super().__init__(base, dt)
        self.amplitude = checks.coordinates("amplitude", amplitude, "(3,)")
        self.angle_amplitude = _check_positive("angle_amplitude", angle_amplitude, allow_zero=True)
        self.period = _check_positive("period", period)

    @property
    def omega(self) -> float:
        return 2.0 * math.pi / self.period

    @property
    def max_speed(self) -> float:
        """Upper bound of the centroid's speed [m/s]."""
        return float(np.linalg.norm(self.amplitude)) * self.omega

    @property
    def max_acceleration(self) -> float:
        """Upper bound of the centroid's acceleration [m/s^2]."""
        return float(np.linalg.norm(self.amplitude)) * self.omega**2

    def __call__(self, step: int) -> Loop:
        loop = self.base_at(step)
        t = int(step) * self.dt
        plane = loop.plane()
        angle = self.angle_amplitude * math.sin(self.omega * t)
        rotation = _axis_angle(plane.normal, angle)
        offset = self.amplitude * np.sin(self.omega * t + self._PHASES)
        moved = (loop.vertices - plane.centroid) @ rotation.T + plane.centroid + offset
        return Loop(moved)


def _radial_directions(loop: Loop) -> np.ndarray:
    """Unit in-plane directions from the centroid to each vertex, shape (n, 3)."""
    plane = loop.plane()
    r = loop.vertices - plane.centroid
    r = r - np.outer(r @ plane.normal, plane.normal)
    norms = np.linalg.norm(r, axis=1, keepdims=True)
    # A vertex at the centroid has no radial direction; axis1 is as good as any.
    return np.where(norms > 0, r / np.where(norms > 0, norms, 1.0), plane.axis1)


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)
