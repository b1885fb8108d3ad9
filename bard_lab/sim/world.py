"""Re-export of :mod:`bard_lab.world`, where the world description now lives.

The world is the robot's map as much as the simulator's input, so it sits outside ``sim/``;
``from bard_lab.sim.world import World`` (and every other name below) keeps working.

Example:
    >>> from bard_lab.sim.world import World
    >>> import bard_lab.world
    >>> World is bard_lab.world.World
    True
"""

from ..world import (
    CONTACT_TOL_MM,
    DEFAULT_WALL_HEIGHT_MM,
    FOLLOW_GAP_MM,
    WORLDS_DIR,
    Door,
    Place,
    Point,
    Segment,
    Truth,
    World,
    WorldError,
    point_in_polygon,
)

__all__ = [
    "CONTACT_TOL_MM", "DEFAULT_WALL_HEIGHT_MM", "FOLLOW_GAP_MM", "WORLDS_DIR", "Door", "Place",
    "Point", "Segment", "Truth", "World", "WorldError", "point_in_polygon",
]
