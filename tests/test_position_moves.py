"""Position moves run on the robot's own controller, in robot time: the same move whether the host
polls every 1, 5 or 20 ms, back to back, or not at all, at any baud rate.

The engine tests run on a hand-moved clock through an emulated line (``sim/clocked.py``), so
they are exact; one test runs the move in real time over the pty with KRobot.
"""

from __future__ import annotations

import math
import time

import pytest

from bard_lab import khepera
from bard_lab.errors import MotionTimeout
from bard_lab.serial_robot import KRobot
from bard_lab.sim.clocked import ClockedClient
from bard_lab.sim.controller import (
    OnboardController,
    PositionMove,
    braking_speed,
    check_period,
)
from bard_lab.sim.robot import SimRobot
from bard_lab.sim.server import KheperaEngine, PtyServer, start_in_thread
from bard_lab.sim.world import World

# an open floor with one wall, 2 m south of the start
OPEN = World(walls=[((-2000, -2000), (2000, -2000))], name="open floor")
SIM = {"seed": 3, "start": (101, "cw")}
POLLS_S = [0.001, 0.005, 0.020]
BAUDS = [0, 9600, 38400]


def run_c_move(poll_s: float | None, baud: int, target: int = 500,
               profile: tuple[int, int, int, int] = (20, 64, 20, 64),
               noise: bool = False) -> dict:
    """G,0,0 and J, then C to (target, -target) or (target, target); then H every ``poll_s``
    (0: back to back; None: not at all) until the move has ended; then H once more 0.5 s
    later. Returns the final counters, overshoot, duration (from the C's arrival), polls."""
    client = ClockedClient(baud=baud, noise=noise, **SIM)
    client.send("G,0,0")
    client.send("J,{},{},{},{}".format(*profile))
    client.send(f"C,{target},{target}")
    arrived_s = client.last_arrival_s
    polls = 0
    if poll_s is None:
        client.wait(10.0)
    else:
        while not client.engine.move.finished:
            assert client.now_s - arrived_s < 10.0, "the move never ended"
            client.wait(poll_s)
            client.send("H")
            polls += 1
    client.wait(0.5)
    reply = client.send("H")
    move = client.engine.move
    client.close()
    left, right = (int(v) for v in reply.decode().strip().split(",")[1:])
    return {"counts": (left, right), "overshoot": move.overshoot_pulses,
            "duration_s": move.finished_s - arrived_s, "polls": polls}


@pytest.fixture(scope="module")
def unpolled():
    return {baud: run_c_move(None, baud) for baud in BAUDS}


@pytest.mark.parametrize("baud", BAUDS)
@pytest.mark.parametrize("poll_s", [*POLLS_S, 0.0])
def test_c_move_does_not_depend_on_polling(poll_s, baud, unpolled):
    if poll_s == 0.0 and baud == 0:
        pytest.skip("back-to-back polls on an instant line never let time pass")
    run = run_c_move(poll_s, baud)
    reference = unpolled[baud]
    assert run["polls"] > 10  # it really was polled during the move
    for count in run["counts"]:
        assert abs(count - 500) <= 2
    assert run["overshoot"] <= 2
    assert run["duration_s"] == pytest.approx(reference["duration_s"], rel=0.03)
    assert run["counts"] == reference["counts"]


def test_the_unpolled_move_is_the_same_at_every_baud(unpolled):
    durations = [r["duration_s"] for r in unpolled.values()]
    # the C arrives at a different phase of the 10 ms control period: at most one period apart
    assert max(durations) - min(durations) <= khepera.CONTROL_PERIOD_S + 1e-9
    assert all(r["counts"] == (500, 500) and r["overshoot"] == 0 for r in unpolled.values())


def test_c_400_brakes_in_time_however_it_is_polled():
    # the case the issue reported: 763 pulses before coming back to 400
    for poll_s in (None, 0.0, 0.001):
        run = run_c_move(poll_s, 38400, target=400)
        assert run["counts"] == (400, 400) and run["overshoot"] <= 2


@pytest.mark.parametrize("poll_s", [None, 0.001, 0.020])
def test_with_motor_noise_the_move_still_ends_on_target_and_is_repeatable(poll_s):
    run = run_c_move(poll_s, 9600, target=-1035, profile=(10, 35, 10, 35), noise=True)
    reference = run_c_move(None, 9600, target=-1035, profile=(10, 35, 10, 35), noise=True)
    assert all(abs(c + 1035) <= 2 for c in run["counts"]) and run["overshoot"] <= 2
    assert run == {**reference, "polls": run["polls"]}


def test_the_duration_is_the_trapezoid_the_j_profile_gives():
    # 2000 pulses at max 20 units, 64 J units (0.25 units per 10 ms): 80 steps to 20 units
    # covering 810 pulses, the same to brake, and 380 pulses at 20 units: about 1.8 s
    run = run_c_move(None, 0, target=2000)
    assert run["counts"] == (2000, 2000)
    assert run["duration_s"] == pytest.approx(0.81 + 0.19 + 0.81, abs=0.05)


def test_braking_speed_is_the_discrete_braking_distance():
    # brake by 1 unit a period from 4: 4 + 3 + 2 + 1 = 10 pulses
    assert braking_speed(10.0, 1.0) == pytest.approx(4.0)
    assert braking_speed(0.0, 0.25) == 0.0


def test_the_control_period_must_be_whole_physics_steps():
    check_period(khepera.CONTROL_PERIOD_S, 0.010)
    check_period(0.020, 0.010)
    for bad in (0.004, 0.015, 0.011):
        with pytest.raises(ValueError, match="whole number of physics steps"):
            check_period(0.010, bad)


def test_bad_move_arguments_are_named():
    with pytest.raises(ValueError, match="2 targets"):
        PositionMove((1, 2, 3), (20, 64, 20, 64))
    with pytest.raises(ValueError, match="control period"):
        PositionMove((1, 2), (20, 64, 20, 64), period_s=0.0)


def test_the_controller_steps_once_per_period_whenever_it_is_run():
    """run_until called at odd times steps at the same boundaries as one call at the end."""
    def trace(times):
        log = []
        state = {"count": 0.0, "speed": 0.0, "t": 0.0}

        def advance_to(t_s):
            state["count"] += state["speed"] * round((t_s - state["t"]) / 0.01)
            state["t"] = t_s

        def set_wheels(left, right):
            log.append((round(state["t"], 6), left))
            state["speed"] = left

        ctrl = OnboardController(advance_to, lambda: (round(state["count"]),) * 2, set_wheels,
                                 t_s=0.003)
        ctrl.start(PositionMove((300, 300), (20, 64, 20, 64)))
        for t in times:
            ctrl.run_until(t)
        return log, ctrl.move

    one_log, one_move = trace([5.0])
    odd_log, odd_move = trace([0.004, 0.0101, 0.0101, 0.0257, *[0.0257 + 0.0013 * k
                                                                  for k in range(1, 3000)], 5.0])
    assert one_log == odd_log
    assert one_log[0][0] == 0.01  # the first step at the first boundary after t_s
    assert one_move.finished_s == odd_move.finished_s


# ---- SimRobot's own moves -------------------------------------------------------------------
def sim_move(poll_s: float, baud: int, noise: bool, what: str) -> tuple:
    robot = SimRobot(world=OPEN, pose=(0.0, 0.0, 30.0), noise=noise, seed=5, baud=baud)
    robot.POLL_S = poll_s
    if what == "forward":
        robot.move_forward(40)
    elif what == "left":
        robot.turn_left(90)
    else:
        robot.turn_right(135, speed_units=15)
    truth = robot.truth()
    out = (robot.body.counts(), round(truth.x_mm, 9), round(truth.y_mm, 9),
           round(truth.heading_deg, 9), robot.time)
    robot.close()
    return out


@pytest.mark.parametrize("baud", [0, 9600])
@pytest.mark.parametrize("what", ["forward", "left", "right"])
def test_sim_robot_moves_do_not_depend_on_the_poll_interval(what, baud):
    results = [sim_move(poll_s, baud, noise=True, what=what) for poll_s in (0.001, 0.005, 0.02)]
    # the same pose and counters, bit for bit; only when the host sees the end differs
    assert len({r[:4] for r in results}) == 1
    ends = [r[4] for r in results]
    assert max(ends) - min(ends) <= 0.02 + 0.02  # one poll interval, plus a poll's line time


def test_sim_robot_moves_land_on_their_targets():
    robot = SimRobot(world=OPEN, pose=(0.0, 0.0, 0.0), noise=False, seed=5)
    robot.move_forward(40)
    assert robot.wheel_counts() == (500, 500)
    assert robot.truth().x_mm == pytest.approx(40.0, abs=0.05)
    robot.reset_wheel_counts()
    robot.turn_right(180)
    arc = round(math.pi * khepera.WHEEL_BASE_MM / 2 / khepera.MM_PER_PULSE)
    assert robot.wheel_counts() == (arc, -arc)
    robot.close()


def test_sim_robot_move_into_a_wall_times_out_and_stops():
    robot = SimRobot(world=OPEN, pose=(0.0, -2000 + khepera.RADIUS_MM + 1, -90.0),
                     noise=False)
    with pytest.raises(MotionTimeout, match="stalled"):
        robot.move_forward(50)
    robot.sleep(0.05)
    assert robot.wheel_speeds() == (0, 0)
    robot.close()


# ---- once in real time, over the pty ----------------------------------------------------------
def test_a_krobot_polling_every_millisecond_gets_the_unpolled_move_over_the_pty():
    """kRobot's distance moves: J, then C, then H in a 1 ms loop until within +-2 pulses."""
    engine = KheperaEngine.create(noise=False, **SIM)
    server = PtyServer(engine, baud=9600)
    thread = start_in_thread(server)
    try:
        robot = KRobot(server.connect_string)
        robot.reset_wheel_counts()
        robot.set_profile(10, 35, 10, 35)
        target = 1035  # kRobot's 180 degree spin
        t0 = time.monotonic()
        robot.move_to(target, -target)
        polls = 0
        while True:
            left, right = robot.wheel_counts()
            polls += 1
            if abs(left - target) <= 2 and abs(right + target) <= 2:
                break
            assert time.monotonic() - t0 < 10.0, f"still at {left}, {right}"
            time.sleep(0.001)
        seen_s = time.monotonic() - t0
        time.sleep(0.3)
        final = robot.wheel_counts()
        move = engine.move
        robot.close()
    finally:
        server.close()
        thread.join(2)
    client = ClockedClient(baud=9600, noise=False, **SIM)
    client.send("G,0,0")
    client.send("J,10,35,10,35")
    client.send(f"C,{target},{-target}")
    client.wait(10.0)
    client.send("H")
    reference = client.engine.move
    client.close()
    assert final == (target, -target)
    assert move.overshoot_pulses <= 2
    assert polls > 20
    # in robot time the move is exactly the unpolled one
    ref_duration_s = reference.finished_s - reference.started_s
    assert move.finished_s - move.started_s == pytest.approx(ref_duration_s, abs=1e-9)
    # and the client saw it end when it did (within a poll's line time and the host's
    # scheduling), not 20-35 s later
    assert seen_s == pytest.approx(ref_duration_s, rel=0.03, abs=0.1)
