"""The sandboxed worker: the only process that ever runs a student's code.

The grading process starts this file's source with ``python -I -c SOURCE RFD WFD CONFIG``
(see :mod:`bard_lab.grading.sandbox`), so the worker needs nothing from the grader's files and
uses only the standard library. It then:

1. locks itself down: no network (a new network namespace, when root), resource limits (CPU
   time, address space, file size, open files, processes, no core files), the empty working
   folder, and (when started as root) an unprivileged uid/gid with no supplementary groups;
2. guards the kit's reference solutions (an import hook replaces them, and anything bound to
   them, with wrappers): while an exercise's calls run, its own reference solutions raise, so
   a submission that calls them scores 0; another exercise's stay usable as building blocks;
3. receives the submission's source over the private channel (pipe ``RFD``), runs it, and
   then answers call requests one at a time on pipe ``WFD``.

Requests arrive pickled (the grader is trusted); replies go back as plain JSON (the grader
never unpickles anything from here). A reply says what the function returned (as a typed
description), or what it raised, and which arguments it changed. The expected answers are
never sent here: the grading process alone decides pass or fail.

Example (what the grading process does; not run by students)::

    python -I -c "$(cat worker.py)" 5 6 '{"uid": 65100, "gid": 65534, "as_mb": 1024}'
"""

from __future__ import annotations  # the hints are never evaluated: any worker Python works

import ctypes
import json
import os
import pickle
import resource
import signal
import struct
import sys
import traceback
from collections.abc import Callable
from typing import Any

MAX_ITEMS = 20000  # elements described in one reply at most
MAX_TEXT = 2000  # characters kept of a string or a message
REFERENCES = {
    "bard_lab.planner": ("plan_next", "plan_route", "plan_optimal"),
    "bard_lab.topomap": ("ring_distance", "Topomap.distance"),
    "bard_lab.detect": ("detect_openings", "OpeningDetector"),
}
CLONE_NEWNET = 0x40000000
CLONE_NEWNS = 0x00020000
CLONE_NEWPID = 0x20000000
MS_NOSUID, MS_NODEV, MS_NOEXEC, MS_REC, MS_PRIVATE = 2, 4, 8, 16384, 1 << 18


class ReferenceSolutionBlocked(RuntimeError):
    """Raised by the kit's reference solutions while a submission is being graded."""


# Which reference solutions are switched off while an exercise's calls run. A reference of
# another exercise stays usable as a building block (notebook 5's plan_next may use the kit's
# ring_distance); while the submission loads, or for any other call, all are off.
PLANNER = frozenset({"bard_lab.planner.plan_next", "bard_lab.planner.plan_route",
                     "bard_lab.planner.plan_optimal"})
BLOCKS = {
    "ring_distance": frozenset({"bard_lab.topomap.ring_distance",
                                "bard_lab.topomap.Topomap.distance"}),
    "plan_next": PLANNER,
    "plan_route": PLANNER,
    "detect_openings": frozenset({"bard_lab.detect.detect_openings",
                                  "bard_lab.detect.OpeningDetector"}),
}
ALL_BLOCKED = frozenset().union(*BLOCKS.values())
_BLOCKED_NOW = [ALL_BLOCKED]


def _guarded(original: Any, qualname: str) -> Any:
    """``original`` that raises ReferenceSolutionBlocked while ``qualname`` is switched off."""
    def check() -> None:
        if qualname in _BLOCKED_NOW[0]:
            raise ReferenceSolutionBlocked(
                f"{qualname} is one of the kit's reference solutions: it is switched off "
                "while grading this exercise. Write your own.")

    if isinstance(original, type):
        class Guarded(original):
            def __init__(self, *args: Any, **kwargs: Any) -> None:
                check()
                super().__init__(*args, **kwargs)

        for attr in ("__name__", "__qualname__", "__module__", "__doc__"):
            setattr(Guarded, attr, getattr(original, attr, None))
        return Guarded

    def guarded(*args: Any, **kwargs: Any) -> Any:
        check()
        return original(*args, **kwargs)

    guarded.__name__ = getattr(original, "__name__", qualname)
    guarded.__qualname__ = getattr(original, "__qualname__", qualname)
    guarded.__doc__ = getattr(original, "__doc__", None)
    return guarded


_ORIGINALS: dict[int, Any] = {}  # id(original object) -> guarded replacement
# what lock_down achieved
ISOLATION: dict[str, Any] = {"network": False, "pid_namespace": False, "uid": None}


def _block_module(module: Any, names: tuple[str, ...]) -> None:
    for name in names:
        owner, _, attr = name.rpartition(".")
        target = getattr(module, owner) if owner else module
        value = getattr(target, attr, None)
        if value is not None:
            _replace(target, attr, value, f"{module.__name__}.{name}")


def _replace(target: Any, attr: str, value: Any, qualname: str) -> None:
    repl = _ORIGINALS.get(id(value))
    if repl is None:
        repl = _guarded(value, qualname)
        _ORIGINALS[id(value)] = repl
        _ORIGINALS[id(repl)] = repl
    setattr(target, attr, repl)


def _rebind_everywhere() -> None:
    """Replace references to an original reference object held by any loaded kit module."""
    for name, module in list(sys.modules.items()):
        if not (name == "bard_lab" or name.startswith("bard_lab.")) or module is None:
            continue
        for attr, value in list(vars(module).items()):
            repl = _ORIGINALS.get(id(value))
            if repl is not None and repl is not value:
                setattr(module, attr, repl)


def install_reference_blocker() -> None:
    """Make every later import of a reference module come back with its solutions blocked."""
    import importlib.abc
    import importlib.machinery

    class Blocker(importlib.abc.MetaPathFinder):
        def find_spec(self, name: str, path: Any, target: Any = None) -> Any:
            if not (name == "bard_lab" or name.startswith("bard_lab.")):
                return None
            spec = importlib.machinery.PathFinder.find_spec(name, path)
            if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
                return spec
            original = spec.loader.exec_module

            def exec_module(module: Any, _original: Callable[[Any], None] = original,
                            _name: str = name) -> None:
                _original(module)
                if _name in REFERENCES:
                    _block_module(module, REFERENCES[_name])
                _rebind_everywhere()

            spec.loader.exec_module = exec_module
            return spec

    sys.meta_path.insert(0, Blocker())


# ---- sandboxing --------------------------------------------------------------------------
def _relay(child: int) -> None:
    """The outer half after the PID-namespace fork: wait, then end exactly as the child did."""
    os.closerange(3, 65536)  # the channel is the child's alone (its EOF must reach the grader)
    while True:
        try:
            _, status = os.waitpid(child, 0)
            break
        except InterruptedError:
            continue
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        signal.signal(sig, signal.SIG_DFL)
        os.kill(os.getpid(), sig)
    os._exit(os.WEXITSTATUS(status) if os.WIFEXITED(status) else 1)


def isolate(config: dict[str, Any]) -> None:
    """As root: no network, and its own PID namespace with its own /proc (best effort).

    In the new PID namespace the worker is process 1: it sees no other process (not the
    grader's command line either), and when it ends the kernel ends everything it started.
    Containers may refuse namespaces; grading then goes on without them.
    """
    try:
        libc = ctypes.CDLL(None, use_errno=True)
    except OSError:
        return
    if config.get("no_network", True):
        ISOLATION["network"] = libc.unshare(CLONE_NEWNET) == 0
    if not config.get("pid_namespace", True) or libc.unshare(CLONE_NEWPID | CLONE_NEWNS):
        return
    child = os.fork()
    if child:
        _relay(child)
    libc.mount(b"none", b"/", None, MS_REC | MS_PRIVATE, None)
    own_proc = libc.mount(b"proc", b"/proc", b"proc", MS_NOSUID | MS_NODEV | MS_NOEXEC, None)
    ISOLATION["pid_namespace"] = own_proc == 0


def lock_down(config: dict[str, Any]) -> None:
    """Apply the limits and drop privileges; raise if the drop did not happen."""
    root = os.geteuid() == 0
    if root:
        isolate(config)
    mb = 1024 * 1024
    limits = [
        (resource.RLIMIT_CORE, 0),
        (resource.RLIMIT_CPU, int(config.get("cpu_s", 60))),
        (resource.RLIMIT_AS, int(config.get("as_mb", 1024)) * mb),
        (resource.RLIMIT_FSIZE, int(config.get("fsize_mb", 1)) * mb),
        (resource.RLIMIT_NOFILE, int(config.get("nofile", 64))),
    ]
    if config.get("nproc"):
        limits.append((resource.RLIMIT_NPROC, int(config["nproc"])))
    for which, value in limits:
        soft, hard = resource.getrlimit(which)
        if hard != resource.RLIM_INFINITY and not root:
            value = min(value, hard)
        hard_value = value + 1 if which == resource.RLIMIT_CPU else value
        resource.setrlimit(which, (value, hard_value))
    os.chdir(config["cwd"])
    if root:
        uid, gid = int(config["uid"]), int(config["gid"])
        os.setgroups([])
        os.setgid(gid)
        os.setuid(uid)
        if os.getuid() == 0 or os.geteuid() == 0:
            raise SystemExit("worker still root after setuid")
    ISOLATION["uid"] = os.getuid()
    os.umask(0o077)


# ---- the channel --------------------------------------------------------------------------
def read_frame(fd: int) -> bytes | None:
    """One length-prefixed frame from ``fd``; None at the end of the stream."""
    head = _read_exact(fd, 4)
    if head is None:
        return None
    (size,) = struct.unpack(">I", head)
    return _read_exact(fd, size)


def _read_exact(fd: int, n: int) -> bytes | None:
    chunks, got = [], 0
    while got < n:
        chunk = os.read(fd, n - got)
        if not chunk:
            return None
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def write_frame(fd: int, payload: bytes) -> None:
    """Send ``payload`` on ``fd`` as one frame (a 4-byte big-endian length, then the bytes)."""
    data = struct.pack(">I", len(payload)) + payload
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


# ---- describing values (worker -> grader, as JSON) ----------------------------------------
def describe(value: Any, budget: list[int] | None = None) -> dict[str, Any]:
    """A JSON-able, typed description of ``value`` (bounded in size and depth).

    Example:
        >>> describe([1, 2.5])
        {'t': 'list', 'v': [{'t': 'int', 'v': 1}, {'t': 'float', 'v': '2.5'}]}
    """
    if budget is None:
        budget = [MAX_ITEMS]
    budget[0] -= 1
    if budget[0] < 0:
        return {"t": "toolarge"}
    kind = type(value)
    module = getattr(kind, "__module__", "")
    if value is None:
        return {"t": "none"}
    if kind is bool:
        return {"t": "bool", "v": value}
    if kind is int:
        if abs(value) > 10**18:
            return {"t": "int", "v": str(value), "big": True}
        return {"t": "int", "v": value}
    if kind is float:
        return {"t": "float", "v": repr(value)}
    if kind is str:
        return {"t": "str", "v": value[:MAX_TEXT], "cut": len(value) > MAX_TEXT}
    if module == "numpy":
        return _describe_numpy(value, budget)
    if kind in (list, tuple):
        return {"t": kind.__name__, "v": [describe(x, budget) for x in value[:MAX_ITEMS]]}
    if isinstance(value, dict):
        items = list(value.items())[:MAX_ITEMS]
        return {
            "t": "dict",
            "type": kind.__name__,
            "v": [[describe(k, budget), describe(v, budget)] for k, v in items],
        }
    if isinstance(value, bool):
        return {"t": "bool", "v": bool(value), "type": kind.__name__}
    if isinstance(value, int):
        return {"t": "int", "v": int(value), "type": kind.__name__}
    if isinstance(value, str):
        text = str.__str__(value)
        return {"t": "str", "v": text[:MAX_TEXT], "type": kind.__name__}
    if isinstance(value, (list, tuple)):
        t = "list" if isinstance(value, list) else "tuple"
        items = list(value)[:MAX_ITEMS]
        return {"t": t, "type": kind.__name__, "v": [describe(x, budget) for x in items]}
    try:
        text = object.__repr__(value)
    except Exception:
        text = "?"
    return {"t": "other", "type": f"{module}.{kind.__qualname__}", "repr": text[:200]}


def _describe_numpy(value: Any, budget: list[int]) -> dict[str, Any]:
    kind = type(value)
    name = kind.__name__
    if name == "ndarray":
        dtype = str(value.dtype)
        if value.ndim != 1 or value.size > MAX_ITEMS:
            return {"t": "ndarray", "dtype": dtype, "shape": list(value.shape), "v": None}
        return {
            "t": "ndarray",
            "dtype": dtype,
            "shape": list(value.shape),
            "v": [describe(x, budget) for x in value.tolist()],
        }
    if name in ("bool", "bool_"):
        return {"t": "bool", "v": bool(value), "type": f"numpy.{name}"}
    if "int" in name:
        return {"t": "int", "v": int(value), "type": f"numpy.{name}"}
    if "float" in name:
        return {"t": "float", "v": repr(float(value)), "type": f"numpy.{name}"}
    if name == "str_":
        return {"t": "str", "v": str(value)[:MAX_TEXT], "type": "numpy.str_"}
    return {"t": "other", "type": f"numpy.{name}", "repr": repr(value)[:200]}


def same(a: Any, b: Any) -> bool:
    """Deep equality that also compares numpy arrays and refuses to be fooled by types.

    Example:
        >>> same([1, {"a": 2}], [1, {"a": 2}]), same([1], [True]), same(float("nan"), float("nan"))
        (True, False, True)
    """
    if type(a) is not type(b):
        return False
    if type(a).__name__ == "ndarray":
        return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()
    if isinstance(a, dict):
        if len(a) != len(b) or list(a.keys()) != list(b.keys()):
            return False
        return all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and a != a:
        return b != b  # nan is unchanged when it is still nan
    try:
        return bool(a == b)
    except Exception:
        return False


def _exception_info(exc: BaseException) -> dict[str, Any]:
    names = [c.__name__ for c in type(exc).__mro__]
    try:
        text = str(exc)
    except Exception:
        text = "(message could not be shown)"
    return {"type": type(exc).__name__, "mro": names, "msg": text[:MAX_TEXT]}


# ---- main loop ----------------------------------------------------------------------------
def serve(rfd: int, wfd: int) -> None:
    """Load the submission sent on ``rfd``, then answer call requests until the pipe closes."""
    namespace: dict[str, Any] = {"__name__": "submission", "__builtins__": __builtins__}
    frame = read_frame(rfd)
    if frame is None:
        return
    source, filename = pickle.loads(frame)
    try:
        code = compile(source, filename, "exec")
        exec(code, namespace)
        reply: dict[str, Any] = {"loaded": True, "isolation": ISOLATION}
    except BaseException as exc:  # a submission may raise anything, SystemExit included
        lines = traceback.format_exception(type(exc), exc, exc.__traceback__)
        # keep the frames of the submission only, not the worker's own (<string>)
        text = "".join(x for x in lines if 'File "<string>"' not in x)
        reply = {"loaded": False, "error": _exception_info(exc), "trace": text[-MAX_TEXT:]}
    write_frame(wfd, json.dumps(reply).encode())
    if not reply["loaded"]:
        return
    while True:
        frame = read_frame(rfd)
        if frame is None:
            return
        call_id, fn_name, param_names = pickle.loads(frame)[:3]
        args = pickle.loads(frame)[3]
        snapshot = pickle.loads(frame)[3]
        reply = {"id": call_id}
        fn = namespace.get(fn_name)
        _BLOCKED_NOW[0] = BLOCKS.get(fn_name, ALL_BLOCKED)
        if not callable(fn):
            reply["missing"] = True
            reply["found"] = None if fn is None else type(fn).__name__
        else:
            try:
                value = fn(*args)
                reply["ok"] = True
                reply["value"] = describe(value)
            except BaseException as exc:
                reply["ok"] = False
                reply["exc"] = _exception_info(exc)
            try:
                reply["mutated"] = [
                    name for name, a, b in zip(param_names, args, snapshot, strict=True)
                    if not same(a, b)
                ]
            except BaseException:
                reply["mutated"] = list(param_names)
        _BLOCKED_NOW[0] = ALL_BLOCKED
        try:
            payload = json.dumps(reply).encode()
        except BaseException:
            payload = json.dumps({"id": call_id, "ok": True, "value": {"t": "toolarge"}}).encode()
        write_frame(wfd, payload)


def main(argv: list[str]) -> None:
    """``argv``: [program, read fd, write fd, JSON config]; lock down, then serve."""
    rfd, wfd = int(argv[1]), int(argv[2])
    config = json.loads(argv[3])
    lock_down(config)
    sys.argv = ["submission"]
    sys.path[:] = [p for p in sys.path if p]  # never the working folder
    install_reference_blocker()
    sys.stdin = open(os.devnull)  # noqa: SIM115
    for stream in (sys.stdout, sys.stderr):  # a killed worker still shows what it printed
        stream.reconfigure(line_buffering=True, write_through=True)
    serve(rfd, wfd)


if __name__ == "__main__":
    main(sys.argv)
