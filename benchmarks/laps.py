"""Laps round the office block: how reliably the behaviours go round, and that drift happens.

For many seeds and both directions on a world (default "bard", noise on), the robot starts at
the first office's door and runs :func:`bard_lab.behaviors.follow_block` for a number of laps.
Per run it reports whether the robot touched a wall (the simulator's ground truth, checked at
every command), and for each pass round the block whether it met every door and corner exactly
once and in the right order (the places it reported against the world's ring). It also shows
that drift happens: the spread of the robot's distance from the block wall while following,
and how far it drives straight (both wheels equal) before the side reading has changed by the
too-close/too-far band.

Usage: python benchmarks/laps.py [--world bard] [--seeds 50] [--laps 10] [--first-seed 1000]
                                [--rule heading|paper|bang_bang]
(about 2 minutes per direction at the defaults on one core)
"""

from __future__ import annotations

import argparse
import statistics
import time

import bard_lab
from bard_lab import khepera
from bard_lab.behaviors import RULES, WallFollowParams, follow_block
from bard_lab.sim.world import World

KIND = {"office": "door", "corner": "corner"}


def expected_ring(world: World, heading: str) -> list[str]:
    """The kinds of place met in order from the first office, going ``heading``."""
    kinds = [KIND[p.kind] if p.kind == "office" or world.corner_kind(p.name) == "outside"
             else "inside_corner" for p in world.places]
    if heading == "ccw":
        kinds = [kinds[0], *reversed(kinds[1:])]
    return kinds[1:] + kinds[:1]  # the first office is where the robot starts


def run_one(world: World, seed: int, heading: str, laps: int, params: WallFollowParams):
    robot = bard_lab.connect("sim", world=world, seed=seed, start=(world.offices[0], heading))
    contacts = 0
    gaps: list[float] = []
    side = "right" if heading == "cw" else "left"
    wheel_counts, proximity = robot.wheel_counts, robot.proximity

    def counted_wheels():  # every encoder poll (also inside moves) checks for a touch
        nonlocal contacts
        value = wheel_counts()
        contacts += robot.truth().contact
        return value

    def counted_prox():
        nonlocal contacts
        value = proximity()
        contacts += robot.truth().contact
        return value

    robot.wheel_counts, robot.proximity = counted_wheels, counted_prox  # type: ignore[method-assign]

    def on_step(sample):
        t = robot.truth()
        if getattr(t, side) == "wall" and sample.state == "following":
            gaps.append(world.clearance_mm(t.x_mm, t.y_mm) - khepera.RADIUS_MM)

    ring = expected_ring(world, heading)
    run = follow_block(robot, side, max_s=laps * len(ring) * 9.0, max_places=laps * len(ring),
                       params=params, on_step=on_step)
    robot.close()
    kinds = [e.kind for e in run.places]
    passes = []
    for k in range(laps):
        got = kinds[k * len(ring):(k + 1) * len(ring)]
        passes.append(got == ring)
    return {"contacts": contacts, "passes": passes, "kinds": kinds, "reason": run.reason,
            "gaps": gaps, "glitches": run.glitches}


def drift_test(seed: int) -> float:
    """mm driven with both wheels at the same speed before the robot is 5 mm off its line."""
    world = World(walls=[((0.0, 0.0), (4000.0, 0.0))])
    robot = bard_lab.connect("sim", world=world, seed=seed, pose=(100.0, 500.0, 0.0))
    robot.set_speed(10, 10)
    start = robot.truth()
    while True:
        robot.sleep(0.05)
        t = robot.truth()
        if abs(t.y_mm - start.y_mm) >= 5.0 or t.x_mm > 3900:
            robot.close()
            return t.x_mm - start.x_mm


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="bard")
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--first-seed", type=int, default=1000)
    parser.add_argument("--laps", type=int, default=10)
    parser.add_argument("--rule", default="heading", choices=RULES,
                        help="the wall-following rule (WallFollowParams.rule)")
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args()
    world = World.load(args.world)
    params = WallFollowParams(rule=args.rule)
    t0 = time.perf_counter()
    for heading in ("cw", "ccw"):
        clean = exact = total_passes = perfect = 0
        all_gaps: list[float] = []
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            r = run_one(world, seed, heading, args.laps, params)
            clean += r["contacts"] == 0
            exact += sum(r["passes"])
            total_passes += len(r["passes"])
            perfect += r["contacts"] == 0 and all(r["passes"])
            all_gaps += r["gaps"]
            if args.verbose:
                seq = "".join("d" if k == "door" else "C" if k == "corner" else "I"
                              for k in r["kinds"])
                print(f"  {heading} seed {seed}: contacts {r['contacts']:4d} passes "
                      f"{r['passes']} {seq} ({r['reason']}, glitches {r['glitches']})")
        print(f"{args.world} {heading} (rule {args.rule}): runs without touching a wall "
              f"{clean}/{args.seeds} "
              f"({clean / args.seeds:.0%}); passes meeting every door and corner exactly once "
              f"{exact}/{total_passes} ({exact / total_passes:.1%}); runs of {args.laps} laps "
              f"with no touch and every pass right {perfect}/{args.seeds}")
        if all_gaps:
            print(f"  gap to the block wall while following: mean {statistics.mean(all_gaps):.1f}"
                  f" mm, sd {statistics.pstdev(all_gaps):.1f} mm, min {min(all_gaps):.1f}, "
                  f"max {max(all_gaps):.1f}")
    drifts = [drift_test(s) for s in range(args.first_seed, args.first_seed + 10)]
    print(f"drift: driving straight open-loop (10, 10), the robot is 5 mm off its line after "
          f"{statistics.median(drifts):.0f} mm (median of 10 seeds; min {min(drifts):.0f}, "
          f"max {max(drifts):.0f})")
    print(f"({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
