"""How much faster than real time the in-process simulator runs a student's control loop.

The loop: a right-hand wall follower round the block of the default world, which reads the
proximity sensors (N) and sets the wheel speeds (D) at every control step, at the default
9600-baud link timing (each command and reply costs its serial-line time), with the calibrated
IR model and noise on, for 600 simulated seconds. Prints the real-time factor
(simulated seconds per wall-clock second), and the same per second of this process's CPU time
(what one free core gives; on a shared machine the wall clock also counts waiting for the CPU).
Target: at least 1000x.

    python benchmarks/sim_speed.py [--seconds 600] [--world bard] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

from bard_lab.sim import SimRobot

SET_POINT = 500        # right 90 reading to hold: about a 27 mm gap to the wall
CRUISE_UNITS = 8       # 64 mm/s


def follow_right_wall(robot: SimRobot, seconds: float) -> int:
    """Run the wall follower for ``seconds`` of simulated time; return the control steps."""
    steps = 0
    while robot.time < seconds:
        p = robot.proximity()
        front = max(p[2], p[3])
        if front > 300 or p[4] > 600:
            left, right = -4, 4                        # wall ahead: turn left on the spot
        else:
            turn = max(-6, min(6, (p[5] - SET_POINT) // 80))
            if p[5] < 40 and p[4] < 40:
                turn = -5                              # lost the wall (door, corner): bear right
            left, right = CRUISE_UNITS - turn, CRUISE_UNITS + turn
        robot.set_speed(left, right)
        steps += 1
    return steps


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=600.0, help="simulated seconds")
    parser.add_argument("--world", default="bard", help="world name or file")
    parser.add_argument("--repeat", type=int, default=3, help="runs; the best is reported")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    best = best_cpu = None
    for run in range(args.repeat):
        robot = SimRobot(world=args.world, seed=args.seed, start=(101, "cw"), noise=True,
                         baud=9600)
        t0, c0 = time.perf_counter(), time.process_time()
        steps = follow_right_wall(robot, args.seconds)
        wall_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
        truth = robot.truth()
        robot.close()
        factor, cpu_factor = args.seconds / wall_s, args.seconds / max(cpu_s, 1e-9)
        print(f"run {run + 1}: {args.seconds:.0f} simulated s in {wall_s:.3f} s wall clock "
              f"= {factor:,.0f}x real time ({cpu_s:.3f} s CPU = {cpu_factor:,.0f}x; "
              f"{steps} N+D control steps, "
              f"{1000 * args.seconds / steps:.1f} ms each; ends at x={truth.x_mm:.0f} "
              f"y={truth.y_mm:.0f} mm, right side: {truth.right})")
        best = factor if best is None else max(best, factor)
        best_cpu = cpu_factor if best_cpu is None else max(best_cpu, cpu_factor)
    print(f"real-time factor (best of {args.repeat}): {best:,.0f}x wall clock, "
          f"{best_cpu:,.0f}x per CPU second (target >= 1000x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
