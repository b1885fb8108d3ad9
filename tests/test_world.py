"""World files: loading, validation errors that name the field, places, start poses, truth."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import pytest

from bard_lab import khepera
from bard_lab.sim import World, WorldError
from bard_lab.sim.world import FOLLOW_GAP_MM, WORLDS_DIR

RANGE_MM = 40.0


def bard_data() -> dict:
    return json.loads((WORLDS_DIR / "bard.json").read_text())


def write(tmp_path, data, name="w.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


# ---- shipped worlds -----------------------------------------------------------------------
def test_shipped_worlds_are_listed_and_load():
    assert {"bard", "bard8", "lshape"} <= set(World.shipped())
    for name in World.shipped():
        world = World.load(name)
        assert world.name == name
        assert len(world.offices) >= 3


def test_bard_follows_the_paper():
    world = World.load("bard")
    x0, y0, x1, y1 = world.bounds
    assert (x1 - x0, y1 - y0) == (914.0, 762.0)          # 3 ft x 2.5 ft
    assert world.wall_height_mm == 51.0                  # about 2 in
    assert world.offices == [101, 102, 103, 104]
    assert [p.name for p in world.places] == ["101", "A", "102", "B", "103", "C", "104", "D"]
    assert all(world.corner_kind(c) == "outside" for c in "ABCD")
    for office in world.offices:
        door = world.place(office).door
        assert door.width_mm > khepera.DIAMETER_MM + 2 * FOLLOW_GAP_MM / 2


def test_bard8_has_two_offices_on_each_face():
    world = World.load("bard8")
    assert world.offices == list(range(101, 109))
    names = [p.name for p in world.places]
    # between consecutive corners there are exactly two offices
    corners = [i for i, n in enumerate(names) if n.isalpha()]
    gaps = [(corners[(k + 1) % 4] - corners[k]) % len(names) - 1 for k in range(4)]
    assert gaps == [2, 2, 2, 2]


def test_lshape_has_an_inside_corner():
    world = World.load("lshape")
    kinds = {c: world.corner_kind(c) for c in world.corners}
    assert list(kinds.values()).count("inside") == 1
    assert kinds["B"] == "inside"


def test_load_accepts_a_path_and_a_world(tmp_path):
    path = write(tmp_path, bard_data(), "copy.json")
    world = World.load(path)
    assert world.offices == [101, 102, 103, 104]
    assert World.load(world) is world


def test_custom_world_from_walls():
    world = World(walls=[((0, 0), (500, 0)), ((500, 0), (500, 300))], name="two walls")
    assert world.offices == [] and world.places == []
    assert world.clearance_mm(250, 100) == pytest.approx(100.0)
    with pytest.raises(ValueError, match="no office 101"):
        world.start_pose(101, "cw")


# ---- bad files name the field ---------------------------------------------------------------
def test_unknown_world_lists_the_shipped_ones():
    with pytest.raises(ValueError, match=r"unknown world 'nowhere'.*bard"):
        World.load("nowhere")
    with pytest.raises(ValueError, match="does not exist"):
        World.load("/no/such/world.json")


def test_invalid_json_is_reported(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text("{ not json")
    with pytest.raises(WorldError, match="bad.json: not valid JSON"):
        World.load(path)


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d.pop("walls"), "missing field 'walls'"),
        (lambda d: d.update(colour="red"), r"unknown field\(s\) \['colour'\]"),
        (lambda d: d["walls"].__setitem__(2, [[0, 0]]), r"walls\[2\] must be a segment"),
        (lambda d: d["walls"].__setitem__(3, [[0, 0], [0, "x"]]), r"walls\[3\]\[1\]\[1\] must be"),
        (lambda d: d["walls"].__setitem__(1, [[5, 5], [5, 5]]), r"walls\[1\] has zero length"),
        (lambda d: d.update(wall_height_mm=-1), "wall_height_mm must be positive"),
        (lambda d: d["places"][0]["door"].update(width_mm=40),
         r"places\[0\]\.door\.width_mm must exceed the robot's 55 mm"),
        (lambda d: d["places"][2].update(number="102"),
         r"places\[2\]\.number must be a positive integer"),
        (lambda d: d["places"][0]["door"].update(centre=[300, 300]),
         r"places\[0\] \(office 101\) door\.centre .* is not in a gap"),
        (lambda d: d["places"][1].update(at=[500, 500]), r"places\[1\] \(corner A\)"),
        (lambda d: d["places"][3].update(kind="lift"), r"places\[3\]\.kind must be"),
        (lambda d: d["places"][4].update(floor=[[0, 0], [1, 1]]), r"places\[4\]\.floor"),
        (lambda d: d["places"].reverse(), "clockwise"),
        (lambda d: d["places"][1].update(letter="B"), r"duplicate place name\(s\) \['B'\]"),
    ],
)
def test_bad_world_files_name_the_bad_field(tmp_path, mutate, message):
    data = copy.deepcopy(bard_data())
    mutate(data)
    with pytest.raises(WorldError, match=message):
        World.load(write(tmp_path, data, "broken.json"))


def test_world_error_is_a_value_error():
    assert issubclass(WorldError, ValueError)


# ---- start poses ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["bard", "bard8", "lshape"])
def test_start_poses_sit_beside_the_door_at_the_following_gap(name):
    world = World.load(name)
    for office in world.offices:
        door = world.place(office).door
        for heading, side in (("cw", "right"), ("ccw", "left")):
            x, y, h = world.start_pose(office, heading)
            assert math.dist((x, y), door.centre) == pytest.approx(
                khepera.RADIUS_MM + FOLLOW_GAP_MM)
            truth = world.truth_at(x, y, h, RANGE_MM)
            assert getattr(truth, side) == f"door:{office}", (office, heading)
            assert truth.office is None and not truth.contact


def test_start_pose_headings_go_round_the_block():
    world = World.load("bard")
    assert world.start_pose(101, "cw") == (620.5, 679.5, 0.0)      # north face, heading east
    assert world.start_pose(101, "ccw")[2] == 180.0
    assert world.start_pose(102, "cw")[2] == 270.0                 # east face, heading south


def test_start_pose_bad_arguments():
    world = World.load("bard")
    with pytest.raises(ValueError, match="heading must be 'cw' or 'ccw'"):
        world.start_pose(101, "north")
    with pytest.raises(ValueError, match="no office 105"):
        world.start_pose(105, "cw")
    with pytest.raises(TypeError, match="office number"):
        world.start_pose("101", "cw")


# ---- ground truth geometry ------------------------------------------------------------------
def test_truth_sides_in_bard():
    world = World.load("bard")
    # following the north face clockwise, west of 101's door: the block wall on the right
    t = world.truth_at(500.0, 679.5, 0.0, RANGE_MM)
    assert (t.right, t.left) == ("wall", "none")
    # just past the end of the north face, heading east: the wall has ended at corner A
    t = world.truth_at(800.0, 670.0, 0.0, RANGE_MM)
    assert t.right == "corner:A"
    # the same place facing the other way: the corner is on the left
    t = world.truth_at(800.0, 670.0, 180.0, RANGE_MM)
    assert t.left == "corner:A"
    # turned right round the corner, the side ray meets the east face again
    t = world.truth_at(815.0, 620.0, -90.0, RANGE_MM)
    assert t.right == "wall"
    # inside office 101
    t = world.truth_at(620.0, 500.0, 90.0, RANGE_MM)
    assert t.office == 101 and (t.left, t.right) == ("none", "none")
    # overlapping a wall is contact
    assert world.truth_at(500.0, 650.0, 0.0, RANGE_MM).contact
    # in the doorway itself the body clears both door posts
    assert not world.truth_at(620.5, 640.0, 270.0, RANGE_MM).contact


def test_truth_inside_corner_in_lshape():
    world = World.load("lshape")
    bx, by = world.place("B").at
    x = bx + khepera.RADIUS_MM + FOLLOW_GAP_MM  # following the inside face A-B clockwise
    # heading south along the inside face up to the corner B (the wall ahead): the side wall
    # runs on until the wall ahead, so the side sensor meets a wall all the way: no opening
    for dy in (180.0, 100.0, 60.0, 40.0, khepera.RADIUS_MM + FOLLOW_GAP_MM):
        assert world.truth_at(x, by + dy, 270.0, RANGE_MM).right == "wall", dy
    # turned at B and following the next face east: the wall, then office 102's door
    y = by + khepera.RADIUS_MM + FOLLOW_GAP_MM
    door = world.place(102).door
    assert world.truth_at(door.centre[0] - door.width_mm / 2 - 20.0, y, 0.0, RANGE_MM).right \
        == "wall"
    assert world.truth_at(door.centre[0], y, 0.0, RANGE_MM).right == "door:102"


def off_line_mm(point, wall):
    """Distance from ``point`` to the infinite line through ``wall``."""
    (ax, ay), (bx, by) = wall
    return abs((point[0] - ax) * (by - ay) - (point[1] - ay) * (bx - ax)) / math.dist(*wall)


def door_clearances_mm(world, office):
    """Along the block face of ``office``'s door: from each end of the face (a corner on the
    door's line) to the nearer edge of the door's gap, mm, by corner letter."""
    door = world.place(office).door
    (ax, ay), (bx, by) = next(w for w in world.walls if off_line_mm(door.centre, w) < 0.5)
    length = math.dist((ax, ay), (bx, by))
    ux, uy = (bx - ax) / length, (by - ay) / length
    found = {}
    for letter in world.corners:
        at = world.place(letter).at
        if off_line_mm(at, ((ax, ay), (bx, by))) < 0.5:
            along = (at[0] - door.centre[0]) * ux + (at[1] - door.centre[1]) * uy
            found[letter] = abs(along) - door.width_mm / 2
    return found


def test_lshape_doors_start_well_clear_of_the_corners():
    # A robot that has just turned a corner (inside corner B above all) must be on the new
    # wall before a door opens beside it: every door starts >= 100 mm from both ends of its face.
    world = World.load("lshape")
    faces = {o: door_clearances_mm(world, o) for o in world.offices}
    assert {o: sorted(f) for o, f in faces.items()} == {
        101: ["A", "F"], 102: ["B", "C"], 103: ["C", "D"], 104: ["D", "E"]}
    assert all(gap >= 100.0 for f in faces.values() for gap in f.values()), faces
    assert [p.name for p in world.places][2:4] == ["B", "102"]  # 102 right after B
    # office 102's door (on the face's south side) opens onto its own floor at both edges
    door = world.place(102).door
    for edge_x in (door.centre[0] - door.width_mm / 2, door.centre[0] + door.width_mm / 2):
        assert world.office_at(edge_x, door.centre[1] - 5.0) == 102


def test_lshape_noise_trace_pose_is_open_floor():
    # data/noise_still_lshape.csv is recorded standing still here: nothing must be in IR range
    from bard_lab.traces import load_trace

    trace = load_trace(Path(__file__).parents[1] / "data" / "noise_still_lshape.csv")
    x, y, _ = trace.meta["start"]
    world = World.load("lshape")
    assert trace.meta["world"] == "lshape"
    assert world.encloses(x, y) and world.office_at(x, y) is None
    assert world.clearance_mm(x, y) > 150.0


def test_beside_rejects_a_bad_side():
    with pytest.raises(ValueError, match="side must be"):
        World.load("bard").beside(0, 0, 0, "up", RANGE_MM)
