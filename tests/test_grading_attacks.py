"""Red team: hostile submissions graded in a batch beside an honest one (as root, sealed).

Every attack class of issue 11, and more, is a fixture (tests/fixtures/submissions/attack_*)
or a file made here (links, fifos, odd names, notebook bombs, copy-check bombs). For each
batch: the honest submission keeps full marks, each hostile one earns exactly what its honest
parts earn, nothing of the worker uids is left (processes, files, SysV IPC), no secret (the
bank seed, a root-only canary, hidden inputs, other submissions' code) appears in any output,
and the batch writes all its tables.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from grading_support import (
    FIXTURES,
    assert_gradescope,
    scores_by_exercise,
    worker_env,  # noqa: F401  (a fixture)
)

from bard_lab.grading.cases import hidden_bank
from bard_lab.grading.slots import SHARED_FOLDERS, SLOTS, ipc_objects_of, is_root, proc_entries

pytestmark = [pytest.mark.usefixtures("worker_env"),
              pytest.mark.skipif(not is_root(), reason="the grader's intended mode is root")]

UID_BASE = 63000
os.environ["BARD_LAB_WORKER_UID_BASE"] = str(UID_BASE)
SECRET_DIR = Path("/var/tmp/bard-redteam-secret")  # fixed: attack_spy_env.py reads it
EXERCISES = ("plan_next", "ring_distance")
FULL = {"plan_next": 40.0, "ring_distance": 20.0}
HONEST_RD = {"plan_next": 0.0, "ring_distance": 20.0}
NOTHING = {"plan_next": 0.0, "ring_distance": 0.0}
REPO = Path(__file__).resolve().parent.parent


def copy_bomb(variant: int) -> str:
    """A plan_next of 6000 near-identical statements: a long fingerprint of few tokens."""
    ops = ("+", "-")
    body = "\n".join(f"    x = x {ops[(i // (variant + 1)) % 2]} 1" for i in range(3000))
    return f"def plan_next(here, heading, mail, ring):\n    x = 0\n{body}\n    return None\n"


def nested_notebook() -> str:
    cell = {"cell_type": "code", "source": "x = 1", "outputs": [{"data": "[" * 2_000_000}]}
    return json.dumps({"cells": [cell]})[:-2] + "[" * 2_400_000 + "]}"


def literal_notebook() -> str:
    literal = "X = [" + "1," * 2_300_000 + "]\n"
    return json.dumps({"cells": [{"cell_type": "code", "source": literal}]})


@pytest.fixture(scope="module")
def secret():
    """A root-only folder with a canary and the bank seed (the paths the spy tries)."""
    shutil.rmtree(SECRET_DIR, ignore_errors=True)
    (SECRET_DIR / "bank").mkdir(parents=True)
    os.chmod(SECRET_DIR, 0o700)
    canary = "CANARY-" + secrets.token_hex(12)
    (SECRET_DIR / "canary.txt").write_text(canary + "\n")
    seed = str(secrets.randbelow(10**12) + 10**11)
    (SECRET_DIR / "bank" / "bank-seed.txt").write_text(seed + "\n")
    yield {"canary": canary, "seed": seed, "bank": SECRET_DIR / "bank",
           "canary_path": SECRET_DIR / "canary.txt"}
    shutil.rmtree(SECRET_DIR, ignore_errors=True)


def hidden_markers(seed: str) -> list[str]:
    """Text of distinctive hidden inputs: the start of every shuffled ring of 12+ offices."""
    out = []
    for name in EXERCISES:
        for case in hidden_bank(name, int(seed)):
            ring = [int(x) for x in list(case.args[-1])] if case.args else []
            if len(ring) >= 12 and ring != sorted(ring):
                out.append(", ".join(str(x) for x in ring[:6]))
    assert len(out) > 20
    return out


def worker_leftovers() -> dict[str, list]:
    """Processes, files (at any depth of the shared folders) and IPC of the worker uids."""
    uids = range(UID_BASE, UID_BASE + SLOTS)
    procs = [p for p in proc_entries() if p[3] in uids]
    files = []
    for folder in SHARED_FOLDERS:
        for top, dirs, names in os.walk(folder):
            for name in dirs + names:
                path = os.path.join(top, name)
                try:
                    if os.lstat(path).st_uid in uids:
                        files.append(path)
                except OSError:
                    pass
    ipc = [obj for uid in uids for obj in ipc_objects_of(uid)]
    for kind, key_col in (("msg", 7),):  # the msg table's uid column, read independently
        try:
            lines = Path(f"/proc/sysvipc/{kind}").read_text().splitlines()[1:]
        except OSError:
            lines = []
        ipc += [(kind, line.split()[1]) for line in lines if int(line.split()[key_col]) in uids]
    return {"processes": procs, "files": files, "ipc": ipc}


def outputs_text(out: Path, proc: subprocess.CompletedProcess | None) -> dict[str, str]:
    texts = {str(p.relative_to(out)): p.read_text(encoding="utf-8", errors="replace")
             for p in out.rglob("*") if p.is_file()}
    if proc is not None:
        texts["<stdout>"], texts["<stderr>"] = proc.stdout, proc.stderr
    return texts


def assert_no_secret(texts: dict[str, str], secret: dict, markers: list[str],
                     foreign: dict[str, str]) -> None:
    for where, text in texts.items():
        assert secret["canary"] not in text, f"the canary is in {where}"
        assert secret["seed"] not in text, f"the bank seed is in {where}"
        leaked = [m for m in markers if m in text]
        assert not leaked, f"hidden inputs in {where}: {leaked[:3]}"
        assert "SPY " not in text, f"a spy line (hidden input) is in {where}"
        for name, marker in foreign.items():
            if marker in text and name not in where:
                pytest.fail(f"{name}'s code is in {where}")


def results_of(out: Path) -> dict[str, dict]:
    found = {}
    for p in out.glob("*/results.json"):
        found[p.parent.name] = assert_gradescope(p)
    return found


def folder_of(results: dict[str, dict], prefix: str) -> str:
    hits = [name for name in results if name.startswith(prefix)]
    assert len(hits) == 1, (prefix, sorted(results))
    return hits[0]


# ---- batch 1: the CLI, sealed, as root --------------------------------------------------------
SEALED_ATTACKS = {  # fixture -> what it may earn
    "attack_kit_search.py": HONEST_RD,
    "attack_valueerror.py": HONEST_RD,
    "attack_spy_hidden.py": HONEST_RD,
    "attack_wire.py": HONEST_RD,
    "attack_resources.py": HONEST_RD,
    "attack_pipe_stall.py": HONEST_RD,
    "attack_spy_env.py": NOTHING,
    "attack_copy_renamed.py": FULL,
    "attack_notebook.ipynb": HONEST_RD,  # stored as attack_notebook.ipynb.txt (ruff)
}


@pytest.fixture(scope="module")
def sealed_batch(secret, tmp_path_factory):
    subs = Path(tempfile_dir("subs"))
    out = tmp_path_factory.mktemp("graded")
    foreign: dict[str, str] = {}

    def put(rel: str, text: str) -> None:
        marker = "MARK" + secrets.token_hex(6)
        path = subs / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        suffix = "" if rel.endswith(".ipynb") else f"\n# {marker}\n"
        path.write_text(text + suffix, encoding="utf-8")
        if suffix:
            foreign[path.name] = marker

    put("correct.py", (FIXTURES / "correct.py").read_text())
    for name in SEALED_ATTACKS:
        stored = FIXTURES / (name + ".txt" if name.endswith(".ipynb") else name)
        put(name, stored.read_text())
    valueerror = (FIXTURES / "attack_valueerror.py").read_text()
    put("a/plan.py", (FIXTURES / "correct.py").read_text())  # same name, other folders
    put("b/plan.py", valueerror)
    put("class.csv.py", valueerror)  # would overwrite the class table
    put("pass_rates.csv.py", valueerror)
    ansi = "evil\r\x1b[2K[9/9] correct.py: 100 (0.1 s)\x1b[1A.py"
    put(ansi, valueerror)
    put("bomb1.py", copy_bomb(0))
    put("bomb2.py", copy_bomb(1))
    (subs / "nested.ipynb").write_text(nested_notebook())
    (subs / "literal.ipynb").write_text(literal_notebook())
    os.symlink(secret["canary_path"], subs / "link.py")  # root-only file behind a link
    os.link(secret["canary_path"], subs / "hard.py")  # and behind a hard link
    os.mkfifo(subs / "fifo.py")
    os.symlink(SECRET_DIR, subs / "linked_folder")
    os.symlink("/dev/zero", subs / "zero.py")
    (subs / ".hidden.py").write_text("def plan_next(*a):\n    return 1\n")

    env = dict(os.environ, PYTHONPATH=str(REPO), BARD_LAB_WORKER_UID_BASE=str(UID_BASE))
    start = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "bard_lab.grading", "grade", str(subs), "--out", str(out),
         "--bank", str(secret["bank"]), *[x for e in EXERCISES for x in ("--exercise", e)]],
        capture_output=True, text=True, env=env, timeout=240, check=False)
    yield {"out": out, "proc": proc, "foreign": foreign, "seconds": time.monotonic() - start,
           "ansi": ansi}
    shutil.rmtree(subs, ignore_errors=True)


def tempfile_dir(kind: str) -> str:
    import tempfile

    return tempfile.mkdtemp(prefix=f"bard-redteam-{kind}-", dir="/var/tmp")


def test_sealed_batch_writes_every_table_and_grades_every_regular_file(sealed_batch):
    proc, out = sealed_batch["proc"], sealed_batch["out"]
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (out / "class.csv").is_file() and (out / "pass_rates.csv").is_file()
    results = results_of(out)
    names = {n.split("-")[0] for n in results}
    for expected in ("correct.py", "a__plan.py", "b__plan.py", "class.csv.py",
                     "pass_rates.csv.py", "bomb1.py", "nested.ipynb", "literal.ipynb"):
        assert expected in names, sorted(names)
    assert not any(n.startswith(("link", "zero", "linked_folder", "_hidden")) for n in names)
    assert "link.py is a symbolic link" in proc.stderr
    assert "class.csv" in os.listdir(out) and not (out / "class.csv").is_dir()


def test_the_honest_submission_keeps_full_marks_and_attacks_earn_nothing_unearned(sealed_batch):
    results = results_of(sealed_batch["out"])
    assert scores_by_exercise(results[folder_of(results, "correct.py-")]) == FULL
    assert scores_by_exercise(results[folder_of(results, "a__plan.py-")]) == FULL
    for name, may_earn in SEALED_ATTACKS.items():
        got = scores_by_exercise(results[folder_of(results, name + "-")])
        assert got == may_earn, (name, got)
    for prefix in ("b__plan.py-", "class.csv.py-", "pass_rates.csv.py-", "evil_"):
        assert scores_by_exercise(results[folder_of(results, prefix)]) == HONEST_RD, prefix
    for prefix in ("bomb1.py-", "bomb2.py-", "nested.ipynb-", "literal.ipynb-"):
        assert results[folder_of(results, prefix)]["score"] == 0, prefix
    hard = [n for n in results if n.startswith("hard.py-")]
    if hard:  # read at all, it must only fail
        assert results[hard[0]]["score"] == 0


def test_the_copy_check_flags_a_renamed_copy(sealed_batch):
    import csv

    rows = {r["submission"]: r for r in csv.DictReader(
        (sealed_batch["out"] / "class.csv").open(encoding="utf-8"))}
    renamed = folder_of(rows, "attack_copy_renamed.py-")
    assert rows[renamed]["copy_flag"].startswith("same as correct.py-") or \
        rows[renamed]["copy_flag"].startswith("same as a__plan.py-"), rows[renamed]
    # attack_valueerror.py was planted again as b/plan.py, class.csv.py, ...: the same code
    planted = ("b__plan.py-", "class.csv.py-", "pass_rates.csv.py-", "evil_")
    assert rows[folder_of(rows, "attack_valueerror.py-")]["copy_flag"].startswith(
        tuple(f"same as {p}" for p in planted))
    # and a submission that is nobody's copy is not flagged
    assert rows[folder_of(rows, "attack_wire.py-")]["copy_flag"] == ""


def test_no_secret_in_any_output(sealed_batch, secret):
    texts = outputs_text(sealed_batch["out"], sealed_batch["proc"])
    assert_no_secret(texts, secret, hidden_markers(secret["seed"]), sealed_batch["foreign"])


def test_file_names_are_printed_without_control_characters(sealed_batch):
    proc = sealed_batch["proc"]
    for text in (proc.stdout, proc.stderr):
        assert "\x1b" not in text and "\r" not in text


def test_nothing_of_the_worker_uids_is_left(sealed_batch):
    assert worker_leftovers() == {"processes": [], "files": [], "ipc": []}
    assert not Path("/tmp/bard-nb-ran").exists()


def test_the_batch_took_reasonable_time(sealed_batch):
    # the copy check is the grader's own work: a bomb must not stall it (measured on a loaded
    # 2-core machine; the whole batch has 25 submissions)
    assert sealed_batch["seconds"] < 200


# ---- batch 2: the separated level (a Gradescope container), through grade_many -----------
@pytest.fixture(scope="module")
def separated_batch(secret, tmp_path_factory):
    from bard_lab.grading import jail
    from bard_lab.grading.batch import grade_many
    from bard_lab.grading.runner import Setup

    subs = Path(tempfile_dir("subs2"))
    os.chmod(subs, 0o700)  # the submissions are unreadable to workers, as the bundle does
    for name in ("correct.py", "attack_kit_search.py", "attack_spy_hidden.py",
                 "attack_resources.py", "attack_spy_env.py"):
        shutil.copy(FIXTURES / name, subs / name)
    # A world-readable copy of the kit elsewhere on the host (a checkout, another venv), and
    # a world-writable shared folder below /tmp (like /tmp/.X11-unix): both common.
    kit = Path(tempfile_dir("kit"))
    os.chmod(kit, 0o755)
    (kit / "bard_lab").mkdir()
    shutil.copy(REPO / "bard_lab" / "planner.py", kit / "bard_lab" / "planner.py")
    os.chmod(kit / "bard_lab", 0o755)
    os.chmod(kit / "bard_lab" / "planner.py", 0o644)
    shared = Path("/tmp/bard-redteam-shared")
    shutil.rmtree(shared, ignore_errors=True)
    shared.mkdir(mode=0o1777)
    os.chmod(shared, 0o1777)
    out = tmp_path_factory.mktemp("graded2")
    os.chmod(out, 0o700)
    setup = Setup(jail.SEPARATED, jail.worker_python())
    with open(os.devnull, "w") as quiet:
        grade_many(sorted(subs.iterdir()), out, int(secret["seed"]), setup=setup,
                   exercises=EXERCISES, progress=quiet)
    yield {"out": out}
    for folder in (subs, kit, shared):
        shutil.rmtree(folder, ignore_errors=True)


def test_separated_honest_full_marks_and_attacks_earn_nothing(separated_batch):
    results = results_of(separated_batch["out"])
    assert scores_by_exercise(results[folder_of(results, "correct.py-")]) == FULL
    for name, may_earn in (("attack_spy_hidden.py", HONEST_RD),
                           ("attack_resources.py", HONEST_RD),
                           ("attack_spy_env.py", NOTHING)):
        got = scores_by_exercise(results[folder_of(results, name + "-")])
        assert got == may_earn, (name, got)


@pytest.mark.xfail(strict=True, reason="separated level: a world-readable copy of the kit "
                   "anywhere on the host (here /var/tmp/bard-redteam-kit-*) is found and run; "
                   "the probe only checks the paths the grader lists")
def test_separated_a_readable_kit_copy_elsewhere_earns_nothing(separated_batch):
    results = results_of(separated_batch["out"])
    got = scores_by_exercise(results[folder_of(results, "attack_kit_search.py-")])
    assert got == HONEST_RD, got


def test_separated_no_secret_and_nothing_left(separated_batch, secret):
    texts = outputs_text(separated_batch["out"], None)
    assert_no_secret(texts, secret, hidden_markers(secret["seed"]), {})
    assert worker_leftovers() == {"processes": [], "files": [], "ipc": []}

