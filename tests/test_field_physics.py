"""The field against closed-form physics, an independent implementation, and bad input."""

import math

import numpy as np
import pytest

from field import MU0, Loop, biot_savart
from field.kernels import segment_field, segment_field_numpy


def test_on_axis_field_of_a_circle():
    radius, current = 0.7, 2.5
    loop = Loop.circle(radius, n=4096)
    z = np.array([0.0, 0.1, 0.5, 1.3, 4.0])
    b = biot_savart(np.stack([np.zeros_like(z), np.zeros_like(z), z], axis=1), loop, current)
    expected = MU0 * current * radius**2 / (2 * (radius**2 + z**2) ** 1.5)
    np.testing.assert_allclose(b[:, 2], expected, rtol=1e-6)
    np.testing.assert_allclose(b[:, :2], 0.0, atol=1e-12 * expected.max())


def test_centre_of_a_square_loop():
    side, current = 0.3, 1.7
    h = side / 2
    loop = Loop([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]])
    b = biot_savart([0.0, 0.0, 0.0], loop, current)
    expected = 2 * math.sqrt(2) * MU0 * current / (math.pi * side)
    assert b[2] == pytest.approx(expected, rel=1e-12)
    assert abs(b[0]) < 1e-12 * expected and abs(b[1]) < 1e-12 * expected


def test_amperes_law_around_the_wire():
    loop = Loop.circle(1.0, n=64)
    a, b = loop.vertices[10], loop.vertices[11]
    centre = (a + b) / 2
    tangent = (b - a) / np.linalg.norm(b - a)
    u = np.cross(tangent, [0, 0, 1.0])
    u /= np.linalg.norm(u)
    w = np.cross(tangent, u)
    r = 1e-3
    phi = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    ring = centre + r * (np.outer(np.cos(phi), u) + np.outer(np.sin(phi), w))
    dl = r * (np.outer(-np.sin(phi), u) + np.outer(np.cos(phi), w)) * (2 * np.pi / len(phi))
    current = 3.0
    circulation = np.sum(biot_savart(ring, loop, current) * dl)
    assert abs(circulation) == pytest.approx(MU0 * current, rel=1e-4)
    # and zero for a small path that does not enclose the wire
    away = ring + 5 * r * u
    assert abs(np.sum(biot_savart(away, loop, current) * dl)) < 1e-6 * MU0 * current


def test_divergence_free_away_from_the_wire():
    rng = np.random.default_rng(3)
    loop = Loop.trefoil(1.0)
    points = rng.uniform(-2, 2, size=(200, 3))
    from field import wire_distance

    points = points[wire_distance(points, loop.vertices) > 0.2]
    h = 1e-4
    divergence = np.zeros(len(points))
    for axis in range(3):
        e = np.zeros(3)
        e[axis] = h
        divergence += (biot_savart(points + e, loop)[:, axis] - biot_savart(points - e, loop)[:, axis]) / (2 * h)
    scale = np.linalg.norm(biot_savart(points, loop), axis=1) / 0.2  # |B| / distance to wire
    assert np.max(np.abs(divergence) / scale) < 1e-5


def test_compiled_kernel_matches_numpy_reference():
    rng = np.random.default_rng(7)
    for n, m in ((3, 10), (64, 2000), (257, 300)):
        vertices = rng.normal(size=(n, 3))
        points = rng.normal(size=(m, 3)) * 2
        fast = segment_field(points, vertices, 1.3)
        slow = segment_field_numpy(points, vertices, 1.3)
        relative = np.linalg.norm(fast - slow, axis=1) / np.linalg.norm(slow, axis=1)
        assert relative.max() < 1e-12, (n, m, relative.max())


def test_matches_magpylib_on_random_non_planar_loops():
    magpylib = pytest.importorskip("magpylib", reason="magpylib is a test dependency: pip install '.[test]'")
    rng = np.random.default_rng(11)
    for _ in range(5):
        n = int(rng.integers(5, 80))
        t = np.sort(rng.uniform(0, 2 * np.pi, n))
        vertices = np.stack([np.cos(t), np.sin(t), rng.uniform(-0.5, 0.5, n)], axis=1) * rng.uniform(0.1, 2)
        loop = Loop(vertices)
        points = rng.normal(size=(500, 3))
        ours = biot_savart(points, loop, current=0.8)
        source = magpylib.current.Polyline(current=0.8, vertices=np.vstack([vertices, vertices[:1]]))
        theirs = source.getB(points)
        # magpylib uses CODATA mu0, which differs from 4 pi 1e-7 by ~5e-10 relative.
        relative = np.linalg.norm(ours - theirs, axis=1) / np.linalg.norm(theirs, axis=1)
        assert np.median(relative) < 1e-8 and relative.max() < 1e-6


def test_points_on_and_near_the_wire_are_finite():
    rng = np.random.default_rng(5)
    loop = Loop.trefoil(0.5, n=90)
    v = loop.vertices
    w = np.roll(v, -1, axis=0)
    on_segments = v + rng.uniform(0, 1, size=(len(v), 1)) * (w - v)
    points = np.concatenate([v, (v + w) / 2, on_segments, on_segments + 1e-13, on_segments + 1e-9])
    for fn in (biot_savart, lambda p, L: segment_field_numpy(p, L.vertices)):
        b = fn(points, loop)
        assert np.all(np.isfinite(b))
        # never larger than the peak of a regularised straight wire, mu0 I / (4 pi eps) * 2
        assert np.abs(b).max() < MU0 / (4 * np.pi * 1e-9) * 4


def test_reversing_the_current_reverses_the_field():
    loop = Loop.saddle(0.5)
    points = np.random.default_rng(0).normal(size=(50, 3))
    np.testing.assert_allclose(biot_savart(points, loop.reversed()), -biot_savart(points, loop), atol=1e-18)
    np.testing.assert_allclose(biot_savart(points, loop, current=-2.0), -2 * biot_savart(points, loop), rtol=1e-12)


def test_single_point_and_batch_shapes():
    loop = Loop.circle(1.0)
    assert biot_savart([0.1, 0.2, 0.3], loop).shape == (3,)
    assert biot_savart(np.zeros((7, 3)), loop).shape == (7, 3)
    assert biot_savart(np.zeros((0, 3)), loop).shape == (0, 3)


@pytest.mark.parametrize(
    "points, message",
    [
        ([[np.nan, 0, 0]], "finite"),
        ([[np.inf, 0, 0]], "finite"),
        ([[0, 0]], "shape"),
        ("abc", "numbers"),
    ],
)
def test_bad_points_are_named(points, message):
    with pytest.raises(ValueError, match=message):
        biot_savart(points, Loop.circle(1.0))


def test_bad_loop_and_current_are_named():
    with pytest.raises(ValueError, match="field.Loop"):
        biot_savart([0, 0, 0], np.eye(3))
    with pytest.raises(ValueError, match="current"):
        biot_savart([0, 0, 0], Loop.circle(1.0), current=float("nan"))
    with pytest.raises(ValueError, match="core_radius"):
        biot_savart([0, 0, 0], Loop.circle(1.0), core_radius=0.0)
