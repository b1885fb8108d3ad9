"""The WallFollower pieces a caller with its own loop uses (the corridor driver): hold(),
carry(), dismiss_opening() and drift_settle_mm. The follower's default behaviour is
tests/test_behaviors.py's."""

from dataclasses import replace

import pytest

from bard_lab.behaviors import WallFollower, WallFollowParams, odometry_heading_deg

WALL = [0, 0, 0, 0, 0, 880, 0, 0]  # the right-hand wall at the default set-point


def test_hold_steers_to_the_wall_direction_turned_towards_the_wall():
    f = WallFollower("right", wall_heading_deg=0.0)
    assert f.hold((0, 0)) == (10, 10)  # on the wall's direction: straight on
    left, right = f.hold((0, 0), towards_deg=10.0)
    assert left > right  # towards a right-hand wall is clockwise
    g = WallFollower("left", wall_heading_deg=0.0)
    left, right = g.hold((0, 0), towards_deg=10.0)
    assert right > left  # towards a left-hand wall is counter-clockwise
    # pointing 20 degrees away from a right-hand wall (counter-clockwise): turn back clockwise
    counts = (-116, 116)
    assert odometry_heading_deg(counts) == pytest.approx(20.0, abs=0.1)
    left, right = WallFollower("right", wall_heading_deg=0.0).hold(counts)
    assert left > right


def test_hold_and_carry_change_no_state_and_learn_nothing():
    f = WallFollower("right", wall_heading_deg=0.0, drift_deg_per_mm=0.01)
    f.step(WALL, (0, 0))
    state, steps, detections = f.state, f.steps, list(f.detector.detections)
    f.hold((1250, 1250))  # 100 mm straight on: the wall's direction moves on by the drift only
    assert f.wall_heading_deg == pytest.approx(1.0)
    assert f.drift_deg_per_mm == 0.01
    assert (f.state, f.steps, list(f.detector.detections)) == (state, steps, detections)
    assert f.carry((0, 0)) == 0.0  # 100 mm back: the drift is taken back too
    assert f.wall_heading_deg == pytest.approx(0.0)


def test_hold_and_carry_need_the_heading_rule_and_counts():
    paper = WallFollower("right", replace(WallFollowParams(), rule="paper"))
    with pytest.raises(ValueError, match="rule='heading'"):
        paper.hold((0, 0))
    with pytest.raises(ValueError, match="rule='heading'"):
        paper.carry((0, 0))
    with pytest.raises(TypeError, match="wheel_counts"):
        WallFollower("right").carry((1, "x"))
    with pytest.raises(TypeError, match="wheel_counts"):
        WallFollower("right").hold(None)


def test_dismiss_opening_goes_back_to_following_and_a_slide_is_then_an_opening():
    f = WallFollower("right")
    odo = 0
    for _ in range(5):
        f.step(WALL, (odo, odo))
        odo += 60
    f.step([0, 0, 0, 0, 0, 500, 0, 0], (odo, odo))  # a drop of 380: an opening
    assert f.opening and f.state == "opening"
    f.dismiss_opening()
    assert f.state == "following" and f.false_openings == 1
    odo += 60
    f.step([0, 0, 0, 0, 0, 400, 0, 0], (odo, odo))
    assert not f.opening and f.state == "following"
    for side in (250, 170, 90):  # falls in steps below the threshold, to below slide_counts
        odo += 60
        f.step([0, 0, 0, 0, 0, side, 0, 0], (odo, odo))
    assert f.opening and f.slid


def test_drift_settle_mm_holds_off_learning_the_drift():
    def drift_after(settle_mm, mm):
        p = replace(WallFollowParams(), drift_settle_mm=settle_mm)
        f = WallFollower("right", p, wall_heading_deg=0.0)
        # the encoders turn 1 degree per 100 mm while the robot follows the wall
        for k in range(0, round(mm) + 1, 5):
            pulses = round(k / 0.08)
            skew = round(odometry_to_pulses(k / 100.0))
            f.step(WALL, (pulses - skew, pulses + skew))
        return f.drift_deg_per_mm

    assert drift_after(0.0, 60) > 0  # learnt from the start
    assert drift_after(100.0, 60) == 0.0  # not yet: still settling
    assert drift_after(100.0, 300) > 0
    assert WallFollowParams().drift_settle_mm == 0.0


def odometry_to_pulses(heading_deg):
    """Half the wheel difference, in pulses, that makes the encoder heading ``heading_deg``."""
    return heading_deg / odometry_heading_deg((-1, 1))
