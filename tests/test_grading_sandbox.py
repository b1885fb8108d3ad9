"""The worker sandbox: another user, limits, no network, private channel, references off."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

import pytest
from grading_support import worker_env  # noqa: F401  (a fixture)

from bard_lab.grading.sandbox import Limits, Sandbox, _proc_entries, is_root

PROBE = '''
import os, resource, socket, sys

def whoami():
    return os.getuid(), os.getgid(), os.getgroups(), os.getpid()

def limits():
    names = ("RLIMIT_AS", "RLIMIT_NOFILE", "RLIMIT_FSIZE", "RLIMIT_NPROC", "RLIMIT_CPU")
    return [resource.getrlimit(getattr(resource, n))[0] for n in names]

def folder():
    return os.getcwd(), sorted(os.listdir("."))

def read(path):
    with open(path) as f:
        return f.read()

def connect(port):
    socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
    return "connected"

def talk():
    print("to stdout")
    print("to stderr", file=sys.stderr)
    os.write(1, b"raw fd 1\\n")
    return 7

def sleep_forever():
    import time
    time.sleep(60)

def planner_ref():
    from bard_lab.planner import plan_next
    return plan_next(101, "cw", {102: 1}, [101, 102])

def kit_ref():
    import bard_lab, bard_lab.detect, bard_lab.topomap
    out = []
    for call in (lambda: bard_lab.detect.detect_openings([3, 1], 1),
                 lambda: bard_lab.detect.OpeningDetector(1),
                 lambda: bard_lab.topomap.Topomap(["101", "A", "102"]).distance(102, 101)):
        try:
            call()
            out.append("ran")
        except Exception as exc:
            out.append(type(exc).__name__)
    return out

def processes():
    return os.getpid(), sorted(int(p) for p in os.listdir("/proc") if p.isdigit())

def kit_parts():
    from bard_lab.planner import route_cost
    return route_cost([(102, "cw")], 101, "cw", [101, 102, 103])
'''

pytestmark = pytest.mark.usefixtures("worker_env")



@pytest.fixture()
def box():
    with Sandbox(PROBE, "probe.py", Limits(case_s=2.0)) as b:
        yield b


def call(box, fn, *args):
    result = box.call(fn, tuple(f"a{k}" for k in range(len(args))), args)
    return result


def test_the_worker_is_another_process_and_as_root_another_user(box):
    r = call(box, "whoami")
    uid, gid, groups, pid = (x["v"] if x["t"] == "int" else x for x in r.value["v"])
    assert pid != os.getpid() and r.status == "ok"
    if is_root():
        assert uid >= 65100 and uid != 0 and gid == 65534 and groups["v"] == []
    else:
        assert uid == os.getuid()


def test_resource_limits_and_an_empty_private_folder(box):
    values = [x["v"] for x in call(box, "limits").value["v"]]
    assert values[0] == 768 * 1024 * 1024 and values[1] == 64
    assert values[2] == 1024 * 1024 and values[4] == 60
    if is_root():
        assert values[3] == 32
    cwd, listing = (x for x in call(box, "folder").value["v"])
    assert listing["v"] == [] and cwd["v"] != os.getcwd()


@pytest.mark.skipif(not is_root(), reason="only root can hide files from the worker")
def test_the_worker_cannot_read_the_graders_files(box, tmp_path):
    secret = tmp_path / "bank-seed.txt"
    secret.write_text("s3cret")
    os.chmod(tmp_path, 0o700)
    r = call(box, "read", str(secret))
    assert r.status == "raised" and r.exc["type"] == "PermissionError"


@pytest.mark.skipif(not is_root(), reason="a PID namespace needs root")
def test_the_worker_sees_no_other_process(box):
    r = call(box, "processes")
    pid, pids = r.value["v"]
    assert pid["v"] == 1  # process 1 of its own PID namespace: the kernel ends the rest with it
    assert [x["v"] for x in pids["v"]] == [1]
    assert str(os.getpid()) not in str(r.value)


@pytest.mark.skipif(not is_root(), reason="a network namespace needs root")
def test_no_network_not_even_loopback(box):
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    try:
        r = call(box, "connect", server.getsockname()[1])
    finally:
        server.close()
    assert r.status == "raised" and r.exc["type"] in ("OSError", "ConnectionRefusedError",
                                                       "TimeoutError")


def test_output_is_captured_apart_from_the_channel(box):
    r = call(box, "talk")
    assert r.status == "ok" and r.value == {"t": "int", "v": 7}
    box.close()
    assert "to stdout" in box.output and "to stderr" in box.output and "raw fd 1" in box.output


def test_a_timeout_restarts_the_worker_and_leaves_nothing_running(box):
    r = call(box, "sleep_forever")
    assert r.status == "timeout" and 1.9 < r.seconds < 3
    assert call(box, "talk").status == "ok" and box.starts == 2
    uid = box.slot.uid
    box.close()
    if is_root():
        assert not [p for p in _proc_entries() if p[3] == uid]


def test_the_kits_reference_solutions_raise_in_the_worker(box):
    r = call(box, "planner_ref")
    assert r.status == "raised" and r.exc["type"] == "ReferenceSolutionBlocked"
    assert "switched off while grading" in r.exc["msg"]
    out = [x["v"] for x in call(box, "kit_ref").value["v"]]
    assert out == ["ReferenceSolutionBlocked"] * 3
    r = call(box, "kit_parts")
    assert r.status == "ok" and r.value["v"] == 1  # the rest of the kit still works


BURST = """
import os, time

def burst(n):
    started = 0
    for _ in range(n):
        try:
            if os.fork() == 0:
                while True:
                    time.sleep(0.05)
        except OSError:
            break
        started += 1
    return started
"""


@pytest.mark.skipif(not is_root(), reason="per-worker users need root")
def test_parallel_workers_have_their_own_users_so_a_fork_burst_starves_no_one():
    with Sandbox(BURST, "a.py") as a, Sandbox(BURST, "b.py") as b:
        assert a.slot.uid != b.slot.uid
        hog = a.call("burst", ("n",), (500,))
        assert hog.status == "ok" and hog.value["v"] < 40  # stopped by the process limit
        other = b.call("burst", ("n",), (5,))
        assert other.status == "ok" and other.value["v"] == 5
        uids = (a.slot.uid, b.slot.uid)
        running = [p for p in _proc_entries() if p[3] in uids]
        assert len(running) >= hog.value["v"] + 5  # the check below can see them
    assert not [p for p in _proc_entries() if p[3] in uids]


@pytest.mark.skipif(not is_root() or shutil.which("setpriv") is None,
                    reason="needs root to become an ordinary user")
def test_an_ordinary_user_can_grade_too_and_nothing_is_left_running():
    """Without root: same limits, same user; leftovers are found by session and parent."""
    from grading_support import FIXTURES, assert_gradescope

    import bard_lab
    from bard_lab.grading.sandbox import worker_python

    python = worker_python()
    work = Path(tempfile.mkdtemp(prefix="bard-unpriv-"))
    try:
        shutil.copytree(Path(bard_lab.__file__).parent, work / "kit" / "bard_lab",
                        ignore=shutil.ignore_patterns("__pycache__"))
        shutil.copy(FIXTURES / "hostile_fork.py", work / "fork.py")
        os.chmod(work, 0o777)
        for path in work.rglob("*"):
            os.chmod(path, 0o777 if path.is_dir() else 0o666)
        before = {p[0] for p in _proc_entries() if p[3] == 65534}
        done = subprocess.run(
            ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", python,
             "-m", "bard_lab.grading", "grade", str(work / "fork.py"), "--results",
             str(work / "results.json"), "--exercise", "plan_next", "--exercise",
             "ring_distance"],
            env={"PATH": "/usr/bin:/bin", "HOME": str(work), "PYTHONPATH": str(work / "kit"),
                 "BARD_LAB_WORKER_PYTHON": python},
            cwd=work, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        r = assert_gradescope(work / "results.json")
        ring = [t for t in r["tests"] if t["name"].startswith("ring_distance")]
        assert ring and sum(t["score"] for t in ring) == 20
        left = {p[0] for p in _proc_entries() if p[3] == 65534} - before
        assert not left
    finally:
        shutil.rmtree(work, ignore_errors=True)
