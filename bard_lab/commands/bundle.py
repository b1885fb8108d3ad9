"""``bard-lab bundle --bank-seed S --assignment NAME OUTDIR``: write an assignment's
Gradescope autograder zip.

Example::

    bard-lab bundle --bank-seed 4711 --assignment lesson5 gs/lesson5/
    # -> gs/lesson5/bard-lab-autograder.zip, grading lesson 5's exercises
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "write the Gradescope autograder zip (setup.sh, run_autograder, the seed, the kit)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--bank-seed", required=True,
                        help="the course's secret seed for the hidden tests")
    parser.add_argument("--assignment", default=None, metavar="NAME",
                        help="the assignment this zip grades (lesson1 ... lesson6)")
    parser.add_argument("--exercise", action="append", default=None, metavar="NAME",
                        help="grade exactly this exercise instead (repeat for several)")
    parser.add_argument("outdir", type=Path, metavar="OUTDIR", help="folder for the zip")


def run(args: argparse.Namespace) -> int:
    from ..grading import assignments
    from ..grading.bundle import build_bundle
    from ..grading.errors import GraderError

    try:
        exercises = tuple(dict.fromkeys(args.exercise)) if args.exercise else None
        if args.assignment is not None:
            assignments.gradable(assignments.get(args.assignment))
        elif exercises is None:
            raise GraderError("give --assignment NAME (one of "
                              f"{assignments.names()}) or --exercise NAME")
        path = build_bundle(args.outdir, args.bank_seed, exercises, args.assignment)
    except (GraderError, assignments.AssignmentError) as exc:
        print(f"bard-lab bundle: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path} (upload it as the assignment's autograder; it holds the seed: keep "
          f"it private)")
    return 0
