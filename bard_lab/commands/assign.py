"""``bard-lab assign OUTDIR``: write the student copies of the lab notebooks.

Example::

    bard-lab assign student/            # student/01_krobot.ipynb ... 06_mission.ipynb
    bard-lab assign student/ --force    # replace copies made earlier
"""

from __future__ import annotations

import argparse
import sys

HELP = "write student copies of the notebooks (solutions replaced by 'not done yet' stubs)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("outdir", metavar="OUTDIR", help="folder for the student notebooks")
    parser.add_argument("--source", metavar="DIR", default=None,
                        help="folder of instructor notebooks (default: the kit's notebooks/)")
    parser.add_argument("--force", action="store_true",
                        help="replace student notebooks that already exist in OUTDIR")


def run(args: argparse.Namespace) -> int:
    from ..assign import MarkerError, assign

    try:
        written = assign(args.outdir, source_dir=args.source, overwrite=args.force)
    except (MarkerError, FileNotFoundError, FileExistsError, NotADirectoryError,
            ValueError) as exc:
        print(f"bard-lab assign: {exc}", file=sys.stderr)
        return 2
    for path, exercises in written.items():
        names = ", ".join(e.name for e in exercises) or "no exercises"
        print(f"wrote {path}  ({names})")
    print(f"{len(written)} student notebooks in {args.outdir}; solutions removed, checks kept.")
    return 0
