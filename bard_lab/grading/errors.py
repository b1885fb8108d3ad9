"""Exceptions of the grading package.

``NotDoneYet`` is what a notebook's exercise stub raises until the student writes the function::

    def plan_next(here, heading, mail, ring):
        raise NotDoneYet("plan_next")

``check`` and the grader report such a function as "not done yet" rather than as a failure of
each test.
"""

from __future__ import annotations

from ..errors import BardLabError


class NotDoneYet(NotImplementedError):
    """An exercise stub that the student has not written yet.

    Example:
        >>> raise NotDoneYet("plan_next")
        Traceback (most recent call last):
        ...
        bard_lab.grading.errors.NotDoneYet: plan_next is not done yet
    """

    def __init__(self, exercise: str = "this exercise") -> None:
        super().__init__(f"{exercise} is not done yet")
        self.exercise = exercise


class GraderError(BardLabError):
    """The grader itself could not do its job (not the student's fault)."""
