"""Recording from a serial robot: the virtual Khepera (bard_lab/sim/server.py) on a local TCP
port, driven by the Recorder and by `bard-lab record` in a child process that is interrupted
(SIGINT) or loses its robot (the server goes away) part way."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

import bard_lab
from bard_lab.sim.server import KheperaEngine, TcpServer, start_in_thread
from bard_lab.traces import AMBIENT_COLUMNS, BASE_COLUMNS, TRUTH_COLUMNS, Recorder, load_trace

pytestmark = pytest.mark.skipif(os.name != "posix", reason="SIGINT to a child: POSIX only")


class CommandLog:
    """What the virtual Khepera received, in order: ("cmd", line) and ("disconnect", None)."""

    def __init__(self, engine: KheperaEngine) -> None:
        self.events: list[tuple[str, bytes | None]] = []
        self._lock = threading.Lock()
        handle, disconnect = engine.handle, engine.disconnect

        def logged_handle(line: bytes) -> bytes:
            with self._lock:
                self.events.append(("cmd", bytes(line)))
            return handle(line)

        def logged_disconnect() -> None:
            with self._lock:
                self.events.append(("disconnect", None))
            disconnect()

        engine.handle = logged_handle  # type: ignore[method-assign]
        engine.disconnect = logged_disconnect  # type: ignore[method-assign]

    def speeds(self) -> list[bytes]:
        with self._lock:
            return [line for kind, line in self.events if kind == "cmd" and line.startswith(b"D")]


@pytest.fixture
def server() -> Iterator[tuple[TcpServer, CommandLog]]:
    srv = TcpServer(KheperaEngine.create(seed=1, noise=False), port=0, baud=0)
    log = CommandLog(srv.engine)
    thread = start_in_thread(srv)
    try:
        yield srv, log
    finally:
        if not srv.engine.robot.closed:  # a test may have closed it (TcpServer.close() twice
            srv.close()                  # raises RobotClosedError)
        thread.join(5)


def _data_lines(path: Path) -> list[str]:
    """The complete sample rows of a trace file, read as plain text."""
    text = path.read_text(encoding="utf-8")
    lines = text.split("\n")
    complete = lines[:-1]  # the piece after the last newline is not a whole line
    header = next(i for i, ln in enumerate(complete) if not ln.startswith("#"))
    return [ln for ln in complete[header + 1:] if not ln.startswith("#")]


def _wait_rows(path: Path, rows: int, proc: subprocess.Popen, timeout_s: float = 30) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"record ended early: {proc.communicate()[1].decode()}")
        if path.exists() and "\nt_s," in path.read_text() and len(_data_lines(path)) >= rows:
            return
        time.sleep(0.05)
    raise AssertionError(f"no {rows} rows in {path} after {timeout_s} s")


def _record(port: str, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "bard_lab.cli", "record", "--robot", port, "--behavior",
         "manual", "--speed", "4", "4", "--period", "0.02", "--seconds", "600", "--quiet",
         *extra, "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE)


# ---- the same format as the simulator's, without truth ----------------------------------------
def test_recorder_on_the_virtual_khepera_writes_the_sim_format_without_truth(server,
                                                                             tmp_path) -> None:
    srv, _ = server
    path = tmp_path / "serial.csv"
    with bard_lab.connect(srv.connect_string) as robot:
        with Recorder(robot, path, ambient=True) as rec:
            rec.robot.set_speed(3, 3)
            for _ in range(6):
                rec.robot.proximity()
                rec.robot.sleep(0.02)
    trace = load_trace(path)
    assert len(trace) == 6 and trace.complete and not trace.has_truth and trace.has_ambient
    # the columns are the simulator's, in the same order, minus the truth columns
    with bard_lab.connect("sim", seed=0) as sim, Recorder(sim, tmp_path / "sim.csv",
                                                          ambient=True) as rec:
        rec.robot.proximity()
    sim_trace = load_trace(tmp_path / "sim.csv")
    assert sim_trace.column_order[-len(TRUTH_COLUMNS):] == TRUTH_COLUMNS
    assert trace.column_order == sim_trace.column_order[:-len(TRUTH_COLUMNS)]
    assert trace.column_order == (*BASE_COLUMNS[:9], *AMBIENT_COLUMNS, *BASE_COLUMNS[9:])
    # metadata: the robot's name and versions, its port and baud, no world or seed
    meta = trace.meta
    assert meta["robot"] == ("virtual Khepera (simulator over the serial protocol), "
                             "BIOS 0.00, protocol 5.01")
    assert meta["port"] == srv.connect_string and meta["baud"] == 9600
    assert meta["world"] is None and meta.get("seed") is None
    assert meta["backend"] == "KRobot" and "calibration" in meta
    assert set(meta["versions"]) >= {"python", "bard_lab", "numpy", "pyserial"}
    assert set(meta["units"]) == set(trace.column_order)
    assert (trace.ambient > 0).all() and (trace.commanded[1:] == 3).all()


def test_record_command_keeps_the_baud_and_calibration_given(server, tmp_path) -> None:
    srv, _ = server
    out = tmp_path / "baud.csv"
    cal = tmp_path / "cal.json"
    cal.write_text('{"sensor": 5, "gap_mm": [5, 10, 20], "counts": [1000, 640, 180]}')
    done = subprocess.run(
        [sys.executable, "-m", "bard_lab.cli", "record", "--robot", srv.connect_string,
         "--behavior", "manual", "--seconds", "0.3", "--baud", "38400", "--quiet",
         "--calibration", str(cal), "--out", str(out)], capture_output=True, timeout=60)
    assert done.returncode == 0, done.stderr.decode()
    trace = load_trace(out)
    assert trace.meta["baud"] == 38400 and "--baud 38400" in trace.meta["command"]
    assert trace.meta["calibration"] == {"sensor": 5, "gap_mm": [5, 10, 20],
                                         "counts": [1000, 640, 180]}
    assert trace.meta["behavior"] == "manual" and not trace.has_truth


# ---- cut short --------------------------------------------------------------------------------
@pytest.mark.parametrize(("signum", "status", "message"), [
    (signal.SIGINT, 130, b"interrupted: the samples taken so far are in"),
    (signal.SIGTERM, 143, b"terminated (SIGTERM): the samples taken so far are in"),
])
def test_interrupt_keeps_every_sample_and_stops_the_robot(server, tmp_path, signum, status,
                                                          message) -> None:
    srv, log = server
    out = tmp_path / "ctrl_c.csv"
    proc = _record(srv.connect_string, out)
    _wait_rows(out, 15, proc)
    assert log.speeds()[-1] == b"D,4,4"  # driving when the signal comes
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == status, err.decode()
    assert message in err
    trace = load_trace(out)
    rows = _data_lines(out)
    assert len(trace) == len(rows) >= 15  # every complete sample, none lost
    assert trace.end["status"] == "interrupted" and not trace.complete
    assert trace.end["samples"] == len(trace)
    # the robot was told to stop after the interrupt, before the client hung up
    deadline = time.monotonic() + 5
    while ("disconnect", None) not in log.events and time.monotonic() < deadline:
        time.sleep(0.02)
    events = log.events
    cut = events.index(("disconnect", None))
    speeds = [line for kind, line in events[:cut] if kind == "cmd" and line.startswith(b"D")]
    assert speeds[0] == b"D,4,4" and speeds[-1] == b"D,0,0"
    assert srv.engine.commanded == (0, 0)


def test_robot_lost_mid_recording_keeps_every_sample(server, tmp_path) -> None:
    srv, _ = server
    out = tmp_path / "unplugged.csv"
    proc = _record(srv.connect_string, out)
    _wait_rows(out, 10, proc)
    srv.close()  # the cable is pulled: the port goes away
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err.decode()
    assert b"the samples taken before the error are in" in err
    trace = load_trace(out)
    assert len(trace) == len(_data_lines(out)) >= 10
    assert trace.end["status"].startswith("error: ") and not trace.complete
