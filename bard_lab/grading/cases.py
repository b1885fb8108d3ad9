"""Test cases: the visible ones a notebook's ``check`` runs, and the hidden banks, from a seed.

A hidden bank has about 200 cases per exercise, spread over the exercise's test groups
(:data:`bard_lab.grading.exercises.EXERCISES`). Cases are drawn at random from the seed, each
group's generator aiming at its rule (ties across the ring, wrap-around, both headings, the
robot's own office, zero counts, many messages, large shuffled rings, bad input, noisy traces),
and kept only if they really exercise it. Expected answers are the kit's reference solutions'
(``Raises`` when the input is bad), computed here, in the grading process.

The default seed (0) is for practice; a course keeps its own seed secret (in the bundle).

Example:
    >>> bank = hidden_bank("ring_distance", seed=0)
    >>> len(bank) >= 200 and {c.group for c in bank} >= {"same", "wrap", "bad"}
    True
"""

from __future__ import annotations

import copy
import hashlib
import math
from collections import Counter
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from .errors import GraderError
from .exercises import (
    EXERCISES,
    detect_no_rearm,
    exercise,
    explain_plan_next,
    explain_route,
    steps,
)
from .synthetic import synthetic_trace

DEFAULT_SEED = 0  # the practice bank
VISIBLE_SEED = "visible"  # the randomised part of the notebook checks
BANK_SIZE = 200


@dataclass(frozen=True)
class Raises:
    """The expected outcome of bad input: an exception of type ``error``."""

    error: str = "ValueError"
    reason: str = ""


@dataclass(frozen=True)
class Case:
    """One call of an exercise with its expected outcome (only the grader holds ``expected``)."""

    exercise: str
    group: str
    args: tuple
    expected: Any = None
    name: str = ""

    def fresh_args(self) -> tuple:
        """A deep copy of the arguments, so no call can spoil them for the next one."""
        return copy.deepcopy(self.args)


def seed_key(seed: int | str) -> int:
    """A stable 64-bit integer from any int or string seed."""
    digest = hashlib.sha256(f"bard-lab-bank:{seed}".encode()).digest()
    return int.from_bytes(digest[:8], "big")


def expected_for(name: str, args: tuple) -> Any:
    """Run the reference on a copy of ``args``: its answer, or Raises for a ValueError.

    Any other exception means the case is not a fair test of the contract (GraderError).
    """
    try:
        return exercise(name).reference()(*copy.deepcopy(args))
    except ValueError as exc:
        return Raises("ValueError", str(exc))
    except Exception as exc:
        raise GraderError(f"the reference {name} raised {type(exc).__name__}: {exc}") from exc


def make_case(name: str, group: str, args: tuple, label: str = "") -> Case:
    """A Case with its expected outcome from the reference solution."""
    return Case(name, group, tuple(args), expected_for(name, tuple(args)), label)


# ---- rings and bags ------------------------------------------------------------------------
def random_ring(rng: np.random.Generator, n: int, shuffled: bool = False) -> list[int]:
    """``n`` office numbers in clockwise order: consecutive (101, 102, ...) or shuffled."""
    if shuffled:
        return [int(x) for x in rng.choice(np.arange(100, 1000), size=n, replace=False)]
    base = 100 * int(rng.integers(1, 6))
    return [base + k for k in range(1, n + 1)]


def _heading(rng: np.random.Generator) -> str:
    return "cw" if rng.random() < 0.5 else "ccw"


def _bag(rng, ring, k, here=None, counts=(1, 4), bag_type=None) -> dict[int, int]:
    choices = [o for o in ring if o != here]
    k = min(k, len(choices))
    picked = [int(x) for x in rng.choice(choices, size=k, replace=False)]
    mail = {o: int(rng.integers(counts[0], counts[1] + 1)) for o in picked}
    return _as_bag(rng, mail, bag_type)


def _as_bag(rng, mail: dict, bag_type=None):
    kind = bag_type if bag_type is not None else ("counter" if rng.random() < 0.3 else "dict")
    return Counter(mail) if kind == "counter" else dict(mail)


def _crosses_end(here: int, office: int, way: str, ring: list[int]) -> bool:
    i, n = ring.index(here), len(ring)
    s = steps(here, office, ring)[0 if way == "cw" else 1]
    return (i + s >= n) if way == "cw" else (i - s < 0)


def _tie_bag(rng, ring, here, same_count: bool):
    n, i = len(ring), ring.index(here)
    d = int(rng.integers(1, (n - 1) // 2 + 1))
    a, b = ring[(i + d) % n], ring[(i - d) % n]
    ca = int(rng.integers(1, 4))
    cb = ca if same_count else int(rng.choice([c for c in range(1, 6) if c != ca]))
    mail = {a: ca, b: cb}
    for o in ring:
        if min(steps(here, o, ring)) > d and rng.random() < 0.3:
            mail[o] = int(rng.integers(1, 4))
    return mail


_BAD_KINDS = (
    "here_off_ring", "mail_off_ring", "heading", "negative", "float_count", "bool_count",
    "str_count", "no_message", "empty_mail", "repeated_ring", "empty_ring",
)


def _bad_planner_args(rng, kind: str) -> tuple:
    n = int(rng.integers(3, 9))
    ring = random_ring(rng, n, shuffled=rng.random() < 0.3)
    here = int(rng.choice(ring))
    heading = _heading(rng)
    mail = _bag(rng, ring, int(rng.integers(1, 4)), here)
    off = max(ring) + int(rng.integers(1, 50))
    if kind == "here_off_ring":
        here = off
    elif kind == "mail_off_ring":
        mail[off] = int(rng.integers(1, 3))
    elif kind == "heading":
        heading = str(rng.choice(["north", "CW", "clockwise", "", "left"]))
    elif kind == "negative":
        mail[next(iter(mail))] = -int(rng.integers(1, 4))
    elif kind == "float_count":
        mail[next(iter(mail))] = float(rng.choice([1.5, 2.5, 0.5]))
    elif kind == "bool_count":
        mail[next(iter(mail))] = True
    elif kind == "str_count":
        mail[next(iter(mail))] = "2"
    elif kind == "no_message":
        mail = {o: 0 for o in mail}
    elif kind == "empty_mail":
        mail = {}
    elif kind == "repeated_ring":
        ring = ring + [ring[int(rng.integers(0, n))]]
    elif kind == "empty_ring":
        ring = []
    return here, heading, mail, ring


# ---- plan_next ---------------------------------------------------------------------------
def _gen_plan_next(rng: np.random.Generator, group: str) -> tuple | None:
    if group == "bad":
        return _bad_planner_args(rng, _BAD_KINDS[int(rng.integers(0, len(_BAD_KINDS)))])
    large = group == "large"
    n = int(rng.integers(12, 41)) if large else int(rng.integers(3, 11))
    ring = random_ring(rng, n, shuffled=large or rng.random() < 0.25)
    here = int(rng.choice(ring))
    heading = _heading(rng)
    if group == "rule1":
        mail = _bag(rng, ring, 1, here, counts=(1, 1))
    elif group in ("rule3", "rule4"):
        if n < 3:
            return None
        mail = _as_bag(rng, _tie_bag(rng, ring, here, same_count=group == "rule4"))
    elif group == "wrap":
        i = int(rng.choice([0, 1, n - 2, n - 1]))
        here = ring[i]
        mail = _bag(rng, ring, int(rng.integers(1, 4)), here)
    elif group == "here":
        mail = _bag(rng, ring, int(rng.integers(1, 4)), here)
        mail[here] = int(rng.integers(1, 4))
    elif group == "across":
        if n % 2:
            ring = ring + [max(ring) + 1]
            n += 1
        across = ring[(ring.index(here) + n // 2) % n]
        mail = {across: int(rng.integers(1, 4))}
        for o in ring:
            if o not in (here, across) and rng.random() < 0.3:
                mail[o] = 0
        mail = _as_bag(rng, mail)
    elif group == "zero":
        mail = _bag(rng, ring, int(rng.integers(1, 4)), here)
        for o in ring:
            if o not in mail and rng.random() < 0.5:
                mail[o] = 0
    elif large:
        mail = _bag(rng, ring, int(rng.integers(5, 16)), None, counts=(1, 5))
    else:  # rule2
        mail = _bag(rng, ring, int(rng.integers(2, 5)), here)
    return here, heading, mail, ring


def _keep_plan_next(group: str, args: tuple) -> bool:
    here, heading, mail, ring = args
    if group == "bad":
        return True
    d = explain_plan_next(here, heading, mail, ring)
    bag = {o: c for o, c in mail.items() if c > 0}
    if group == "rule1":
        return d.rule == 1
    if group == "rule2":
        return d.rule == 2 and here not in bag and len(bag) > 1
    if group == "rule3":
        return d.rule == 3
    if group == "rule4":
        return d.rule == 4
    if group == "wrap":
        return d.office != here and _crosses_end(here, d.office, d.heading, ring) \
            and len(set(steps(here, d.office, ring))) == 2
    if group == "here":
        return d.office == here and len(bag) > 1
    if group == "across":
        cw, ccw = steps(here, d.office, ring)
        return cw == ccw and d.office != here
    if group == "zero":
        with_zeros = {o: max(c, 1) for o, c in mail.items()}
        other = explain_plan_next(here, heading, with_zeros, ring)
        return (other.office, other.heading) != (d.office, d.heading)
    return True


# ---- plan_route ----------------------------------------------------------------------------
def _gen_plan_route(rng: np.random.Generator, group: str) -> tuple | None:
    if group == "bad":
        return _bad_planner_args(rng, _BAD_KINDS[int(rng.integers(0, len(_BAD_KINDS)))])
    large = group == "large"
    n = int(rng.integers(12, 31)) if large else int(rng.integers(4, 11))
    ring = random_ring(rng, n, shuffled=large or rng.random() < 0.25)
    here = int(rng.choice(ring))
    heading = _heading(rng)
    if group == "single":
        mail = _bag(rng, ring, 1, here)
    elif group == "here":
        mail = _bag(rng, ring, int(rng.integers(1, 4)), here)
        mail[here] = int(rng.integers(1, 3))
    elif group == "zero":
        mail = _bag(rng, ring, int(rng.integers(2, 5)), here)
        for o in ring:
            if o not in mail and rng.random() < 0.5:
                mail[o] = 0
    elif large:
        mail = _bag(rng, ring, int(rng.integers(5, 13)), None, counts=(1, 5))
    elif group == "ties":
        mail = _as_bag(rng, _tie_bag(rng, ring, here, same_count=rng.random() < 0.5))
        for o in _bag(rng, ring, 2, here):
            mail.setdefault(o, int(rng.integers(1, 3)))
    else:  # several
        mail = _bag(rng, ring, int(rng.integers(3, 7)), here)
    return here, heading, mail, ring


def _keep_plan_route(group: str, args: tuple) -> bool:
    here, heading, mail, ring = args
    if group == "bad":
        return True
    route = explain_route(here, heading, mail, ring)
    if group == "several":
        return len(route) >= 3
    if group == "ties":
        return any(d.rule in (3, 4) for d in route)
    if group == "here":
        return route[0].office == here and len(route) > 1
    if group == "zero":
        other = explain_route(here, heading, {o: max(c, 1) for o, c in mail.items()}, ring)
        return [(d.office, d.heading) for d in other] != [(d.office, d.heading) for d in route]
    return True


# ---- ring_distance -------------------------------------------------------------------------
def _gen_ring_distance(rng: np.random.Generator, group: str) -> tuple | None:
    large = group == "large"
    n = int(rng.integers(20, 61)) if large else int(rng.integers(1, 13))
    ring = random_ring(rng, n, shuffled=large or rng.random() < 0.3)
    i = int(rng.integers(0, n))
    here = ring[i]
    if group == "same":
        return here, here, ring
    if group == "bad":
        kind = int(rng.integers(0, 4))
        off = max(ring) + int(rng.integers(1, 50))
        if kind == 0:
            return here, off, ring
        if kind == 1:
            return off, here, ring
        if kind == 2:
            return here, here, ring + [ring[int(rng.integers(0, n))]]
        return here, here, []
    if n < 2:
        return None
    if group == "neighbours":
        return here, ring[(i + (1 if rng.random() < 0.5 else -1)) % n], ring
    if group == "wrap":
        j = int(rng.integers(0, n))
        return (ring[max(i, j)], ring[min(i, j)], ring) if rng.random() < 0.5 else \
            (ring[min(i, j)], ring[max(i, j)], ring)
    return here, ring[int(rng.integers(0, n))], ring


def _keep_ring_distance(group: str, args: tuple) -> bool:
    here, dest, ring = args
    if group == "wrap":
        return here != dest and len(ring) > 2
    return True


# ---- detect_openings ------------------------------------------------------------------------
def _as_container(rng, values: list, allow_array: bool = True):
    r = rng.random()
    if allow_array and r < 0.3:
        return np.array(values, dtype=np.int64)
    return list(values)


def _gen_detect(rng: np.random.Generator, group: str) -> tuple | None:
    threshold = int(rng.integers(80, 250))
    if group == "clean":
        trace = synthetic_trace(rng, int(rng.integers(1, 5)), float(rng.uniform(0.5, 3)))
        return _as_container(rng, trace), threshold, None
    if group == "noisy":
        trace = synthetic_trace(rng, int(rng.integers(1, 5)), float(rng.uniform(8, 30)),
                                bumps=rng.random() < 0.3)
        return _as_container(rng, trace), int(rng.integers(60, 200)), None
    if group == "drift":
        trace = synthetic_trace(rng, int(rng.integers(0, 3)), float(rng.uniform(1, 6)),
                                drift=True)
        return _as_container(rng, trace), threshold, None
    if group == "rearm_default":
        trace = synthetic_trace(rng, int(rng.integers(1, 4)), float(rng.uniform(1, 10)),
                                bumps=True, staircase=rng.random() < 0.5)
        return _as_container(rng, trace), threshold, None
    if group == "rearm_level":
        trace = synthetic_trace(rng, int(rng.integers(1, 4)), float(rng.uniform(1, 10)),
                                partial=True, bumps=rng.random() < 0.5)
        level = int(np.median(trace))
        rearm = int(rng.integers(threshold + 20, max(threshold + 21, level)))
        return _as_container(rng, trace), threshold, rearm
    if group == "bad":
        trace = synthetic_trace(rng, 1, 3.0)
        kind = int(rng.integers(0, 3))  # the parameters only: readings are the robot's
        if kind == 0:
            return trace, -int(rng.integers(1, 100)), None
        if kind == 1:
            return trace, float(rng.choice([math.nan, math.inf])), None
        return trace, threshold, float(rng.choice([math.inf, -math.inf, math.nan]))
    return _edge_case(rng, threshold)


def _edge_case(rng: np.random.Generator, threshold: int) -> tuple:
    kind = int(rng.integers(0, 10))
    hi = int(rng.integers(threshold + 100, 1000))
    lo = int(rng.integers(0, max(1, hi - threshold - 1)))
    if kind == 0:
        return [], threshold, None
    if kind == 1:
        return [hi], threshold, None
    if kind == 2:
        return [hi, lo], threshold, None  # a drop at index 1
    if kind == 3:
        return [hi] * int(rng.integers(2, 30)), threshold, None  # constant
    if kind == 4:  # a drop of exactly the threshold, then one of threshold + 1
        return [hi, hi - threshold, hi - threshold, hi, hi - threshold - 1], threshold, None
    if kind == 5:  # a drop at the very last sample
        return [hi] * int(rng.integers(3, 10)) + [lo], threshold, None
    if kind == 6:  # re-armed by a reading exactly at rearm, then a drop at once
        rearm = int(rng.integers(threshold + 10, hi))
        return [hi, 0, rearm, 0, rearm - 1, 0], threshold, rearm
    if kind == 7:  # threshold 0: any decrease counts (once armed again)
        return [int(x) for x in rng.integers(0, 1000, int(rng.integers(5, 20)))], 0, None
    if kind == 8:  # float readings as a tuple
        return tuple(float(x) + 0.5 for x in synthetic_trace(rng, 1, 2.0)), threshold, None
    return [hi, lo, hi, lo, hi, lo], threshold, None  # alternating


def _keep_detect(group: str, args: tuple) -> bool:
    readings, threshold, rearm = args
    if group in ("bad", "edges"):
        return True
    values = [float(x) for x in readings]
    expected = expected_for("detect_openings", args)
    if group == "clean":
        return len(expected) >= 1
    if group == "rearm_default":
        return expected != detect_no_rearm(values, threshold)
    if group == "rearm_level":
        return expected != expected_for("detect_openings", (readings, threshold, None))
    return True


# ---- pulses_to_mm --------------------------------------------------------------------------
POSITION_MAX = 2**23 - 2  # khepera.POSITION_TARGET_MAX (the grader's cases stay within it)

_BAD_PULSES = (True, False, "100", "", None, math.nan, math.inf, -math.inf, [100])


def _gen_pulses(rng: np.random.Generator, group: str) -> tuple | None:
    if group == "forward":
        return (int(rng.integers(1, 20001)),)
    if group == "backward":
        return (-int(rng.integers(1, 20001)),)
    if group == "zero":
        return ([0, 0.0, np.int64(0)][int(rng.integers(0, 3))],)
    if group == "large":
        return (int(rng.integers(100_000, POSITION_MAX + 1)) * (1 if rng.random() < 0.5 else -1),)
    if group == "types":
        kind = int(rng.integers(0, 4))
        count = int(rng.integers(-20000, 20001))
        if kind == 0:
            return (np.int64(count),)
        if kind == 1:
            return (np.int32(count),)
        if kind == 2:
            return (float(count) + float(rng.choice([0.25, 0.5, 0.75])),)
        return (np.float64(count) / 4,)
    value = _BAD_PULSES[int(rng.integers(0, len(_BAD_PULSES)))]
    return (copy.copy(value),)


def _keep_pulses(group: str, args: tuple) -> bool:
    (pulses,) = args
    if group == "bad":
        return True
    plain_int = type(pulses) is int
    if group == "forward":
        return plain_int and pulses > 0
    if group == "backward":
        return plain_int and pulses < 0
    if group == "zero":
        return pulses == 0
    if group == "large":
        return plain_int and 100_000 <= abs(pulses) <= POSITION_MAX
    return not plain_int


# ---- fit_distance_curve ----------------------------------------------------------------------
def _sweep(rng: np.random.Generator, n: int) -> tuple[list[int], list[float]]:
    """A simulated sweep: readings of a logistic IR step with noise, at distances 0..60 mm."""
    gain = float(rng.uniform(1200, 4000))
    d50, width = float(rng.uniform(18, 27)), float(rng.uniform(2.5, 4.5))
    gaps = np.sort(rng.uniform(0, 60, n))
    clean = gain / (1 + np.exp((gaps - d50) / width))
    noisy = clean + rng.normal(0, 4 + 0.02 * clean)
    readings = [int(x) for x in np.clip(np.round(noisy), 0, 1023)]
    return readings, [round(float(g), 2) for g in gaps]


def _usable(readings, distances) -> tuple[list, list]:
    pairs = [(r, d) for r, d in zip(readings, distances, strict=True) if 0 < r < 1023]
    return [r for r, _ in pairs], [d for _, d in pairs]


def _curve(rng: np.random.Generator, n: int) -> tuple[list[int], list[float]]:
    readings = sorted(int(x) for x in rng.choice(np.arange(5, 1020), size=n, replace=False))
    b = -float(rng.uniform(2, 8))
    a = -b * math.log(max(readings)) + float(rng.uniform(1, 20))
    return readings, [a + b * math.log(r) for r in readings]


def _gen_fit(rng: np.random.Generator, group: str) -> tuple | None:
    if group == "exact":
        return _curve(rng, int(rng.integers(3, 30)))
    if group == "noisy":
        return _usable(*_sweep(rng, int(rng.integers(20, 120))))
    if group == "ends":
        return _sweep(rng, int(rng.integers(10, 120)))
    if group == "two":
        readings, distances = _curve(rng, 2) if rng.random() < 0.5 else \
            _usable(*_sweep(rng, 8))
        return readings[:2], distances[:2]
    if group == "types":
        readings, distances = _usable(*_sweep(rng, int(rng.integers(10, 60))))
        kind = int(rng.integers(0, 4))
        if kind == 0:
            return tuple(readings), tuple(distances)
        if kind == 1:
            return np.array(readings, dtype=np.int64), np.array(distances)
        if kind == 2:  # means of two readings, whole-millimetre distances
            return [r + 0.5 for r in readings], [int(round(d)) for d in distances]
        return np.array(readings, dtype=float), [float(d) for d in distances]
    return _bad_fit(rng, int(rng.integers(0, 10)))


def _bad_fit(rng: np.random.Generator, kind: int) -> tuple:
    readings, distances = _usable(*_sweep(rng, 40))
    k = int(rng.integers(0, len(readings)))
    if kind == 0:
        return readings, distances[:-1]
    if kind == 1:
        readings[k] = -int(rng.integers(1, 50))
    elif kind == 2:
        readings[k] = 1023 + int(rng.integers(1, 500))
    elif kind == 3:
        readings[k] = math.nan
    elif kind == 4:
        readings[k] = str(readings[k])
    elif kind == 5:
        distances[k] = -float(rng.uniform(0.1, 10))
    elif kind == 6:
        distances[k] = float(rng.choice([math.inf, math.nan]))
    elif kind == 7:  # one usable pair, the rest 0 or 1023
        readings = [int(rng.choice([0, 1023])) for _ in readings]
        readings[k] = int(rng.integers(1, 1023))
    elif kind == 8:  # nothing at all
        return [], []
    else:
        readings = [readings[k]] * len(readings)
    return readings, distances


def _keep_fit(group: str, args: tuple) -> bool:
    readings, distances = args
    values = [float(r) for r in readings] if group != "bad" else []
    usable = [r for r in values if 0 < r < 1023]
    if group == "bad":
        return True
    if len(usable) < 2 or np.ptp(np.log(usable)) < 0.5:
        return False
    if group == "ends":
        return len(usable) < len(values)
    if group == "two":
        return len(values) == 2
    return len(usable) == len(values)


# ---- build_ring -------------------------------------------------------------------------------
def _lap(rng: np.random.Generator, ring: list[int], me: int, heading: str,
         corners: float = 0.5) -> list:
    """The places passed going ``heading`` from ``me`` round ``ring`` back to ``me``."""
    i, n = ring.index(me), len(ring)
    step = 1 if heading == "cw" else -1
    offices = [ring[(i + step * k) % n] for k in range(1, n + 1)]
    lap: list = []
    for office in offices:
        lap += ["corner"] * int(rng.binomial(2, corners / 2))
        lap.append(office)
    return lap


def _gen_build_ring(rng: np.random.Generator, group: str) -> tuple | None:
    if group == "bad":
        return _bad_lap(rng, int(rng.integers(0, 8)))
    large = group == "large"
    n = int(rng.integers(12, 41)) if large else (
        int(rng.integers(1, 3)) if group == "small" else int(rng.integers(3, 11)))
    ring = random_ring(rng, n, shuffled=large or group == "me" or rng.random() < 0.3)
    me = int(rng.choice(ring))
    heading = {"cw": "cw", "ccw": "ccw"}.get(group, _heading(rng))
    density = float(rng.choice([0.0, 0.5, 1.5])) if group == "corners" else 0.7
    return _lap(rng, ring, me, heading, density), heading


def _bad_lap(rng: np.random.Generator, kind: int) -> tuple:
    ring = random_ring(rng, int(rng.integers(3, 9)), shuffled=rng.random() < 0.3)
    heading = _heading(rng)
    lap = _lap(rng, ring, int(rng.choice(ring)), heading)
    k = int(rng.integers(0, len(lap) - 1)) if len(lap) > 1 else 0
    if kind == 0:
        return [], heading
    if kind == 1:
        return lap, str(rng.choice(["north", "CW", "clockwise", ""]))
    if kind == 2:
        lap[k] = bool(rng.random() < 0.5)
    elif kind == 3:
        lap[k] = float(ring[0])
    elif kind == 4:
        lap[k] = str(rng.choice([str(ring[0]), "door", "Corner", "A"]))
    elif kind == 5:
        lap.append("corner")
    elif kind == 6:
        lap.insert(k, lap[-1])  # the robot's office counted before the lap's end
    else:
        offices = [p for p in lap[:-1] if p != "corner"]
        lap.insert(int(rng.integers(0, len(lap))), int(rng.choice(offices)))
    return lap, heading


def _keep_build_ring(group: str, args: tuple) -> bool:
    lap, heading = args
    if group == "bad":
        return True
    offices = [p for p in lap if p != "corner"]
    if group in ("cw", "ccw"):
        return len(offices) >= 3
    if group == "me":
        ring = [offices[-1], *(offices[:-1] if heading == "cw" else offices[-2::-1])]
        return ring[0] != min(ring) and len(ring) >= 3
    if group == "corners":
        pattern = ["c" if p == "corner" else "o" for p in lap]
        alternating = pattern == ["c", "o"] * (len(lap) // 2)
        return len(offices) >= 3 and not alternating
    return True


# ---- next_step -------------------------------------------------------------------------------
_CORNER_NAMES = ("A", "B", "C", "D", "E", "F", "G", "H", "NE", "SW", "c1", "c2", "X7", "hall")


def _map_places(rng: np.random.Generator, n: int, shuffled: bool, corners: float = 0.6) -> list:
    names = iter(rng.permutation(np.array(_CORNER_NAMES + tuple(
        f"K{k}" for k in range(60)))).tolist())
    places: list[str] = []
    for office in random_ring(rng, n, shuffled):
        places.append(str(office))
        places += [next(names) for _ in range(int(rng.binomial(2, corners / 2)))]
    return places


def _gen_next_step(rng: np.random.Generator, group: str) -> tuple | None:
    if group == "bad":
        return _bad_step(rng, int(rng.integers(0, 12)))
    large = group == "large"
    n = int(rng.integers(12, 41)) if large else int(rng.integers(2, 9))
    places = _map_places(rng, n, shuffled=large or rng.random() < 0.3)
    offices = [p for p in places if p.isdigit()]
    heading = "ccw" if group == "ccw" else _heading(rng)
    if group == "here":
        target = int(rng.choice(offices))
        return places, str(target), heading, target
    me_i = int(rng.integers(0, len(places)))
    if group == "wrap":
        me_i = 0 if heading == "ccw" else len(places) - 1
    me = places[me_i]
    if group == "arrive":
        after = places[(me_i + (1 if heading == "cw" else -1)) % len(places)]
        if not after.isdigit():
            return None
        return places, me, heading, int(after)
    return places, me, heading, int(rng.choice([o for o in offices if o != me] or offices))


def _bad_step(rng: np.random.Generator, kind: int) -> tuple:
    places = _map_places(rng, int(rng.integers(2, 7)), rng.random() < 0.3)
    offices = [int(p) for p in places if p.isdigit()]
    corners = [p for p in places if not p.isdigit()]
    heading = _heading(rng)
    me, target = str(rng.choice(places)), int(rng.choice(offices))
    if kind == 0:
        return [], me, heading, target
    if kind == 1:
        return [int(p) if p.isdigit() else p for p in places], me, heading, target
    if kind == 2:
        return places + [""], me, heading, target
    if kind == 3:
        return places + [str(rng.choice(places))], me, heading, target
    if kind == 4:
        names = corners or ["A"]
        return names + ["Z"], names[0], heading, target
    if kind == 5:
        return places, str(max(offices) + int(rng.integers(1, 50))), heading, target
    if kind == 6:
        return places, int(rng.choice(offices)), heading, target
    if kind == 7:
        return places, me, str(rng.choice(["north", "CW", "clockwise", ""])), target
    if kind == 8:
        return places, me, heading, str(rng.choice(corners)) if corners else "A"
    if kind == 9:
        return places, me, heading, str(target)
    if kind == 10:
        return places, me, heading, max(offices) + int(rng.integers(1, 50))
    return places, me, heading, True


def _keep_next_step(group: str, args: tuple) -> bool:
    places, me, heading, target = args
    if group == "bad":
        return True
    i = places.index(me)
    after = places[(i + (1 if heading == "cw" else -1)) % len(places)]
    here = me == str(target)
    wraps = (heading == "cw" and i == len(places) - 1) or (heading == "ccw" and i == 0)
    if group == "pass":  # the wrap-around has a group of its own
        return not here and not wraps and after.isdigit() and after != str(target)
    if group == "turn":
        return not here and not wraps and not after.isdigit()
    if group == "arrive":
        return not here and not wraps and after == str(target)
    if group == "here":
        return here
    if group == "ccw":
        return not here and len(places) > 2 and heading == "ccw"
    if group == "wrap":
        return not here and len(places) > 2 and wraps
    return not here


_GENERATORS = {
    "plan_next": (_gen_plan_next, _keep_plan_next),
    "plan_route": (_gen_plan_route, _keep_plan_route),
    "ring_distance": (_gen_ring_distance, _keep_ring_distance),
    "detect_openings": (_gen_detect, _keep_detect),
    "pulses_to_mm": (_gen_pulses, _keep_pulses),
    "fit_distance_curve": (_gen_fit, _keep_fit),
    "build_ring": (_gen_build_ring, _keep_build_ring),
    "next_step": (_gen_next_step, _keep_next_step),
}


def fits_group(name: str, group: str, args: tuple) -> bool:
    """Whether ``args`` still exercise the rule or situation of test group ``group``."""
    try:
        return bool(_GENERATORS[name][1](group, args))
    except (ValueError, KeyError, IndexError, GraderError):
        return False


def generate_cases(name: str, seed: int | str, per_group: int) -> list[Case]:
    """``per_group`` random cases for each of the exercise's groups (deterministic in seed)."""
    ex = exercise(name)
    gen, keep = _GENERATORS[name]
    cases: list[Case] = []
    for gi, group in enumerate(ex.groups):
        rng = np.random.default_rng([seed_key(seed), list(EXERCISES).index(name), gi])
        made, tries = 0, 0
        while made < per_group:
            tries += 1
            if tries > 200 * per_group:
                raise GraderError(f"could not generate cases for {name}/{group.key}")
            args = gen(rng, group.key)
            if args is None or not keep(group.key, args):
                continue
            case = make_case(name, group.key, args, f"{group.key} #{made + 1}")
            if (group.key == "bad") != isinstance(case.expected, Raises):
                continue
            cases.append(case)
            made += 1
    return cases


@lru_cache(maxsize=16)
def _bank(name: str, seed: int | str, size: int) -> tuple[Case, ...]:
    per_group = math.ceil(size / len(exercise(name).groups))
    return tuple(generate_cases(name, seed, per_group))


def hidden_bank(name: str, seed: int | str = DEFAULT_SEED, size: int = BANK_SIZE) -> list[Case]:
    """The hidden bank of exercise ``name`` for ``seed`` (about ``size`` cases).

    The same seed always gives the same bank; the course's secret seed gives one the
    students have never seen.

    Example:
        >>> bank = hidden_bank("ring_distance", seed=4711, size=10)
        >>> len(bank), bank == hidden_bank("ring_distance", seed=4711, size=10)
        (10, True)
        >>> bank[0].args == hidden_bank("ring_distance", seed=4712, size=10)[0].args
        False
    """
    return list(_bank(name, seed, size))


# ---- visible, named cases -------------------------------------------------------------------
RING4 = [101, 102, 103, 104]
BARD_PLACES = ["101", "A", "102", "B", "103", "C", "104", "D"]

_NAMED: dict[str, list[tuple[str, str, tuple]]] = {
    "plan_next": [
        ("rule1", "one message, for 101, from 103", (103, "cw", {101: 1}, RING4)),
        ("rule2", "102 is nearer than 101", (103, "cw", {102: 1, 101: 1}, RING4)),
        ("rule3", "from 103: 102 and 104 equally near, 102 has more",
         (103, "cw", {102: 2, 104: 1}, RING4)),
        ("rule4", "the paper's tie: 102 and 104 from 103, heading cw",
         (103, "cw", {102: 1, 104: 1}, RING4)),
        ("rule4", "the same tie, heading ccw", (103, "ccw", {102: 1, 104: 1}, RING4)),
        ("wrap", "from 104 the next clockwise office is 101", (104, "ccw", {101: 2, 102: 1},
                                                                 RING4)),
        ("here", "mail for the robot's own office first", (102, "ccw", {102: 1, 103: 3}, RING4)),
        ("across", "straight across: keep the heading", (101, "ccw", {103: 2}, RING4)),
        ("zero", "a count of 0 is no mail", (101, "cw", {102: 0, 104: 1, 103: 1}, RING4)),
        ("large", "a shuffled ring", (7, "cw", Counter({3: 1, 9: 2, 12: 1}), [12, 7, 3, 9, 5])),
        ("bad", "office 105 is not on the ring", (101, "cw", {105: 1}, RING4)),
        ("bad", "heading 'north'", (101, "north", {102: 1}, RING4)),
        ("bad", "a negative count", (101, "cw", {102: -1}, RING4)),
        ("bad", "no message at all", (101, "cw", {102: 0}, RING4)),
        ("bad", "a ring with office 102 twice", (101, "cw", {102: 1}, [101, 102, 102])),
    ],
    "plan_route": [
        ("single", "one office, three messages", (101, "cw", {103: 3}, RING4)),
        ("several", "the docstring's bag", (101, "cw", {102: 1, 104: 2, 103: 1}, RING4)),
        ("ties", "a tie at the start", (103, "cw", {102: 1, 104: 1}, RING4)),
        ("here", "the starting office first", (101, "ccw", {101: 1, 103: 1}, RING4)),
        ("zero", "zero counts are skipped", (101, "cw", {102: 0, 103: 1, 104: 0}, RING4)),
        ("bad", "no message at all", (101, "cw", {}, RING4)),
    ],
    "ring_distance": [
        ("same", "an office to itself", (103, 103, RING4)),
        ("neighbours", "103 to 104", (103, 104, RING4)),
        ("wrap", "the paper's example: 103 to 102", (103, 102, RING4)),
        ("wrap", "104 to 101 wraps round", (104, 101, RING4)),
        ("large", "a shuffled ring", (9, 12, [12, 7, 3, 9, 5])),
        ("bad", "105 is not on the ring", (101, 105, RING4)),
        ("bad", "an empty ring", (101, 101, [])),
    ],
    "detect_openings": [
        ("clean", "a door", ([400, 410, 395, 40, 0, 5, 380, 390], 100, None)),
        ("drift", "slow drift", ([300, 290, 280, 270, 260, 250], 50, None)),
        ("rearm_default", "re-armed by the wall coming back",
         ([300, 100, 300, 100], 50, None)),
        ("rearm_default", "a reflection bump inside an opening",
         ([500, 20, 160, 10, 500], 100, None)),
        ("rearm_level", "never re-armed below rearm", ([300, 100, 300, 100], 50, 400)),
        ("edges", "no readings", ([], 100, None)),
        ("edges", "a drop of exactly the threshold", ([500, 400, 400], 100, None)),
        ("bad", "a negative threshold", ([500, 400], -1, None)),
        ("bad", "a threshold that is not a number", ([500, 400], math.nan, None)),
        ("bad", "an infinite rearm", ([500, 400], 100, math.inf)),
    ],
    "pulses_to_mm": [
        ("forward", "1000 pulses", (1000,)),
        ("forward", "one pulse", (1,)),
        ("backward", "25 pulses backwards", (-25,)),
        ("zero", "no pulses", (0,)),
        ("large", "the end of the position range", (8388606,)),
        ("types", "a numpy integer", (np.int64(125),)),
        ("types", "a float (a mean of two counts)", (12.5,)),
        ("bad", "a bool", (True,)),
        ("bad", "a string", ("100",)),
        ("bad", "nan", (math.nan,)),
    ],
    "fit_distance_curve": [
        ("exact", "two points per e-fold, 4 mm apart",
         ([1000, 100, 10], [10.0, 10.0 + 4 * math.log(10), 10.0 + 8 * math.log(10)])),
        ("noisy", "a short sweep", ([800, 400, 200, 100], [20.0, 22.5, 25.0, 27.5])),
        ("ends", "saturated and empty readings left out",
         ([1023, 1023, 800, 400, 200, 100, 0, 0], [5.0, 10.0, 20.0, 22.5, 25.0, 27.5, 40.0,
                                                   50.0])),
        ("two", "the line through two points", ([500, 50], [20.0, 30.0])),
        ("types", "tuples", ((600, 300, 150), (21.0, 23.0, 25.5))),
        ("types", "numpy arrays", (np.array([900, 90, 9]), np.array([12.0, 20.0, 29.0]))),
        ("bad", "different lengths", ([800, 400, 200], [20.0, 22.5])),
        ("bad", "a reading above 1023", ([800, 2000], [20.0, 10.0])),
        ("bad", "a negative distance", ([800, 400], [20.0, -1.0])),
        ("bad", "only one pair left", ([1023, 500, 0], [5.0, 20.0, 50.0])),
        ("bad", "all readings equal", ([300, 300, 300], [20.0, 21.0, 22.0])),
    ],
    "build_ring": [
        ("cw", "the BARD suite from 101, clockwise",
         (["corner", 102, "corner", 103, "corner", 104, "corner", 101], "cw")),
        ("ccw", "the BARD suite from 103, counter-clockwise",
         (["corner", 102, "corner", 101, "corner", 104, "corner", 103], "ccw")),
        ("me", "the lap ends at 7", ([3, 9, "corner", 5, 12, 7], "cw")),
        ("corners", "two corners in a row, none elsewhere",
         ([102, "corner", "corner", 103, 104, 101], "cw")),
        ("corners", "no corners at all", ([104, 103, 102, 101], "ccw")),
        ("small", "one office", (["corner", "corner", 101], "cw")),
        ("small", "two offices, counter-clockwise", ([202, "corner", 201], "ccw")),
        ("bad", "an empty lap", ([], "cw")),
        ("bad", "office 102 as a string", (["corner", "102", 101], "cw")),
        ("bad", "the lap ends at a corner", ([102, 101, "corner"], "cw")),
        ("bad", "office 102 counted twice", ([102, "corner", 102, 101], "cw")),
        ("bad", "heading 'north'", ([102, 101], "north")),
    ],
    "next_step": [
        ("turn", "from 103 clockwise: corner C",
         (BARD_PLACES, "103", "cw", 101)),
        ("pass", "from C clockwise, going to 101: pass 104",
         (BARD_PLACES, "C", "cw", 101)),
        ("arrive", "from C clockwise, going to 104: deliver",
         (BARD_PLACES, "C", "cw", 104)),
        ("here", "already at 102", (BARD_PLACES, "102", "ccw", 102)),
        ("ccw", "from 103 counter-clockwise: corner B", (BARD_PLACES, "103", "ccw", 101)),
        ("wrap", "from D clockwise comes 101", (BARD_PLACES, "D", "cw", 101)),
        ("wrap", "from 101 counter-clockwise comes D", (BARD_PLACES, "101", "ccw", 103)),
        ("large", "no corners, shuffled", (["7", "3", "12", "9"], "12", "cw", 7)),
        ("bad", "me is not on the map", (BARD_PLACES, "105", "cw", 101)),
        ("bad", "target is a corner", (BARD_PLACES, "101", "cw", "A")),
        ("bad", "target as a string", (BARD_PLACES, "101", "cw", "102")),
        ("bad", "heading 'north'", (BARD_PLACES, "101", "north", 102)),
        ("bad", "place A twice", (BARD_PLACES + ["A"], "101", "cw", 102)),
    ],
}


def named_cases(name: str) -> list[Case]:
    """The hand-written, named visible cases of exercise ``name``."""
    exercise(name)
    return [make_case(name, group, args, label) for group, label, args in _NAMED[name]]


def visible_cases(name: str, per_group: int = 3) -> list[Case]:
    """The visible cases: the named ones, then randomised ones from the visible seed.

    Example:
        >>> case = visible_cases("ring_distance")[0]
        >>> case.name, case.args, case.expected
        ('an office to itself', (103, 103, [101, 102, 103, 104]), (0, 0))
    """
    return named_cases(name) + generate_cases(name, VISIBLE_SEED, per_group)
