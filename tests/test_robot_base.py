"""The Robot base class: argument checks, moves built on the primitives, stop-on-exit registry.

Uses a minimal in-test robot whose wheels integrate the commanded speed over its own clock, so
these tests do not depend on any backend.
"""

from __future__ import annotations

import gc
import math

import pytest

from bard_lab import khepera
from bard_lab.errors import MotionTimeout, RobotClosedError
from bard_lab.robot import Robot, open_robots, stop_all


class WheelRobot(Robot):
    """Each read advances a 10 ms clock and moves the wheels by speed * 1 pulse per 10 ms."""

    def __init__(self, stuck: bool = False) -> None:
        super().__init__()
        self.speeds = (0, 0)
        self.counts = [0, 0]
        self.t = 0.0
        self.stuck = stuck
        self.commands: list[tuple[int, int]] = []
        self.leds = [False, False]
        self.released = False

    def _tick(self) -> None:
        self.t += 0.01
        if not self.stuck:
            self.counts[0] += self.speeds[0]
            self.counts[1] += self.speeds[1]

    def _set_speed(self, left: int, right: int) -> None:
        self.speeds = (left, right)
        self.commands.append((left, right))

    def proximity(self) -> list[int]:
        return [0] * 8

    def ambient(self) -> list[int]:
        return [500] * 8

    def wheel_counts(self) -> tuple[int, int]:
        self._tick()
        return (self.counts[0], self.counts[1])

    def reset_wheel_counts(self) -> None:
        self.counts = [0, 0]

    def wheel_speeds(self) -> tuple[int, int]:
        return self.speeds

    def _led(self, index: int, on: bool) -> None:
        self.leds[index] = on

    def version(self) -> tuple[str, str]:
        return ("test", "5.01")

    def sleep(self, seconds: float) -> None:
        self.t += seconds

    @property
    def time(self) -> float:
        return self.t

    def _close(self) -> None:
        self.released = True


@pytest.mark.parametrize(
    ("left", "right", "error", "words"),
    [
        (128, 0, ValueError, "out of range"),
        (0, -128, ValueError, "out of range"),
        (1.5, 0, TypeError, "whole number"),
        ("5", 0, TypeError, "whole number"),
        (True, 0, TypeError, "whole number"),
    ],
)
def test_set_speed_rejects_bad_values(left, right, error, words):
    robot = WheelRobot()
    with pytest.raises(error, match=words):
        robot.set_speed(left, right)
    assert robot.commands == []


def test_set_speed_accepts_limits_and_numpy_ints():
    np = pytest.importorskip("numpy")
    robot = WheelRobot()
    robot.set_speed(khepera.MAX_SPEED_UNITS, -khepera.MAX_SPEED_UNITS)
    robot.set_speed(np.int64(3), np.int16(-4))
    assert robot.commands == [(127, -127), (3, -4)]
    assert all(type(v) is int for v in robot.commands[-1])


def test_move_forward_reaches_distance_and_stops():
    robot = WheelRobot()
    robot.move_forward(40)  # 500 pulses
    left, right = robot.counts
    assert abs(left - 500) <= 2 and abs(right - 500) <= 2
    assert robot.speeds == (0, 0)


def test_move_backward_and_turns_use_opposite_wheels():
    robot = WheelRobot()
    robot.move_forward(-8)
    assert robot.counts[0] < 0 and robot.counts[1] < 0
    robot.reset_wheel_counts()
    robot.turn_right(180)
    arc = math.pi * khepera.WHEEL_BASE_MM / 2 / khepera.MM_PER_PULSE  # about 1041 pulses
    assert robot.counts[0] == pytest.approx(arc, abs=3)
    assert robot.counts[1] == pytest.approx(-arc, abs=3)
    robot.reset_wheel_counts()
    robot.turn_left(90)
    assert robot.counts[0] < 0 < robot.counts[1]


def test_stalled_move_times_out_and_stops():
    robot = WheelRobot(stuck=True)
    with pytest.raises(MotionTimeout, match="stalled"):
        robot.move_forward(10)
    assert robot.speeds == (0, 0)


def test_bad_move_arguments():
    robot = WheelRobot()
    with pytest.raises(ValueError, match="finite"):
        robot.turn_left(float("nan"))
    with pytest.raises(ValueError, match="positive"):
        robot.move_forward(10, speed_units=-3)


def test_led_checks_index():
    robot = WheelRobot()
    robot.led(1, True)
    assert robot.leds == [False, True]
    with pytest.raises(ValueError, match="LEDs 0 and 1"):
        robot.led(2, True)
    with pytest.raises(TypeError):
        robot.led("0", True)


def test_context_manager_stops_and_closes_even_on_error():
    with pytest.raises(RuntimeError):
        with WheelRobot() as robot:
            robot.set_speed(10, 10)
            raise RuntimeError("student bug")
    assert robot.speeds == (0, 0) and robot.released and robot.closed
    with pytest.raises(RobotClosedError, match="closed"):
        robot.set_speed(1, 1)
    robot.close()  # closing twice is harmless


def test_stop_all_stops_every_open_robot():
    a, b = WheelRobot(), WheelRobot()
    a.set_speed(5, 5)
    b.set_speed(-5, 5)
    assert {a, b} <= set(open_robots())
    assert stop_all() >= 2
    assert a.speeds == (0, 0) and b.speeds == (0, 0)
    a.close()
    assert a not in open_robots()
    b.close()


def test_garbage_collection_stops_the_motors():
    robot = WheelRobot()
    robot.set_speed(20, 20)
    commands = robot.commands  # keep the log, not the robot
    del robot
    gc.collect()
    assert commands[-1] == (0, 0)
