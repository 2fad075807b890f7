"""Knot identification of an open rope or a closed space curve.

An open rope is typed the standard way, by random closures: each end is
joined to its own random point on a sphere far away (10 times the rope's
extent round its centroid), and the two points are joined along that sphere
(topoly's ``Closure.TWO_POINTS``). Each closed polygon is projected on a
random plane; its crossings give a Gauss code, the arcs between under-passes
the Alexander (Fox) matrix, and the Alexander polynomial Delta(t) is any
(n-1)-minor of it. The identified knot is the type most closures give, and
the **certainty** is the fraction of closures that give it (:func:`identify_open`).
A loose knot, or one with short tails, gives a low certainty: many closures
then pass through it and undo it.

The minor's determinant is evaluated at the N-th roots of unity (complex LU,
batched) and its integer coefficients recovered by an inverse FFT and
rounding; when rounding is not clean (never seen for the crossings of a rope)
it falls back to exact integer arithmetic (Bareiss elimination at integer
points, exact interpolation). |Delta(-1)| is the knot determinant.

Names come from a small table of Alexander polynomials (normalised: lowest
power t^0, Delta(1) = +1). Within the knots a two-armed robot can tie
(unknot, 3_1, 4_1, 5_2, 7_3) the polynomial is a complete identification; a
curve whose polynomial is not in the table is reported as ``"unknown"``.

Pure NumPy and the standard library (topoly is the tests' independent oracle).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

# Normalised Alexander polynomials (coefficients of t^0, t^1, ...).
KNOT_TABLE: dict[tuple[int, ...], str] = {
    (1,): "0_1",
    (1, -1, 1): "3_1",
    (-1, 3, -1): "4_1",
    (1, -1, 1, -1, 1): "5_1",
    (2, -3, 2): "5_2",
    (-2, 5, -2): "6_1",
    (-1, 3, -3, 3, -1): "6_2",
    (1, -3, 5, -3, 1): "6_3",
    (1, -1, 1, -1, 1, -1, 1): "7_1",
    (3, -5, 3): "7_2",
    (2, -3, 3, -3, 2): "7_3",
    (4, -7, 4): "7_4",
    (1, -2, 3, -2, 1): "3_1#3_1",
}
NAMES = {name: poly for poly, name in KNOT_TABLE.items()}


@dataclass(frozen=True)
class KnotIdentity:
    """What a closed curve is.

    Attributes:
        name: Knot name ("0_1", "3_1", ...) or "unknown".
        alexander: Normalised Alexander polynomial coefficients (t^0 first).
        determinant: |Delta(-1)|.
        crossings: Number of crossings of the projection used.
    """

    name: str
    alexander: tuple[int, ...]
    determinant: int
    crossings: int


def close_far_away(points, closure_factor: float = 10.0, arc_points: int = 24, mode: str = "radial",
                   tangent_vertices: int = 3) -> np.ndarray:
    """Close an open curve ``(n, 3)`` [m] far away; returns the closed polygon (last != first).

    ``mode="radial"``: each end continues radially from the centroid out to
    radius ``closure_factor * extent``. ``mode="tangent"``: each end continues
    straight along its own end tangent (mean direction of its last
    ``tangent_vertices`` edges) to that sphere, as if the rope's ends were
    pulled straight out. The far points are joined by a great-circle arc.
    """
    p = _points(points)
    if mode not in ("radial", "tangent"):
        raise ValueError(f"mode must be 'radial' or 'tangent', got {mode!r}")
    centre = p.mean(axis=0)
    extent = float(np.max(np.linalg.norm(p - centre, axis=1)))
    radius = closure_factor * max(extent, 1e-9)

    def outward(end: np.ndarray) -> np.ndarray:
        d = end - centre
        norm = np.linalg.norm(d)
        return d / norm if norm > 1e-12 * max(extent, 1e-12) else np.array([0.0, 0.0, 1.0])

    def far_point(end: np.ndarray, before: np.ndarray) -> np.ndarray:
        if mode == "radial":
            return centre + radius * outward(end)
        t = end - before
        norm = np.linalg.norm(t)
        t = t / norm if norm > 1e-12 else outward(end)
        # end + s t on the sphere |x - centre| = radius (s > 0)
        e = end - centre
        b = float(e @ t)
        s = -b + math.sqrt(max(b * b - float(e @ e) + radius * radius, 0.0))
        return end + s * t

    k = max(1, min(tangent_vertices, len(p) - 1))
    far0, far1 = far_point(p[-1], p[-1 - k]), far_point(p[0], p[k])
    u0, u1 = (far0 - centre) / radius, (far1 - centre) / radius
    # great circle from u0 to u1 (pick a perpendicular axis when antipodal)
    cos_angle = float(np.clip(u0 @ u1, -1.0, 1.0))
    axis = np.cross(u0, u1)
    if np.linalg.norm(axis) < 1e-9:
        axis = np.cross(u0, [1.0, 0.0, 0.0] if abs(u0[0]) < 0.9 else [0.0, 1.0, 0.0])
    axis /= np.linalg.norm(axis)
    angle = math.acos(cos_angle) if np.linalg.norm(np.cross(u0, u1)) >= 1e-9 else math.pi
    arc = []
    for s in np.linspace(0.0, 1.0, arc_points)[1:-1]:
        a = s * angle
        v = u0 * math.cos(a) + np.cross(axis, u0) * math.sin(a) + axis * (axis @ u0) * (1 - math.cos(a))
        arc.append(centre + radius * v)
    return np.vstack([p, far0[None], np.array(arc).reshape(-1, 3), far1[None]])


def crossings(closed, rotation: np.ndarray) -> list[tuple[float, float, int]]:
    """Crossings of the closed polygon projected along the rotated z axis.

    Returns ``(over_position, under_position, sign)`` per crossing, positions
    as segment index + fraction along the segment.
    """
    p = _points(closed) @ rotation.T
    n = len(p)
    a = p
    b = np.roll(p, -1, axis=0)
    d = b - a
    i_idx, j_idx = np.triu_indices(n, k=2)
    keep = ~((i_idx == 0) & (j_idx == n - 1))
    i_idx, j_idx = i_idx[keep], j_idx[keep]
    # bounding-box rejection
    lo_i, hi_i = np.minimum(a, b)[:, :2], np.maximum(a, b)[:, :2]
    overlap = np.all((lo_i[i_idx] <= hi_i[j_idx]) & (lo_i[j_idx] <= hi_i[i_idx]), axis=1)
    i_idx, j_idx = i_idx[overlap], j_idx[overlap]
    di, dj = d[i_idx, :2], d[j_idx, :2]
    r = a[j_idx, :2] - a[i_idx, :2]
    denom = di[:, 0] * dj[:, 1] - di[:, 1] * dj[:, 0]
    ok = np.abs(denom) > 1e-15
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (r[:, 0] * dj[:, 1] - r[:, 1] * dj[:, 0]) / denom
        t = (r[:, 0] * di[:, 1] - r[:, 1] * di[:, 0]) / denom
    hit = ok & (s >= 0) & (s < 1) & (t >= 0) & (t < 1)
    result = []
    for i, j, si, tj in zip(i_idx[hit], j_idx[hit], s[hit], t[hit]):
        zi = a[i, 2] + si * d[i, 2]
        zj = a[j, 2] + tj * d[j, 2]
        if zi > zj:
            over, under, d_over, d_under = i + si, j + tj, d[i], d[j]
        else:
            over, under, d_over, d_under = j + tj, i + si, d[j], d[i]
        sign = 1 if (d_over[0] * d_under[1] - d_over[1] * d_under[0]) > 0 else -1
        result.append((float(over), float(under), sign))
    return result


def _alexander_rows(cross: list[tuple[float, float, int]]) -> list[tuple[int, int, int, int]]:
    """Per crossing: (over arc, incoming under arc, outgoing under arc, sign)."""
    n = len(cross)
    unders = sorted(range(n), key=lambda c: cross[c][1])
    under_positions = [cross[c][1] for c in unders]
    # arc k starts at under-pass k (sorted) and runs to under-pass k+1
    rank = {c: k for k, c in enumerate(unders)}

    def arc_at(position: float) -> int:
        k = int(np.searchsorted(under_positions, position, side="right")) - 1
        return k % n

    return [(arc_at(over), (rank[c] - 1) % n, rank[c], sign) for c, (over, _under, sign) in enumerate(cross)]


def _fox_matrices(rows, t: np.ndarray) -> np.ndarray:
    """The Alexander matrices' (n-1)-minors at each value of ``t (N,)``: shape (N, n-1, n-1)."""
    n = len(rows)
    m = np.zeros((len(t), n, n), dtype=np.result_type(t, np.complex128))
    for r, (o, i, j, sign) in enumerate(rows):
        if sign > 0:
            m[:, r, o] += 1 - t
            m[:, r, i] += t
            m[:, r, j] += -1
        else:
            m[:, r, o] += t - 1
            m[:, r, i] += 1
            m[:, r, j] += -t
    return m[:, 1:, 1:]


def _polynomial_exact(rows) -> list[Fraction]:
    n = len(rows)

    def det_at(t: int) -> Fraction:
        m = [[0] * n for _ in range(n)]
        for r, (o, i, j, sign) in enumerate(rows):
            if sign > 0:
                m[r][o] += 1 - t
                m[r][i] += t
                m[r][j] += -1
            else:
                m[r][o] += t - 1
                m[r][i] += 1
                m[r][j] += -t
        return Fraction(_bareiss([row[1:] for row in m[1:]]))

    xs = list(range(2, n + 2))
    return _interpolate(xs, [det_at(x) for x in xs])


def _polynomial(rows) -> list:
    """Coefficients (t^0 first) of the minor's determinant: roots of unity + inverse FFT, exact if unclean."""
    n = len(rows)
    size = n  # the minor's determinant has degree <= n - 1
    t = np.exp(-2j * np.pi * np.arange(size) / size)
    values = np.linalg.det(_fox_matrices(rows, t))
    coeffs = np.fft.ifft(values)
    rounded = np.round(coeffs.real)
    if np.all(np.isfinite(coeffs)) and np.max(np.abs(coeffs - rounded)) < 1e-3:
        return [int(c) for c in rounded]
    return _polynomial_exact(rows)


def alexander_polynomial(closed, rotation: np.ndarray | None = None) -> tuple[tuple[int, ...], int]:
    """Normalised Alexander polynomial of a closed polygon and the crossing count used."""
    if rotation is None:
        rotation = _random_rotation(np.random.default_rng(12345))
    cross = crossings(closed, rotation)
    n = len(cross)
    if n < 3:
        return (1,), n
    return _normalise(_polynomial(_alexander_rows(cross))), n


def knot_name(poly: tuple[int, ...]) -> str:
    """The table's name of a normalised Alexander polynomial, or "unknown"."""
    return KNOT_TABLE.get(poly, "unknown")


def identify(points, closed: bool = False, directions: int = 3, seed: int = 0,
             closure: str = "radial") -> KnotIdentity:
    """Identify the knot of a closed curve ``(n, 3)`` [m] (an open one is closed far away by ``closure``).

    The polynomial is computed in ``directions`` random generic projections
    and the most common result is taken (all agree for a generic curve). For
    an open rope use :func:`identify_open` (random closures, with a certainty).
    """
    curve = _points(points) if closed else close_far_away(points, mode=closure)
    rng = np.random.default_rng(seed)
    results = [alexander_polynomial(curve, _random_rotation(rng)) for _ in range(max(1, directions))]
    poly, _ = Counter(r[0] for r in results).most_common(1)[0]
    n_cross = min(r[1] for r in results if r[0] == poly)
    return KnotIdentity(knot_name(poly), poly, _determinant(poly), n_cross)


def _determinant(poly: tuple[int, ...]) -> int:
    return abs(sum(c * (-1) ** k for k, c in enumerate(poly)))


CLOSURES = 200  # random closures per identification (the standard count)
CERTAIN = 0.8  # the certainty a knot must reach to count as tied


@dataclass(frozen=True)
class OpenKnotIdentity:
    """The knot type of an open rope from random two-point closures.

    Attributes:
        name: The dominant type ("0_1", "3_1", ..., or "unknown").
        certainty: Fraction [0, 1] of the closures that give ``name``.
        alexander: Its normalised Alexander polynomial (t^0 first).
        determinant: |Delta(-1)|.
        distribution: Type -> fraction of closures, most frequent first.
        closures: How many closures were drawn.
        seed: Their seed.
    """

    name: str
    certainty: float
    alexander: tuple[int, ...]
    determinant: int
    distribution: dict[str, float]
    closures: int
    seed: int

    def is_certainly(self, knot: str, threshold: float = CERTAIN) -> bool:
        """The dominant type is ``knot`` with certainty at least ``threshold``."""
        return self.name == knot and self.certainty >= threshold

    def to_dict(self) -> dict:
        return {"identified": self.name, "certainty": self.certainty, "alexander": list(self.alexander),
                "determinant": self.determinant, "closure": "two random points on a sphere of 10x the extent",
                "closures": self.closures, "closure_seed": self.seed, "distribution": dict(self.distribution)}


def two_point_closure(points, rng: np.random.Generator, factor: float = 10.0, arc_points: int = 16) -> np.ndarray:
    """One random two-point closure of an open curve ``(n, 3)``: each end joined to its own uniformly random
    point on the sphere of ``factor`` times the curve's extent round its centroid, those two points joined
    along that sphere (the shorter great-circle arc). Returns the closed polygon (last != first)."""
    p = _points(points)
    centre = p.mean(axis=0)
    radius = factor * max(float(np.max(np.linalg.norm(p - centre, axis=1))), 1e-9)
    u = rng.normal(size=(2, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    u0, u1 = u  # u0 joins Rf (the last vertex), u1 joins R0
    cos_angle = float(np.clip(u0 @ u1, -1.0, 1.0))
    angle = math.acos(cos_angle)
    if angle < 1e-9:
        arc = np.zeros((0, 3))
    else:
        s = np.linspace(0.0, 1.0, arc_points)[1:-1, None]
        # slerp between u0 and u1
        arc = (np.sin((1 - s) * angle) * u0 + np.sin(s * angle) * u1) / math.sin(angle)
    return np.vstack([p, centre + radius * u0, centre + radius * arc, centre + radius * u1])


def identify_open(points, tries: int = CLOSURES, seed: int = 0) -> OpenKnotIdentity:
    """The knot type of an open rope ``(n, 3)`` [m]: the type most of ``tries`` random two-point closures give,
    and the fraction that give it (the certainty). Each closure is projected along its own random direction."""
    if isinstance(tries, bool) or not isinstance(tries, int) or not 1 <= tries <= 10_000:
        raise ValueError(f"tries must be an integer in [1, 10000], got {tries!r}")
    p = _points(points)
    rng = np.random.default_rng(seed)
    polys = []
    for _ in range(tries):
        closed = two_point_closure(p, rng)
        polys.append(alexander_polynomial(closed, _random_rotation(rng))[0])
    counts = Counter(polys)
    by_name: Counter = Counter()
    for poly, k in counts.items():
        by_name[knot_name(poly)] += k
    name, k = by_name.most_common(1)[0]
    poly = max((pp for pp in counts if knot_name(pp) == name), key=lambda pp: counts[pp])
    distribution = {n_: c / tries for n_, c in by_name.most_common()}
    return OpenKnotIdentity(name, k / tries, poly, _determinant(poly), distribution, tries, int(seed))


# ----------------------------------------------------------------- helpers
def _points(points) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2 or not np.all(np.isfinite(p)):
        raise ValueError(f"a curve must be a finite (n >= 2, 3) array, got shape {p.shape}")
    return p


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def _bareiss(m: list[list[int]]) -> int:
    """Exact determinant of an integer matrix (fraction-free elimination)."""
    n = len(m)
    if n == 0:
        return 1
    a = [row[:] for row in m]
    sign, prev = 1, 1
    for k in range(n - 1):
        if a[k][k] == 0:
            swap = next((r for r in range(k + 1, n) if a[r][k] != 0), None)
            if swap is None:
                return 0
            a[k], a[swap] = a[swap], a[k]
            sign = -sign
        for i in range(k + 1, n):
            for j in range(k + 1, n):
                a[i][j] = (a[i][j] * a[k][k] - a[i][k] * a[k][j]) // prev
        prev = a[k][k]
    return sign * a[n - 1][n - 1]


def _interpolate(xs: list[int], ys: list[Fraction]) -> list[Fraction]:
    """Coefficients (t^0 first) of the polynomial through the points (Newton form)."""
    n = len(xs)
    coef = list(ys)
    for j in range(1, n):
        for i in range(n - 1, j - 1, -1):
            coef[i] = (coef[i] - coef[i - 1]) / (xs[i] - xs[i - j])
    poly = [Fraction(0)] * n
    for i in range(n - 1, -1, -1):
        # poly = poly * (t - xs[i]) + coef[i]
        new = [Fraction(0)] * n
        for k in range(n - 1):
            new[k + 1] += poly[k]
        for k in range(n):
            new[k] -= xs[i] * poly[k]
        new[0] += coef[i]
        poly = new
    return poly


def _normalise(coeffs: list[Fraction]) -> tuple[int, ...]:
    ints = [int(c) for c in coeffs]
    while ints and ints[-1] == 0:
        ints.pop()
    while ints and ints[0] == 0:
        ints.pop(0)
    if not ints:
        return (0,)
    if sum(ints) < 0:
        ints = [-c for c in ints]
    return tuple(ints)


def ring_passes(points, ring) -> tuple[int, int]:
    """(signed, unsigned) number of times the open rope ``(n, 3)`` passes through the ring's disk."""
    return _disk_crossings(_points(points), ring, closed=False)


def _disk_crossings(curve: np.ndarray, ring, closed: bool) -> tuple[int, int]:
    ring = _points(ring)
    centre = ring.mean(axis=0)
    _, _, vt = np.linalg.svd(ring - centre)
    e1, e2, normal = vt[0], vt[1], vt[2]
    poly = np.stack([(ring - centre) @ e1, (ring - centre) @ e2], axis=1)
    area = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    if area < 0:  # orient the normal by the ring's vertex order (right-hand rule)
        normal = -normal
    h = (curve - centre) @ normal
    total = unsigned = 0
    for k in range(len(curve) if closed else len(curve) - 1):
        h0, h1 = h[k], h[(k + 1) % len(curve)]
        if (h0 > 0) == (h1 > 0):
            continue
        s = h0 / (h0 - h1)
        x = curve[k] + s * (curve[(k + 1) % len(curve)] - curve[k]) - centre
        u, v = float(x @ e1), float(x @ e2)
        inside = False
        for a in range(len(poly)):
            (x0, y0), (x1, y1) = poly[a], poly[(a + 1) % len(poly)]
            if (y0 > v) != (y1 > v) and u < x0 + (v - y0) * (x1 - x0) / (y1 - y0):
                inside = not inside
        if inside:
            total += 1 if h1 > h0 else -1
            unsigned += 1
    return total, unsigned
