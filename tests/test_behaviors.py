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
def ccw_turn(speeds):
    """Wheel-speed difference right - left: positive turns counter-clockwise."""
    return speeds[1] - speeds[0]


@pytest.mark.parametrize("rule", ["paper", "bang_bang"])
def test_follower_rule_is_mirrored(rule):
    """The left follower does exactly what the right one does, with the wheels swapped."""
    params = replace(P, rule=rule)
    # a direct check on fresh followers, same readings on each side
    right, left = WallFollower("right", params), WallFollower("left", params)
    for value in [450, 460, 700, 900, 1023, 600, 500, 420, 350, 300, 250]:
        r = right.step(readings("right", value))
        lft = left.step(readings("left", value))
        assert lft == (r[1], r[0])


def test_paper_rule_turns_away_when_close_and_back_when_drifting():
    f = WallFollower("right")
    f.step(readings("right", P.set_point_counts))
    f.step(readings("right", P.set_point_counts + 250))   # closer and closing
    assert f.action == "away" and ccw_turn(f._speeds(1)) > 0  # away from a right wall = ccw
    falling = (450, 420, 390, 360, 330, 300, 270)            # falling slowly: drifting off
    for side, sign in (("right", -1), ("left", 1)):          # towards a left wall = ccw
        f = WallFollower(side)
        turns = [ccw_turn(f.step(readings(side, v))) for v in falling]
        assert f.state == "following" and not f.detector.detections
        assert sum(turns) * sign > 0 and all(t * sign >= 0 for t in turns)


def test_bang_bang_rule_uses_the_limits():
    params = replace(P, rule="bang_bang", opening_threshold_counts=1000, rearm_counts=100)
    f = WallFollower("right", params)
    d = params.turn_delta_units
    f.step(readings("right", 450))
    assert f.action == "straight"
    assert ccw_turn(f.step(readings("right", P.too_close_counts + 1))) == d
    assert ccw_turn(f.step(readings("right", P.too_far_counts - 1))) == -d


def test_speeds_stay_in_range_and_whole_units():
    import random

    rng = random.Random(2)
    for side in ("left", "right"):
        f = WallFollower(side)
        for _ in range(500):
            r = [rng.randint(0, 1023) for _ in range(8)]
            left, right = f.step(r)
            assert isinstance(left, int) and isinstance(right, int)
            assert abs(left - P.cruise_speed_units) + abs(right - P.cruise_speed_units) <= (
                P.turn_delta_units)


def test_diagonal_sensor_turns_away_too():
    f = WallFollower("right")
    f.step(readings("right", 450))
    f.step(readings("right", 450, diag=P.diag_too_close_counts + 1))
    assert f.action == "away"


def test_follower_holds_course_through_an_opening_and_reports_wall_back():
    f = WallFollower("right")
    seq = [700, 710, 40, 0, 50, 0, 0, 120, 400, 450]
    events = []
    for v in seq:
        speeds = f.step(readings("right", v))
        events.append((f.state, f.opening, f.wall_back, speeds))
    assert events[2][:2] == ("opening", True)
    # no steering towards the vanished wall while the opening lasts (course held); a reading
    # that is not rising (50 after 0 rises, but stays below wall_back_counts) does not end it
    assert all(e[3] == (P.cruise_speed_units,) * 2 for e in events[2:7])
    assert all(e[0] == "opening" for e in events[2:7])
    # the wall is back once the reading rises to wall_back_counts (120 here)
    assert [e[2] for e in events] == [True, False, False, False, False, False, False, True,
                                      False, False]
    assert f.detector.detections == detect_openings(seq, P.opening_threshold_counts)


def test_new_follower_seeks_before_following():
    f = WallFollower("left")
    c = P.cruise_speed_units
    for _ in range(5):  # a gentle bend towards the (left) wall side: the right wheel faster
        assert f.step(readings("left", 0)) == (c, c + P.seek_turn_units)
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
