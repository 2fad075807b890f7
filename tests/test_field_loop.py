"""Loop validation, presets, control-point curves, planes and transforms."""

import math

import numpy as np
import pytest

from field import PRESETS, Loop
from field.kernels import wire_distance
from tests.shapes import teardrop


@pytest.mark.parametrize(
    "vertices, message",
    [
        ([[0, 0, 0], [1, 0, 0]], "at least 3 vertices"),
        ([[0, 0, 0], [1, 0, 0], [1, 0, 0], [0, 1, 0]], "segment 1 -> 2 has zero length"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0]], "segment 3 -> 0 .*do not repeat the first vertex"),
        ([[0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3]], "collinear"),
        ([[0, 0, 0], [1, 0, 0], [0, np.nan, 0]], r"vertices\[2\] must be finite"),
        ([[0, 0, 0], [1, 0, 0], [0, np.inf, 0]], r"vertices\[2\] must be finite"),
        ([[0, 0], [1, 0], [0, 1]], r"shape \(n, 3\)"),
        ([["a", 0, 0], [1, 0, 0], [0, 1, 0]], "numbers"),
        ([[1, 1, 1]] * 4, "zero length"),
        ([[0, 0, 0], [1, 0, 0], [0, 0, 0], [1, 0, 0]], "distinct|collinear"),
    ],
)
def test_invalid_loops_are_rejected_with_the_reason(vertices, message):
    with pytest.raises(ValueError, match=message):
        Loop(vertices)


def test_loop_is_immutable():
    source = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float)
    loop = Loop(source)
    source[0] = 5  # the caller's array is copied
    assert np.all(loop.vertices[0] == 0)
    with pytest.raises(ValueError):
        loop.vertices[0, 0] = 1.0


def test_circle_geometry_and_plane():
    loop = Loop.circle(0.5, n=400, center=(1, 2, 3))
    assert loop.length == pytest.approx(2 * math.pi * 0.5, rel=1e-4)
    np.testing.assert_allclose(loop.centroid, [1, 2, 3], atol=1e-12)
    plane = loop.plane()
    np.testing.assert_allclose(plane.normal, [0, 0, 1], atol=1e-12)  # counter-clockwise from +z
    assert plane.residual < 1e-12
    np.testing.assert_allclose(np.cross(plane.normal, plane.axis1), plane.axis2, atol=1e-12)
    np.testing.assert_allclose(loop.reversed().plane().normal, [0, 0, -1], atol=1e-12)


def test_presets_are_valid_loops_with_their_shape():
    for name in PRESETS:
        loop = getattr(Loop, name)(1.0)
        assert loop.n >= 32
    folded = Loop.folded(1.0, angle=math.pi / 2)
    assert folded.plane().residual > 0.1
    back = folded.vertices[folded.vertices[:, 2] > 1e-9]
    np.testing.assert_allclose(back[:, 0], 0.0, atol=1e-12)  # the folded half stands vertically
    np.testing.assert_allclose(Loop.folded(1.0, angle=0.0).vertices, Loop.circle(1.0).vertices, atol=1e-12)
    double = Loop.double(1.0, separation=0.2)
    assert double.length == pytest.approx(2 * 2 * math.pi, rel=0.02)  # two turns
    assert Loop.saddle(1.0, height=0.3).vertices[:, 2].max() == pytest.approx(0.3)
    trefoil = Loop.trefoil(1.0)
    assert np.linalg.norm(trefoil.vertices, axis=1).max() == pytest.approx(1.0, rel=0.01)


def test_no_preset_touches_itself():
    for name in PRESETS:
        v = getattr(Loop, name)(1.0).vertices
        d = np.linalg.norm(v[:, None] - v[None], axis=2)
        n = len(v)
        idx = np.arange(n)
        gap = np.abs(idx[:, None] - idx[None])
        far_apart = np.minimum(gap, n - gap) > 3
        assert d[far_apart].min() > 0.05, name


def test_from_control_points_passes_through_them_evenly_spaced():
    control = np.array([[0.3, 0, 0], [0, 0.2, 0.05], [-0.25, 0, 0], [0, -0.2, -0.05], [0.1, -0.1, 0.0]])
    loop = Loop.from_control_points(control, n=256)
    assert loop.n == 256
    assert wire_distance(control, loop.vertices).max() < 2e-3
    lengths = loop.segment_lengths
    assert lengths.std() / lengths.mean() < 0.02
    # same points in the same order give the same curve; reversed order reverses the current
    again = Loop.from_control_points(control, n=256)
    np.testing.assert_array_equal(again.vertices, loop.vertices)
    assert np.dot(Loop.from_control_points(control[::-1], n=256).plane().normal, loop.plane().normal) < -0.99


def test_from_control_points_rejects_bad_input():
    with pytest.raises(ValueError, match="at least 3"):
        Loop.from_control_points([[0, 0, 0], [1, 0, 0]])
    with pytest.raises(ValueError, match="zero length"):
        Loop.from_control_points([[0, 0, 0], [0, 0, 0], [1, 0, 0], [0, 1, 0]])
    with pytest.raises(ValueError, match="resolution"):
        Loop.from_control_points([[0, 0, 0], [1, 0, 0], [0, 1, 0]], n=2)


def test_transformed_rotates_and_translates():
    loop = Loop.circle(1.0)
    quarter = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], dtype=float)  # +z -> -x... about y
    moved = loop.transformed(quarter, [1, 2, 3])
    np.testing.assert_allclose(moved.centroid, [1, 2, 3], atol=1e-12)
    np.testing.assert_allclose(moved.plane().normal, quarter @ [0, 0, 1], atol=1e-12)
    with pytest.raises(ValueError, match="rotation"):
        loop.transformed(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="translation"):
        loop.transformed(None, [0, np.nan, 0])


@pytest.mark.parametrize("kwargs, message", [({"radius": -1}, "radius"), ({"radius": float("nan")}, "radius"),
                                             ({"n": 2}, "resolution")])
def test_bad_preset_sizes_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Loop.circle(**kwargs)


def test_the_opening_of_a_circle_or_an_ellipse_is_its_centre():
    circle = Loop.circle(0.05, 32)
    ellipse = Loop.ellipse(0.05, 0.02, 40, center=(1.0, 2.0, 3.0))
    for loop, clearance in ((circle, 0.05 * math.cos(math.pi / 32)), (ellipse, 0.02)):
        opening = loop.opening()
        assert np.linalg.norm(opening.point - loop.centroid) < 2e-4
        assert opening.clearance == pytest.approx(clearance, abs=2e-4)
        assert loop.room(loop.centroid) == pytest.approx(clearance, abs=2e-4)


def test_the_opening_of_a_teardrop_is_in_its_bulb_and_matches_a_brute_force_search():
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # a loop hanging in the xz plane
    loop = Loop(teardrop()).transformed(rotation, (0.2, -0.1, 0.4))
    opening = loop.opening()
    plane = loop.plane()
    # brute force: a fine grid of the plane, the farthest point from the projected polyline that is inside
    u, v = np.meshgrid(np.linspace(-0.04, 0.04, 161), np.linspace(-0.04, 0.08, 241))
    candidates = plane.centroid + u.reshape(-1, 1) * plane.axis1 + v.reshape(-1, 1) * plane.axis2
    rooms = np.array([loop.room(p) for p in candidates])
    assert opening.clearance == pytest.approx(rooms.max(), abs=5e-4)
    assert opening.clearance > loop.room(loop.centroid) + 0.005  # the centroid sits up the neck
    assert abs(float((opening.point - plane.centroid) @ plane.normal)) < 1e-12  # in the plane
    assert loop.room(opening.point) == pytest.approx(opening.clearance, abs=1e-9)
    bulb = np.array([0.2, -0.1, 0.4])  # where the teardrop's round part is centred
    assert np.linalg.norm(opening.point - bulb) < 0.005


def test_a_crescent_has_no_room_at_its_centroid_but_an_opening_in_its_horns():
    # a crescent: the outer circle's right half, back along an inner arc
    half = np.linspace(-0.45 * math.pi, 0.45 * math.pi, 32)
    right = np.stack([0.05 * np.cos(half), 0.05 * np.sin(half)], axis=1)
    inner = np.stack([0.012 + 0.03 * np.cos(half[::-1]), 0.05 * np.sin(half[::-1])], axis=1)
    crescent = Loop(np.column_stack([np.vstack([right, inner]), np.zeros(64)]))
    assert crescent.room(crescent.centroid) == 0.0  # the centroid is outside the crescent
    opening = crescent.opening()
    assert opening.clearance > 0.003
    assert crescent.room(opening.point) == pytest.approx(opening.clearance, abs=1e-9)


def test_the_outer_radius_is_the_farthest_vertex_from_the_centroid():
    t = np.linspace(0.0, 2 * math.pi, 24, endpoint=False)
    ellipse = Loop(np.c_[0.03 * np.cos(t), 0.01 * np.sin(t), np.zeros_like(t)] + (0.2, -0.1, 0.4))
    assert ellipse.outer_radius == pytest.approx(0.03, rel=1e-12)
    assert ellipse.mean_radius < ellipse.outer_radius
