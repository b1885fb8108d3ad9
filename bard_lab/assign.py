"""Student copies of the lab notebooks: solutions out, friendly stubs in.

The notebooks in ``notebooks/`` are the *instructor* versions. Each exercise is an ordinary
function whose body holds the worked solution between two marker lines::

    def ring_distance(here, dest, ring):
        \"\"\"Steps from here to dest, (clockwise, counter-clockwise).\"\"\"
        ### BEGIN SOLUTION
        i, j = ring.index(here), ring.index(dest)
        return (j - i) % len(ring), (i - j) % len(ring)
        ### END SOLUTION

:func:`make_student_notebook` (and ``bard-lab assign OUTDIR``) replaces everything from
``### BEGIN SOLUTION`` to ``### END SOLUTION`` (both lines included) by one line at the same
indentation::

        raise NotDoneYet("ring_distance")

so the student copy still defines the function (the cell runs, later cells can refer to it),
and only *calling* it raises :class:`NotDoneYet`, a friendly error that says what to do. The
visible checks stay; ``bard_lab.grading.check`` reports such a stub as "not done yet".

Marker rules (broken rules raise :class:`MarkerError` naming the notebook, cell and line):

- the markers are whole lines (leading spaces allowed, nothing after the marker text but an
  optional comment), in code cells only;
- a BEGIN line must be inside a ``def``; its END line has the same indentation; no nesting;
- the notebook must import ``NotDoneYet`` (``from bard_lab.assign import NotDoneYet``) in a
  code cell before the first exercise, so the stub can raise it;
- the student cell must still be valid Python.

Outputs and execution counts are cleared in the copy.

Example:
    >>> src = "def f(x):\\n    ### BEGIN SOLUTION\\n    return 2 * x\\n    ### END SOLUTION\\n"
    >>> print(strip_solutions(src)[0])
    def f(x):
        raise NotDoneYet("f")
    <BLANKLINE>
"""

from __future__ import annotations

import ast
import copy
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import BardLabError
from .grading.errors import NotDoneYet as _GradingNotDoneYet

BEGIN_MARKER = "### BEGIN SOLUTION"
END_MARKER = "### END SOLUTION"

_DEF = re.compile(r"^(?P<indent>[ \t]*)(?:async[ \t]+)?def[ \t]+(?P<name>\w+)")


class NotDoneYet(_GradingNotDoneYet, BardLabError):
    """Raised by an exercise stub in a student notebook: the exercise is not written yet.

    It is the grader's :class:`bard_lab.grading.NotDoneYet` (so ``check`` reports "not done
    yet") with a friendlier message, and a ``NotImplementedError`` too.

    Example:
        >>> try:
        ...     raise NotDoneYet("plan_next")
        ... except NotImplementedError as exc:
        ...     print(exc.exercise)
        plan_next
    """

    def __init__(self, exercise: str) -> None:
        super().__init__(str(exercise))
        self.exercise = str(exercise)
        self.args = (
            f"{self.exercise} is not done yet: replace the line "
            f"`raise NotDoneYet(\"{self.exercise}\")` in its cell with your code, run that cell "
            "again, then run the check below it.",
        )


class MarkerError(ValueError):
    """A solution marker is misplaced (unbalanced, nested, outside a function, ...)."""


@dataclass(frozen=True)
class Exercise:
    """One stubbed exercise: the function ``name``, the ``cell`` index, and how many solution
    lines were removed."""

    name: str
    cell: int
    removed_lines: int


def _marker(line: str) -> str | None:
    """``"begin"``, ``"end"`` or None for one source line."""
    text = line.strip()
    for kind, marker in (("begin", BEGIN_MARKER), ("end", END_MARKER)):
        rest = text[len(marker):].strip() if text.startswith(marker) else None
        if rest is not None and (rest == "" or rest.startswith("#")):
            return kind
    if text.startswith("#") and "SOLUTION" in text.upper() and (
        "BEGIN" in text.upper() or "END" in text.upper()
    ):
        raise MarkerError(f"unrecognised marker line {text!r}: write {BEGIN_MARKER!r} or "
                          f"{END_MARKER!r} exactly")
    return None


def _indent(line: str) -> str:
    return line[: len(line) - len(line.lstrip(" \t"))]


def _enclosing_function(lines: list[str], index: int, indent: str) -> str | None:
    """Name of the nearest ``def`` above ``lines[index]`` that is less indented than the
    marker, or None when the marker is at the top level of the cell."""
    for line in reversed(lines[:index]):
        m = _DEF.match(line)
        if m and len(m.group("indent")) < len(indent):
            return m.group("name")
    return None


def strip_solutions(source: str, where: str = "cell") -> tuple[str, list[str]]:
    """Replace each marked solution in one cell's ``source`` by a ``raise NotDoneYet`` stub.

    Returns the new source and the names of the stubbed functions, in order. ``where`` names
    the cell in error messages. Raises :class:`MarkerError` for misplaced markers.

    Example:
        >>> lines = ["def f(x):", "    ### BEGIN SOLUTION", "    return 2 * x",
        ...          "    ### END SOLUTION"]
        >>> strip_solutions("\\n".join(lines))
        ('def f(x):\\n    raise NotDoneYet("f")', ['f'])
        >>> strip_solutions("x = 1\\n### BEGIN SOLUTION\\n### END SOLUTION", where="cell 3")
        ... # doctest: +ELLIPSIS
        Traceback (most recent call last):
        bard_lab.assign.MarkerError: cell 3, line 2: ### BEGIN SOLUTION must be inside a ...
    """
    if not isinstance(source, str):
        raise TypeError(f"source must be a str, got {type(source).__name__}")
    lines = source.splitlines()
    out: list[str] = []
    names: list[str] = []
    begin: tuple[int, str, str] | None = None  # (line number, indent, function)
    for number, line in enumerate(lines, start=1):
        try:
            kind = _marker(line)
        except MarkerError as exc:
            raise MarkerError(f"{where}, line {number}: {exc}") from None
        if kind == "begin":
            if begin is not None:
                raise MarkerError(f"{where}, line {number}: {BEGIN_MARKER} inside another "
                                  f"solution (opened on line {begin[0]}); markers do not nest")
            indent = _indent(line)
            name = _enclosing_function(lines, number - 1, indent) if indent else None
            if name is None:
                raise MarkerError(f"{where}, line {number}: {BEGIN_MARKER} must be inside a "
                                  "function body (the stub raises only when it is called)")
            begin = (number, indent, name)
        elif kind == "end":
            if begin is None:
                raise MarkerError(f"{where}, line {number}: {END_MARKER} without a "
                                  f"{BEGIN_MARKER} before it")
            if _indent(line) != begin[1]:
                raise MarkerError(f"{where}, line {number}: {END_MARKER} is indented "
                                  f"differently from its {BEGIN_MARKER} on line {begin[0]}")
            out.append(f'{begin[1]}raise NotDoneYet("{begin[2]}")')
            names.append(begin[2])
            begin = None
        elif begin is None:
            out.append(line)
    if begin is not None:
        raise MarkerError(f"{where}, line {begin[0]}: {BEGIN_MARKER} has no {END_MARKER}")
    result = "\n".join(out) + ("\n" if source.endswith("\n") else "")
    if names:
        _check_stubbed(result, names, where)
    return result, names


def _check_stubbed(source: str, names: list[str], where: str) -> None:
    """The student cell must parse, and every stub must sit directly in its function."""
    try:
        tree = ast.parse(_without_magics(source))
    except SyntaxError as exc:
        raise MarkerError(f"{where}: the student version is not valid Python "
                          f"(line {exc.lineno}: {exc.msg}); check the markers") from None
    found: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            for stmt in node.body:
                if (isinstance(stmt, ast.Raise) and isinstance(stmt.exc, ast.Call)
                        and getattr(stmt.exc.func, "id", None) == "NotDoneYet"):
                    found.append(node.name)
    if sorted(found) != sorted(names):
        raise MarkerError(f"{where}: each solution must be the whole tail of a function body "
                          f"at the function's own indentation (stubs for {names}, "
                          f"found {found})")


def _without_magics(source: str) -> str:
    """Blank out IPython magics and shell lines so ``ast`` can parse a cell."""
    return "\n".join("" if line.lstrip().startswith(("%", "!")) else line
                     for line in source.splitlines())


def _imports_not_done_yet(source: str) -> bool:
    try:
        tree = ast.parse(_without_magics(source))
    except SyntaxError:
        return False
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and any(a.name in ("NotDoneYet", "*")
                                                    for a in node.names):
            return True
    return False


def _cell_source(cell: Any) -> str:
    source = cell.get("source", "")
    return "".join(source) if isinstance(source, list) else source


def make_student_notebook(nb: Any, name: str = "notebook") -> tuple[Any, list[Exercise]]:
    """The student version of one instructor notebook (an ``nbformat`` node or a plain dict).

    Returns ``(student_notebook, exercises)``; the input is not changed. Outputs and
    execution counts are cleared.

    Example:
        >>> import nbformat
        >>> nb = nbformat.v4.new_notebook(cells=[
        ...     nbformat.v4.new_code_cell("from bard_lab.assign import NotDoneYet"),
        ...     nbformat.v4.new_code_cell("def f():\\n    ### BEGIN SOLUTION\\n    return 1\\n"
        ...                               "    ### END SOLUTION")])
        >>> student, exercises = make_student_notebook(nb)
        >>> student.cells[1].source
        'def f():\\n    raise NotDoneYet("f")'
    """
    student = copy.deepcopy(nb)
    exercises: list[Exercise] = []
    imported = False
    for index, cell in enumerate(student["cells"]):
        source = _cell_source(cell)
        where = f"{name}, cell {index + 1}"
        if cell.get("cell_type") != "code":
            if BEGIN_MARKER in source or END_MARKER in source:
                raise MarkerError(f"{where}: solution markers belong in code cells only")
            continue
        new_source, names = strip_solutions(source, where)
        if names and not imported:
            raise MarkerError(f"{where}: the notebook must import NotDoneYet "
                              "(`from bard_lab.assign import NotDoneYet`) in an earlier cell")
        imported = imported or _imports_not_done_yet(source)
        removed = len(source.splitlines()) - len(new_source.splitlines())
        for fn in names:
            exercises.append(Exercise(fn, index, removed))
        cell["source"] = new_source
        cell["outputs"] = []
        cell["execution_count"] = None
    return student, exercises


def find_instructor_notebooks(source_dir: str | Path | None = None) -> list[Path]:
    """The instructor notebooks, in order (default: the ``notebooks/`` folder of the kit).

    Example:
        >>> [p.name for p in find_instructor_notebooks()][:2]
        ['01_krobot.ipynb', '02_logging.ipynb']
    """
    folder = Path(source_dir) if source_dir is not None else default_notebook_dir()
    if not folder.is_dir():
        raise FileNotFoundError(f"notebook folder {folder} does not exist")
    notebooks = sorted(p for p in folder.glob("*.ipynb") if not p.name.startswith("."))
    if not notebooks:
        raise FileNotFoundError(f"no .ipynb notebooks in {folder}")
    return notebooks


def default_notebook_dir() -> Path:
    """``notebooks/`` next to the package (a source checkout or editable install)."""
    return Path(__file__).resolve().parent.parent / "notebooks"


def assign(out_dir: str | Path, source_dir: str | Path | None = None,
           overwrite: bool = False) -> dict[Path, list[Exercise]]:
    """Write the student copy of every instructor notebook into ``out_dir``.

    Refuses to write into the instructor folder itself, and (unless ``overwrite``) to replace
    existing files. Each copy's metadata names its assignment (``metadata.bard_lab.assignment``,
    from :data:`bard_lab.grading.assignments.ASSIGNMENTS`), which ``bard-lab grade`` reads.
    Returns ``{written_path: exercises}``.

    Example: ``assign("student")`` writes ``student/01_krobot.ipynb`` ... ``06_mission.ipynb``.
    """
    import nbformat

    sources = find_instructor_notebooks(source_dir)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"{out} exists and is not a folder")
    if out.resolve() == sources[0].parent.resolve():
        raise ValueError(f"{out} is the instructor folder: writing there would replace the "
                         "solutions; choose another OUTDIR")
    targets = [out / p.name for p in sources]
    existing = [t for t in targets if t.exists()]
    if existing and not overwrite:
        raise FileExistsError(f"{existing[0]} already exists (use --force to replace it)")
    # Build every copy before writing any, so a marker error leaves no half-made class set.
    made = []
    for path in sources:
        nb = nbformat.read(path, as_version=4)
        made.append(make_student_notebook(nb, name=path.name))
    out.mkdir(parents=True, exist_ok=True)
    written: dict[Path, list[Exercise]] = {}
    from .grading.assignments import assignment_from_filename

    for target, (student, exercises) in zip(targets, made, strict=True):
        found = assignment_from_filename(target.name)
        if found is not None:  # bard-lab grade reads it back (notebook metadata first)
            student.metadata["bard_lab"] = {"assignment": found.name}
        nbformat.write(student, target)
        written[target] = exercises
    return written
