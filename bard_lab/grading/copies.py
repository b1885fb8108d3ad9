"""Finding copies: which submissions are, once names and layout are set aside, the same code.

Each submission's fingerprint (:func:`bard_lab.grading.parse.fingerprint`, taken in the
sandbox) is the token stream of its graded functions and everything they use, with its own
names renumbered, strings blanked and docstrings, comments and layout gone. Two submissions
whose fingerprints are equal are the same code renamed and reformatted; the kit's reference
solutions get a fingerprint the same way. :func:`compare` gives every submission its closest
match and a similarity (the overlap of the two streams' runs of :data:`SHINGLE` tokens, 1.0 for
the same code; linear in their length, so no crafted fingerprint can stall the class table),
and flags exact matches for the instructor to look at. Nothing is penalised automatically.

Example:
    >>> from bard_lab.grading.parse import fingerprint
    >>> a = fingerprint("def f(x):\\n    return x + 1\\n", ["f"])
    >>> b = fingerprint("def f(y):\\n    # the same\\n    return y+1\\n", ["f"])
    >>> c = fingerprint("def f(x):\\n    return x - 1\\n", ["f"])
    >>> [m.flag for m in compare({"a": a, "b": b, "c": c})]
    ['same as b', 'same as a', '']
"""

from __future__ import annotations

import importlib
import inspect
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from .exercises import exercise
from .parse import fingerprint

KIT = "the kit's reference"
SHINGLE = 4  # tokens per run compared


@dataclass(frozen=True)
class Match:
    """A submission's closest match, how similar (0..1), and the flag ('' when not a copy)."""

    name: str
    closest: str
    similarity: float
    flag: str


def kit_fingerprint(names: Iterable[str]) -> list[int]:
    """The fingerprint of the kit's own solutions of the exercises ``names``, in that order."""
    out: list[int] = []
    for name in names:
        module = importlib.import_module(exercise(name).reference_module)
        out += fingerprint(inspect.getsource(module), [name])
    return out


def _shingles(tokens: list[int]) -> Counter:
    n = min(SHINGLE, len(tokens))
    return Counter(tuple(tokens[k: k + n]) for k in range(len(tokens) - n + 1))


def similarity(a: list[int], b: list[int]) -> float:
    """How alike two fingerprints are: 1.0 for the same tokens, 0.0 for nothing in common.

    The share of runs of SHINGLE tokens the two have in common (counted with repeats), in
    time linear in their length: difflib's ratio took minutes on long, repetitive streams.
    """
    if not a or not b:
        return 0.0
    if a == b:
        return 1.0
    return _overlap(_shingles(a), _shingles(b))


def _overlap(sa: Counter, sb: Counter) -> float:
    common = sum((sa & sb).values())
    return min(0.999, 2 * common / (sum(sa.values()) + sum(sb.values())))


def compare(prints: Mapping[str, list[int]], kit: list[int] | None = None) -> list[Match]:
    """The closest match of every submission among the others (and the kit's, if given)."""
    names = list(prints)
    shingles = {n: _shingles(p) for n, p in prints.items() if p}
    if kit:
        shingles[KIT] = _shingles(kit)
    out = []
    for name in names:
        mine = prints[name]
        best, best_score = "", 0.0
        others = [(n, prints[n]) for n in names if n != name]
        if kit:
            others.insert(0, (KIT, kit))
        for other, theirs in others:
            if not mine or not theirs:
                continue
            if mine == theirs:
                best, best_score = other, 1.0
                break
            score = _overlap(shingles[name], shingles[other])
            if score > best_score:
                best, best_score = other, score
        flag = ""
        if mine and best_score == 1.0:
            flag = "same as the kit's reference" if best == KIT else f"same as {best}"
        out.append(Match(name, best, round(best_score, 3), flag))
    return out
