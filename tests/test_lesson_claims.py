"""What the lessons' text says about their pictures is what the kit computes."""

from __future__ import annotations

import random
from collections import Counter

from bard_lab import planner


def test_lesson5_greedy_against_optimal_has_the_two_bars_the_text_describes():
    # the same 300 bags as notebooks/05_planner.ipynb (seed 4, six offices, 2-6 messages)
    ring6, rng, extra = [101, 102, 103, 104, 105, 106], random.Random(4), []
    for _ in range(300):
        here, heading = rng.choice(ring6), rng.choice(["cw", "ccw"])
        mail = Counter(rng.choices(ring6, k=rng.randint(2, 6)))
        greedy = planner.route_cost(planner.plan_route(here, heading, mail, ring6), here,
                                    heading, ring6)
        best = planner.route_cost(planner.plan_optimal(here, heading, mail, ring6), here,
                                  heading, ring6)
        extra.append(greedy - best)
    # "for 278 of the 300 bags the greedy route is optimal, and for the other 22 it costs
    # exactly one more"
    assert Counter(extra) == {0: 278, 1: 22}
    assert all(float(e).is_integer() for e in extra)  # whole-number costs: integer ticks
