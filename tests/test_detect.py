"""The opening detector's definition, its two forms agreeing, and the scoring."""

from __future__ import annotations

import random

import numpy as np
import pytest

from bard_lab.detect import (
    LabelledRun,
    OpeningDetector,
    OpeningScore,
    best_threshold,
    detect_openings,
    match_openings,
    opening_starts,
    score_openings,
    sweep_thresholds,
    travel_mm,
)


def stream(readings, threshold, rearm=None):
    det = OpeningDetector(threshold, rearm)
    return [i for i, r in enumerate(readings) if det.update(r)]


# ---- the definition on hand-made arrays ---------------------------------------------------
def test_one_door_gives_one_detection():
    # a steady wall, a door (reading collapses over two steps), the wall again
    readings = [400, 405, 398, 250, 20, 0, 3, 0, 150, 390, 402]
    assert detect_openings(readings, threshold=100) == [3]


def test_drop_must_exceed_threshold_strictly():
    assert detect_openings([300, 200], threshold=100) == []
    assert detect_openings([300, 199], threshold=100) == [1]


def test_slow_drift_is_not_an_opening():
    drift = list(range(600, 0, -40))  # falls 40 counts per step all the way to nothing
    assert detect_openings(drift, threshold=50) == []
    assert detect_openings(drift, threshold=39)[:2] == [1, 3]  # lower it and drift counts


def test_rising_readings_never_detect():
    assert detect_openings([0, 100, 500, 1023], threshold=0) == []


def test_rearm_defaults_to_threshold_and_blocks_repeats():
    # a reading at the threshold re-arms by default ...
    assert detect_openings([500, 40, 100, 0], threshold=50) == [1, 3]
    # ... so the default is the same as rearm=threshold
    rng = random.Random(3)
    readings = [rng.choice([0, 30, 60, 200, 400]) for _ in range(300)]
    for t in (20, 50, 100):
        assert detect_openings(readings, t) == detect_openings(readings, t, rearm=t)
    # a noisy reading just below the re-arm level never re-arms
    assert detect_openings([500, 10, 99, 0, 99, 0, 100, 0], threshold=50, rearm=100) == [1, 7]


def test_explicit_rearm_level():
    readings = [500, 100, 300, 100, 450, 100]
    assert detect_openings(readings, threshold=150) == [1, 3, 5]
    assert detect_openings(readings, threshold=150, rearm=400) == [1, 5]


def test_rearming_sample_cannot_itself_detect():
    # sample 2 re-arms (>= 200); the drop into sample 2 is not looked at, sample 3 is
    readings = [900, 100, 250, 0]
    assert detect_openings(readings, threshold=100, rearm=200) == [1, 3]
    readings = [900, 100, 600, 300]  # sample 2 re-arms, drop 2->3 is 300 > 100
    assert detect_openings(readings, threshold=100, rearm=200) == [1, 3]


def test_first_sample_is_never_a_detection_and_short_inputs():
    assert detect_openings([], threshold=10) == []
    assert detect_openings([500], threshold=10) == []
    assert detect_openings([500, 0], threshold=10) == [1]


def test_accepts_numpy_and_floats():
    arr = np.array([400, 100, 400, 100], dtype=np.int16)
    assert detect_openings(arr, threshold=np.int64(100)) == [1, 3]
    assert detect_openings([400.5, 300.0], threshold=100.4) == [1]


@pytest.mark.parametrize(
    "readings, threshold, rearm, error",
    [
        ([1, 2], -1, None, ValueError),
        ([1, 2], float("nan"), None, ValueError),
        ([1, 2], "10", None, TypeError),
        ([1, 2], True, None, TypeError),
        ([1, float("inf")], 10, None, ValueError),
        ([1, "x"], 10, None, TypeError),
        ([1, None], 10, None, TypeError),
        ("123", 10, None, TypeError),
        (5, 10, None, TypeError),
        ([1, 2], 10, float("nan"), ValueError),
    ],
)
def test_bad_input_is_refused(readings, threshold, rearm, error):
    with pytest.raises(error):
        detect_openings(readings, threshold, rearm)


def test_bad_input_message_names_the_sample():
    with pytest.raises(ValueError, match=r"readings\[1\]"):
        detect_openings([1, float("nan")], 10)


# ---- streaming == array form ------------------------------------------------------------
@pytest.mark.parametrize("seed", range(30))
def test_streaming_agrees_with_array_form(seed):
    rng = random.Random(seed)
    readings = []
    level = rng.randint(200, 600)
    for _ in range(400):
        if rng.random() < 0.03:
            level = rng.choice([0, rng.randint(0, 1023)])
        readings.append(max(0, min(1023, level + round(rng.gauss(0, 25)))))
    threshold = rng.choice([20, 50, 100, 200])
    rearm = rng.choice([None, threshold / 2, threshold * 2, 300])
    expected = detect_openings(readings, threshold, rearm)
    assert stream(readings, threshold, rearm) == expected
    det = OpeningDetector(threshold, rearm)
    for r in readings:
        det.update(r)
    assert det.detections == expected
    assert det.index == len(readings) - 1


def test_streaming_state_and_reset():
    det = OpeningDetector(100)
    assert det.armed and det.index == -1 and det.previous is None
    assert det.update(500) is False
    assert det.update(300) is True
    assert not det.armed and det.detections == [1]
    det.reset()
    assert det.armed and det.detections == [] and det.previous is None
    assert det.update(300) is False  # no previous reading after reset


def test_streaming_refuses_bad_values():
    with pytest.raises(ValueError):
        OpeningDetector(-5)
    det = OpeningDetector(10)
    with pytest.raises(TypeError):
        det.update("400")
    with pytest.raises(ValueError):
        det.update(float("nan"))


# ---- positions, truth labels ------------------------------------------------------------
def test_travel_mm_from_wheel_counts():
    assert travel_mm([]) == []
    dist = travel_mm([(0, 0), (1000, 1000), (1000, 1000), (500, 1500)])
    assert dist == pytest.approx([0.0, 80.0, 80.0, 120.0])
    with pytest.raises(ValueError, match=r"wheel_counts\[1\]"):
        travel_mm([(0, 0), (1,)])


def test_opening_starts_from_truth_labels():
    labels = ["wall"] * 3 + ["door:101"] * 4 + ["wall"] * 5 + ["corner:A"] * 6 + ["none"] * 2
    assert opening_starts(labels) == [3, 12]
    # drifting out of range ("none") is not an opening
    assert opening_starts(["wall", "none", "none", "wall"]) == []
    # a flicker at an edge is one opening; the same place a lap later is a new one
    flicker = ["wall", "door:101", "wall", "door:101", "door:101"] + ["wall"] * 10 + ["door:101"]
    assert opening_starts(flicker, merge_samples=2) == [1, 15]
    assert opening_starts(flicker, merge_samples=0) == [1, 3, 15]
    # an opening already beside the robot when the recording starts did not start in it
    assert opening_starts(["door:101", "door:101", "wall", "corner:A"]) == [0, 3]
    assert opening_starts(["door:101", "door:101", "wall", "corner:A"], skip_initial=True) == [3]
    assert opening_starts(["wall", "door:101"], skip_initial=True) == [1]
    # two different places back to back are two openings
    assert opening_starts(["door:101", "corner:A"]) == [0, 1]
    # still beside the corner just turned, after samples out of range of everything: the
    # same corner ("none" is not a break); a wall in between makes it a new pass
    turned = ["wall", "corner:A", "corner:A"] + ["none"] * 6 + ["corner:A", "wall"]
    assert opening_starts(turned) == [1]
    assert opening_starts(["corner:A"] + ["wall"] * 4 + ["corner:A"]) == [0, 5]
    with pytest.raises(ValueError):
        opening_starts(["wall"], merge_samples=-1)


# ---- scoring ------------------------------------------------------------------------------
def test_perfect_detection_scores_one():
    assert score_openings([100.0, 500.0], [98.0, 503.0], tolerance_mm=10) == OpeningScore(
        1.0, 1.0, 1.0
    )


def test_false_positive_and_miss():
    s = score_openings([100.0, 300.0], [100.0, 500.0], tolerance_mm=10)
    assert s.precision == 0.5 and s.recall == 0.5 and s.f1 == pytest.approx(0.5)
    p, r, f1 = score_openings([100.0], [100.0, 500.0, 900.0], tolerance_mm=10)
    assert (p, r) == (1.0, pytest.approx(1 / 3)) and f1 == pytest.approx(0.5)


def test_tolerance_is_inclusive_and_symmetric():
    assert score_openings([90.0], [100.0], tolerance_mm=10).f1 == 1.0
    assert score_openings([110.0], [100.0], tolerance_mm=10).f1 == 1.0
    assert score_openings([110.1], [100.0], tolerance_mm=10).f1 == 0.0


def test_one_truth_matches_one_detection_only():
    m = match_openings([99.0, 101.0], [100.0], tolerance_mm=5)
    assert m.matches == [(99.0, 100.0)] and m.false_positives == [101.0] and m.missed == []


def test_matching_is_maximal_not_greedy_nearest():
    # nearest-first would give 12 to 10 and leave 20 unmatched; the best matching gives both
    m = match_openings([12.0, 19.0], [10.0, 20.0], tolerance_mm=3)
    assert len(m.matches) == 2
    m = match_openings([15.0, 22.0], [10.0, 18.0], tolerance_mm=5)
    assert m.matches == [(15.0, 10.0), (22.0, 18.0)]


def test_empty_cases_give_none_for_an_undefined_score():
    # nothing to count is not a perfect score: precision with no detections, recall with no
    # true openings, F1 with neither are None ("–" on screen)
    assert score_openings([], [], 10) == OpeningScore(None, None, None)
    assert score_openings([], [50.0], 10) == OpeningScore(None, 0.0, 0.0)
    assert score_openings([50.0], [], 10) == OpeningScore(0.0, None, 0.0)


def test_a_sweep_has_none_where_a_score_is_undefined_and_best_threshold_skips_it():
    run = LabelledRun([300, 290, 300, 100, 300], [0.0, 5.0, 10.0, 15.0, 20.0], [3])
    rows = sweep_thresholds([run], [5, 100, 300], tolerance_mm=3)
    assert [(r.precision, r.recall, r.f1) for r in rows] == [
        (0.5, 1.0, pytest.approx(2 / 3)), (1.0, 1.0, 1.0), (None, 0.0, 0.0)]
    assert best_threshold(rows) == 100.0
    still = LabelledRun([300, 298, 301, 299], [0.0] * 4, [])  # a robot standing still
    rows = sweep_thresholds([still], [1, 50], tolerance_mm=3)
    assert [(r.precision, r.recall, r.f1) for r in rows] == [(0.0, None, 0.0),
                                                             (None, None, None)]
    none = [r for r in rows if r.f1 is None]
    with pytest.raises(ValueError, match="no sweep row has an F1"):
        best_threshold(none)


def test_scoring_with_sample_indices():
    dist = [float(4 * i) for i in range(50)]  # 4 mm per sample
    s = score_openings([10, 31], [11, 40], tolerance_mm=8, distance_mm=dist)
    assert s == OpeningScore(0.5, 0.5, 0.5)  # 31 is 36 mm from 40: too far
    with pytest.raises(ValueError, match="sample index"):
        score_openings([60], [1], 8, distance_mm=dist)
    with pytest.raises(TypeError):
        score_openings([1.5], [1], 8, distance_mm=dist)
    with pytest.raises(ValueError):
        score_openings([1.0], [1.0], tolerance_mm=-1)


def test_sweep_shows_the_trade_off_and_picks_the_middle():
    rng = random.Random(7)
    readings, truth = [], []
    level = 400.0
    for i in range(600):
        if i % 100 == 50:
            truth.append(i)
            level = 0.0
        elif i % 100 == 70:
            level = 400.0
        readings.append(level + rng.gauss(0, 10))
    run = LabelledRun(readings, [2.0 * i for i in range(600)], truth, "synthetic")
    rows = sweep_thresholds([run], [5, 50, 150, 250, 350, 500], tolerance_mm=10)
    f1 = {r.threshold: r.f1 for r in rows}
    assert f1[5] < 1.0  # noise detected
    assert f1[50] == f1[150] == f1[250] == f1[350] == 1.0
    assert f1[500] == 0.0  # drop of 400 never exceeds 500
    low = rows[0]
    assert low.false_positives > 0 and low.precision < 1.0
    assert best_threshold(rows) in (150.0, 250.0)


def test_labelled_run_checks_lengths():
    with pytest.raises(ValueError, match="2 readings but 3 distances"):
        LabelledRun([1, 2], [0, 1, 2], [])
    with pytest.raises(ValueError):
        best_threshold([])
