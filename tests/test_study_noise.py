"""The noise study: kernel against a plain reference, reproducibility, rows and verdict."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.study import verdict
from app.study.noise import ROW_KEYS, NoiseConfig, run_study
from field import InsertionParams, Loop, biot_savart, insert
from field.deformations import IsotropicNoise
from field.noise import standard_normal
from field.study.deformation import Chunk, DeformationSetup, circle_vertices, run_chunk, trajectory_paths

SMALL = dict(sigmas=(0.0, 0.2), pairs=((1.0, 1.0), (2.0, 1.0)), trajectories=24, chunk_size=10)


def _study(**overrides):
    return run_study(NoiseConfig(**{**SMALL, **overrides}), progress=False)


def _reference(setup: DeformationSetup, noise: str, sigma: float, alpha: float, beta: float, seed: int, j: int):
    """Plain NumPy restatement of the study's definition (field.biot_savart + field.noise)."""
    nominal = setup.vertices()
    radial = nominal / np.linalg.norm(nominal, axis=1, keepdims=True)
    p = np.array(setup.start)
    for k in range(setup.max_steps):
        if noise == "isotropic":
            v = nominal + sigma * standard_normal(seed, j, k, (len(nominal), 3))
        else:
            z = sigma * standard_normal(seed, j, k, (len(nominal), 2))
            v = nominal + z[:, :1] * radial + z[:, 1:] * np.array([0.0, 0.0, 1.0])
        b = biot_savart(p, Loop(v), core_radius=setup.core_radius)
        w = b * np.array([alpha, alpha, beta])
        q = p + setup.gamma * w / np.linalg.norm(w)
        if q[2] <= 0:
            c = p + p[2] / (p[2] - q[2]) * (q - p)
            return k + 1, math.hypot(c[0], c[1])
        p = q
    return -1, math.nan


def test_circle_is_the_authors_discretisation():
    v = circle_vertices()
    assert v.shape == (63, 3)
    angles = np.arctan2(v[:, 1], v[:, 0])
    assert np.allclose(np.unwrap(angles), -0.1 * np.arange(63))
    assert Loop(v).plane().normal[2] < 0  # clockwise seen from +z: B at the centre points -z


@pytest.mark.parametrize("noise", ["isotropic", "cylindrical"])
def test_kernel_matches_plain_reference(noise):
    setup = DeformationSetup()
    result = run_chunk(Chunk(noise, 0.25, 1.0, 2.0, 5, 3, 11, setup))
    for i in range(3):
        delay, quality = _reference(setup, noise, 0.25, 1.0, 2.0, 11, 5 + i)
        assert result.delay[i] == delay
        assert result.quality[i] == pytest.approx(quality, abs=1e-9)


def test_fitted_plane_matches_field_insert_with_a_noise_provider():
    setup = DeformationSetup(plane="fitted")
    paths = trajectory_paths("isotropic", 0.3, 2.0, 1.0, [3], seed=5, setup=setup)
    ours = paths.path(0)
    provider = IsotropicNoise(Loop(setup.vertices()), 0.3, seed=5, stream=3)
    theirs = insert(provider, setup.start, InsertionParams(alpha=2.0, beta=1.0, gamma=setup.gamma),
                    max_steps=setup.max_steps, hysteresis=0.99, wire_tolerance=0.0).path
    k = min(len(ours), len(theirs))
    assert k > 40
    np.testing.assert_allclose(ours[:k], theirs[:k], atol=1e-9)


def test_nominal_and_fitted_planes_differ_under_noise_only():
    a = run_chunk(Chunk("isotropic", 0.3, 2.0, 1.0, 0, 20, 1, DeformationSetup(plane="nominal")))
    b = run_chunk(Chunk("isotropic", 0.3, 2.0, 1.0, 0, 20, 1, DeformationSetup(plane="fitted")))
    assert not np.array_equal(a.quality, b.quality)
    a0 = run_chunk(Chunk("isotropic", 0.0, 2.0, 1.0, 0, 2, 1, DeformationSetup(plane="nominal")))
    b0 = run_chunk(Chunk("isotropic", 0.0, 2.0, 1.0, 0, 2, 1, DeformationSetup(plane="fitted")))
    assert a0.delay[0] == b0.delay[0] and a0.quality[0] == pytest.approx(b0.quality[0], abs=1e-12)


def test_sigma_zero_all_succeed_with_zero_spread_and_ignore_the_seed():
    one, two = _study(seed=1), _study(seed=2)
    zero = [r for r in one.rows if r["sigma"] == 0.0]
    assert len(zero) == 2 * 2
    for row in zero:
        assert row["successes"] == row["trajectories"] == 24
        assert row["quality_std"] == 0.0 and row["delay_std"] == 0.0
        assert 0.0 < row["quality_mean"] < 1.0 and row["delay_mean"] > 0
    assert zero == [r for r in two.rows if r["sigma"] == 0.0]


def test_seed_reproduces_bit_for_bit_and_a_new_seed_changes_noisy_rows():
    a, b, c = _study(seed=7), _study(seed=7, chunk_size=5), _study(seed=8)
    assert a.rows == b.rows  # same seed, other chunking: identical
    noisy_a = [r for r in a.rows if r["sigma"] > 0]
    noisy_c = [r for r in c.rows if r["sigma"] > 0]
    for ra, rc in zip(noisy_a, noisy_c):
        assert ra["quality_mean"] != rc["quality_mean"]
        assert ra["quality_std"] > 0


def test_rows_have_exactly_the_required_keys():
    study = _study()
    assert all(tuple(r) == ROW_KEYS for r in study.rows)
    assert {(r["noise"], r["sigma"], r["alpha"], r["beta"]) for r in study.rows} == {
        (k, s, a, b) for k in ("isotropic", "cylindrical") for s in (0.0, 0.2) for a, b in ((1.0, 1.0), (2.0, 1.0))
    }


def test_trajectory_paths_give_the_same_numbers_as_chunks():
    chunk = run_chunk(Chunk("cylindrical", 0.2, 1.0, 1.0, 0, 6, 4))
    paths = trajectory_paths("cylindrical", 0.2, 1.0, 1.0, range(6), seed=4)
    np.testing.assert_array_equal(chunk.delay, paths.delay)
    np.testing.assert_array_equal(chunk.quality, paths.quality)
    for i in range(6):
        assert len(paths.path(i)) == chunk.delay[i] + 1
        assert paths.path(i)[-1, 2] <= 0 < paths.path(i)[-2, 2]


def test_failures_are_counted_when_paths_cannot_reach_the_plane():
    result = run_chunk(Chunk("isotropic", 0.0, 1.0, 1.0, 0, 3, 0, DeformationSetup(max_steps=10)))
    assert list(result.outcome) == [2, 2, 2] and list(result.delay) == [-1, -1, -1]
    # counter-clockwise current: from (2, 0, 2) the field leads away and down round the outside of the wire
    outside = run_chunk(Chunk("isotropic", 0.0, 1.0, 1.0, 0, 1, 0, DeformationSetup(clockwise=False)))
    assert outside.outcome[0] == 1 and outside.quality[0] >= 1.0 and outside.delay[0] > 0


# ------------------------------------------------------------------ verdict
def _rows(delay_slope, quality_slope, spread=1.0, n=500):
    rows = []
    for kind in ("isotropic", "cylindrical"):
        for (a, b), q0, d0 in (((1.0, 1.0), 0.4, 55.0), ((2.0, 1.0), 0.1, 61.0), ((1.0, 2.0), 0.7, 50.0)):
            for s in (0.0, 0.1, 0.2, 0.3):
                rows.append({"noise": kind, "sigma": s, "alpha": a, "beta": b, "trajectories": n, "successes": n,
                             "quality_mean": q0 + quality_slope * s, "quality_std": 0.01 * spread,
                             "delay_mean": d0 + delay_slope * s, "delay_std": spread})
    return rows


def _by_claim(claims):
    return {c.claim: c.held for c in claims}


def test_verdict_detects_trends_and_their_absence():
    rising = _by_claim(verdict.evaluate(_rows(delay_slope=10.0, quality_slope=0.2)))
    assert rising["insertion delay grows with isotropic noise"]
    assert rising["insertion quality worsens (distance grows) with isotropic noise"]
    assert not rising["insertion quality improves (distance shrinks) with cylindrical noise"]
    flat = _by_claim(verdict.evaluate(_rows(delay_slope=0.05, quality_slope=0.0, spread=5.0, n=20)))
    assert not flat["insertion delay grows with isotropic noise"]  # too small to tell from noise
    assert flat["larger alpha gives a longer delay: (2,1) slower than (1,1)"]
    assert flat["larger beta gives worse quality: (1,2) crosses farther than (1,1)"]


def _failure_claim(rows):
    return next(c for c in verdict.evaluate(rows) if c.claim == "failures are rare and occur only at the highest noise")


def test_verdict_failure_claim():
    rows = _rows(1.0, 0.0)
    rows[3]["successes"] -= 2  # two failures at sigma 0.3, the highest level
    claim = _failure_claim(rows)
    assert claim.held is True and claim.verdict == "held" and "2 at sigma 0.3" in claim.evidence
    rows[1]["successes"] -= 1  # and one at sigma 0.1, not the highest level
    assert _failure_claim(rows).held is False and _failure_claim(rows).verdict == "did not hold"
    rows = _rows(1.0, 0.0)
    rows[3]["successes"] -= rows[3]["trajectories"] // 2  # only at the highest level, but far from rare
    assert _failure_claim(rows).verdict == "did not hold"


def test_verdict_without_failures_is_undecided_not_held():
    claim = _failure_claim(_rows(1.0, 0.0))
    assert claim.held is None and claim.verdict == "no failures to locate"
    assert claim.evidence.startswith("0 failures in 12000 attempts") and claim.as_dict()["verdict"] == claim.verdict
    from app.study.noise import verdict_markdown

    assert "| failures are rare and occur only at the highest noise | **no failures to locate** |" in \
        verdict_markdown([claim])


def test_trend_slope_matches_least_squares_on_raw_values():
    rng = np.random.default_rng(0)
    xs, ys, series = [], [], []
    for s in (0.0, 0.1, 0.2):
        y = 3.0 + 2.0 * s + rng.normal(0, 0.5 + s, 40)
        xs += [s] * 40
        ys += list(y)
        series.append((s, 40, float(y.mean()), float(y.std(ddof=1))))
    slope, _ = verdict.trend(series)
    assert slope == pytest.approx(np.polyfit(xs, ys, 1)[0], rel=1e-10)
