"""How check()'s report reads: the summary line first, failures before passes, no split words."""

from __future__ import annotations

import re

from bard_lab.grading.judge import Verdict
from bard_lab.grading.visible import TEXT_WIDTH, CheckReport, TestLine, check_report


def _swapped(here, dest, ring):  # cw and ccw swapped: some visible tests fail, some pass
    i, j, n = ring.index(here), ring.index(dest), len(ring)
    return (i - j) % n, (j - i) % n


def test_the_summary_comes_first_then_the_failures_then_the_passes():
    report = check_report("ring_distance", _swapped)
    assert report.failed and report.passed
    lines = report.text().splitlines()
    assert lines[0] == report.summary and "\n" not in report.summary
    marks = [m for m in re.findall(r"^  \[(pass|FAIL|todo)\]", report.text(), re.M)]
    assert marks == ["FAIL"] * len(report.failed) + ["pass"] * len(report.passed)
    page = report._repr_html_()
    assert page.index(report.summary) < page.index(">FAIL<")
    assert page.rindex(">FAIL<") < page.index(">pass<")


def _long_report() -> CheckReport:
    word = "supercalifragilisticexpialidocious"
    message = "Situation: " + " ".join(f"{word}{k}" for k in range(12)) + "\n" + "x" * 130
    report = CheckReport("demo")
    report.lines = [TestLine("a passing test", Verdict("passed", "")),
                    TestLine("a failing test with a long story", Verdict("failed", message))]
    return report


def test_text_wraps_long_lines_between_words_only():
    report = _long_report()
    text = report.text()
    for line in text.splitlines():
        # every line is short, except one holding a single word too long for any line
        assert len(line) <= TEXT_WIDTH or len(line.split()) == 1, line
    # each word of the message is whole on some line: none was split
    assert set(report.lines[1].verdict.message.split()) <= set(text.split())
    assert len(text.splitlines()) > 4  # and the long line was wrapped
    assert text.splitlines()[1] == "  [FAIL] a failing test with a long story"
    assert "x" * 130 in text  # not split


def test_html_blocks_wrap_between_words_only():
    page = _long_report()._repr_html_()
    styles = re.findall(r"<(?:pre|td)[^>]*style='([^']*)'", page)
    blocks = [s for s in styles if "white-space" in s]
    assert blocks and all("white-space:pre-wrap" in s and "word-break:normal" in s
                          and "overflow-wrap:normal" in s for s in blocks)
    assert "break-all" not in page and "break-word" not in page
