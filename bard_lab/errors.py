"""The kit's exception types. Each backend's own errors derive from :class:`RobotError`."""

from __future__ import annotations


class BardLabError(Exception):
    """Base class of every error the kit raises on purpose."""


class RobotError(BardLabError):
    """A robot (any backend) could not do what was asked."""


class RobotClosedError(RobotError):
    """A method was called on a robot after ``close()``."""


class MotionTimeout(RobotError):
    """A move did not finish in the time it should have taken (the robot is stuck?)."""
