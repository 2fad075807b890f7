"""The insertion controller: passing through, stopping, alpha/beta, moving loops."""

import math

import numpy as np
import pytest

from field import InsertionParams, Loop, StopReason, biot_savart, deformations, insert, next_reference

PARAMS = InsertionParams(gamma=0.02)
LOOPS = {
    "planar": Loop.circle(1.0),
    "folded": Loop.folded(1.0, angle=math.pi / 2),
    "double": Loop.double(1.0, separation=0.2),
}


def ring_of_starts(loop: Loop, distance: float):
    """Starts on the side the field enters from (opposite the loop's normal), in a cone."""
    plane = loop.plane()
    starts = []
    for polar in (0.0, 0.3, 0.6):
        for azimuth in np.linspace(0, 2 * np.pi, 6, endpoint=False):
            sideways = math.cos(azimuth) * plane.axis1 + math.sin(azimuth) * plane.axis2
            direction = -math.cos(polar) * plane.normal + math.sin(polar) * sideways
            starts.append(plane.centroid + distance * loop.mean_radius * direction)
    return starts


@pytest.mark.parametrize("name", sorted(LOOPS))
@pytest.mark.parametrize("reverse", [False, True], ids=["current-forward", "current-reversed"])
def test_passes_through_and_stops_inside_from_many_starts(name, reverse):
    loop = LOOPS[name].reversed() if reverse else LOOPS[name]
    turns = 2 if name == "double" else 1
    for start in ring_of_starts(loop, 1.5):
        result = insert(loop, start, PARAMS, max_steps=600)
        assert result.passed_through, start
        assert result.linking_number == turns  # along the normal: +1 per turn
        assert result.stop_reason is StopReason.FIELD_PEAK
        assert np.linalg.norm(result.stop_point - loop.centroid) < loop.mean_radius
        # it crossed to the normal's side: the side is set by the current's direction
        assert np.dot(result.stop_point - loop.centroid, loop.plane().normal) > 0
        assert result.crossing_index <= result.stop_index


def test_reversing_the_current_approaches_from_the_other_side():
    loop = Loop.circle(1.0)
    below, above = (0.2, 0.1, -1.5), (0.2, 0.1, 1.5)
    assert insert(loop, below, PARAMS).passed_through
    assert insert(loop.reversed(), above, PARAMS).passed_through
    # against the field the hand is led away, around the outside, not through in time
    assert not insert(loop, above, PARAMS, max_steps=60).passed_through


def crossing_radius(result, loop):
    return float(np.linalg.norm(result.crossing_point - loop.centroid))


@pytest.mark.parametrize("start", [(0.8, 0.0, -1.2), (1.5, 0.5, -1.0), (0.3, 0.2, -2.0)])
def test_alpha_over_beta_crosses_closer_to_the_centre_and_beta_sooner(start):
    loop = Loop.circle(1.0)
    runs = {ab: insert(loop, start, InsertionParams(alpha=ab[0], beta=ab[1], gamma=0.02), max_steps=2000)
            for ab in [(1, 10), (1, 2), (1, 1), (2, 1), (10, 1)]}
    assert all(r.passed_through for r in runs.values())
    radii = [crossing_radius(r, loop) for r in runs.values()]
    assert all(a > b for a, b in zip(radii, radii[1:])), radii  # more alpha, closer to the centre
    steps = [r.crossing_index for r in runs.values()]
    assert all(a <= b for a, b in zip(steps, steps[1:])), steps  # more beta, sooner
    assert steps[0] < steps[-1]


def test_start_where_field_first_falls():
    """Outside the wire in the plane, |B| falls along the field at first: the paper's rule stops at once."""
    loop = Loop.circle(1.0)
    start = (1.2, 0.0, 0.0)
    assert np.linalg.norm(biot_savart(next_reference(start, loop, PARAMS), loop)) < np.linalg.norm(
        biot_savart(start, loop))
    naive = insert(loop, start, PARAMS, stopping="paper")
    assert naive.steps == 1 and not naive.passed_through
    robust = insert(loop, start, PARAMS)
    assert robust.passed_through and robust.stop_reason is StopReason.FIELD_PEAK
    assert robust.steps > 5  # not at the start
    assert robust.stop_index - robust.crossing_index <= 10  # just past the crossing
    assert np.linalg.norm(robust.stop_point - loop.centroid) < loop.mean_radius
    from field import wire_distance

    assert wire_distance(robust.path, loop.vertices).min() > PARAMS.gamma  # never on the wire


def test_paper_rule_stops_at_the_field_peak():
    loop = Loop.circle(1.0)
    result = insert(loop, (0.0, 0.0, -1.5), PARAMS, stopping="paper")
    b = result.field_magnitude
    assert result.stop_reason is StopReason.FIELD_PEAK
    assert np.all(np.diff(b[:-1]) >= 0) and b[-1] < b[-2]
    assert result.passed_through and abs(result.stop_point[2]) < 2 * PARAMS.gamma  # the peak is at the centre


def test_crossing_point_lies_on_the_spanning_surface_inside():
    loop = Loop.circle(1.0)
    result = insert(loop, (0.5, -0.3, -1.0), PARAMS)
    assert abs(result.crossing_point[2]) < 1e-12
    assert np.linalg.norm(result.crossing_point[:2]) < 1.0
    a, b = result.path[result.crossing_index - 1], result.path[result.crossing_index]
    assert a[2] < 0 <= b[2]


def test_path_steps_are_gamma_long_and_follow_the_field():
    loop = Loop.saddle(0.5, height=0.1)
    result = insert(loop, (0.1, 0.0, -0.6), InsertionParams(gamma=0.01))
    steps = np.diff(result.path, axis=0)
    np.testing.assert_allclose(np.linalg.norm(steps, axis=1), 0.01, rtol=1e-12)
    b = biot_savart(result.path[:-1], loop)
    cosine = np.sum(steps * b, axis=1) / (np.linalg.norm(steps, axis=1) * np.linalg.norm(b, axis=1))
    assert cosine.min() > 1 - 1e-12
    np.testing.assert_allclose(result.field_magnitude, np.linalg.norm(biot_savart(result.path, loop), axis=1),
                               rtol=1e-12)


def test_max_steps_and_wire_stops():
    loop = Loop.circle(1.0)
    short = insert(loop, (0.0, 0.0, -3.0), PARAMS, max_steps=5)
    assert short.stop_reason is StopReason.MAX_STEPS and short.steps == 5 and len(short.path) == 6
    touching = insert(loop, (1.0 + 1e-4, 0.0, 0.0), PARAMS)
    assert touching.stop_reason is StopReason.WIRE and touching.steps == 0


def test_next_reference_is_one_pure_tick():
    loop = Loop.trefoil(0.3)
    x = np.array([0.05, 0.02, 0.4])
    params = InsertionParams(alpha=2.0, beta=0.5, gamma=0.003)
    a = next_reference(x, loop, params)
    assert np.linalg.norm(a - x) == pytest.approx(0.003, rel=1e-12)
    np.testing.assert_array_equal(a, next_reference(x, loop, params))
    plain = next_reference(x, loop, InsertionParams(gamma=0.003))
    b = biot_savart(x, loop)
    np.testing.assert_allclose((plain - x) / 0.003, b / np.linalg.norm(b), atol=1e-12)
    # weighting: the normal component shrinks relative to the in-plane ones
    n = loop.plane().normal
    assert abs(np.dot(a - x, n)) < abs(np.dot(plain - x, n))


def test_insertion_through_a_deforming_loop():
    base = Loop.circle(1.0, n=63)
    wave = deformations.CosineWave(base, amplitude_ratio=0.2, direction="perpendicular")
    noisy = deformations.IsotropicNoise(base, sigma=0.05, seed=3)
    for provider in (wave, noisy):
        result = insert(provider, (0.3, 0.1, -1.5), InsertionParams(gamma=0.05), max_steps=200)
        assert result.passed_through
        assert np.linalg.norm(result.crossing_point - base.centroid) < 1.0
    # the same provider and seed give the same path
    np.testing.assert_array_equal(insert(noisy, (0.3, 0.1, -1.5), InsertionParams(gamma=0.05)).path,
                                  insert(noisy, (0.3, 0.1, -1.5), InsertionParams(gamma=0.05)).path)


def test_robust_rule_is_not_stopped_by_noise_before_the_crossing():
    base = Loop.circle(1.0, n=63)
    noisy = deformations.IsotropicNoise(base, sigma=0.1, seed=1)
    params = InsertionParams(gamma=0.05)
    paper = [insert(noisy.__class__(base, 0.1, seed=s), (2.0, 0.0, -2.0), params, stopping="paper")
             for s in range(10)]
    robust = [insert(noisy.__class__(base, 0.1, seed=s), (2.0, 0.0, -2.0), params) for s in range(10)]
    assert sum(r.passed_through for r in robust) == 10
    assert sum(r.passed_through for r in paper) < 10


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"alpha": -1.0}, "alpha"),
        ({"alpha": 0.0, "beta": 0.0}, "both be 0"),
        ({"gamma": 0.0}, "gamma"),
        ({"gamma": float("nan")}, "gamma"),
        ({"current": 0.0}, "current"),
        ({"beta": float("inf")}, "beta"),
    ],
)
def test_bad_params_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        InsertionParams(**kwargs)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"start": (np.nan, 0, 0)}, "start must be finite"),
        ({"start": (0, 0)}, "start must have shape"),
        ({"max_steps": 0}, "max_steps"),
        ({"stopping": "magic"}, "stopping"),
        ({"hysteresis": 1.5}, "hysteresis"),
        ({"loop": "circle"}, "loop must be"),
    ],
)
def test_bad_insert_arguments_are_named(kwargs, message):
    arguments = {"loop": Loop.circle(1.0), "start": (0, 0, -1.0)} | kwargs
    with pytest.raises(ValueError, match=message):
        insert(**arguments)


def test_provider_returning_garbage_is_named():
    with pytest.raises(ValueError, match="provider returned"):
        insert(lambda step: None, (0, 0, -1.0))


def test_never_nan_on_the_wire_or_in_zero_field():
    loop = Loop.circle(1.0)
    on_wire = loop.vertices[3]
    reference = next_reference(on_wire, loop)
    assert np.all(np.isfinite(reference))
    result = insert(loop, on_wire, PARAMS)
    assert np.all(np.isfinite(result.path)) and np.all(np.isfinite(result.field_magnitude))
    assert result.stop_reason is StopReason.WIRE


def test_controller_tick_by_tick_equals_insert_and_takes_measured_positions():
    base = Loop.circle(1.0, n=63)
    wave = deformations.CosineWave(base, amplitude_ratio=0.2)
    from field import InsertionController

    params = InsertionParams(gamma=0.05)
    whole = insert(wave, (0.3, 0.1, -1.5), params, max_steps=200)
    static = insert(base, (0.3, 0.1, -1.5), params, max_steps=200)
    controller = InsertionController(params, max_steps=200)
    reference, k = np.array([0.3, 0.1, -1.5]), 0
    while reference is not None:
        reference = controller.step(reference, wave(k))
        k += 1
    np.testing.assert_array_equal(controller.result().path, whole.path)
    assert controller.stop_reason is whole.stop_reason and controller.passed_through
    # the static fast path and the tick-by-tick path are one rule
    controller = InsertionController(params, max_steps=200)
    reference = np.array([0.3, 0.1, -1.5])
    while reference is not None:
        reference = controller.step(reference, base)
    np.testing.assert_allclose(controller.result().path, static.path, atol=1e-12)
    assert controller.result().crossing_index == static.crossing_index
    # a hand that lags its reference: the controller follows where the hand is, not where it was sent
    lagging = InsertionController(params, max_steps=400)
    hand = np.array([0.3, 0.1, -1.5])
    while (reference := lagging.step(hand, base)) is not None:
        hand = hand + 0.5 * (reference - hand)
    result = lagging.result()
    assert result.passed_through and result.stop_reason is StopReason.FIELD_PEAK
    np.testing.assert_allclose(np.linalg.norm(np.diff(result.path, axis=0), axis=1), 0.025, rtol=1e-9)
    assert lagging.step(hand, base) is None  # stays stopped
