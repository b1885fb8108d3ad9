"""Helpers for the grader's tests: Gradescope's results format, fixture paths, submissions.

``assert_gradescope`` is written from Gradescope's autograder documentation ("Autograder
Specifications", output format), independently of bard_lab.grading.gradescope: a results
file is a JSON object with a numeric ``score`` (required when tests carry no scores; we always
write it) and ``execution_time``; optional ``output`` (string), ``output_format``,
``visibility`` and ``stdout_visibility`` (one of hidden / after_due_date / after_published /
visible), ``extra_data`` (object), ``leaderboard`` (list); and ``tests``, a list of objects
with ``score`` and ``max_score`` (numbers), ``status`` ("passed" / "failed"), ``name``,
``output`` (strings), ``visibility``, and optionally ``number`` (string), ``tags`` (list of
strings), ``name_format`` / ``output_format`` (text, html, simple_format, md, ansi) and
``extra_data`` (object).
"""

from __future__ import annotations

import inspect
import json
import math
import subprocess
from pathlib import Path

import pytest

FIXTURES = Path(__file__).parent / "fixtures" / "submissions"
VISIBILITY = {"hidden", "after_due_date", "after_published", "visible"}
FORMATS = {"text", "html", "simple_format", "md", "ansi"}
TOP_KEYS = {"score", "execution_time", "output", "output_format", "test_output_format",
            "test_name_format", "visibility", "stdout_visibility", "extra_data", "tests",
            "leaderboard"}
TEST_KEYS = {"score", "max_score", "status", "name", "name_format", "number", "output",
             "output_format", "tags", "visibility", "extra_data"}


def _num(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def assert_gradescope(results: dict | str | Path) -> dict:
    """Fail unless ``results`` (an object or a path to a JSON file) matches the format."""
    if not isinstance(results, dict):
        text = Path(results).read_text(encoding="utf-8")
        results = json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(
            AssertionError(f"{c} is not JSON")))
    r = results
    assert isinstance(r, dict), "results must be an object"
    assert set(r) <= TOP_KEYS, f"unknown top-level keys {set(r) - TOP_KEYS}"
    assert _num(r.get("score")), "score must be a number"
    assert _num(r.get("execution_time")), "execution_time must be a number"
    assert isinstance(r.get("output", ""), str)
    assert r.get("output_format", "text") in FORMATS
    for key in ("visibility", "stdout_visibility"):
        assert r.get(key, "visible") in VISIBILITY, f"{key}={r.get(key)!r}"
    assert isinstance(r.get("extra_data", {}), dict)
    tests = r.get("tests")
    assert isinstance(tests, list) and tests, "tests must be a non-empty list"
    for t in tests:
        assert isinstance(t, dict)
        assert set(t) <= TEST_KEYS, f"unknown test keys {set(t) - TEST_KEYS}"
        for key in ("score", "max_score"):
            assert _num(t.get(key)), f"{t.get('name')}: {key} must be a number"
        assert 0 <= t["score"] <= t["max_score"] + 1e-9
        assert t.get("status") in ("passed", "failed"), t.get("status")
        assert isinstance(t.get("name"), str) and t["name"]
        assert isinstance(t.get("output"), str)
        assert t.get("visibility") in VISIBILITY
        assert isinstance(t.get("number", ""), str)
        assert all(isinstance(x, str) for x in t.get("tags", []))
        assert t.get("output_format", "text") in FORMATS
        assert isinstance(t.get("extra_data", {}), dict)
    total = sum(t["score"] for t in tests)
    assert abs(total - r["score"]) < 0.01, (total, r["score"])
    return r


def reference_source() -> str:
    """The kit's reference solutions as one standalone submission (their own source code)."""
    import bard_lab.detect as detect
    import bard_lab.ir_curve as ir_curve
    import bard_lab.khepera as khepera
    import bard_lab.mission as mission
    import bard_lab.planner as planner
    import bard_lab.topomap as topomap

    def body(module) -> str:  # a module's source without its own imports of the kit
        lines = inspect.getsource(module).splitlines()
        return "\n".join(x for x in lines if not x.startswith(("from __future__", "from .")))

    parts = [inspect.getsource(planner),
             "import math\nfrom collections.abc import Iterable\nfrom numbers import Real\n",
             body(topomap)]
    for fn in (detect._number, detect._threshold, detect._readings, detect.detect_openings,
               khepera._finite_number, khepera.pulses_to_mm, mission.next_step):
        parts.append(inspect.getsource(fn))
    parts += [f"MM_PER_PULSE = {khepera.MM_PER_PULSE!r}\nMAX_READING = {khepera.SENSOR_MAX!r}",
              body(ir_curve)]
    return "\n\n".join(parts)


def scores_by_exercise(results: dict) -> dict[str, float]:
    out: dict[str, float] = {}
    for t in results["tests"]:
        ex = t["name"].split(":")[0]
        out[ex] = out.get(ex, 0.0) + t["score"]
    return {k: round(v, 2) for k, v in out.items()}


def find_test(results: dict, exercise: str, title_part: str) -> dict:
    """The test of ``exercise`` whose title contains ``title_part``."""
    hits = [t for t in results["tests"]
            if t["name"].startswith(exercise + ":") and title_part in t["name"]]
    assert len(hits) == 1, [t["name"] for t in results["tests"]]
    return hits[0]


@pytest.fixture(scope="session")
def worker_env():
    """As root, the worker needs /opt/bard-lab-worker (numpy, no kit; .ci/run builds it)."""
    from bard_lab.grading.errors import GraderError
    from bard_lab.grading.jail import worker_python

    try:
        return worker_python()
    except GraderError:
        script = Path(__file__).resolve().parent.parent / ".ci" / "worker-env.sh"
        subprocess.run(["bash", str(script)], check=True, capture_output=True, timeout=600)
        return worker_python()
