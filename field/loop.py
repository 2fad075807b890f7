"""The target loop: an immutable closed polyline carrying the virtual current.

The vertex order is the current's direction; the last vertex joins the first
implicitly (do not repeat it). Reversing the order reverses the field, so the
hand passes through from the other side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from field import checks

# Relative tolerances for validation, against the loop's extent.
_ZERO_SEGMENT_RTOL = 1e-12
_COLLINEAR_RTOL = 1e-9


@dataclass(frozen=True)
class Plane:
    """Best-fit plane of a loop.

    Attributes:
        centroid: Mean of the vertices [m], shape (3,).
        normal: Unit normal, oriented by the right-hand rule of the current
            (fingers along the current, thumb along ``normal``), shape (3,).
        axis1: Unit in-plane axis of largest spread, shape (3,).
        axis2: ``normal x axis1``, completing a right-handed frame, shape (3,).
        residual: RMS distance of the vertices from the plane [m]; 0 for a
            planar loop.
    """

    centroid: np.ndarray
    normal: np.ndarray
    axis1: np.ndarray
    axis2: np.ndarray
    residual: float


@dataclass(frozen=True)
class Opening:
    """Where a loop is most open: the centre of the largest circle inside it, in its best-fit plane.

    Attributes:
        point: That centre [m], shape (3,), in the loop's best-fit plane.
        clearance: Its distance from the loop's polyline projected on that plane [m] (the circle's radius);
            0 when no point of the plane is inside the projected loop.
    """

    point: np.ndarray
    clearance: float


class Loop:
    """A closed polyline ``(n, 3)`` [m]; immutable, validated on construction.

    Raises:
        ValueError: when the vertices are not a finite ``(n, 3)`` array of 3
            to :data:`field.checks.MAX_VERTICES` distinct points within
            :data:`field.checks.MAX_COORDINATE` of the origin, when two
            consecutive vertices coincide (the message names their indices),
            or when all are collinear.
    """

    __slots__ = ("_vertices", "_plane", "_opening")

    def __init__(self, vertices) -> None:
        if isinstance(vertices, np.ndarray) and vertices.ndim == 2 and len(vertices) > checks.MAX_VERTICES:
            raise ValueError(f"a loop has at most {checks.MAX_VERTICES} vertices, got {len(vertices)}")
        array = checks.coordinates("loop vertices", vertices, "(n, 3)")
        n = len(array)
        if n < 3:
            raise ValueError(f"a loop needs at least 3 vertices, got {n}")
        if n > checks.MAX_VERTICES:
            raise ValueError(f"a loop has at most {checks.MAX_VERTICES} vertices, got {n}")
        extent = float(np.max(np.ptp(array, axis=0)))
        segments = np.roll(array, -1, axis=0) - array
        lengths = np.linalg.norm(segments, axis=1)
        short = np.flatnonzero(lengths <= _ZERO_SEGMENT_RTOL * max(extent, 1e-300))
        if extent == 0.0 or len(short):
            i = int(short[0]) if len(short) else 0
            j = (i + 1) % n
            hint = " (do not repeat the first vertex: the loop closes itself)" if j == 0 else ""
            raise ValueError(
                f"loop segment {i} -> {j} has zero length: vertices {i} and {j} coincide{hint}"
            )
        if len(np.unique(array, axis=0)) < 3:
            raise ValueError("a loop needs at least 3 distinct vertices")
        singular = np.linalg.svd(array - array.mean(axis=0), compute_uv=False)
        if singular[1] <= _COLLINEAR_RTOL * singular[0]:
            raise ValueError("loop vertices are all collinear: they span no area")
        array.setflags(write=False)
        self._vertices = array
        self._plane: Plane | None = None
        self._opening: Opening | None = None

    # ----------------------------------------------------------------- basics
    @property
    def vertices(self) -> np.ndarray:
        """Read-only vertices [m], shape (n, 3)."""
        return self._vertices

    @property
    def n(self) -> int:
        """Number of vertices (and of segments)."""
        return len(self._vertices)

    def __len__(self) -> int:
        return self.n

    def __repr__(self) -> str:
        c = self.centroid
        return f"Loop(n={self.n}, length={self.length:.4g} m, centroid=({c[0]:.3g}, {c[1]:.3g}, {c[2]:.3g}) m)"

    @property
    def segment_lengths(self) -> np.ndarray:
        """Length of segment i (vertex i to i+1 mod n) [m], shape (n,)."""
        return np.linalg.norm(np.roll(self._vertices, -1, axis=0) - self._vertices, axis=1)

    @property
    def length(self) -> float:
        """Total wire length [m]."""
        return float(self.segment_lengths.sum())

    @property
    def centroid(self) -> np.ndarray:
        """Mean of the vertices [m], shape (3,)."""
        return self._vertices.mean(axis=0)

    @property
    def mean_radius(self) -> float:
        """Mean distance of the vertices from the centroid [m]."""
        return float(np.linalg.norm(self._vertices - self.centroid, axis=1).mean())

    @property
    def outer_radius(self) -> float:
        """Largest distance of a vertex from the centroid [m]."""
        return float(np.max(np.linalg.norm(self._vertices - self.centroid, axis=1)))

    @property
    def vector_area(self) -> np.ndarray:
        """``1/2 sum v_i x v_(i+1)`` [m^2]: the right-hand-rule area vector."""
        v = self._vertices - self.centroid
        return 0.5 * np.cross(v, np.roll(v, -1, axis=0)).sum(axis=0)

    def plane(self) -> Plane:
        """Best-fit plane (PCA of the vertices), normal by the current's right-hand rule."""
        if self._plane is None:
            centroid = self.centroid
            _, singular, vt = np.linalg.svd(self._vertices - centroid, full_matrices=False)
            axis1, normal = vt[0], vt[2]
            if np.dot(normal, self.vector_area) < 0.0:
                normal = -normal
            axis2 = np.cross(normal, axis1)
            residual = float(singular[2] / math.sqrt(self.n))
            self._plane = Plane(centroid, normal, axis1, axis2, residual)
        return self._plane

    def room(self, point) -> float:
        """Distance [m] of ``point (3,)``, projected on the best-fit plane, from the loop's projected polyline;
        0 when the projection lies outside the loop (even-odd rule)."""
        flat, polygon = self._in_plane(checks.coordinates("point", point, "(3,)")[None]), self._in_plane(self._vertices)
        if not _inside(flat, polygon)[0]:
            return 0.0
        return float(_distance_to_closed(flat, polygon)[0])

    def _in_plane(self, points: np.ndarray) -> np.ndarray:
        """``points (m, 3)`` in the best-fit plane's (axis1, axis2) coordinates [m], shape (m, 2)."""
        plane = self.plane()
        return (points - plane.centroid) @ np.stack([plane.axis1, plane.axis2]).T

    def opening(self) -> Opening:
        """The centre of the largest circle inside the loop, projected on its best-fit plane (see :class:`Opening`).

        For a circle or an ellipse that is the centroid. A soft loop hanging from a crossing is a teardrop or a
        crescent: its centroid can lie near a strand, or outside the loop, while the bulb has room. A grid
        over the projected loop (inside by the even-odd rule), then a finer grid round the best cell: the
        centre is found to within about 1/400 of the loop's extent.
        """
        if self._opening is None:
            plane = self.plane()
            flat = self._in_plane(self._vertices)
            low, high = flat.min(axis=0), flat.max(axis=0)
            best, clearance, cell = np.zeros(2), 0.0, (high - low) / (_OPENING_GRID - 1)
            for _ in range(2):
                points = _grid(low, high, _OPENING_GRID)
                inside = points[_inside(points, flat)]
                if len(inside) == 0:
                    break
                distance = _distance_to_closed(inside, flat)
                k = int(np.argmax(distance))
                if distance[k] > clearance:
                    best, clearance = inside[k], float(distance[k])
                low, high = best - cell, best + cell
                cell = 2 * cell / (_OPENING_GRID - 1)
            self._opening = Opening(plane.centroid + best[0] * plane.axis1 + best[1] * plane.axis2, clearance)
        return self._opening

    # -------------------------------------------------------------- transforms
    def reversed(self) -> Loop:
        """The same wire with the current the other way (approach from the other side)."""
        return Loop(self._vertices[::-1])

    def transformed(self, rotation=None, translation=None) -> Loop:
        """``R v + t`` for every vertex; ``rotation (3, 3)`` orthonormal, ``translation (3,)`` [m]."""
        v = self._vertices
        if rotation is not None:
            r = checks.coordinates("rotation", rotation, "(3, 3)")
            if r.shape != (3, 3):
                raise ValueError(f"rotation must be a finite (3, 3) matrix, got shape {r.shape}")
            if not np.allclose(r @ r.T, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
                raise ValueError("rotation must be a proper rotation matrix (orthonormal, det +1)")
            v = v @ r.T
        if translation is not None:
            v = v + checks.coordinates("translation", translation, "(3,)")
        return Loop(v)

    def resampled(self, n: int) -> Loop:
        """``n`` vertices evenly spaced by arc length along this polyline."""
        return Loop(_resample_closed(self._vertices, n))

    # ---------------------------------------------------------------- builders
    @classmethod
    def from_control_points(cls, points, n: int = 64) -> Loop:
        """Closed centripetal Catmull-Rom curve through ``points (k >= 3, 3)`` [m].

        The curve passes through every control point in order, closes back to
        the first, and is resampled to ``n`` vertices evenly spaced by arc
        length. Centripetal parametrisation never forms cusps or self-loops
        within a span, which is what makes dragging points feel predictable.
        """
        n = _check_resolution(n)  # before anything is allocated
        control = Loop(points).vertices  # same validation as any loop
        k = len(control)
        samples_per_span = max(16, int(math.ceil(8 * n / k)))
        dense = np.concatenate(
            [
                _catmull_rom_span(*(control[(i + d) % k] for d in (-1, 0, 1, 2)), samples_per_span)
                for i in range(k)
            ]
        )
        return cls(_resample_closed(dense, n))

    @classmethod
    def circle(cls, radius: float = 1.0, n: int = 64, center=(0.0, 0.0, 0.0)) -> Loop:
        """Circle of ``radius`` [m] in the XY plane, counter-clockwise seen from +z."""
        _check_sizes(radius=radius)
        return cls.ellipse(radius, radius, n=n, center=center)

    @classmethod
    def ellipse(cls, a: float = 1.0, b: float = 0.6, n: int = 64, center=(0.0, 0.0, 0.0)) -> Loop:
        """Ellipse with semi-axes ``a`` along x and ``b`` along y [m], in the XY plane."""
        _check_sizes(a=a, b=b)
        t = _angles(n)
        return cls(np.stack([a * np.cos(t), b * np.sin(t), np.zeros(n)], axis=1) + _vec3(center))

    @classmethod
    def folded(
        cls, radius: float = 1.0, angle: float = math.pi / 2, n: int = 64, center=(0.0, 0.0, 0.0)
    ) -> Loop:
        """Circle in the XY plane folded along the y axis by ``angle`` [rad].

        The half with x > 0 stays put; the other half turns about the y axis
        so that at ``angle = pi/2`` it stands vertically (an L-shaped loop).
        """
        _check_sizes(radius=radius)
        angle = checks.number("fold angle", angle, 0.0, math.pi, high_open=True, unit="rad")
        t = _angles(n)
        x, y = radius * np.cos(t), radius * np.sin(t)
        z = np.zeros(n)
        back = x < 0
        x_folded = np.where(back, x * math.cos(angle), x)
        z = np.where(back, -x * math.sin(angle), z)
        return cls(np.stack([x_folded, y, z], axis=1) + _vec3(center))

    @classmethod
    def double(
        cls, radius: float = 1.0, separation: float = 0.2, n: int = 128, center=(0.0, 0.0, 0.0)
    ) -> Loop:
        """Two turns around the z axis (a closed two-turn coil), never touching itself.

        The turns differ in radius by up to ``separation`` [m] and in height by
        up to ``separation``; at parameter t and t + pi they never coincide.
        """
        _check_sizes(radius=radius, separation=separation)
        if separation >= radius:
            raise ValueError(f"separation {separation} m must be smaller than radius {radius} m")
        t = _angles(n)
        r = radius + 0.5 * separation * np.cos(t)
        points = np.stack([r * np.cos(2 * t), r * np.sin(2 * t), 0.5 * separation * np.sin(t)], axis=1)
        return cls(points + _vec3(center))

    @classmethod
    def trefoil(cls, radius: float = 1.0, n: int = 192, center=(0.0, 0.0, 0.0)) -> Loop:
        """A trefoil-knot-shaped space curve of overall radius about ``radius`` [m]."""
        _check_sizes(radius=radius)
        t = _angles(n)
        points = np.stack(
            [np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t), -np.sin(3 * t)], axis=1
        )
        return cls(points * (radius / 3.0) + _vec3(center))

    @classmethod
    def saddle(
        cls, radius: float = 1.0, height: float = 0.3, n: int = 64, center=(0.0, 0.0, 0.0)
    ) -> Loop:
        """A saddle (potato-chip) loop: circle of ``radius`` with z = height cos 2t [m]."""
        _check_sizes(radius=radius, height=height)
        t = _angles(n)
        points = np.stack([radius * np.cos(t), radius * np.sin(t), height * np.cos(2 * t)], axis=1)
        return cls(points + _vec3(center))


PRESETS = ("circle", "ellipse", "folded", "double", "trefoil", "saddle")
"""Names of the shape presets, each a ``Loop`` class method."""


# -------------------------------------------------------------------- helpers
_OPENING_GRID = 25  # grid points per side of each of the two grids of Loop.opening


def _grid(low: np.ndarray, high: np.ndarray, k: int) -> np.ndarray:
    u, v = np.meshgrid(np.linspace(low[0], high[0], k), np.linspace(low[1], high[1], k))
    return np.stack([u.ravel(), v.ravel()], axis=1)


def _inside(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd rule: which ``points (m, 2)`` are inside the closed ``polygon (n, 2)``."""
    x, y = points[:, :1], points[:, 1:]
    a, b = polygon[None, :, :], np.roll(polygon, -1, axis=0)[None, :, :]
    straddles = (a[..., 1] > y) != (b[..., 1] > y)
    dy = np.where(straddles, b[..., 1] - a[..., 1], 1.0)
    crossing_x = a[..., 0] + (y - a[..., 1]) * (b[..., 0] - a[..., 0]) / dy
    return (np.count_nonzero(straddles & (x < crossing_x), axis=1) % 2) == 1


def _distance_to_closed(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Distance of each of ``points (m, 2)`` from the closed polyline ``polygon (n, 2)``."""
    ax, ay = polygon[:, 0], polygon[:, 1]
    ex, ey = np.roll(ax, -1) - ax, np.roll(ay, -1) - ay
    rx, ry = points[:, :1] - ax, points[:, 1:] - ay
    t = np.clip((rx * ex + ry * ey) / np.maximum(ex * ex + ey * ey, 1e-300), 0.0, 1.0)
    dx, dy = rx - t * ex, ry - t * ey
    return np.sqrt(np.min(dx * dx + dy * dy, axis=1))


def _check_resolution(n) -> int:
    return checks.integer("loop resolution n", n, 3, checks.MAX_VERTICES)


def _check_sizes(**sizes: float) -> None:
    for name, value in sizes.items():
        checks.positive(name, value)


def _angles(n: int) -> np.ndarray:
    return np.linspace(0.0, 2.0 * math.pi, _check_resolution(n), endpoint=False)


def _vec3(value) -> np.ndarray:
    return checks.coordinates("center", value, "(3,)")


def _catmull_rom_span(p0, p1, p2, p3, samples: int) -> np.ndarray:
    """Centripetal (alpha = 1/2) Catmull-Rom span from p1 to p2, excluding p2."""
    t0 = 0.0
    t1 = t0 + np.linalg.norm(p1 - p0) ** 0.5
    t2 = t1 + np.linalg.norm(p2 - p1) ** 0.5
    t3 = t2 + np.linalg.norm(p3 - p2) ** 0.5
    # Repeated control points would give a zero knot interval; a tiny one keeps the span defined.
    t1, t2, t3 = max(t1, t0 + 1e-12), max(t2, t1 + 1e-12), max(t3, t2 + 1e-12)
    t = np.linspace(t1, t2, samples, endpoint=False)[:, None]
    a1 = (t1 - t) / (t1 - t0) * p0 + (t - t0) / (t1 - t0) * p1
    a2 = (t2 - t) / (t2 - t1) * p1 + (t - t1) / (t2 - t1) * p2
    a3 = (t3 - t) / (t3 - t2) * p2 + (t - t2) / (t3 - t2) * p3
    b1 = (t2 - t) / (t2 - t0) * a1 + (t - t0) / (t2 - t0) * a2
    b2 = (t3 - t) / (t3 - t1) * a2 + (t - t1) / (t3 - t1) * a3
    return (t2 - t) / (t2 - t1) * b1 + (t - t1) / (t2 - t1) * b2


def _resample_closed(points: np.ndarray, n: int) -> np.ndarray:
    """``n`` points evenly spaced by arc length along the closed polyline ``points``."""
    n = _check_resolution(n)
    closed = np.vstack([points, points[:1]])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    targets = np.linspace(0.0, s[-1], n, endpoint=False)
    return np.stack([np.interp(targets, s, closed[:, d]) for d in range(3)], axis=1)
