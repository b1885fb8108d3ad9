"""BARD Lab: a Jupyter robotics kit around BARD, the Bonaventure Automated Robotic Delivery
System (McClarigan & Harlan, St. Bonaventure University, 2000).

One robot API, three backends (a real Khepera on a serial port, an in-process pymunk
simulation, and that simulation served as a virtual Khepera on a pty or TCP port)::

    >>> import bard_lab
    >>> with bard_lab.connect("sim", seed=0, start=(101, "cw")) as robot:
    ...     readings = robot.proximity()
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from .connection import connect
from .errors import BardLabError, MotionTimeout, RobotClosedError, RobotError
from .robot import Robot, stop_all

__version__ = "0.1.0"

# Heavier parts load on first use, so `import bard_lab` stays quick and one missing optional
# piece (say, pyserial) never breaks the others.
_LAZY = {
    "KRobot": "bard_lab.serial_robot",
    "list_ports": "bard_lab.serial_robot",
    "deliver": "bard_lab.mission",
    "World": "bard_lab.world",
    "SimRobot": "bard_lab.sim.robot",
}

__all__ = [
    "BardLabError", "MotionTimeout", "Robot", "RobotClosedError", "RobotError",
    "connect", "stop_all", "__version__", *_LAZY,
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'bard_lab' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value
