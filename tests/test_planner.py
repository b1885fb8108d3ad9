"""Planner tests: hand-worked cases for each rule, bad input, routes, costs, optimal routes."""

import itertools
import random
from collections import Counter

import pytest

from bard_lab.planner import HEADINGS, plan_next, plan_optimal, plan_route, route_cost

R4 = [101, 102, 103, 104]
R5 = [1, 2, 3, 4, 5]
R6 = [201, 202, 203, 204, 205, 206]


# ---- rule 1: one message ------------------------------------------------------------------

@pytest.mark.parametrize(
    "here, heading, mail, expected",
    [
        (103, "cw", {102: 1}, (102, "ccw")),  # the paper's example: 3 steps cw, 1 ccw
        (101, "cw", {104: 1}, (104, "ccw")),  # wrap-around: 104 is next door ccw
        (104, "ccw", {101: 1}, (101, "cw")),  # wrap-around the other way
        (101, "cw", {103: 1}, (103, "cw")),  # straight across: keep heading
        (101, "ccw", {103: 1}, (103, "ccw")),
        (102, "ccw", {102: 1}, (102, "ccw")),  # own office
        (101, "cw", {102: 0, 104: 1, 103: 0}, (104, "ccw")),  # zeros ignored
    ],
)
def test_rule1_one_message(here, heading, mail, expected):
    assert plan_next(here, heading, mail, R4) == expected


# ---- rule 2: one destination nearer than any other -----------------------------------------

@pytest.mark.parametrize(
    "here, heading, mail, ring, expected",
    [
        (103, "cw", {101: 3, 104: 1}, R4, (104, "cw")),  # nearer beats more messages
        (101, "cw", {104: 1, 103: 5}, R4, (104, "ccw")),  # nearest across the 104/101 seam
        (101, "ccw", {101: 1, 102: 5, 104: 5}, R4, (101, "ccw")),  # own office first
        (201, "cw", {204: 9, 203: 1}, R6, (203, "cw")),  # 2 steps beats across (3)
        (201, "ccw", {204: 2, 206: 1, 205: 1}, R6, (206, "ccw")),
        (1, "cw", {4: 1, 3: 2, 5: 1}, R5, (5, "ccw")),
    ],
)
def test_rule2_nearest(here, heading, mail, ring, expected):
    assert plan_next(here, heading, mail, ring) == expected


# ---- rule 3: two equally near, more messages wins ------------------------------------------

@pytest.mark.parametrize(
    "here, heading, mail, ring, expected",
    [
        (103, "cw", {102: 2, 104: 1}, R4, (102, "ccw")),  # against the heading
        (103, "ccw", {102: 1, 104: 2}, R4, (104, "cw")),
        (101, "cw", {102: 1, 104: 2}, R4, (104, "ccw")),  # tie across the seam
        (101, "ccw", {102: 3, 104: 2}, R4, (102, "cw")),
        (1, "cw", {3: 1, 4: 2}, R5, (4, "ccw")),  # odd ring, tie at 2 steps
        (203, "ccw", {201: 4, 205: 5, 206: 9}, R6, (205, "cw")),
    ],
)
def test_rule3_more_messages(here, heading, mail, ring, expected):
    assert plan_next(here, heading, mail, ring) == expected


# ---- rule 4: equally near, same count, keep going ------------------------------------------

@pytest.mark.parametrize(
    "here, heading, mail, ring, expected",
    [
        (103, "cw", {102: 1, 104: 1}, R4, (104, "cw")),
        (103, "ccw", {102: 1, 104: 1}, R4, (102, "ccw")),
        (101, "cw", {104: 2, 102: 2}, R4, (102, "cw")),  # wrap-around
        (101, "ccw", {104: 2, 102: 2}, R4, (104, "ccw")),
        (1, "cw", {3: 1, 4: 1}, R5, (3, "cw")),
        (1, "ccw", {3: 1, 4: 1}, R5, (4, "ccw")),
        (206, "cw", {202: 2, 204: 2}, R6, (202, "cw")),  # 2 steps each way across the seam
        (206, "ccw", {202: 2, 204: 2}, R6, (204, "ccw")),
    ],
)
def test_rule4_current_heading(here, heading, mail, ring, expected):
    assert plan_next(here, heading, mail, ring) == expected


def test_small_rings_and_input_types():
    assert plan_next(7, "ccw", {7: 2}, [7]) == (7, "ccw")
    assert plan_next(1, "cw", {2: 1}, [1, 2]) == (2, "cw")  # both ways 1 step: keep heading
    assert plan_next(1, "ccw", {2: 1}, (1, 2)) == (2, "ccw")
    assert plan_next(103, "cw", Counter([102, 102, 104]), R4) == (102, "ccw")


def test_numpy_integers_accepted():
    np = pytest.importorskip("numpy")
    ring = [np.int64(o) for o in R4]
    assert plan_next(np.int32(103), "cw", {np.int64(102): np.int64(2), 104: 1}, ring) == (
        102, "ccw")


def test_arguments_not_changed():
    mail, ring = {102: 1, 104: 2, 103: 0}, list(R4)
    plan_next(101, "cw", mail, ring)
    plan_route(101, "cw", mail, ring)
    plan_optimal(101, "cw", mail, ring)
    assert mail == {102: 1, 104: 2, 103: 0} and ring == R4


# ---- bad input -------------------------------------------------------------------------------

@pytest.mark.parametrize(
    "here, heading, mail, ring, message",
    [
        (105, "cw", {102: 1}, R4, "here 105 is not on the ring"),
        (101, "cw", {105: 1}, R4, "mail office 105 is not on the ring"),
        (101, "left", {102: 1}, R4, "heading must be 'cw' or 'ccw'"),
        (101, "CW", {102: 1}, R4, "heading"),
        (101, "cw", {102: -1}, R4, "negative"),
        (101, "cw", {102: 1.5}, R4, "must be an int"),
        (101, "cw", {102: 1.0}, R4, "must be an int"),
        (101, "cw", {102: True}, R4, "must be an int"),
        (101, "cw", {102: "1"}, R4, "must be an int"),
        (101, "cw", {}, R4, "no message"),
        (101, "cw", {102: 0}, R4, "no message"),
        (101, "cw", {102: 1}, [101, 102, 101], r"repeats office\(s\) \[101\]"),
        (101, "cw", {102: 1}, [], "ring is empty"),
        (101, "cw", {102: 1}, [101, "102"], "ring entries must be office numbers"),
        (101, "cw", [102], R4, "mail must be a mapping"),
    ],
)
def test_bad_input(here, heading, mail, ring, message):
    with pytest.raises(ValueError, match=message):
        plan_next(here, heading, mail, ring)


def test_bad_input_in_routes():
    with pytest.raises(ValueError, match="no message"):
        plan_route(101, "cw", {}, R4)
    with pytest.raises(ValueError, match="heading"):
        plan_route(101, "up", {102: 1}, R4)
    with pytest.raises(ValueError, match="reversal_cost"):
        route_cost([], 101, "cw", R4, reversal_cost=-1)
    with pytest.raises(ValueError, match="pairs"):
        route_cost([102], 101, "cw", R4)
    with pytest.raises(ValueError, match="route office 99"):
        route_cost([(99, "cw")], 101, "cw", R4)
    with pytest.raises(ValueError, match="no message"):
        plan_optimal(101, "cw", {101: 0}, R4)


# ---- plan_route and route_cost ----------------------------------------------------------------

def test_plan_route_hand_worked():
    # from 101 cw: 102 and 104 both 1 away, 104 has more -> 104 ccw; then 103 (1) before 102 (2)
    assert plan_route(101, "cw", {102: 1, 104: 2, 103: 1}, R4) == [
        (104, "ccw"), (103, "ccw"), (102, "ccw")]
    # the demo's default bag: 102, 104, 104, 103 from 101 going cw
    assert plan_route(101, "cw", Counter([102, 104, 104, 103]), R4) == [
        (104, "ccw"), (103, "ccw"), (102, "ccw")]
    # own office first, then rule 4 keeps the heading
    assert plan_route(102, "ccw", {102: 1, 101: 1, 103: 1}, R4) == [
        (102, "ccw"), (101, "ccw"), (103, "ccw")]
    assert plan_route(1, "cw", {3: 1}, R5) == [(3, "cw")]


def test_route_cost_hand_worked():
    route = [(104, "ccw"), (103, "ccw"), (102, "ccw")]
    assert route_cost(route, 101, "cw", R4) == 4  # 3 steps + one turn
    assert route_cost(route, 101, "cw", R4, reversal_cost=0) == 3
    assert route_cost(route, 101, "ccw", R4, reversal_cost=5) == 3
    assert route_cost([(104, "ccw"), (102, "cw")], 101, "cw", R4, reversal_cost=2.5) == 8
    assert route_cost([(101, "cw")], 101, "cw", R4) == 0  # own office: no step
    assert route_cost([(102, "ccw")], 101, "ccw", R4) == 3  # the long way round
    assert route_cost([], 101, "cw", R4) == 0


# ---- plan_optimal against brute force ---------------------------------------------------------

def brute_force(here, heading, mail, ring, reversal_cost):
    """Every order of the offices with mail and every choice of direction for each leg."""
    offices = [o for o, c in mail.items() if c > 0]
    best = None
    for order in itertools.permutations(offices):
        for ways in itertools.product(HEADINGS, repeat=len(order)):
            route = list(zip(order, ways, strict=True))
            cost = route_cost(route, here, heading, ring, reversal_cost)
            if best is None or cost < best[0]:
                best = (cost, [route])
            elif cost == best[0]:
                best[1].append(route)
    return best


def test_plan_optimal_hand_worked():
    mail = {102: 1, 104: 2, 103: 1}
    assert plan_optimal(101, "cw", mail, R4) == [(102, "cw"), (103, "cw"), (104, "cw")]
    # with free turns the greedy route is optimal too, so it is the one returned
    assert plan_optimal(101, "cw", mail, R4, reversal_cost=0) == plan_route(101, "cw", mail, R4)


def test_plan_optimal_matches_brute_force():
    rng = random.Random(5)
    for _ in range(60):
        n = rng.randint(1, 7)
        ring = rng.sample(range(100, 120), n)
        here, heading = rng.choice(ring), rng.choice(HEADINGS)
        mail = {o: rng.randint(0, 3) for o in rng.sample(ring, min(n, rng.randint(1, 4)))}
        if not any(mail.values()):
            mail[here] = 1
        rc = rng.choice([0, 1, 2, 0.5])
        cost, optimal = brute_force(here, heading, mail, ring, rc)
        route = plan_optimal(here, heading, mail, ring, rc)
        assert route_cost(route, here, heading, ring, rc) == pytest.approx(cost)
        assert sorted(o for o, _ in route) == sorted(o for o, c in mail.items() if c > 0)
        greedy = plan_route(here, heading, mail, ring)
        if route_cost(greedy, here, heading, ring, rc) == pytest.approx(cost):
            assert route == greedy
        elif any(r[0] == greedy[0] for r in optimal):
            assert route[0] == greedy[0]  # follows the greedy choice while it can
