"""Turn a submission (``.py`` or ``.ipynb``) into the source the worker runs.

A ``.py`` file runs as it is. From a notebook only what defines the student's functions is
kept: imports, function and class definitions, and assignments of literal values
(``THRESHOLD = 120``). Everything else (robot sessions, simulations, plots, ``check`` calls,
magics and shell escapes) is dropped and listed, so the grader never re-runs a notebook's
simulations. A failing import (a package the grader lacks) is reported, not fatal.

Example:
    >>> nb = {"cells": [{"cell_type": "code", "source": ["%matplotlib inline\\n", "X = 3\\n",
    ...       "def f():\\n", "    return X\\n", "f()\\n"]}]}
    >>> out = extract_notebook(json.dumps(nb))
    >>> "def f" in out.source, out.dropped
    (True, ['cell 1: %matplotlib inline (a magic or shell command)', 'cell 1: f() (not a \
definition)'])
"""

from __future__ import annotations

import ast
import json
from dataclasses import dataclass, field
from pathlib import Path

KEPT = (ast.Import, ast.ImportFrom, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)
MAX_BYTES = 5 * 1024 * 1024


class SubmissionError(ValueError):
    """The submission cannot be read (not a notebook, too large, unknown type)."""


@dataclass
class Extracted:
    """The code to run, what was dropped from a notebook, and the submission's kind."""

    source: str
    kind: str
    dropped: list[str] = field(default_factory=list)


def _short(text: str, width: int = 70) -> str:
    line = " ".join(text.strip().split())
    return line if len(line) <= width else line[: width - 3] + "..."


def _is_literal_assignment(node: ast.stmt) -> bool:
    value = None
    if isinstance(node, ast.Assign):
        targets = node.targets
        value = node.value
    elif isinstance(node, ast.AnnAssign) and node.value is not None:
        targets = [node.target]
        value = node.value
    else:
        return False
    if not all(isinstance(t, ast.Name) for t in targets):
        return False
    try:
        ast.literal_eval(value)
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
        return False
    return True


def _guarded_import(node: ast.stmt) -> str:
    code = ast.unparse(node)
    note = repr(f"[grader] {_short(code, 50)} failed:")
    return (f"try:\n    {code}\nexcept ImportError as _bard_import_error:\n"
            f"    print({note}, _bard_import_error)\n")


def extract_notebook(text: str) -> Extracted:
    """Keep a notebook's definitions; list what was dropped (cell numbers from 1)."""
    try:
        nb = json.loads(text)
        cells = nb["cells"]
        if not isinstance(cells, list):
            raise TypeError
    except (ValueError, KeyError, TypeError):
        raise SubmissionError("this .ipynb file is not a readable notebook (JSON with cells)") \
            from None
    kept: list[str] = []
    dropped: list[str] = []
    for number, cell in enumerate(cells, start=1):
        if not isinstance(cell, dict) or cell.get("cell_type") != "code":
            continue
        source = cell.get("source", "")
        source = "".join(source) if isinstance(source, list) else str(source)
        lines = source.splitlines()
        if any(line.strip().startswith("%%") for line in lines[:1]):
            dropped.append(f"cell {number}: {_short(lines[0])} (a cell magic: whole cell)")
            continue
        clean = []
        for line in lines:
            if line.lstrip().startswith(("%", "!")):
                dropped.append(f"cell {number}: {_short(line)} (a magic or shell command)")
                clean.append("")
            else:
                clean.append(line)
        try:
            tree = ast.parse("\n".join(clean))
        except SyntaxError as exc:
            dropped.append(f"cell {number}: the whole cell (syntax error at line {exc.lineno}: "
                           f"{exc.msg})")
            continue
        for node in tree.body:
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                kept.append(_guarded_import(node))
            elif isinstance(node, KEPT) or _is_literal_assignment(node):
                kept.append(ast.unparse(node) + "\n")
            else:
                dropped.append(f"cell {number}: {_short(ast.unparse(node))} (not a definition)")
    return Extracted("\n".join(kept), "ipynb", dropped)


def extract(path: str | Path) -> Extracted:
    """Read a ``.py`` or ``.ipynb`` submission (SubmissionError when it cannot be read)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".py", ".ipynb"):
        raise SubmissionError(f"{path.name}: a submission must be a .py or .ipynb file")
    if path.stat().st_size > MAX_BYTES:
        raise SubmissionError(f"{path.name} is larger than {MAX_BYTES // 1024 // 1024} MB")
    text = path.read_bytes().decode("utf-8", errors="replace")
    if suffix == ".py":
        return Extracted(text, "py")
    return extract_notebook(text)
