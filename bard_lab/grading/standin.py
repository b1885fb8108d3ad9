"""The stand-in ``bard_lab`` a worker sees: ``NotDoneYet`` and the helpers an exercise allows.

The worker's interpreter has no kit installed. While an exercise is graded, its student code
can import exactly ``bard_lab.assign.NotDoneYet`` and the helpers listed for that exercise
(:attr:`bard_lab.grading.exercises.Exercise.helpers`), at their usual import paths. Each
helper is the kit's own function, sent as source text: it must be a pure function that uses
builtins only (:func:`check_helper` enforces it). Any other ``bard_lab`` name raises
ImportError with a message that says why.

Example:
    >>> mods = modules(("bard_lab.topomap.ring_distance",))
    >>> sorted(mods)
    ['bard_lab', 'bard_lab.assign', 'bard_lab.topomap']
    >>> "def ring_distance" in mods["bard_lab.topomap"]
    True
"""

from __future__ import annotations

import ast
import builtins
import importlib
import inspect
import textwrap
from collections.abc import Iterable

from .errors import GraderError

NOT_DONE_YET = '''
class NotDoneYet(NotImplementedError):
    """An exercise stub that the student has not written yet."""

    def __init__(self, exercise="this exercise"):
        super().__init__(f"{exercise} is not done yet")
        self.exercise = exercise
'''


def helper_source(qualified: str) -> str:
    """The source of the kit function ``qualified`` (``module.function``), checked."""
    module_name, _, name = qualified.rpartition(".")
    if not module_name.startswith("bard_lab."):
        raise GraderError(f"helper {qualified!r} is not a bard_lab function")
    fn = getattr(importlib.import_module(module_name), name, None)
    if not inspect.isfunction(fn):
        raise GraderError(f"helper {qualified!r} is not a function of the kit")
    tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    for node in ast.walk(tree):  # type hints name things the stand-in does not hold
        if isinstance(node, ast.arg):
            node.annotation = None
        elif isinstance(node, ast.FunctionDef):
            node.returns = None
            node.decorator_list = []
    source = ast.unparse(tree) + "\n"
    check_helper(qualified, source)
    return source


def check_helper(qualified: str, source: str) -> None:
    """GraderError unless ``source`` is one function that uses only builtins and its own names.

    Example:
        >>> check_helper("m.f", "def f(x):\\n    return helper(x)\\n")
        Traceback (most recent call last):
        ...
        bard_lab.grading.errors.GraderError: helper m.f uses helper, which is not a builtin
    """
    tree = ast.parse(source)
    if len(tree.body) != 1 or not isinstance(tree.body[0], ast.FunctionDef):
        raise GraderError(f"helper {qualified} must be a single function")
    fn = tree.body[0]
    local = {a.arg for a in ast.walk(fn) if isinstance(a, ast.arg)}
    for node in ast.walk(fn):
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            local.add(node.id)
        elif isinstance(node, (ast.FunctionDef, ast.Lambda, ast.comprehension)):
            if isinstance(node, ast.FunctionDef):
                local.add(node.name)
    for node in ast.walk(fn):
        if isinstance(node, (ast.Import, ast.ImportFrom, ast.Global, ast.Nonlocal)):
            raise GraderError(f"helper {qualified} must not import or use globals")
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load):
            if node.id not in local and not hasattr(builtins, node.id):
                raise GraderError(f"helper {qualified} uses {node.id}, which is not a builtin")


def modules(helpers: Iterable[str]) -> dict[str, str]:
    """{module name: source} for a stand-in ``bard_lab`` holding ``helpers``."""
    out = {"bard_lab": "", "bard_lab.assign": NOT_DONE_YET}
    for qualified in helpers:
        module_name = qualified.rpartition(".")[0]
        parts = module_name.split(".")
        for k in range(1, len(parts)):
            out.setdefault(".".join(parts[:k]), "")
        out[module_name] = out.get(module_name, "") + "\n\n" + helper_source(qualified)
    return out
