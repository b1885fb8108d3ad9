"""The notebook widgets, driven from Python (the browser test drives them from Chromium)."""

from __future__ import annotations

import re

import pytest

from bard_lab.detect import LabelledRun, detect_openings
from bard_lab.widgets import ThresholdTuner

# A hand-made run: a wall at ~400 counts with drops of 60 (drift/noise) and three real
# openings where the reading falls by ~380.
READINGS = [400, 400, 340, 400, 20, 20, 400, 400, 340, 400, 400, 30, 30, 400, 400, 10, 10, 400]
DISTANCE = [10.0 * i for i in range(len(READINGS))]
TRUTH = [4, 11, 15]


def _tuner(**options):
    runs = {"hand": LabelledRun(READINGS, DISTANCE, TRUTH, "hand"),
            "flat": LabelledRun([300] * 10, [10.0 * i for i in range(10)], [], "flat")}
    return ThresholdTuner(runs, **options)


def _shown(tuner, key):
    match = re.search(rf"id='bard-tuner-{key}'>([^<]*)<", tuner.scores.value)
    assert match, f"no element bard-tuner-{key} in {tuner.scores.value}"
    return match.group(1)


def test_scores_follow_the_slider():
    tuner = _tuner(threshold=100, tolerance_mm=5)
    assert tuner.detected == detect_openings(READINGS, 100) == [4, 11, 15]
    assert _shown(tuner, "detections") == "3"
    assert _shown(tuner, "f1") == "1.000"
    png, renders = tuner.image.value, tuner.renders
    assert png[:8] == b"\x89PNG\r\n\x1a\n"

    tuner.threshold.value = 50  # now the 60-count drops count too
    assert tuner.detected == detect_openings(READINGS, 50) == [2, 4, 8, 11, 15]
    assert _shown(tuner, "detections") == "5"
    assert _shown(tuner, "fp") == "2"
    assert _shown(tuner, "precision") == "0.600"
    assert _shown(tuner, "recall") == "1.000"
    assert _shown(tuner, "threshold") == "50"
    assert tuner.renders == renders + 1 and tuner.image.value != png

    tuner.threshold.value = 500  # nothing drops that far
    assert _shown(tuner, "detections") == "0"
    assert _shown(tuner, "recall") == "0.000"
    assert _shown(tuner, "missed") == "3"


def test_trace_choice_switches_the_run():
    tuner = _tuner(threshold=100)
    tuner.trace.value = "flat"
    assert tuner.run.name == "flat"
    assert _shown(tuner, "detections") == "0" and _shown(tuner, "truth") == "0"


def test_a_students_detector_is_used():
    calls = []

    def mine(readings, threshold):
        calls.append(threshold)
        return [4]

    tuner = _tuner(threshold=100, detector=mine, tolerance_mm=5)
    assert calls == [100] and _shown(tuner, "tp") == "1" and _shown(tuner, "missed") == "2"


@pytest.mark.parametrize(
    ("runs", "options", "error"),
    [({}, {}, ValueError), ({"x": [1, 2, 3]}, {}, TypeError),
     (None, {"threshold": 9999}, ValueError), (None, {"tolerance_mm": -1}, ValueError)],
)
def test_bad_input_is_refused(runs, options, error):
    if runs is None:
        runs = {"hand": LabelledRun(READINGS, DISTANCE, TRUTH)}
    with pytest.raises(error):
        ThresholdTuner(runs, **options)
