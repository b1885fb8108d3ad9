"""The strict world rules (bard_lab.world_rules): each broken rule is rejected with a message
naming the file, the field and the fix; every shipped world passes; old imports still work."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bard_lab.world import World, WorldError

ROOT = Path(__file__).parents[1]


def small_world() -> dict:
    """A 600 x 300 block in an 800 x 500 room (corridor 100 mm), two offices split at x = 400:
    office 1's door on the north face (gap 250-335), office 2's on the south face (465-550)."""
    return {
        "name": "small",
        "walls": [
            [[0, 0], [800, 0]], [[800, 0], [800, 500]], [[800, 500], [0, 500]], [[0, 500], [0, 0]],
            [[100, 400], [250, 400]], [[335, 400], [700, 400]],        # 4, 5: north face
            [[700, 400], [700, 100]],                                   # 6: east face
            [[700, 100], [550, 100]], [[465, 100], [100, 100]],        # 7, 8: south face
            [[100, 100], [100, 400]],                                   # 9: west face
            [[400, 100], [400, 400]],                                   # 10: between offices
        ],
        "places": [
            {"kind": "office", "number": 1, "door": {"centre": [292.5, 400], "width_mm": 85},
             "floor": [[100, 100], [400, 100], [400, 400], [100, 400]]},
            {"kind": "corner", "letter": "A", "at": [700, 400]},
            {"kind": "corner", "letter": "B", "at": [700, 100]},
            {"kind": "office", "number": 2, "door": {"centre": [507.5, 100], "width_mm": 85},
             "floor": [[400, 100], [700, 100], [700, 400], [400, 400]]},
            {"kind": "corner", "letter": "C", "at": [100, 100]},
            {"kind": "corner", "letter": "D", "at": [100, 400]},
        ],
    }


def load(tmp_path: Path, data: dict) -> World:
    path = tmp_path / "broken.json"
    path.write_text(json.dumps(data))
    return World.load(path)


def problems_of(tmp_path: Path, data: dict) -> list[str]:
    with pytest.raises(WorldError) as err:
        load(tmp_path, data)
    messages = [p.message for p in err.value.problems]
    assert all(m.startswith("broken.json: ") for m in messages), messages
    for m in messages:                      # the error's text holds every problem
        assert m in str(err.value)
    return messages


def test_the_small_world_passes(tmp_path):
    world = load(tmp_path, small_world())
    assert world.block_outline == ((100, 100), (100, 400), (700, 400), (700, 100))
    assert world.layout.turn_kinds == ("outside",) * 4
    assert world.layout.corridor_mm == pytest.approx(100.0)
    assert world.layout.door_clearances_mm == {"1": 150.0, "2": 150.0}


# ---- a door's centre is its gap's midpoint, width_mm the gap --------------------------------
def test_door_centre_on_solid_wall_with_a_gap_elsewhere_on_the_line(tmp_path):
    data = small_world()
    data["places"][0]["door"]["centre"] = [200, 400]     # on wall 4; wall 5 is on the same line
    [message] = problems_of(tmp_path, data)
    assert "places[0] (office 1) door.centre [200, 400] is on solid wall" in message
    assert "nearest gap on that line runs from [250, 400] to [335, 400]" in message
    assert "set centre to [292.5, 400]" in message


def test_door_centre_off_the_middle_of_its_gap(tmp_path):
    data = small_world()
    data["places"][0]["door"]["centre"] = [300, 400]
    [message] = problems_of(tmp_path, data)
    assert "places[0] (office 1) door.centre [300, 400] is 7.5 mm from the middle" in message
    assert "set centre to [292.5, 400]" in message


def test_door_centre_within_1_mm_is_accepted(tmp_path):
    data = small_world()
    data["places"][0]["door"].update(centre=[293.4, 400], width_mm=85.9)
    assert load(tmp_path, data).offices == [1, 2]


@pytest.mark.parametrize("width_mm", [120, 60, 86.5])
def test_door_width_must_be_the_gap(tmp_path, width_mm):
    data = small_world()
    data["places"][3]["door"]["width_mm"] = width_mm
    [message] = problems_of(tmp_path, data)
    assert f"places[3] (office 2) door.width_mm is {width_mm:g} but its gap" in message
    assert "is 85.0 mm wide: set width_mm to 85" in message


def test_door_not_on_any_wall_line(tmp_path):
    data = small_world()
    data["places"][0]["door"]["centre"] = [250, 250]
    [message] = problems_of(tmp_path, data)
    assert "places[0] (office 1) door.centre [250, 250] is not in a gap of a wall" in message
    assert "midway between two wall ends" in message


def test_door_in_the_outer_wall_is_not_on_the_block(tmp_path):
    data = small_world()
    data["walls"][2:3] = [[[800, 500], [335, 500]], [[250, 500], [0, 500]]]
    data["places"][0]["door"]["centre"] = [292.5, 500]
    [message] = problems_of(tmp_path, data)
    assert "places are on 2 separate groups of walls (1; A, B, 2, C, D)" in message
    assert "join the block's walls or move the places onto it" in message


def test_door_inside_the_block_is_not_on_its_outline(tmp_path):
    data = small_world()
    data["walls"][4:6] = [[[100, 400], [700, 400]]]                 # north face closed
    data["walls"][-1:] = [[[400, 100], [400, 207.5]], [[400, 292.5], [400, 400]]]
    data["places"][0]["door"]["centre"] = [400, 250]                # between the offices
    messages = problems_of(tmp_path, data)
    assert any("places[0] (office 1) door.centre [400, 250] is in a gap that is not on the "
               "outside of the block" in m and "move the door to a block face" in m
               for m in messages), messages


# ---- every turn of the block's outline is a place, at the turn -------------------------------
def test_corner_place_24_mm_along_a_straight_wall(tmp_path):
    data = small_world()
    data["places"][1]["at"] = [676, 400]
    messages = problems_of(tmp_path, data)
    assert any("places[1] (corner A) at [676, 400] is not a turn of the block's outline (the "
               "nearest turn is [700, 400], 24.0 mm away): set 'at' to [700, 400]" in m
               for m in messages), messages
    assert any("the block's outline turns at [700, 400]" in m and "no corner place" in m
               for m in messages), messages


def test_corner_place_at_a_wall_junction_that_is_no_turn(tmp_path):
    # (400, 400) is where the wall between the offices meets the north face: three walls
    # meet, but the outline runs straight on
    data = small_world()
    data["places"].insert(1, {"kind": "corner", "letter": "X", "at": [400, 400]})
    messages = problems_of(tmp_path, data)
    assert any("places[1] (corner X) at [400, 400] is not a turn of the block's outline" in m
               for m in messages), messages


def test_block_corner_left_out_of_the_places(tmp_path):
    data = small_world()
    del data["places"][2]                                     # corner B
    [message] = problems_of(tmp_path, data)
    assert "places: the block's outline turns at [700, 100] (an outside corner) but no corner " \
           "place is there" in message
    assert 'add {"kind": "corner", "letter": ..., "at": [700, 100]} to places, between A and 2' \
        in message


def test_places_must_follow_the_outline_clockwise(tmp_path):
    data = small_world()
    data["places"][1], data["places"][2] = data["places"][2], data["places"][1]
    [message] = problems_of(tmp_path, data)
    assert "places must be listed clockwise round the block" in message
    assert "got 1, B, A, 2, C, D; clockwise from 1 the outline meets 1, A, B, 2, C, D" in message


# ---- a door starts at least 100 mm from the ends of its face ---------------------------------
def near_corner_door(data: dict) -> dict:
    data["walls"][4:6] = [[[100, 400], [120, 400]], [[205, 400], [700, 400]]]
    data["places"][0]["door"]["centre"] = [162.5, 400]
    return data


def test_door_20_mm_from_a_corner(tmp_path):
    [message] = problems_of(tmp_path, near_corner_door(small_world()))
    assert "places[0] (office 1) door: its nearer edge is 20.0 mm from corner D" in message
    assert "at least 100 mm from both ends of its face" in message
    assert "move door.centre 80.0 mm further from corner D" in message


def test_min_door_clearance_mm_lowers_the_rule_for_one_world(tmp_path):
    data = near_corner_door(small_world())
    data["min_door_clearance_mm"] = 20
    world = load(tmp_path, data)
    assert world.min_door_clearance_mm == 20.0
    assert world.layout.door_clearances_mm["1"] == pytest.approx(20.0)
    data["min_door_clearance_mm"] = -5
    with pytest.raises(WorldError, match="min_door_clearance_mm must be >= 0"):
        load(tmp_path, data)


# ---- each office floor lies inside the block, behind its door ---------------------------------
def test_office_floor_outside_the_room(tmp_path):
    data = small_world()
    data["places"][0]["floor"] = [[100, 100], [400, 100], [400, 450], [100, 450]]
    [message] = problems_of(tmp_path, data)
    assert "places[0] (office 1) floor leaves the block: its edge from floor[1] to floor[2] is " \
           "outside at [400, 405]" in message
    assert "move its points onto or inside the outline" in message


def test_office_floor_not_behind_its_door(tmp_path):
    data = small_world()
    data["places"][0]["floor"] = [[100, 100], [400, 100], [400, 300], [100, 300]]
    [message] = problems_of(tmp_path, data)
    assert "places[0] (office 1) floor is not behind its door" in message
    assert "the floor must reach the door's gap ([250, 400] to [335, 400]) from inside the " \
           "block" in message


# ---- every problem at once ---------------------------------------------------------------------
def test_every_problem_is_listed(tmp_path):
    data = near_corner_door(small_world())
    data["places"][3]["door"]["width_mm"] = 120
    del data["places"][2]
    with pytest.raises(WorldError) as err:
        load(tmp_path, data)
    # the width is a door problem: the outline (corners, clearance) is only traced once every
    # door has its gap, so the first stage reports it alone
    [only] = err.value.problems
    assert "places[2] (office 2) door.width_mm is 120" in only.message
    data["places"][2]["door"]["width_mm"] = 85
    with pytest.raises(WorldError) as err:
        load(tmp_path, data)
    text = str(err.value)
    assert text.startswith("broken.json: 2 problems:\n  1. broken.json: ")
    assert "corner D" in text and "[700, 100]" in text
    assert all(p.at is not None for p in err.value.problems)


def test_a_world_without_places_has_no_block_rules():
    world = World.load(ROOT / "data" / "worlds" / "calibration_wall.json")
    assert world.places == [] and world.block_outline == ()


# ---- every shipped world, and the fixture --------------------------------------------------------
def test_every_shipped_world_passes():
    lowered = {}
    for name in World.shipped():
        world = World.load(name)
        assert world.block_outline, name
        assert len(world.block_outline) == len(world.corners)
        assert min(world.layout.door_clearances_mm.values()) >= world.min_door_clearance_mm
        if world.min_door_clearance_mm != 100.0:
            lowered[name] = world.min_door_clearance_mm
    # only the two oldest worlds lower the 100 mm rule (their doors are 81-83 mm from a corner)
    assert lowered == {"bard": 80.0, "bard8": 80.0}
    assert {"tblock", "corridor95", "doors70"} <= set(World.shipped())


def test_the_stub_fixture_loads_only_with_its_stated_clearance(tmp_path):
    path = ROOT / "tests" / "fixtures" / "worlds" / "lshape_stub.json"
    world = World.load(path)
    assert world.min_door_clearance_mm == 35.0
    assert world.layout.door_clearances_mm["102"] == pytest.approx(39.0)
    data = json.loads(path.read_text())
    del data["min_door_clearance_mm"]
    messages = problems_of(tmp_path, data)
    assert any("places[3] (office 102) door: its nearer edge is 39.0 mm from corner B" in m
               for m in messages), messages


def test_old_imports_still_work():
    import bard_lab
    import bard_lab.sim
    import bard_lab.world
    from bard_lab.sim.world import (
        CONTACT_TOL_MM,
        FOLLOW_GAP_MM,
        WORLDS_DIR,
        Door,
        Place,
        Truth,
        point_in_polygon,
    )
    from bard_lab.sim.world import World as OldWorld
    from bard_lab.sim.world import WorldError as OldWorldError

    assert OldWorld is World is bard_lab.sim.World is bard_lab.World
    assert OldWorldError is WorldError is bard_lab.sim.WorldError
    assert (Door, Place, Truth) == (bard_lab.world.Door, bard_lab.world.Place,
                                    bard_lab.world.Truth)
    assert (FOLLOW_GAP_MM, CONTACT_TOL_MM) == (20.0, 0.5)
    assert point_in_polygon is bard_lab.world.point_in_polygon
    assert (WORLDS_DIR / "bard.json").is_file()
    assert OldWorld.load("bard").offices == [101, 102, 103, 104]

