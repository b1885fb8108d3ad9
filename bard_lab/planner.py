"""BARD's delivery planner: which office to visit next, and which way to go.

The planner works on a *ring*: the office numbers in clockwise order, for example
``[101, 102, 103, 104]``. A distance is the number of steps from office to office along the
ring (the office next door is 1 away, the robot's own office 0), and a destination's distance is
the shorter of the two ways round.

``plan_next`` applies the four tie-breaking rules of McClarigan & Harlan, BARD (2000);
``plan_route`` repeats it until the bag is empty. ``route_cost`` and ``plan_optimal`` go beyond
the paper: they count a turn-round as extra cost and find a route of least cost, so the greedy
rule can be compared with the best possible route.

This module imports nothing from the rest of the kit.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from functools import cache
from numbers import Integral, Real

HEADINGS = ("cw", "ccw")

Route = list[tuple[int, str]]


def _check_ring(ring: Sequence[int]) -> list[int]:
    """Return ``ring`` as a list, or raise ValueError if it is empty, repeats or is not ints."""
    try:
        offices = list(ring)
    except TypeError:
        raise ValueError(f"ring must be a list of office numbers, got {ring!r}") from None
    if not offices:
        raise ValueError("ring is empty: it needs at least one office")
    for office in offices:
        if isinstance(office, bool) or not isinstance(office, Integral):
            raise ValueError(f"ring entries must be office numbers (ints), got {office!r}")
    repeated = sorted({o for o in offices if offices.count(o) > 1})
    if repeated:
        raise ValueError(f"ring repeats office(s) {repeated}: each office must appear once")
    return offices


def _check_office(office: int, ring: list[int], what: str) -> None:
    if isinstance(office, bool) or office not in ring:
        raise ValueError(f"{what} {office!r} is not on the ring {ring}")


def _check_heading(heading: str) -> None:
    if heading not in HEADINGS:
        raise ValueError(f"heading must be 'cw' or 'ccw', got {heading!r}")


def _check_mail(mail: Mapping[int, int], ring: list[int]) -> dict[int, int]:
    """Return the offices with mail and their counts; raise ValueError on bad counts."""
    if not isinstance(mail, Mapping):
        raise ValueError(f"mail must be a mapping office -> count, got {type(mail).__name__}")
    bag = {}
    for office, count in mail.items():
        _check_office(office, ring, "mail office")
        if isinstance(count, bool) or not isinstance(count, Integral):
            raise ValueError(f"mail count for office {office} must be an int, got {count!r}")
        if count < 0:
            raise ValueError(f"mail count for office {office} is negative ({count})")
        if count > 0:
            bag[office] = int(count)
    return bag


def _steps(here: int, dest: int, ring: list[int]) -> tuple[int, int]:
    """Steps from ``here`` to ``dest`` going clockwise and counter-clockwise (no checks)."""
    n = len(ring)
    i, j = ring.index(here), ring.index(dest)
    return (j - i) % n, (i - j) % n


def _way(here: int, dest: int, heading: str, ring: list[int]) -> str:
    """The shorter way from ``here`` to ``dest``; the current heading when both are equal."""
    cw, ccw = _steps(here, dest, ring)
    if cw == ccw:
        return heading
    return "cw" if cw < ccw else "ccw"


def plan_next(
    here: int, heading: str, mail: Mapping[int, int], ring: Sequence[int]
) -> tuple[int, str]:
    """Choose the next office to visit and the direction to travel there.

    Rules, in this order: one message -> go to its office; one destination nearer than any
    other -> go there; two equally near -> the one with more messages; same number -> the one
    in the direction the robot is moving. The direction returned is the shorter way round,
    or ``heading`` when both ways are equally long (or the office is ``here``).

    Example:
        >>> plan_next(103, "cw", {102: 1, 104: 1}, [101, 102, 103, 104])
        (104, 'cw')
        >>> plan_next(103, "cw", {102: 2, 104: 1}, [101, 102, 103, 104])
        (102, 'ccw')
    """
    ring = _check_ring(ring)
    _check_office(here, ring, "here")
    _check_heading(heading)
    bag = _check_mail(mail, ring)
    if not bag:
        raise ValueError("mail has no message at all: nothing to plan")

    def distance(office: int) -> int:
        return min(_steps(here, office, ring))

    if sum(bag.values()) == 1:  # rule 1: one message
        office = next(iter(bag))
        return office, _way(here, office, heading, ring)
    nearest = min(distance(o) for o in bag)
    tied = [o for o in bag if distance(o) == nearest]
    if len(tied) == 1:  # rule 2: one destination nearer than any other
        return tied[0], _way(here, tied[0], heading, ring)
    most = max(bag[o] for o in tied)
    tied = [o for o in tied if bag[o] == most]
    if len(tied) == 1:  # rule 3: the one with more messages
        return tied[0], _way(here, tied[0], heading, ring)
    # rule 4: equally near, same count: the one `nearest` steps ahead in the current heading
    ahead = [o for o in tied if _steps(here, o, ring)[HEADINGS.index(heading)] == nearest]
    return ahead[0], heading


def plan_route(
    here: int, heading: str, mail: Mapping[int, int], ring: Sequence[int]
) -> Route:
    """Apply ``plan_next`` until the bag is empty; each office's mail goes in one visit.

    Example:
        >>> plan_route(101, "cw", {102: 1, 104: 2, 103: 1}, [101, 102, 103, 104])
        [(104, 'ccw'), (103, 'ccw'), (102, 'ccw')]
    """
    ring = _check_ring(ring)
    bag = _check_mail(mail, ring)
    route: Route = []
    while True:
        office, heading = plan_next(here, heading, bag, ring)
        route.append((office, heading))
        del bag[office]
        here = office
        if not bag:
            return route


def route_cost(
    route: Sequence[tuple[int, str]],
    here: int,
    heading: str,
    ring: Sequence[int],
    reversal_cost: float = 1,
) -> float:
    """Steps travelled along ``route`` plus ``reversal_cost`` for each change of direction.

    Each leg ``(office, way)`` goes from the current office to ``office`` travelling ``way``.
    In the example: 1 step ccw to 104 plus 1 for turning round, then 2 steps cw plus 1 again.

    Example:
        >>> route_cost([(104, "ccw"), (102, "cw")], 101, "cw", [101, 102, 103, 104])
        5
    """
    ring = _check_ring(ring)
    _check_office(here, ring, "here")
    _check_heading(heading)
    if isinstance(reversal_cost, bool) or not isinstance(reversal_cost, Real) or reversal_cost < 0:
        raise ValueError(f"reversal_cost must be a number >= 0, got {reversal_cost!r}")
    cost = 0
    for leg in route:
        if not isinstance(leg, Sequence) or len(leg) != 2:
            raise ValueError(f"route legs must be (office, heading) pairs, got {leg!r}")
        office, way = leg
        _check_office(office, ring, "route office")
        _check_heading(way)
        cost += _steps(here, office, ring)[HEADINGS.index(way)]
        cost += reversal_cost if way != heading else 0
        here, heading = office, way
    return cost


def plan_optimal(
    here: int,
    heading: str,
    mail: Mapping[int, int],
    ring: Sequence[int],
    reversal_cost: float = 1,
) -> Route:
    """A route of least ``route_cost`` visiting every office with mail once.

    Among routes of least cost it follows the greedy choice (``plan_next``) for as long as
    it can, so it returns the greedy route itself whenever that one is optimal.

    Example:
        >>> plan_optimal(101, "cw", {102: 1, 104: 2, 103: 1}, [101, 102, 103, 104])
        [(102, 'cw'), (103, 'cw'), (104, 'cw')]
    """
    ring = _check_ring(ring)
    _check_office(here, ring, "here")
    _check_heading(heading)
    route_cost([], here, heading, ring, reversal_cost)  # validates reversal_cost
    bag = _check_mail(mail, ring)
    if not bag:
        raise ValueError("mail has no message at all: nothing to plan")

    def leg_cost(at: int, facing: str, office: int, way: str) -> float:
        turn = reversal_cost if way != facing else 0
        return _steps(at, office, ring)[HEADINGS.index(way)] + turn

    @cache
    def best(left: frozenset, at: int, facing: str) -> float:
        """Least cost to visit every office in ``left`` from ``at`` facing ``facing``."""
        if not left:
            return 0
        return min(
            leg_cost(at, facing, o, w) + best(left - {o}, o, w)
            for o, w in itertools.product(left, HEADINGS)
        )

    route: Route = []
    left = frozenset(bag)
    while left:
        target = best(left, here, heading)
        greedy = plan_next(here, heading, {o: bag[o] for o in left}, ring)
        others = sorted(itertools.product(left, HEADINGS), key=lambda c: (ring.index(c[0]), c[1]))
        for office, way in [greedy, *others]:
            cost = leg_cost(here, heading, office, way) + best(left - {office}, office, way)
            if abs(cost - target) <= 1e-9:
                break
        route.append((office, way))
        left, here, heading = left - {office}, office, way
    return route
