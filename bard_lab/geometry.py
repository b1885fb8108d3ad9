"""Plane geometry for worlds: points, segments, polygons (millimetres, x right, y up).

Small pure functions shared by the world description (:mod:`bard_lab.world`) and its rules
(:mod:`bard_lab.world_rules`); no robot code.

Example:
    >>> point_in_polygon((1, 1), ((0, 0), (2, 0), (2, 2), (0, 2)))
    True
    >>> seg_point_dist_mm((5, 3), (0, 0), (10, 0))
    3.0
"""

from __future__ import annotations

import math

Point = tuple[float, float]
Segment = tuple[Point, Point]


def seg_point_dist_mm(p: Point, a: Point, b: Point) -> float:
    """Distance from point ``p`` to the segment ``ab``."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    length2 = ex * ex + ey * ey
    if length2 == 0:
        return math.dist(p, a)
    s = ((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / length2
    s = min(1.0, max(0.0, s))
    return math.hypot(p[0] - a[0] - s * ex, p[1] - a[1] - s * ey)


def ray_hit(o: Point, u: Point, a: Point, b: Point) -> float | None:
    """Distance along the ray o + t*u (unit u) to segment ab, or None if it misses."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    den = u[0] * ey - u[1] * ex
    if abs(den) < 1e-12:
        return None
    ax, ay = a[0] - o[0], a[1] - o[1]
    t = (ax * ey - ay * ex) / den
    s = (ax * u[1] - ay * u[0]) / den
    if t < 0 or s < 0 or s > 1:
        return None
    return t


def point_in_polygon(p: Point, polygon: tuple[Point, ...]) -> bool:
    """Even-odd rule. Example: ``point_in_polygon((1, 1), ((0, 0), (2, 0), (2, 2), (0, 2)))``."""
    x, y = p
    inside = False
    n = len(polygon)
    for i in range(n):
        x0, y0 = polygon[i]
        x1, y1 = polygon[(i + 1) % n]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def polygon_edges(polygon: tuple[Point, ...]) -> list[Segment]:
    """The closed polygon's edges, last point back to the first."""
    n = len(polygon)
    return [(polygon[i], polygon[(i + 1) % n]) for i in range(n)]


def dist_to_polygon_edge_mm(p: Point, polygon: tuple[Point, ...]) -> float:
    """Distance from ``p`` to the nearest edge of the closed polygon."""
    return min(seg_point_dist_mm(p, a, b) for a, b in polygon_edges(polygon))


def segments_cross(p1: Point, p2: Point, q1: Point, q2: Point) -> bool:
    """True if the open segments p1p2 and q1q2 cross properly (not just touch)."""
    def orient(a: Point, b: Point, c: Point) -> float:
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    return d1 * d2 < 0 and d3 * d4 < 0


def crossing_point(p1: Point, p2: Point, q1: Point, q2: Point) -> Point | None:
    """Where the segments p1p2 and q1q2 cross properly, or None."""
    if not segments_cross(p1, p2, q1, q2):
        return None
    rx, ry = p2[0] - p1[0], p2[1] - p1[1]
    sx, sy = q2[0] - q1[0], q2[1] - q1[1]
    den = rx * sy - ry * sx
    t = ((q1[0] - p1[0]) * sy - (q1[1] - p1[1]) * sx) / den
    return (p1[0] + t * rx, p1[1] + t * ry)


def is_simple(polygon: tuple[Point, ...]) -> bool:
    """True if no two non-neighbouring edges of the closed polygon cross."""
    n = len(polygon)
    edges = polygon_edges(polygon)
    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            if segments_cross(*edges[i], *edges[j]):
                return False
    return True


def polygon_area(polygon: tuple[Point, ...]) -> float:
    """Signed area, mm^2: positive counter-clockwise, negative clockwise."""
    area = 0.0
    for (x0, y0), (x1, y1) in polygon_edges(polygon):
        area += x0 * y1 - x1 * y0
    return area / 2


def segment_dist_mm(a: Segment, b: Segment) -> float:
    """Shortest distance between two segments (0 if they cross)."""
    if segments_cross(*a, *b):
        return 0.0
    return min(seg_point_dist_mm(a[0], *b), seg_point_dist_mm(a[1], *b),
               seg_point_dist_mm(b[0], *a), seg_point_dist_mm(b[1], *a))
