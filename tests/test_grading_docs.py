"""The grading package's docstring examples run (they document the API)."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["cases", "errors", "exercises", "extract", "gradescope", "judge", "shrink",
           "synthetic", "visible"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(f"bard_lab.grading.{name}")
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_check_is_the_function_whatever_was_imported_first():
    import bard_lab.grading.visible  # noqa: F401
    from bard_lab.grading import check

    assert callable(check) and check.__module__ == "bard_lab.grading.visible"


def test_the_instructor_guides_assignment_table_is_the_code():
    """docs/instructor.md's table of assignments says what grading/assignments.py declares."""
    import re
    from pathlib import Path

    from bard_lab.grading.assignments import ASSIGNMENTS
    from bard_lab.grading.exercises import EXERCISES

    text = (Path(__file__).resolve().parent.parent / "docs" / "instructor.md").read_text()
    rows = {}
    for line in text.splitlines():
        m = re.match(r"\| `(lesson\d)` \| `([^`]+)` \|(.*?)\|(.*?)\|$", line)
        if m:
            rows[m.group(1)] = m.groups()[1:]
    assert sorted(rows) == sorted(ASSIGNMENTS)
    for name, a in ASSIGNMENTS.items():
        notebook, graded, helpers = rows[name]
        assert notebook == a.notebook
        found = dict(re.findall(r"`(\w+)` \((\d+)\)", graded))
        assert {k: float(v) for k, v in found.items()} == a.points, name
        want = sorted({h for ex in a.points for h in EXERCISES[ex].helpers})
        assert sorted(re.findall(r"`([\w.]+)`", helpers)) == want, name
