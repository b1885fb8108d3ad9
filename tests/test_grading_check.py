"""The in-notebook check: visible tests, time limit, copies, not-done stubs, shrinking."""

from __future__ import annotations

import runpy
import time

import pytest
from grading_support import FIXTURES

from bard_lab import planner
from bard_lab.detect import detect_openings
from bard_lab.grading import NotDoneYet, check
from bard_lab.grading.visible import HIDDEN_NOTE, check_report
from bard_lab.topomap import ring_distance

REFERENCES = {"plan_next": planner.plan_next, "plan_route": planner.plan_route,
              "ring_distance": ring_distance, "detect_openings": detect_openings}


@pytest.mark.parametrize("name", list(REFERENCES))
def test_reference_solutions_pass_and_the_note_says_hidden_tests_remain(name):
    report = check_report(name, REFERENCES[name])
    assert report.failed == [] and len(report.lines) > 10
    assert report.summary == f"{name}: {len(report.lines)} {HIDDEN_NOTE}."
    for text in (report.text(), report._repr_html_()):
        assert "visible tests passed; hidden tests run when graded" in text
        assert "all tests passed" not in text.lower()


def test_numpy_integers_from_a_correct_planner_pass():
    mod = runpy.run_path(str(FIXTURES / "correct.py"))
    for name in REFERENCES:
        assert check_report(name, mod[name]).failed == []


def test_a_stub_is_reported_as_not_done_yet():
    def plan_next(here, heading, mail, ring):
        raise NotDoneYet("plan_next")

    report = check_report("plan_next", plan_next)
    assert report.not_done and "not done yet" in report.summary
    assert len(report.lines) == 1


def test_an_endless_loop_is_stopped_and_reported():
    def ring_distance(here, dest, ring):
        while True:
            pass

    start = time.monotonic()
    report = check_report("ring_distance", ring_distance, time_limit_s=0.2)
    assert time.monotonic() - start < 2
    assert "ran past the time limit" in report.summary
    assert "did not finish within 0.2 s" in report.lines[-1].verdict.message
    assert "stopped" in report.lines[-1].verdict.message


def test_a_function_that_changes_its_arguments_is_told_and_cannot_spoil_later_tests():
    seen = []

    def plan_next(here, heading, mail, ring):
        seen.append(dict(mail))
        answer = planner.plan_next(here, heading, mail, ring)
        mail.clear()
        ring.reverse()
        return answer

    report = check_report("plan_next", plan_next)
    good = [t for t in report.lines if t.verdict.passed]
    assert all(t.name.startswith("bad input") for t in good)
    first = report.failed[0].verdict.message
    assert "changed its argument(s) mail, ring" in first
    assert seen[0] == {101: 1} and seen[1] == {102: 1, 101: 1}  # fresh inputs every time


def test_a_randomised_failure_is_shrunk_to_a_minimal_counterexample():
    mod = runpy.run_path(str(FIXTURES / "mutant_tiebreak.py"))
    report = check_report("plan_next", mod["plan_next"])
    shrunk = [t for t in report.failed if "Smallest failing case" in t.verdict.message]
    assert shrunk, report.text()
    message = shrunk[0].verdict.message
    assert "ring = [101, 102, 103]" in message or "ring = [101, 102, 103, 104]" in message
    assert "Rule 3" in message


def test_check_prints_text_outside_a_notebook(capsys):
    check("ring_distance", ring_distance)
    out = capsys.readouterr().out
    assert out.startswith("ring_distance: ") and HIDDEN_NOTE in out and "[pass]" in out


def test_check_shows_html_and_plain_text_in_ipython():
    from IPython.core.interactiveshell import InteractiveShell

    shell = InteractiveShell.instance()
    shown = []
    shell.display_pub.publish = lambda data, **kw: shown.append(data)
    try:
        check("ring_distance", ring_distance)
    finally:
        InteractiveShell.clear_instance()
    assert shown and "text/html" in shown[0] and "text/plain" in shown[0]
    assert "<table>" in shown[0]["text/html"] and HIDDEN_NOTE in shown[0]["text/plain"]


def test_bad_arguments_to_check_are_clear_errors():
    with pytest.raises(ValueError, match="unknown exercise"):
        check_report("plan_nxt", planner.plan_next)
    with pytest.raises(TypeError, match="needs your function"):
        check_report("plan_next", "plan_next")
