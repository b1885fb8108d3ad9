"""The opening detector against the issue's words, written out independently here, and the
scoring against a brute-force best matching.

The reference below is the definition read as a statement about indices, not as a state
machine: ``i`` is an opening when ``readings[i-1] - readings[i] > threshold`` and either no
opening came before it, or some sample strictly between the previous opening and ``i`` was at
least ``rearm`` (the detector re-armed there). A sample that re-arms the detector cannot itself
be an opening (it is the *next* drop that counts), so the re-arming sample must come before
``i``.
"""

from __future__ import annotations

import itertools
import math
import random

import numpy as np
import pytest

from bard_lab.detect import (
    LabelledRun,
    OpeningDetector,
    detect_openings,
    match_openings,
    opening_starts,
    score_openings,
    sweep_thresholds,
)


def reference(readings: list[float], threshold: float, rearm: float | None = None) -> list[int]:
    level = threshold if rearm is None else rearm
    found: list[int] = []
    for i in range(1, len(readings)):
        if not readings[i - 1] - readings[i] > threshold:
            continue
        if not found or any(readings[k] >= level for k in range(found[-1] + 1, i)):
            found.append(i)
    return found


def streamed(readings, threshold, rearm=None) -> list[int]:
    det = OpeningDetector(threshold, rearm)
    return [i for i, r in enumerate(readings) if det.update(r)]


# ---- hand-made arrays -------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("readings", "threshold", "rearm", "expected"),
    [
        ([], 50, None, []),                              # empty
        ([700], 50, None, []),                           # one sample: nothing to compare with
        ([700, 700], 0, None, []),                       # no drop at all, threshold 0
        ([700, 699], 0, None, [1]),                      # threshold 0: any fall counts
        ([500, 400], 100, None, []),                     # a drop equal to the threshold: no
        ([500, 399.5], 100, None, [1]),                  # just over it: yes
        ([500, 400, 300, 200, 100, 0], 100, None, []),   # a staircase of equal drops: never
        # rearm below the threshold (0): every next sample re-arms, the one after can detect
        ([1000, 800, 600, 400], 100, 0, [1, 3]),
        # rearm above the threshold: the wall has to come back strongly first
        ([600, 300, 550, 200, 650, 100], 200, 600, [1, 5]),
        ([600, 300, 550, 200, 650, 100], 200, None, [1, 3, 5]),
        # the re-arming sample itself is never an opening, even when it is a big drop
        ([900, 500, 300, 0], 150, 100, [1, 3]),
        # a reading exactly at rearm re-arms (at least rearm)
        ([800, 0, 300, 0], 250, 300, [1, 3]),
        ([800, 0, 299, 0], 250, 300, [1]),
        # readings that never come back keep it disarmed for good
        ([900, 0, 50, 0, 50, 0], 40, 100, [1]),
        ([900, 0, 50, 0, 50, 0], 40, None, [1, 3, 5]),  # default rearm 40: 50 re-arms
        # negative and float readings are just numbers
        ([-5.0, -300.0, 10.0, -400.0], 200, 0, [1, 3]),
        ([-5.0, -300.0, 10.0, -400.0], 200, None, [1]),
    ],
)
def test_definition_on_hand_made_arrays(readings, threshold, rearm, expected) -> None:
    assert detect_openings(readings, threshold, rearm) == expected
    assert streamed(readings, threshold, rearm) == expected
    assert reference(readings, threshold, rearm) == expected  # the reference reads it so too


def test_one_long_opening_is_one_detection_and_the_next_door_another() -> None:
    wall, door = [420, 415, 418, 421], [30, 5, 0, 0, 2, 0, 12]
    readings = wall + door + wall + door + wall
    assert detect_openings(readings, 100) == [4, 15]


# ---- bad input: the error names the problem -----------------------------------------------------
@pytest.mark.parametrize(
    ("readings", "threshold", "rearm", "error", "message"),
    [
        ([1, 2], "10", None, TypeError, r"threshold must be a number, got '10'"),
        ([1, 2], None, None, TypeError, r"threshold must be a number"),
        ([1, 2], True, None, TypeError, r"threshold must be a number, got True"),
        ([1, 2], float("nan"), None, ValueError, r"threshold must be finite"),
        ([1, 2], -0.5, None, ValueError, r"threshold .* must be >= 0, got -0.5"),
        ([1, 2], 10, "5", TypeError, r"rearm must be a number, got '5'"),
        ([1, 2], 10, False, TypeError, r"rearm must be a number"),
        ([1, 2], 10, float("inf"), ValueError, r"rearm must be finite"),
        ([400, float("nan"), 3], 10, None, ValueError, r"readings\[1\] must be finite"),
        (np.array([400.0, 3.0, np.nan]), 10, None, ValueError, r"readings\[2\] must be finite"),
        ([400, "300"], 10, None, TypeError, r"readings\[1\] must be a number, got '300'"),
        ([400, None], 10, None, TypeError, r"readings\[1\] must be a number, got None"),
        ([True, 0], 10, None, TypeError, r"readings\[0\] must be a number, got True"),
        (np.zeros((3, 2)), 10, None, TypeError, r"readings\[0\] must be a number"),
        ("400,300", 10, None, TypeError, r"readings must be a sequence of numbers, got a str"),
        (400, 10, None, TypeError, r"readings must be a sequence of numbers, got int"),
        (None, 10, None, TypeError, r"readings must be a sequence of numbers, got NoneType"),
    ],
)
def test_bad_input_names_the_problem(readings, threshold, rearm, error, message) -> None:
    with pytest.raises(error, match=message):
        detect_openings(readings, threshold, rearm)


def test_streaming_form_refuses_the_same_bad_input() -> None:
    with pytest.raises(TypeError, match="threshold must be a number"):
        OpeningDetector("100")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="rearm must be finite"):
        OpeningDetector(100, float("nan"))
    det = OpeningDetector(100)
    det.update(500)
    with pytest.raises(TypeError, match="reading must be a number, got None"):
        det.update(None)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="reading must be finite"):
        det.update(float("inf"))
    # a refused reading leaves the detector as it was: the next good one carries on
    assert det.index == 0 and det.previous == 500
    assert det.update(300) is True and det.detections == [1]


# ---- the two forms agree (and agree with the reference) --------------------------------------
def _random_readings(rng: random.Random) -> list[float]:
    kind = rng.random()
    n = rng.randint(0, 120)
    if kind < 0.4:
        # small integers: many equal readings, many drops exactly equal to the threshold
        return [rng.choice([0, 50, 100, 150, 200, 300]) for _ in range(n)]
    if kind < 0.7:
        # a wall with noise, doors and corners (sudden collapses), returns to the wall
        out, level = [], rng.randint(150, 700)
        for _ in range(n):
            if rng.random() < 0.06:
                level = rng.choice([0, 5, rng.randint(0, 1023)])
            out.append(max(0, min(1023, level + round(rng.gauss(0, 20)))))
        return out
    return [rng.uniform(-50, 1100) for _ in range(n)]  # anything, floats


def test_batch_streaming_and_reference_agree_on_many_random_arrays() -> None:
    rng = random.Random(20261214)
    detections = 0
    for _ in range(3000):
        readings = _random_readings(rng)
        threshold = rng.choice([0, 25, 50, 50.5, 100, 150, 400])
        rearm = rng.choice([None, None, 0, threshold / 2, threshold, 2 * threshold + 1, 250])
        expected = reference(readings, threshold, rearm)
        assert detect_openings(readings, threshold, rearm) == expected, (readings, threshold,
                                                                         rearm)
        assert streamed(readings, threshold, rearm) == expected, (readings, threshold, rearm)
        assert detect_openings(np.asarray(readings), threshold, rearm) == expected
        assert detect_openings(iter(readings), threshold, rearm) == expected
        detections += len(expected)
    assert detections > 3000  # the arrays did exercise the detector, not only empty answers


def test_streaming_after_reset_is_a_fresh_detector() -> None:
    rng = random.Random(5)
    det = OpeningDetector(60, rearm=120)
    for _ in range(50):
        readings = _random_readings(rng)
        det.reset()
        got = [i for i, r in enumerate(readings) if det.update(r)]
        assert got == detect_openings(readings, 60, 120) == det.detections


# ---- scoring ----------------------------------------------------------------------------------
def _best_matching_size(dets: list[float], truths: list[float], tol: float) -> int:
    """Brute force: the largest one-to-one matching within ``tol`` (small inputs only)."""
    for size in range(min(len(dets), len(truths)), 0, -1):
        for chosen in itertools.combinations(range(len(dets)), size):
            for perm in itertools.permutations(range(len(truths)), size):
                if all(abs(dets[d] - truths[t]) <= tol for d, t in zip(chosen, perm,
                                                                       strict=True)):
                    return size
    return 0


def test_matching_is_one_to_one_within_tolerance_and_as_large_as_possible() -> None:
    rng = random.Random(11)
    for _ in range(400):
        dets = [float(rng.randint(0, 60)) for _ in range(rng.randint(0, 5))]
        truths = [float(rng.randint(0, 60)) for _ in range(rng.randint(0, 5))]
        tol = rng.choice([0, 2, 5, 10])
        m = match_openings(dets, truths, tol)
        assert all(abs(d - t) <= tol for d, t in m.matches)
        # each truth and each detection used at most once; every one accounted for
        assert sorted([t for _, t in m.matches] + m.missed) == sorted(truths)
        assert sorted([d for d, _ in m.matches] + m.false_positives) == sorted(dets)
        assert len(m.matches) == _best_matching_size(dets, truths, tol), (dets, truths, tol)
        p, r, f1 = score_openings(dets, truths, tol)
        tp = len(m.matches)
        assert p == (tp / len(dets) if dets else None)
        assert r == (tp / len(truths) if truths else None)
        if not dets and not truths:
            assert f1 is None
        else:  # the harmonic mean; 0 when there are detections or openings but no match
            assert f1 == pytest.approx(2 * tp / (len(dets) + len(truths)))


def test_two_detections_of_one_opening_give_one_hit_and_one_false_positive() -> None:
    m = match_openings([100.0, 100.0], [100.0], tolerance_mm=50)
    assert len(m.matches) == 1 and m.false_positives == [100.0] and m.missed == []
    assert score_openings([100.0, 100.0], [100.0], 50) == (0.5, 1.0, pytest.approx(2 / 3))


def test_order_of_the_inputs_does_not_matter() -> None:
    a = score_openings([500.0, 100.0, 300.0], [310.0, 95.0], tolerance_mm=20)
    b = score_openings([100.0, 300.0, 500.0], [95.0, 310.0], tolerance_mm=20)
    assert a == b == (pytest.approx(2 / 3), 1.0, pytest.approx(0.8))


def test_detection_while_the_truth_is_a_wall_is_a_false_positive() -> None:
    # 4 mm per sample; the truth: wall, a door from sample 20 to 29, wall again
    labels = ["wall"] * 20 + ["door:102"] * 10 + ["wall"] * 30
    distance = [4.0 * i for i in range(len(labels))]
    readings = [400.0] * len(labels)
    for i in range(20, 30):
        readings[i] = 0.0          # the door: a collapse at 20
    readings[45] = 200.0           # a noise spike beside the plain wall: a drop at 45
    truth = opening_starts(labels)
    assert truth == [20]
    found = detect_openings(readings, threshold=150)
    assert found == [20, 45]
    m = match_openings(found, truth, tolerance_mm=40, distance_mm=distance)
    assert m.matches == [(80.0, 80.0)] and m.false_positives == [180.0] and m.missed == []
    assert labels[45] == "wall"
    assert score_openings(found, truth, 40, distance) == (0.5, 1.0, pytest.approx(2 / 3))
    # the same run in a sweep: pooled counts say the same
    row = sweep_thresholds([LabelledRun(readings, distance, truth)], [150], 40)[0]
    assert (row.true_positives, row.false_positives, row.missed) == (1, 1, 0)


def test_drift_alone_scores_zero_precision_once_the_threshold_is_low() -> None:
    # a slow fall while the truth stays wall: nothing to find, so any detection is wrong
    readings = [600.0 - 35 * i for i in range(15)]
    distance = [5.0 * i for i in range(15)]
    truth = opening_starts(["wall"] * 15)
    assert truth == []
    # nothing reported: no score is defined (not a perfect one)
    assert detect_openings(readings, 50) == []
    assert score_openings([], truth, 40, distance) == (None, None, None)
    low = detect_openings(readings, 30)
    assert low and score_openings(low, truth, 40, distance) == (0.0, None, 0.0)


@pytest.mark.parametrize(
    ("detected", "truth", "expected"),
    [
        ([], [], (None, None, None)),          # nothing there, nothing reported: undefined
        ([], [10.0, 90.0], (None, 0.0, 0.0)),  # no detections: precision undefined, recall 0
        ([10.0], [], (0.0, None, 0.0)),        # no true openings: every detection is wrong
        ([10.0], [90.0], (0.0, 0.0, 0.0)),     # both zero: F1 0, not a division by zero
    ],
)
def test_score_edge_cases(detected, truth, expected) -> None:
    got = score_openings(detected, truth, tolerance_mm=20)
    assert got == expected
    # an undefined score is None, never nan or inf
    assert all(v is None or math.isfinite(v) for v in got)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"tolerance_mm": float("nan")}, ValueError, "tolerance_mm must be finite"),
        ({"tolerance_mm": "40"}, TypeError, "tolerance_mm must be a number"),
        ({"tolerance_mm": -1}, ValueError, "tolerance_mm must be >= 0"),
        ({"tolerance_mm": 40, "truth": [float("nan")]}, ValueError, r"truth\[0\] must be finite"),
        ({"tolerance_mm": 40, "detected": ["x"]}, TypeError, r"detected\[0\] must be a number"),
    ],
)
def test_score_refuses_bad_input(kwargs, error, message) -> None:
    args = {"detected": [1.0], "truth": [1.0], **kwargs}
    with pytest.raises(error, match=message):
        score_openings(**args)
