"""Grade one submission against the hidden banks and build its Gradescope results.

The expected answers stay here; the student's functions run in one sandboxed worker per
submission (:class:`bard_lab.grading.sandbox.Sandbox`), restarted only after a timeout or a
crash. After ``max_timeouts`` timeouts in one exercise its remaining cases are "not run
(time limit)"; after ``max_crashes`` crashes or MemoryErrors, "not run (the worker kept
crashing)"; and once an exercise's cases have used ``exercise_s`` of wall time altogether,
the rest are "not run (time limit)" too, so a slow-but-legal submission cannot hold up a
class either. The first failure of each test group is shrunk to a minimal counterexample.
Whatever happens the result is a valid results object: an internal error becomes a visible
"grader error" entry, score 0.

Example:
    >>> report = grade_submission("tests/fixtures/submissions/reference.py")  # doctest: +SKIP
    >>> report.results["score"]                                              # doctest: +SKIP
    100.0
"""

from __future__ import annotations

import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import gradescope
from .cases import BANK_SIZE, DEFAULT_SEED, Case, hidden_bank
from .errors import GraderError
from .exercises import EXERCISES
from .extract import Extracted, SubmissionError, extract
from .judge import Verdict, judge, situation
from .sandbox import CallResult, Limits, Sandbox
from .shrink import StopShrinking, shrink

MAX_MESSAGES = 2


@dataclass
class GroupResult:
    """The outcome of one test group (one Gradescope test)."""

    exercise: str
    key: str
    title: str
    max_score: float
    total: int = 0
    passed: int = 0
    counts: Counter = field(default_factory=Counter)
    messages: list[str] = field(default_factory=list)
    first_failure: Case | None = None

    @property
    def name(self) -> str:
        return f"{self.exercise}: {self.title}"

    @property
    def score(self) -> float:
        return self.max_score * self.passed / self.total if self.total else 0.0


@dataclass
class Report:
    """One graded submission: its results object and the per-group outcomes."""

    name: str
    results: dict[str, Any]
    groups: list[GroupResult]
    seconds: float


def _group_output(g: GroupResult) -> str:
    if g.counts.get("not_done") == g.total:
        return f"{g.exercise} is not done yet: it still raises its 'not done yet' stub."
    lines = [f"{g.passed} of {g.total} hidden cases passed."]
    labels = {"timeout": "timed out", "crash": "crashed the worker",
              "not_run_time": "not run (time limit: too many timeouts in this exercise)",
              "not_run_crash": "not run (the worker kept crashing or running out of memory)",
              "not_run_budget": "not run (time limit: this exercise's cases took more than "
                                "their total time budget)",
              "not_done": "raised the 'not done yet' stub", "missing": "function missing",
              "unloadable": "code did not load"}
    for key, label in labels.items():
        if g.counts.get(key):
            lines.append(f"{g.counts[key]} {label}.")
    for message in g.messages[:MAX_MESSAGES]:
        lines.append("")
        lines.append(message)
    return "\n".join(lines)


def _grade_exercise(box: Sandbox, name: str, bank: list[Case], limits: Limits,
                    groups: dict[str, GroupResult], shrink_budget: int) -> None:
    ex = EXERCISES[name]
    timeouts = crashes = 0
    budget_end = time.monotonic() + limits.exercise_s
    stop: str | None = None  # why the remaining cases are not run
    permanent: Verdict | None = None  # missing function / unloadable: same for every case
    for case in bank:
        g = groups[case.group]
        g.total += 1
        if stop is not None:
            g.counts[stop] += 1
            continue
        if permanent is not None:
            verdict = permanent
        else:
            outcome = box.call(name, ex.params, case.args)
            verdict = judge(case, outcome)
            memory = outcome.status == "raised" and (outcome.exc or {}).get("type") \
                == "MemoryError"
            if time.monotonic() > budget_end:
                stop = "not_run_budget"
            if verdict.status in ("missing", "unloadable"):
                permanent = verdict
            elif verdict.status == "timeout":
                timeouts += 1
                if timeouts >= limits.max_timeouts:
                    stop = "not_run_time"
            elif verdict.status == "crash" or memory:
                crashes += 1
                if crashes >= limits.max_crashes:
                    stop = "not_run_crash"
        if verdict.passed:
            g.passed += 1
            continue
        g.counts[verdict.status] += 1
        if verdict.status in ("missing", "unloadable"):
            if not g.messages:
                g.messages.append(verdict.message)
            continue
        if verdict.status == "not_done":
            if not g.messages:
                g.messages.append(verdict.message)
            continue
        if g.first_failure is None:
            g.first_failure = case
            g.messages.append(verdict.message)
    if timeouts or crashes or shrink_budget <= 0 or stop is not None:
        return  # no time to spend on counterexamples
    for g in groups.values():
        case = g.first_failure
        if case is None or g.counts.get("not_done"):
            continue

        def fails(candidate: Case) -> bool:
            outcome: CallResult = box.call(name, ex.params, candidate.args)
            if outcome.status in ("timeout", "crash"):
                raise StopShrinking  # never spend restarts on a counterexample
            return judge(candidate, outcome).status == "failed"

        small = shrink(case, fails, budget=shrink_budget, seconds=limits.shrink_s)
        if small is not case:
            verdict = judge(small, box.call(name, ex.params, small.args))
            if verdict.status == "failed":
                g.messages.insert(0, "Smallest failing case found:\n" + verdict.message)
                g.messages[1:] = [f"(found by shrinking this hidden case: {situation(case)})"]


def _tests(groups: list[GroupResult], visibility: str) -> list[dict]:
    out = []
    for k, g in enumerate(groups, start=1):
        extra = {"passed": g.passed, "total": g.total, **dict(g.counts)}
        out.append(gradescope.test_entry(g.name, g.score, g.max_score, _group_output(g),
                                         visibility, number=str(k), extra=extra))
    return out


def _overview(extracted: Extracted | None, box: Sandbox | None, seed_note: str) -> str:
    parts = ["BARD Lab autograder: hidden tests generated from the course's seed "
             f"({seed_note}). Each test is one rule or situation of an exercise's contract."]
    if extracted is not None and extracted.dropped:
        parts.append("From your notebook the grader kept imports, function and class "
                     "definitions and literal assignments; it dropped:\n  "
                     + "\n  ".join(extracted.dropped[:40]))
    if box is not None and box.load_error:
        parts.append(box.load_error)
    if box is not None and box.output:
        cut = f"\n... ({box.output_dropped} more characters not shown)" \
            if box.output_dropped else ""
        parts.append("What your code printed (shown for your information; never used for "
                     f"grading):\n{box.output}{cut}")
    return "\n\n".join(parts)


def grade_submission(
    path: str | Path,
    seed: int | str = DEFAULT_SEED,
    limits: Limits | None = None,
    exercises: tuple[str, ...] | None = None,
    bank_size: int = BANK_SIZE,
    shrink_budget: int = 40,
    visibility: str = "visible",
) -> Report:
    """Grade the submission at ``path``; never raises for anything the submission does.

    ``path`` is a ``.py`` file, a notebook or a folder of them; ``seed`` picks the hidden bank
    (keep the course's private); ``exercises`` grades only those. The Gradescope results
    object is ``report.results``.

    Example (skipped here: as root it needs the worker interpreter that the grading tests
    build, see :func:`bard_lab.grading.sandbox.worker_python`)::

        >>> report = grade_submission("mine.py", exercises=("ring_distance",))  # doctest: +SKIP
        >>> report.results["score"], report.results["tests"][0]["name"]         # doctest: +SKIP
        (20.0, 'ring_distance: same office: (0, 0)')
    """
    start = time.monotonic()
    path = Path(path)
    limits = limits or Limits()
    names = tuple(exercises or EXERCISES)
    total_points = sum(EXERCISES[n].points for n in names)
    seed_note = "practice seed" if seed == DEFAULT_SEED else "the course's secret seed"
    groups: list[GroupResult] = []
    try:
        for n in names:
            if n not in EXERCISES:
                raise GraderError(f"unknown exercise {n!r}")
        banks = {n: hidden_bank(n, seed, bank_size) for n in names}
        per_exercise: dict[str, dict[str, GroupResult]] = {}
        for n in names:
            ex = EXERCISES[n]
            share = ex.points / len(ex.groups)
            per_exercise[n] = {g.key: GroupResult(n, g.key, g.title, share) for g in ex.groups}
            groups += per_exercise[n].values()
        try:
            extracted: Extracted | None = extract(path)
        except (SubmissionError, OSError) as exc:
            extracted = None
            for n in names:
                for g in per_exercise[n].values():
                    g.total = len([c for c in banks[n] if c.group == g.key])
                    g.counts["unloadable"] = g.total
                    g.messages.append(str(exc))
            tests = _tests(groups, visibility)
            r = gradescope.results(tests, time.monotonic() - start, f"{path.name}: {exc}")
            return Report(path.stem, r, groups, time.monotonic() - start)
        with Sandbox(extracted.source, path.name, limits) as box:
            for n in names:
                _grade_exercise(box, n, banks[n], limits, per_exercise[n], shrink_budget)
            overview = _overview(extracted, box, seed_note)
        r = gradescope.results(_tests(groups, visibility), time.monotonic() - start, overview,
                               extra={"worker_starts": box.starts,
                                      "isolation": box.isolation})
        if gradescope.problems(r):
            raise GraderError("malformed results: " + "; ".join(gradescope.problems(r)))
    except Exception as exc:  # the grader's own failure: visible, score 0, never a crash
        detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
        r = gradescope.grader_error(detail, time.monotonic() - start, total_points)
    return Report(path.stem, r, groups, time.monotonic() - start)
