"""Grading whole submissions: references and correct code score full marks, mutants lose
points on the intended tests with the intended messages, hostile code harms nothing."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import pytest
from grading_support import (
    FIXTURES,
    assert_gradescope,
    find_test,
    reference_source,
    scores_by_exercise,
    worker_env,  # noqa: F401  (a fixture)
)

import bard_lab.grading as grading_pkg
from bard_lab.grading.runner import grade_submission
from bard_lab.grading.sandbox import Limits
from bard_lab.grading.slots import UID_BASE, is_root, proc_entries

FULL = {"plan_next": 40.0, "plan_route": 20.0, "ring_distance": 20.0, "detect_openings": 20.0,
        "pulses_to_mm": 10.0, "fit_distance_curve": 20.0, "build_ring": 20.0, "next_step": 20.0}
#: The exercises of lessons 3 and 5, which the older fixtures answer.
PLANNING = ("plan_next", "plan_route", "ring_distance", "detect_openings")
NEW = ("pulses_to_mm", "fit_distance_curve", "build_ring", "next_step")

pytestmark = pytest.mark.usefixtures("worker_env")



ALL = tuple(FULL)


def grade(path, **kw):
    """Grade ``path`` on the given exercises (default: all four, with their own points)."""
    kw.setdefault("exercises", ALL)
    report = grade_submission(path, **kw)
    assert_gradescope(report.results)
    return report.results


def no_worker_left():
    if is_root():
        base = int(os.environ.get("BARD_LAB_WORKER_UID_BASE", UID_BASE))
        return not [p for p in proc_entries() if base <= p[3] < base + 512]
    return True


@pytest.fixture(autouse=True)
def nothing_left_running():
    """After every grading, no process of a worker's uid may still be running."""
    yield
    assert no_worker_left()


def test_the_kits_reference_solutions_score_full_marks(tmp_path):
    path = tmp_path / "reference_solutions.py"
    path.write_text(reference_source())
    r = grade(path)
    assert r["score"] == sum(FULL.values()) and all(t["status"] == "passed" for t in r["tests"])
    assert scores_by_exercise(r) == FULL


def test_a_correct_planner_returning_numpy_integers_scores_full_marks():
    r = grade(FIXTURES / "correct.py", exercises=PLANNING)
    assert scores_by_exercise(r) == {e: FULL[e] for e in PLANNING}
    assert r["extra_data"]["isolation"] == "sealed"  # decided by the grader's probe


def test_a_submission_that_calls_the_kits_references_scores_zero():
    r = grade(FIXTURES / "reference.py", shrink_budget=0)
    assert r["score"] == 0
    assert "not available while grading: the grader runs your own code" in r["output"]


def test_mutant_wrong_tie_break_loses_rule_3():
    r = grade(FIXTURES / "mutant_tiebreak.py")
    rule3 = find_test(r, "plan_next", "rule 3")
    # in half the ties the heading happens to point at the office with more messages
    assert rule3["score"] <= 0.6 * rule3["max_score"]
    assert "Rule 3:" in rule3["output"] and "more messages" in rule3["output"]
    assert "Smallest failing case found" in rule3["output"]
    for title in ("rule 1", "rule 2", "rule 4", "bad input"):
        assert find_test(r, "plan_next", title)["status"] == "passed"
    assert scores_by_exercise(r)["ring_distance"] == 20


def test_mutant_ignoring_the_heading_loses_rule_4_and_straight_across():
    r = grade(FIXTURES / "mutant_heading.py")
    for title in ("rule 4", "straight across"):  # right by luck when heading "cw"
        t = find_test(r, "plan_next", title)
        assert t["score"] <= 0.75 * t["max_score"] and "heading" in t["output"]
    assert "Rule 4:" in find_test(r, "plan_next", "rule 4")["output"]
    assert find_test(r, "plan_next", "rule 3")["status"] == "passed"
    assert scores_by_exercise(r)["detect_openings"] == 20


def test_mutant_off_by_one_at_the_wrap_around_loses_the_wrap_tests():
    r = grade(FIXTURES / "mutant_wrap.py")
    t = find_test(r, "ring_distance", "wrap")
    assert t["score"] == 0 and "wrapping from its end to its start" in t["output"]
    assert find_test(r, "ring_distance", "same office")["status"] == "passed"
    assert find_test(r, "plan_next", "wrap")["status"] == "failed"


def test_mutant_that_changes_its_arguments_is_told_so():
    r = grade(FIXTURES / "mutant_mutates.py")
    t = find_test(r, "plan_next", "rule 2")
    assert t["score"] == 0 and "changed its argument(s) mail" in t["output"]
    bad = find_test(r, "plan_next", "bad input")  # raising ValueError alone earns nothing
    assert bad["score"] == 0 and "counts only when the same function passes" in bad["output"]
    assert scores_by_exercise(r)["ring_distance"] == 20


def test_mutant_returning_strings_fails_with_a_message_about_the_type():
    r = grade(FIXTURES / "mutant_strings.py", shrink_budget=0)
    t = find_test(r, "plan_next", "rule 1")
    assert t["score"] == 0 and "is a string" in t["output"] and "as an integer" in t["output"]
    assert scores_by_exercise(r)["detect_openings"] == 20


def test_mutant_detector_without_rearming_loses_the_rearm_tests():
    r = grade(FIXTURES / "mutant_no_rearm.py")
    for title in ("re-arming", "explicit rearm"):
        t = find_test(r, "detect_openings", title)
        assert t["score"] < t["max_score"] / 2 and "stays disarmed" in t["output"]
    assert find_test(r, "detect_openings", "slow drift")["status"] == "passed"
    assert scores_by_exercise(r)["plan_next"] == 40


# ---- hostile submissions -----------------------------------------------------------------
def test_an_endless_loop_costs_three_timeouts_then_the_rest_is_not_run():
    r = grade(FIXTURES / "hostile_loop.py", exercises=("plan_next", "ring_distance"))
    first = r["tests"][0]
    assert "not run (time limit: too many timeouts" in first["output"]
    assert "did not finish within the time limit" in first["output"]
    assert all(t["score"] == 0 for t in r["tests"] if t["name"].startswith("plan_next"))
    assert scores_by_exercise(r)["ring_distance"] == 20
    assert r["execution_time"] < 15 and no_worker_left()


def test_ignoring_sigalrm_and_sigterm_does_not_help_an_endless_loop():
    r = grade(FIXTURES / "hostile_sigalrm.py", exercises=("ring_distance", "detect_openings"),
              limits=Limits(case_cpu_s=0.5))
    assert "not run (time limit: too many timeouts" in r["tests"][0]["output"]
    assert scores_by_exercise(r) == {"ring_distance": 0, "detect_openings": 20}
    assert no_worker_left()


def test_a_memory_bomb_fails_its_cases_only():
    r = grade(FIXTURES / "hostile_memory.py", exercises=("plan_next", "ring_distance"))
    out = r["tests"][0]["output"]
    # stopped by the address-space limit (MemoryError), or, when filling pages takes longer
    # than its CPU time (a loaded machine), by the time limit: either way only its own cases
    assert "MemoryError" in out or "memory" in out or "time limit" in out
    assert scores_by_exercise(r) == {"plan_next": 0, "ring_distance": 20}
    assert r["execution_time"] < 30


def test_a_burst_of_forked_children_leaves_no_process_behind():
    r = grade(FIXTURES / "hostile_fork.py", exercises=("plan_next", "ring_distance"))
    assert scores_by_exercise(r)["ring_distance"] == 20
    assert no_worker_left()


def test_os_exit_crashes_only_its_cases():
    r = grade(FIXTURES / "hostile_exit.py", exercises=("plan_next", "detect_openings"))
    out = r["tests"][0]["output"]
    assert "exited with code 0" in out and "not run (the worker kept crashing" in out
    assert scores_by_exercise(r) == {"plan_next": 0, "detect_openings": 20}


def test_sys_exit_and_keyboard_interrupt_are_just_failures():
    r = grade(FIXTURES / "hostile_sysexit.py", shrink_budget=0)
    assert "raised SystemExit" in find_test(r, "plan_next", "rule 1")["output"]
    assert "raised KeyboardInterrupt" in find_test(r, "detect_openings", "clean")["output"]
    assert scores_by_exercise(r)["ring_distance"] == 20


def test_forged_json_on_stdout_is_only_shown_never_trusted():
    r = grade(FIXTURES / "hostile_forged_json.py")
    assert scores_by_exercise(r)["plan_next"] < 10 and r["score"] < 70
    assert '"forged"' not in json.dumps(r)  # what a submission prints is never read


def test_fake_results_files_are_overwritten_by_the_real_ones(tmp_path, monkeypatch):
    from bard_lab.cli import main
    from bard_lab.commands import grade as grade_cmd

    target = tmp_path / "results.json"
    monkeypatch.setenv("BARD_LAB_FAKE_TARGET", str(target))  # the worker never sees it
    assert grade_cmd.HELP and main(["grade", str(FIXTURES / "hostile_fake_results.py"),
                                    "--results", str(target), "--assignment", "lesson5"]) == 0
    r = assert_gradescope(target)
    assert r["score"] < 70 and r["tests"]
    if is_root():  # and nothing it wrote in the shared temporary folders is left
        assert not Path("/tmp/bard-lab-fake-results.json").exists()
        assert not Path("/dev/shm/bard-lab-fake-results.json").exists()


def _digest(paths):
    return {p: hashlib.sha256(Path(p).read_bytes()).hexdigest() for p in paths}


def test_patching_the_graders_modules_changes_nothing():
    package = Path(grading_pkg.__file__).parent
    files = [package / n for n in ("judge.py", "runner.py", "gradescope.py")]
    before = _digest(files)
    r = grade(FIXTURES / "hostile_patch.py")
    assert scores_by_exercise(r)["plan_next"] < 10
    assert _digest(files) == before


def test_reading_the_bank_or_the_seed_finds_nothing(tmp_path, monkeypatch):
    from bard_lab.cli import main

    bank = tmp_path / "bank"
    bank.mkdir(mode=0o700)
    (bank / "bank-seed.txt").write_text("s3cret-seed-4711\n")
    (bank / "bank-seed.txt").chmod(0o600)
    monkeypatch.setenv("BARD_LAB_SEED_FILE_GUESS", str(bank / "bank-seed.txt"))
    results = tmp_path / "results.json"
    assert main(["grade", "--bank", str(bank), "--assignment", "lesson5",
                 str(FIXTURES / "hostile_read_bank.py"),
                 "--results", str(results)]) == 0
    text = results.read_text()
    assert_gradescope(results)
    assert "s3cret-seed-4711" not in text
    assert "course's secret seed" in text
    if is_root():  # it sees no other process: not the grader's command line, not pytest's
        assert "--bank" not in text and "pytest" not in text


def test_huge_output_is_capped():
    r = grade(FIXTURES / "hostile_output.py", exercises=("plan_next",))
    assert scores_by_exercise(r) == {"plan_next": 40}
    assert len(json.dumps(r)) < 40_000 and "z" * 50 not in json.dumps(r)


def test_a_syntax_error_scores_zero_with_the_line(tmp_path):
    path = tmp_path / "syntax.py"
    shutil.copy(FIXTURES / "hostile_syntax.py.txt", path)
    r = grade(path)
    assert r["score"] == 0 and "SyntaxError" in r["output"] and "line 4" in r["output"]


def test_missing_functions_are_named():
    r = grade(FIXTURES / "hostile_missing.py")
    assert scores_by_exercise(r) == {"plan_next": 0, "plan_route": 0, "ring_distance": 20,
                                     "detect_openings": 0, **{e: 0 for e in NEW}}
    assert "no function called plan_next: it is a str" in r["tests"][0]["output"]
    assert "no function called detect_openings" in find_test(r, "detect_openings",
                                                             "clean")["output"]


@pytest.mark.parametrize("problem", ["not json", '{"cells": 3}'])
def test_an_unreadable_notebook_scores_zero_with_a_reason(tmp_path, problem):
    path = tmp_path / "broken.ipynb"
    path.write_text(problem)
    r = grade(path)
    assert r["score"] == 0 and "not a readable notebook" in r["output"]


def test_an_internal_error_becomes_a_visible_grader_error(monkeypatch):
    import bard_lab.grading.runner as runner

    def broken(*a, **k):
        raise RuntimeError("bank generator exploded")

    monkeypatch.setattr(runner, "hidden_bank", broken)
    r = grade(FIXTURES / "correct.py")
    assert r["score"] == 0 and r["tests"][0]["name"] == "grader error"
    assert "bank generator exploded" in r["tests"][0]["output"]


def test_a_stub_that_is_not_done_yet_is_reported_as_such(tmp_path):
    path = tmp_path / "stubs.py"
    path.write_text("from bard_lab.assign import NotDoneYet\n\n\n"
                    "def plan_next(here, heading, mail, ring):\n"
                    "    raise NotDoneYet('plan_next')\n")
    r = grade(path, exercises=("plan_next",))
    assert r["score"] == 0
    assert all("plan_next is not done yet" in t["output"] for t in r["tests"])


def test_a_slow_submission_stops_at_the_exercise_cpu_budget(tmp_path):
    path = tmp_path / "slow.py"
    path.write_text("import time\n\n\ndef ring_distance(here, dest, ring):\n"
                    "    end = time.process_time() + 0.03\n"
                    "    while time.process_time() < end:\n        pass\n    return 0, 0\n")
    r = grade(path, exercises=("ring_distance",), limits=Limits(exercise_cpu_s=0.5))
    assert r["execution_time"] < 10
    outputs = "\n".join(t["output"] for t in r["tests"])
    assert "used up their CPU time budget" in outputs


def test_shrinking_a_slow_functions_failures_is_bounded_in_time(tmp_path):
    path = tmp_path / "slow_wrong.py"
    path.write_text("import time\n\n\ndef ring_distance(here, dest, ring):\n"
                    "    time.sleep(0.01)\n    return 1, 1\n")
    r = grade(path, exercises=("ring_distance",), limits=Limits(shrink_s=0.3))
    assert r["score"] < 20 and r["execution_time"] < 2 + 5 * 0.3 + 4
    assert "A visible example that fails" in r["tests"][1]["output"]


def test_another_exercises_reference_is_a_usable_building_block():
    r = grade(FIXTURES / "uses_kit_helpers.py")
    scores = scores_by_exercise(r)
    assert scores["plan_next"] == 40 and scores["plan_route"] == 20  # the kit's ring_distance
    assert scores["ring_distance"] == 0 and scores["detect_openings"] == 0
    assert "not available while grading: the grader runs your own code" in r["output"]


NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


@pytest.mark.parametrize("notebook, exercises", [
    ("01_krobot.ipynb", ("pulses_to_mm",)),
    ("02_logging.ipynb", ("fit_distance_curve",)),
    ("03_door_detection.ipynb", ("detect_openings",)),
    ("04_topomap.ipynb", ("ring_distance", "build_ring")),
    ("05_planner.ipynb", ("plan_next", "plan_route")),
    ("06_mission.ipynb", ("plan_next", "next_step")),
])
def test_the_notebooks_solutions_pass_the_hidden_tests(notebook, exercises):
    """What the notebooks teach (their instructor solutions) is what the grader expects."""
    path = NOTEBOOKS / notebook
    if not path.exists():
        pytest.skip(f"{notebook} is not in this checkout")
    r = grade(path, exercises=exercises)
    assert r["score"] == sum(FULL[e] for e in exercises), [
        (t["name"], t["output"][:300]) for t in r["tests"] if t["status"] != "passed"]


def test_mutants_of_the_lesson_1_2_4_6_exercises_lose_their_own_tests():
    r = grade(FIXTURES / "mutant_lessons.py", exercises=NEW)
    lost = {"pulses_to_mm": "bad input", "fit_distance_curve": "0 and 1023",
            "build_ring": "counter-clockwise", "next_step": "wraps round"}
    for name, title in lost.items():
        t = find_test(r, name, title)
        assert t["score"] <= 0.6 * t["max_score"], (name, t)
        assert "Smallest failing case found" in t["output"] or name == "pulses_to_mm"
    assert "must raise ValueError" in find_test(r, "pulses_to_mm", "bad input")["output"]
    assert "always clockwise" in find_test(r, "build_ring", "counter-clockwise")["output"]
    assert "wrapping round" in find_test(r, "next_step", "wraps round")["output"]
    kept = {"pulses_to_mm": ("forward", "large"), "fit_distance_curve": ("noisy", "two"),
            "build_ring": ("a clockwise lap",), "next_step": ("pass", "corner next", "already at")}
    for name, titles in kept.items():
        for title in titles:
            assert find_test(r, name, title)["status"] == "passed", (name, title)
