"""Gradescope's ``results.json``: build it, check its shape, write it (atomically).

The format (Gradescope's autograder specification, "Output format"): a JSON object with
``score`` (number) and ``execution_time`` (seconds), optional ``output``, ``visibility``,
``stdout_visibility``, ``extra_data``, and ``tests``: a list of objects with ``name``,
``score``, ``max_score``, ``status`` ("passed" or "failed"), ``visibility`` ("hidden",
"after_due_date", "after_published" or "visible"), ``output`` and optionally ``number``,
``tags``, ``output_format`` and ``extra_data``.

Example:
    >>> r = results([test_entry("plan_next: rule 1", 4.0, 4.0, "ok")], 0.5)
    >>> r["score"], problems(r)
    (4.0, [])
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

VISIBILITIES = ("hidden", "after_due_date", "after_published", "visible")
STATUSES = ("passed", "failed")
MAX_OUTPUT = 20000


def _cap(text: str) -> str:
    return text if len(text) <= MAX_OUTPUT else text[: MAX_OUTPUT - 40] + "\n... (output cut)"


def test_entry(
    name: str,
    score: float,
    max_score: float,
    output: str,
    visibility: str = "visible",
    number: str | None = None,
    extra: dict | None = None,
) -> dict[str, Any]:
    """One entry of ``tests``; status is "passed" exactly when score == max_score."""
    entry: dict[str, Any] = {
        "name": name,
        "score": round(float(score), 4),
        "max_score": round(float(max_score), 4),
        "status": "passed" if score >= max_score and max_score > 0 else "failed",
        "visibility": visibility,
        "output": _cap(output),
    }
    if number is not None:
        entry["number"] = number
    if extra:
        entry["extra_data"] = extra
    return entry


def results(
    tests: list[dict[str, Any]], execution_time: float, output: str = "",
    extra: dict | None = None,
) -> dict[str, Any]:
    """The whole results object; ``score`` is the sum of the tests' scores."""
    out: dict[str, Any] = {
        "score": round(sum(t["score"] for t in tests), 2),
        "execution_time": round(float(execution_time), 3),
        "output": _cap(output),
        "visibility": "visible",
        "stdout_visibility": "hidden",
        "tests": tests,
    }
    if extra:
        out["extra_data"] = extra
    return out


def grader_error(message: str, execution_time: float = 0.0, max_score: float = 100.0) -> dict:
    """Results for a grader that could not grade: one visible "grader error" test, score 0."""
    text = ("The grader itself failed, so this submission got 0 for now; this is not a "
            f"judgement of your work. Tell your instructor.\n\n{message}")
    return results([test_entry("grader error", 0.0, max_score, text)], execution_time, text)


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def problems(r: Any) -> list[str]:
    """What is wrong with a results object (empty when it matches the format)."""
    out: list[str] = []
    if not isinstance(r, dict):
        return ["results must be a JSON object"]
    for key in ("score", "execution_time"):
        if not _number(r.get(key)):
            out.append(f"{key} must be a number")
    for key in ("output",):
        if key in r and not isinstance(r[key], str):
            out.append(f"{key} must be a string")
    for key in ("visibility", "stdout_visibility"):
        if key in r and r[key] not in VISIBILITIES:
            out.append(f"{key} must be one of {VISIBILITIES}")
    tests = r.get("tests")
    if not isinstance(tests, list):
        return out + ["tests must be a list"]
    for k, t in enumerate(tests):
        if not isinstance(t, dict):
            out.append(f"tests[{k}] must be an object")
            continue
        for key in ("score", "max_score"):
            if not _number(t.get(key)):
                out.append(f"tests[{k}].{key} must be a number")
        for key in ("name", "output"):
            if not isinstance(t.get(key), str):
                out.append(f"tests[{k}].{key} must be a string")
        if t.get("status") not in STATUSES:
            out.append(f"tests[{k}].status must be 'passed' or 'failed'")
        if t.get("visibility") not in VISIBILITIES:
            out.append(f"tests[{k}].visibility must be one of {VISIBILITIES}")
    try:
        json.dumps(r, allow_nan=False)
    except (TypeError, ValueError) as exc:
        out.append(f"not serialisable as strict JSON: {exc}")
    return out


def write_results(path: str | Path, r: dict[str, Any]) -> Path:
    """Write ``r`` to ``path`` atomically; a malformed ``r`` becomes a grader error instead."""
    path = Path(path)
    wrong = problems(r)
    if wrong:
        r = grader_error("the grader built malformed results: " + "; ".join(wrong))
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".results-", dir=path.parent)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        json.dump(r, f, indent=2, allow_nan=False)
        f.write("\n")
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)
    return path
