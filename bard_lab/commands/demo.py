"""``bard-lab demo``: BARD delivers a bag of mail, prints the plan and the log as it goes, and
saves a picture of the run.

Example::

    bard-lab demo --mail 102,104,104,103 --start 101 --heading cw --plot bard-demo.png
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter

HELP = "run BARD's mail delivery (simulator by default) and save a picture of the run"


def parse_mail(text: str) -> list[int]:
    """``"102,104,104"`` -> ``[102, 104, 104]`` (one office per message)."""
    try:
        return [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise ValueError(f"--mail takes office numbers separated by commas, got {text!r}") from None


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mail", default="102,104,104,103",
                        help="offices, one per message, comma separated (default %(default)s)")
    parser.add_argument("--start", type=int, default=101,
                        help="office the robot starts at (default %(default)s)")
    parser.add_argument("--heading", choices=("cw", "ccw"), default="cw",
                        help="direction the robot starts facing (default %(default)s)")
    parser.add_argument("--world", default="bard", help="world name or file (default %(default)s)")
    parser.add_argument("--seed", type=int, default=None,
                        help="simulator seed (default 0; only with --robot sim)")
    parser.add_argument("--plot", default="bard-demo.png", metavar="FILE",
                        help="where to save the picture (default %(default)s)")
    parser.add_argument("--robot", default="sim", metavar="sim|PORT",
                        help="'sim', or a serial port / URL of a real or virtual Khepera")


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure  # no pyplot: quicker to import, nothing to close

    import bard_lab
    from bard_lab.mission import MissionError, deliver, plot_run
    from bard_lab.planner import plan_route
    from bard_lab.topomap import Topomap
    from bard_lab.world import World

    if args.robot != "sim" and args.seed is not None:
        print("bard-lab demo: --seed is a simulator option; a serial robot has no seed",
              file=sys.stderr)
        return 2
    try:
        mail = parse_mail(args.mail)
        world = World.load(args.world)
        ring = Topomap.from_world(world).ring
        route = plan_route(args.start, args.heading, Counter(mail), ring)
    except (ValueError, OSError) as exc:
        print(f"bard-lab demo: {exc}", file=sys.stderr)
        return 2
    print(f"world {world.name}: offices {ring}; start at {args.start} facing {args.heading}")
    print(f"mail: {dict(Counter(mail))}")
    print("plan: " + " -> ".join(f"{office} ({way})" for office, way in route))
    try:
        if args.robot == "sim":
            robot = bard_lab.connect("sim", world=world, seed=args.seed or 0,
                                     start=(args.start, args.heading))
        else:
            robot = bard_lab.connect(args.robot)
    except (bard_lab.RobotError, ValueError, OSError) as exc:
        print(f"bard-lab demo: cannot connect to {args.robot}: {exc}", file=sys.stderr)
        return 2
    code = 0
    try:
        log = deliver(robot, mail, args.start, args.heading, world=world, echo=print)
    except MissionError as exc:
        print(f"mission failed: {exc}", file=sys.stderr)
        log, code = exc.log, 1
    finally:
        robot.close()
    if log is not None:
        figure = Figure(figsize=(7, 6))
        plot_run(log, figure.subplots())
        figure.savefig(args.plot, dpi=100)
        print(f"saved a picture of the run to {args.plot}")
    return code
