"""The trace format as docs/traces.md gives it: read with the standard library only (the docs'
own recipe, in a Python without bard_lab or numpy), cut at every byte, metadata of a real
simulator recording, and scoring that leaves out the door a recording starts at."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import bard_lab
from bard_lab.traces import (
    BASE_COLUMNS,
    FORMAT_VERSION,
    TRUTH_COLUMNS,
    Recorder,
    Trace,
    TraceError,
    load_trace,
    score_trace,
)

REPO = Path(__file__).resolve().parent.parent
DOC = REPO / "docs" / "traces.md"


@pytest.fixture(scope="module")
def sim_trace(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list]:
    """A short simulator recording, with the truth the robot reported after each read."""
    path = tmp_path_factory.mktemp("traces") / "sim.csv"
    truths = []
    with bard_lab.connect("sim", seed=2, start=(101, "cw")) as robot:
        with Recorder(robot, path, ambient=True, meta={"note": "café"}) as rec:
            rec.robot.set_speed(6, 6)
            for _ in range(12):
                rec.robot.proximity()
                truths.append(robot.truth())
                rec.robot.sleep(0.05)
    return path, truths


# ---- readable without bard_lab, the way docs/traces.md says ---------------------------------
def _doc_reader_snippet() -> str:
    text = DOC.read_text(encoding="utf-8")
    section = text.split("## Reading a trace without bard_lab", 1)[1]
    block = re.search(r"```python\n(.*?)```", section, re.S)
    assert block, "docs/traces.md has no Python recipe under 'Reading a trace without bard_lab'"
    return block.group(1)


def test_the_docs_recipe_reads_a_trace_with_the_standard_library_only(sim_trace) -> None:
    path, _ = sim_trace
    snippet = _doc_reader_snippet()
    assert "data/follow_right_bard.csv" in snippet
    snippet = snippet.replace('"data/follow_right_bard.csv"', repr(str(path)))
    check = (
        "import sys\n"
        "for name in ('bard_lab', 'numpy', 'pandas'):\n"
        "    try:\n"
        "        __import__(name)\n"
        "    except ImportError:\n"
        "        continue\n"
        "    raise SystemExit(name + ' is importable: the test is not isolated')\n"
        + snippet
        + "\nprint(json.dumps({'meta': meta, 'header': header, 'rows': rows}))\n"
    )
    # -I: no user site, no environment; -S: no site-packages at all (no bard_lab, no numpy)
    done = subprocess.run([sys.executable, "-I", "-S", "-c", check], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr + done.stdout
    first, _, rest = done.stdout.partition("\n")
    trace = load_trace(path)
    assert first.split() == [trace.meta["robot"], str(len(trace)),
                             str(int(trace.proximity[0, 5]))]
    got = json.loads(rest)
    assert got["meta"]["bard-trace"] == FORMAT_VERSION
    assert {k: v for k, v in got["meta"].items() if k != "bard-trace"} == trace.meta
    assert tuple(got["header"]) == trace.column_order
    assert len(got["rows"]) == len(trace)
    for i, row in enumerate(got["rows"]):
        assert int(row["prox5"]) == trace.proximity[i, 5]
        assert float(row["t_s"]) == pytest.approx(trace.t_s[i])
        assert row["beside_right"] == trace.beside("right")[i]


def test_docs_list_every_column_and_metadata_key(sim_trace) -> None:
    path, _ = sim_trace
    text = DOC.read_text(encoding="utf-8")
    trace = load_trace(path)
    for column in (*BASE_COLUMNS, *TRUTH_COLUMNS):
        group = re.sub(r"\d$", "0", column)  # prox0 ... prox7 are one row of the table
        assert f"`{group}`" in text, column
    for key in trace.meta:
        if key in ("note", "ambient"):
            continue  # the test's own key
        assert f"`{key}`" in text, key
    assert f"# bard-trace: {FORMAT_VERSION}" in text


# ---- what a simulator recording holds ----------------------------------------------------------
def test_simulator_recording_metadata_and_truth(sim_trace) -> None:
    path, truths = sim_trace
    trace = load_trace(path)
    meta = trace.meta
    assert meta["robot"] == "simulated" and meta["world"] == "bard" and meta["seed"] == 2
    assert meta["baud"] == 9600 and meta["noise"] is True and meta["note"] == "café"
    assert meta["calibration"] and isinstance(meta["calibration"], dict)
    assert set(meta["versions"]) >= {"python", "bard_lab", "numpy", "pymunk"}
    assert set(meta["units"]) == set(trace.column_order)
    assert "mm" in meta["units"]["x_mm"] and "speed units" in meta["units"]["cmd_left"]
    assert trace.column_order[-len(TRUTH_COLUMNS):] == TRUTH_COLUMNS
    assert len(trace) == 12 and trace.has_ambient
    # each row's truth is what the simulator said right after that row's read
    for i, truth in enumerate(truths):
        assert trace["x_mm"][i] == pytest.approx(truth.x_mm, abs=0.01)
        assert trace["y_mm"][i] == pytest.approx(truth.y_mm, abs=0.01)
        assert trace["heading_deg"][i] == pytest.approx(truth.heading_deg, abs=0.01)
        assert (trace.beside("left")[i], trace.beside("right")[i]) == (truth.left, truth.right)
        assert bool(trace["contact"][i]) == truth.contact
    assert (trace.commanded[1:] == 6).all() and trace.wheel_counts[-1].min() > 0
    assert (trace.t_s[1:] - trace.t_s[:-1] > 0.04).all()


# ---- cut at any byte ----------------------------------------------------------------------------
def test_cut_at_any_byte_after_the_header_keeps_every_complete_row(sim_trace, tmp_path) -> None:
    path, _ = sim_trace
    data = path.read_bytes()
    header_end = data.index(b"\nt_s,") + 1
    header_end = data.index(b"\n", header_end) + 1  # just after the column header line
    row_ends = [i + 1 for i in range(header_end, len(data)) if data[i:i + 1] == b"\n"]
    end_line_start = row_ends[-2]  # the last line is the '# end:' line
    cut = tmp_path / "cut.csv"
    # every byte of the first two rows and of the last row and end line; every 7th between
    every = set(range(header_end, row_ends[1] + 1)) | set(range(row_ends[-3], len(data) + 1))
    for size in sorted(every | set(range(header_end, len(data), 7))):
        cut.write_bytes(data[:size])
        trace = load_trace(cut)
        whole_rows = sum(1 for e in row_ends if e <= min(size, end_line_start))
        assert len(trace) == whole_rows, size
        assert trace.complete == (size >= len(data) - 1), size  # '\n' of the end line optional
        if size < end_line_start:
            assert trace.end is None
        # the columns of every kept row are the original ones
        assert trace.column_order[-1] == "contact"


def test_cut_inside_a_multibyte_character_of_the_end_line(tmp_path) -> None:
    from bard_lab.robot import Robot

    class Unplugged(Robot):
        def __init__(self) -> None:
            self.t = 0.0
            super().__init__()

        def _set_speed(self, left: int, right: int) -> None: ...
        def proximity(self) -> list[int]:
            self.t += 0.1
            if self.t > 0.35:
                raise OSError("câble débranché")
            return [1, 2, 3, 4, 5, 6, 7, 8]
        def ambient(self) -> list[int]:
            return [500] * 8
        def wheel_counts(self) -> tuple[int, int]:
            return (0, 0)
        def reset_wheel_counts(self) -> None: ...
        def wheel_speeds(self) -> tuple[int, int]:
            return (0, 0)
        def _led(self, index: int, on: bool) -> None: ...
        def version(self) -> tuple[str, str]:
            return ("5.02", "5.01")
        def sleep(self, seconds: float) -> None: ...
        @property
        def time(self) -> float:
            return self.t
        def _close(self) -> None: ...

    path = tmp_path / "accent.csv"
    robot = Unplugged()
    with pytest.raises(OSError), Recorder(robot, path) as rec:
        while True:
            rec.robot.proximity()
    robot.close()
    data = path.read_bytes()
    assert load_trace(path).end["status"] == "error: OSError: câble débranché"
    accent = data.rindex("â".encode())
    path.write_bytes(data[:accent + 1])  # half of the two-byte 'â'
    trace = load_trace(path)
    assert len(trace) == 3 and trace.end is None and not trace.complete
    assert trace.partial_line.startswith("# end: ")
    # a bad byte anywhere else is not a cut: the error names its line
    path.write_bytes(data.replace(b"# robot:", b"# r\xffbot:"))
    with pytest.raises(TraceError, match=r"line 2: not a text \(UTF-8\) file"):
        load_trace(path)


def test_whole_end_line_without_newline_still_counts(sim_trace, tmp_path) -> None:
    path, _ = sim_trace
    text = path.read_text(encoding="utf-8")
    assert text.endswith("}\n")
    edited = tmp_path / "edited.csv"
    edited.write_text(text[:-1], encoding="utf-8")
    trace = load_trace(edited)
    assert trace.complete and trace.end["samples"] == 12


# ---- scoring: the opening a recording starts beside --------------------------------------------
def _trace_starting_at_a_door() -> Trace:
    labels = ["door:101"] * 3 + ["wall"] * 6 + ["corner:A"] * 4 + ["wall"] * 4
    readings = [0, 0, 0] + [400] * 6 + [0] * 4 + [400] * 4
    rows = [{"t_s": 0.1 * i, **{f"prox{k}": (r if k == 5 else 0) for k in range(8)},
             "count_left": 50 * i, "count_right": 50 * i, "cmd_left": 5, "cmd_right": 5,
             "x_mm": 4.0 * i, "y_mm": 0.0, "heading_deg": 0.0, "beside_left": "none",
             "beside_right": lab, "office": -1, "contact": 0}
            for i, (lab, r) in enumerate(zip(labels, readings, strict=True))]
    return Trace.from_rows({"robot": "simulated"}, rows)


def test_the_door_a_recording_starts_at_is_not_a_miss() -> None:
    trace = _trace_starting_at_a_door()
    assert trace.true_openings("right") == [0, 9]          # for plots: it is there
    assert trace.true_openings("right", skip_initial=True) == [9]
    assert trace.labelled_run("right", skip_initial=True).truth == [9]
    got = score_trace(trace, "right", threshold=100, tolerance_mm=10, skip_initial=True)
    assert (got["indices"], got["true"], got["matched"]) == ([9], 1, 1)
    assert (got["precision"], got["recall"], got["f1"]) == (1.0, 1.0, 1.0)
    # counted (the default), it is a miss whatever the threshold: no detection at sample 0
    for threshold in (0, 100, 399):
        old = score_trace(trace, "right", threshold=threshold, tolerance_mm=10)
        assert (old["true"], old["matched"], old["recall"]) == (2, 1, 0.5)


# ---- read_metadata ------------------------------------------------------------------------------
def test_read_metadata_checks_what_it_reads(sim_trace, tmp_path) -> None:
    from bard_lab.traces import read_metadata

    path, _ = sim_trace
    assert read_metadata(path) == load_trace(path).meta
    bad = tmp_path / "bad.csv"
    for content, message in [
        (b"", r"the file is empty"),
        (b"t_s,prox0\n1,2\n", r"line 1: not a BARD Lab trace"),
        (b"# bard-trace: 7\n", r"line 1: trace format version 7 is not supported"),
        (b'# bard-trace: 1\n# robot: "x"\n# world: bard\n', r"line 3: the value of 'world'"),
        (b'# bard-trace: 1\n# robot: "\xff"\n', r"line 2: not a text \(UTF-8\) file"),
    ]:
        bad.write_bytes(content)
        with pytest.raises(TraceError, match=message):
            read_metadata(bad)


@pytest.mark.parametrize("samples", [0, 1])
def test_recordings_of_no_sample_and_of_one_sample(tmp_path, samples: int) -> None:
    path = tmp_path / f"{samples}.csv"
    with bard_lab.connect("sim", seed=0, start=(101, "cw")) as robot:
        with Recorder(robot, path) as rec:
            for _ in range(samples):
                rec.robot.proximity()
    trace = load_trace(path)
    assert len(trace) == samples and trace.complete and trace.end["samples"] == samples
    assert trace.proximity.shape == (samples, 8) and trace.has_truth
    assert trace.travel_mm().tolist() == [0.0] * samples
    got = score_trace(trace, "right", threshold=100, tolerance_mm=40, skip_initial=True)
    # nothing detected, nothing to detect: every score is undefined
    assert (got["detected"], got["true"]) == (0, 0)
    assert (got["precision"], got["recall"], got["f1"]) == (None, None, None)
    # counted, the door the robot starts beside is the one (unfindable) opening
    assert score_trace(trace, "right", 100, 40)["true"] == samples
