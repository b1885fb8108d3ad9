"""Grade a class: many submissions in parallel, one results.json each, and class tables.

``grade_many`` writes ``OUT/<name>/results.json`` for every submission, ``OUT/class.csv``
(one row per submission, one column per test, plus the total) and ``OUT/pass_rates.csv``
(per test: how many submissions passed it, and the mean score). Each parallel job has its
own worker (and, as root, its own uid), so one hostile submission slows only its own job.

Example:
    >>> reports = grade_many(["a.py", "b.ipynb"], "out", jobs=2)   # doctest: +SKIP
"""

from __future__ import annotations

import csv
import os
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import TextIO

from . import gradescope
from .cases import DEFAULT_SEED
from .runner import Report, grade_submission
from .sandbox import Limits


def unique_names(paths: Sequence[Path]) -> list[str]:
    """A folder name per submission: its stem, with -2, -3, ... where stems repeat."""
    seen: dict[str, int] = {}
    out = []
    for p in paths:
        stem = "".join(c if c.isalnum() or c in "-_." else "_" for c in p.stem) or "submission"
        seen[stem] = seen.get(stem, 0) + 1
        out.append(stem if seen[stem] == 1 else f"{stem}-{seen[stem]}")
    return out


def default_jobs() -> int:
    return max(1, min(4, (os.cpu_count() or 1) * 2))


def grade_many(
    paths: Sequence[str | Path],
    out_dir: str | Path,
    seed: int | str = DEFAULT_SEED,
    jobs: int | None = None,
    limits: Limits | None = None,
    progress: TextIO | None = None,
    grade: Callable[..., Report] = grade_submission,
    exercises: tuple[str, ...] | None = None,
) -> list[Report]:
    """Grade every submission; write results, class.csv and pass_rates.csv under ``out_dir``."""
    paths = [Path(p) for p in paths]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = unique_names(paths)
    jobs = jobs or default_jobs()
    stream = progress if progress is not None else sys.stderr
    reports: list[Report | None] = [None] * len(paths)
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(grade, p, seed, limits, exercises): k
                   for k, p in enumerate(paths)}
        for done, future in enumerate(as_completed(futures), start=1):
            k = futures[future]
            try:
                report = future.result()
            except Exception as exc:  # grade_submission never raises; this is a last guard
                r = gradescope.grader_error(f"{type(exc).__name__}: {exc}")
                report = Report(paths[k].stem, r, [], 0.0)
            report.name = names[k]
            reports[k] = report
            gradescope.write_results(out_dir / names[k] / "results.json", report.results)
            print(f"[{done}/{len(paths)}] {paths[k].name}: {report.results['score']:g} "
                  f"({report.seconds:.1f} s)", file=stream, flush=True)
    final = [r for r in reports if r is not None]
    write_tables(final, out_dir)
    return final


def write_tables(reports: Sequence[Report], out_dir: Path) -> None:
    """class.csv and pass_rates.csv from graded reports."""
    columns: list[str] = []
    for r in reports:
        for t in r.results["tests"]:
            if t["name"] not in columns:
                columns.append(t["name"])
    with open(out_dir / "class.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["submission", "total", *columns])
        for r in reports:
            scores = {t["name"]: t["score"] for t in r.results["tests"]}
            w.writerow([r.name, r.results["score"], *[scores.get(c, "") for c in columns]])
    with open(out_dir / "pass_rates.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["test", "max_score", "submissions", "passed", "pass_rate", "mean_score"])
        for c in columns:
            entries = [t for r in reports for t in r.results["tests"] if t["name"] == c]
            passed = sum(t["status"] == "passed" for t in entries)
            mean = sum(t["score"] for t in entries) / len(entries) if entries else 0.0
            w.writerow([c, entries[0]["max_score"] if entries else "", len(entries), passed,
                        f"{passed / len(entries):.3f}" if entries else "", f"{mean:.3f}"])
