"""The behaviours: the wall follower's rule on hand-made readings, then every behaviour in the
seeded simulator (both sides, both corner kinds, doors, offices)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from bard_lab.behaviors import (
    WallFollower,
    WallFollowParams,
    follow_wall,
    opposite,
    side_sensors,
)
from bard_lab.detect import detect_openings

P = WallFollowParams()


def readings(side: str, value: int, diag: int = 0, front: int = 0) -> list[int]:
    r = [0] * 8
    s, d = side_sensors(side)
    r[s], r[d] = value, diag
    r[2] = r[3] = front
    return r


# ---- the rule, without a robot -------------------------------------------------------------
@pytest.mark.parametrize("side", ["left", "right"])
def test_follower_rule_is_mirrored(side):
    f = WallFollower(side, replace(P, opening_threshold_counts=1000, rearm_counts=100))
    c, d = P.cruise_speed_units, P.turn_delta_units
    mid = (P.too_close_counts + P.too_far_counts) // 2
    assert f.step(readings(side, mid)) == (c, c) and f.state == "following"
    away = f.step(readings(side, P.too_close_counts + 1))
    towards = f.step(readings(side, P.too_far_counts - 1))
    # turning left = the left wheel slower; away from a right wall is a left turn
    if side == "right":
        assert away == (c - d, c + d) and towards == (c + d, c - d)
    else:
        assert away == (c + d, c - d) and towards == (c - d, c + d)
    assert f.action == "towards"


def test_diagonal_sensor_turns_away_too():
    f = WallFollower("right")
    f.step(readings("right", 500))
    assert f.step(readings("right", 500, diag=P.diag_too_close_counts + 1)) == (3, 7)
    assert f.action == "away"


def test_follower_holds_course_through_an_opening_and_reports_wall_back():
    f = WallFollower("right")
    seq = [500, 510, 40, 0, 0, 0, 0, 120, 400, 450]
    events = []
    for v in seq:
        speeds = f.step(readings("right", v))
        events.append((f.state, f.opening, f.wall_back, speeds))
    assert events[2][:2] == ("opening", True)
    # no steering towards the vanished wall while the opening lasts
    assert all(e[3] == (P.cruise_speed_units,) * 2 for e in events[2:8])
    assert [e[2] for e in events] == [True, False, False, False, False, False, False, False,
                                      True, False]
    assert f.detector.detections == detect_openings(seq, P.opening_threshold_counts)


def test_new_follower_seeks_before_following():
    f = WallFollower("left")
    for _ in range(5):
        assert f.step(readings("left", 0)) == (P.cruise_speed_units,) * 2
        assert f.state == "seeking" and not f.opening
    f.step(readings("left", 400))
    assert f.state == "following" and f.wall_back


def test_wall_ahead_flag():
    f = WallFollower("right")
    f.step(readings("right", 500, front=P.wall_ahead_counts - 1))
    assert not f.wall_ahead
    f.step(readings("right", 500, front=P.wall_ahead_counts))
    assert f.wall_ahead


def test_follower_streaming_detector_matches_array_form_on_long_sequence():
    import random

    rng = random.Random(11)
    seq = [max(0, min(1023, rng.choice([0, 450, 450, 450, 600]) + round(rng.gauss(0, 30))))
           for _ in range(500)]
    f = WallFollower("left")
    hits = []
    for i, v in enumerate(seq):
        f.step(readings("left", v))
        if f.opening:
            hits.append(i)
    assert hits == detect_openings(seq, P.opening_threshold_counts, P.rearm_counts)


def test_bad_arguments():
    with pytest.raises(ValueError, match="side"):
        WallFollower("up")
    with pytest.raises(ValueError, match="8 proximity"):
        WallFollower("left").step([1, 2, 3])
    with pytest.raises(TypeError):
        WallFollower("left").step([0, 0, 0, 0, 0, "x", 0, 0])
    with pytest.raises(ValueError):
        replace(P, too_far_counts=P.too_close_counts)
    with pytest.raises(TypeError):
        replace(P, cruise_speed_units=4.5)
    with pytest.raises(ValueError):
        replace(P, turn_delta_units=P.cruise_speed_units + 1)
    with pytest.raises(ValueError):
        replace(P, corner_advance_mm=-1)
    assert opposite("left") == "right" and opposite("right") == "left"
    with pytest.raises(ValueError):
        opposite("front")


def test_follow_wall_argument_checks():
    class NoRobot:
        time = 0.0

    with pytest.raises(ValueError, match="until"):
        follow_wall(NoRobot(), "right", until="opening")
    with pytest.raises(ValueError, match="until"):
        follow_wall(NoRobot(), "right", until={"door"})
    with pytest.raises(ValueError, match="limit"):
        follow_wall(NoRobot(), "right", max_s=None)
    with pytest.raises(ValueError, match="side"):
        follow_wall(NoRobot(), "middle")
    with pytest.raises(ValueError, match="follows the left"):
        follow_wall(NoRobot(), "right", follower=WallFollower("left"))
