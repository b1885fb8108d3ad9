"""The kit's reference solutions of the lesson 1, 2, 4 and 6 exercises: behaviour, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bard_lab import khepera
from bard_lab.ir_curve import distance_from_reading, fit_distance_curve
from bard_lab.mission import next_step
from bard_lab.topomap import Topomap, build_ring

BARD = ["101", "A", "102", "B", "103", "C", "104", "D"]


def test_pulses_to_mm_uses_the_pulse_size():
    assert khepera.pulses_to_mm(1000) == pytest.approx(80.0)
    assert khepera.pulses_to_mm(np.int64(-25)) == pytest.approx(-2.0)
    assert type(khepera.pulses_to_mm(3)) is float
    assert khepera.mm_to_pulses(khepera.pulses_to_mm(12345)) == 12345
    for bad, words in ((True, "a number"), ("3", "a number"), (None, "a number"),
                       (math.inf, "finite"), (math.nan, "finite")):
        with pytest.raises(ValueError, match=f"pulses must be {words}"):
            khepera.pulses_to_mm(bad)
    with pytest.raises(ValueError, match="distance_mm must be finite"):
        khepera.mm_to_pulses(math.nan)


def test_fit_recovers_a_curve_and_leaves_out_saturated_and_empty_readings():
    readings = [900, 450, 200, 90, 30]
    distances = [40.0 - 4.0 * math.log(r) for r in readings]
    a, b = fit_distance_curve(readings + [0, 1023], distances + [60.0, 2.0])
    assert (a, b) == (pytest.approx(40.0), pytest.approx(-4.0))
    assert distance_from_reading(200, a, b) == pytest.approx(distances[2])
    slope, intercept = np.polyfit(np.log([800, 400, 200, 100]), [20, 22.5, 25, 27.5], 1)
    assert fit_distance_curve((800, 400, 200, 100), np.array([20, 22.5, 25, 27.5])) == (
        pytest.approx(intercept), pytest.approx(slope))


@pytest.mark.parametrize("readings, distances, words", [
    ([800, 400], [20.0], "readings has 2 values but distances_mm has 1"),
    ([800, -1], [20.0, 30.0], r"readings\[1\] = -1 is outside 0..1023"),
    ([800, "9"], [20.0, 30.0], r"readings\[1\] must be a number"),
    ([800, 400], [20.0, math.inf], r"distances_mm\[1\] must be finite"),
    ([800, 400], [-2.0, 30.0], r"distances_mm\[0\] = -2.0 is negative"),
    ([1023, 400, 0], [2.0, 30.0, 50.0], "only 1 pair"),
    ([300, 300], [20.0, 30.0], "all the readings used are equal"),
])
def test_fit_refuses_bad_input_naming_it(readings, distances, words):
    with pytest.raises(ValueError, match=words):
        fit_distance_curve(readings, distances)


def test_build_ring_matches_the_map_of_the_bard_world():
    lap = ["corner", 104, "corner", 101, "corner", 102, "corner", 103]  # from 103, clockwise
    assert build_ring(lap, "cw") == [103, 104, 101, 102]
    assert build_ring(lap[::-1][1:] + [103], "ccw") == [103, 104, 101, 102]
    ring = build_ring(lap, "cw")
    assert Topomap(BARD).ring == sorted(ring) and ring[0] == 103
    assert build_ring([7], "ccw") == [7]


@pytest.mark.parametrize("lap, heading, words", [
    ([], "cw", "empty"),
    ([102, 101], "left", "heading must be"),
    ([102, "102", 101], "cw", r"places_seen\[1\] = '102'"),
    ([102, True, 101], "cw", r"places_seen\[1\] = True"),
    ([102, 101, "corner"], "cw", "must end at the robot's own office"),
    ([101, 102, 101], "cw", r"\[101\] counted twice"),
])
def test_build_ring_refuses_bad_laps_naming_the_problem(lap, heading, words):
    with pytest.raises(ValueError, match=words):
        build_ring(lap, heading)


def test_next_step_follows_the_topomap():
    assert next_step(BARD, "103", "cw", 101) == ("C", "turn")
    assert next_step(BARD, "C", "cw", 101) == ("104", "pass")
    assert next_step(BARD, "C", "cw", 104) == ("104", "deliver")
    assert next_step(BARD, "101", "ccw", 103) == ("D", "turn")
    assert next_step(BARD, "102", "ccw", 102) == ("102", "deliver")
    m = Topomap(BARD, me="B")
    for heading in ("cw", "ccw"):
        assert next_step(BARD, "B", heading, 104)[0] == m.next(heading).name


@pytest.mark.parametrize("places, me, heading, target, words", [
    ([], "101", "cw", 101, "at least one place"),
    (["101", 102], "101", "cw", 101, r"places\[1\] = 102"),
    (BARD + ["A"], "101", "cw", 101, "repeated"),
    (["A", "B"], "A", "cw", 101, "at least one office"),
    (BARD, "105", "cw", 101, "no place '105'"),
    (BARD, 101, "cw", 101, "me must be a place name"),
    (BARD, "101", "up", 102, "heading must be"),
    (BARD, "101", "cw", "A", "target must be an office number"),
    (BARD, "101", "cw", 105, "target 105 is not an office"),
])
def test_next_step_refuses_bad_input_naming_it(places, me, heading, target, words):
    with pytest.raises(ValueError, match=words):
        next_step(places, me, heading, target)
