"""A robot is never left driving: every exit path sends the stop command, on both backends.

Paths: leaving a ``with`` block by an exception, an uncaught exception in a script, Ctrl-C in a
script (a real SIGINT to a subprocess), garbage collection, interpreter exit, SIGTERM, and in a
real Jupyter kernel (jupyter_client) a cell that fails and a cell that is interrupted.

How "stop was sent" is seen: for the serial backend, the virtual Khepera (in this process)
records every command line, and the client's last ``D`` must be ``D,0,0`` (the server stops a
robot whose client vanishes on its own, so only the recorded command proves the client did it).
For the simulator, a spy on ``SimRobot._set_speed`` prints every speed set.
"""

from __future__ import annotations

import gc
import signal
import subprocess
import sys
import textwrap
import time

import pytest

import bard_lab
from bard_lab.sim.robot import SimRobot
from bard_lab.sim.server import KheperaEngine, TcpServer, start_in_thread


class RecordingServer:
    """A virtual Khepera on TCP whose engine records every command line."""

    def __init__(self) -> None:
        self.server = TcpServer(KheperaEngine.create(seed=0, noise=False), port=0, baud=0)
        self.lines: list[str] = []
        handle = self.server.engine.handle

        def recording(line: bytes) -> bytes:
            self.lines.append(line.decode("latin-1"))
            return handle(line)

        self.server.engine.handle = recording  # type: ignore[method-assign]
        self.thread = start_in_thread(self.server)
        self.url = self.server.connect_string

    def speeds_sent(self) -> list[str]:
        return [ln for ln in self.lines if ln.startswith("D,")]

    def wait_for_client_to_leave(self, timeout_s: float = 5.0) -> None:
        end = time.monotonic() + timeout_s
        while self.server.client is not None and time.monotonic() < end:
            time.sleep(0.01)

    def close(self) -> None:
        self.server.close()
        self.thread.join(2)


@pytest.fixture
def khepera():
    rec = RecordingServer()
    yield rec
    rec.close()


SCRIPT = textwrap.dedent("""
    import sys, time
    import bard_lab
    backend, mode = sys.argv[1], sys.argv[2]
    if backend == "sim":
        from bard_lab.sim.robot import SimRobot
        original = SimRobot._set_speed
        def spy(self, left, right):
            original(self, left, right)
            print(f"SET {left} {right}", flush=True)
        SimRobot._set_speed = spy
        robot = bard_lab.connect("sim", seed=0, baud=0)
    else:
        robot = bard_lab.connect(sys.argv[3])
    robot.set_speed(5, 5)
    print("READY", flush=True)
    if mode == "raise":
        raise RuntimeError("student bug")
    if mode == "wait":
        while True:  # a student's loop, at about the real robot's pace
            robot.proximity()
            robot.sleep(0.01)
            time.sleep(0.01)
    # mode "exit": the script just ends with the robot still open and driving
""")


def _run_script(backend: str, mode: str, url: str = "", sig: int | None = None):
    args = [sys.executable, "-c", SCRIPT, backend, mode] + ([url] if url else [])
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    before = ""
    try:
        line = proc.stdout.readline()
        while line.startswith("SET"):
            before += line
            line = proc.stdout.readline()
        assert line == "READY\n", proc.stderr.read()
        if sig is not None:
            time.sleep(0.2)  # let it get into its loop
            proc.send_signal(sig)
        proc.wait(timeout=30)
        # (communicate() would skip what readline() has already buffered)
        out, err = before + proc.stdout.read(), proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, out, err


# (mode, signal, expected exit code)
PATHS = [
    ("exit", None, 0),
    ("raise", None, 1),
    ("wait", signal.SIGINT, -signal.SIGINT),  # Ctrl-C: Python dies of the SIGINT it re-raises
    ("wait", signal.SIGTERM, 128 + signal.SIGTERM),
]
PATH_IDS = ["interpreter-exit", "uncaught-exception", "ctrl-c", "sigterm"]


@pytest.mark.parametrize("mode,sig,code", PATHS, ids=PATH_IDS)
def test_script_exit_paths_stop_the_simulated_robot(mode, sig, code):
    returncode, out, err = _run_script("sim", mode, sig=sig)
    assert returncode == code, err
    sets = [ln for ln in out.splitlines() if ln.startswith("SET")]
    assert sets[0] == "SET 5 5" and sets[-1] == "SET 0 0", out


@pytest.mark.parametrize("mode,sig,code", PATHS, ids=PATH_IDS)
def test_script_exit_paths_stop_the_serial_robot(khepera, mode, sig, code):
    returncode, out, err = _run_script("serial", mode, khepera.url, sig=sig)
    assert returncode == code, err
    khepera.wait_for_client_to_leave()
    sent = khepera.speeds_sent()
    assert sent[0] == "D,5,5" and sent[-1] == "D,0,0", sent


# ---- in this process: with-block exception and garbage collection --------------------------
def test_exception_in_with_block_stops_both(khepera):
    with pytest.raises(RuntimeError):
        with bard_lab.connect("sim", seed=0, baud=0) as sim, bard_lab.connect(khepera.url) as k:
            sim.set_speed(5, 5)
            k.set_speed(5, 5)
            raise RuntimeError("student bug")
    assert sim.closed and k.closed
    sim.body.step(1)
    assert sim.body.wheel_speeds_units() == (0, 0)
    assert khepera.speeds_sent()[-1] == "D,0,0"


def test_garbage_collection_stops_both(khepera):
    sim = SimRobot(seed=0, baud=0)
    body = sim.body
    sim.set_speed(5, 5)
    k = bard_lab.connect(khepera.url)
    k.set_speed(7, 7)
    del sim, k
    gc.collect()
    body.step(1)
    assert body.wheel_speeds_units() == (0, 0)
    assert khepera.speeds_sent() == ["D,7,7", "D,0,0"]
    khepera.wait_for_client_to_leave()
    assert khepera.server.client is None  # and the port was released


# ---- a real Jupyter kernel -----------------------------------------------------------------
def _execute(kc, code: str, timeout_s: float = 30.0) -> tuple[str, dict]:
    """Run a cell; return (stdout text, the execute_reply content). ``stop_on_error=False``:
    a failing cell must not make the kernel abort the next cells sent (it does that for a
    moment after an error otherwise)."""
    msg_id = kc.execute(code, stop_on_error=False)
    out = []
    end = time.monotonic() + timeout_s
    while True:
        msg = kc.get_iopub_msg(timeout=max(0.1, end - time.monotonic()))
        if msg["parent_header"].get("msg_id") != msg_id:
            continue
        if msg["msg_type"] == "stream" and msg["content"]["name"] == "stdout":
            out.append(msg["content"]["text"])
        if msg["msg_type"] == "status" and msg["content"]["execution_state"] == "idle":
            break
    reply = kc.get_shell_msg(timeout=timeout_s)
    while reply["parent_header"].get("msg_id") != msg_id:
        reply = kc.get_shell_msg(timeout=timeout_s)
    return "".join(out), reply["content"]


def test_jupyter_failing_and_interrupted_cells_stop_every_open_robot(khepera):
    jupyter_client = pytest.importorskip("jupyter_client")
    km = jupyter_client.KernelManager(kernel_name="python3")
    km.start_kernel(extra_arguments=["--HistoryManager.enabled=False"])
    kc = km.client()
    kc.start_channels()
    try:
        kc.wait_for_ready(timeout=60)
        out, reply = _execute(kc, (
            "import sys, time, bard_lab\n"
            "sim = bard_lab.connect('sim', seed=0, baud=0)\n"
            f"k = bard_lab.connect({khepera.url!r})\n"
            "print(sys.executable)\n"
        ))
        assert reply["status"] == "ok", reply

        # a cell that fails while both robots drive
        _, reply = _execute(kc, "sim.set_speed(5, 5)\nk.set_speed(5, 5)\n1 / 0\n")
        assert reply["status"] == "error" and reply["ename"] == "ZeroDivisionError"
        out, reply = _execute(kc, "sim.sleep(0.1)\nprint(sim.wheel_speeds(), sim.closed)\n")
        assert reply["status"] == "ok", reply
        assert out.strip() == "(0, 0) False"  # stopped, still open for the next cell
        assert khepera.speeds_sent() == ["D,5,5", "D,0,0"]

        # a cell that is interrupted (the kernel's Ctrl-C) while both robots drive
        msg_id = kc.execute(
            "sim.set_speed(6, 6)\nk.set_speed(6, 6)\nprint('looping', flush=True)\n"
            "while True:\n    time.sleep(0.01)\n", stop_on_error=False,
        )
        end = time.monotonic() + 30
        while khepera.speeds_sent()[-1] != "D,6,6" and time.monotonic() < end:
            time.sleep(0.02)
        time.sleep(0.2)
        km.interrupt_kernel()
        reply = kc.get_shell_msg(timeout=30)
        while reply["parent_header"].get("msg_id") != msg_id:
            reply = kc.get_shell_msg(timeout=30)
        assert reply["content"]["status"] == "error"
        assert reply["content"]["ename"] == "KeyboardInterrupt"
        out, reply = _execute(kc, "sim.sleep(0.1)\nprint(sim.wheel_speeds())\n")
        assert reply["status"] == "ok", reply
        assert out.strip() == "(0, 0)"
        assert khepera.speeds_sent()[-2:] == ["D,6,6", "D,0,0"]

        # a cell that succeeds leaves the robots alone (the hook acts on failures only)
        _execute(kc, "k.set_speed(2, 2)\n")
        time.sleep(0.1)
        assert khepera.speeds_sent()[-1] == "D,2,2"
        _execute(kc, "k.close(); sim.close()\n")
    finally:
        kc.stop_channels()
        km.shutdown_kernel(now=True)
