"""The field API under bad and extreme input: clear refusals, stated size limits, nothing non-finite.

Every size a caller can give has a limit in :mod:`field.checks`, refused
before anything is allocated (checked with tracemalloc: a refusal allocates
almost nothing).
"""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

import field
from field import InsertionController, InsertionParams, Loop, LoopProviderError, biot_savart, checks, insert
from field.study.deformation import DeformationSetup

CIRCLE = Loop.circle(0.1, n=32)


def refused_cheaply(call, message: str, budget_bytes: int = 2_000_000) -> None:
    """``call()`` raises ValueError matching ``message`` and allocates less than ``budget_bytes`` doing so."""
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=message):
            call()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < budget_bytes, f"the refusal allocated {peak / 1e6:.1f} MB"


@pytest.mark.parametrize("value", [np.float32(1.5), np.float64(2.0), np.int64(1), np.int32(3), 1, 2.5])
def test_numpy_scalars_are_numbers(value):
    params = InsertionParams(alpha=value, beta=value, gamma=np.float32(0.01) if isinstance(value, np.generic) else 0.01)
    assert type(params.alpha) is float and params.alpha == pytest.approx(float(value))
    path = insert(CIRCLE, (0.02, 0.0, -0.1), params, max_steps=np.int64(200))
    assert path.passed_through and np.all(np.isfinite(path.path))


@pytest.mark.parametrize("name", ["alpha", "beta", "gamma", "current"])
@pytest.mark.parametrize("value", [True, np.bool_(True), "1", None, math.nan, math.inf, np.float32("nan")])
def test_parameters_that_are_not_finite_numbers_are_refused_by_name(name, value):
    with pytest.raises(ValueError, match=f"^{name}.* must be a finite number"):
        InsertionParams(**{name: value})


@pytest.mark.parametrize("core_radius", [math.nan, -1e-9, 0.0, math.inf, True])
def test_a_bad_core_radius_is_refused_everywhere(core_radius):
    for call in (lambda: biot_savart([0, 0, 0.05], CIRCLE, core_radius=core_radius),
                 lambda: insert(CIRCLE, (0.02, 0.0, -0.1), core_radius=core_radius),
                 lambda: InsertionController(core_radius=core_radius),
                 lambda: field.field_lines(CIRCLE, 4, 20, core_radius=core_radius)):
        with pytest.raises(ValueError, match="core_radius"):
            call()


@pytest.mark.parametrize("offset", [1e200, 1e52, 2 * checks.MAX_COORDINATE])
def test_coordinates_whose_field_would_overflow_are_refused(offset):
    with pytest.raises(ValueError, match="beyond 1e\\+09 m"):
        Loop(CIRCLE.vertices + [offset, 0.0, 0.0])
    with pytest.raises(ValueError, match="points lies beyond"):
        biot_savart([offset, 0.0, 0.0], CIRCLE)
    with pytest.raises(ValueError, match="start lies beyond"):
        insert(CIRCLE, (0.0, offset, 0.0))


def test_the_largest_accepted_coordinates_give_finite_fields():
    far = checks.MAX_COORDINATE
    loop = Loop(CIRCLE.vertices * (far / 0.2))  # a loop half as wide as the limit
    b = biot_savart([[0.0, 0.0, far], [far, far, far], [0.0, 0.0, 0.0]], loop)
    assert np.all(np.isfinite(b)) and np.all(np.linalg.norm(b, axis=1) > 0)
    tiny = Loop(CIRCLE.vertices * 1e-6)
    assert np.all(np.isfinite(biot_savart([[far, 0.0, 0.0], [0.0, 0.0, 1e-9]], tiny)))


def test_a_loop_provider_that_raises_surfaces_with_the_step():
    def provider(step: int) -> Loop:
        if step == 7:
            raise KeyError("marker position missing")
        return CIRCLE

    with pytest.raises(LoopProviderError, match=r"at step 7: KeyError: 'marker position missing'") as caught:
        insert(provider, (0.02, 0.0, -0.1), InsertionParams(gamma=0.002), max_steps=100)
    assert isinstance(caught.value.__cause__, KeyError)


def test_sizes_have_limits_refused_before_allocating():
    refused_cheaply(lambda: insert(CIRCLE, (0.02, 0.0, -0.1), max_steps=10**9), r"max_steps .* \[1, 1000000\]")
    refused_cheaply(lambda: insert(CIRCLE, (0.02, 0.0, -0.1), max_steps=2.5), "max_steps must be a whole number")
    refused_cheaply(lambda: InsertionController(max_steps=10**12), "max_steps")
    refused_cheaply(lambda: Loop.from_control_points(CIRCLE.vertices[::4], n=10**7), r"n must be .* \[3, 100000\]")
    refused_cheaply(lambda: Loop.circle(n=10**8), "loop resolution n")
    refused_cheaply(lambda: field.field_lines(CIRCLE, count=10**6), "count")
    refused_cheaply(lambda: field.field_lines(CIRCLE, count=10_000, max_steps=1_000_000), "count x max_steps")
    refused_cheaply(lambda: DeformationSetup(spacing=1e-7), "vertex spacing")
    refused_cheaply(lambda: DeformationSetup(radius=1e308), "radius")
    with pytest.raises(ValueError, match="at most 100000 vertices"):
        Loop(np.zeros((checks.MAX_VERTICES + 1, 3)))


def test_whole_numbers_may_be_integral_floats_but_not_booleans():
    assert Loop.from_control_points(CIRCLE.vertices[::4], n=64.0).n == 64
    assert insert(CIRCLE, (0.02, 0.0, -0.1), max_steps=np.float64(300)).steps <= 300
    for bad in (True, 64.5, "64", math.nan):
        with pytest.raises(ValueError, match="whole number"):
            Loop.from_control_points(CIRCLE.vertices[::4], n=bad)
