"""The opening detector: how the robot tells a door or a corner from drift.

McClarigan & Harlan, BARD (2000), noticed that when the robot passes a door or the end of a
wall, its side sensor's reading collapses within a step or two, while drifting away from the
wall only lowers it a little at each step. So the robot compares each side reading with the
previous one: a drop larger than a threshold means an opening. This module makes that rule exact.

The definition (the array form :func:`detect_openings` and the streaming form
:class:`OpeningDetector` implement exactly this, and are tested to agree):

- The detector starts *armed*. At each sample ``i >= 1``:

  - if it is armed and ``readings[i-1] - readings[i] > threshold``, an opening starts at ``i``
    (``i`` is reported) and the detector disarms;
  - if it is disarmed and ``readings[i] >= rearm``, it re-arms (that sample cannot itself be a
    detection; the next one can).

- ``rearm`` defaults to ``threshold``: the side wall must come back into view before another
  opening can be reported, so one door or corner gives one detection.

Scoring: the detector is scored on the readings of the robot *driving*. A turn on the spot
between two samples (the wheels moved in opposite directions: the robot spun, say at a corner)
ends one *stretch* of readings and starts the next: the reading before a spin and the one after
it face different walls, so their difference says nothing about an opening. The detector is run
afresh (armed, no previous reading) on each stretch (:func:`stretch_starts`,
:func:`detect_in_stretches`), as the robot's wall follower starts a new detector on each wall.
A detection is *right* when it lies within ``tolerance_mm`` of travel of the start of
a true opening (a door or a corner), each true opening matching at most one detection.
Detections elsewhere (drift, noise) are false positives; unmatched true openings are misses.
A score with nothing to count is undefined and is ``None`` (not a number): precision with no
detections, recall with no true openings, F1 with neither (see :class:`OpeningScore`).

Example:
    >>> detect_openings([400, 410, 395, 40, 0, 5, 380, 390, 20], threshold=100)
    [3, 8]
    >>> det = OpeningDetector(threshold=100)
    >>> [i for i, r in enumerate([400, 410, 395, 40, 0, 5, 380, 390, 20]) if det.update(r)]
    [3, 8]
    >>> score_openings([102.0, 530.0], truth=[100.0, 300.0], tolerance_mm=20)
    OpeningScore(precision=0.5, recall=0.5, f1=0.5)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from numbers import Real
from typing import NamedTuple

from . import khepera

__all__ = [
    "LabelledRun",
    "MatchResult",
    "OpeningDetector",
    "OpeningScore",
    "SweepRow",
    "best_threshold",
    "detect_in_stretches",
    "detect_openings",
    "format_score",
    "match_openings",
    "opening_starts",
    "score_openings",
    "stretch_starts",
    "sweep_thresholds",
    "travel_mm",
]


# ---- input checks -------------------------------------------------------------------------
def _number(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def _threshold(threshold: object) -> float:
    value = _number("threshold", threshold)
    if value < 0:
        raise ValueError(f"threshold is a drop in counts and must be >= 0, got {value:g}")
    return value


def _readings(readings: Iterable[object], name: str = "readings") -> list[float]:
    if isinstance(readings, (str, bytes)):
        raise TypeError(f"{name} must be a sequence of numbers, got a {type(readings).__name__}")
    try:
        values = list(readings)
    except TypeError:
        raise TypeError(
            f"{name} must be a sequence of numbers, got {type(readings).__name__}"
        ) from None
    return [_number(f"{name}[{i}]", v) for i, v in enumerate(values)]


# ---- the detector, two forms ----------------------------------------------------------------
class OpeningDetector:
    """The streaming opening detector: feed it one side reading per control step.

    ``update(reading)`` returns True exactly when an opening starts at that sample; the
    definition is the module's (see the module docstring), so on the same readings it reports
    the same indices as :func:`detect_openings`.

    Attributes: ``threshold`` and ``rearm`` (counts), ``armed``, ``index`` (index of the last
    sample fed, -1 before the first), ``previous`` (the last reading), ``detections`` (indices).

    Example:
        >>> det = OpeningDetector(threshold=150, rearm=200)
        >>> [det.update(r) for r in (500, 480, 100, 150, 250, 60)]
        [False, False, True, False, False, True]
        >>> det.detections
        [2, 5]
    """

    def __init__(self, threshold: float, rearm: float | None = None) -> None:
        self.threshold = _threshold(threshold)
        self.rearm = self.threshold if rearm is None else _number("rearm", rearm)
        self.reset()

    def reset(self) -> None:
        """Forget every sample: armed again, no previous reading, no detections."""
        self.armed = True
        self.index = -1
        self.previous: float | None = None
        self.detections: list[int] = []

    def update(self, reading: float) -> bool:
        """Feed the next reading (counts); True if an opening starts at this sample."""
        value = _number("reading", reading)
        self.index += 1
        found = False
        if self.previous is not None:
            if self.armed:
                if self.previous - value > self.threshold:
                    found = True
                    self.armed = False
                    self.detections.append(self.index)
            elif value >= self.rearm:
                self.armed = True
        self.previous = value
        return found

    def __repr__(self) -> str:
        return (
            f"OpeningDetector(threshold={self.threshold:g}, rearm={self.rearm:g}, "
            f"armed={self.armed}, samples={self.index + 1}, detections={self.detections})"
        )


def detect_openings(
    readings: Sequence[float], threshold: float, rearm: float | None = None
) -> list[int]:
    """Indices at which an opening starts in one side sensor's readings (time order).

    ``threshold`` and ``rearm`` are in sensor counts; see the module docstring for the exact
    rule. Raises TypeError for a value that is not a number (or readings that are not a
    sequence) and ValueError for a NaN or infinite value or a negative threshold, naming it.

    Example:
        >>> detect_openings([300, 290, 280, 270], threshold=50)   # slow drift: nothing
        []
        >>> detect_openings([300, 100, 300, 100], threshold=50)
        [1, 3]
        >>> detect_openings([300, 100, 300, 100], threshold=50, rearm=400)  # never re-armed
        [1]
    """
    limit = _threshold(threshold)
    again = limit if rearm is None else _number("rearm", rearm)
    values = _readings(readings)
    found: list[int] = []
    armed = True
    for i in range(1, len(values)):
        if armed:
            if values[i - 1] - values[i] > limit:
                found.append(i)
                armed = False
        elif values[i] >= again:
            armed = True
    return found


# ---- stretches: the readings between turns on the spot -------------------------------------
def stretch_starts(wheel_counts: Iterable[tuple[int, int]]) -> list[int]:
    """Sample indices that start a new stretch: those reached by a turn on the spot.

    Between samples ``i - 1`` and ``i`` the robot turned on the spot when its two wheels moved
    in opposite directions (it turned more than it drove: a spin at a corner, a search turn),
    from the encoder counts (left, right) at each sample. A wall follower's wheels both run
    forward, so following, crossing a door or creeping up to a wall never starts a stretch.

    Example:
        >>> stretch_starts([(0, 0), (100, 110), (-420, 630), (-320, 730)])
        [2]
    """
    out: list[int] = []
    prev: tuple[float, float] | None = None
    for i, pair in enumerate(wheel_counts):
        try:
            left, right = pair
        except (TypeError, ValueError):
            raise ValueError(
                f"wheel_counts[{i}] must be a (left, right) pair, got {pair!r}"
            ) from None
        now = (_number(f"wheel_counts[{i}][0]", left), _number(f"wheel_counts[{i}][1]", right))
        if prev is not None and (now[0] - prev[0]) * (now[1] - prev[1]) < 0:
            out.append(i)
        prev = now
    return out


def detect_in_stretches(
    readings: Sequence[float],
    threshold: float,
    rearm: float | None = None,
    starts: Iterable[int] = (),
    detector: Callable[..., Iterable[int]] | None = None,
) -> list[int]:
    """The detector run afresh on each stretch of ``readings``; indices into the whole run.

    ``starts``: sample indices where a new stretch begins (:func:`stretch_starts`); the
    detector (default :func:`detect_openings`; any function ``(readings, threshold)`` or
    ``(readings, threshold, rearm)`` returning indices) sees each stretch as a run of its
    own, so it is armed at its start and its first sample cannot be a detection. With no
    ``starts`` this is the detector on the whole run.

    Example:
        >>> detect_in_stretches([900, 880, 300, 290], 250)        # one stretch
        [2]
        >>> detect_in_stretches([900, 880, 300, 290], 250, starts=[2])  # spun before sample 2
        []
    """
    values = _readings(readings)
    run = detect_openings if detector is None else detector
    cuts = sorted({int(k) for k in starts})
    for k in cuts:
        if not 0 <= k <= len(values):
            raise ValueError(f"stretch start {k} is not a sample index (0..{len(values)})")
    bounds = [0, *[k for k in cuts if k > 0], len(values)]
    found: list[int] = []
    for lo, hi in zip(bounds, bounds[1:], strict=False):
        if hi <= lo:
            continue
        part = values[lo:hi]
        hits = run(part, threshold) if rearm is None else run(part, threshold, rearm)
        found.extend(lo + int(i) for i in hits)
    return found


# ---- turning a run into positions ----------------------------------------------------------
def travel_mm(wheel_counts: Iterable[tuple[int, int]]) -> list[float]:
    """Distance travelled (mm) at each sample, from encoder counts (left, right) per sample.

    The distance grows by the mean of the two wheels' absolute count changes, times
    ``khepera.MM_PER_PULSE``; it starts at 0 at the first sample. (A spin on the spot counts
    as travel too; that is what the wheels did.)

    Example:
        >>> travel_mm([(0, 0), (100, 100), (150, 250)])
        [0.0, 8.0, 16.0]
    """
    out: list[float] = []
    prev: tuple[int, int] | None = None
    total = 0.0
    for i, pair in enumerate(wheel_counts):
        try:
            left, right = pair
        except (TypeError, ValueError):
            raise ValueError(
                f"wheel_counts[{i}] must be a (left, right) pair, got {pair!r}"
            ) from None
        left = _number(f"wheel_counts[{i}][0]", left)
        right = _number(f"wheel_counts[{i}][1]", right)
        if prev is not None:
            total += (abs(left - prev[0]) + abs(right - prev[1])) / 2 * khepera.MM_PER_PULSE
        out.append(total)
        prev = (left, right)
    return out


def opening_starts(
    labels: Sequence[str], merge_samples: int = 3, skip_initial: bool = False
) -> list[int]:
    """Sample indices where a true opening starts, from the simulator's ground-truth labels.

    ``labels`` is one side's truth per sample (``SimRobot.truth().right`` or ``.left``):
    ``"wall"``, ``"door:101"``, ``"corner:A"`` or ``"none"``. An opening starts where a run
    of ``door:``/``corner:`` labels begins. A run that repeats the previous place's label after a
    break of at most ``merge_samples`` samples is the same opening (a flicker at its edge), not
    a new one; ``"none"`` samples do not count in the break (the robot still beside the corner
    it has just turned, out of range of everything, has not met a new place). ``"none"`` is
    not an opening itself.
    With ``skip_initial``, an opening already beside the robot at the first sample (the door
    a recording starts at) is left out: it did not start within the recording.

    Example:
        >>> opening_starts(["wall", "wall", "door:101", "door:101", "wall", "corner:A"])
        [2, 5]
        >>> opening_starts(["wall", "door:101", "wall", "door:101", "wall"], merge_samples=1)
        [1]
        >>> opening_starts(["door:101", "wall", "corner:A"], skip_initial=True)
        [2]
        >>> opening_starts(["wall", "corner:A", "none", "none", "none", "none", "corner:A"])
        [1]
    """
    if isinstance(merge_samples, bool) or not isinstance(merge_samples, int) or merge_samples < 0:
        raise ValueError(f"merge_samples must be an int >= 0, got {merge_samples!r}")
    starts: list[int] = []
    last_label: str | None = None
    gap = 10**9  # samples since the last place label, not counting "none"
    prev: str | None = None
    for i, label in enumerate(labels):
        if not isinstance(label, str):
            raise TypeError(f"labels[{i}] must be a string, got {label!r}")
        is_place = label.startswith(("door:", "corner:"))
        if is_place and label != prev:
            if not (label == last_label and gap <= merge_samples):
                starts.append(i)
            last_label = label
        if is_place:
            gap = 0
        elif label != "none":
            gap += 1
        prev = label
    if skip_initial and starts and starts[0] == 0:
        starts = starts[1:]
    return starts


# ---- scoring ---------------------------------------------------------------------------------
class OpeningScore(NamedTuple):
    """Precision, recall and F1 of a set of detections (each 0..1, or None if undefined).

    - ``precision`` = right / detections: None when nothing was detected;
    - ``recall`` = right / true openings: None when there were no true openings;
    - ``f1``, their harmonic mean: 0.0 when either is 0 (a detection with no opening to
      find, or an opening and no detection), None only with no detections and no openings.

    None, not ``nan``: an undefined score must not be averaged or compared as if it were a
    number (``nan`` would pass silently through ``max`` and sums); show it as "–".

    Example:
        >>> _score(tp=0, fp=0, fn=0)
        OpeningScore(precision=None, recall=None, f1=None)
        >>> _score(tp=0, fp=2, fn=0)
        OpeningScore(precision=0.0, recall=None, f1=0.0)
    """

    precision: float | None
    recall: float | None
    f1: float | None


@dataclass(frozen=True)
class MatchResult:
    """Which detections matched which true openings (positions in mm of travel).

    ``matches``: (detection, truth) pairs; ``false_positives``: detections matching nothing;
    ``missed``: true openings no detection matched.
    """

    matches: list[tuple[float, float]]
    false_positives: list[float]
    missed: list[float]

    @property
    def score(self) -> OpeningScore:
        """Precision, recall and F1 (:class:`OpeningScore`; None where undefined)."""
        return _score(len(self.matches), len(self.false_positives), len(self.missed))


def _score(tp: int, fp: int, fn: int) -> OpeningScore:
    precision = tp / (tp + fp) if tp + fp else None
    recall = tp / (tp + fn) if tp + fn else None
    if precision is not None and recall is not None:
        f1: float | None = (2 * precision * recall / (precision + recall)
                            if precision + recall else 0.0)
    elif precision is None and recall is None:
        f1 = None  # nothing detected and nothing to detect
    else:
        f1 = 0.0  # the defined one is 0 (no right detection): F1 = 2tp / (2tp + fp + fn) = 0
    return OpeningScore(precision, recall, f1)


def format_score(value: float | None, digits: int = 3) -> str:
    """A score for display: ``digits`` decimals, or "–" when it is undefined (None).

    Example:
        >>> format_score(0.5), format_score(None), format_score(2 / 3, 2)
        ('0.500', '–', '0.67')
    """
    return "–" if value is None else f"{value:.{digits}f}"


def _positions(
    name: str, values: Iterable[float], distance_mm: Sequence[float] | None
) -> list[float]:
    if distance_mm is None:
        return sorted(_readings(values, name))
    out = []
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, int) and not hasattr(v, "__index__"):
            raise TypeError(f"{name}[{i}] must be a sample index (int) when distance_mm is given")
        k = int(v)  # type: ignore[arg-type]
        if not 0 <= k < len(distance_mm):
            raise ValueError(
                f"{name}[{i}] = {k} is not a sample index of distance_mm "
                f"(0..{len(distance_mm) - 1})"
            )
        out.append(_number(f"distance_mm[{k}]", distance_mm[k]))
    return sorted(out)


def match_openings(
    detected: Iterable[float],
    truth: Iterable[float],
    tolerance_mm: float,
    distance_mm: Sequence[float] | None = None,
) -> MatchResult:
    """Match detections to true openings one to one, within ``tolerance_mm`` of travel.

    Without ``distance_mm``, ``detected`` and ``truth`` are positions along the run in mm of
    travel (e.g. from :func:`travel_mm`). With ``distance_mm`` (the distance travelled at each
    sample), they are sample indices, converted through it. The matching is the largest
    possible: detections are taken in order, each matched to the earliest unmatched true
    opening within the tolerance.

    Example:
        >>> m = match_openings([5, 12], truth=[10], tolerance_mm=8)
        >>> m.matches, m.false_positives, m.missed
        ([(5.0, 10.0)], [12.0], [])
    """
    tol = _number("tolerance_mm", tolerance_mm)
    if tol < 0:
        raise ValueError(f"tolerance_mm must be >= 0, got {tol:g}")
    if distance_mm is not None:
        distance_mm = _readings(distance_mm, "distance_mm")
    dets = _positions("detected", detected, distance_mm)
    truths = _positions("truth", truth, distance_mm)
    used = [False] * len(truths)
    matches: list[tuple[float, float]] = []
    false_pos: list[float] = []
    first = 0  # truths before this index are too far behind every later detection
    for d in dets:
        while first < len(truths) and truths[first] < d - tol:
            first += 1
        j = first
        while j < len(truths) and (used[j] or truths[j] < d - tol):
            j += 1
        if j < len(truths) and truths[j] <= d + tol:
            used[j] = True
            matches.append((d, truths[j]))
        else:
            false_pos.append(d)
    missed = [t for t, u in zip(truths, used, strict=True) if not u]
    return MatchResult(matches, false_pos, missed)


def score_openings(
    detected: Iterable[float],
    truth: Iterable[float],
    tolerance_mm: float,
    distance_mm: Sequence[float] | None = None,
) -> OpeningScore:
    """Precision, recall and F1 of ``detected`` against the ``truth`` openings.

    Both are positions in mm of travel along the run, or sample indices when ``distance_mm``
    (distance travelled at each sample, mm) is given; see :func:`match_openings`.
    A detection more than ``tolerance_mm`` from every unmatched true opening is a false
    positive. An undefined score is None: precision with no detections, recall with no true
    openings, F1 with neither; F1 is 0.0 when there are detections or openings but no match
    (see :class:`OpeningScore`).

    Example:
        >>> score_openings([3, 40], truth=[2, 41, 90], tolerance_mm=10,
        ...                distance_mm=[float(5 * i) for i in range(100)])
        OpeningScore(precision=1.0, recall=0.6666666666666666, f1=0.8)
        >>> score_openings([], truth=[], tolerance_mm=10)
        OpeningScore(precision=None, recall=None, f1=None)
    """
    return match_openings(detected, truth, tolerance_mm, distance_mm).score


# ---- threshold sweep -------------------------------------------------------------------------
@dataclass(frozen=True)
class LabelledRun:
    """One recorded run for scoring: a side sensor's ``readings`` (counts), the
    ``distance_mm`` travelled at each sample, and ``truth``, the sample indices where true
    openings start (see :func:`opening_starts`). ``name`` says where it came from.
    ``stretches``: sample indices that start a new stretch after a turn on the spot
    (:func:`stretch_starts`); the detector is run afresh on each (:func:`detect_in_stretches`).
    """

    readings: Sequence[float]
    distance_mm: Sequence[float]
    truth: Sequence[int]
    name: str = ""
    stretches: Sequence[int] = ()

    def __post_init__(self) -> None:
        if len(self.readings) != len(self.distance_mm):
            raise ValueError(
                f"run {self.name!r}: {len(self.readings)} readings but "
                f"{len(self.distance_mm)} distances"
            )


@dataclass(frozen=True)
class SweepRow:
    """Pooled score of one threshold over every run of a sweep (a score is None where it is
    undefined, as in :class:`OpeningScore`: precision at a threshold that detects nothing)."""

    threshold: float
    precision: float | None
    recall: float | None
    f1: float | None
    true_positives: int
    false_positives: int
    missed: int


def sweep_thresholds(
    runs: Sequence[LabelledRun],
    thresholds: Iterable[float],
    tolerance_mm: float,
    rearm: float | None = None,
) -> list[SweepRow]:
    """Score each threshold on every run (counts pooled over runs): the trade-off table.

    A low threshold reports drift and noise (precision falls); a high one misses the softer
    openings (recall falls). ``rearm`` is passed to :func:`detect_openings` (None: equal to
    each threshold), which is run afresh on each of a run's ``stretches``.

    Example:
        >>> run = LabelledRun([300, 290, 100, 300, 280, 30], [0, 5, 10, 15, 20, 25], [2, 5])
        >>> [(r.threshold, r.f1) for r in sweep_thresholds([run], [10, 100, 300], 3)]
        [(10.0, 0.5), (100.0, 1.0), (300.0, 0.0)]
    """
    rows = []
    for threshold in thresholds:
        tp = fp = fn = 0
        for run in runs:
            found = detect_in_stretches(run.readings, threshold, rearm, run.stretches)
            m = match_openings(found, run.truth, tolerance_mm, run.distance_mm)
            tp += len(m.matches)
            fp += len(m.false_positives)
            fn += len(m.missed)
        p, r, f = _score(tp, fp, fn)
        rows.append(SweepRow(_threshold(threshold), p, r, f, tp, fp, fn))
    return rows


def best_threshold(rows: Sequence[SweepRow]) -> float:
    """The threshold to use from a sweep: the middle of the longest run of consecutive rows
    (in threshold order) that share the best F1, so the choice sits away from both edges.

    Rows whose F1 is undefined (None) are not candidates. ValueError if no row has an F1:
    runs with no true opening cannot choose a threshold by F1 (take the lowest threshold with
    no false positive instead).

    Example:
        >>> rows = [SweepRow(t, 1, 1, f, 0, 0, 0) for t, f in [(10, .5), (20, 1), (30, 1),
        ...         (40, 1), (50, .9)]]
        >>> best_threshold(rows)
        30.0
    """
    if not rows:
        raise ValueError("best_threshold needs at least one sweep row")
    ordered = sorted(rows, key=lambda r: r.threshold)
    scored = [r.f1 for r in ordered if r.f1 is not None]
    if not scored:
        raise ValueError("no sweep row has an F1 (no true openings and no detections): F1 "
                         "cannot choose a threshold for these runs")
    top = max(scored)
    best: tuple[int, int] = (0, -1)
    start = None
    for i, row in enumerate([*ordered, None]):
        if row is not None and row.f1 == top:
            start = i if start is None else start
        elif start is not None:
            if i - start > best[1] - best[0] + 1:
                best = (start, i - 1)
            start = None
    lo, hi = best
    return float(ordered[(lo + hi) // 2].threshold)
