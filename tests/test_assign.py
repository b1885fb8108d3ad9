"""Student copies: solution markers, stubs, and ``bard-lab assign``."""

from __future__ import annotations

import ast

import nbformat
import pytest

from bard_lab.assign import (
    BEGIN_MARKER,
    END_MARKER,
    MarkerError,
    NotDoneYet,
    assign,
    find_instructor_notebooks,
    make_student_notebook,
    strip_solutions,
)
from bard_lab.cli import main

SOLVED = f'''def double(x):
    """Twice x."""
    {BEGIN_MARKER}
    secret_answer_line = 2 * x
    return secret_answer_line
    {END_MARKER}


def helper():
    return "kept"
'''


def _nb(*sources: str, markdown: str = "# title") -> nbformat.NotebookNode:
    cells = [nbformat.v4.new_markdown_cell(markdown)]
    cells += [nbformat.v4.new_code_cell(s) for s in sources]
    nb = nbformat.v4.new_notebook(cells=cells)
    nb.cells[-1].outputs = [nbformat.v4.new_output("stream", text="old output")]
    nb.cells[-1].execution_count = 7
    return nb


IMPORT = "from bard_lab.assign import NotDoneYet"


def test_strip_replaces_solution_by_stub_at_its_indentation():
    student, names = strip_solutions(SOLVED)
    assert names == ["double"]
    assert "secret_answer_line" not in student
    assert BEGIN_MARKER not in student and END_MARKER not in student
    assert '    raise NotDoneYet("double")' in student.splitlines()
    assert 'return "kept"' in student  # code outside the markers stays


def test_stub_raises_only_when_called_with_a_friendly_message():
    student, _ = strip_solutions(SOLVED)
    namespace: dict = {"NotDoneYet": NotDoneYet}
    exec(student, namespace)  # defining the function does not raise
    assert namespace["helper"]() == "kept"
    with pytest.raises(NotDoneYet) as info:
        namespace["double"](3)
    assert info.value.exercise == "double"
    assert "double is not done yet" in str(info.value)
    assert isinstance(info.value, NotImplementedError)


def test_instructor_version_still_works():
    namespace: dict = {}
    exec(SOLVED, namespace)
    assert namespace["double"](4) == 8


def test_nested_function_and_marker_with_comment():
    src = (f"def outer():\n    def inner(y):\n        {BEGIN_MARKER}  # the answer\n"
           f"        return y + 1\n        {END_MARKER}\n    return inner\n")
    student, names = strip_solutions(src)
    assert names == ["inner"]
    assert '        raise NotDoneYet("inner")' in student
    ast.parse(student)


@pytest.mark.parametrize(
    ("source", "message"),
    [
        (f"{BEGIN_MARKER}\nx = 1\n{END_MARKER}\n", "inside a function"),
        (f"def f():\n    {BEGIN_MARKER}\n    return 1\n", "has no"),
        (f"def f():\n    return 1\n    {END_MARKER}\n", "without a"),
        (f"def f():\n    {BEGIN_MARKER}\n    {BEGIN_MARKER}\n    {END_MARKER}\n", "nest"),
        (f"def f():\n    {BEGIN_MARKER}\n    return 1\n  {END_MARKER}\n", "indented"),
        ("def f():\n    ## BEGIN SOLUTION\n    return 1\n", "unrecognised marker"),
        (f"def f(x):\n    if x:\n        {BEGIN_MARKER}\n        return 1\n        {END_MARKER}\n"
         "    return 0\n", "function body"),
    ],
)
def test_misplaced_markers_are_rejected_with_the_line(source, message):
    with pytest.raises(MarkerError, match=message) as info:
        strip_solutions(source, where="nb.ipynb, cell 3")
    assert "nb.ipynb, cell 3" in str(info.value)


def test_student_notebook_clears_outputs_and_keeps_checks():
    nb = _nb(IMPORT, SOLVED, 'check("double", double)')
    student, exercises = make_student_notebook(nb, "t.ipynb")
    assert [e.name for e in exercises] == ["double"]
    assert exercises[0].cell == 2
    assert exercises[0].removed_lines == 3  # 2 solution lines + 2 markers -> 1 stub
    assert student.cells[3].source == 'check("double", double)'
    assert all(c.get("outputs", []) == [] for c in student.cells if c.cell_type == "code")
    assert all(c.execution_count is None for c in student.cells if c.cell_type == "code")
    assert "secret_answer_line" in nb.cells[2].source  # the input is untouched
    assert nb.cells[-1].outputs


def test_student_notebook_needs_the_import_first():
    with pytest.raises(MarkerError, match="import NotDoneYet"):
        make_student_notebook(_nb(SOLVED, IMPORT), "t.ipynb")


def test_markers_in_markdown_are_rejected():
    with pytest.raises(MarkerError, match="code cells only"):
        make_student_notebook(_nb(IMPORT, markdown=f"{BEGIN_MARKER}\nsecret"), "t.ipynb")


def _write(folder, name, nb):
    folder.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, folder / name)


def test_assign_writes_every_notebook_and_refuses_to_clobber(tmp_path):
    src = tmp_path / "instructor"
    _write(src, "01_a.ipynb", _nb(IMPORT, SOLVED))
    _write(src, "02_b.ipynb", _nb("x = 1"))
    out = tmp_path / "student"
    written = assign(out, source_dir=src)
    assert sorted(p.name for p in written) == ["01_a.ipynb", "02_b.ipynb"]
    text = (out / "01_a.ipynb").read_text()
    assert "secret_answer_line" not in text and "NotDoneYet(\\\"double\\\")" in text
    with pytest.raises(FileExistsError):
        assign(out, source_dir=src)
    assign(out, source_dir=src, overwrite=True)
    with pytest.raises(ValueError, match="instructor folder"):
        assign(src, source_dir=src, overwrite=True)


def test_assign_writes_nothing_when_one_notebook_is_broken(tmp_path):
    src = tmp_path / "instructor"
    _write(src, "01_a.ipynb", _nb(IMPORT, SOLVED))
    _write(src, "02_b.ipynb", _nb(IMPORT, f"def f():\n    {BEGIN_MARKER}\n    return 1\n"))
    with pytest.raises(MarkerError, match="02_b.ipynb, cell 3"):
        assign(tmp_path / "student", source_dir=src)
    assert not (tmp_path / "student").exists()


def test_cli_assign(tmp_path, capsys):
    src = tmp_path / "instructor"
    _write(src, "01_a.ipynb", _nb(IMPORT, SOLVED))
    assert main(["assign", str(tmp_path / "out"), "--source", str(src)]) == 0
    assert "01_a.ipynb" in capsys.readouterr().out
    assert (tmp_path / "out" / "01_a.ipynb").exists()
    assert main(["assign", str(tmp_path / "out"), "--source", str(src)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert main(["assign", str(tmp_path / "out2"), "--source", str(tmp_path / "nope")]) == 2


def test_shipped_notebooks_give_student_copies_without_solutions(tmp_path):
    """Every line of every solution in the real notebooks is absent from the student copies."""
    sources = find_instructor_notebooks()
    written = assign(tmp_path / "student")
    assert len(written) == len(sources)
    total = 0
    for path in sources:
        nb = nbformat.read(path, as_version=4)
        student_text = (tmp_path / "student" / path.name).read_text()
        assert BEGIN_MARKER not in student_text and END_MARKER not in student_text
        for cell in nb.cells:
            inside = False
            for line in cell.source.splitlines():
                if line.strip() == BEGIN_MARKER:
                    inside = True
                elif line.strip() == END_MARKER:
                    inside = False
                elif inside and len(line.strip()) > 12:
                    total += 1
                    student = nbformat.reads(student_text, as_version=4)
                    code = "\n".join(c.source for c in student.cells)
                    assert line.strip() not in code, f"{path.name}: solution line kept: {line}"
    assert total > 0  # the shipped notebooks do contain exercises
