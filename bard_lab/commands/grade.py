"""``bard-lab grade``: grade submissions in a sandbox and write Gradescope results.

Examples::

    bard-lab grade alice.ipynb                          # -> ./results.json
    bard-lab grade --bank-seed 4711 submissions/*.py --out graded/
    bard-lab grade --bank /autograder/source/bank /autograder/submission \\
        --results /autograder/results/results.json
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..grading import EXERCISE_NAMES

HELP = "grade .py/.ipynb submissions in a sandbox against the hidden tests (Gradescope output)"
SEED_FILE = "bank-seed.txt"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("submissions", nargs="+", metavar="SUBMISSION",
                        help=".py or .ipynb files, or folders holding them")
    parser.add_argument("--bank-seed", default=None,
                        help="seed of the hidden test bank (default 0, the practice bank)")
    parser.add_argument("--bank", type=Path, default=None, metavar="DIR",
                        help=f"a bank folder holding the seed in {SEED_FILE} (as in a bundle)")
    parser.add_argument("--results", type=Path, default=None, metavar="PATH",
                        help="results file for one submission (default ./results.json)")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="for several: DIR/<name>/results.json, DIR/class.csv, "
                             "DIR/pass_rates.csv")
    parser.add_argument("--jobs", type=int, default=None,
                        help="submissions graded in parallel (default: 2 per core, at most 4)")
    parser.add_argument("--time-limit", type=float, default=1.0, metavar="SECONDS",
                        help="per-case time limit (default 1 s)")
    parser.add_argument("--exercise", action="append", default=None, metavar="NAME",
                        choices=EXERCISE_NAMES,
                        help="grade only this exercise (repeat for several; default: all of "
                             f"{', '.join(EXERCISE_NAMES)})")


def _files(paths: list[str]) -> tuple[list[Path], list[str]]:
    found: list[Path] = []
    missing: list[str] = []
    for text in paths:
        p = Path(text)
        if p.is_dir():
            found += sorted(
                f for f in p.rglob("*")
                if f.is_file() and f.suffix.lower() in (".py", ".ipynb")
                and not any(part.startswith(".") for part in f.relative_to(p).parts)
            )
        elif p.is_file():
            found.append(p)
        else:
            missing.append(text)
    return found, missing


def _seed(args: argparse.Namespace) -> int | str:
    if args.bank is not None:
        text = (args.bank / SEED_FILE).read_text(encoding="utf-8").strip()
    elif args.bank_seed is not None:
        text = str(args.bank_seed).strip()
    else:
        return 0
    return int(text) if text.lstrip("-").isdigit() else text


def run(args: argparse.Namespace) -> int:
    from ..grading import gradescope
    from ..grading.sandbox import Limits, is_root

    def usage(message: str) -> int:
        print(f"bard-lab grade: {message}", file=sys.stderr)
        return 2

    if args.bank is not None and args.bank_seed is not None:
        return usage("give --bank DIR or --bank-seed S, not both")
    if args.out is not None and args.results is not None:
        return usage("give --results PATH (one submission) or --out DIR (several), not both")
    if args.jobs is not None and args.jobs < 1:
        return usage("--jobs must be at least 1")
    if not 0 < args.time_limit <= 60:
        return usage("--time-limit must be between 0 and 60 seconds")
    try:
        seed = _seed(args)
    except OSError as exc:
        return usage(f"cannot read the bank seed: {exc}")
    limits = Limits(case_s=args.time_limit)
    if not is_root():
        print("bard-lab grade: warning: not running as root, so student code runs as you and "
              "can change any file you can (your copy of the kit included); grade untrusted "
              "work as root (it then runs as an unprivileged user) or on Gradescope",
              file=sys.stderr)
    exercises = tuple(dict.fromkeys(args.exercise)) if args.exercise else None
    files, missing = _files(args.submissions)
    results_path = args.results or Path("results.json")
    if missing:
        message = "no such submission: " + ", ".join(missing)
        if args.out is None:  # whatever happens, a results file is written
            gradescope.write_results(results_path, gradescope.grader_error(message))
        return usage(message)
    if args.out is None:
        if len(files) > 1:
            return usage(f"{len(files)} submissions: give --out DIR to grade several")
        if not files:
            text = "No .py or .ipynb file was found in the submission."
            r = gradescope.results([gradescope.test_entry("submission", 0, 100, text)], 0, text)
            gradescope.write_results(results_path, r)
            print(f"{text} Wrote {results_path} (score 0).")
            return 0
        from ..grading.runner import grade_submission

        report = grade_submission(files[0], seed, limits, exercises)
        gradescope.write_results(results_path, report.results)
        print(f"{files[0].name}: score {report.results['score']:g} "
              f"({report.seconds:.1f} s); wrote {results_path}")
        return 0
    from ..grading.batch import grade_many

    reports = grade_many(files, args.out, seed, jobs=args.jobs, limits=limits,
                         exercises=exercises)
    print(f"graded {len(reports)} submissions; wrote {args.out}/<name>/results.json, "
          f"{args.out}/class.csv and {args.out}/pass_rates.csv")
    return 0
