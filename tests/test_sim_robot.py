"""SimRobot through the one robot API: options, bad input, link clock, truth, lifecycle."""

from __future__ import annotations

import math

import pytest

import bard_lab
from bard_lab import khepera
from bard_lab.errors import RobotClosedError
from bard_lab.sim import SimRobot, Truth, World


def test_connect_sim_gives_a_simrobot_at_the_first_office():
    with bard_lab.connect("sim") as robot:
        assert isinstance(robot, SimRobot)
        assert robot.world.name == "bard" and robot.seed == 0 and robot.noise
        assert robot.baud == khepera.DEFAULT_BAUD
        truth = robot.truth()
        assert isinstance(truth, Truth)
        assert (truth.x_mm, truth.y_mm, truth.heading_deg) == robot.world.start_pose(101, "cw")
        assert truth.right == "door:101"


def test_custom_world_and_exact_pose():
    world = World(walls=[((0, 0), (0, 500))])
    with bard_lab.connect("sim", world=world, pose=(60.0, 250.0, 90.0), noise=False) as robot:
        truth = robot.truth()
        assert (truth.x_mm, truth.y_mm, truth.heading_deg) == (60.0, 250.0, 90.0)
        assert truth.left == "wall" and truth.right == "none"
        values = robot.proximity()
        assert values[0] > 0 and values[5] == 0


@pytest.mark.parametrize("name", ["bard", "bard8", "lshape"])
def test_every_shipped_world_starts_at_every_office(name):
    world = World.load(name)
    for office in world.offices:
        for heading in ("cw", "ccw"):
            robot = SimRobot(world=name, start=(office, heading), noise=False)
            side = "right" if heading == "cw" else "left"
            assert getattr(robot.truth(), side) == f"door:{office}"
            robot.close()


def test_world_by_path(tmp_path):
    from bard_lab.sim.world import WORLDS_DIR

    path = tmp_path / "mine.json"
    path.write_text((WORLDS_DIR / "lshape.json").read_text())
    robot = SimRobot(world=str(path), start=(102, "ccw"))
    assert robot.world.name == "lshape"
    robot.close()


@pytest.mark.parametrize(
    ("options", "error", "message"),
    [
        ({"world": "atlantis"}, ValueError, "unknown world 'atlantis'"),
        ({"world": 42}, TypeError, "world must be a name"),
        ({"pose": (1.0, 2.0)}, ValueError, r"pose must be \(x_mm, y_mm, heading_deg\)"),
        ({"pose": "100,100,0"}, ValueError, "pose must be"),
        ({"pose": (100.0, "a", 0.0)}, ValueError, "pose y_mm must be a number"),
        ({"pose": (100.0, 100.0, math.nan)}, ValueError, "pose heading_deg must be finite"),
        ({"pose": (10.0, 10.0, 0.0)}, ValueError, "over a wall"),
        ({"pose": (-500.0, 0.0, 0.0)}, ValueError, "outside the walls of world 'bard'"),
        ({"pose": (300.0, 700.0, 0.0), "start": (101, "cw")}, ValueError, "either pose"),
        ({"start": (101, "up")}, ValueError, "heading must be 'cw' or 'ccw'"),
        ({"start": (199, "cw")}, ValueError, "no office 199"),
        ({"start": 101}, ValueError, r"start must be \(office"),
        ({"seed": -1}, ValueError, "seed must be a non-negative int"),
        ({"seed": 1.5}, ValueError, "seed must be"),
        ({"noise": "yes"}, TypeError, "noise must be True or False"),
        ({"baud": 1234}, ValueError, "not a Khepera rate"),
        ({"baud": "9600"}, TypeError, "baud must be an int"),
        ({"colour": "red"}, TypeError, "colour"),
    ],
)
def test_bad_options_raise_clear_errors(options, error, message):
    with pytest.raises(error, match=message):
        SimRobot(**options)


def test_world_without_offices_needs_a_pose():
    with pytest.raises(ValueError, match="has no offices: give pose"):
        SimRobot(world=World(walls=[((0, 0), (100, 0))]))


def test_bad_speeds_and_sleeps():
    robot = SimRobot(noise=False)
    with pytest.raises(ValueError, match="out of range"):
        robot.set_speed(128, 0)
    with pytest.raises(TypeError, match="whole number"):
        robot.set_speed(1.5, 0)
    with pytest.raises(ValueError, match="non-negative"):
        robot.sleep(-1)
    with pytest.raises(TypeError, match="number of seconds"):
        robot.sleep("1")
    with pytest.raises(ValueError, match="over a wall"):
        robot.place(130.0, 130.0, 0.0)
    robot.close()


def test_link_time_of_each_command_at_9600_baud():
    robot = SimRobot(noise=False)
    per_char = khepera.line_time_s(1, 9600)
    steps = [
        (lambda: robot.set_speed(10, -5), len("D,10,-5\n") + len("d\r\n")),
        (lambda: robot.wheel_counts(), None),
        (lambda: robot.reset_wheel_counts(), len("G,0,0\n") + len("g\r\n")),
        (lambda: robot.led(1, True), len("L,1,1\n") + len("l\r\n")),
        (lambda: robot.version(), len("B\n") + len("b,0.00,5.01\r\n")),
    ]
    for call, chars in steps:
        before = robot.time
        result = call()
        if chars is None:                             # H: the reply length depends on counts
            chars = len("H\n") + len(f"h,{result[0]},{result[1]}\r\n")
        assert robot.time - before == pytest.approx(chars * per_char)
    before = robot.time
    robot.sleep(0.25)
    assert robot.time == pytest.approx(before + 0.25)
    assert robot.version() == khepera.VIRTUAL_VERSION
    assert robot.leds == [False, True]
    robot.close()


def test_higher_baud_makes_the_same_loop_take_less_simulated_time():
    times = {}
    for baud in (9600, 38400):
        robot = SimRobot(noise=False, baud=baud)
        for _ in range(50):
            robot.version()
            robot.set_speed(5, 5)
        times[baud] = robot.time
        robot.close()
    assert times[9600] == pytest.approx(4 * times[38400], rel=0.01)


def test_reset_wheel_counts():
    robot = SimRobot(noise=False, baud=0)
    robot.set_speed(10, 10)
    robot.sleep(0.5)
    assert robot.wheel_counts() == (500, 500)
    robot.reset_wheel_counts()
    assert robot.wheel_counts() == (0, 0)
    robot.close()


def test_truth_along_the_north_corridor():
    # clockwise from 101's door: the door, then the block wall, then the wall ends at corner A
    robot = SimRobot(start=(101, "cw"), noise=False, baud=0)
    seen = []
    robot.set_speed(10, 10)
    for _ in range(40):
        robot.sleep(0.1)
        right = robot.truth().right
        if not seen or seen[-1] != right:
            seen.append(right)
    assert seen[:3] == ["door:101", "wall", "corner:A"]


def test_closed_robot_refuses_commands():
    robot = SimRobot(noise=False)
    robot.close()
    assert robot.closed
    for call in (robot.proximity, robot.ambient, robot.wheel_counts, robot.version,
                 lambda: robot.set_speed(1, 1), lambda: robot.sleep(1)):
        with pytest.raises(RobotClosedError):
            call()
    robot.close()                                     # twice is fine


def test_leaving_the_with_block_stops_the_motors():
    with SimRobot(noise=False, baud=0) as robot:
        robot.set_speed(10, 10)
    assert robot.closed
    assert robot.body._cmd_left_mm_s == 0.0 and robot.body._cmd_right_mm_s == 0.0
    x = robot.truth().x_mm
    robot.body.advance_to(robot.time + 1.0)         # the world goes on; the robot stays put
    assert robot.truth().x_mm == x
