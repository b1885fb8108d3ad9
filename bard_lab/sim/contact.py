"""The robot's disc against the wall segments: does it overlap a wall, how deep, which way out.

:func:`deepest_contact` is the circle-against-segment test of Chipmunk, the engine under pymunk
(``cpShapesCollide`` for a circle and a zero-radius segment), written out in plain Python with
the same floating-point operations in the same order, so it gives pymunk's contact normal and
distance bit for bit (``tests/test_sim_contact.py`` checks this against pymunk on many random
poses). Running it in Python rather than through ``pymunk.Space.shape_query`` saves the
query's C-to-Python callback on every step in contact, and with it the SIGINT juggling that
callback needs (a Ctrl-C raised inside a cffi callback is printed and lost); plain Python code
takes a Ctrl-C as usual.

Example:
    >>> walls = segment_table([((0.0, 0.0), (100.0, 0.0))])
    >>> distance, nx, ny, tie = deepest_contact(50.0, 25.0, 27.5, walls)
    >>> round(distance, 6), nx, ny, tie           # 2.5 mm into the wall below
    (-2.5, 0.0, -1.0, False)
    >>> deepest_contact(50.0, 30.0, 27.5, walls)  # clear of it
    (0.0, 0.0, 0.0, False)
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

#: One wall for :func:`deepest_contact`: first end (ax, ay), first-to-second end (ex, ey),
#: squared length, and Chipmunk's unit normal (tnx, tny) for a centre lying on the wall.
Segment = tuple[float, float, float, float, float, float, float]

_DBL_MIN = 2.2250738585072014e-308  # CPFLOAT_MIN: Chipmunk's guard against a zero length


def segment_table(walls: Iterable[tuple[tuple[float, float], tuple[float, float]]]
                  ) -> list[Segment]:
    """Each wall ``((ax, ay), (bx, by))`` as a :data:`Segment` tuple (floats precomputed
    exactly as Chipmunk computes them). Example: ``segment_table([((0, 0), (0, 10))])``."""
    out: list[Segment] = []
    for (ax, ay), (bx, by) in walls:
        ax, ay, bx, by = float(ax), float(ay), float(bx), float(by)
        ex, ey = bx - ax, by - ay
        # cpvrperp(cpvnormalize(b - a)): Chipmunk's normal of a segment
        inv = 1.0 / (math.sqrt(ex * ex + ey * ey) + _DBL_MIN)
        out.append((ax, ay, ex, ey, ex * ex + ey * ey, ey * inv, -(ex * inv)))
    return out


def deepest_contact(x_mm: float, y_mm: float, radius_mm: float,
                    walls: Sequence[Segment]) -> tuple[float, float, float, bool]:
    """The deepest overlap of a disc centred at (x_mm, y_mm) with ``walls``.

    Returns ``(distance, nx, ny, tie)``: ``distance`` < 0 is how far the disc reaches into the
    wall it overlaps most (0.0 if it overlaps none), ``(nx, ny)`` the unit normal from the
    centre into that wall; ``tie`` is True when another wall overlaps exactly as deeply with a
    different normal (then which one pymunk reports depends on the order of its spatial index,
    and the caller should ask pymunk).
    """
    deepest = 0.0
    nx_best = ny_best = 0.0
    tie = False
    rr = radius_mm * radius_mm
    for ax, ay, ex, ey, lsq, tnx, tny in walls:
        t = (ex * (x_mm - ax) + ey * (y_mm - ay)) / lsq
        if not t < 1.0:                # cpfclamp01: cpfmax(0, cpfmin(t, 1))
            t = 1.0
        if not 0.0 <= t:
            t = 0.0
        cx = ax + ex * t
        cy = ay + ey * t
        dx = cx - x_mm
        dy = cy - y_mm
        dsq = dx * dx + dy * dy
        if dsq < rr:
            dist = math.sqrt(dsq)
            if dist:
                inv = 1.0 / dist
                nx, ny = dx * inv, dy * inv
            else:
                nx, ny = tnx, tny
            # contact points: on the disc, centre + n r; on the wall, the closest point
            distance = (cx - (x_mm + nx * radius_mm)) * nx + (cy - (y_mm + ny * radius_mm)) * ny
            if distance < deepest:
                deepest, nx_best, ny_best, tie = distance, nx, ny, False
            elif distance == deepest and distance < 0.0 and (nx, ny) != (nx_best, ny_best):
                tie = True
    return deepest, nx_best, ny_best, tie
