"""Position moves (C) on the virtual Khepera against how fast the host polls, and SimRobot's moves
against their poll interval.

1. Exact, through the engine's clock (``sim/clocked.py``: a client on an emulated 8N2 line, no
   host jitter): for each baud rate and poll interval (not polled; back to back; every 1, 5,
   20 ms), ``G,0,0``, ``J``, ``C`` and ``H`` polls until the move ends. Printed: the end error
   (largest |counter - target| 0.5 s after the end), the overshoot (the farthest a counter went
   past its target, seen at the 10 ms control steps), the duration (C's arrival to the
   controller's last step) and its ratio to the unpolled move's at that baud.
2. ``--pty``: in real time, ``bard-lab serve --pty --baud B`` in its own process and a KRobot
   doing kRobot's distance move (J, C, then H in a 1 ms loop until within 2 pulses), repeated;
   printed: what the client saw (time to within 2 pulses, largest overshoot polled, final
   error), against the exact unpolled duration. Host timing: a shared machine adds its delays.
3. SimRobot's ``move_forward`` / ``turn_left`` / ``turn_right`` with ``POLL_S`` 1, 5, 20 ms:
   the final pose's spread across poll intervals (0 = the same move bit for bit).

Targets (issue 13): end error <= 2 pulses, overshoot <= 2 pulses, duration within 3% of the
unpolled move, at every poll interval and baud.

    $ python benchmarks/position_moves.py
    $ python benchmarks/position_moves.py --pty --repeats 5
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

from bard_lab import khepera
from bard_lab.serial_robot import KRobot
from bard_lab.sim.clocked import ClockedClient
from bard_lab.sim.robot import SimRobot
from bard_lab.sim.world import World

BAUDS = (0, 9600, 38400)
POLLS = (None, 0.0, 0.001, 0.005, 0.020)  # None: not polled; 0.0: back to back
#: (name, targets, J profile): the default J on a 500-pulse move, and kRobot's 180 degree spin
#: (1035 pulses a wheel) with its default profile (speed 10, acceleration 35)
MOVES = (("C,500,500 J20,64", (500, 500), (20, 64, 20, 64)),
         ("C,1035,-1035 J10,35", (1035, -1035), (10, 35, 10, 35)))
SIM = {"seed": 3, "start": (101, "cw")}


def clocked_move(targets: tuple[int, int], profile: tuple[int, int, int, int],
                 poll_s: float | None, baud: int, noise: bool) -> tuple[int, float, float, int]:
    """(end error, overshoot, duration s, polls) of one C move on the engine's clock."""
    client = ClockedClient(baud=baud, noise=noise, **SIM)
    client.send("G,0,0")
    client.send("J,{},{},{},{}".format(*profile))
    client.send("C,{},{}".format(*targets))
    arrived_s = client.last_arrival_s
    polls = 0
    if poll_s is None:
        client.wait(20.0)
    else:
        while not client.engine.move.finished and client.now_s - arrived_s < 20.0:
            client.wait(poll_s)
            client.send("H")
            polls += 1
    client.wait(0.5)
    counts = [int(v) for v in client.send("H").decode().strip().split(",")[1:]]
    move = client.engine.move
    client.close()
    error = max(abs(c - t) for c, t in zip(counts, targets, strict=True))
    if not move.finished:
        return error, move.overshoot_pulses, float("nan"), polls
    return error, move.overshoot_pulses, move.finished_s - arrived_s, polls


def table(noise: bool) -> bool:
    ok = True
    print(f"\n1. exact, engine clock (motor noise {'on' if noise else 'off'})")
    print(f"{'move':<22}{'baud':>6}{'poll':>14}{'polls':>7}{'end err':>9}{'overshoot':>10}"
          f"{'duration s':>12}{'vs unpolled':>13}")
    for name, targets, profile in MOVES:
        for baud in BAUDS:
            reference = None
            for poll_s in POLLS:
                if poll_s == 0.0 and baud == 0:
                    continue  # back to back on an instant line: time never passes
                error, over, duration, polls = clocked_move(targets, profile, poll_s, baud, noise)
                if reference is None:
                    reference = duration
                ratio = duration / reference
                label = ("none" if poll_s is None else "back-to-back" if poll_s == 0.0
                         else f"{poll_s * 1000:g} ms")
                good = error <= 2 and over <= 2 and abs(ratio - 1) <= 0.03
                ok &= good
                print(f"{name:<22}{baud:>6}{label:>14}{polls:>7}{error:>9}{over:>10.2f}"
                      f"{duration:>12.4f}{ratio - 1:>+12.2%}{'' if good else '  FAIL'}")
    return ok


def pty_runs(repeats: int, baud: int) -> None:
    targets, profile = (1035, -1035), (10, 35, 10, 35)
    exact = clocked_move(targets, profile, None, baud, noise=False)[2]
    print(f"\n2. real time over the pty (bard-lab serve --pty --baud {baud}, KRobot, H every "
          f"1 ms; exact unpolled duration {exact:.4f} s; shared machine)")
    server = subprocess.Popen(
        [sys.executable, "-m", "bard_lab.cli", "serve", "--pty", "--baud", str(baud),
         "--seed", str(SIM["seed"]), "--start", "101,cw", "--no-noise"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    seen = []
    try:
        device = server.stdout.readline().strip()
        robot = KRobot(device, baud=baud or khepera.DEFAULT_BAUD, timeout_s=1.0)
        robot.set_profile(*profile)
        for i in range(repeats):
            robot.reset_wheel_counts()
            t0 = time.monotonic()
            robot.move_to(*targets)
            over = 0
            polls = 0
            while True:
                left, right = robot.wheel_counts()
                polls += 1
                over = max(over, left - targets[0], -(right - targets[1]))
                if abs(left - targets[0]) <= 2 and abs(right - targets[1]) <= 2:
                    break
                if time.monotonic() - t0 > 30:
                    break
                time.sleep(0.001)
            took = time.monotonic() - t0
            time.sleep(0.3)
            final = robot.wheel_counts()
            error = max(abs(final[0] - targets[0]), abs(final[1] - targets[1]))
            seen.append(took)
            print(f"  run {i + 1}: seen at target after {took:.4f} s ({took / exact - 1:+.2%}), "
                  f"{polls} polls, overshoot seen {max(over, 0)}, end error {error}")
            robot.move_to(0, 0)  # back to the start for the next run
            time.sleep(exact + 0.3)
        robot.close()
    finally:
        server.terminate()
        server.wait(5)
    print(f"  best {min(seen):.4f} s, median {statistics.median(seen):.4f} s, "
          f"spread {max(seen) - min(seen):.4f} s over {repeats} runs")


def sim_moves() -> None:
    print("\n3. SimRobot moves against POLL_S (motor noise on, seed 5, 9600 baud)")
    world = World(walls=[((-2000, -2000), (2000, -2000))], name="open floor")
    for name, call in (("move_forward(40)", lambda r: r.move_forward(40)),
                       ("turn_left(90)", lambda r: r.turn_left(90)),
                       ("turn_right(135, 15)", lambda r: r.turn_right(135, speed_units=15))):
        poses = []
        for poll_s in (0.001, 0.005, 0.020):
            robot = SimRobot(world=world, pose=(0.0, 0.0, 30.0), noise=True, seed=5)
            robot.POLL_S = poll_s
            call(robot)
            t = robot.truth()
            poses.append((t.x_mm, t.y_mm, t.heading_deg, robot.body.counts(), robot.time))
            robot.close()
        spread_mm = max(abs(a[0] - b[0]) + abs(a[1] - b[1]) for a in poses for b in poses)
        spread_deg = max(abs(a[2] - b[2]) for a in poses for b in poses)
        same_counts = len({p[3] for p in poses}) == 1
        ends = [p[4] for p in poses]
        print(f"  {name:<20} pose spread {spread_mm:.2e} mm, {spread_deg:.2e} deg; counters "
              f"{'identical' if same_counts else 'DIFFER'} {poses[0][3]}; call returns "
              f"{min(ends):.3f}-{max(ends):.3f} s")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pty", action="store_true", help="also run in real time over a pty")
    parser.add_argument("--repeats", type=int, default=3, help="real-time runs (with --pty)")
    parser.add_argument("--pty-baud", type=int, default=9600, help="line rate (with --pty)")
    args = parser.parse_args()
    ok = table(noise=False)
    ok &= table(noise=True)
    if args.pty:
        pty_runs(args.repeats, args.pty_baud)
    sim_moves()
    print("\nall exact rows within target" if ok else "\nSOME ROWS MISS THE TARGET")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
