"""The behaviours: the wall follower's rule on hand-made readings, then every behaviour in the
seeded simulator (both sides, both corner kinds, doors, offices)."""

from __future__ import annotations

from dataclasses import replace

import pytest

import bard_lab
from bard_lab import khepera
from bard_lab.behaviors import (
    WallFollower,
    WallFollowParams,
    cross_opening,
    enter_office,
    exit_office,
    find_wall,
    follow_block,
    follow_wall,
    opposite,
    side_sensors,
    turn_around,
    turn_corner,
)
from bard_lab.detect import detect_openings
from bard_lab.sim.world import World

P = WallFollowParams()
#: the readings-only rule, for the tests of the rule on hand-made readings
PAPER = replace(P, rule="paper")


def readings(side: str, value: int, diag: int = 0, front: int = 0) -> list[int]:
    r = [0] * khepera.SENSOR_COUNT
    s, d = side_sensors(side)
    r[s], r[d] = value, diag
    r[khepera.FRONT_LEFT] = r[khepera.FRONT_RIGHT] = front
    return r


# ---- the rule, without a robot -------------------------------------------------------------
class Straight:
    """Feeds a follower readings as if the robot drove straight on, 10 mm a step (the wheel
    counts the heading rule needs; the readings-only rules get none)."""

    def __init__(self, follower: WallFollower, pulses_per_step: int = 125) -> None:
        self.f, self.n, self.pulses = follower, 0, pulses_per_step

    def __call__(self, readings):
        self.n += 1
        if self.f.params.rule != "heading":
            return self.f.step(readings)
        return self.f.step(readings, (self.n * self.pulses, self.n * self.pulses))


BOTH = pytest.mark.parametrize("params", [P, PAPER], ids=["heading", "paper"])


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


def test_set_point_is_the_middle_of_the_limits_unless_given():
    assert P.set_point == (P.too_close_counts + P.too_far_counts) / 2
    assert replace(P, too_close_counts=900, too_far_counts=500).set_point == 700
    assert replace(P, set_point_counts=600).set_point == 600


def test_paper_rule_turns_away_when_close_and_back_when_drifting():
    f = WallFollower("right", PAPER)
    f.step(readings("right", P.set_point))
    f.step(readings("right", P.set_point + 250))   # closer and closing
    assert f.action == "away" and ccw_turn(f._speeds(1)) > 0  # away from a right wall = ccw
    falling = (450, 420, 390, 360, 330, 300, 270)            # falling slowly: drifting off
    for side, sign in (("right", -1), ("left", 1)):          # towards a left wall = ccw
        f = WallFollower(side, PAPER)
        turns = [ccw_turn(f.step(readings(side, v))) for v in falling]
        assert f.state == "following" and not f.detector.detections
        assert sum(turns) * sign > 0 and all(t * sign >= 0 for t in turns)


def test_bang_bang_rule_uses_the_limits():
    params = replace(P, rule="bang_bang", opening_threshold_counts=1000, rearm_counts=100)
    f = WallFollower("right", params)
    d = params.turn_delta_units
    mid = (P.too_close_counts + P.too_far_counts) // 2
    f.step(readings("right", mid))
    assert f.action == "straight"
    assert ccw_turn(f.step(readings("right", P.too_close_counts + 1))) == d
    assert ccw_turn(f.step(readings("right", P.too_far_counts - 1))) == -d


def counts_for(heading_deg: float, odometer_mm: float) -> tuple[int, int]:
    """(left, right) encoder counts of a robot at this odometry heading and odometer."""
    import math

    diff = math.radians(heading_deg) * khepera.WHEEL_BASE_MM / khepera.MM_PER_PULSE
    mean = odometer_mm / khepera.MM_PER_PULSE
    return round(mean - diff / 2), round(mean + diff / 2)


def test_heading_rule_needs_the_wheel_counts():
    with pytest.raises(ValueError, match="wheel encoders"):
        WallFollower("right").step(readings("right", 800))
    with pytest.raises(TypeError, match="wheel_counts"):
        WallFollower("right").step(readings("right", 800), (1, 2, 3))
    with pytest.raises(TypeError, match="wheel_counts left"):
        WallFollower("right").step(readings("right", 800), ("a", 2))
    with pytest.raises(TypeError, match="wall_heading_deg"):
        WallFollower("right", wall_heading_deg=float("nan"))
    with pytest.raises(ValueError, match="rule"):
        replace(P, rule="wiggle")


def test_heading_rule_is_mirrored():
    """Left follower with mirrored encoder counts does what the right one does, wheels
    swapped."""
    right, left = WallFollower("right"), WallFollower("left")
    values = [845, 900, 1023, 1023, 950, 800, 700, 600, 640, 20, 0, 0, 300, 700]
    heading = 0.0
    for i, v in enumerate(values):
        c = counts_for(heading, 10.0 * i)
        r = right.step(readings("right", v), c)
        lft = left.step(readings("left", v), (c[1], c[0]))
        assert lft == (r[1], r[0])
        heading += (r[1] - r[0]) * 0.5   # some turning, so the heading term is exercised


def test_heading_rule_aims_by_the_side_reading():
    c = P.cruise_speed_units
    for side, away in (("right", 1), ("left", -1)):   # away from a right wall: ccw
        f = WallFollower(side)
        assert f.step(readings(side, round(P.set_point)), (0, 0)) == (c, c)
        # saturated: aim max_angle_deg away; still pointing along the wall, so turn away hard
        speeds = f.step(readings(side, 1023), (125, 125))
        assert ccw_turn(speeds) * away == P.turn_delta_units
        f = WallFollower(side)
        f.step(readings(side, 500), (0, 0))
        f.step(readings(side, 480), (125, 125))   # far, below the set-point: towards
        assert f.action == "towards"


def test_heading_rule_holds_the_walls_direction_across_an_opening():
    f = WallFollower("right")
    for i in range(10):          # along the wall (odometry heading 0) at the set-point
        f.step(readings("right", round(P.set_point)), counts_for(0.0, 10.0 * i))
    assert abs(f.wall_heading_deg) < 1e-9
    f.step(readings("right", 20), counts_for(0.0, 100.0))
    assert f.state == "opening"
    # across the opening the robot has turned 5 degrees away (ccw): it turns back (cw)
    speeds = f.step(readings("right", 0), counts_for(5.0, 110.0))
    assert f.state == "opening" and ccw_turn(speeds) < 0
    # ... and goes straight on when it points along the wall again
    for i in range(3):
        speeds = f.step(readings("right", 0), counts_for(0.0, 120.0 + 10 * i))
    assert speeds == (P.cruise_speed_units,) * 2


def test_heading_rule_learns_the_encoders_drift():
    """The robot runs straight along the wall (reading steady at the set-point) while its
    unequal wheels make the encoder heading turn 0.03 degrees per mm: the follower learns that
    rate, and then goes on straight instead of chasing the drift."""
    rate = 0.03
    f = WallFollower("right")
    turns = []
    for i in range(400):          # 4 m, 10 mm a step
        at_set_point = readings("right", round(P.set_point))
        speeds = f.step(at_set_point, counts_for(rate * 10.0 * i, 10.0 * i))
        turns.append(ccw_turn(speeds))
    assert f.drift_deg_per_mm == pytest.approx(rate, rel=0.05)
    assert turns[-50:] == [0] * 50
    # handed on to the next follower (after a corner), it needs no learning there
    g = WallFollower("right", wall_heading_deg=90.0, drift_deg_per_mm=f.drift_deg_per_mm)
    assert g.drift_deg_per_mm == f.drift_deg_per_mm and g.wall_heading_deg == 90.0


@BOTH
def test_speeds_stay_in_range_and_whole_units(params):
    import random

    rng = random.Random(2)
    for side in ("left", "right"):
        f = WallFollower(side, params)
        step = Straight(f)
        for _ in range(500):
            r = [rng.randint(0, 1023) for _ in range(8)]
            left, right = step(r)
            assert isinstance(left, int) and isinstance(right, int)
            base = P.move_speed_units if f.slow else P.cruise_speed_units
            assert abs(left - base) + abs(right - base) <= P.turn_delta_units


def test_paper_rule_holds_the_mean_of_the_last_hold_steps_turns():
    f = WallFollower("right", replace(PAPER, hold_steps=1))
    for v in [880, 1010, 900, 1023, 870] * 10:
        f.step(readings("right", v))
    assert len(f._turns) == 1          # only the last turn, not every one


@BOTH
def test_follower_slows_when_something_is_ahead(params):
    f = WallFollower("right", params)
    step = Straight(f)
    step(readings("right", round(P.set_point)))
    assert step(readings("right", round(P.set_point))) == (P.cruise_speed_units,) * 2
    speeds = step(readings("right", round(P.set_point), front=P.slow_ahead_counts))
    assert f.slow and not f.wall_ahead and speeds == (P.move_speed_units,) * 2
    never = WallFollower("right", replace(params, slow_ahead_counts=None))
    step = Straight(never)
    step(readings("right", round(P.set_point)))
    assert step(readings("right", round(P.set_point), front=1000)) == (P.cruise_speed_units,) * 2


def test_diagonal_sensor_turns_away_too():
    f = WallFollower("right", PAPER)
    f.step(readings("right", 450))
    f.step(readings("right", 450, diag=P.diag_too_close_counts + 1))
    assert f.action == "away"


def test_follower_holds_course_through_an_opening_and_reports_wall_back():
    f = WallFollower("right", PAPER)
    below = P.wall_back_counts - 10  # rises, but not to wall_back_counts
    seq = [700, 710, 40, 0, below, 0, 0, 120, 400, 450]
    events = []
    for v in seq:
        speeds = f.step(readings("right", v))
        events.append((f.state, f.opening, f.wall_back, speeds))
    assert events[2][:2] == ("opening", True)
    # no steering towards the vanished wall while the opening lasts (course held); a reading
    # that rises but stays below wall_back_counts does not end it
    assert all(e[3] == (P.cruise_speed_units,) * 2 for e in events[2:7])
    assert all(e[0] == "opening" for e in events[2:7])
    # the wall is back once the reading rises to wall_back_counts (120 here)
    assert [e[2] for e in events] == [True, False, False, False, False, False, False, True,
                                      False, False]
    assert f.detector.detections == detect_openings(seq, P.opening_threshold_counts)


@BOTH
def test_a_drop_that_does_not_go_low_is_not_an_opening_for_the_follower(params):
    f = WallFollower("right", params)
    step = Straight(f)
    states = []
    for v in [850, 860, 550, 540, 530, 600]:   # a drop of 310 (detected), then it stays high
        step(readings("right", v))
        states.append((f.state, f.opening, f.wall_back))
    assert states[2] == ("opening", True, False)
    assert states[3][0] == "opening"
    assert states[4] == ("following", False, True) and f.false_openings == 1
    assert f.detector.detections == [2]        # the detector keeps its exact definition


@BOTH
def test_a_slide_below_slide_counts_is_an_opening_too(params):
    """The wall ends while the robot heads away: the reading slides down in steps below the
    detector's threshold; once below slide_counts the follower calls it an opening anyway."""
    f = WallFollower("right", params)
    step = Straight(f)
    seq = [850, 840, 700, 560, 420, 300, 180, 90, 20]
    events = []
    for v in seq:
        step(readings("right", v))
        events.append((f.opening, f.slid, f.state))
    assert events[7] == (True, True, "opening")
    assert not any(e[0] for e in events[:7]) and not events[8][0]
    assert f.detector.detections == [] == detect_openings(seq, P.opening_threshold_counts)
    # a wall that was never seen high (a far wall just picked up) does not slide
    g = WallFollower("right", params)
    step = Straight(g)
    for v in [80, 120, 90, 60, 40]:
        step(readings("right", v))
        assert not g.opening
    # and the rule can be switched off
    h = WallFollower("right", replace(params, slide_counts=None))
    step = Straight(h)
    assert not any(step(readings("right", v)) and h.opening for v in seq)


def test_after_a_false_opening_a_slide_still_counts():
    """A drop that did not go low (a false opening) followed by the wall ending in small
    steps: the slide is an opening (the wall was there just before)."""
    f = WallFollower("right")
    step = Straight(f)
    seq = [1000, 1010, 730, 650, 560, 384, 179, 28, 5]
    hits = []
    for v in seq:
        step(readings("right", v))
        hits.append((f.opening, f.slid))
    assert f.false_openings == 1
    assert hits.index((True, True)) == 7


def test_new_follower_seeks_before_following():
    f = WallFollower("left", PAPER)
    c = P.cruise_speed_units
    for _ in range(5):  # a gentle bend towards the (left) wall side: the right wheel faster
        assert f.step(readings("left", 0)) == (c, c + P.seek_turn_units)
        assert f.state == "seeking" and not f.opening
    f.step(readings("left", 400))
    assert f.state == "following" and f.wall_back


@BOTH
def test_wall_ahead_flag(params):
    f = WallFollower("right", params)
    step = Straight(f)
    step(readings("right", 500, front=P.wall_ahead_counts - 1))
    assert not f.wall_ahead
    step(readings("right", 500, front=P.wall_ahead_counts))
    assert f.wall_ahead


@BOTH
def test_follower_streaming_detector_matches_array_form_on_long_sequence(params):
    import random

    rng = random.Random(11)
    seq = [max(0, min(1023, rng.choice([0, 450, 450, 450, 600]) + round(rng.gauss(0, 30))))
           for _ in range(500)]
    f = WallFollower("left", params)
    step = Straight(f)
    hits = []
    for i, v in enumerate(seq):
        step(readings("left", v))
        if f.opening:
            hits.append(i)
    assert hits == detect_openings(seq, P.opening_threshold_counts, P.rearm_counts)


def test_bad_arguments():
    with pytest.raises(ValueError, match="side"):
        WallFollower("up")
    with pytest.raises(ValueError, match="8 proximity"):
        WallFollower("left", PAPER).step([1, 2, 3])
    with pytest.raises(TypeError):
        WallFollower("left", PAPER).step([0, 0, 0, 0, 0, "x", 0, 0])
    with pytest.raises(ValueError):
        replace(P, too_far_counts=P.too_close_counts)
    with pytest.raises(TypeError):
        replace(P, cruise_speed_units=4.5)
    with pytest.raises(ValueError):
        replace(P, turn_delta_units=P.cruise_speed_units + 1)
    with pytest.raises(ValueError):
        replace(P, corner_advance_mm=-1)
    for name, bad in (("drift_steps", 0), ("reads_per_step", 0), ("hold_steps", -1),
                      ("confirm_steps", -5), ("find_max_steps", 0)):
        with pytest.raises(ValueError, match=name):
            replace(P, **{name: bad})
    with pytest.raises(TypeError, match="drift_steps"):
        replace(P, drift_steps=2.5)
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
        follow_wall(NoRobot(), "right", follower=WallFollower("left", PAPER))


# ---- in the simulator (seeded, noise on, short) --------------------------------------------

def mirror(walls):
    return [((a[0], -a[1]), (b[0], -b[1])) for a, b in walls]


def heading_near(actual_deg, expected_deg, tol_deg):
    return abs((actual_deg - expected_deg + 180) % 360 - 180) <= tol_deg


@pytest.mark.parametrize("heading, side, corner_mm", [("cw", "right", 164), ("ccw", "left", 490)])
def test_follow_wall_stops_at_the_first_corner(heading, side, corner_mm):
    # from office 101's door the first place is corner A (cw) or corner D (ccw)
    with bard_lab.connect("sim", seed=1, start=(101, heading)) as robot:
        result = follow_wall(robot, side, until={"opening"}, max_s=15)
        truth = robot.truth()
    assert result.reason == "opening"
    assert abs(result.distance_mm - corner_mm) <= 25
    assert not truth.contact
    assert result.opening_indices() == [len(result.samples) - 1]
    times = [s.t_s for s in result.samples]
    assert times == sorted(times) and result.duration_s > 0
    # the follower's streaming detector saw what the array form sees on the same readings
    assert result.follower.detector.detections == detect_openings(
        result.side_readings(), P.opening_threshold_counts)


def test_follow_wall_is_repeatable_and_honours_limits():
    def run(**kw):
        with bard_lab.connect("sim", seed=7, start=(102, "cw")) as robot:
            return follow_wall(robot, "right", until=(), **kw)

    a, b = run(max_s=2.0), run(max_s=2.0)
    assert a.reason == "time_limit" and 1.9 <= a.duration_s <= 2.3
    assert [s.proximity for s in a.samples] == [s.proximity for s in b.samples]
    c = run(max_mm=50.0)
    assert c.reason == "distance_limit" and 50.0 <= c.distance_mm <= 65.0
    d = run(max_s=5.0, on_step=lambda s: len(s.proximity) == 8 and s.t_s > 1.0)
    assert d.reason == "callback" and d.samples[-1].t_s > 1.0


@pytest.mark.parametrize("side", ["right", "left"])
def test_outside_corner(side):
    walls = [((0, 0), (300, 0)), ((300, 0), (300, -300))]
    world = World(walls=walls if side == "right" else mirror(walls))
    y = 55 if side == "right" else -55
    with bard_lab.connect("sim", world=world, seed=3, pose=(50, y, 0)) as robot:
        first = follow_wall(robot, side, until={"opening"}, max_s=10, stop=False)
        cross = cross_opening(robot, side, first.follower)
        corner = turn_corner(robot, side, "outside", cross.gap_mm)
        follow_wall(robot, side, until=(), max_mm=120, follower=corner.follower)
        t = robot.truth()
    assert first.reason == "opening" and cross.kind == "corner" and corner.found_wall
    # going down (right) or up (left) the far face of the wall, beside it
    assert heading_near(t.heading_deg, 270 if side == "right" else 90, 12)
    assert 325 <= t.x_mm <= 375 and not t.contact


@pytest.mark.parametrize("side", ["right", "left"])
def test_inside_corner(side):
    walls = [((0, 0), (0, 400)), ((0, 0), (400, 0))]
    world = World(walls=walls if side == "right" else mirror(walls))
    pose = (55, 300, 270) if side == "right" else (55, -300, 90)
    with bard_lab.connect("sim", world=world, seed=3, pose=pose) as robot:
        first = follow_wall(robot, side, until={"wall_ahead"}, max_s=10)
        corner = turn_corner(robot, side, "inside")
        follow_wall(robot, side, until=(), max_mm=120, follower=corner.follower)
        t = robot.truth()
    assert first.reason == "wall_ahead" and corner.found_wall
    assert heading_near(t.heading_deg, 0, 15)           # along the wall that was ahead
    assert 35 <= abs(t.y_mm) <= 75 and not t.contact    # beside it, not touching


@pytest.mark.parametrize("side", ["right", "left"])
def test_inside_corner_come_in_too_close_backs_off_first(side):
    """Facing the wall ahead at 10 mm (front saturated): the robot backs off before turning,
    so the wall that was ahead ends up beside it at a following distance, not touching."""
    walls = [((0, 0), (0, 400)), ((0, 0), (400, 0))]
    world = World(walls=walls if side == "right" else mirror(walls))
    pose = (50, 38, 270) if side == "right" else (50, -38, 90)
    with bard_lab.connect("sim", world=world, seed=3, pose=pose) as robot:
        assert min(robot.proximity()[2:4]) == 1023
        corner = turn_corner(robot, side, "inside")
        t = robot.truth()
    assert corner.found_wall and heading_near(t.heading_deg, 0, 8) and not t.contact
    assert world.clearance_mm(t.x_mm, t.y_mm) - khepera.RADIUS_MM >= 15


@pytest.mark.parametrize("office, heading, side", [(102, "cw", "right"), (103, "ccw", "left")])
def test_enter_and_exit_office(office, heading, side):
    with bard_lab.connect("sim", seed=2, start=(office, heading)) as robot:
        h0 = robot.truth().heading_deg
        # the start pose is at the door's centre: as far past the detection as door_centre_mm
        visit = enter_office(robot, side, travelled_mm=P.door_centre_mm)
        inside = robot.truth()
        now = exit_office(robot, visit, "same")
        out = robot.truth()
    assert inside.office == office and not inside.contact and visit.entered_mm > 60
    assert now == side and out.office is None and not out.contact
    assert heading_near(out.heading_deg, h0, 10)


def test_exit_office_reverse_and_turn_around():
    with bard_lab.connect("sim", seed=2, start=(102, "cw")) as robot:
        h0 = robot.truth().heading_deg
        visit = enter_office(robot, "right", travelled_mm=P.door_centre_mm)
        assert exit_office(robot, visit, "reverse") == "left"
        assert heading_near(robot.truth().heading_deg, h0 + 180, 10)
        assert turn_around(robot, "left") == "right"
        assert heading_near(robot.truth().heading_deg, h0, 12)
        assert not robot.truth().contact
    with pytest.raises(ValueError):
        exit_office(robot, visit, "sideways")


@pytest.mark.parametrize("side", ["right", "left"])
def test_find_wall_then_aligned(side):
    world = World(walls=[((-1000, 0), (1000, 0))])
    # 120 mm from a wall, facing along it: nothing in view until the search turns towards it
    y = 120 if side == "right" else -120
    with bard_lab.connect("sim", world=world, seed=4, pose=(0, y, 0)) as robot:
        found = find_wall(robot, side)
        t = robot.truth()
    s, _ = side_sensors(side)
    assert found.found and found.steps >= 1 and not t.contact
    assert found.readings[s] >= P.wall_seen_counts
    front = max(found.readings[khepera.FRONT_LEFT], found.readings[khepera.FRONT_RIGHT])
    assert front < P.wall_ahead_counts
    # turned parallel to the wall (the scan for the side reading's peak), ready to follow it
    assert heading_near(t.heading_deg, 0, 6)
    no_scan = replace(P, align_scan_deg=0)
    with bard_lab.connect("sim", world=world, seed=4, pose=(0, y, 0)) as robot:
        find_wall(robot, side, no_scan)
        assert not heading_near(robot.truth().heading_deg, 0, 6)   # the coarse turn alone


@pytest.mark.parametrize("heading, side, seed", [("cw", "right", 1004), ("ccw", "left", 1000)])
def test_follow_block_meets_each_place_once(heading, side, seed):
    world = World.load("bard")
    expected = ["corner", "door"] * 4    # from 101: A 102 B 103 C 104 D 101 (or D 104 C ...)
    with bard_lab.connect("sim", world=world, seed=seed, start=(101, heading)) as robot:
        touched = []
        run = follow_block(robot, side, max_s=80, max_places=8,
                           on_step=lambda s: touched.append(robot.truth().contact))
    assert [e.kind for e in run.places] == expected
    assert run.reason == "places" and not any(touched)
    assert all(45 <= e.gap_mm <= 100 for e in run.places if e.kind == "door")
