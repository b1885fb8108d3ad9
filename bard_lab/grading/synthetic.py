"""Noisy synthetic side-sensor traces for the detector's test bank (numpy only, no simulator).

A trace is a sequence of segments: a wall beside the robot (a steady reading with noise), a
slow drift away from it (the reading falls a little at each step), and openings (a door is
short, a corner long) where the reading collapses within a step or two, perhaps with a
reflection bump inside, then comes back. Readings are ints 0..``SENSOR_MAX`` (1023, from
:mod:`bard_lab.khepera`), like the Khepera's.

Example:
    >>> import numpy as np
    >>> trace = synthetic_trace(np.random.default_rng(0), openings=2, noise=5.0)
    >>> len(trace) > 50 and min(trace) >= 0 and max(trace) <= SENSOR_MAX
    True
"""

from __future__ import annotations

import numpy as np

from ..khepera import SENSOR_MAX


def _wall(rng: np.random.Generator, level: float, n: int, noise: float) -> list[float]:
    return list(level + rng.normal(0.0, noise, n))


def synthetic_trace(
    rng: np.random.Generator,
    openings: int = 2,
    noise: float = 5.0,
    drift: bool = False,
    bumps: bool = False,
    partial: bool = False,
    staircase: bool = False,
) -> list[int]:
    """One trace (ints 0..SENSOR_MAX).

    ``openings``: how many doors/corners; ``noise``: standard deviation (counts) on walls;
    ``drift``: add slow drifts away from the wall; ``bumps``: reflection bumps inside openings;
    ``partial``: openings whose reading comes back only part way before falling again;
    ``staircase``: drops spread over two large steps.
    """
    level = float(rng.uniform(350, 900))
    values = _wall(rng, level, int(rng.integers(8, 30)), noise)
    for _ in range(openings):
        if drift and rng.random() < 0.7:
            n = int(rng.integers(15, 50))
            per_step = float(rng.uniform(1.0, 6.0))
            start = values[-1]
            values += [start - per_step * k + rng.normal(0, noise / 3) for k in range(1, n)]
            values += list(np.linspace(values[-1], level, int(rng.integers(3, 10))))
        low = float(rng.uniform(0, 60))
        if staircase:
            values.append((values[-1] + low) / 2 + rng.normal(0, 5))
        length = int(rng.integers(4, 12) if rng.random() < 0.6 else rng.integers(20, 50))
        inside = list(low + np.abs(rng.normal(0, 4, length)))
        if bumps and length > 5:
            at = int(rng.integers(1, length - 3))
            height = float(rng.uniform(120, 350))
            inside[at] += height
            inside[at + 1] += height * float(rng.uniform(0, 0.6))
        if partial:
            back = float(rng.uniform(0.3, 0.8)) * level
            inside += [back] * int(rng.integers(1, 4)) + list(low + np.abs(rng.normal(0, 4, 4)))
        values += inside
        rise = int(rng.integers(1, 4))
        values += list(np.linspace(values[-1], level, rise + 1)[1:])
        values += _wall(rng, level, int(rng.integers(8, 40)), noise)
    if drift:
        n = int(rng.integers(20, 60))
        per_step = float(rng.uniform(1.0, 5.0))
        start = values[-1]
        values += [start - per_step * k + rng.normal(0, noise / 3) for k in range(1, n)]
    out = np.clip(np.rint(values), 0, SENSOR_MAX).astype(int)
    return [int(x) for x in out]
