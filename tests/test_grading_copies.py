"""The copy check: a renamed, reformatted copy of the kit's reference or of another submission
is flagged; the mutants (small real changes) are not, and get a similarity below 1."""

from __future__ import annotations

from grading_support import FIXTURES

from bard_lab.grading.copies import KIT, compare, kit_fingerprint, similarity
from bard_lab.grading.parse import fingerprint

NAMES = ["plan_next", "plan_route", "ring_distance", "detect_openings"]
MUTANTS = ["mutant_tiebreak.py", "mutant_heading.py", "mutant_wrap.py", "mutant_mutates.py",
           "mutant_strings.py", "mutant_no_rearm.py"]


def prints(*names: str) -> dict[str, list[int]]:
    return {n: fingerprint((FIXTURES / n).read_text(), NAMES) for n in names}


def test_renamed_reformatted_copies_are_flagged_and_mutants_are_not():
    fps = prints("correct.py", "copy_of_correct.py", "copy_of_kit.py", *MUTANTS)
    found = {m.name: m for m in compare(fps, kit_fingerprint(NAMES))}
    assert found["copy_of_correct.py"].flag == "same as correct.py"
    assert found["correct.py"].flag == "same as copy_of_correct.py"
    assert found["copy_of_kit.py"].flag == "same as the kit's reference"
    assert found["copy_of_kit.py"].closest == KIT and found["copy_of_kit.py"].similarity == 1.0
    for name in MUTANTS:
        m = found[name]
        assert m.flag == "" and 0.5 < m.similarity < 1.0, (name, m)


def test_the_fingerprint_ignores_names_layout_comments_docstrings_hints_and_strings():
    a = ("def f(x: int) -> int:\n    '''doc'''\n    return g(x) + 1  # one\n"
         "def g(y):\n    return y\n")
    b = "def f(n):\n    return helper(n)+1\n\n\ndef helper(k):\n    return k\n"
    c = "def f(x):\n    return g(x) + 2\ndef g(y):\n    return y\n"
    assert fingerprint(a, ["f"]) == fingerprint(b, ["f"]) != fingerprint(c, ["f"])
    msg_a = "def f(x):\n    raise ValueError('bad ring')\n"
    msg_b = "def f(x):\n    raise ValueError('the ring is not valid')\n"
    assert fingerprint(msg_a, ["f"]) == fingerprint(msg_b, ["f"])


def test_unparsable_or_missing_code_has_no_match():
    assert fingerprint("def f(:\n", ["f"]) == []
    matches = compare({"a": [], "b": fingerprint("def f():\n    pass\n", ["f"])})
    assert [m.flag for m in matches] == ["", ""] and matches[0].similarity == 0.0
    assert similarity([], [1, 2]) == 0.0
