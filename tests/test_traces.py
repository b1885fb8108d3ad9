"""The trace format, the recorder and the loader (fake robots), and the shipped traces."""

from __future__ import annotations

import argparse
import csv
import json
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from bard_lab import khepera
from bard_lab.robot import Robot
from bard_lab.sim.world import Truth
from bard_lab.traces import (
    BASE_COLUMNS,
    FORMAT_VERSION,
    Recorder,
    Trace,
    TraceError,
    TraceWriter,
    load_trace,
    read_metadata,
)

REPO = Path(__file__).resolve().parent.parent


class FakeRobot(Robot):
    """A deterministic robot: time advances by sleep(); proximity is a function of time; the
    encoders integrate the commanded speeds (1 unit = 1 pulse per 10 ms)."""

    def __init__(self, fail_after: int | None = None) -> None:
        self._t = 0.0
        self._speed = (0, 0)
        self._counts = [0, 0]
        self.reads = 0
        self.fail_after = fail_after
        self.commands: list[tuple[int, int]] = []
        super().__init__()

    def _set_speed(self, left: int, right: int) -> None:
        self._speed = (left, right)
        self.commands.append((left, right))

    def proximity(self) -> list[int]:
        self.reads += 1
        if self.fail_after is not None and self.reads > self.fail_after:
            raise OSError("robot unplugged")
        k = round(self._t * 100)
        return [(k * (i + 1)) % 1024 for i in range(8)]

    def ambient(self) -> list[int]:
        return [500 - i for i in range(8)]

    def wheel_counts(self) -> tuple[int, int]:
        return tuple(self._counts)  # type: ignore[return-value]

    def reset_wheel_counts(self) -> None:
        self._counts = [0, 0]

    def wheel_speeds(self) -> tuple[int, int]:
        return self._speed

    def _led(self, index: int, on: bool) -> None:
        pass

    def version(self) -> tuple[str, str]:
        return ("5.02", "5.01")

    def sleep(self, seconds: float) -> None:
        steps = round(seconds * 100)
        self._counts[0] += self._speed[0] * steps
        self._counts[1] += self._speed[1] * steps
        self._t += seconds

    @property
    def time(self) -> float:
        return self._t

    def _close(self) -> None:
        pass


class FakeSimRobot(FakeRobot):
    """A fake robot with simulator ground truth: a door on the right from t = 0.1 to 0.2 s."""

    seed = 7
    baud = 9600

    def version(self) -> tuple[str, str]:
        return khepera.VIRTUAL_VERSION

    def truth(self) -> Truth:
        right = "door:101" if 0.1 <= self._t < 0.2 - 1e-9 else "wall"
        return Truth(self._t * 10, -self._t, 90.0, "none", right, None, False)


def drive(robot: Robot, steps: int, speed: tuple[int, int] = (5, 5)) -> None:
    for _ in range(steps):
        robot.proximity()
        robot.set_speed(*speed)
        robot.sleep(0.02)


# ---- round trip ------------------------------------------------------------------------------
def test_round_trip_real_robot_has_no_truth(tmp_path: Path) -> None:
    path = tmp_path / "real.csv"
    with FakeRobot() as robot, Recorder(robot, path, ambient=True, meta={"seed": None}) as rec:
        drive(rec.robot, 25)
    trace = load_trace(path)
    assert len(trace) == 25 and trace.complete and trace.end == {"samples": 25,
                                                                  "status": "complete"}
    assert not trace.has_truth and trace.has_ambient
    assert trace.meta["robot"] == "Khepera, BIOS 5.02, protocol 5.01"
    assert trace.meta["robot_version"] == ["5.02", "5.01"]
    assert trace.meta["versions"]["bard_lab"]
    assert set(trace.meta["units"]) == set(trace.column_order)
    # the rows are what the robot saw and did, in order
    np.testing.assert_allclose(trace.t_s, np.arange(25) * 0.02, atol=1e-9)
    k = np.round(trace.t_s * 100).astype(int)
    assert (trace.proximity == (k[:, None] * np.arange(1, 9)) % 1024).all()
    assert (trace.ambient == 500 - np.arange(8)).all()
    # the command is logged from the step after it was sent
    assert trace.commanded[0].tolist() == [0, 0]
    assert (trace.commanded[1:] == 5).all()
    assert trace.wheel_counts[-1].tolist() == [5 * 2 * 24, 5 * 2 * 24]
    np.testing.assert_allclose(trace.travel_mm()[-1], 240 * khepera.MM_PER_PULSE)
    with pytest.raises(ValueError, match="ground truth"):
        trace.beside("right")


def test_round_trip_sim_truth(tmp_path: Path) -> None:
    path = tmp_path / "sim.csv"
    robot = FakeSimRobot()
    with Recorder(robot, path) as rec:
        drive(rec.robot, 15)
    trace = load_trace(path)
    assert trace.has_truth and not trace.has_ambient
    assert trace.meta["robot"] == "simulated" and trace.meta["seed"] == 7
    assert trace.meta["baud"] == 9600
    assert trace.beside("right")[5] == "door:101" and trace.beside("right")[4] == "wall"
    assert trace.true_openings("right") == [5]
    assert trace.true_openings("left") == []
    assert (trace["office"] == -1).all() and (trace["contact"] == 0).all()
    np.testing.assert_allclose(trace["x_mm"], trace.t_s * 10, atol=0.01)
    assert trace.side_readings("right").tolist() == trace.proximity[:, 5].tolist()
    run = trace.labelled_run("right")
    assert run.truth == [5] and len(run.readings) == 15
    robot.close()


def test_recorder_does_not_close_robot_and_stops_it(tmp_path: Path) -> None:
    robot = FakeRobot()
    rec = Recorder(robot, tmp_path / "a.csv")
    drive(rec.robot, 3)
    rec.robot.close()                 # finishes the trace, stops the motors
    assert rec.closed and not robot.closed
    assert robot.commands[-1] == (0, 0)
    assert load_trace(tmp_path / "a.csv").complete
    robot.close()


def test_recorder_sample_by_hand_and_truth_flag(tmp_path: Path) -> None:
    robot = FakeRobot()
    with pytest.raises(ValueError, match="truth=True needs a simulated robot"):
        Recorder(robot, tmp_path / "x.csv", truth=True)
    with pytest.raises(TypeError, match="Recorder needs a bard_lab Robot"):
        Recorder(object(), tmp_path / "x.csv")  # type: ignore[arg-type]
    with Recorder(robot, tmp_path / "b.csv") as rec:
        row = rec.sample(commanded=(3, -3))
        with pytest.raises(ValueError, match="8 proximity"):
            rec.sample(proximity=[1, 2, 3])
    assert row["cmd_left"] == 3 and row["cmd_right"] == -3
    assert load_trace(tmp_path / "b.csv").commanded.tolist() == [[3, -3]]
    robot.close()


def test_on_step_logs_the_behaviours_own_readings(tmp_path: Path) -> None:
    # a controller that averages two reads per step: one row per step, with its readings
    @dataclass
    class Step:
        t_s: float
        proximity: tuple[int, ...]
        wheel_counts: tuple[int, int]

    robot = FakeRobot()
    with Recorder(robot, tmp_path / "steps.csv", log_reads=False) as rec:
        bot = rec.robot
        steps = []
        for _ in range(5):
            t = bot.time
            a, b = bot.proximity(), (bot.sleep(0.01), bot.proximity())[1]
            step = Step(t, tuple((x + y) // 2 for x, y in zip(a, b, strict=True)),
                        bot.wheel_counts())
            rec.on_step(step)
            steps.append(step)
            bot.set_speed(3, 3)
            bot.sleep(0.04)
    trace = load_trace(tmp_path / "steps.csv")
    assert len(trace) == 5 and robot.reads == 10
    assert trace.proximity.tolist() == [list(s.proximity) for s in steps]
    assert trace.t_s.tolist() == pytest.approx([s.t_s for s in steps])
    assert trace.wheel_counts.tolist() == [list(s.wheel_counts) for s in steps]
    assert trace.commanded.tolist() == [[0, 0]] + [[3, 3]] * 4  # in force at each step
    robot.close()


# ---- recordings cut short ---------------------------------------------------------------------
def test_crash_mid_recording_keeps_every_sample(tmp_path: Path) -> None:
    path = tmp_path / "unplugged.csv"
    robot = FakeRobot(fail_after=12)
    with pytest.raises(OSError, match="unplugged"), Recorder(robot, path) as rec:
        drive(rec.robot, 100)
    trace = load_trace(path)
    assert len(trace) == 12
    assert trace.end is not None and trace.end["status"].startswith("error: OSError")
    robot.close()


def test_ctrl_c_marks_interrupted(tmp_path: Path) -> None:
    path = tmp_path / "ctrl_c.csv"
    robot = FakeRobot()
    with pytest.raises(KeyboardInterrupt), Recorder(robot, path) as rec:
        drive(rec.robot, 4)
        raise KeyboardInterrupt
    trace = load_trace(path)
    assert len(trace) == 4 and trace.end["status"] == "interrupted"
    robot.close()


def test_killed_process_file_loads_without_end_line(tmp_path: Path) -> None:
    # a child process records and dies with os._exit (no cleanup at all): rows were flushed
    path = tmp_path / "killed.csv"
    code = f"""
import os, sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
from test_traces import FakeRobot, drive
from bard_lab.traces import Recorder
rec = Recorder(FakeRobot(), {str(path)!r})
drive(rec.robot, 30)
os._exit(3)
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert done.returncode == 3, done.stderr.decode()
    trace = load_trace(path)
    assert len(trace) == 30 and not trace.complete and trace.end is None


def test_half_written_last_line_is_dropped(tmp_path: Path) -> None:
    path = tmp_path / "cut.csv"
    robot = FakeRobot()
    with Recorder(robot, path) as rec:
        drive(rec.robot, 10)
    lines = path.read_text().splitlines(keepends=True)
    # drop the end line and cut the last row in the middle of a number
    cut = "".join(lines[:-2]) + lines[-2][:7]
    path.write_text(cut)
    trace = load_trace(path)
    assert len(trace) == 9 and not trace.complete
    assert trace.partial_line == lines[-2][:7]
    # cut inside the header line: metadata only, no samples
    header_at = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    path.write_text("".join(lines[:header_at]) + lines[header_at][:10])
    empty = load_trace(path)
    assert len(empty) == 0 and empty.meta["robot"].startswith("Khepera")
    robot.close()


# ---- bad files name the line ----------------------------------------------------------------
def _good_file(tmp_path: Path) -> tuple[Path, list[str]]:
    path = tmp_path / "good.csv"
    robot = FakeSimRobot()
    with Recorder(robot, path) as rec:
        drive(rec.robot, 6)
    robot.close()
    return path, path.read_text().splitlines()


def _header_line(lines: list[str]) -> int:
    return next(i for i, ln in enumerate(lines) if not ln.startswith("#"))


def _set_field(line: str, column_index: int, value: str) -> str:
    fields = next(csv.reader([line]))
    fields[column_index] = value
    return ",".join(fields)


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda L, h: L.__setitem__(h + 3, _set_field(L[h + 3], 1, "1200")),
         r"line {row3}: prox0 = '1200': out of range 0\.\.1023"),
        (lambda L, h: L.__setitem__(h + 2, _set_field(L[h + 2], 3, "12.5")),
         r"line {row2}: prox2 = '12.5': not a whole number"),
        (lambda L, h: L.__setitem__(h + 1, L[h + 1] + ",7"),
         r"line {row1}: expected 20 fields, found 21"),
        (lambda L, h: L.__setitem__(h + 4, _set_field(L[h + 4], 0, "0.0")),
         r"line {row4}: t_s goes backwards"),
        (lambda L, h: L.__setitem__(h + 2, _set_field(L[h + 2], 17, "door 101")),
         r"line {row2}: beside_right = 'door 101': expected wall, none"),
        (lambda L, h: L.__setitem__(h + 2, _set_field(L[h + 2], 0, "nan")),
         r"line {row2}: t_s = 'nan': not a finite number"),
        (lambda L, h: L.__setitem__(h + 1, _set_field(L[h + 1], 11, "128")),
         r"line {row1}: cmd_left = '128': out of range -127\.\.127"),
        (lambda L, h: L.__setitem__(h, L[h].replace("prox3", "prox_3")),
         r"line {header}: unknown column 'prox_3'"),
        (lambda L, h: L.__setitem__(h, L[h].replace(",contact", "")),
         r"line {header}: incomplete truth columns: missing contact"),
        (lambda L, h: L.__setitem__(0, "# bard-trace: 99"),
         r"line 1: trace format version 99 is not supported"),
        (lambda L, h: L.__setitem__(0, "t_s,prox0"),
         r"line 1: not a BARD Lab trace"),
        (lambda L, h: L.__setitem__(2, "# world: bard"),
         r"line 3: the value of 'world' is not valid JSON"),
        (lambda L, h: L.__setitem__(2, "world = 'bard'"),
         r"line 3: unknown column"),
        (lambda L, h: L.insert(h + 2, "# note: \"hello\""),
         r"line {row2}: comment lines are allowed only"),
        (lambda L, h: L.insert(h + 2, ""),
         r"line {row2}: empty line in the data"),
        (lambda L, h: L.__setitem__(-1, '# end: {"samples": 99, "status": "complete"}'),
         r"line {last}: the end line says 99 samples but the file holds 6"),
    ],
)
def test_bad_file_names_the_line(tmp_path: Path, mutate, message: str) -> None:
    path, lines = _good_file(tmp_path)
    h = _header_line(lines)
    mutate(lines, h)
    path.write_text("\n".join(lines) + "\n")
    numbers = {"header": h + 1, "last": len(lines), **{f"row{k}": h + 1 + k for k in range(1, 7)}}
    with pytest.raises(TraceError, match=message.format(**numbers)) as info:
        load_trace(path)
    assert str(path) in str(info.value)
    assert isinstance(info.value, ValueError)


def test_windows_line_ends_and_bom_load(tmp_path: Path) -> None:
    path, lines = _good_file(tmp_path)
    path.write_bytes(b"\xef\xbb\xbf" + "\r\n".join(lines).encode() + b"\r\n")
    trace = load_trace(path)
    assert len(trace) == 6 and trace.complete and trace.meta["robot"] == "simulated"


def test_other_bad_files(tmp_path: Path) -> None:
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(TraceError, match="empty"):
        load_trace(empty)
    with pytest.raises(FileNotFoundError, match="no trace file"):
        load_trace(tmp_path / "missing.csv")
    norobot = tmp_path / "norobot.csv"
    norobot.write_text(f"# bard-trace: {FORMAT_VERSION}\n" + ",".join(BASE_COLUMNS) + "\n")
    with pytest.raises(TraceError, match="no 'robot' line"):
        load_trace(norobot)
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(TraceError, match="UTF-8"):
        load_trace(binary)


def test_writer_rejects_bad_metadata_and_rows(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="metadata key 'Bad Key'"):
        TraceWriter(tmp_path / "m.csv", {"Bad Key": 1})
    w = TraceWriter(tmp_path / "r.csv", {"robot": "x"})
    with pytest.raises(ValueError, match="missing column 't_s'"):
        w.write_row({})
    w.close()
    with pytest.raises(ValueError, match="closed"):
        w.write_row({})


# ---- readable without bard_lab --------------------------------------------------------------
def test_plain_csv_and_json_read_it(tmp_path: Path) -> None:
    path, _ = _good_file(tmp_path)
    with open(path, newline="") as f:
        meta = {}
        for line in f:
            if not line.startswith("#"):
                header = line.strip().split(",")
                break
            key, _, value = line[1:].partition(":")
            meta[key.strip()] = json.loads(value)
        rows = [r for r in csv.reader(f) if not r[0].startswith("#")]
    assert meta["bard-trace"] == FORMAT_VERSION and meta["robot"] == "simulated"
    assert header[:2] == ["t_s", "prox0"] and len(rows) == 6
    assert read_metadata(path)["robot"] == "simulated"
    data = np.genfromtxt(path, delimiter=",", comments="#", names=True, dtype=None,
                         encoding="utf-8", skip_header=len(meta))
    assert len(data) == 6 and data["prox5"].dtype.kind == "i"


def test_trace_from_rows_and_repr() -> None:
    row = {"t_s": 0.0, **{f"prox{i}": i for i in range(8)}, "count_left": 1, "count_right": 2,
           "cmd_left": 0, "cmd_right": 0}
    trace = Trace.from_rows({"robot": "hand-made"}, [row, {**row, "t_s": 0.5}])
    assert len(trace) == 2 and trace.proximity[1].tolist() == list(range(8))
    assert "2 samples" in repr(trace) and "hand-made" in repr(trace)
    with pytest.raises(ValueError, match="side must be 'left' or 'right'"):
        trace.side_readings("up")


def test_cli_checker(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from bard_lab.traces import main

    path, lines = _good_file(tmp_path)
    assert main([str(path)]) == 0
    assert "6 samples" in capsys.readouterr().out
    lines[-2] = _set_field(lines[-2], 1, "x")
    path.write_text("\n".join(lines) + "\n")
    assert main([str(path)]) == 1
    assert re.search(r"line \d+: prox0 = 'x'", capsys.readouterr().err)



# ---- the shipped traces in data/ ------------------------------------------------------------
def _make_traces_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_traces", REPO / "scripts/make_traces.py")
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    sys.modules.setdefault("make_traces", module)
    spec.loader.exec_module(module)
    return module


MAKE = _make_traces_module()


def _readme_tables() -> tuple[dict[str, dict[str, str]], dict[str, dict[str, str]]]:
    """The figures tables of data/README.md: {file: {column: text}} (main and calibration)."""
    text = (REPO / "data/README.md").read_text(encoding="utf-8")
    block = text.split(MAKE.BEGIN, 1)[1].split(MAKE.END, 1)[0]
    tables: list[dict[str, dict[str, str]]] = []
    header: list[str] | None = None
    for line in block.splitlines():
        if not line.startswith("|"):
            header = None
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        if header is None:
            header = cells
            tables.append({})
        elif not set("".join(cells)) <= set("-"):
            tables[-1][cells[0]] = dict(zip(header, cells, strict=True))
    return tables[0], (tables[1] if len(tables) > 1 else {})


def test_readme_lists_every_trace_with_its_exact_command() -> None:
    text = (REPO / "data/README.md").read_text(encoding="utf-8")
    shipped = sorted(p.name for p in (REPO / "data").glob("*.csv"))
    assert shipped == sorted(s.name for s in MAKE.TRACES)
    for spec in MAKE.TRACES:
        assert f"```sh\n{spec.command}\n```" in text, spec.name
    assert MAKE.listing() in text  # what each shows, as scripts/make_traces.py says
    assert "python scripts/make_traces.py" in text and "simulator" in text


@pytest.mark.parametrize("spec", MAKE.TRACES, ids=lambda s: s.name)
def test_shipped_trace_loads_and_matches_readme(spec) -> None:
    from bard_lab.commands import record

    path = REPO / "data" / spec.name
    assert path.stat().st_size < 400_000
    trace = load_trace(path)
    assert trace.complete and trace.meta["robot"] == "simulated" and trace.has_truth
    # the command stored in the file is the one the README gives (same options)
    parser = argparse.ArgumentParser()
    record.configure(parser)
    stored = parser.parse_args(shlex.split(trace.meta["command"])[2:])
    listed = parser.parse_args(shlex.split(spec.command)[2:])
    assert vars(stored) == vars(listed)
    assert trace.meta["seed"] == listed.seed and trace.meta["side"] == listed.side
    # the figures, within tolerances (another library version may move a trajectory a little)
    want, _ = _readme_tables()
    row = want[spec.name]
    got = MAKE.figures(spec, trace, threshold=float(row["threshold"]))
    assert got["samples"] == pytest.approx(int(row["samples"]), rel=0.05)
    assert got["seconds"] == pytest.approx(float(row["seconds"]), abs=0.5)
    assert got["travel_mm"] == pytest.approx(float(row["travel_mm"]), rel=0.05, abs=5)
    assert got["contact"] == pytest.approx(int(row["contact"]), rel=0.2, abs=5)
    assert got["places"] == pytest.approx(int(row["places"]), rel=0.15, abs=1)
    assert got["side"] == row["side"]
    assert got["true"] == pytest.approx(int(row["true"]), abs=1)
    assert got["detected"] == pytest.approx(int(row["detected"]), rel=0.15, abs=1)
    for key in ("precision", "recall", "f1"):
        if row[key] == "–":  # undefined: no detections and/or no true openings
            assert got[key] is None, key
        else:
            assert got[key] == pytest.approx(float(row[key]), abs=0.1), key


def test_shipped_traces_show_what_the_readme_says() -> None:
    data = REPO / "data"
    assert sum(p.stat().st_size for p in data.glob("*.csv")) < 3_000_000
    right = load_trace(data / "follow_right_bard.csv")
    left = load_trace(data / "follow_left_bard.csv")
    assert right.meta["side"] == "right" and left.meta["side"] == "left"
    # both directions: the block (its doors) is on the followed side
    assert any(v.startswith("door:") for v in right.beside("right"))
    assert any(v.startswith("door:") for v in left.beside("left"))
    assert load_trace(data / "follow_right_bard_nonoise.csv").meta["noise"] is False
    # another world, and the L-shaped one with its inside corner
    assert load_trace(data / "follow_right_bard8.csv").meta["world"] == "bard8"
    assert load_trace(data / "follow_right_lshape.csv").meta["world"] == "lshape"
    # drift: the truth stays "wall" while the side reading falls over seconds
    drift = load_trace(data / "drift_bard.csv")
    assert set(drift.beside("right")) == {"wall"}
    r = drift.side_readings("right").astype(float)
    assert r[:10].mean() - r[-10:].mean() > 300
    assert np.median(np.abs(np.diff(r))) < 100  # a slow fall, not a collapse
    # noise alone: nothing in range, readings small, ambient logged near the dark level
    still = load_trace(data / "noise_still_lshape.csv")
    assert set(still.beside("right")) == {"none"} and still.has_ambient
    assert still.proximity.mean() < 30 and abs(still.ambient.mean() - khepera.AMBIENT_DARK) < 40
    assert still.travel_mm()[-1] == 0


def test_ir_sweep_reading_against_distance() -> None:
    from bard_lab.sim import World

    spec = next(s for s in MAKE.TRACES if s.kind == "sweep")
    trace = load_trace(REPO / "data" / spec.name)
    world = World.load(str(REPO / spec.world))
    gap = np.array([world.clearance_mm(x, y) for x, y in zip(trace["x_mm"], trace["y_mm"],
                                                              strict=True)]) - khepera.RADIUS_MM
    assert gap[0] < 3 and gap[-1] > 45 and (np.diff(gap) > -0.5).all()  # backing away
    front = trace.proximity[:, 2:4].mean(axis=1)
    # the reading falls with distance: near saturated, far nothing
    assert front[gap < 8].mean() > 900 and front[gap > 45].mean() < 30
    binned = [front[(gap >= g) & (gap < g + 5)].mean() for g in range(5, 45, 5)]
    assert all(a >= b - 25 for a, b in zip(binned, binned[1:], strict=False))
    _, cal = _readme_tables()
    row = cal[spec.name]
    got = MAKE.figures(spec, trace)
    for g in MAKE.CALIBRATION_GAPS_MM:
        key = f"front_at_{g}mm"
        assert got[key] == pytest.approx(float(row[key]), abs=60), key


@pytest.mark.parametrize(("name", "side"), [("follow_right_bard.csv", "right"),
                                            ("follow_left_bard.csv", "left"),
                                            ("follow_right_bard8.csv", "right")])
def test_wall_following_traces_pass_every_door_and_corner(name: str, side: str) -> None:
    from bard_lab.sim import World

    trace = load_trace(REPO / "data" / name)
    world = World.load(trace.meta["world"])
    places = {f"door:{o}" for o in world.offices} | {f"corner:{c}" for c in world.corners}
    assert places <= set(trace.beside(side))
    assert trace["contact"].sum() == 0
    assert trace.end["stopped"] == "time_limit"  # never lost the wall


def ring_kinds(world, heading: str) -> list[str]:
    """The kinds of place the wall follower reports going round ``world`` from its first
    office (where the recordings start), one lap."""
    kinds = ["door" if p.kind == "office" else
             "corner" if world.corner_kind(p.name) == "outside" else "inside_corner"
             for p in world.places]
    if heading == "ccw":
        kinds = [kinds[0], *reversed(kinds[1:])]
    return kinds[1:] + kinds[:1]


@pytest.mark.parametrize(("name", "heading"), [("follow_right_bard.csv", "cw"),
                                               ("follow_left_bard.csv", "ccw"),
                                               ("follow_right_bard8.csv", "cw"),
                                               ("follow_right_lshape.csv", "cw"),
                                               ("follow_left_tblock.csv", "ccw")])
def test_wall_following_traces_report_the_places_in_order(name: str, heading: str) -> None:
    from bard_lab.sim import World

    trace = load_trace(REPO / "data" / name)
    world = World.load(trace.meta["world"])
    lap = ring_kinds(world, heading)
    places = trace.end["places"]
    assert len(places) >= 2 * len(lap)                     # two laps and more in 120 s
    assert places == (lap * 4)[:len(places)]


def test_lshape_trace_meets_the_inside_corner() -> None:
    trace = load_trace(REPO / "data" / "follow_right_lshape.csv")
    # B is the inside corner: its side wall runs on to the wall ahead, so the truth never
    # shows it as an opening (docs/simulator.md); the outside corners are there
    assert "corner:B" not in set(trace.beside("right"))
    outside = {"corner:A", "corner:C", "corner:D", "corner:E", "corner:F"}
    assert outside <= set(trace.beside("right"))
    assert "inside_corner" in trace.end["places"]          # and the follower turned there
    assert trace["contact"].sum() <= 3                     # brushes the walls there, at most


def test_tblock_trace_inside_corners_are_no_openings_and_their_spins_start_stretches() -> None:
    from bard_lab.detect import detect_openings, match_openings
    from bard_lab.traces import score_trace

    trace = load_trace(REPO / "data" / "follow_left_tblock.csv")
    labels = set(trace.beside("left"))
    assert "corner:C" not in labels and "corner:F" not in labels      # the inside corners
    assert {"corner:A", "corner:B", "corner:D", "corner:E"} <= labels  # outside ones are
    starts = trace.stretch_starts()
    side = trace.side_readings("left").astype(int)
    # at every inside corner the robot spun to the right (left wheel forward, right back)
    spins = [i for i in starts
             if np.diff(trace.wheel_counts[i - 1:i + 1], axis=0)[0, 0] > 0]
    inside = trace.end["places"].count("inside_corner")
    assert len(spins) >= inside >= 4
    # a drop larger than the threshold across a spin is there in the readings ...
    threshold = 275
    across = [i for i in starts if side[i - 1] - side[i] > threshold]
    assert across
    # ... and one detector fed across the spins would report it, with no opening to explain
    # it; the scorer, afresh on each stretch, does not
    truth = trace.true_openings("left", skip_initial=True)
    plain = match_openings(detect_openings(side.tolist(), threshold), truth, 40,
                           trace.travel_mm().tolist())
    scored = score_trace(trace, "left", threshold, 40, skip_initial=True)
    assert set(across) <= set(detect_openings(side.tolist(), threshold))
    assert not set(across) & set(scored["indices"])
    assert len(plain.false_positives) == scored["detected"] - scored["matched"] + len(across)
