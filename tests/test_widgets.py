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


# ---- live tuner and replay, on the simulator ---------------------------------------------
def test_live_tuner_drives_place_by_place_with_the_sliders_values():
    import bard_lab
    from bard_lab.widgets import LiveTuner

    with bard_lab.connect("sim", seed=0, start=(101, "cw")) as robot:
        live = LiveTuner(robot, side="right")
        empty = live.image.value
        live.threshold.value = 180
        live.too_close.value = 700
        params = live.current_params()
        assert (params.opening_threshold_counts, params.too_close_counts) == (180.0, 700)
        t0 = robot.time
        live.drive(places=2)
        assert live.stretches == 2 or live.problem  # a failed stretch says why
        assert robot.time > t0 and len(live.samples) > 0
        assert len(live.places) >= 1
        assert robot.wheel_speeds() == (0, 0)  # stopped between stretches
        assert re.search(r"id='bard-live-places'>\d+<", live.status.value)
        assert live.image.value != empty
        # the band cannot be turned inside out
        live.too_far.value = 800
        assert live.too_far.value < live.too_close.value
        with pytest.raises(ValueError):
            live.drive(places=0)
    with pytest.raises(ValueError):
        LiveTuner(robot, side="up")


def test_replay_viewer_scrubs_through_a_run():
    from types import SimpleNamespace

    from bard_lab.mission import Event
    from bard_lab.sim import World
    from bard_lab.widgets import ReplayViewer

    trajectory = [(0.5 * i, 200.0 + 10 * i, 697.0) for i in range(40)]
    events = [Event(0.0, "start", "101", "at office 101 facing cw"),
              Event(5.0, "deliver", "102", "1 message for 102", office=102, mail={102: 1},
                    xy_mm=(250.0, 697.0)),
              Event(15.0, "done", "102", "all mail delivered")]
    log = SimpleNamespace(events=events, trajectory_mm=trajectory, world=World.load("bard"))
    viewer = ReplayViewer(log, frames=10)
    assert "all mail delivered" in viewer.events.value  # starts at the end of the run
    end_png = viewer.image.value
    viewer.time.value = 4  # t = 2 s: before the delivery
    assert "start" in viewer.events.value and "1 message" not in viewer.events.value
    assert viewer.image.value != end_png
    with pytest.raises(ValueError, match="no trajectory"):
        ReplayViewer(SimpleNamespace(events=events, trajectory_mm=[], world=None))
