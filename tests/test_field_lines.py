"""Field lines: they follow B, close on themselves, carry |B|, and batch into segments."""

import numpy as np
import pytest

from field import Loop, biot_savart, field_lines
from field.field_lines import LineEnd


@pytest.fixture(scope="module")
def circle_lines():
    loop = Loop.circle(1.0, n=64)
    return loop, field_lines(loop, count=24, max_steps=600)


def test_lines_are_tangent_to_the_field(circle_lines):
    loop, lines = circle_lines
    segments, _ = lines.segments()
    midpoints = segments.mean(axis=1)
    tangents = segments[:, 1] - segments[:, 0]
    b = biot_savart(midpoints, loop)
    cosine = np.sum(tangents * b, axis=1) / (np.linalg.norm(tangents, axis=1) * np.linalg.norm(b, axis=1))
    assert cosine.min() > 0.999


def test_magnitude_is_the_field_at_each_vertex(circle_lines):
    loop, lines = circle_lines
    for i in range(len(lines)):
        points, magnitude = lines.line(i)
        np.testing.assert_allclose(magnitude, np.linalg.norm(biot_savart(points, loop), axis=1), rtol=1e-9)


def test_lines_near_the_wire_close_and_the_rest_leave_or_run_out(circle_lines):
    loop, lines = circle_lines
    closed = np.all(lines.ends == LineEnd.CLOSED, axis=1)
    assert closed.sum() >= len(lines) // 3
    for i in np.flatnonzero(closed):
        points, _ = lines.line(i)
        np.testing.assert_allclose(points[0], points[-1])
    centre = loop.centroid
    extent = 2.5 * 1.0
    for i in np.flatnonzero(~closed):
        points, _ = lines.line(i)
        inside = np.all(np.abs(points[1:-1] - centre) <= extent + 1e-9, axis=1)
        assert inside.all()


def test_segments_batch_every_line(circle_lines):
    _, lines = circle_lines
    segments, magnitude = lines.segments()
    assert segments.shape == (int(np.sum(lines.lengths - 1)), 2, 3)
    assert magnitude.shape == segments.shape[:2]
    assert np.all(np.isfinite(segments)) and np.all(magnitude > 0)


def test_every_line_threads_the_loop():
    """Seeds lie on a spanning surface: each line passes through the loop's interior."""
    loop = Loop.folded(0.5)
    lines = field_lines(loop, count=12, max_steps=400)
    from field import solid_angle

    for i in range(len(lines)):
        points, _ = lines.line(i)
        omega = solid_angle(points, loop.vertices)
        assert np.abs(np.diff(omega)).max() > 2 * np.pi  # a 4 pi jump: it crossed the surface


def test_reversed_current_orders_lines_the_other_way():
    loop = Loop.circle(1.0)
    forward = field_lines(loop, count=4, max_steps=100)
    backward = field_lines(loop, count=4, max_steps=100, current=-1.0)
    np.testing.assert_allclose(backward.line(2)[0], forward.line(2)[0][::-1])


@pytest.mark.parametrize("kwargs, message", [({"count": -1}, "count"), ({"max_steps": 1}, "max_steps"),
                                             ({"step": 0.0}, "step"), ({"step": float("nan")}, "step"),
                                             ({"current": 0.0}, "current")])
def test_bad_arguments_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        field_lines(Loop.circle(1.0), **kwargs)


def test_zero_lines():
    assert field_lines(Loop.circle(1.0), count=0).segments()[0].shape == (0, 2, 3)
