"""Disturbances: reproducible per step, of the stated size and direction, composable."""

import math

import numpy as np
import pytest

from field import Loop, deformations
from field.noise import standard_normal

BASE = Loop.circle(1.0, n=63)


def test_noise_is_a_pure_function_of_seed_stream_and_step():
    a = standard_normal(1, 2, 3, (1000,))
    np.testing.assert_array_equal(a, standard_normal(1, 2, 3, (1000,)))
    for other in ((2, 2, 3), (1, 3, 3), (1, 2, 4)):
        assert not np.allclose(a, standard_normal(*other, (1000,)))
    big = standard_normal(0, 0, 0, (200_000,))
    assert abs(big.mean()) < 0.01 and abs(big.std() - 1) < 0.01
    assert abs(np.mean(big**4) - 3) < 0.05  # Gaussian kurtosis


def test_isotropic_noise_size_and_reproducibility():
    provider = deformations.IsotropicNoise(BASE, sigma=0.05, seed=4)
    offsets = np.concatenate([provider(k).vertices - BASE.vertices for k in range(200)])
    assert offsets.std(axis=0) == pytest.approx([0.05] * 3, rel=0.05)
    np.testing.assert_array_equal(provider(17).vertices, provider(17).vertices)
    assert not np.allclose(provider(17).vertices, provider(18).vertices)
    np.testing.assert_array_equal(deformations.IsotropicNoise(BASE, 0.0)(5).vertices, BASE.vertices)


def test_cylindrical_noise_is_radial_and_normal_only():
    provider = deformations.CylindricalNoise(BASE, sigma=0.05, seed=2)
    offsets = np.concatenate([provider(k).vertices - BASE.vertices for k in range(100)])
    tangents = np.tile(np.stack([-np.sin(np.arange(63) * 2 * np.pi / 63), np.cos(np.arange(63) * 2 * np.pi / 63),
                                 np.zeros(63)], axis=1), (100, 1))
    assert np.abs(np.sum(offsets * tangents, axis=1)).max() < 1e-12
    assert offsets[:, 2].std() == pytest.approx(0.05, rel=0.05)


@pytest.mark.parametrize("direction", ["perpendicular", "parallel"])
def test_cosine_wave_amplitude_and_direction(direction):
    wave = deformations.CosineWave(BASE, amplitude_ratio=0.2, direction=direction)
    offsets = np.stack([wave(k).vertices - BASE.vertices for k in range(0, 200, 7)])
    size = np.linalg.norm(offsets, axis=2)
    assert size.max() == pytest.approx(0.2 * BASE.mean_radius, rel=0.02)
    if direction == "perpendicular":
        np.testing.assert_allclose(offsets[..., :2], 0.0, atol=1e-12)
    else:
        np.testing.assert_allclose(offsets[..., 2], 0.0, atol=1e-12)
    assert not np.allclose(offsets[0], offsets[1])  # it travels


def test_rigid_motion_respects_its_bounds():
    motion = deformations.RigidMotion(BASE, amplitude=(0.1, 0.05, 0.02), angle_amplitude=0.3, period=4.0, dt=0.01)
    centroids = np.stack([motion(k).centroid for k in range(800)])
    velocity = np.diff(centroids, axis=0) / motion.dt
    acceleration = np.diff(velocity, axis=0) / motion.dt
    assert np.linalg.norm(velocity, axis=1).max() <= motion.max_speed * 1.01
    assert np.linalg.norm(acceleration, axis=1).max() <= motion.max_acceleration * 1.01
    shape = motion(123)
    np.testing.assert_allclose(shape.segment_lengths, BASE.segment_lengths, rtol=1e-12)  # rigid


def test_disturbances_compose():
    combined = deformations.RigidMotion(deformations.CosineWave(BASE, 0.2), amplitude=(0.1, 0, 0))
    assert combined(10).n == BASE.n
    assert not np.allclose(combined(10).vertices, BASE.vertices)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: deformations.IsotropicNoise(BASE, sigma=-0.1), "sigma"),
        (lambda: deformations.IsotropicNoise(BASE, sigma=0.1, seed=-1), "seed"),
        (lambda: deformations.CosineWave(BASE, 0.2, direction="sideways"), "direction"),
        (lambda: deformations.CosineWave(BASE, 0.2, mode=0), "mode"),
        (lambda: deformations.RigidMotion(BASE, amplitude=(0, np.nan, 0)), "amplitude"),
        (lambda: deformations.RigidMotion(BASE, period=0), "period"),
        (lambda: deformations.IsotropicNoise("loop", 0.1), "base"),
    ],
)
def test_bad_settings_are_named(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_bad_step_is_named():
    with pytest.raises(ValueError, match="step"):
        deformations.IsotropicNoise(BASE, 0.1)(-1)
    assert math.isfinite(deformations.CosineWave(BASE, 0.2).phase(3.0))
