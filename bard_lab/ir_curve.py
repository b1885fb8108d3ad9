"""Distance from an IR reading: the curve ``distance_mm = a_mm + b_mm * ln(reading)``.

A Khepera's proximity reading falls off steeply and smoothly with the gap to a wall (the
simulator's model, :mod:`bard_lab.sim.ir`, is a logistic step ``gain / (1 + exp((d - d50) /
width))``). Where the reading is well below its maximum that step is, to a very good
approximation, ``ln(reading) = ln(gain) - (d - d50) / width``: the gap is a straight line in
the logarithm of the reading. :func:`fit_distance_curve` fits that line to logged pairs by
ordinary least squares (closed form); :func:`distance_from_reading` uses it.

Readings of 0 (nothing in view) and 1023 (saturated) say nothing about the distance, so the
fit leaves them out.

Example:
    >>> a_mm, b_mm = fit_distance_curve([800, 400, 200, 100], [20.0, 22.5, 25.0, 27.5])
    >>> round(a_mm, 2), round(b_mm, 3)
    (44.11, -3.607)
    >>> round(distance_from_reading(300, a_mm, b_mm), 1)
    23.5
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from numbers import Real

from .khepera import SENSOR_MAX as MAX_READING


def _value(x: object, what: str) -> float:
    if isinstance(x, bool) or not isinstance(x, Real):
        raise ValueError(f"{what} must be a number, got {x!r} ({type(x).__name__})")
    value = float(x)
    if not math.isfinite(value):
        raise ValueError(f"{what} must be finite, got {x!r}")
    return value


def fit_distance_curve(
    readings: Sequence[float], distances_mm: Sequence[float]
) -> tuple[float, float]:
    """Fit ``distance_mm = a_mm + b_mm * ln(reading)`` to logged pairs; return ``(a_mm, b_mm)``.

    ``readings[k]`` was read at distance ``distances_mm[k]`` (lists, tuples or numpy arrays).
    Pairs whose reading is 0 or 1023 are left out; the rest are fitted by ordinary least
    squares in ``x = ln(reading)``: ``b_mm = sum((x - mean x) * (d - mean d)) / sum((x -
    mean x) ** 2)`` and ``a_mm = mean d - b_mm * mean x``.

    ValueError, naming the problem, when the two have different lengths, a reading is not a
    number in 0..1023, a distance is not a finite number >= 0, fewer than two pairs are
    left, or all the readings left are equal (no slope to fit).

    Example:
        >>> fit_distance_curve([0, 1023, 100, 1000], [60.0, 5.0, 30.0, 10.0])[1] < 0
        True
    """
    readings, distances_mm = list(readings), list(distances_mm)
    if len(readings) != len(distances_mm):
        raise ValueError(f"readings has {len(readings)} values but distances_mm has "
                         f"{len(distances_mm)}: they must pair up")
    xs, ds, used = [], [], set()
    for k, (r, d) in enumerate(zip(readings, distances_mm, strict=True)):
        reading = _value(r, f"readings[{k}]")
        if not 0 <= reading <= MAX_READING:
            raise ValueError(f"readings[{k}] = {r!r} is outside 0..{MAX_READING}")
        distance = _value(d, f"distances_mm[{k}]")
        if distance < 0:
            raise ValueError(f"distances_mm[{k}] = {d!r} is negative")
        if 0 < reading < MAX_READING:
            xs.append(math.log(reading))
            ds.append(distance)
            used.add(reading)
    if len(xs) < 2:
        raise ValueError(f"only {len(xs)} pair(s) with a reading strictly between 0 and "
                         f"{MAX_READING}: the fit needs at least 2")
    # equal readings are checked as readings: the spread of their logarithms may come out a
    # rounding error above 0 (Python 3.12's sum() rounds differently from 3.11's)
    if len(used) == 1:
        raise ValueError("all the readings used are equal: there is no slope to fit")
    mx, md = sum(xs) / len(xs), sum(ds) / len(ds)
    sxx = sum((x - mx) ** 2 for x in xs)
    b_mm = sum((x - mx) * (d - md) for x, d in zip(xs, ds, strict=True)) / sxx
    return md - b_mm * mx, b_mm


def distance_from_reading(reading: float, a_mm: float, b_mm: float) -> float:
    """The distance (mm) the fitted curve gives for a reading in 1..1022.

    Example: ``distance_from_reading(100, 50.0, -5.0)`` is ``50 - 5 ln 100``, about 26.97.
    """
    value = _value(reading, "reading")
    if not 0 < value < MAX_READING:
        raise ValueError(f"reading {reading!r} is outside 1..{MAX_READING - 1}: the curve "
                         f"holds only between nothing in view and saturation")
    return _value(a_mm, "a_mm") + _value(b_mm, "b_mm") * math.log(value)
