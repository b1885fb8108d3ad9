"""Ground truth at doors and corners (the side sensor's beam), and scoring by stretches.

The truth is computed from the world's geometry and the robot's pose only
(:meth:`bard_lab.world.World.beside`, docs/simulator.md "Ground truth"): the side sensor's beam
meets a wall ("wall"), crosses a door's gap ("door:N") or meets nothing ("corner:X" near an
outside corner, else "none"). The poses here are built by hand in the shipped T-shaped world,
whose every wall is axis-aligned, so each boundary is known to the millimetre.
"""

from __future__ import annotations

import math

import pytest

import bard_lab
from bard_lab import khepera
from bard_lab.behaviors import follow_block
from bard_lab.detect import (
    LabelledRun,
    detect_in_stretches,
    detect_openings,
    stretch_starts,
    sweep_thresholds,
)
from bard_lab.traces import Trace, score_trace
from bard_lab.world import FOLLOW_GAP_MM, World

RANGE_MM = 49.25  # the shipped IR calibration's range (gap, body to wall)
OFF_MM = khepera.RADIUS_MM + FOLLOW_GAP_MM  # the centre's distance from a followed wall
SIDE = khepera.SENSOR_POSES[khepera.RIGHT_SIDE]  # 9.5 mm ahead of the centre, 23 mm aside


@pytest.fixture(scope="module")
def tblock() -> World:
    return World.load("tblock")


def test_the_beam_starts_at_the_side_sensor_and_reaches_range_past_the_body(tblock) -> None:
    (sx, sy), (ux, uy), length = tblock.side_beam(100.0, 200.0, 90.0, "right", RANGE_MM)
    # heading north: the right sensor is 9.5 mm ahead (north), 23 mm to the right (east)
    assert (sx, sy) == pytest.approx((123.0, 209.5))
    assert (ux, uy) == pytest.approx((1.0, 0.0))
    # the body's edge along the beam is sqrt(27.5^2 - 9.5^2) from the centre line
    inset = math.sqrt(khepera.RADIUS_MM ** 2 - SIDE.x_mm ** 2) - abs(SIDE.y_mm)
    assert length == pytest.approx(RANGE_MM + inset)
    (lx, ly), (vx, vy), _ = tblock.side_beam(100.0, 200.0, 90.0, "left", RANGE_MM)
    assert (lx, ly) == pytest.approx((77.0, 209.5)) and (vx, vy) == pytest.approx((-1.0, 0.0))
    with pytest.raises(ValueError, match="side must be 'left' or 'right'"):
        tblock.side_beam(0.0, 0.0, 0.0, "front", RANGE_MM)


def test_inside_corner_is_a_wall_up_to_it_and_through_the_spin(tblock) -> None:
    cx, cy = tblock.place("C").at  # where the stem's east face meets the bar (inside)
    assert tblock.corner_kind("C") == "inside"
    y = cy - OFF_MM  # clockwise along the bar's underside, heading west, the bar on the right
    for x in (cx + 200.0, cx + 100.0, cx + 60.0, cx + OFF_MM):
        assert tblock.beside(x, y, 180.0, "right", RANGE_MM) == "wall", x
    # the spin there (heading west to heading south, 3 degrees a step), where the robot stops
    # with the wall ahead at the follower's gap or a little further: always a wall beside
    for stop in (OFF_MM, OFF_MM + 4.0):
        labels = {tblock.beside(cx + stop, cy - stop, h, "right", RANGE_MM)
                  for h in range(180, 271, 3)}
        assert labels == {"wall"}, stop
    # and the same corner counter-clockwise (F mirrors C): the left sensor, spinning right
    fx, fy = tblock.place("F").at
    labels = {tblock.beside(fx - OFF_MM, fy - OFF_MM, h, "left", RANGE_MM)
              for h in range(0, -91, -3)}
    assert labels == {"wall"}
    # no inside corner is ever named as an opening
    assert tblock.corner_kind("F") == "inside"


def test_outside_corner_opens_when_the_sensor_passes_the_end_of_the_face(tblock) -> None:
    ax, ay = tblock.place("A").at  # the bar's north-east corner (outside)
    y = ay + OFF_MM  # clockwise along the bar's top, heading east
    edge = ax - SIDE.x_mm  # the centre's x when the sensor is level with the face's end
    assert tblock.beside(edge - 1.0, y, 0.0, "right", RANGE_MM) == "wall"
    assert tblock.beside(edge + 1.0, y, 0.0, "right", RANGE_MM) == "corner:A"
    assert tblock.beside(ax + 30.0, y, 0.0, "right", RANGE_MM) == "corner:A"
    # turned to head south past the corner: open until the sensor is level with the east face
    x = ax + OFF_MM
    assert tblock.beside(x, ay + SIDE.x_mm + 1.0, 270.0, "right", RANGE_MM) == "corner:A"
    assert tblock.beside(x, ay + SIDE.x_mm - 1.0, 270.0, "right", RANGE_MM) == "wall"
    # far past the corner, out of reach of its point: open floor, not a place
    assert tblock.beside(ax + 120.0, y, 0.0, "right", RANGE_MM) == "none"


def test_door_is_an_opening_while_the_beam_crosses_its_gap(tblock) -> None:
    door = tblock.place(103).door  # on the stem's east face, x = 700, gap y 257.5..342.5
    top, bottom = door.centre[1] + door.width_mm / 2, door.centre[1] - door.width_mm / 2
    x = door.centre[0] + OFF_MM  # clockwise down the east face, heading south
    # heading south the sensor leads the centre by 9.5 mm
    assert tblock.beside(x, top + SIDE.x_mm + 1.0, 270.0, "right", RANGE_MM) == "wall"
    assert tblock.beside(x, top + SIDE.x_mm - 1.0, 270.0, "right", RANGE_MM) == "door:103"
    assert tblock.beside(x, door.centre[1], 270.0, "right", RANGE_MM) == "door:103"
    assert tblock.beside(x, bottom + SIDE.x_mm + 1.0, 270.0, "right", RANGE_MM) == "door:103"
    assert tblock.beside(x, bottom + SIDE.x_mm - 1.0, 270.0, "right", RANGE_MM) == "wall"
    # drifted out of range beside the wall: nothing in view, and no place: "none"
    gap = RANGE_MM + 10.0
    assert tblock.beside(door.centre[0] + khepera.RADIUS_MM + gap, bottom - 60.0, 270.0,
                         "right", RANGE_MM) == "none"
    # the other side looks across the corridor at the outer wall, out of range
    assert tblock.beside(x, door.centre[1], 270.0, "left", RANGE_MM) == "none"


# ---- stretches: the detector afresh after each turn on the spot ----------------------------
def test_stretch_starts_are_the_samples_after_a_turn_on_the_spot() -> None:
    counts = [(0, 0), (120, 125), (240, 250),      # following: both wheels forward
              (-280, 770),                          # a spin to the left (opposite wheels)
              (-160, 890), (-200, 850),             # forward, then straight back (not a spin)
              (-200, 950),                          # a pivot on the left wheel (not a spin)
              (320, 430)]                           # a spin to the right
    assert stretch_starts(counts) == [3, 7]
    assert stretch_starts([]) == [] and stretch_starts([(5, 5)]) == []
    with pytest.raises(ValueError, match=r"wheel_counts\[1\] must be a \(left, right\) pair"):
        stretch_starts([(0, 0), 7])
    with pytest.raises(TypeError, match=r"wheel_counts\[0\]\[1\] must be a number"):
        stretch_starts([(0, "x")])


def test_detector_runs_afresh_on_each_stretch() -> None:
    readings = [900, 910, 300, 280, 900, 905, 100, 90]
    assert detect_openings(readings, 250) == [2, 6]
    # a spin before sample 2: the fall 910 -> 300 is across it, not seen; indices stay global
    assert detect_in_stretches(readings, 250, starts=[2]) == [6]
    # a new stretch starts armed: without the cut the detector is still disarmed at 6
    assert detect_openings(readings, 250, rearm=950) == [2]
    assert detect_in_stretches(readings, 250, 950, starts=[4]) == [2, 6]
    # any detector with the same call works (a student's own), given each stretch alone
    seen = []

    def mine(values, threshold):
        seen.append(list(values))
        return detect_openings(values, threshold)

    assert detect_in_stretches(readings, 250, starts=[0, 4, 4], detector=mine) == [2, 6]
    assert seen == [readings[:4], readings[4:]]
    with pytest.raises(ValueError, match="stretch start 9 is not a sample index"):
        detect_in_stretches(readings, 250, starts=[9])


def _rows(readings, counts):
    return [{"t_s": 0.1 * i, **{f"prox{k}": 0 for k in range(8)} | {"prox5": r},
             "count_left": c[0], "count_right": c[1], "cmd_left": 5, "cmd_right": 5,
             "x_mm": 0.0, "y_mm": 0.0, "heading_deg": 0.0, "beside_left": "none",
             "beside_right": "wall", "office": -1, "contact": 0}
            for i, (r, c) in enumerate(zip(readings, counts, strict=True))]


def test_score_trace_counts_a_fall_only_within_a_stretch() -> None:
    readings = [930, 925, 935, 270, 265, 280]  # the truth is "wall" all along
    driving = [(100 * i, 100 * i) for i in range(6)]
    spun = driving[:3] + [(200 - 520, 200 + 520), (300 - 520, 300 + 520), (400 - 520, 920)]
    # driving straight, the fall is a detection the truth does not explain: a false alarm
    s = score_trace(Trace.from_rows({"robot": "t"}, _rows(readings, driving)), "right", 250, 40)
    assert (s["detected"], s["true"], s["matched"], s["indices"]) == (1, 0, 0, [3])
    assert s["precision"] == 0.0 and s["f1"] == 0.0
    # the same readings across a spin on the spot: the wall beside changed, nothing detected
    trace = Trace.from_rows({"robot": "t"}, _rows(readings, spun))
    assert trace.stretch_starts() == [3]
    s = score_trace(trace, "right", 250, 40)
    assert (s["detected"], s["true"], s["f1"]) == (0, 0, None)
    run = trace.labelled_run("right")
    assert list(run.stretches) == [3]
    row = sweep_thresholds([run], [250], 40)[0]
    assert (row.true_positives, row.false_positives, row.missed) == (0, 0, 0)
    plain = LabelledRun(run.readings, run.distance_mm, run.truth, "no stretches")
    assert sweep_thresholds([plain], [250], 40)[0].false_positives == 1


def test_round_the_t_block_no_inside_corner_is_an_opening_and_its_spin_starts_a_stretch(
) -> None:
    world = World.load("tblock")
    inside = {c for c in world.corners if world.corner_kind(c) == "inside"}
    assert inside == {"C", "F"}
    robot = bard_lab.connect("sim", world=world, seed=11, start=(101, "ccw"))
    labels: list[str] = []
    run = follow_block(robot, "left", max_s=45.0,
                       on_step=lambda sample: labels.append(robot.truth().left))
    robot.close()
    kinds = [p.kind for p in run.places]
    assert kinds.count("inside_corner") >= 1
    # the truth names doors and outside corners, never an inside corner
    named = {v for v in labels if v.startswith("corner:")}
    assert named and not {f"corner:{c}" for c in inside} & named
    # each inside corner's spin (after the creep up to the wall ahead, before the next place)
    # lies between two samples whose wheels moved in opposite directions: a new stretch
    starts = stretch_starts([s.wheel_counts for s in run.samples])
    times = [s.t_s for s in run.samples]
    ends = [p.t_s for p in run.places[1:]] + [math.inf]
    for place, until_s in zip(run.places, ends, strict=True):
        if place.kind == "inside_corner":
            assert any(place.t_s < times[i] < until_s for i in starts), place
