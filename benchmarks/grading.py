"""Grade a class of 100 generated submissions against the full hidden banks; print the rate.

About 80 are correct or mutant (the fixtures in tests/fixtures/submissions, each copy made
unique), about 20 hostile (endless loops, memory bombs, fork bursts, os._exit, forged output,
file tampering, huge output, syntax errors, missing functions). Target: at least 100
submissions per minute on a 2-core machine.

Run:  python benchmarks/grading.py [--count 100] [--jobs N] [--seed S]
"""

from __future__ import annotations

import argparse
import os
import random
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

from bard_lab.grading.batch import default_jobs, grade_many
from bard_lab.grading.cases import hidden_bank
from bard_lab.grading.exercises import EXERCISES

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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--seed", default="benchmark")
    args = parser.parse_args()
    jobs = args.jobs or default_jobs()
    folder = Path(tempfile.mkdtemp(prefix="bard-grading-bench-"))
    try:
        (folder / "subs").mkdir()
        paths = make_class(folder / "subs", args.count, random.Random(1))
        start = time.monotonic()
        cases = sum(len(hidden_bank(n, args.seed)) for n in EXERCISES)
        bank_s = time.monotonic() - start
        with open(os.devnull, "w") as quiet:
            reports = grade_many(paths, folder / "out", args.seed, jobs=jobs, progress=quiet)
        wall = time.monotonic() - start
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    me = resource.getrusage(resource.RUSAGE_SELF)
    slowest = sorted(reports, key=lambda r: -r.seconds)[:3]
    print(f"graded {len(reports)} submissions ({cases} hidden cases each) with {jobs} jobs "
          f"on {os.cpu_count()} cores")
    print(f"bank generation: {bank_s:.2f} s")
    print(f"wall time: {wall:.1f} s  ->  {len(reports) / wall * 60:.0f} submissions per minute "
          f"(target >= 100)")
    print(f"CPU: grader {me.ru_utime + me.ru_stime:.1f} s, workers "
          f"{usage.ru_utime + usage.ru_stime:.1f} s")
    print("slowest: " + ", ".join(f"{r.seconds:.1f} s" for r in slowest))
    return 0


if __name__ == "__main__":
    sys.exit(main())
