"""``bard-lab bundle --bank-seed S OUTDIR``: write the Gradescope autograder zip.

Example::

    bard-lab bundle --bank-seed 4711 gradescope/     # -> gradescope/bard-lab-autograder.zip
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "write the Gradescope autograder zip (setup.sh, run_autograder, the seed, the kit)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--bank-seed", required=True,
                        help="the course's secret seed for the hidden tests")
    parser.add_argument("--exercise", action="append", default=None, metavar="NAME",
                        help="grade only this exercise (repeat for several; default: all)")
    parser.add_argument("outdir", type=Path, metavar="OUTDIR", help="folder for the zip")


def run(args: argparse.Namespace) -> int:
    from ..grading.bundle import build_bundle
    from ..grading.errors import GraderError

    try:
        exercises = tuple(dict.fromkeys(args.exercise)) if args.exercise else None
        path = build_bundle(args.outdir, args.bank_seed, exercises)
    except GraderError as exc:
        print(f"bard-lab bundle: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path} (upload it as the assignment's autograder; it holds the seed: keep "
          f"it private)")
    return 0
