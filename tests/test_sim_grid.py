"""The simulator's one point-to-segment distance (bard_lab/sim/grid.py), checked against the
World's own scalar clearance and against hand-worked cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bard_lab.sim import World
from bard_lab.sim.grid import end_distances, segment_distances
from bard_lab.sim.physics import distance_to_walls


def test_hand_worked_distances_to_a_segment():
    walls = np.array([((0.0, 0.0), (100.0, 0.0)), ((0.0, 0.0), (0.0, 50.0))])
    px, py = np.array([50.0, 130.0, -30.0, 10.0]), np.array([40.0, 0.0, -40.0, 80.0])
    d = segment_distances(px, py, walls)
    assert d.shape == (4, 2)
    # beside the middle, past the far end, behind the shared first end, beyond the second wall
    assert d[:, 0].tolist() == [40.0, 30.0, 50.0, 80.0]
    assert d[:, 1].tolist() == [50.0, 130.0, 50.0, pytest.approx(math.hypot(10.0, 30.0))]
    first, second = end_distances(px, py, walls)
    assert first[:, 0].tolist() == [pytest.approx(math.hypot(50, 40)), 130.0, 50.0,
                                    pytest.approx(math.hypot(10, 80))]
    assert second[:, 0].tolist() == [pytest.approx(math.hypot(50, 40)), 30.0,
                                     pytest.approx(math.hypot(130, 40)),
                                     pytest.approx(math.hypot(90, 80))]


@pytest.mark.parametrize("name", ["bard", "bard8", "lshape"])
def test_nearest_wall_agrees_with_the_worlds_clearance(name):
    world = World.load(name)
    rng = np.random.default_rng(7)
    x0, y0, x1, y1 = world.bounds
    px, py = rng.uniform(x0 - 100, x1 + 100, 300), rng.uniform(y0 - 100, y1 + 100, 300)
    nearest = segment_distances(px, py, np.asarray(world.walls, dtype=float)).min(axis=1)
    by_world = [world.clearance_mm(x, y) for x, y in zip(px, py, strict=True)]
    assert nearest.tolist() == pytest.approx(by_world)
    assert distance_to_walls(px, py, world).tolist() == nearest.tolist()
