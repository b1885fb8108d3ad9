"""The two halves against each other: KRobot driving the virtual Khepera over a pty and TCP."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

import bard_lab
from bard_lab import khepera
from bard_lab.protocol import RejectedCommand
from bard_lab.serial_robot import KRobot, LinkLost, PortBusy
from bard_lab.sim.server import KheperaEngine, PtyServer, TcpServer, start_in_thread


def _start(kind: str, baud: int = 0, **sim):
    sim.setdefault("seed", 2)
    sim.setdefault("noise", False)
    engine = KheperaEngine.create(**sim)
    server = PtyServer(engine, baud=baud) if kind == "pty" else TcpServer(engine, baud=baud)
    thread = start_in_thread(server)
    return server, thread


@pytest.fixture(params=["pty", "tcp"])
def served(request):
    server, thread = _start(request.param)
    yield server
    server.close()
    thread.join(2)


def test_every_robot_method_over_the_wire(served):
    engine = served.engine
    with bard_lab.connect(served.connect_string, timeout_s=1.0) as robot:
        assert isinstance(robot, KRobot)
        assert robot.version() == khepera.VIRTUAL_VERSION
        readings = robot.proximity()
        assert len(readings) == 8 and all(0 <= v <= 1023 for v in readings)
        assert all(abs(v - khepera.AMBIENT_DARK) < 60 for v in robot.ambient())
        robot.reset_wheel_counts()
        robot.set_speed(10, -10)
        robot.sleep(0.3)
        left, right = robot.wheel_counts()
        assert left > 150 and right < -150 and left == -right  # noise off: a clean spin
        assert robot.wheel_speeds() == (10, -10)
        robot.stop()
        robot.sleep(0.05)  # E measures the last 10 ms step
        assert robot.wheel_speeds() == (0, 0)
        robot.led(0, True)
        assert engine.robot.leds[0] is True
        robot.led(0, False)
        assert engine.robot.leds[0] is False
    assert engine.commanded == (0, 0)


def test_moves_built_on_the_primitives_run_in_real_time(served):
    robot = KRobot(served.connect_string)
    x0 = served.engine.robot.truth().x_mm, served.engine.robot.truth().y_mm
    t0 = time.monotonic()
    robot.move_forward(24, speed_units=15)  # 300 pulses at 1500 pulses/s: about 0.2 s
    elapsed = time.monotonic() - t0
    truth = served.engine.robot.truth()
    moved = ((truth.x_mm - x0[0]) ** 2 + (truth.y_mm - x0[1]) ** 2) ** 0.5
    assert moved == pytest.approx(24, abs=3)
    assert elapsed >= 0.19  # the virtual robot takes the time the real one would
    heading = truth.heading_deg
    robot.turn_left(90, speed_units=15)
    turned = (served.engine.robot.truth().heading_deg - heading) % 360
    assert turned == pytest.approx(90, abs=6)
    robot.close()


def test_the_whole_command_set_over_the_wire(served):
    robot = KRobot(served.connect_string)
    robot.set_speed_pid(3800, 800, 100)
    robot.set_position_pid(3000, 20, 4000)
    assert served.engine.speed_pid == (3800, 800, 100)
    robot.set_profile(40, 128, 40, 128)
    robot.reset_wheel_counts()
    robot.move_to(400, 400)
    assert robot.status()[0] == 0  # on its way
    deadline = time.monotonic() + 3
    while robot.status()[0] == 0 and time.monotonic() < deadline:
        time.sleep(0.02)
    k = robot.status()
    assert (k[0], k[1], k[3], k[4]) == (1, 0, 1, 0)
    left, right = robot.wheel_counts()
    assert abs(left - 400) <= 1 and abs(right - 400) <= 1
    robot.set_pwm(255, 255)
    time.sleep(0.05)  # E measures the last 10 ms step
    assert robot.wheel_speeds() == (khepera.MAX_SPEED_UNITS, khepera.MAX_SPEED_UNITS)
    robot.stop()
    assert 0 <= robot.analog(0) <= 1023
    robot.write_bus(99, 10)
    assert robot.read_bus(10) == 99
    with pytest.raises(RejectedCommand, match="error reply"):
        robot.turret(1, "B")
    assert robot.command("G", 5, 6) == () and robot.wheel_counts() == (5, 6)
    robot.close()


def test_a_second_krobot_is_refused_while_one_is_connected(served):
    first = KRobot(served.connect_string)
    with pytest.raises(PortBusy):
        KRobot(served.connect_string, timeout_s=0.3)
    assert first.version() == khepera.VIRTUAL_VERSION  # the first one is unharmed
    first.close()
    second = KRobot(served.connect_string)  # and then it is the next one's turn
    second.close()


def test_a_client_killed_while_driving_leaves_a_stopped_robot(served):
    """The client process dies without sending the stop command (os._exit skips every hook)."""
    code = (
        "import os, time, bard_lab\n"
        f"r = bard_lab.connect({served.connect_string!r})\n"
        "r.set_speed(20, 20)\n"
        "time.sleep(0.2)\n"
        "os._exit(0)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
    deadline = time.monotonic() + 2
    while served.engine.busy() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert not served.engine.busy()
    robot = KRobot(served.connect_string)
    first = robot.wheel_counts()
    time.sleep(0.1)
    assert robot.wheel_counts() == first and first[0] > 0
    robot.close()


def test_server_going_away_is_link_lost():
    server, thread = _start("tcp")
    robot = KRobot(server.connect_string, timeout_s=0.3)
    server.close()
    thread.join(2)
    with pytest.raises(LinkLost):
        robot.proximity()
    with pytest.warns(RuntimeWarning):
        robot.close()


def test_baud_emulated_reads_never_beat_the_line():
    """Each read takes at least the line time of its own bytes (never early), at two rates."""
    from bard_lab.protocol import KHEPERA

    for baud in (38400, 19200):
        server, thread = _start("pty", baud=baud, noise=True)
        try:
            robot = KRobot(server.connect_string)
            for _ in range(15):
                t0 = time.perf_counter()
                values = robot.proximity()
                took = time.perf_counter() - t0
                n_chars = len(b"N\n") + len(KHEPERA.encode_reply("N", values))
                assert took >= khepera.line_time_s(n_chars, baud)
            robot.close()
        finally:
            server.close()
            thread.join(2)
