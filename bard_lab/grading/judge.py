"""Judge one call's outcome against the expected answer, by meaning, with a message.

Outcomes arrive as typed descriptions (see :func:`bard_lab.grading.worker.describe`): the
judge never runs student code and never trusts what the student's objects say about
themselves. An office may be any integer type (numpy integers pass), a pair may be a tuple or
a list; a string office, a wrong type or a wrong length fails with a message that says so.

Example:
    >>> from bard_lab.grading.cases import make_case
    >>> from bard_lab.grading.sandbox import CallResult
    >>> from bard_lab.grading.worker import describe
    >>> case = make_case("ring_distance", "wrap", (103, 102, [101, 102, 103, 104]))
    >>> judge(case, CallResult("ok", value=describe([3, 1]))).passed
    True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .cases import Case, Raises
from .exercises import detector_states, exercise, explain_plan_next, explain_route
from .sandbox import CallResult


@dataclass(frozen=True)
class Verdict:
    """``status``: passed, failed, not_done, timeout, crash, badframe, missing, unloadable."""

    status: str
    message: str = ""

    @property
    def passed(self) -> bool:
        return self.status == "passed"


# ---- showing values -------------------------------------------------------------------------
def show(desc: Any) -> str:
    """Python-like text for a typed description."""
    if not isinstance(desc, dict):
        return "?"
    t, v, typ = desc.get("t"), desc.get("v"), desc.get("type")
    if t == "none":
        return "None"
    if t in ("int", "bool"):
        text = str(v) if t == "int" else ("True" if v else "False")
        return f"{typ}({text})" if typ else text
    if t == "float":
        return f"{typ}({v})" if typ else str(v)
    if t == "str":
        text = repr(v) + ("..." if desc.get("cut") else "")
        return f"{typ}({text})" if typ else text
    if t in ("list", "tuple"):
        items = ", ".join(show(x) for x in v or [])
        if t == "tuple":
            body = f"({items},)" if len(v or []) == 1 else f"({items})"
        else:
            body = f"[{items}]"
        return f"{typ}{body}" if typ else body
    if t == "dict":
        return "{" + ", ".join(f"{show(k)}: {show(x)}" for k, x in v or []) + "}"
    if t == "ndarray":
        if v is None:
            return f"a numpy array of shape {tuple(desc.get('shape', []))}"
        return f"array([{', '.join(show(x) for x in v)}], dtype={desc.get('dtype')})"
    if t == "toolarge":
        return "(a value too large to show)"
    return f"a {typ} object"


def _kind(desc: Any) -> str:
    """Words for what kind of value a description is."""
    if not isinstance(desc, dict):
        return "something unreadable"
    t = desc.get("t")
    names = {"none": "None", "int": "an integer", "bool": "a bool", "float": "a float",
             "str": "a string", "list": "a list", "tuple": "a tuple", "dict": "a dict",
             "ndarray": "a numpy array", "toolarge": "a value too large to read"}
    return names.get(t, f"a {desc.get('type', 'strange')} object")


def show_value(value: Any) -> str:
    """Text for a plain Python value of a case (its inputs or expected answer)."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k!r}: {v!r}" for k, v in value.items()) + "}"
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, (list, tuple)) and len(value) > 40:
        head = ", ".join(repr(x) for x in value[:12])
        return f"[{head}, ...] ({len(value)} values)"
    return repr(value)


# ---- reading answers by meaning ---------------------------------------------------------------
def _int_of(desc: Any, what: str) -> tuple[int | None, str]:
    if isinstance(desc, dict) and desc.get("t") == "int" and not desc.get("big"):
        return int(desc["v"]), ""
    if isinstance(desc, dict) and desc.get("t") == "str":
        return None, (f"{what} is a string ({show(desc)}); return the office number as an "
                      f"integer ({desc.get('v')}, not {show(desc)})")
    return None, f"{what} should be an integer, got {_kind(desc)}: {show(desc)}"


def _heading_of(desc: Any) -> tuple[str | None, str]:
    if isinstance(desc, dict) and desc.get("t") == "str" and desc.get("v") in ("cw", "ccw"):
        return desc["v"], ""
    return None, f"the heading should be 'cw' or 'ccw', got {show(desc)}"


def _items(desc: Any, length: int | None, what: str) -> tuple[list | None, str]:
    if not isinstance(desc, dict) or desc.get("t") not in ("list", "tuple"):
        return None, f"expected {what} (a tuple or a list), got {_kind(desc)}: {show(desc)}"
    items = desc.get("v") or []
    if length is not None and len(items) != length:
        return None, f"expected {what} of {length} items, got {len(items)}: {show(desc)}"
    return items, ""


def read_plan(desc: Any) -> tuple[tuple[int, str] | None, str]:
    """(office, heading) from a returned pair, or None and what is wrong with it."""
    items, problem = _items(desc, 2, "a pair (office, heading)")
    if items is None:
        return None, problem
    office, problem = _int_of(items[0], "the office")
    if office is None:
        return None, problem
    heading, problem = _heading_of(items[1])
    if heading is None:
        return None, problem
    return (office, heading), ""


def read_distance(desc: Any) -> tuple[tuple[int, int] | None, str]:
    items, problem = _items(desc, 2, "a pair (cw, ccw)")
    if items is None:
        return None, problem
    out = []
    for item, name in zip(items, ("cw", "ccw"), strict=True):
        value, problem = _int_of(item, f"the {name} count")
        if value is None:
            return None, problem
        out.append(value)
    return (out[0], out[1]), ""


def read_indices(desc: Any) -> tuple[list[int] | None, str]:
    if isinstance(desc, dict) and desc.get("t") == "ndarray":
        if desc.get("v") is None:
            return None, f"expected a list of indices, got {show(desc)}"
        items = desc["v"]
    else:
        items, problem = _items(desc, None, "a list of sample indices")
        if items is None:
            return None, problem
    out = []
    for item in items:
        value, problem = _int_of(item, "each index")
        if value is None:
            return None, problem
        out.append(value)
    return out, ""


def _number_of(desc: Any, what: str, floats_only: bool = False) -> tuple[float | None, str]:
    """A real number from a description (int or float, numpy ones too; never a bool)."""
    t = desc.get("t") if isinstance(desc, dict) else None
    if t == "float":
        try:
            return float(desc["v"]), ""
        except (TypeError, ValueError):
            return None, f"{what} could not be read as a number: {show(desc)}"
    if t == "int" and not desc.get("big") and not floats_only:
        return float(desc["v"]), ""
    if t == "int" and floats_only:
        return None, f"{what} should be a float, got an integer: {show(desc)}"
    if t == "str":
        return None, f"{what} is a string ({show(desc)}); return a number"
    return None, f"{what} should be a number, got {_kind(desc)}: {show(desc)}"


def close(got: float, expected: float, rel: float) -> bool:
    """``got`` within ``rel * max(1, |expected|)`` of ``expected`` (nan never is)."""
    return abs(got - expected) <= rel * max(1.0, abs(expected))


PULSE_TOLERANCE_MM = 1e-6
FIT_TOLERANCE = 1e-6  # relative, with a floor of 1 (so absolute for small numbers)


def read_mm(desc: Any) -> tuple[float | None, str]:
    """A distance in mm as a float (python or numpy)."""
    return _number_of(desc, "the distance", floats_only=True)


def read_fit(desc: Any) -> tuple[tuple[float, float] | None, str]:
    """(a_mm, b_mm) from a returned pair of numbers."""
    items, problem = _items(desc, 2, "a pair (a_mm, b_mm)")
    if items is None:
        return None, problem
    out = []
    for item, name in zip(items, ("a_mm", "b_mm"), strict=True):
        value, problem = _number_of(item, name)
        if value is None:
            return None, problem
        out.append(value)
    return (out[0], out[1]), ""


def read_offices(desc: Any) -> tuple[list[int] | None, str]:
    """A list of office numbers (a list or a tuple of integers)."""
    items, problem = _items(desc, None, "a list of office numbers")
    if items is None:
        return None, problem
    out = []
    for k, item in enumerate(items):
        if isinstance(item, dict) and item.get("t") == "str" and item.get("v") == "corner":
            return None, (f"item {k} is 'corner': corners are not offices, leave them out "
                          f"of the ring")
        value, problem = _int_of(item, f"item {k}")
        if value is None:
            return None, problem
        out.append(value)
    return out, ""


def read_step(desc: Any) -> tuple[tuple[str, str] | None, str]:
    """(place name, action) from a returned pair of strings."""
    items, problem = _items(desc, 2, "a pair (place, action)")
    if items is None:
        return None, problem
    place, action = items
    if not (isinstance(place, dict) and place.get("t") == "str"):
        return None, (f"the place should be its name as a string (such as '101' or 'A'), "
                      f"got {_kind(place)}: {show(place)}")
    if not (isinstance(action, dict) and action.get("t") == "str"
            and action.get("v") in ("pass", "turn", "deliver")):
        return None, f"the action should be 'pass', 'turn' or 'deliver', got {show(action)}"
    return (place["v"], action["v"]), ""


# ---- situations and explanations -----------------------------------------------------------
def situation(case: Case) -> str:
    """The case's inputs, in words."""
    names = exercise(case.exercise).params
    if case.exercise == "detect_openings":
        readings, threshold, rearm = case.args
        return (f"readings = {show_value(readings)}, threshold = {threshold!r}, "
                f"rearm = {rearm!r}")
    return ", ".join(f"{n} = {show_value(a)}" for n, a in zip(names, case.args, strict=True))


def _why(case: Case) -> str:
    name = case.exercise
    if isinstance(case.expected, Raises):
        return f"this input is bad ({case.expected.reason}), so the function must raise ValueError"
    if name == "plan_next":
        d = explain_plan_next(*case.args)
        return f"Rule {d.rule}: {d.why}"
    if name == "ring_distance":
        here, dest, ring = case.args
        if here == dest:
            return "dest == here, so both counts are 0"
        cw, ccw = case.expected
        return (f"going clockwise (along the list, wrapping from its end to its start) takes "
                f"{cw}, counter-clockwise {ccw}; the two add up to len(ring) = {len(ring)}")
    if name == "pulses_to_mm":
        (pulses,) = case.args
        return (f"{pulses!r} pulses * 0.08 mm per pulse = {case.expected!r} mm "
                f"(within {PULSE_TOLERANCE_MM:g} mm)")
    if name == "build_ring":
        return _ring_why(*case.args)
    if name == "next_step":
        return _step_why(*case.args)
    return exercise(name).group(case.group).rule


def _ring_why(places_seen: list, heading: str) -> str:
    offices = [p for p in places_seen if p != "corner"]
    me = offices[-1]
    order = ("clockwise, so the other offices follow in the order seen" if heading == "cw"
             else "counter-clockwise, so the other offices follow in the reverse of the "
                  "order seen")
    return (f"the lap ended at {me}, the robot's office (Me), so the ring starts there; the "
            f"lap went {order}; corners are left out")


def _step_why(places: list, me: str, heading: str, target: int) -> str:
    if me == str(target):
        return f"Me is already at the target {target}: nothing to drive, deliver here"
    i = places.index(me)
    j = (i + (1 if heading == "cw" else -1)) % len(places)
    after = places[j]
    where = ("after" if heading == "cw" else "before") + f" {me!r} in the list"
    if (heading == "cw" and j < i) or (heading == "ccw" and j > i):
        where += " (wrapping round the list's end)"
    if after == str(target):
        what = "it is the target office, so 'deliver'"
    elif after.isdigit():
        what = f"it is office {after}, not the target {target}, so 'pass'"
    else:
        what = "it is a corner, so 'turn'"
    return f"going {heading!r}, the next place is {after!r}, the one {where}; {what}"


def _route_message(case: Case, got: list[tuple[int, str]]) -> str:
    decisions = explain_route(*case.args)
    for k, d in enumerate(decisions):
        if k >= len(got) or got[k] != (d.office, d.heading):
            have = f"{got[k]!r}" if k < len(got) else "nothing (the route ended)"
            return (f"step {k + 1}: expected {(d.office, d.heading)!r}, got {have}. "
                    f"Rule {d.rule}: {d.why}")
    return f"the route should end after {len(decisions)} steps, but it has {len(got)}"


def _detector_message(case: Case, got: list[int]) -> str:
    readings, threshold, rearm = case.args
    values = [float(x) for x in readings]
    expected = list(case.expected)
    again = threshold if rearm is None else rearm
    states = detector_states(values, threshold, rearm)
    missing = sorted(set(expected) - set(got))
    extra = sorted(set(got) - set(expected))
    lines = [f"expected openings at {expected}, got {got}"]
    if missing:
        i = missing[0]
        armed_note = "the detector was armed"
        if states[i][1] is not None:
            armed_note = f"the detector had been re-armed after sample {states[i][1]}"
        lines.append(
            f"missed sample {i}: the reading fell from {values[i - 1]:g} to {values[i]:g}, a "
            f"drop of {values[i - 1] - values[i]:g} > threshold {threshold:g}, and {armed_note}")
    if extra:
        j = extra[0]
        if j < 1 or j >= len(values):
            lines.append(f"index {j} cannot be an opening: openings start at 1..{len(values) - 1}")
        elif values[j - 1] - values[j] <= threshold:
            lines.append(
                f"sample {j} is not an opening: the drop there is {values[j - 1] - values[j]:g},"
                f" not more than threshold {threshold:g}")
        else:
            k = states[j][1]
            own = (f" (sample {k}'s own reading, {values[k]:g}, does not count: the detector "
                   f"disarms there and checks re-arming from the next sample on)"
                   if k is not None and values[k] >= again else "")
            lines.append(
                f"sample {j} is not an opening: after the detection at sample {k} the "
                f"detector stays disarmed until a later reading is at least rearm = {again:g}, "
                f"and none was{own}; re-arming is what makes one door give one detection")
    if not missing and not extra:
        lines.append("the same indices, but in the wrong order or repeated")
    return "; ".join(lines)


# ---- the judge -----------------------------------------------------------------------------
def judge(case: Case, outcome: CallResult) -> Verdict:
    """Pass or fail, and for a failure what was expected, what came back, and why."""
    name = exercise(case.exercise).name
    if outcome.status in ("timeout", "crash", "badframe", "missing", "unloadable"):
        return _not_answered(case, outcome)
    where = _Situation(case)  # worded only when a failure is shown
    if outcome.status == "raised":
        exc = outcome.exc or {}
        mro = exc.get("mro") or []
        stub = "NotDoneYet" in mro or (
            "NotImplementedError" in mro and not isinstance(case.expected, Raises))
        if stub:
            return Verdict("not_done", f"{name} is not done yet (it raises {exc.get('type')})")
    mutated = ", ".join(outcome.mutated)
    mutation = (f"your function changed its argument(s) {mutated}: it must leave its inputs "
                f"as they were (work on a copy)") if outcome.mutated else ""
    expected = case.expected
    if isinstance(expected, Raises):
        if outcome.status == "raised" and "ValueError" in (outcome.exc or {}).get("mro", []):
            return Verdict("failed", f"{where}\n{mutation}") if mutation else Verdict("passed")
        if outcome.status == "raised":
            got = f"raised {outcome.exc.get('type')}: {outcome.exc.get('msg', '')}"
        else:
            got = f"returned {show(outcome.value)}"
        return Verdict("failed", f"{where}\nExpected: ValueError\nYour function {got}\n"
                                 f"Why: {_why(case)}")
    if outcome.status == "raised":
        exc = outcome.exc or {}
        return Verdict("failed", f"{where}\nExpected: {expected!r}\nYour function raised "
                                 f"{exc.get('type')}: {exc.get('msg', '')}\nWhy: {_why(case)}")
    problem, right = _compare(case, outcome.value)
    if right and not mutation:
        return Verdict("passed")
    text = f"{where}\nExpected: {show_value(expected)}\nReturned: {show(outcome.value)}"
    if problem:
        text += f"\nProblem: {problem}"
    if not right and not problem:
        text += f"\nWhy: {_why(case)}"
    if mutation:
        text += f"\nProblem: {mutation}"
    return Verdict("failed", text)


class _Situation:
    """A case's situation in words, made only when formatted (most cases pass)."""

    def __init__(self, case: Case) -> None:
        self.case = case

    def __format__(self, spec: str) -> str:
        return f"Situation: {situation(self.case)}"


def _compare(case: Case, desc: Any) -> tuple[str, bool]:
    """(problem with the answer's form or a detailed reason, answer right?)."""
    name, expected = case.exercise, case.expected
    if name == "plan_next":
        got, problem = read_plan(desc)
        return problem, got == tuple(expected)
    if name == "ring_distance":
        got, problem = read_distance(desc)
        return problem, got == tuple(expected)
    if name == "plan_route":
        items, problem = _items(desc, None, "a list of (office, heading) pairs")
        if items is None:
            return problem, False
        plans = []
        for k, item in enumerate(items):
            plan, problem = read_plan(item)
            if plan is None:
                return f"step {k + 1}: {problem}", False
            plans.append(plan)
        if plans == [tuple(x) for x in expected]:
            return "", True
        return _route_message(case, plans), False
    if name == "pulses_to_mm":
        mm, problem = read_mm(desc)
        return problem, mm is not None and close(mm, expected, PULSE_TOLERANCE_MM)
    if name == "fit_distance_curve":
        fit, problem = read_fit(desc)
        if fit is None:
            return problem, False
        wrong = [f"{n} = {g!r} is not within {FIT_TOLERANCE:g} * max(1, |{e!r}|) of {e!r}"
                 for n, g, e in zip(("a_mm", "b_mm"), fit, expected, strict=True)
                 if not close(g, e, FIT_TOLERANCE)]
        if wrong:
            wrong.append(exercise(name).group(case.group).rule)
        return "; ".join(wrong), not wrong
    if name == "build_ring":
        ring, problem = read_offices(desc)
        if ring is None:
            return problem, False
        return _ring_problem(ring, list(expected)), ring == list(expected)
    if name == "next_step":
        step, problem = read_step(desc)
        return problem, step == tuple(expected)
    got, problem = read_indices(desc)
    if got is None:
        return problem, False
    if got == list(expected):
        return "", True
    return _detector_message(case, got), False


def _ring_problem(ring: list[int], expected: list[int]) -> str:
    """What a wrong ring most likely got wrong ('' when nothing specific)."""
    if ring == expected:
        return ""
    if sorted(ring) != sorted(expected):
        return (f"the ring should hold each office seen exactly once: {sorted(expected)}, "
                f"got {sorted(ring)}")
    if not ring or ring[0] != expected[0]:
        return (f"the ring starts at Me, the office the lap ended at ({expected[0]}), "
                f"not {ring[0] if ring else 'nothing'}")
    if ring == [expected[0], *expected[:0:-1]]:
        return "the right offices the wrong way round: the ring is always clockwise"
    return ""


def _not_answered(case: Case, outcome: CallResult) -> Verdict:
    name = case.exercise
    if outcome.status == "timeout":
        return Verdict("timeout", f"Situation: {situation(case)}\nYour function did not finish "
                                  f"within the time limit (an endless loop?)")
    if outcome.status == "badframe":
        return Verdict("badframe", f"Situation: {situation(case)}\nYour function's answer could "
                                   f"not be read: {outcome.detail}")
    if outcome.status == "crash":
        return Verdict("crash", f"Situation: {situation(case)}\nThe process running your code "
                                f"stopped: {outcome.detail}")
    if outcome.status == "missing":
        return Verdict("missing", f"not submitted: no function called {name}: "
                                  f"{outcome.detail}")
    return Verdict("unloadable", outcome.detail)




