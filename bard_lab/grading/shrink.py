"""Shrink a failing case to a minimal counterexample.

Given a case the student's function fails, try smaller variants (fewer offices on the ring,
fewer destinations, fewer messages, office numbers renamed 101, 102, ...; for the detector a
shorter trace; fewer pairs for a curve fit, fewer places for a lap or a map, a count nearer
0) and keep any that still fails, until none does or the budget of calls runs
out. Each variant's expected answer comes from the reference solution again, and a variant
must stay in the same class (good input stays good, bad input stays bad) and still exercise
its test group's rule (a rule-4 tie stays a rule-4 tie).

Example:
    >>> from bard_lab.grading.cases import make_case
    >>> case = make_case("ring_distance", "large", (5, 9, list(range(1, 30))))
    >>> wrong = lambda c: c.args[0] != c.args[1]           # "fails" whenever here != dest
    >>> small = shrink(case, wrong)
    >>> len(small.args[2])
    2
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable, Iterator

from .cases import Case, Raises, fits_group, make_case
from .errors import GraderError


def _planner_variants(args: tuple) -> Iterator[tuple]:
    here, heading, mail, ring = args
    items = dict(mail)
    for office in list(ring):
        if office == here:
            continue
        smaller = {o: c for o, c in items.items() if o != office}
        yield here, heading, smaller, [o for o in ring if o != office]
    others = [o for o in ring if o != here]
    if len(others) <= 12:  # two at once: a tie across the ring needs both sides to shrink
        for k, a in enumerate(others):
            for b in others[k + 1:]:
                smaller = {o: c for o, c in items.items() if o not in (a, b)}
                yield here, heading, smaller, [o for o in ring if o not in (a, b)]
    for office in list(items):
        yield here, heading, {o: c for o, c in items.items() if o != office}, list(ring)
    for office, count in items.items():
        if isinstance(count, int) and not isinstance(count, bool) and count > 1:
            for smaller_count in sorted({1, count - 1}):
                yield here, heading, {**items, office: smaller_count}, list(ring)
    if isinstance(mail, Counter):
        yield here, heading, dict(mail), list(ring)


def _renamed_planner(args: tuple) -> tuple | None:
    here, heading, mail, ring = args
    if len(set(ring)) != len(ring) or ring == [101 + k for k in range(len(ring))]:
        return None
    names = {o: 101 + k for k, o in enumerate(ring)}
    if here not in names or any(o not in names for o in mail):
        return None
    return names[here], heading, {names[o]: c for o, c in mail.items()}, \
        [names[o] for o in ring]


def _distance_variants(args: tuple) -> Iterator[tuple]:
    here, dest, ring = args
    for office in list(ring):
        if office not in (here, dest):
            yield here, dest, [o for o in ring if o != office]


def _renamed_distance(args: tuple) -> tuple | None:
    here, dest, ring = args
    if len(set(ring)) != len(ring) or ring == [101 + k for k in range(len(ring))]:
        return None
    names = {o: 101 + k for k, o in enumerate(ring)}
    if here not in names or dest not in names:
        return None
    return names[here], names[dest], [names[o] for o in ring]


def _trace_variants(args: tuple) -> Iterator[tuple]:
    readings, threshold, rearm = args
    values = list(readings.tolist() if hasattr(readings, "tolist") else readings)
    n = len(values)
    size = n // 2
    while size >= 1:
        for start in range(0, n - size + 1, size):
            yield values[:start] + values[start + size:], threshold, rearm
        size //= 2
    if not isinstance(readings, list):
        yield values, threshold, rearm


def _pulses_variants(args: tuple) -> Iterator[tuple]:
    (pulses,) = args
    if isinstance(pulses, bool) or not isinstance(pulses, (int, float)) or pulses != pulses:
        return
    if pulses in (math.inf, -math.inf):
        return
    sign = 1 if pulses > 0 else -1
    for smaller in (sign, sign * 10, sign * 100_000, int(pulses / 10)):
        if abs(smaller) < abs(pulses):
            yield (type(pulses)(smaller),)


def _pairs_variants(args: tuple) -> Iterator[tuple]:
    readings, distances = (list(x.tolist() if hasattr(x, "tolist") else x) for x in args)
    n = len(readings)
    if n != len(distances):
        return
    size = n // 2
    while size >= 1:
        for start in range(0, n - size + 1, size):
            yield (readings[:start] + readings[start + size:],
                   distances[:start] + distances[start + size:])
        size //= 2


def _lap_variants(args: tuple) -> Iterator[tuple]:
    lap, heading = args
    lap = list(lap)
    for k in range(len(lap) - 1):
        yield lap[:k] + lap[k + 1:], heading


def _step_variants(args: tuple) -> Iterator[tuple]:
    places, me, heading, target = args
    places = list(places)
    for k, place in enumerate(places):
        if place not in (me, str(target)):
            yield places[:k] + places[k + 1:], me, heading, target


_OTHER_VARIANTS = {"pulses_to_mm": _pulses_variants, "fit_distance_curve": _pairs_variants,
                   "build_ring": _lap_variants, "next_step": _step_variants}


def _variants(case: Case) -> Iterator[tuple]:
    if case.exercise in _OTHER_VARIANTS:
        return _OTHER_VARIANTS[case.exercise](case.args)
    if case.exercise in ("plan_next", "plan_route"):
        return _planner_variants(case.args)
    if case.exercise == "ring_distance":
        return _distance_variants(case.args)
    return _trace_variants(case.args)


def _rename(case: Case) -> tuple | None:
    if case.exercise in ("plan_next", "plan_route"):
        return _renamed_planner(case.args)
    if case.exercise == "ring_distance":
        return _renamed_distance(case.args)
    return None


def _candidate(case: Case, args: tuple) -> Case | None:
    if case.group and not fits_group(case.exercise, case.group, args):
        return None  # keep the counterexample about the same rule
    try:
        new = make_case(case.exercise, case.group, args, f"{case.name} (shrunk)")
    except GraderError:
        return None
    if isinstance(new.expected, Raises) != isinstance(case.expected, Raises):
        return None
    return new


class StopShrinking(Exception):
    """Raised by a ``fails`` callback to end the search (a timeout, say): keep what we have."""


def shrink(case: Case, fails: Callable[[Case], bool], budget: int = 60,
           seconds: float | None = None) -> Case:
    """The smallest variant of ``case`` found for which ``fails`` is still true.

    ``fails`` runs the student's function on a candidate and says whether it still fails;
    at most ``budget`` candidates are tried, for at most ``seconds`` of wall time.
    """
    deadline = None if seconds is None else time.monotonic() + seconds

    def out_of_time() -> bool:
        return deadline is not None and time.monotonic() > deadline

    calls = 0
    current = case
    improved = True
    try:
        while improved and calls < budget and not out_of_time():
            improved = False
            for args in _variants(current):
                if calls >= budget or out_of_time():
                    break
                candidate = _candidate(current, args)
                if candidate is None:
                    continue
                calls += 1
                if fails(candidate):
                    current, improved = candidate, True
                    break
        renamed = _rename(current)
        if renamed is not None and calls < budget and not out_of_time():
            candidate = _candidate(current, renamed)
            if candidate is not None and fails(candidate):
                current = candidate
    except StopShrinking:
        pass
    return current
