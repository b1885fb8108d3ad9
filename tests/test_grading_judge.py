"""Judging answers by meaning, and notebook extraction."""

from __future__ import annotations

import json
from collections import Counter
from types import SimpleNamespace

import numpy as np

from bard_lab.grading.cases import make_case
from bard_lab.grading.judge import judge
from bard_lab.grading.parse import parse_submission
from bard_lab.grading.sandbox import CallResult
from bard_lab.grading.worker import describe, same

RING = [101, 102, 103, 104]
TIE = make_case("plan_next", "rule4", (103, "cw", {102: 1, 104: 1}, RING))


def ok(value, mutated=()):
    return CallResult("ok", value=describe(value), mutated=list(mutated))


def raised(exc):
    info = {"type": type(exc).__name__, "mro": [c.__name__ for c in type(exc).__mro__],
            "msg": str(exc)}
    return CallResult("raised", exc=info)


def test_any_integer_type_and_a_list_pass():
    assert judge(TIE, ok((104, "cw"))).passed
    assert judge(TIE, ok([np.int64(104), "cw"])).passed
    assert judge(TIE, ok((np.int32(104), np.str_("cw")))).passed


def test_wrong_answer_says_expected_returned_and_the_rule():
    v = judge(TIE, ok((102, "ccw")))
    assert not v.passed
    assert "Expected: (104, 'cw')" in v.message and "Returned: (102, 'ccw')" in v.message
    assert "Rule 4" in v.message and "heading ('cw')" in v.message
    assert "mail = {102: 1, 104: 1}" in v.message


def test_string_office_wrong_type_and_wrong_length_say_so():
    v = judge(TIE, ok(("104", "cw")))
    assert "is a string ('104')" in v.message and "integer" in v.message
    assert "a bool" in judge(TIE, ok((True, "cw"))).message
    assert "of 2 items, got 3" in judge(TIE, ok((104, "cw", 0))).message
    assert "a tuple or a list" in judge(TIE, ok({104: "cw"})).message
    assert "'cw' or 'ccw'" in judge(TIE, ok((104, "clockwise"))).message


def test_mutated_arguments_fail_even_with_the_right_answer():
    v = judge(TIE, ok((104, "cw"), mutated=["mail"]))
    assert not v.passed and "changed its argument(s) mail" in v.message


def test_bad_input_must_raise_value_error():
    bad = make_case("plan_next", "bad", (101, "north", {102: 1}, RING))
    assert judge(bad, raised(ValueError("heading"))).passed
    v = judge(bad, raised(TypeError("no")))
    assert not v.passed and "Expected: ValueError" in v.message and "TypeError" in v.message
    assert "returned (102, 'cw')" in judge(bad, ok((102, "cw"))).message


def test_not_done_yet_stub_is_reported_as_such():
    from bard_lab.grading import NotDoneYet

    v = judge(TIE, raised(NotDoneYet("plan_next")))
    assert v.status == "not_done" and "not done yet" in v.message


def test_detector_messages_explain_missed_and_extra_detections():
    case = make_case("detect_openings", "rearm_default", ([500, 20, 160, 10, 500], 100, None))
    assert case.expected == [1, 3]
    v = judge(case, ok([1]))
    assert "missed sample 3" in v.message and "re-armed after sample 1" in v.message
    case = make_case("detect_openings", "rearm_level", ([300, 100, 300, 100], 50, 400))
    v = judge(case, ok(np.array([1, 3])))
    assert "sample 3 is not an opening" in v.message and "rearm = 400" in v.message
    assert judge(case, ok(np.array([1]))).passed


def test_route_message_names_the_first_wrong_step():
    case = make_case("plan_route", "several", (101, "cw", {102: 1, 104: 2, 103: 1}, RING))
    v = judge(case, ok([(104, "ccw"), (102, "cw"), (103, "cw")]))
    assert "step 2: expected (103, 'ccw'), got (102, 'cw')" in v.message


def test_same_compares_deeply_and_by_type():
    assert same({1: [1, 2]}, {1: [1, 2]}) and not same({1: [1, 2]}, {1: [1, 3]})
    assert same(Counter({1: 2}), Counter({1: 2})) and not same(Counter({1: 2}), {1: 2})
    assert same(np.array([1, 2]), np.array([1, 2])) and not same(np.array([1]), np.array([2]))
    assert same(float("nan"), float("nan"))


def test_describe_is_bounded():
    d = describe(list(range(100_000)))
    assert sum(1 for x in d["v"] if x.get("t") == "toolarge") > 0
    assert describe("x" * 10_000)["cut"] is True


def extract_notebook(text):
    """The sandboxed parse's logic, run here: (kept source, dropped lines)."""
    out = parse_submission("ipynb", text, [])
    return SimpleNamespace(source="".join(out["code"]), dropped=out["dropped"])


def _nb(*sources):
    return json.dumps({"cells": [{"cell_type": "code", "source": s} for s in sources]
                       + [{"cell_type": "markdown", "source": "# notes"}]})


def test_notebook_extraction_keeps_definitions_and_lists_what_it_drops():
    out = extract_notebook(_nb(
        "%matplotlib inline\nimport numpy as np\nTHRESHOLD = 120\nrobot = connect('sim')\n",
        "def plan_next(here, heading, mail, ring):\n    return here, heading\n",
        "!pip install something\ncheck('plan_next', plan_next)\n",
        "%%time\nsimulate()\n",
        "def broken(:\n",
        "class Helper:\n    pass\nnames: list = [1, 2]\nx = compute()\n",
    ))
    assert "def plan_next" in out.source and "THRESHOLD = 120" in out.source
    assert "class Helper" in out.source and "names: list = [1, 2]" in out.source
    assert "import numpy as np" in out.source and "connect" not in out.source
    assert "check(" not in out.source and "simulate" not in out.source
    dropped = "\n".join(out.dropped)
    for text in ("%matplotlib inline", "robot = connect('sim')", "!pip install",
                 "check('plan_next', plan_next)", "cell magic", "cell 5", "syntax error",
                 "x = compute()"):
        assert text in dropped, text
    namespace: dict = {}
    exec(compile(out.source, "nb", "exec"), namespace)
    assert namespace["plan_next"](1, "cw", {}, []) == (1, "cw")


def test_a_failing_import_in_a_notebook_is_reported_not_fatal():
    out = extract_notebook(_nb("import not_a_real_package_xyz\nX = 1\n"))
    notes = []
    namespace: dict = {"__grader_note__": lambda code, exc: notes.append((code, str(exc)))}
    exec(compile(out.source, "nb", "exec"), namespace)
    assert namespace["X"] == 1
    assert notes and notes[0][0] == "import not_a_real_package_xyz"
    assert "not_a_real_package_xyz" in notes[0][1]


# ---- answers of the lesson 1, 2, 4 and 6 exercises ----------------------------------------------
def test_a_distance_in_mm_is_a_float_within_the_tolerance():
    case = make_case("pulses_to_mm", "forward", (1000,))
    assert judge(case, ok(80.0)).passed and judge(case, ok(np.float64(80.0000001))).passed
    assert not judge(case, ok(80.01)).passed
    v = judge(case, ok(80))
    assert not v.passed and "should be a float, got an integer" in v.message
    assert "1000 pulses * 0.08 mm per pulse = 80.0 mm" in judge(case, ok(12.5)).message


def test_a_curve_fit_is_judged_number_by_number():
    case = make_case("fit_distance_curve", "two", ([500, 50], [20.0, 30.0]))
    a, b = case.expected
    assert judge(case, ok((a, b))).passed and judge(case, ok([a * (1 + 1e-9), b])).passed
    v = judge(case, ok((a, b + 0.01)))
    assert not v.passed and "b_mm = " in v.message and "a_mm" not in v.message.split(
        "Problem:")[1].split(";")[0]
    assert "line goes through both" in v.message
    assert "a pair (a_mm, b_mm)" in judge(case, ok(a)).message


def test_a_ring_answer_says_what_is_wrong_with_it():
    case = make_case("build_ring", "ccw", ([102, "corner", 101, 104, "corner", 103], "ccw"))
    assert case.expected == [103, 104, 101, 102]
    assert judge(case, ok((103, np.int64(104), 101, 102))).passed
    assert "the ring is always clockwise" in judge(case, ok([103, 102, 101, 104])).message
    assert "starts at Me" in judge(case, ok([101, 102, 103, 104])).message
    assert "corners are not offices" in judge(case, ok([103, "corner", 104])).message
    assert "is a string ('103')" in judge(case, ok(["103", "104", "101", "102"])).message


def test_a_step_answer_names_the_next_place_and_why():
    places = ["101", "A", "102", "B", "103", "C", "104", "D"]
    case = make_case("next_step", "wrap", (places, "D", "cw", 103))
    assert case.expected == ("101", "pass")
    assert judge(case, ok(["101", "pass"])).passed
    v = judge(case, ok(("A", "turn")))
    assert "the next place is '101'" in v.message and "wrapping" in v.message
    assert "'pass', 'turn' or 'deliver'" in judge(case, ok(("101", "drive"))).message
    assert "as a string" in judge(case, ok((101, "pass"))).message
