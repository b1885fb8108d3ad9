"""contact.deepest_contact gives pymunk's contacts bit for bit, and the body resolves through it."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

from bard_lab import khepera
from bard_lab.sim.contact import deepest_contact, segment_table
from bard_lab.sim.world import World

R = float(khepera.RADIUS_MM)


def _pymunk_deepest(space, body, shape, x, y):
    body.position = (x, y)
    shape.cache_bb()
    deepest, normal = 0.0, (0.0, 0.0)
    for hit in space.shape_query(shape):
        for point in hit.contact_point_set.points:
            if point.distance < deepest:
                deepest = point.distance
                normal = (hit.contact_point_set.normal.x, hit.contact_point_set.normal.y)
    return deepest, normal


def _space(walls):
    space = pymunk.Space()
    for a, b in walls:
        space.add(pymunk.Segment(space.static_body, a, b, 0.0))
    body = pymunk.Body(0.07, pymunk.moment_for_circle(0.07, 0, R))
    shape = pymunk.Circle(body, R)
    space.add(body, shape)
    return space, body, shape


@pytest.mark.parametrize("world", ["bard", "lshape"])
def test_same_distance_and_normal_as_pymunk_on_random_poses_near_walls(world):
    walls = World.load(world).walls
    space, body, shape = _space(walls)
    table = segment_table(walls)
    rng = np.random.default_rng(7)
    compared = overlapping = 0
    for (ax, ay), (bx, by) in walls:
        for _ in range(400):
            # centres within 30 mm of a point on (or just past the ends of) the wall
            t = rng.uniform(-0.1, 1.1)
            x = ax + t * (bx - ax) + rng.uniform(-30.0, 30.0)
            y = ay + t * (by - ay) + rng.uniform(-30.0, 30.0)
            want = _pymunk_deepest(space, body, shape, x, y)
            distance, nx, ny, tie = deepest_contact(x, y, R, table)
            assert not tie
            assert (distance, (nx, ny)) == want, (x, y)
            compared += 1
            overlapping += distance < 0.0
    assert overlapping > compared // 3          # the poses really test contacts


def test_a_centre_on_the_wall_takes_the_wall_normal_as_pymunk_does():
    walls = [((0.0, 0.0), (100.0, 30.0))]
    space, body, shape = _space(walls)
    x, y = 50.0, 15.0                            # exactly on the segment
    distance, nx, ny, _ = deepest_contact(x, y, R, segment_table(walls))
    assert (distance, (nx, ny)) == _pymunk_deepest(space, body, shape, x, y)
    assert distance == pytest.approx(-R)


def test_an_exact_tie_between_two_walls_is_reported():
    walls = [((0.0, 0.0), (100.0, 0.0)), ((0.0, 0.0), (0.0, 100.0))]
    distance, _, _, tie = deepest_contact(20.0, 20.0, R, segment_table(walls))
    assert tie and distance == pytest.approx(-7.5)
    assert not deepest_contact(20.0, 21.0, R, segment_table(walls))[3]


def test_a_tie_is_resolved_by_pymunk_and_the_body_stops_in_the_corner(monkeypatch):
    from bard_lab.sim.physics import Body
    asked = []
    ask_pymunk = Body._pymunk_contact
    monkeypatch.setattr(Body, "_pymunk_contact",
                        lambda self, x, y: asked.append((x, y)) or ask_pymunk(self, x, y))
    world = World(walls=[((0.0, 0.0), (300.0, 0.0)), ((0.0, 0.0), (0.0, 300.0))])
    body = Body(world, (40.0, 40.0, 225.0), np.random.default_rng(0), noise=False)
    body.set_wheels(20, 20)                      # into the corner along its diagonal
    body.step(100)
    assert len(asked) > 50                       # equally deep into both walls, step after step
    assert (body.x_mm, body.y_mm) == pytest.approx((R, R), abs=1e-9)
    assert math.hypot(body.x_mm, body.y_mm) > R
