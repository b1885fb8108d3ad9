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
        (["--seconds", "0"], "--seconds must be a positive number, got 0"),
        (["--seconds", "nan"], "--seconds must be a positive number, got nan"),
        (["--seconds", "-3"], "--seconds must be a positive number, got -3"),
        (["--behavior", "manual", "--period", "0"], "--period must be a positive number"),
        (["--speed", "3", "3"], "--speed is for --behavior manual only"),
        (["--behavior", "manual", "--speed", "200", "0"], "--speed 200 is out of range"),
        (["--world", "nowhere"], "unknown world 'nowhere'"),
        (["--pose", "0", "0", "0"], "pose (0.0, 0.0, 0.0) puts the robot over a wall"),
        (["--pose", "600", "nan", "0"], "--pose needs three finite numbers"),
        (["--start", "999"], "world 'bard' has no office 999"),
        (["--calibration", "/nonexistent.json"], "--calibration /nonexistent.json"),
        (["--start", "101", "--pose", "600", "680", "0"], "not both"),
        (["--baud", "0"], "--baud must be a positive rate"),
        (["--robot", "/dev/nonexistent-port", "--world", "bard8", "--seed", "2"],
         "--world, --seed: simulator options, but --robot is the serial port"),
        (["--robot", "/dev/nonexistent-port"], "cannot connect to /dev/nonexistent-port"),
        (["--robot", "loop://"], "cannot connect to loop://"),
    ],
)
def test_bad_options_are_usage_errors(tmp_path: Path, capsys, extra, message) -> None:
    out = tmp_path / "x.csv"
    status = main(["record", "--seconds", "1", "--quiet", "--out", str(out), *extra])
    assert status == 2
    err = capsys.readouterr().err
    assert "bard-lab record: error:" in err and message in err, err
    assert "--help" in err
    assert not out.exists()  # refused before anything was recorded


def test_bad_calibration_file_and_out_directory(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "cal.json"
    bad.write_text("{not json")
    assert main(["record", "--seconds", "1", "--quiet", "--calibration", str(bad),
                 "--out", str(tmp_path / "x.csv")]) == 2
    assert f"--calibration {bad}: Expecting property name" in capsys.readouterr().err
    assert main(["record", "--seconds", "1", "--quiet", "--out", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err
    afile = tmp_path / "plain"
    afile.write_text("")
    assert main(["record", "--seconds", "1", "--quiet", "--out", str(afile / "x.csv")]) == 2
    assert "is not a directory" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--behavior", "fly"], "argument --behavior/--behaviour: invalid choice: 'fly'"),
        (["--side", "up"], "argument --side: invalid choice: 'up'"),
        (["--robot"], "argument --robot: expected one argument"),
        (["--seed", "x"], "argument --seed: invalid int value: 'x'"),
        (["--seconds", "ten"], "argument --seconds: invalid float value: 'ten'"),
        (["--speed", "3"], "argument --speed: expected 2 arguments"),
        (["--speed", "3", "2.5"], "argument --speed: invalid int value: '2.5'"),
        (["--pose", "1", "2"], "argument --pose: expected 3 arguments"),
    ],
)
def test_malformed_options_exit_2_with_argparse_usage(tmp_path: Path, capsys, extra,
                                                      message) -> None:
    with pytest.raises(SystemExit) as info:
        main(["record", "--out", str(tmp_path / "x.csv"), *extra])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: bard-lab record") and message in err, err


def test_unknown_option_exits_2(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main(["record", "--out", str(tmp_path / "x.csv"), "--colour", "red"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: bard-lab") and "unrecognized arguments: --colour red" in err
    assert not (tmp_path / "x.csv").exists()


def test_out_is_required(capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main(["record", "--seconds", "1"])
    assert info.value.code == 2
    assert "the following arguments are required: --out" in capsys.readouterr().err


def test_help_lists_every_option_of_the_issue(capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main(["record", "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    for option in ("--robot sim|PORT", "--behavior {follow-wall,find-wall,manual}",
                   "--side {left,right}", "--world WORLD", "--seed SEED", "--seconds SECONDS",
                   "--out OUT"):
        assert option in text, option


@pytest.mark.parametrize("world", ["bard8", "lshape"])
def test_other_worlds_and_right_side_with_progress(tmp_path: Path, capsys, world) -> None:
    from bard_lab.sim.world import World

    out = tmp_path / f"{world}.csv"
    assert main(["record", "--robot", "sim", "--behavior", "follow-wall", "--side", "right",
                 "--world", world, "--seed", "7", "--seconds", "6", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    # the progress display: elapsed of total simulated seconds, samples, side reading, truth
    lines = [ln for ln in err.splitlines() if ln.startswith("[")]
    assert len(lines) >= 3, err
    assert "/6 s" in lines[-1] and "samples" in lines[-1] and "prox5=" in lines[-1]
    assert "beside: " in lines[-1]
    trace = load_trace(out)
    # the last progress line is the final state: every sample recorded, the time reached
    assert f" {len(trace)} samples " in lines[-1]
    shown_s = float(lines[-1].split("]", 1)[1].split("/", 1)[0])
    assert shown_s == pytest.approx(trace.t_s[-1] - trace.t_s[0], abs=0.1)
    assert trace.meta["world"] == world and trace.meta["seed"] == 7
    assert trace.meta["side"] == "right" and trace.meta["behavior"] == "follow-wall"
    w = World.load(world)
    assert trace.meta["start_office"] == w.offices[0]
    # clockwise start beside the first office: its door is on the right
    assert trace.beside("right")[0] == f"door:{w.offices[0]}"
    # the end line says why the behaviour stopped (how well it follows is test_behaviors'
    # business); at its own time limit the last control step starts just before 6 s
    assert trace.complete and trace.end["stopped"] in ("time_limit", "lost")
    assert trace.t_s[-1] - trace.t_s[0] < 6.0 + 15.0
    if trace.end["stopped"] == "time_limit":
        assert trace.t_s[-1] - trace.t_s[0] >= 6.0 - 0.2


def test_world_file_path(tmp_path: Path) -> None:
    from bard_lab.sim import world as world_module

    path = Path(world_module.__file__).parent / "worlds" / "bard8.json"
    out = tmp_path / "w.csv"
    assert main(["record", "--world", str(path), "--seconds", "2", "--quiet",
                 "--out", str(out)]) == 0
    trace = load_trace(out)
    assert trace.meta["world"] == "bard8" and f"--world {path}" in trace.meta["command"]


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
    # the recording ends at the first row 0.6 s (wall clock) after connecting, so the last row
    # is at t >= 0.6 s; the first row comes a serial round trip or two after connecting, so
    # the span from it can be a little under 0.6 s (it was 0.58 s on a loaded machine)
    assert 0.6 <= trace.t_s[-1] < 1.5 and len(trace) >= 5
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


def test_progress_display_is_throttled_and_ends_on_the_final_state(capsys) -> None:
    from bard_lab.commands.record import _Progress

    progress = _Progress(seconds=2.0, side_sensor=0, quiet=False)
    for k in range(101):  # 0 .. 10 s: the recording runs on past --seconds (a corner turn)
        progress.update(0.1 * k, {"prox0": k, "beside_left": "wall"})
    progress.done()
    lines = capsys.readouterr().err.splitlines()
    # not a terminal: a line about every second, then the final state once
    assert 9 <= len(lines) <= 12, lines
    assert lines[0].startswith("[" + " " * 20 + "]") and " 1 samples " in lines[0]
    assert lines[-1] == "[####################]   10.0/2 s  101 samples  prox0= 100  beside: wall"
    quiet = _Progress(seconds=2.0, side_sensor=5, quiet=True)
    quiet.update(0.0, {"prox5": 3})
    quiet.done()
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("attempt", range(3))
def test_ctrl_c_while_pushing_against_a_wall(tmp_path: Path, attempt: int) -> None:
    # the robot drives into the block wall and keeps pushing: the physics engine's contact
    # callbacks run all the time, where a Ctrl-C used to be swallowed
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "push.csv"
    proc = subprocess.Popen(
        [sys.executable, "-m", "bard_lab.cli", "record", "--behavior", "manual", "--speed",
         "6", "6", "--pose", "620", "679", "-90", "--seconds", "1e7", "--quiet",
         "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 30
    contact = False
    while time.monotonic() < deadline and not contact:
        time.sleep(0.05)
        if out.exists():
            contact = any(line.endswith(",1") for line in out.read_text().splitlines()[-5:])
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert contact, "the robot never touched the wall"
    assert proc.returncode == 130, err.decode()
    trace = load_trace(out)
    assert trace.end["status"] == "interrupted" and trace["contact"][-1] == 1


def test_ctrl_c_before_the_recording_starts(tmp_path: Path, capsys, monkeypatch) -> None:
    from bard_lab.commands import record

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(record, "_connect", interrupted)  # Ctrl-C while connecting
    out = tmp_path / "never.csv"
    assert main(["record", "--seconds", "1", "--quiet", "--out", str(out)]) == 130
    assert "interrupted before the recording started" in capsys.readouterr().err
    assert not out.exists()
