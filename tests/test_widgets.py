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


def test_an_undefined_score_is_shown_as_a_dash():
    tuner = _tuner(threshold=100)
    tuner.trace.value = "flat"  # no true openings and no detections: no score is defined
    assert [_shown(tuner, k) for k in ("precision", "recall", "f1")] == ["–", "–", "–"]
    tuner.trace.value = "hand"
    tuner.threshold.value = 500  # nothing detected: precision is undefined, recall is 0
    assert [_shown(tuner, k) for k in ("precision", "recall", "f1")] == ["–", "0.000", "0.000"]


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
def _live(**options):
    import bard_lab
    from bard_lab.widgets import LiveTuner

    robot = bard_lab.connect("sim", seed=0, start=(101, "cw"))
    return robot, LiveTuner(robot, side="right", **options)


def test_live_tuner_drives_place_by_place_with_the_sliders_values():
    from bard_lab.widgets import LiveTuner

    robot, live = _live()
    with robot:
        empty = live.image.value
        live.threshold.value = 180
        live.too_close.value = 700
        params = live.current_params()
        assert (params.opening_threshold_counts, params.too_close_counts) == (180.0, 700)
        t0 = robot.time
        live.drive(places=2)
        # seed 0 from office 101 going cw: corner A, then the door of 102, one per stretch
        assert (live.stretches, live.problem, live.last_reason) == (2, "", "places")
        assert [kind for kind, _ in live.places] == ["corner", "door"]
        assert live.places[0][1] < live.places[1][1] == pytest.approx(live.odometer_mm, abs=200)
        assert robot.time > t0 and len(live.samples) > 0
        assert robot.wheel_speeds() == (0, 0)  # stopped between stretches
        assert "id='bard-live-stretches'>2<" in live.status.value
        assert "id='bard-live-places'>2<" in live.status.value
        assert live.image.value != empty
        # the band cannot be turned inside out: the slider moved keeps its value and pushes
        # the other one along
        live.too_far.value = 800
        assert (live.too_far.value, live.too_close.value) == (800, 810)
        live.too_close.value = 400
        assert (live.too_far.value, live.too_close.value) == (390, 400)
        live.too_far.value, live.too_close.value = 900, 1000
        assert (live.too_far.value, live.too_close.value) == (900, 1000)
        live.too_close.value = 100
        assert (live.too_far.value, live.too_close.value) == (90, 100)
        with pytest.raises(ValueError):
            live.drive(places=0)
    with pytest.raises(ValueError):
        LiveTuner(robot, side="up")


def _two_stretches(band=None):
    """Drive one place with the default limits, then (after moving the sliders to ``band``,
    (too far, too close), if given) one more."""
    robot, live = _live()
    with robot:
        live.drive(1)
        first = len(live.samples)
        if band is not None:
            live.too_far.value, live.too_close.value = band
        live.drive(1)
    return live, first


def test_moving_the_limits_changes_how_the_next_stretch_is_driven():
    from statistics import median

    from bard_lab.khepera import RIGHT_SIDE

    kept, n_kept = _two_stretches()
    moved, n_moved = _two_stretches(band=(300, 500))
    assert moved.current_params().set_point == 400
    # the first stretch ran before the sliders moved: the same seeded run, step for step
    assert n_moved == n_kept and moved.samples[:n_moved] == kept.samples[:n_kept]
    # the second steers for the new band (set-point 400 instead of 880): it follows the wall
    # further away, so its side readings are lower (one stretch is too short to settle in
    # the band, so only the direction and a clear margin are asserted)
    assert [s.speeds for s in moved.samples[n_moved:]] != [s.speeds for s in kept.samples[n_kept:]]

    def following(live, first):
        return median(s.proximity[RIGHT_SIDE] for s in live.samples[first:]
                      if s.state == "following")

    assert following(kept, n_kept) > 800
    assert following(moved, n_moved) < following(kept, n_kept) - 200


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
    # the slider is in seconds of mission time, not samples: 0 .. 19.5 s in steps of 2 s
    assert (viewer.time.min, viewer.time.step) == (0.0, 2.0)
    assert viewer.time.max == 20.0 and viewer.sample == 39
    assert "id='bard-replay-time'>20.0 s<" in viewer.readout.value
    viewer.time.value = 2.0  # before the delivery at 5 s
    assert viewer.sample == 4 and "id='bard-replay-time'>2.0 s<" in viewer.readout.value
    assert "start" in viewer.events.value and "1 message" not in viewer.events.value
    assert viewer.image.value != end_png
    viewer.time.value = 5.2  # between two recorded points: the one before is shown
    assert viewer.sample == 10 and "1 message" in viewer.events.value
    viewer.play.value = 4  # the play button counts slider steps
    assert viewer.time.value == 8.0 and viewer.sample == 16
    viewer.time.value = 10.0
    assert viewer.play.value == 5  # and follows the slider
    # the log wraps between words only
    assert "word-break:normal" in viewer.events.value
    assert "white-space:pre-wrap" in viewer.events.value
    with pytest.raises(ValueError, match="frames"):
        ReplayViewer(log, frames=0)
    with pytest.raises(ValueError, match="no trajectory"):
        ReplayViewer(SimpleNamespace(events=events, trajectory_mm=[], world=None))


def test_replay_viewer_aligns_the_clocks_of_a_mission_run_after_a_wait():
    """Events count from the mission's start, the trajectory from connect(): a robot that
    waited 30 s before deliver() must still replay its events where they happened."""
    import bard_lab
    from bard_lab.widgets import ReplayViewer

    with bard_lab.connect("sim", seed=0, start=(101, "cw")) as robot:
        robot.sleep(30)
        log = bard_lab.deliver(robot, {102: 1}, 101, "cw")
    assert log.trajectory_mm[0][0] >= 30  # robot time, not mission time
    viewer = ReplayViewer(log, frames=20)
    assert viewer.origin_s == pytest.approx(30.0, abs=0.1)
    assert "all mail delivered" in viewer.events.value
    viewer.time.value = viewer.time.min
    assert viewer.time.min == pytest.approx(log.events[0].t_s, abs=1e-6)
    assert [e.kind for e in viewer.shown_events()] == ["start", "plan"]
    assert "message for 102" not in viewer.events.value
    # half-way between passing corner A and reaching door 102: A is in the log, 102 not yet
    passed_a, passed_102 = (e.t_s for e in log.of_kind("pass"))
    viewer.time.value = (passed_a + passed_102) / 2  # mission seconds, the events' clock
    assert [e.place for e in viewer.shown_events() if e.kind == "pass"] == ["A"]
    assert "corner A" in viewer.events.value and "office 102" not in viewer.events.value
    # an explicit origin wins
    assert ReplayViewer(log, t0_s=0.0).origin_s == 0.0


# ---- sliders on their step; a closed robot -----------------------------------------------
def test_the_sliders_steps_pass_through_their_starting_values():
    from bard_lab.behaviors import WallFollowParams
    from bard_lab.widgets import grid_slider

    default = round(WallFollowParams().opening_threshold_counts)
    tuner = _tuner(threshold=default)  # 275: off a 0, 10, 20, ... grid
    s = tuner.threshold
    assert (s.value - s.min) % s.step == 0 and (s.max - s.min) % s.step == 0
    assert (s.min, s.max, s.step) == (5, 595, 10)
    robot, live = _live()
    with robot:
        for slider in (live.threshold, live.too_close, live.too_far):
            assert (slider.value - slider.min) % slider.step == 0, slider.description
        assert (live.threshold.min, live.threshold.value) == (25, default)
    assert (grid_slider(100, 0, 600, 10).min, grid_slider(100, 0, 600, 10).max) == (0, 600)
    with pytest.raises(ValueError, match="outside"):
        grid_slider(700, 0, 600, 10)
    with pytest.raises(ValueError, match="step"):
        grid_slider(5, 0, 600, 0)


def test_a_closed_robot_is_reported_and_can_be_reopened_with_the_same_settings():
    from bard_lab import lesson
    from bard_lab.errors import RobotClosedError
    from bard_lab.widgets import LiveTuner

    robot = lesson.open_robot("sim", seed=0, start=(101, "cw"))
    live = LiveTuner(robot, side="right")
    live.drive(1)
    first_run = list(live.samples)
    assert live.reopen_button.layout.display == "none" and "bard-live-closed" not in \
        live.status.value
    robot.close()  # what the notebook's last cell does
    live.next_button.click()  # used to raise RobotClosedError into the log console only
    assert "bard-live-closed" in live.status.value
    assert "Reopen robot" in live.status.value
    assert live.reopen_button.layout.display == "" and live.next_button.disabled
    with pytest.raises(RobotClosedError, match="Reopen robot"):
        live.drive(1)
    live.reopen_button.click()
    try:
        assert live.robot is not robot and not live.robot.closed
        assert (live.robot.seed, live.stretches, live.samples) == (0, 0, [])
        assert live.reopen_button.layout.display == "none" and not live.next_button.disabled
        live.drive(1)  # the same seeded start: the same first stretch
        assert live.samples == first_run
    finally:
        live.robot.close()


def test_a_closed_robot_without_a_recipe_says_how_to_go_on():
    robot, live = _live()
    robot.close()
    live.next_button.click()
    assert "make a new LiveTuner" in live.status.value
    assert live.reopen_button.layout.display == "none"
    with pytest.raises(RuntimeError, match="does not know how the robot was opened"):
        live.reopen()
