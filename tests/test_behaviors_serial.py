"""The behaviours over the serial link: the same wall follower drives a virtual Khepera (the
simulator behind the real protocol on a local TCP port, in real time) through KRobot, exactly
as it would drive a Khepera on a serial port."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

import bard_lab
from bard_lab.behaviors import follow_wall
from bard_lab.serial_robot import KRobot
from bard_lab.sim.server import KheperaEngine, TcpServer, start_in_thread


@pytest.fixture
def server() -> Iterator[TcpServer]:
    srv = TcpServer(KheperaEngine.create(seed=1, start=(101, "cw")), port=0, baud=0)
    thread = start_in_thread(srv)
    try:
        yield srv
    finally:
        if not srv.engine.robot.closed:
            srv.close()
        thread.join(5)


def test_follow_wall_over_the_serial_link_finds_the_first_corner(server: TcpServer) -> None:
    sim = server.engine.robot                   # the simulated robot behind the protocol
    with bard_lab.connect(server.connect_string) as robot:
        assert isinstance(robot, KRobot)
        result = follow_wall(robot, "right", until={"opening"}, max_s=10)
        truth = sim.truth()
        assert server.engine.commanded == (0, 0)   # told to stop (D,0,0) when it returned
    # from office 101's door going clockwise the first opening is corner A, about 164 mm on
    # (as in the simulator directly: tests/test_behaviors.py); real-time steps make it looser
    assert result.reason == "opening"
    assert abs(result.distance_mm - 164) <= 45
    assert not truth.contact
    assert abs((truth.heading_deg + 180) % 360 - 180) <= 10   # still along the block's wall
    # the opening is the detector's drop at the last sample, or (when real-time sampling made
    # the fall gradual) the follower's slide rule: an opening all the same
    follower = result.follower
    assert follower.detector.detections == [len(result.samples) - 1] or (
        follower.slid and follower.detector.detections == [])
