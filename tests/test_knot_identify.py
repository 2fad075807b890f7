"""Knot identification on known closed curves (braid closures) and open ropes."""

import numpy as np
import pytest

from robots.knotting.identify import close_far_away, identify

# braid words (KnotInfo braid notation): +i = sigma_i, -i its inverse
BRAIDS = {
    "0_1": ([1, 2], 3),
    "3_1": ([1, 1, 1], 2),
    "4_1": ([1, -2, 1, -2], 3),
    "5_2": ([1, 1, 1, 2, -1, 2], 3),
    "7_3": ([1, 1, 1, 1, 1, 2, -1, 2], 3),
    "5_1": ([1, 1, 1, 1, 1], 2),
}
DETERMINANTS = {"0_1": 1, "3_1": 3, "4_1": 5, "5_2": 7, "7_3": 13, "5_1": 5}


def braid_closure(word, strands, samples=6):
    """Our own construction: a 3-D closed curve that is the closure of a braid word."""
    height = len(word)
    pos = list(range(strands))
    paths = [[(s, 0.0, 0.0)] for s in range(strands)]
    for level, g in enumerate(word):
        i = abs(g) - 1
        for s in range(strands):
            x = pos[s]
            if x in (i, i + 1):
                target = i + 1 if x == i else i
                up = (g > 0) == (x == i)
                for u in np.linspace(0, 1, samples)[1:]:
                    paths[s].append((x + (target - x) * (0.5 - 0.5 * np.cos(np.pi * u)),
                                     (0.4 if up else -0.4) * np.sin(np.pi * u), level + u))
                pos[s] = target
            else:
                paths[s].append((x, 0.0, level + 1.0))
    curve, s = [], 0
    while True:
        curve.extend(paths[s])
        k, r = pos[s], strands - pos[s]
        curve += [(k, 0, height + r), (strands + r, 0, height + r), (strands + r, 0, -r), (k, 0, -r)]
        s = k
        if s == 0:
            break
    return np.array(curve, float)


@pytest.mark.parametrize("name", sorted(BRAIDS))
def test_braid_closures_are_identified(name):
    word, strands = BRAIDS[name]
    ident = identify(braid_closure(word, strands), closed=True)
    assert ident.name == name
    assert ident.determinant == DETERMINANTS[name]


def test_wrong_knot_is_not_the_requested_one():
    ident = identify(braid_closure([1, 1, 1, 1, 1], 2), closed=True)  # 5_1: same determinant as 4_1
    assert ident.name != "4_1" and ident.name == "5_1"


def test_invariant_under_rotation_and_noise():
    curve = braid_closure(*BRAIDS["5_2"])
    rng = np.random.default_rng(1)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    moved = curve @ q.T + rng.normal(scale=1e-3, size=curve.shape)
    assert identify(moved, closed=True, seed=7).name == "5_2"


def test_parametric_trefoil_and_figure_eight():
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    trefoil = np.stack([np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t), -np.sin(3 * t)], 1)
    eight = np.stack([(2 + np.cos(2 * t)) * np.cos(3 * t), (2 + np.cos(2 * t)) * np.sin(3 * t), np.sin(4 * t)], 1)
    assert identify(trefoil, closed=True).name == "3_1"
    assert identify(eight, closed=True).name == "4_1"


def test_open_rope_is_closed_far_away():
    t = np.linspace(0.3, 2 * np.pi - 0.3, 200)  # an open trefoil arc: closing far away keeps the knot
    rope = np.stack([np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t), -np.sin(3 * t)], 1)
    closed = close_far_away(rope)
    assert len(closed) > len(rope)
    extent = np.max(np.linalg.norm(rope - rope.mean(0), axis=1))
    assert np.max(np.linalg.norm(closed - rope.mean(0), axis=1)) > 5 * extent
    straight = np.stack([np.linspace(0, 1, 20), np.zeros(20), np.zeros(20)], 1)
    assert identify(straight).name == "0_1"


def test_topoly_agrees_on_trefoil():
    topoly = pytest.importorskip("topoly")  # the test oracle (the test extra installs it)

    t = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    trefoil = np.stack([np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t), -np.sin(3 * t)], 1)
    assert topoly.alexander(trefoil.tolist(), closure=topoly.Closure.CLOSED) == "3_1"
    assert identify(trefoil, closed=True).name == "3_1"


def test_exact_and_fast_polynomials_agree():
    from robots.knotting.identify import _alexander_rows, _normalise, _polynomial, _polynomial_exact, crossings

    rng = np.random.default_rng(4)
    for name in ("3_1", "4_1", "5_2", "7_3"):
        curve = braid_closure(*BRAIDS[name])
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        rows = _alexander_rows(crossings(curve, q))
        assert _normalise(_polynomial(rows)) == _normalise(_polynomial_exact(rows))


def test_certainty_is_high_for_a_tight_knot_and_low_for_a_loose_one():
    from robots.knotting.identify import identify_open

    t = np.linspace(0.0, 2 * np.pi, 90, endpoint=False)
    core = np.stack([np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t), -np.sin(3 * t)], axis=1)
    opened = np.roll(core, -int(np.argmax(core[:, 2])) - 1, axis=0)
    up = np.array([0.0, 0.0, 1.0])
    tight = np.vstack([opened[0] + np.linspace(6, 0.2, 15)[:, None] * up, opened,
                       opened[-1] + np.linspace(0.2, 6, 15)[:, None] * up])
    loose = opened[5:-5]  # short tails inside the knot's extent
    a, b = identify_open(tight, seed=1), identify_open(loose, seed=1)
    assert a.name == "3_1" and a.certainty >= 0.8
    assert b.certainty < a.certainty
    assert identify_open(tight, seed=1) == a  # seeded: the same closures give the same answer
    with pytest.raises(ValueError, match="tries"):
        identify_open(tight, tries=0)


def test_tangent_closure_and_ring_passes():
    import numpy as np

    from robots.knotting.identify import close_far_away, identify, ring_passes
    from robots.knotting.rope import ring_polyline

    line = np.stack([np.zeros(20), np.zeros(20), np.linspace(-0.1, 0.1, 20)], axis=1)
    ring = ring_polyline((0, 0, 0), (0, 0, 1), 0.03)
    assert ring_passes(line, ring) == (1, 1)
    assert ring_passes(line + [0.1, 0, 0], ring) == (0, 0)
    closed = close_far_away(line, mode="tangent")
    assert np.allclose(closed[20], [0, 0, closed[20][2]]) and closed[20][2] > 0.5  # straight on along +z
    assert identify(line, closure="tangent").name == "0_1"
    import pytest

    with pytest.raises(ValueError):
        close_far_away(line, mode="sideways")
