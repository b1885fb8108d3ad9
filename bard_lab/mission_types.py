"""The small types that the mission (:mod:`bard_lab.mission`) and its driver
(:mod:`bard_lab.corridor`) share: what a driver reports at a place (:class:`Sighting`) and the
mission's errors. Both modules import them from here, so neither imports the other; the
mission re-exports them (``bard_lab.mission.MissionError`` and so on).

Example:
    >>> from bard_lab.mission_types import DeadlineReached, MissionError, Sighting
    >>> Sighting("office", 62.0, frozenset({"door:102"})).kind
    'office'
    >>> err = DeadlineReached("still following the wall", expected="the next place")
    >>> isinstance(err, MissionError), err.expected
    (True, 'the next place')
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from .errors import BardLabError

if TYPE_CHECKING:  # pragma: no cover - for the annotation only; no import at run time
    from .mission import MissionLog

__all__ = ["DeadlineReached", "MissionError", "PlannerError", "Sighting"]


class MissionError(BardLabError):
    """The mission could not go on. ``expected`` and ``seen`` say what went wrong."""

    def __init__(self, message: str, expected: str = "", seen: str = "") -> None:
        super().__init__(message)
        self.expected = expected
        self.seen = seen
        self.log: MissionLog | None = None  # the log up to the failure, set by deliver()


class PlannerError(MissionError):
    """The planner raised, or answered something that is not a usable plan."""


class DeadlineReached(MissionError):
    """Raised by a driver when the deadline it was given passes; ``deliver`` turns it into a
    MissionError that names the limit (no progress, or the whole mission's time)."""


@dataclass(frozen=True)
class Sighting:
    """What the robot met at a place: ``kind`` "office" (a door) or "corner" as judged by the
    driver (the kinds of :class:`bard_lab.topomap.Node`),
    ``gap_mm`` the length of the opening along the wall (0 at an inside corner, where a wall
    comes up ahead), and ``truth`` the simulator's labels beside the robot meanwhile
    (such as ``"door:102"``; empty on a real robot)."""

    kind: str
    gap_mm: float
    truth: frozenset[str] = frozenset()
