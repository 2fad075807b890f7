"""The stopping study (paper Fig. 2) and the alpha/beta families (Fig. 3)."""

from __future__ import annotations

import math

import numpy as np

from field.study.alphabeta import RATIOS, alphabeta_study
from field.study.deformation import Chunk, DeformationSetup, run_chunk
from field.study.stopping import ring_starts, stopping_study, study_loop


def test_planar_and_folded_paths_pass_through_and_stop_inside():
    for result in stopping_study(["planar", "folded"], starts=6):
        ratios = result.stop_ratios()
        assert len(ratios) == 6
        assert all(i.passed_through for i in result.insertions)
        assert all(i.stop_reason.value == "field_peak" for i in result.insertions)
        assert np.all(ratios < 1.0)
        # and they really moved through: the stop point lies on the far side of the start
        plane = result.loop.plane()
        for start, insertion in zip(result.starts, result.insertions):
            assert np.dot(start - plane.centroid, plane.normal) < 0 < np.dot(insertion.stop_point - plane.centroid,
                                                                             plane.normal)


def test_double_loop_paths_pass_through_and_stop_inside():
    result = stopping_study(["double"], starts=4)[0]
    links = [abs(i.linking_number) for i in result.insertions]
    # the paper's rule may stop between the two turns: through one turn (1) or both (2)
    assert set(links) <= {1, 2} and max(links) == 2
    assert np.all(result.stop_ratios() < 1.0)


def test_ring_starts_lie_on_the_entry_side():
    loop = study_loop("folded")
    starts = ring_starts(loop, 5, 1.0, 0.5)
    plane = loop.plane()
    assert np.allclose((starts - plane.centroid) @ plane.normal, -loop.mean_radius)


def test_alphabeta_crossing_distance_falls_and_delay_grows_with_the_ratio():
    result = alphabeta_study()
    rows = sorted(result.rows(), key=lambda r: r["ratio"])
    assert len(rows) == len(RATIOS) == 9
    assert all(r["outcome"] == "success" for r in rows)
    distance = np.array([r["crossing_distance"] for r in rows])
    assert np.all(np.diff(distance) < 1e-3)  # never farther as alpha/beta grows
    assert np.all(np.diff(distance[:7]) < -0.01)  # strictly closer from 0.01 up to 2
    assert distance[-1] < 0.01 and distance[0] > 0.9
    delay = [r["delay"] for r in rows]
    assert delay[1:] == sorted(delay[1:])  # from alpha = beta/10 on, later crossings


def test_alphabeta_agrees_with_the_noise_study_at_sigma_zero():
    result = alphabeta_study([math.sqrt(2.0)])
    chunk = run_chunk(Chunk("cylindrical", 0.0, math.sqrt(2.0), 1.0, 0, 1, 9, DeformationSetup(max_steps=400)))
    assert result.rows()[0]["delay"] == chunk.delay[0]
    assert result.rows()[0]["crossing_distance"] == chunk.quality[0]
