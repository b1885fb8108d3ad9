"""Drive model and collisions: odometry, drift, walls are solid, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bard_lab import khepera
from bard_lab.sim import SimRobot, World
from bard_lab.sim.physics import distance_to_walls

OPEN = World(walls=[((-2000, -2000), (2000, -2000))], name="open floor")


def open_robot(noise: bool, seed: int = 0, heading: float = 0.0) -> SimRobot:
    return SimRobot(world=OPEN, pose=(0.0, 0.0, heading), noise=noise, seed=seed, baud=0)


def test_straight_line_without_noise_matches_odometry():
    robot = open_robot(noise=False)
    robot.set_speed(10, 10)                       # 80 mm/s
    robot.sleep(5.0)
    left, right = robot.wheel_counts()
    truth = robot.truth()
    assert left == right == 5000                  # 400 mm / 0.08 mm
    assert truth.x_mm == pytest.approx(khepera.pulses_to_mm(left), abs=1e-6)
    assert truth.y_mm == pytest.approx(0.0, abs=1e-9)
    assert robot.wheel_speeds() == (10, 10)


def test_arc_without_noise_matches_dead_reckoning():
    robot = open_robot(noise=False)
    robot.set_speed(6, 12)
    robot.sleep(3.0)
    left, right = robot.wheel_counts()
    dl, dr = khepera.pulses_to_mm(left), khepera.pulses_to_mm(right)
    dtheta = (dr - dl) / khepera.WHEEL_BASE_MM
    radius = (dl + dr) / 2 / dtheta
    truth = robot.truth()
    assert math.radians(truth.heading_deg) == pytest.approx(dtheta, abs=1e-6)
    # exact circle through the start, tangent to +x
    assert truth.x_mm == pytest.approx(radius * math.sin(dtheta), abs=0.5)
    assert truth.y_mm == pytest.approx(radius * (1 - math.cos(dtheta)), abs=0.5)


def test_spin_on_the_spot_without_noise():
    # the moves poll the encoders, so they need the link's time to pass: default baud
    robot = SimRobot(world=OPEN, pose=(0.0, 0.0, 0.0), noise=False)
    robot.turn_left(90)
    truth = robot.truth()
    left, right = robot.wheel_counts()
    assert left == -right
    # the on-board controller stops each wheel when its counter reads the target ...
    arc = round(math.radians(90) * khepera.WHEEL_BASE_MM / 2 / khepera.MM_PER_PULSE)
    assert (left, right) == (-arc, arc)
    # ... and without noise the heading is what the encoders say, to their resolution (the
    # profile runs below one pulse a step, so each wheel is within half a pulse of its count)
    encoder_deg = math.degrees(khepera.pulses_to_mm(right - left) / khepera.WHEEL_BASE_MM)
    half_pulse_deg = math.degrees(khepera.pulses_to_mm(1.0) / khepera.WHEEL_BASE_MM)
    assert truth.heading_deg == pytest.approx(encoder_deg, abs=half_pulse_deg)
    assert truth.heading_deg == pytest.approx(90.0, abs=0.2)
    assert math.hypot(truth.x_mm, truth.y_mm) < 1e-6


def test_open_loop_straight_line_drifts_with_noise():
    drifts = []
    for seed in range(4):
        robot = open_robot(noise=True, seed=seed)
        robot.set_speed(10, 10)
        robot.sleep(10.0)                          # 800 mm
        truth = robot.truth()
        drifts.append(truth.y_mm)
        assert 700 < truth.x_mm < 900
        # the encoders do not see the drift: they say nearly straight
        left, right = robot.wheel_counts()
        assert abs(left - right) < 0.02 * left
    assert all(abs(d) > 2.0 for d in drifts)       # every robot drifts off the line ...
    assert len({round(d, 3) for d in drifts}) == 4  # ... each its own way


def test_noise_off_is_exact_and_repeatable():
    a, b = open_robot(noise=False, seed=1), open_robot(noise=False, seed=2)
    for robot in (a, b):
        robot.set_speed(7, -3)
        robot.sleep(2.0)
    assert a.truth() == b.truth()                   # noise off: the seed does not matter


def _scripted_run(seed: int) -> list:
    robot = SimRobot(world="bard", seed=seed, start=(101, "cw"))
    out = []
    for i in range(150):
        p = robot.proximity()
        out.append(tuple(p))
        robot.set_speed(8 + (p[5] - 500) // 200, 8 - (p[5] - 500) // 200)
        if i % 50 == 0:
            out.append(robot.truth())
    out.append(robot.wheel_counts())
    out.append(tuple(robot.ambient()))
    out.append(robot.truth())
    return out


def test_same_seed_same_run_bit_for_bit():
    assert _scripted_run(7) == _scripted_run(7)
    assert _scripted_run(7) != _scripted_run(8)


# ---- collisions ----------------------------------------------------------------------------
BOX = World(walls=[((0, 0), (300, 0)), ((300, 0), (300, 300)), ((300, 300), (0, 300)),
                   ((0, 300), (0, 0))], name="box")


def _min_clearance_while(robot: SimRobot, seconds: float) -> float:
    worst = math.inf
    for _ in range(int(seconds / 0.05)):
        robot.sleep(0.05)
        t = robot.truth()
        here = distance_to_walls(np.array([t.x_mm]), np.array([t.y_mm]), robot.world)
        worst = min(worst, float(here[0]))
    return worst


@pytest.mark.parametrize("heading", [0.0, 30.0, 90.0, 135.0, 225.0])
def test_walls_are_solid_even_at_full_speed(heading):
    robot = SimRobot(world=BOX, pose=(150, 150, heading), noise=True, seed=3, baud=0)
    robot.set_speed(khepera.MAX_SPEED_UNITS, khepera.MAX_SPEED_UNITS)
    worst = _min_clearance_while(robot, 3.0)
    assert worst >= khepera.RADIUS_MM - 0.5
    assert robot.truth().contact


def test_head_on_into_a_wall_stops_and_the_encoders_stall():
    robot = SimRobot(world=BOX, pose=(150, 150, 0.0), noise=False, baud=0)
    robot.set_speed(20, 20)
    robot.sleep(2.0)                               # reaches the wall at x = 300 - 27.5
    t1, c1 = robot.truth(), robot.wheel_counts()
    robot.sleep(1.0)
    t2, c2 = robot.truth(), robot.wheel_counts()
    assert t1.contact and t2.contact
    assert t2.x_mm == pytest.approx(300 - khepera.RADIUS_MM, abs=0.5)
    assert abs(t2.y_mm - t1.y_mm) < 0.5           # head-on: friction holds it
    assert abs(c2[0] - c1[0]) < 10                 # the wheels stall
    assert robot.wheel_speeds() == (0, 0)


def test_glancing_blow_slides_along_the_wall():
    robot = SimRobot(world=BOX, pose=(150, 20 + khepera.RADIUS_MM, 30.0), noise=False, baud=0)
    robot.set_speed(20, 20)
    robot.sleep(1.5)
    y1 = robot.truth().y_mm
    robot.sleep(1.0)
    t = robot.truth()
    assert t.contact
    assert t.x_mm == pytest.approx(300 - khepera.RADIUS_MM, abs=0.5)
    assert t.y_mm - y1 > 20                        # it keeps going, along the wall


def test_robot_fits_through_a_door_and_back():
    robot = SimRobot(world="bard", start=(101, "cw"), noise=False)
    robot.turn_right(90)                           # face the door of 101
    robot.move_forward(120)
    assert robot.truth().office == 101
    robot.move_forward(-120)
    truth = robot.truth()
    assert truth.office is None and not truth.contact
