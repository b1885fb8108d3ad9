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
