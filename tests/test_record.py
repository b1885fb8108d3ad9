"""`bard-lab record`: short simulator recordings through the command line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bard_lab.cli import main
from bard_lab.traces import load_trace


def test_manual_recording_in_simulated_seconds(tmp_path: Path, capsys) -> None:
    out = tmp_path / "manual.csv"
    status = main(["record", "--robot", "sim", "--behavior", "manual", "--speed", "4", "4",
                   "--world", "bard", "--seed", "3", "--seconds", "2", "--ambient",
                   "--out", str(out)])
    assert status == 0
    captured = capsys.readouterr()
    assert f"samples to {out}" in captured.out
    assert "/2 s" in captured.err  # the progress display
    trace = load_trace(out)
    assert trace.complete and trace.has_truth and trace.has_ambient
    assert trace.meta["behavior"] == "manual" and trace.meta["speed_units"] == [4, 4]
    assert trace.meta["seed"] == 3 and trace.meta["world"] == "bard"
    assert trace.meta["start_office"] == 101
    assert trace.meta["calibration"]["range_mm"] > 0  # the simulator's IR figures
    assert trace.meta["versions"]["pymunk"]
    # simulated seconds: the run stops at the first sample at or past 2 s
    assert 2.0 <= trace.t_s[-1] - trace.t_s[0] < 2.3
    assert (trace.commanded[1:] == 4).all()
    assert trace.wheel_counts[-1].min() > 0
    # robot moved as commanded (4 units = 32 mm/s for about 2 s)
    assert 40 < trace.travel_mm()[-1] < 80


def test_same_command_same_samples(tmp_path: Path) -> None:
    args = ["record", "--robot", "sim", "--behavior", "follow-wall", "--side", "left",
            "--seed", "5", "--seconds", "4", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "a.csv")]) == 0
    assert main([*args, "--out", str(tmp_path / "b.csv")]) == 0
    a, b = load_trace(tmp_path / "a.csv"), load_trace(tmp_path / "b.csv")
    assert a.column_order == b.column_order and len(a) > 20
    for name in a.column_order:
        assert (a[name] == b[name]).all(), name
    assert a.meta["side"] == "left" and a.meta["params"]["cruise_speed_units"] > 0
    # counter-clockwise start: the block is on the left
    assert a.beside("left")[0] != "none"


def test_find_wall_from_a_pose(tmp_path: Path) -> None:
    out = tmp_path / "find.csv"
    assert main(["record", "--behavior", "find-wall", "--pose", "455", "65", "180",
                 "--seed", "2", "--seconds", "5", "--quiet", "--out", str(out)]) == 0
    trace = load_trace(out)
    assert trace.meta["start"] == [455.0, 65.0, 180.0]
    assert trace["x_mm"][0] == pytest.approx(455.0) and trace["y_mm"][0] == pytest.approx(65)
    # the search turns on the spot between moves: the heading changes
    assert np.ptp(trace["heading_deg"]) > 10


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--seconds", "0"], "--seconds must be positive"),
        (["--speed", "3", "3"], "--speed is for --behavior manual only"),
        (["--behavior", "manual", "--speed", "200", "0"], "out of range"),
        (["--world", "nowhere"], "unknown world 'nowhere'"),
        (["--pose", "0", "0", "0"], "pose"),
        (["--calibration", "/nonexistent.json"], "--calibration"),
        (["--start", "101", "--pose", "600", "680", "0"], "not both"),
        (["--robot", "/dev/nonexistent-port", "--world", "bard8", "--seed", "2"],
         "--world, --seed: simulator options, but --robot is the serial port"),
    ],
)
def test_bad_options_exit_1_with_a_message(tmp_path: Path, capsys, extra, message) -> None:
    status = main(["record", "--seconds", "1", "--quiet", "--out", str(tmp_path / "x.csv"),
                   *extra])
    assert status == 1
    assert message in capsys.readouterr().err


def test_serial_recording_from_the_virtual_khepera(tmp_path: Path) -> None:
    # the same command over the serial protocol: wall-clock seconds, no truth columns
    from bard_lab.sim.server import KheperaEngine, TcpServer, start_in_thread

    server = TcpServer(KheperaEngine.create(seed=1, noise=False), port=0, baud=0)
    thread = start_in_thread(server)
    try:
        out = tmp_path / "serial.csv"
        assert main(["record", "--robot", server.connect_string, "--behavior", "manual",
                     "--speed", "3", "3", "--seconds", "0.6", "--period", "0.05", "--quiet",
                     "--out", str(out)]) == 0
    finally:
        server.close()
        thread.join(2)
    trace = load_trace(out)
    assert not trace.has_truth and trace.complete
    assert trace.meta["robot"].startswith("virtual Khepera")
    assert trace.meta["robot_version"] == ["0.00", "5.01"]
    assert trace.meta["port"] == server.connect_string and trace.meta["world"] is None
    assert trace.meta["backend"] == "KRobot" and trace.meta["versions"]["pyserial"]
    assert 0.6 <= trace.t_s[-1] - trace.t_s[0] < 1.5 and len(trace) >= 5
    assert (trace.commanded[1:] == 3).all() and trace.wheel_counts[-1].min() > 0


def test_ctrl_c_keeps_the_trace(tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "ctrl_c.csv"
    proc = subprocess.Popen(
        [sys.executable, "-m", "bard_lab.cli", "record", "--behavior", "manual", "--speed",
         "2", "2", "--seconds", "1e7", "--quiet", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and (not out.exists() or out.stat().st_size < 8000):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err.decode()
    assert b"interrupted" in err
    trace = load_trace(out)
    assert trace.end["status"] == "interrupted" and len(trace) > 10 and not trace.complete


def test_recording_does_not_change_the_run(tmp_path: Path) -> None:
    # the recorder reads nothing over the (simulated) link that the behaviour does not
    import bard_lab
    from bard_lab.behaviors import follow_block
    from bard_lab.traces import Recorder

    with bard_lab.connect("sim", seed=4, start=(101, "cw")) as plain:
        run = follow_block(plain, "right", max_s=15)
        end_plain = (plain.time, plain.truth(), [e.kind for e in run.places])
    with bard_lab.connect("sim", seed=4, start=(101, "cw")) as robot:
        with Recorder(robot, tmp_path / "r.csv", log_reads=False) as rec:
            run = follow_block(rec.robot, "right", max_s=15, on_step=rec.on_step)
        end_rec = (robot.time, robot.truth(), [e.kind for e in run.places])
    assert end_rec == end_plain
    trace = load_trace(tmp_path / "r.csv")
    assert len(trace) == len(run.samples)
    assert trace.proximity.tolist() == [list(s.proximity) for s in run.samples]
