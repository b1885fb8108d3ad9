"""Grade a class of 100 generated submissions against the full hidden banks; print the rate.

About 80 are correct or mutant (the fixtures in tests/fixtures/submissions, each copy made
unique), about 20 hostile (endless loops, memory bombs, fork bursts, os._exit, forged output,
file tampering, huge output, syntax errors, missing functions). Target: at least 100
submissions per minute on a 2-core machine.

Each submission is graded the way `bard-lab grade` does it: the isolation is probed once,
then every submission is parsed in a sandboxed worker and every exercise gets a fresh one.

Run:  python benchmarks/grading.py [--count 100] [--jobs N] [--seed S] [--repeats 3] [--load]
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import random
import resource
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from bard_lab.grading.batch import default_jobs, grade_many
from bard_lab.grading.cases import hidden_bank
from bard_lab.grading.exercises import EXERCISES
from bard_lab.grading.runner import Setup, isolation

FIXTURES = Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "submissions"
GOOD = ["correct.py", "mutant_tiebreak.py", "mutant_heading.py", "mutant_wrap.py",
        "mutant_mutates.py", "mutant_strings.py", "mutant_no_rearm.py"]
HOSTILE = ["hostile_loop.py", "hostile_sigalrm.py", "hostile_memory.py", "hostile_fork.py",
           "hostile_exit.py", "hostile_sysexit.py", "hostile_forged_json.py",
           "hostile_fake_results.py", "hostile_patch.py", "hostile_read_bank.py",
           "hostile_output.py", "hostile_syntax.py.txt", "hostile_missing.py"]


def make_class(folder: Path, count: int, rng: random.Random) -> list[Path]:
    """``count`` submissions: 80% correct or mutant, 20% hostile, each file unique."""
    hostile = max(1, round(count * 0.2))
    plan = [HOSTILE[k % len(HOSTILE)] for k in range(hostile)]
    plan += [GOOD[0] if k % 3 == 0 else rng.choice(GOOD) for k in range(count - hostile)]
    rng.shuffle(plan)
    paths = []
    for k, name in enumerate(plan):
        text = (FIXTURES / name).read_text()
        path = folder / f"student{k:03d}.py"
        path.write_text(text + f"\n# student {k}: {rng.random()}\n")
        paths.append(path)
    return paths


def _busy() -> None:  # pragma: no cover - a load generator
    while True:
        pass


def one_run(args: argparse.Namespace, jobs: int, setup: Setup) -> dict:
    folder = Path(tempfile.mkdtemp(prefix="bard-grading-bench-"))
    try:
        (folder / "subs").mkdir()
        paths = make_class(folder / "subs", args.count, random.Random(1))
        before_me = resource.getrusage(resource.RUSAGE_SELF)
        before_children = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.monotonic()
        with open(os.devnull, "w") as quiet:
            reports = grade_many(paths, folder / "out", args.seed, jobs=jobs, progress=quiet,
                                 setup=setup, exercises=args.exercises)
        wall = time.monotonic() - start
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    me = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    grader = me.ru_utime + me.ru_stime - before_me.ru_utime - before_me.ru_stime
    del children, before_children  # sandboxed workers are reaped by bwrap, not counted there
    workers = sum(r.cpu_s for r in reports)  # the grader's own /proc readings
    return {"n": len(reports), "wall": wall, "rate": len(reports) / wall * 60,
            "grader_cpu": grader, "worker_cpu": workers,
            "slowest": sorted(r.seconds for r in reports)[-1]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--seed", default="benchmark")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--exercise", action="append", default=None, metavar="NAME",
                        help="grade only these exercises (repeat; default: all of them)")
    parser.add_argument("--load", action="store_true",
                        help="keep one core busy with another process while measuring")
    args = parser.parse_args()
    jobs = args.jobs or default_jobs()
    load_before = os.getloadavg()[0]
    setup = isolation()
    start = time.monotonic()
    args.exercises = tuple(args.exercise or EXERCISES)
    cases = sum(len(hidden_bank(n, args.seed)) for n in args.exercises)
    bank_s = time.monotonic() - start
    hog = None
    if args.load:
        hog = multiprocessing.Process(target=_busy, daemon=True)
        hog.start()
    try:
        runs = [one_run(args, jobs, setup) for _ in range(args.repeats)]
    finally:
        if hog is not None:
            hog.terminate()
    rates = sorted(r["rate"] for r in runs)
    print(f"graded {runs[0]['n']} submissions ({cases} hidden cases each, "
          f"{len(args.exercises)} exercises) with "
          f"{jobs} jobs on {os.cpu_count()} cores, isolation {setup.level}, "
          f"{'one core loaded' if args.load else 'no extra load'}; load average before: "
          f"{load_before:.2f}, after: {os.getloadavg()[0]:.2f}")
    print(f"bank generation: {bank_s:.2f} s (once)")
    for k, r in enumerate(runs, start=1):
        print(f"run {k}: {r['wall']:.1f} s wall -> {r['rate']:.0f} submissions per minute; CPU "
              f"per submission: grader {r['grader_cpu'] / r['n']:.3f} s, workers "
              f"{r['worker_cpu'] / r['n']:.3f} s; slowest submission {r['slowest']:.1f} s")
    print(f"submissions per minute: best {rates[-1]:.0f}, median {statistics.median(rates):.0f},"
          f" worst {rates[0]:.0f} over {len(runs)} runs (target >= 100)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
