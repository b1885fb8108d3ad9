"""The simulated BARD world: world files, pymunk physics, the IR model, and SimRobot.

Example:
    >>> from bard_lab.sim import SimRobot, World
    >>> robot = SimRobot(world=World.load("bard"), seed=0, start=(101, "cw"))
    >>> robot.truth().right
    'door:101'
    >>> robot.close()
"""

from ..world import Door, Place, Truth, World, WorldError
from .robot import SimRobot

__all__ = ["Door", "Place", "SimRobot", "Truth", "World", "WorldError"]
