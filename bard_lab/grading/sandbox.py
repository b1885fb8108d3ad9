"""Start, feed, time and clean up the worker process that runs a student's code.

One :class:`Sandbox` holds one submission. It starts a worker (:mod:`bard_lab.grading.worker`)
lazily, keeps it for every case, and replaces it only after a timeout or a crash. The worker
talks over two private pipes (never stdout); its stdout and stderr go to a third pipe that is
drained, capped and kept only as text to show.

When the grader runs as root, each parallel worker runs as its own unprivileged uid (by
default 65100 + slot, an id with no account, group ``nogroup``), so per-user limits (process
count) never let one submission starve another, and every process a submission leaves
behind can be found and killed by uid. Without root the worker runs as the same user, with the
same limits, and its leftovers are found by session and parent.

Example:
    >>> with Sandbox("def f(x):\\n    return x + 1\\n", "sub.py") as box:  # doctest: +SKIP
    ...     box.call("f", ("x",), (41,)).value
    {'t': 'int', 'v': 42}
"""

from __future__ import annotations

import fcntl
import json
import os
import pickle
import pwd
import secrets
import selectors
import shutil
import signal
import struct
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import GraderError

WORKER_SOURCE = (Path(__file__).with_name("worker.py")).read_text(encoding="utf-8")
DEFAULT_WORKER_PYTHON = "/opt/bard-lab-worker/bin/python"
UID_BASE = 65100
NOGROUP_GID = 65534
MAX_FRAME = 8 * 1024 * 1024
_slot_lock = threading.Lock()


@dataclass(frozen=True)
class Limits:
    """Limits applied to every worker (seconds, MB, counts)."""

    case_s: float = 1.0
    load_s: float = 10.0
    cpu_s: int = 60
    as_mb: int = 768
    fsize_mb: int = 1
    nofile: int = 64
    nproc: int = 32
    output_chars: int = 4000
    max_timeouts: int = 3
    max_crashes: int = 5  # crashes and MemoryErrors in one exercise
    exercise_s: float = 20.0  # wall time for all of one exercise's cases
    shrink_s: float = 2.0  # wall time for shrinking one test group's failure


@dataclass
class CallResult:
    """What happened when the worker ran one call.

    ``status``: "ok" (returned ``value``, a typed description), "raised" (``exc``: type, mro,
    msg), "missing" (no such function), "timeout", "crash" (the worker died: ``detail``) or
    "unloadable" (the submission did not load: ``detail``).
    """

    status: str
    value: Any = None
    exc: dict | None = None
    mutated: list[str] = field(default_factory=list)
    seconds: float = 0.0
    detail: str = ""


def is_root() -> bool:
    return os.geteuid() == 0


def worker_python() -> str:
    """The interpreter the worker runs on.

    ``BARD_LAB_WORKER_PYTHON`` if set; else ``/opt/bard-lab-worker/bin/python`` (built by
    ``.ci/worker-env.sh``) if it exists; else, when not root, this interpreter. As root there
    must be an interpreter the unprivileged worker can run: a GraderError says how to build it.
    """
    chosen = os.environ.get("BARD_LAB_WORKER_PYTHON")
    if chosen:
        if not os.access(chosen, os.X_OK):
            raise GraderError(f"BARD_LAB_WORKER_PYTHON={chosen!r} is not an executable file")
        return chosen
    if os.access(DEFAULT_WORKER_PYTHON, os.X_OK):
        return DEFAULT_WORKER_PYTHON
    if not is_root():
        return sys.executable
    raise GraderError(
        "running as root, the grader needs an interpreter the unprivileged worker can run: "
        "build it with `sudo bash .ci/worker-env.sh` (it makes /opt/bard-lab-worker) or set "
        "BARD_LAB_WORKER_PYTHON"
    )


# ---- uid slots (root only) ------------------------------------------------------------------
class Slot:
    """An unprivileged uid reserved for one worker at a time, across processes (flock)."""

    def __init__(self) -> None:
        self.uid = os.getuid()
        self.gid = os.getgid()
        self._lock_fd: int | None = None
        if not is_root():
            return
        base = int(os.environ.get("BARD_LAB_WORKER_UID_BASE", UID_BASE))
        with _slot_lock:
            for uid in range(base, base + 512):
                try:
                    pwd.getpwuid(uid)
                    continue  # a real account: never borrow it
                except KeyError:
                    pass
                path = f"{tempfile.gettempdir()}/bard-lab-worker-{uid}.lock"
                fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError:
                    os.close(fd)
                    continue
                self.uid, self.gid, self._lock_fd = uid, NOGROUP_GID, fd
                kill_uid(uid)  # anything a crashed earlier run left behind
                return
        raise GraderError("no free worker uid slot (512 in use)")

    def release(self) -> None:
        if self._lock_fd is not None:
            kill_uid(self.uid)
            remove_files_of(self.uid)
            os.close(self._lock_fd)
            self._lock_fd = None


SHARED_TEMP = ("/tmp", "/var/tmp", "/dev/shm")


def remove_files_of(uid: int, folders: tuple[str, ...] = SHARED_TEMP) -> int:
    """Remove what ``uid`` (a worker's own uid) left in the shared temporary folders."""
    if uid == 0 or uid == os.getuid():
        raise GraderError(f"refusing to remove every file of uid {uid}")
    removed = 0
    for folder in folders:
        try:
            entries = list(os.scandir(folder))
        except OSError:
            continue
        for entry in entries:
            try:
                if entry.stat(follow_symlinks=False).st_uid != uid:
                    continue
                if entry.is_dir(follow_symlinks=False):
                    shutil.rmtree(entry.path, ignore_errors=True)
                else:
                    os.unlink(entry.path)
                removed += 1
            except OSError:
                pass
    return removed


def _proc_entries() -> list[tuple[int, int, int, int]]:
    """(pid, ppid, sid, real uid) of every live process (Linux /proc; zombies left out).

    The uid comes from ``status``: a process that changed its uid is not "dumpable", so its
    /proc folder belongs to root whatever its uid.
    """
    out = []
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat", "rb") as f:
                stat = f.read().decode(errors="replace")
            with open(f"/proc/{name}/status", "rb") as f:
                status = f.read().decode(errors="replace")
        except OSError:
            continue
        rest = stat.rsplit(")", 1)[-1].split()
        if rest[0] in ("Z", "X"):
            continue
        uid = -1
        for line in status.splitlines():
            if line.startswith("Uid:"):
                uid = int(line.split()[1])
                break
        out.append((int(name), int(rest[1]), int(rest[3]), uid))
    return out


def kill_uid(uid: int) -> int:
    """SIGKILL every process of ``uid`` until none is left; return how many were killed."""
    if uid == 0 or uid == os.getuid():
        raise GraderError(f"refusing to kill every process of uid {uid}")
    killed = 0
    for _ in range(100):
        pids = [pid for pid, _pp, _sid, u in _proc_entries() if u == uid]
        if not pids:
            return killed
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
                killed += 1
            except OSError:
                pass
        time.sleep(0.002)
    return killed


def _has_token(pid: int, token: bytes) -> bool:
    try:
        with open(f"/proc/{pid}/environ", "rb") as f:
            return token in f.read()
    except OSError:
        return False


def kill_tree(root_pid: int, token: str = "") -> None:
    """SIGKILL the worker and everything it started (cleanup without root).

    The family is every descendant of ``root_pid`` (by parent), every process of its session,
    and every process whose environment carries the worker's ``token`` (which also finds a
    double-forked daemon that init adopted). Members are stopped (SIGSTOP) while the family is
    still being found, so none can fork more, then all are killed.
    """
    mark = f"BARD_LAB_WORKER_TOKEN={token}".encode() if token else b""
    family = {root_pid}
    for _ in range(50):
        entries = _proc_entries()
        found = set(family)
        grew = True
        while grew:
            grew = False
            for pid, ppid, sid, _uid in entries:
                if pid not in found and (ppid in found or sid == root_pid
                                         or (mark and _has_token(pid, mark))):
                    found.add(pid)
                    grew = True
        alive = {pid for pid, *_ in entries}
        new = (found - family) & alive
        family = found & alive
        for pid in family:
            try:
                os.kill(pid, signal.SIGSTOP)
            except OSError:
                pass
        if not new:
            break
    for pid in family:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


def _count_my_processes() -> int:
    uid = os.getuid()
    return sum(1 for *_x, u in _proc_entries() if u == uid)


# ---- the sandbox ----------------------------------------------------------------------------
class Sandbox:
    """One submission's worker; ``call`` runs one function call in it with a time limit."""

    def __init__(self, source: str, filename: str, limits: Limits | None = None) -> None:
        self.source = source
        self.filename = filename
        self.limits = limits or Limits()
        self.python = worker_python()
        self.slot = Slot()
        self.output = ""  # what the submission printed (capped)
        self.output_dropped = 0
        self.load_error: str | None = None
        self.isolation: dict = {}  # what the worker achieved (network, pid_namespace, uid)
        self.starts = 0
        self._proc: Any = None
        self._call_id = 0
        self._cwd: str | None = None
        self._token = ""

    # -- lifetime --
    def __enter__(self) -> Sandbox:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the worker and everything it started; remove its working folder."""
        self._stop()
        self.slot.release()

    def _start(self) -> None:
        import subprocess

        self.starts += 1
        self._token = secrets.token_hex(12)
        self._cwd = tempfile.mkdtemp(prefix="bard-grade-")
        if is_root():
            os.chown(self._cwd, self.slot.uid, self.slot.gid)
        to_r, to_w = os.pipe()
        from_r, from_w = os.pipe()
        out_r, out_w = os.pipe()
        nproc = self.limits.nproc if is_root() else _count_my_processes() + 2 * self.limits.nproc
        config = {
            "uid": self.slot.uid, "gid": self.slot.gid, "cwd": self._cwd,
            "cpu_s": self.limits.cpu_s, "as_mb": self.limits.as_mb,
            "fsize_mb": self.limits.fsize_mb, "nofile": self.limits.nofile, "nproc": nproc,
        }
        env = {
            "PATH": "/usr/local/bin:/usr/bin:/bin", "HOME": self._cwd, "TMPDIR": self._cwd,
            "LANG": "C.UTF-8", "MPLBACKEND": "Agg", "MPLCONFIGDIR": self._cwd,
            "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
            "BARD_LAB_WORKER_TOKEN": self._token,
        }
        try:
            self._proc = subprocess.Popen(
                [self.python, "-I", "-c", WORKER_SOURCE, str(to_r), str(from_w),
                 json.dumps(config)],
                stdin=subprocess.DEVNULL, stdout=out_w, stderr=out_w, pass_fds=(to_r, from_w),
                cwd=self._cwd, env=env, start_new_session=True, close_fds=True,
            )
        finally:
            for fd in (to_r, from_w, out_w):
                os.close(fd)
        self._to, self._from, self._out = to_w, from_r, out_r
        os.set_blocking(self._to, False)
        os.set_blocking(self._out, False)
        self._buf = bytearray()
        self._sel = selectors.DefaultSelector()
        self._sel.register(self._from, selectors.EVENT_READ, "reply")
        self._sel.register(self._out, selectors.EVENT_READ, "output")
        self._send(pickle.dumps((self.source, self.filename)), time.monotonic() + 5)

    def _stop(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        if is_root():
            try:
                os.killpg(proc.pid, signal.SIGKILL)  # the worker and its process group
            except OSError:
                pass
        else:
            kill_tree(proc.pid, self._token)  # first: its children are still linked to it
        try:
            proc.wait(timeout=5)
        except Exception:  # pragma: no cover - a process that survives SIGKILL
            pass
        if is_root():
            kill_uid(self.slot.uid)  # anything else running as the worker's uid
        self._drain_output()
        self._sel.close()
        for fd in (self._to, self._from, self._out):
            try:
                os.close(fd)
            except OSError:
                pass
        if self._cwd:
            shutil.rmtree(self._cwd, ignore_errors=True)
            self._cwd = None

    # -- channel --
    def _send(self, payload: bytes, deadline: float) -> bool:
        data = memoryview(struct.pack(">I", len(payload)) + payload)
        while data:
            try:
                n = os.write(self._to, data)
                data = data[n:]
                continue
            except BlockingIOError:
                pass
            except OSError:
                return False
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            self._wait_any(min(left, 0.05))
        return True

    def _wait_any(self, timeout: float) -> None:
        for key, _ in self._sel.select(timeout):
            if key.data == "output":
                self._drain_output()

    def _drain_output(self) -> None:
        """Read what the worker printed (at most 1 MB a call, so a flood cannot stall us)."""
        for _ in range(16):
            try:
                chunk = os.read(self._out, 65536)
            except (BlockingIOError, OSError, ValueError):
                return
            if not chunk:
                try:
                    self._sel.unregister(self._out)
                except (KeyError, ValueError):
                    pass
                return
            room = self.limits.output_chars - len(self.output)
            text = chunk.decode("utf-8", errors="replace")
            self.output += text[: max(room, 0)]
            self.output_dropped += max(len(text) - max(room, 0), 0)

    def _receive(self, deadline: float) -> dict | str:
        """The next reply as a dict, or "timeout" / "crash" / "protocol"."""
        while True:
            if len(self._buf) >= 4:
                (size,) = struct.unpack(">I", self._buf[:4])
                if size > MAX_FRAME:
                    return "protocol"
                if len(self._buf) >= 4 + size:
                    payload = bytes(self._buf[4 : 4 + size])
                    del self._buf[: 4 + size]
                    try:
                        reply = json.loads(payload)
                    except ValueError:
                        return "protocol"
                    return reply if isinstance(reply, dict) else "protocol"
            left = deadline - time.monotonic()
            if left <= 0:
                return "timeout"
            for key, _ in self._sel.select(left):
                if key.data == "output":
                    self._drain_output()
                    continue
                try:
                    chunk = os.read(self._from, 1 << 20)
                except OSError:
                    chunk = b""
                if not chunk:
                    return "crash"
                self._buf += chunk

    def _exit_detail(self) -> str:
        proc = self._proc
        if proc is None:
            return "the worker stopped"
        try:
            code = proc.wait(timeout=0.5)
        except Exception:
            return "the worker stopped answering"
        if code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = str(-code)
            hint = {
                "SIGKILL": " (killed: memory or CPU limit?)",
                "SIGXCPU": " (CPU time limit)",
                "SIGXFSZ": " (file size limit)",
                "SIGSEGV": " (crashed)",
            }.get(str(name), "")
            return f"the worker process was ended by {name}{hint}"
        return f"the worker process exited with code {code} (os._exit or a crash?)"

    def ensure_started(self) -> str | None:
        """Start the worker if needed; return None, or why the submission cannot run."""
        if self.load_error is not None:
            return self.load_error
        if self._proc is not None:
            return None
        self._start()
        reply = self._receive(time.monotonic() + self.limits.load_s)
        if isinstance(reply, dict) and reply.get("loaded") is True:
            if isinstance(reply.get("isolation"), dict):
                self.isolation = {k: reply["isolation"].get(k)
                                  for k in ("network", "pid_namespace", "uid")}
            return None
        if isinstance(reply, dict):
            err = reply.get("error") or {}
            detail = f"{err.get('type', 'error')}: {err.get('msg', '')}".strip()
            trace = str(reply.get("trace", ""))
            self.load_error = f"your code failed while loading: {detail}\n{trace}".rstrip()
        elif reply == "timeout":
            self.load_error = (
                f"your code did not finish loading within {self.limits.load_s:g} s "
                "(an endless loop, or a long computation at the top level?)"
            )
        else:
            self.load_error = f"your code stopped the grader's worker while loading: " \
                f"{self._exit_detail()}"
        self._stop()
        return self.load_error

    def call(self, fn_name: str, param_names: tuple[str, ...], args: tuple) -> CallResult:
        """Run ``fn_name(*args)`` in the worker; never raises for anything the code does."""
        problem = self.ensure_started()
        if problem is not None:
            return CallResult("unloadable", detail=problem)
        self._call_id += 1
        call_id = self._call_id
        payload = pickle.dumps((call_id, fn_name, tuple(param_names), tuple(args)))
        start = time.monotonic()
        deadline = start + self.limits.case_s
        if not self._send(payload, deadline):
            self._stop()
            return CallResult("timeout", seconds=time.monotonic() - start)
        reply = self._receive(deadline)
        seconds = time.monotonic() - start
        if reply == "timeout":
            self._stop()
            return CallResult("timeout", seconds=seconds)
        if reply in ("crash", "protocol") or reply.get("id") != call_id:
            detail = (
                self._exit_detail() if reply == "crash"
                else "the worker sent something that is not an answer"
            )
            self._stop()
            return CallResult("crash", seconds=seconds, detail=detail)
        mutated = [str(x) for x in reply.get("mutated") or [] if isinstance(x, str)]
        if reply.get("missing"):
            found = reply.get("found")
            detail = f"it is a {found}, not a function" if found else "it is not defined"
            return CallResult("missing", seconds=seconds, detail=detail)
        if reply.get("ok") is True:
            return CallResult("ok", value=reply.get("value"), mutated=mutated, seconds=seconds)
        exc = reply.get("exc") if isinstance(reply.get("exc"), dict) else {}
        return CallResult("raised", exc=exc, mutated=mutated, seconds=seconds)
