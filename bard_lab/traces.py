"""Sensor traces: the file format, a recorder that writes one, and a loader that checks one.

A *trace* is what a robot sensed and did, one row per control step: the time, the eight IR
proximity readings (and optionally the eight ambient ones), the wheel counters, the wheel speeds
it was told to run at and, in the simulator, the ground truth (where the robot really was and
what was really beside it). The format is specified in ``docs/traces.md``; in short it is a CSV
file whose first lines are ``# key: value`` comments (value in JSON) holding the metadata, then a
CSV header line, then the rows, and finally an ``# end: {...}`` line written when the recording
stops cleanly. Any CSV reader that skips ``#`` lines can read it without this package.

Recording (works with any robot: simulator, virtual Khepera, real Khepera)::

    >>> import bard_lab, tempfile, os
    >>> from bard_lab.traces import Recorder, load_trace
    >>> path = os.path.join(tempfile.mkdtemp(), "run.csv")
    >>> with bard_lab.connect("sim", seed=0, start=(101, "cw")) as robot:      # doctest: +SKIP
    ...     with Recorder(robot, path) as rec:
    ...         bot = rec.robot                 # use this robot: every proximity() read is a row
    ...         for _ in range(20):
    ...             bot.proximity()
    ...             bot.set_speed(5, 5)
    ...             bot.sleep(0.05)
    >>> trace = load_trace(path)                                               # doctest: +SKIP
    >>> len(trace), trace.proximity.shape                                      # doctest: +SKIP
    (20, (20, 8))

The file is written row by row and flushed after each row, so a recording cut short by a crash,
Ctrl-C or an unplugged cable still loads, with every sample taken before the cut
(``trace.complete`` is then False).
"""

from __future__ import annotations

import csv
import dataclasses
import datetime as _dt
import io
import json
import math
import os
import platform
import re
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from importlib import metadata as _metadata
from pathlib import Path
from typing import IO, Any

import numpy as np

from . import detect, khepera
from .errors import BardLabError
from .robot import Robot

#: First line of every trace file: ``# bard-trace: <FORMAT_VERSION>``.
FORMAT_NAME = "bard-trace"
#: Version of the format written here; :func:`load_trace` reads this version only.
FORMAT_VERSION = 1

PROX_COLUMNS = tuple(f"prox{i}" for i in range(khepera.SENSOR_COUNT))
AMBIENT_COLUMNS = tuple(f"amb{i}" for i in range(khepera.SENSOR_COUNT))
BASE_COLUMNS = ("t_s", *PROX_COLUMNS, "count_left", "count_right", "cmd_left", "cmd_right")
TRUTH_COLUMNS = (
    "x_mm", "y_mm", "heading_deg", "beside_left", "beside_right", "office", "contact",
)

#: Units and meaning of every column (also written into each file's ``units`` metadata).
UNITS: dict[str, str] = {
    "t_s": "seconds since connect (simulated seconds in the simulator)",
    **{c: f"IR proximity counts 0..{khepera.SENSOR_MAX}, high = close "
          f"({khepera.SENSOR_NAMES[i]})" for i, c in enumerate(PROX_COLUMNS)},
    **{c: f"ambient light counts 0..{khepera.SENSOR_MAX}, about {khepera.AMBIENT_DARK} in the "
          f"dark, low = bright ({khepera.SENSOR_NAMES[i]})" for i, c in enumerate(AMBIENT_COLUMNS)},
    "count_left": f"left wheel encoder, pulses of {khepera.MM_PER_PULSE} mm",
    "count_right": f"right wheel encoder, pulses of {khepera.MM_PER_PULSE} mm",
    "cmd_left": f"commanded left speed, speed units of {khepera.SPEED_UNIT_MM_S:g} mm/s",
    "cmd_right": f"commanded right speed, speed units of {khepera.SPEED_UNIT_MM_S:g} mm/s",
    "x_mm": "true x of the robot centre, mm (simulator only)",
    "y_mm": "true y of the robot centre, mm (simulator only)",
    "heading_deg": "true heading, degrees counter-clockwise from +x (simulator only)",
    "beside_left": "what the left side sensor's beam meets: wall, door:<office> or "
                   "corner:<name> (an opening), none (nothing, not a place); simulator only",
    "beside_right": "the same on the right (simulator only)",
    "office": "office whose floor the robot is on, empty if none (simulator only)",
    "contact": "1 if the robot touches a wall, else 0 (simulator only)",
}

_KEY_RE = re.compile(r"^[a-z][a-z0-9_]*$")
_BESIDE_RE = re.compile(r"^(wall|none|door:[A-Za-z0-9_-]+|corner:[A-Za-z0-9_-]+)$")
_META_RE = re.compile(r"^#\s*([^:]+?)\s*:\s?(.*)$")


class TraceError(BardLabError, ValueError):
    """A trace file is malformed; ``line`` is the 1-based line number (None: the whole file)."""

    def __init__(self, message: str, *, path: str | os.PathLike[str] | None = None,
                 line: int | None = None) -> None:
        where = str(path) if path is not None else "trace"
        if line is not None:
            where += f", line {line}"
        super().__init__(f"{where}: {message}")
        self.path = None if path is None else str(path)
        self.line = line


# ---------------------------------------------------------------------------------------------
# The loaded trace
# ---------------------------------------------------------------------------------------------
@dataclass
class Trace:
    """A loaded trace: ``meta`` (the header's key/values) and one numpy array per column.

    Example:
        >>> t = Trace.from_rows({"robot": "test"}, [
        ...     {"t_s": 0.0, **{f"prox{i}": 0 for i in range(8)}, "count_left": 0,
        ...      "count_right": 0, "cmd_left": 5, "cmd_right": 5}])
        >>> t.proximity.shape, t.has_truth
        ((1, 8), False)
    """

    meta: dict[str, Any]
    columns: dict[str, np.ndarray]
    #: True when the file ends with an ``# end:`` line of status ``complete`` (the recording
    #: finished normally); False when it was interrupted, failed, or was cut off.
    complete: bool = True
    #: The ``# end:`` line's value (samples, status, ...), or None when it is missing.
    end: dict[str, Any] | None = None
    #: The text of an unfinished last line that was dropped (a recording cut mid-line).
    partial_line: str | None = None
    path: str | None = None
    column_order: tuple[str, ...] = field(default=())

    @classmethod
    def from_rows(cls, meta: dict[str, Any], rows: Sequence[dict[str, Any]]) -> Trace:
        """Build a trace from row dicts (for tests and hand-made examples)."""
        names = _column_names(ambient=bool(rows) and "amb0" in rows[0],
                              truth=bool(rows) and "x_mm" in rows[0])
        cols = {name: np.array([r[name] for r in rows], dtype=_DTYPES[name]) for name in names}
        return cls(meta=dict(meta), columns=cols, column_order=names)

    def __len__(self) -> int:
        return len(self.columns["t_s"])

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __repr__(self) -> str:
        dur = f"{self.t_s[-1] - self.t_s[0]:.1f} s" if len(self) else "empty"
        state = "complete" if self.complete else "cut short"
        return (f"<Trace {self.path or ''} robot={self.meta.get('robot')!r} "
                f"world={self.meta.get('world')!r} {len(self)} samples, {dur}, {state}>")

    # ---- the columns, grouped -----------------------------------------------------------
    @property
    def t_s(self) -> np.ndarray:
        """Time of each sample, seconds."""
        return self.columns["t_s"]

    @property
    def proximity(self) -> np.ndarray:
        """(n, 8) int array of proximity readings, K-Team order."""
        return np.stack([self.columns[c] for c in PROX_COLUMNS], axis=1)

    @property
    def has_ambient(self) -> bool:
        return "amb0" in self.columns

    @property
    def ambient(self) -> np.ndarray | None:
        """(n, 8) int array of ambient readings, or None when they were not logged."""
        if not self.has_ambient:
            return None
        return np.stack([self.columns[c] for c in AMBIENT_COLUMNS], axis=1)

    @property
    def wheel_counts(self) -> np.ndarray:
        """(n, 2) int array of encoder counts (left, right), pulses."""
        return np.stack([self.columns["count_left"], self.columns["count_right"]], axis=1)

    @property
    def commanded(self) -> np.ndarray:
        """(n, 2) int array of commanded speeds (left, right), speed units."""
        return np.stack([self.columns["cmd_left"], self.columns["cmd_right"]], axis=1)

    @property
    def has_truth(self) -> bool:
        """True for simulator traces, which carry the ground-truth columns."""
        return "x_mm" in self.columns

    def side_index(self, side: str) -> int:
        """Sensor index of the side sensor (``"left"`` -> 0, ``"right"`` -> 5)."""
        if side == "left":
            return khepera.LEFT_SIDE
        if side == "right":
            return khepera.RIGHT_SIDE
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")

    def side_readings(self, side: str) -> np.ndarray:
        """The side sensor's readings (prox0 for left, prox5 for right)."""
        return self.columns[PROX_COLUMNS[self.side_index(side)]]

    def travel_mm(self) -> np.ndarray:
        """Distance travelled up to each sample from the wheel counters, mm (starts at 0).

        Same definition as :func:`bard_lab.detect.travel_mm` (mean of the two wheels'
        absolute advances), so sample indices convert to the positions the scoring uses.
        """
        return np.asarray(detect.travel_mm(self.wheel_counts.tolist()), dtype=float)

    def path_mm(self) -> np.ndarray:
        """True path length up to each sample from the simulator's pose, mm (starts at 0)."""
        self._need_truth("path_mm")
        x, y = self.columns["x_mm"], self.columns["y_mm"]
        if len(x) == 0:
            return np.zeros(0)
        return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])

    def beside(self, side: str) -> np.ndarray:
        """The true label beside the robot on ``side`` at each sample (simulator only)."""
        self._need_truth("beside")
        self.side_index(side)
        return self.columns[f"beside_{side}"]

    def true_openings(self, side: str, merge_samples: int = 3,
                      skip_initial: bool = False) -> list[int]:
        """Sample indices where a true door or corner comes into view on ``side`` (simulator
        only), by :func:`bard_lab.detect.opening_starts`. With ``skip_initial``, an opening
        already beside the robot at the first sample (the door a recording starts at) is left
        out: no detector can report it (sample 0 has no previous reading).

        Example: on a trace that passes office 101's door on the right,
        ``trace.beside("right")[i] == "door:101"`` for the first ``i`` returned.
        """
        return detect.opening_starts([str(v) for v in self.beside(side)], merge_samples,
                                     skip_initial=skip_initial)

    def labelled_run(self, side: str, merge_samples: int = 3,
                     skip_initial: bool = False) -> detect.LabelledRun:
        """This trace as a :class:`bard_lab.detect.LabelledRun` (side readings, travel, true
        opening starts) for :func:`bard_lab.detect.sweep_thresholds`. Simulator only.
        ``skip_initial=True`` leaves out the opening the recording starts beside (see
        :meth:`true_openings`), which would otherwise count as a miss at every threshold."""
        return detect.LabelledRun(
            readings=self.side_readings(side).tolist(), distance_mm=self.travel_mm().tolist(),
            truth=self.true_openings(side, merge_samples, skip_initial), name=self.path or "",
            stretches=self.stretch_starts())

    def stretch_starts(self) -> list[int]:
        """Sample indices reached by a turn on the spot (the wheels moved in opposite
        directions since the sample before), where the detector starts afresh when scored
        (:func:`bard_lab.detect.stretch_starts`). Works on any trace (encoders only)."""
        return detect.stretch_starts(self.wheel_counts.tolist())

    def _need_truth(self, what: str) -> None:
        if not self.has_truth:
            raise ValueError(f"{what} needs the simulator's ground truth, which this trace "
                             f"(robot {self.meta.get('robot')!r}) does not have")


# ---------------------------------------------------------------------------------------------
# Columns: names, types, checks
# ---------------------------------------------------------------------------------------------
_DTYPES: dict[str, Any] = {
    "t_s": float, **dict.fromkeys(PROX_COLUMNS, np.int16),
    **dict.fromkeys(AMBIENT_COLUMNS, np.int16),
    "count_left": np.int64, "count_right": np.int64, "cmd_left": np.int16, "cmd_right": np.int16,
    "x_mm": float, "y_mm": float, "heading_deg": float, "beside_left": object,
    "beside_right": object, "office": np.int32, "contact": np.int8,
}


def _column_names(*, ambient: bool, truth: bool) -> tuple[str, ...]:
    names = list(BASE_COLUMNS)
    if ambient:
        names[9:9] = AMBIENT_COLUMNS  # right after the proximity columns
    if truth:
        names += TRUTH_COLUMNS
    return tuple(names)


def _parse_int(text: str, lo: int, hi: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise ValueError("not a whole number") from None
    if not lo <= value <= hi:
        raise ValueError(f"out of range {lo}..{hi}")
    return value


def _parse_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError("not a number") from None
    if not math.isfinite(value):
        raise ValueError("not a finite number")
    return value


def _parse_beside(text: str) -> str:
    if not _BESIDE_RE.match(text):
        raise ValueError("expected wall, none, door:<office> or corner:<name>")
    return text


def _parse_office(text: str) -> int:
    return -1 if text == "" else _parse_int(text, 0, 10**6)


_PARSERS: dict[str, Callable[[str], Any]] = {
    "t_s": _parse_float,
    **dict.fromkeys(PROX_COLUMNS, lambda s: _parse_int(s, 0, khepera.SENSOR_MAX)),
    **dict.fromkeys(AMBIENT_COLUMNS, lambda s: _parse_int(s, 0, khepera.SENSOR_MAX)),
    "count_left": lambda s: _parse_int(s, khepera.COUNTER_MIN, khepera.COUNTER_MAX),
    "count_right": lambda s: _parse_int(s, khepera.COUNTER_MIN, khepera.COUNTER_MAX),
    "cmd_left": lambda s: _parse_int(s, -khepera.MAX_SPEED_UNITS, khepera.MAX_SPEED_UNITS),
    "cmd_right": lambda s: _parse_int(s, -khepera.MAX_SPEED_UNITS, khepera.MAX_SPEED_UNITS),
    "x_mm": _parse_float, "y_mm": _parse_float, "heading_deg": _parse_float,
    "beside_left": _parse_beside, "beside_right": _parse_beside,
    "office": _parse_office, "contact": lambda s: _parse_int(s, 0, 1),
}

_FORMATS: dict[str, Callable[[Any], str]] = {
    "t_s": lambda v: f"{v:.4f}", "x_mm": lambda v: f"{v:.2f}", "y_mm": lambda v: f"{v:.2f}",
    "heading_deg": lambda v: f"{v:.2f}",
    "office": lambda v: "" if v is None or v < 0 else str(int(v)),
    "contact": lambda v: "1" if v else "0",
    "beside_left": str, "beside_right": str,
}


def _format(name: str, value: Any) -> str:
    fmt = _FORMATS.get(name)
    return fmt(value) if fmt is not None else str(int(value))


# ---------------------------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------------------------
def library_versions(*names: str) -> dict[str, str]:
    """Versions of Python, bard_lab and the named libraries (those installed).

    Example: ``library_versions("numpy")`` -> ``{"python": "3.11.7", "bard_lab": "0.1.0",
    "numpy": "2.4.6"}``.
    """
    from . import __version__

    out = {"python": platform.python_version(), "bard_lab": __version__}
    for name in names:
        try:
            out[name] = _metadata.version(name)
        except _metadata.PackageNotFoundError:
            continue
    return out


def describe_robot(robot: Any) -> dict[str, Any]:
    """The metadata a trace records about ``robot`` (any backend).

    Simulator: ``robot: "simulated"``, world, seed, noise, baud, IR calibration. Serial: the
    robot's name with its BIOS/protocol versions, port and baud. Attributes a backend does not
    have are left out (or None).
    """
    meta: dict[str, Any] = {}
    is_sim = callable(getattr(robot, "truth", None))
    if is_sim:
        # what SimRobot.version() answers, without asking: a B command would cost simulated
        # link time, and a recorded run must be the same run as an unrecorded one
        bios, proto = khepera.VIRTUAL_VERSION
    else:
        try:
            bios, proto = robot.version()
        except Exception:  # noqa: BLE001 - an old or odd robot: record what we can
            bios, proto = None, None
    if is_sim:
        meta["robot"] = "simulated"
        world = getattr(robot, "world", None)
        meta["world"] = getattr(world, "name", world if isinstance(world, str) else None)
        meta["seed"] = getattr(robot, "seed", None)
        meta["noise"] = getattr(robot, "noise", None)
        libs = library_versions("numpy", "pymunk")
    else:
        if (bios, proto) == khepera.VIRTUAL_VERSION:
            name = "virtual Khepera (simulator over the serial protocol)"
        else:
            name = "Khepera"
        meta["robot"] = f"{name}, BIOS {bios}, protocol {proto}" if bios else name
        port = getattr(robot, "port_name", None) or getattr(robot, "port", None)
        meta["port"] = port if isinstance(port, str) else None
        meta["world"] = None
        libs = library_versions("numpy", "pyserial")
    meta["robot_version"] = [bios, proto] if bios is not None else None
    meta["backend"] = type(robot).__name__
    meta["baud"] = getattr(robot, "baud", None)
    meta["calibration"] = _calibration_of(robot)
    meta["versions"] = libs
    return meta


def _calibration_of(robot: Any) -> Any:
    """The IR calibration in force: the simulator's IR model figures (``robot.ir.cal``), or
    what a robot reports as ``calibration``/``ir_calibration`` (plain data or an object with
    ``as_dict()``/``to_dict()``), else None."""
    ir_cal = getattr(getattr(robot, "ir", None), "cal", None)  # the simulator's IR model
    if ir_cal is not None and dataclasses.is_dataclass(ir_cal):
        return json.loads(json.dumps(dataclasses.asdict(ir_cal), default=repr))
    for attr in ("calibration", "ir_calibration"):
        value = getattr(robot, attr, None)
        if value is None:
            continue
        if callable(value) and not isinstance(value, type):
            try:
                value = value()
            except TypeError:
                continue
        for conv in ("as_dict", "to_dict"):
            if hasattr(value, conv):
                value = getattr(value, conv)()
        try:
            json.dumps(value)
        except (TypeError, ValueError):
            value = repr(value)
        return value
    return None


class TraceWriter:
    """Low-level writer: the header at once, then rows one at a time, flushed after each.

    Example:
        >>> import io
        >>> buf = io.StringIO()
        >>> w = TraceWriter(buf, {"robot": "test"})
        >>> w.write_row({"t_s": 0, **{f"prox{i}": 0 for i in range(8)}, "count_left": 0,
        ...              "count_right": 0, "cmd_left": 0, "cmd_right": 0})
        >>> w.close()
        >>> buf.getvalue().splitlines()[0]
        '# bard-trace: 1'
    """

    def __init__(self, out: str | os.PathLike[str] | IO[str], meta: dict[str, Any], *,
                 ambient: bool = False, truth: bool = False, fsync: bool = False) -> None:
        self.columns = _column_names(ambient=ambient, truth=truth)
        self._own = not hasattr(out, "write")
        if self._own:
            path = Path(out)  # type: ignore[arg-type]
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file: IO[str] = open(path, "w", encoding="utf-8", newline="")  # noqa: SIM115
            self.path: str | None = str(path)
        else:
            self._file = out  # type: ignore[assignment]
            self.path = None
        self._fsync = fsync
        self.samples = 0
        self.closed = False
        header = {"robot": None, **meta}
        header.setdefault("started_utc",
                          _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))
        header.setdefault("versions", library_versions("numpy"))
        header["units"] = {c: UNITS[c] for c in self.columns}
        lines = [f"# {FORMAT_NAME}: {FORMAT_VERSION}"]
        for key, value in header.items():
            if not _KEY_RE.match(key):
                raise ValueError(f"metadata key {key!r} must be lower-case letters, digits "
                                 f"and _ (starting with a letter)")
            lines.append(f"# {key}: {json.dumps(value, ensure_ascii=False)}")
        lines.append(",".join(self.columns))
        self._file.write("\n".join(lines) + "\n")
        self._flush()

    def _flush(self) -> None:
        self._file.flush()
        if self._fsync and self._own:
            os.fsync(self._file.fileno())

    def write_row(self, row: dict[str, Any]) -> None:
        """Write one sample (a dict with every column) and flush it to disk."""
        if self.closed:
            raise ValueError("this trace is closed; start a new recording")
        try:
            text = ",".join(_format(name, row[name]) for name in self.columns)
        except KeyError as exc:
            raise ValueError(f"row is missing column {exc.args[0]!r}") from None
        self._file.write(text + "\n")
        self.samples += 1
        self._flush()

    def close(self, status: str = "complete", **extra: Any) -> None:
        """Write the ``# end:`` line (samples, status, ...) and close the file."""
        if self.closed:
            return
        self.closed = True
        try:
            end = {"samples": self.samples, "status": status, **extra}
            self._file.write(f"# end: {json.dumps(end, ensure_ascii=False)}\n")
            self._flush()
        finally:
            if self._own:
                self._file.close()


class Recorder:
    """Record a trace from any robot: one row per control step.

    Drive the robot through ``recorder.robot`` (a :class:`RecordingRobot`): each ``proximity()``
    read there writes one row with those readings, the time, the wheel counters, the last
    commanded speeds, the ambient readings if ``ambient=True`` and, in the simulator, the ground
    truth. Or call :meth:`sample` yourself once per step. Rows are flushed as they are written.
    ``on_row(row)`` is called after each row is written (a progress display, a time limit: an
    exception it raises propagates to the control code, after the row is safely on disk).

    A behaviour that reads the sensors more than once per step (averaging) should log through
    its step callback instead: ``Recorder(..., log_reads=False)`` and
    ``on_step=recorder.on_step`` (:meth:`on_step`); the speeds it sends through
    ``recorder.robot`` are still tracked.

    Leaving the ``with`` block writes the end line (status ``complete``, ``interrupted`` for
    Ctrl-C, or ``error: ...``); it does not close the robot.

    Example:
        >>> import bard_lab, tempfile, os
        >>> path = os.path.join(tempfile.mkdtemp(), "t.csv")
        >>> with bard_lab.connect("sim", seed=1, start=(101, "cw")) as robot:  # doctest: +SKIP
        ...     with Recorder(robot, path, meta={"behavior": "manual"}) as rec:
        ...         rec.robot.set_speed(4, 4)
        ...         for _ in range(10):
        ...             rec.robot.proximity(); rec.robot.sleep(0.05)
    """

    def __init__(self, robot: Robot, path: str | os.PathLike[str] | IO[str], *,
                 ambient: bool = False, truth: bool | None = None,
                 meta: dict[str, Any] | None = None, fsync: bool = False,
                 on_row: Callable[[dict[str, Any]], object] | None = None,
                 log_reads: bool = True) -> None:
        if not isinstance(robot, Robot):
            raise TypeError(f"Recorder needs a bard_lab Robot, got {type(robot).__name__}")
        self.source = robot
        has_truth = callable(getattr(robot, "truth", None))
        if truth is None:
            truth = has_truth
        elif truth and not has_truth:
            raise ValueError(f"truth=True needs a simulated robot; {type(robot).__name__} "
                             f"has no truth()")
        self.ambient = bool(ambient)
        self.truth = bool(truth)
        header = describe_robot(robot)
        header.update(meta or {})
        self._writer = TraceWriter(path, header, ambient=self.ambient, truth=self.truth,
                                   fsync=fsync)
        self.path = self._writer.path
        self.commanded: tuple[int, int] = (0, 0)
        self.last_row: dict[str, Any] | None = None
        self.on_row = on_row
        #: True: every ``proximity()`` read through :attr:`robot` writes a row. Set it False
        #: when the rows come from :meth:`on_step` or :meth:`sample` instead.
        self.log_reads = bool(log_reads)
        self.robot = RecordingRobot(robot, self)

    @property
    def samples(self) -> int:
        """Rows written so far."""
        return self._writer.samples

    @property
    def closed(self) -> bool:
        return self._writer.closed

    def sample(self, proximity: Sequence[int] | None = None,
               commanded: tuple[int, int] | None = None, *, t_s: float | None = None,
               wheel_counts: tuple[int, int] | None = None) -> dict[str, Any]:
        """Take and write one row now; returns it. ``proximity``: readings just taken (else
        they are read here); ``commanded``: the speeds in force (else the last ones sent
        through ``recorder.robot``); ``t_s`` and ``wheel_counts``: the step's own (else read
        here: on a serial robot each extra read costs link time)."""
        robot = self.source
        prox = list(robot.proximity() if proximity is None else proximity)
        if len(prox) != khepera.SENSOR_COUNT:
            raise ValueError(f"expected {khepera.SENSOR_COUNT} proximity readings, got {len(prox)}")
        if commanded is not None:
            self.commanded = (int(commanded[0]), int(commanded[1]))
        row: dict[str, Any] = {"t_s": float(robot.time if t_s is None else t_s)}
        row.update(zip(PROX_COLUMNS, prox, strict=True))
        if self.ambient:
            row.update(zip(AMBIENT_COLUMNS, robot.ambient(), strict=True))
        counts = robot.wheel_counts() if wheel_counts is None else wheel_counts
        row["count_left"], row["count_right"] = int(counts[0]), int(counts[1])
        row["cmd_left"], row["cmd_right"] = self.commanded
        if self.truth:
            t = robot.truth()  # type: ignore[attr-defined]
            row.update(x_mm=t.x_mm, y_mm=t.y_mm, heading_deg=t.heading_deg,
                       beside_left=t.left, beside_right=t.right,
                       office=-1 if t.office is None else t.office, contact=bool(t.contact))
        self._writer.write_row(row)
        self.last_row = row
        if self.on_row is not None:
            self.on_row(row)  # a progress display; may raise to end the recording
        return row

    def on_step(self, step: Any) -> None:
        """A behaviour's step callback: log one row from a control step that carries
        ``t_s``, ``proximity`` and ``wheel_counts`` (a :class:`bard_lab.behaviors.FollowSample`),
        so the row holds exactly the readings the behaviour used (averaged ones included) and
        nothing is read twice. Use it with ``log_reads=False``::

            rec = Recorder(robot, "run.csv", log_reads=False)
            follow_block(rec.robot, "right", max_s=60, on_step=rec.on_step)
        """
        self.sample(step.proximity, t_s=step.t_s, wheel_counts=tuple(step.wheel_counts))

    def close(self, status: str = "complete", **extra: Any) -> None:
        """Finish the file (end line with ``status``). The robot stays open."""
        self._writer.close(status, **extra)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: object) -> None:
        if exc_type is None:
            status = "complete"
        elif issubclass(exc_type, KeyboardInterrupt):
            status = "interrupted"
        else:
            status = f"error: {exc_type.__name__}: {exc}"
        self.close(status)


class RecordingRobot(Robot):
    """A robot that passes everything to another one and logs a trace row at each
    ``proximity()`` read (see :class:`Recorder`). Simulator extras (``truth()``, ``world``,
    ``seed``) are passed through too. Closing it finishes the trace, not the robot below.
    """

    def __init__(self, inner: Robot, recorder: Recorder) -> None:
        self._inner = inner
        self._recorder = recorder
        super().__init__()

    def __getattr__(self, name: str) -> Any:
        # only called for attributes not found normally: truth, world, seed, port, baud ...
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._inner, name)

    def __repr__(self) -> str:
        return f"<RecordingRobot of {self._inner!r} -> {self._recorder.path}>"

    def _set_speed(self, left: int, right: int) -> None:
        self._inner.set_speed(left, right)
        self._recorder.commanded = (left, right)

    def _run_move(self, left_pulses: int, right_pulses: int, speed: int) -> None:
        # the robot below runs its own moves (the simulator's on its position controller), so
        # a recorded run moves as the plain one; the move ends stopped
        try:
            self._inner._run_move(left_pulses, right_pulses, speed)
        finally:
            self._recorder.commanded = (0, 0)

    def proximity(self) -> list[int]:
        values = self._inner.proximity()
        if self._recorder.log_reads and not self._recorder.closed:
            self._recorder.sample(values)
        return values

    def ambient(self) -> list[int]:
        return self._inner.ambient()

    def wheel_counts(self) -> tuple[int, int]:
        return self._inner.wheel_counts()

    def reset_wheel_counts(self) -> None:
        self._inner.reset_wheel_counts()

    def wheel_speeds(self) -> tuple[int, int]:
        return self._inner.wheel_speeds()

    def _led(self, index: int, on: bool) -> None:
        self._inner.led(index, on)

    def version(self) -> tuple[str, str]:
        return self._inner.version()

    def sleep(self, seconds: float) -> None:
        self._inner.sleep(seconds)

    @property
    def time(self) -> float:
        return self._inner.time

    def close(self) -> None:
        # stop the motors if the robot below is still open, then finish the trace
        if self._closed:
            return
        try:
            if not self._inner.closed:
                self.stop()
        finally:
            self._closed = True
            self._close()

    def _close(self) -> None:
        self._recorder.close()


# ---------------------------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------------------------
def _lines(path: str | os.PathLike[str]) -> tuple[list[str], bool]:
    """The file's lines without terminators, and whether the last one was terminated."""
    with open(path, "rb") as f:
        data = f.read()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        # a file cut in the middle of a character (only the last 3 bytes can be one): the cut
        # line is dropped below like any unterminated line
        if exc.reason != "unexpected end of data" or exc.start < len(data) - 3:
            where = data[:exc.start].count(b"\n") + 1
            raise TraceError(f"not a text (UTF-8) file: {exc.reason} at byte {exc.start}",
                             path=path, line=where) from None
        text = data[:exc.start].decode("utf-8")
    text = text.removeprefix("\ufeff")  # a byte-order mark from a Windows editor
    if text == "":
        raise TraceError("the file is empty", path=path)
    terminated = text.endswith("\n")
    lines = text.split("\n")
    if terminated:
        lines.pop()
    return [ln[:-1] if ln.endswith("\r") else ln for ln in lines], terminated


def read_metadata(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Only the metadata of a trace file (quick: stops at the header line). Raises
    :class:`TraceError` naming the line for a file that is not a trace or a bad metadata line.

    Example: ``read_metadata("data/follow_right_bard.csv")["world"]`` -> ``"bard"``.
    """
    meta: dict[str, Any] = {}
    number = 0
    with open(path, "rb") as f:
        for number, raw in enumerate(f, start=1):
            try:
                line = raw.decode("utf-8").removeprefix("\ufeff").rstrip("\r\n")
            except UnicodeDecodeError as exc:
                raise TraceError(f"not a text (UTF-8) file: {exc.reason}", path=path,
                                 line=number) from None
            if not line.startswith("#"):
                if number == 1:
                    _check_magic("", None, path)
                break
            key, value = _parse_meta_line(line, number, path)
            if number == 1:
                _check_magic(key, value, path)
            else:
                meta[key] = value
    if number == 0:
        raise TraceError("the file is empty", path=path)
    return meta


def _parse_meta_line(line: str, number: int, path: Any) -> tuple[str, Any]:
    m = _META_RE.match(line)
    if not m:
        raise TraceError(f"expected a '# key: value' metadata line, got {line[:60]!r}",
                         path=path, line=number)
    key, raw = m.group(1), m.group(2)
    try:
        value = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise TraceError(f"the value of {key!r} is not valid JSON ({exc.msg}): {raw[:60]!r}",
                         path=path, line=number) from None
    return key, value


def _check_magic(key: str, value: Any, path: Any) -> None:
    if key != FORMAT_NAME:
        raise TraceError(f"not a BARD Lab trace: the first line must be "
                         f"'# {FORMAT_NAME}: {FORMAT_VERSION}'", path=path, line=1)
    if value != FORMAT_VERSION:
        raise TraceError(f"trace format version {value!r} is not supported (this bard_lab "
                         f"reads version {FORMAT_VERSION})", path=path, line=1)


def load_trace(path: str | os.PathLike[str]) -> Trace:
    """Load and check a trace file; raises :class:`TraceError` naming the bad line.

    A recording that was cut short loads with every complete row (``complete`` is False; a
    half-written last line is dropped and kept in ``partial_line``).

    Example:
        >>> from bard_lab.traces import load_trace
        >>> trace = load_trace("data/follow_right_bard.csv")               # doctest: +SKIP
        >>> trace.side_readings("right")[:3]                               # doctest: +SKIP
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"no trace file at {path!r}")
    lines, terminated = _lines(path)
    partial = None
    if not terminated and not _whole_end_line(lines[-1]):
        # the recorder ends every line with a newline: an unterminated last line is a cut
        # (an end line without its newline is kept when it is whole, e.g. after hand editing)
        partial = lines.pop()
        if not lines:
            raise TraceError("the file holds only a half-written first line", path=path)
    if not lines[0].startswith("#"):
        _check_magic("", None, path)
    header_no = next((i + 1 for i, ln in enumerate(lines) if not ln.startswith("#")), None)
    meta_end = len(lines) if header_no is None else header_no - 1
    meta: dict[str, Any] = {}
    for number in range(1, meta_end + 1):
        key, value = _parse_meta_line(lines[number - 1], number, path)
        if number == 1:
            _check_magic(key, value, path)
            continue
        if key == "end":
            raise TraceError("'# end:' line before the column header", path=path, line=number)
        if not _KEY_RE.match(key):
            raise TraceError(f"bad metadata key {key!r} (lower-case letters, digits, _)",
                             path=path, line=number)
        if key in meta:
            raise TraceError(f"metadata key {key!r} appears twice", path=path, line=number)
        meta[key] = value
    if header_no is None:
        if partial is not None:
            return _empty_trace(meta, path, partial)
        raise TraceError("no column header line after the metadata", path=path,
                         line=len(lines) + 1)
    if "robot" not in meta:
        raise TraceError("metadata has no 'robot' line", path=path)
    columns = _check_header(lines[header_no - 1], header_no, path)
    parsers = [_PARSERS[c] for c in columns]
    values: list[list[Any]] = [[] for _ in columns]
    end: dict[str, Any] | None = None
    last_t = -math.inf
    reader_lines = lines[header_no:]
    for offset, line in enumerate(reader_lines):
        number = header_no + 1 + offset
        if line.startswith("#"):
            key, value = _parse_meta_line(line, number, path)
            if key != "end" or offset != len(reader_lines) - 1:
                raise TraceError("comment lines are allowed only before the header and as "
                                 "the final '# end:' line", path=path, line=number)
            if not isinstance(value, dict):
                raise TraceError("the '# end:' value must be a JSON object", path=path,
                                 line=number)
            end = value
            break
        if line.strip() == "":
            raise TraceError("empty line in the data", path=path, line=number)
        fields = next(csv.reader(io.StringIO(line)))
        if len(fields) != len(columns):
            raise TraceError(f"expected {len(columns)} fields, found {len(fields)}",
                             path=path, line=number)
        for j, (text, parse) in enumerate(zip(fields, parsers, strict=True)):
            try:
                values[j].append(parse(text.strip()))
            except ValueError as exc:
                raise TraceError(f"{columns[j]} = {text!r}: {exc}", path=path,
                                 line=number) from None
        t = values[0][-1]
        if t < last_t:
            raise TraceError(f"t_s goes backwards ({t} after {last_t})", path=path, line=number)
        last_t = t
    if end is not None and end.get("samples") not in (None, len(values[0])):
        raise TraceError(f"the end line says {end.get('samples')} samples but the file holds "
                         f"{len(values[0])}", path=path, line=len(lines))
    cols = {name: np.array(v, dtype=_DTYPES[name]) for name, v in zip(columns, values,
                                                                       strict=True)}
    clean = end is not None and end.get("status", "complete") == "complete" and partial is None
    return Trace(meta=meta, columns=cols, complete=clean,
                 end=end, partial_line=partial, path=path, column_order=columns)


def _whole_end_line(line: str) -> bool:
    """True for a complete ``# end: {...}`` line (its JSON object parses)."""
    if not line.startswith("# end:"):
        return False
    try:
        return isinstance(json.loads(line[len("# end:"):]), dict)
    except json.JSONDecodeError:
        return False


def _empty_trace(meta: dict[str, Any], path: str, partial: str) -> Trace:
    """A recording cut inside its header line: metadata only, no samples."""
    if "robot" not in meta:
        raise TraceError("the file was cut inside its metadata", path=path)
    columns = _column_names(ambient=False, truth=False)
    cols = {name: np.array([], dtype=_DTYPES[name]) for name in columns}
    return Trace(meta=meta, columns=cols, complete=False, end=None, partial_line=partial,
                 path=path, column_order=columns)


def _check_header(line: str, number: int, path: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in line.split(","))
    known = set(_PARSERS)
    for name in names:
        if name not in known:
            raise TraceError(f"unknown column {name!r} in the header", path=path, line=number)
    if len(set(names)) != len(names):
        raise TraceError("a column appears twice in the header", path=path, line=number)
    for need in BASE_COLUMNS:
        if need not in names:
            raise TraceError(f"the header lacks column {need!r}", path=path, line=number)
    for group, label in ((AMBIENT_COLUMNS, "ambient"), (TRUTH_COLUMNS, "truth")):
        present = [c for c in group if c in names]
        if present and len(present) != len(group):
            missing = [c for c in group if c not in names]
            raise TraceError(f"incomplete {label} columns: missing {', '.join(missing)}",
                             path=path, line=number)
    return names


def score_trace(trace: Trace, side: str, threshold: float, tolerance_mm: float,
                rearm: float | None = None, skip_initial: bool = False) -> dict[str, Any]:
    """Run the opening detector on a simulator trace's ``side`` sensor and score it against the
    true openings (:func:`bard_lab.detect.match_openings`, distances from the encoders). The
    detector runs afresh on each stretch between turns on the spot
    (:func:`bard_lab.detect.detect_in_stretches`); every detection it makes is scored.
    With ``skip_initial=True`` the opening the robot is already beside at the first sample is
    not counted: it did not start within the recording, and no detection can be at sample 0,
    so it is a miss whatever the detector (data/README.md's figures count it).

    Returns a dict: ``detected`` (count), ``true`` (count), ``matched``, ``precision``,
    ``recall``, ``f1``, and the sample ``indices`` of the detections. A score is None when it
    is undefined (:class:`bard_lab.detect.OpeningScore`): precision with no detection, recall
    with no true opening (a trace of a robot standing still), F1 with neither.

    Example: ``score_trace(load_trace("data/follow_right_bard.csv"), "right", 150, 40)["f1"]``.
    """
    found = detect.detect_in_stretches(trace.side_readings(side).tolist(), threshold, rearm,
                                       trace.stretch_starts())
    truth = trace.true_openings(side, skip_initial=skip_initial)
    m = detect.match_openings(found, truth, tolerance_mm, trace.travel_mm().tolist())
    score = m.score
    return {"detected": len(found), "true": len(truth), "matched": len(m.matches),
            "precision": score.precision, "recall": score.recall, "f1": score.f1,
            "indices": found}


def iter_traces(paths: Iterable[str | os.PathLike[str]]) -> Iterable[Trace]:
    """Load several traces, one at a time."""
    for p in paths:
        yield load_trace(p)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m bard_lab.traces FILE...``: check trace files and print a summary line each."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args:
        print("usage: python -m bard_lab.traces FILE.csv [...]  (checks and summarises traces)")
        return 2
    status = 0
    for p in args:
        try:
            print(load_trace(p))
        except (TraceError, FileNotFoundError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            status = 1
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
