"""``bard-lab record``: drive a robot with a behaviour and record a sensor trace.

Examples::

    bard-lab record --robot sim --behavior follow-wall --side right --world bard --seed 0 \\
        --seconds 60 --out right.csv
    bard-lab record --robot /dev/ttyUSB0 --behavior manual --speed 0 0 --seconds 20 --out hand.csv

Seconds are simulated seconds in the simulator (a 60 s run takes a few seconds) and wall-clock
seconds on a serial robot. The trace is written row by row (format: docs/traces.md), so Ctrl-C
or an unplugged robot still leaves a file with every sample taken before the cut.

Behaviours:

- ``follow-wall``: follow the wall on ``--side`` round the office block: past doors, round
  outside corners and at inside corners (bard_lab.behaviors.follow_block); one row per
  control step, with the readings the behaviour used;
- ``find-wall``: the paper's search (turn, move forward) until a wall is in view, then follow it
  as above for the rest of the time;
- ``manual``: no behaviour: the motors run at ``--speed LEFT RIGHT`` (default 0 0: the robot
  stands still, and you may move it, or things around it, by hand) and the sensors are logged
  every ``--period`` seconds.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import signal
import sys
import threading
from dataclasses import asdict
from pathlib import Path
from typing import Any

HELP = "record a sensor trace from the simulator or a robot on a serial port"

BEHAVIORS = ("follow-wall", "find-wall", "manual")


#: How long past --seconds a behaviour may run to finish what it is doing (a corner turn).
_BACKSTOP_S = 15.0


class _TimeUp(Exception):  # noqa: N818 - not an error: the recording's time is over
    """Raised from the row callback when the recording's time is over."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = __doc__.split("Behaviours:", 1)[1].strip() if __doc__ else None
    parser.add_argument("--robot", default="sim", metavar="sim|PORT",
                        help="'sim' (default) or a serial port / pyserial URL of a Khepera")
    parser.add_argument("--behavior", "--behaviour", dest="behavior", default="follow-wall",
                        choices=BEHAVIORS, help="what the robot does (default follow-wall)")
    parser.add_argument("--side", default="right", choices=("left", "right"),
                        help="side the wall is on: right = clockwise round the block, "
                        "left = counter-clockwise (default right)")
    parser.add_argument("--world", default=None,
                        help="simulator world: a shipped name (bard, bard8, lshape) or a .json "
                        "file (default bard)")
    parser.add_argument("--seed", type=int, default=None, help="simulator seed (default 0)")
    parser.add_argument("--seconds", type=float, default=60.0,
                        help="length of the recording: simulated seconds in the simulator, "
                        "wall-clock seconds on a serial robot (default 60)")
    parser.add_argument("--out", required=True, help="trace file to write (CSV)")
    parser.add_argument("--start", type=int, default=None, metavar="OFFICE",
                        help="simulator: start in the corridor beside this office's door, "
                        "facing clockwise for --side right, counter-clockwise for left "
                        "(default: the world's first office)")
    parser.add_argument("--pose", type=float, nargs=3, default=None,
                        metavar=("X_MM", "Y_MM", "HEADING_DEG"),
                        help="simulator: start at this pose instead of --start")
    parser.add_argument("--no-noise", dest="noise", action="store_false", default=None,
                        help="simulator: turn sensor and motor noise off")
    parser.add_argument("--speed", type=int, nargs=2, default=(0, 0),
                        metavar=("LEFT", "RIGHT"),
                        help="manual: wheel speeds in speed units (1 unit = 8 mm/s)")
    parser.add_argument("--period", type=float, default=0.05,
                        help="manual: seconds between samples (default 0.05)")
    parser.add_argument("--ambient", action="store_true",
                        help="also log the 8 ambient-light readings")
    parser.add_argument("--baud", type=int, default=None,
                        help="serial link speed (default 9600; the simulator models its "
                        "link time too)")
    parser.add_argument("--calibration", default=None, metavar="JSON_FILE",
                        help="a JSON file describing the robot's IR calibration, stored in "
                        "the trace's metadata")
    parser.add_argument("--quiet", action="store_true", help="no progress display")


class Terminated(KeyboardInterrupt):  # noqa: N818 - an interruption, like Ctrl-C
    """SIGTERM (``kill PID``, ``timeout``): handled like Ctrl-C, the robot stopped and the
    trace finished; the exit status is then 143."""


class _CtrlC:
    """Ctrl-C (SIGINT) and SIGTERM raise KeyboardInterrupt (:class:`Terminated` for SIGTERM),
    so the robot is stopped and the trace finished either way. The signal is also remembered:
    a KeyboardInterrupt that lands inside a pymunk callback is swallowed there ("Exception
    ignored from cffi callback"), so the recorder checks this flag at every row and raises it
    again."""

    def __init__(self) -> None:
        self.pressed = False
        self.error: type[KeyboardInterrupt] = KeyboardInterrupt
        self._old: dict[int, Any] = {}

    def _handler(self, signum: int, frame: Any) -> None:
        self.pressed = True
        self.error = Terminated if signum == signal.SIGTERM else KeyboardInterrupt
        raise self.error

    def __enter__(self) -> _CtrlC:
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                try:
                    self._old[signum] = signal.signal(signum, self._handler)
                except (ValueError, OSError):  # not allowed here (embedded interpreter)
                    continue
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, old in self._old.items():
            signal.signal(signum, old)
        self._old = {}


class UsageError(ValueError):
    """The command line asks for something impossible (found before anything is recorded)."""


def _check_target(args: argparse.Namespace) -> None:
    """Simulator options on a serial robot are a mistake; fill in the simulator defaults."""
    sim_only = {"--world": args.world, "--seed": args.seed, "--start": args.start,
                "--pose": args.pose, "--no-noise": args.noise}
    if args.robot != "sim":
        given = [name for name, value in sim_only.items() if value is not None]
        if given:
            raise UsageError(f"{', '.join(given)}: simulator options, but --robot is the "
                             f"serial port {args.robot!r}")
        return
    args.world = "bard" if args.world is None else args.world
    args.seed = 0 if args.seed is None else args.seed
    args.noise = True if args.noise is None else args.noise
    if args.pose is not None and args.start is not None:
        raise UsageError("give --start OFFICE or --pose X Y HEADING, not both")


def _check_options(args: argparse.Namespace) -> Any:
    """Every check that needs no robot; returns the --calibration file's contents (or None).
    Raises :class:`UsageError` naming the option."""
    from bard_lab import khepera

    _check_target(args)
    if not math.isfinite(args.seconds) or args.seconds <= 0:
        raise UsageError(f"--seconds must be a positive number, got {args.seconds:g}")
    if not math.isfinite(args.period) or args.period <= 0:
        raise UsageError(f"--period must be a positive number of seconds, got {args.period:g}")
    for v in args.speed:
        if abs(v) > khepera.MAX_SPEED_UNITS:
            raise UsageError(f"--speed {v} is out of range -{khepera.MAX_SPEED_UNITS}.."
                             f"{khepera.MAX_SPEED_UNITS} speed units")
    if args.behavior != "manual" and tuple(args.speed) != (0, 0):
        raise UsageError("--speed is for --behavior manual only")
    if args.baud is not None and args.baud <= 0:
        raise UsageError(f"--baud must be a positive rate such as {khepera.DEFAULT_BAUD}, "
                         f"got {args.baud}")
    if args.pose is not None and not all(math.isfinite(v) for v in args.pose):
        raise UsageError(f"--pose needs three finite numbers, got {args.pose}")
    out = Path(args.out)
    if out.is_dir():
        raise UsageError(f"--out {args.out} is a directory; give a file name")
    parent = next((p for p in out.absolute().parents if p.exists()), None)
    if parent is not None and not parent.is_dir():
        raise UsageError(f"--out {args.out}: {parent} is not a directory")
    if args.calibration is None:
        return None
    try:
        return json.loads(Path(args.calibration).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UsageError(f"--calibration {args.calibration}: {exc}") from None


def _connect(args: argparse.Namespace) -> Any:
    from bard_lab import connect

    options: dict[str, Any] = {}
    if args.baud is not None:
        options["baud"] = args.baud
    if args.robot != "sim":
        return connect(args.robot, **options)
    options.update(world=args.world, seed=args.seed, noise=args.noise)
    if args.pose is not None:
        options["pose"] = tuple(args.pose)
    else:
        from bard_lab.world import World

        world = World.load(args.world)
        if not world.offices:
            raise ValueError(f"world {world.name!r} has no offices; give --pose X Y HEADING")
        office = world.offices[0] if args.start is None else args.start
        options["start"] = (office, "cw" if args.side == "right" else "ccw")
    return connect("sim", **options)


class _Progress:
    """A one-line progress display on stderr (redrawn in place on a terminal)."""

    def __init__(self, seconds: float, side_sensor: int, quiet: bool) -> None:
        self.seconds = seconds
        self.sensor = side_sensor
        self.quiet = quiet
        self.tty = sys.stderr.isatty()
        self.samples = 0
        self.t_s = 0.0
        self._last_shown = -1.0
        self._shown_samples = 0
        self._row: dict[str, Any] | None = None

    def update(self, t_s: float, row: dict[str, Any]) -> None:
        self.samples += 1
        self.t_s = t_s
        self._row = row
        if self.quiet:
            return
        # a terminal redraws one line in place; a log gets about ten lines (and the final
        # state from done(), also when a corner turn runs on past --seconds)
        step = 0.2 if self.tty else max(self.seconds / 10, 1.0)
        if self._shown_samples and t_s - self._last_shown < step:
            return
        self._show()

    def _show(self) -> None:
        from bard_lab import khepera

        row = self._row
        self._last_shown = self.t_s
        self._shown_samples = self.samples
        frac = min(1.0, self.t_s / self.seconds) if self.seconds > 0 else 1.0
        bar = "#" * round(20 * frac)
        beside = ""
        key = "beside_right" if self.sensor == khepera.RIGHT_SIDE else "beside_left"
        if key in row:
            beside = f"  beside: {row[key]}"
        text = (f"[{bar:<20}] {self.t_s:6.1f}/{self.seconds:g} s  {self.samples} samples  "
                f"prox{self.sensor}={row[f'prox{self.sensor}']:4d}{beside}")
        if self.tty:
            sys.stderr.write("\r" + text.ljust(90))
        else:
            sys.stderr.write(text + "\n")
        sys.stderr.flush()

    def done(self) -> None:
        """Show the final state (if the last row was not shown yet) and end the line."""
        if self.quiet:
            return
        if self._row is not None and self._shown_samples != self.samples:
            self._show()
        if self.tty:
            sys.stderr.write("\n")
            sys.stderr.flush()


def record(args: argparse.Namespace, argv_text: str | None = None) -> tuple[str, int]:
    """Run one recording as the command line asks; returns (path, samples). Raises on errors
    (the trace keeps every sample taken before them)."""
    from bard_lab import khepera
    from bard_lab.behaviors import WallFollowParams, find_wall, follow_block
    from bard_lab.errors import RobotError
    from bard_lab.traces import Recorder

    calibration = _check_options(args)
    params = WallFollowParams()
    meta: dict[str, Any] = {
        "behavior": args.behavior, "side": args.side, "seconds": args.seconds,
        "command": argv_text,
    }
    if args.behavior == "manual":
        meta.update(speed_units=list(args.speed), period_s=args.period)
    else:
        meta["params"] = asdict(params)
    sensor = khepera.RIGHT_SIDE if args.side == "right" else khepera.LEFT_SIDE
    progress = _Progress(args.seconds, sensor, args.quiet)
    try:
        robot = _connect(args)
    except (ValueError, TypeError, OSError, RobotError) as exc:
        where = "the simulator" if args.robot == "sim" else args.robot
        raise UsageError(f"cannot connect to {where}: {exc}") from exc
    try:
        if args.robot == "sim":
            meta["start"] = list(args.pose) if args.pose is not None else None
            if args.pose is None:
                meta["start_office"] = args.start if args.start is not None \
                    else robot.world.offices[0]
        if calibration is not None:
            meta["calibration"] = calibration
        t0 = robot.time
        end_s = t0 + args.seconds
        # rows at or past this time end the recording; follow_block keeps its own time limit,
        # so while it runs this is only a backstop (a corner turn in progress at the end)
        limit = {"s": end_s}

        def on_row(row: dict[str, Any]) -> None:
            if ctrl_c.pressed:
                raise ctrl_c.error
            progress.update(row["t_s"] - t0, row)
            if row["t_s"] >= limit["s"]:
                raise _TimeUp

        with _CtrlC() as ctrl_c, Recorder(robot, args.out, ambient=args.ambient, meta=meta,
                                          on_row=on_row) as rec:
            bot = rec.robot
            extra: dict[str, Any] = {}
            try:
                if args.behavior == "manual":
                    bot.set_speed(*args.speed)
                    while True:
                        bot.proximity()
                        bot.sleep(args.period)
                else:
                    if args.behavior == "find-wall":
                        # one proximity read per search step: each read is a row
                        found = find_wall(bot, args.side, params)
                        extra["wall_found"] = bool(found.found)
                    # wall following averages several reads per step: log its steps instead
                    rec.log_reads = False
                    limit["s"] = end_s + _BACKSTOP_S
                    run = follow_block(bot, args.side, max_s=max(0.0, end_s - bot.time),
                                       params=params, on_step=rec.on_step)
                    extra["stopped"] = run.reason
                    extra["places"] = [e.kind for e in run.places]
            except _TimeUp:
                extra["stopped"] = "time_limit"
            finally:
                try:
                    robot.stop()
                except Exception:  # noqa: BLE001 - an unplugged robot: the first error matters
                    pass
            rec.close("complete", **extra)
        return rec.path or args.out, rec.samples
    finally:
        progress.done()
        robot.close()


def run(args: argparse.Namespace) -> int:
    """Exit codes: 0 recorded; 2 a usage error (a bad option, a robot that cannot be reached;
    nothing recorded); 1 the recording failed part way (the file keeps the samples taken);
    130 Ctrl-C, 143 SIGTERM (the robot stopped, the file keeps the samples taken)."""
    try:
        _check_options(args)
        argv_text = "bard-lab record " + " ".join(shlex.quote(a) for a in _argv(args))
        path, samples = record(args, argv_text)
    except KeyboardInterrupt as exc:
        if isinstance(exc, Terminated):
            print(f"terminated (SIGTERM): the samples taken so far are in {args.out}",
                  file=sys.stderr)
            return 128 + signal.SIGTERM
        if Path(args.out).exists():
            print(f"interrupted: the samples taken so far are in {args.out}", file=sys.stderr)
        else:
            print("interrupted before the recording started", file=sys.stderr)
        return 130
    except UsageError as exc:
        print(f"bard-lab record: error: {exc}\n(see bard-lab record --help)", file=sys.stderr)
        return 2
    except (ValueError, TypeError, OSError) as exc:
        print(f"bard-lab record: {exc}", file=sys.stderr)
        if Path(args.out).exists():
            print(f"(the samples taken before the error are in {args.out})", file=sys.stderr)
        return 1
    except Exception as exc:  # noqa: BLE001 - robot errors: say so, keep the partial trace
        print(f"bard-lab record: {type(exc).__name__}: {exc}", file=sys.stderr)
        if Path(args.out).exists():
            print(f"(the samples taken before the error are in {args.out})", file=sys.stderr)
        return 1
    print(f"recorded {samples} samples to {path}")
    return 0


def _argv(args: argparse.Namespace) -> list[str]:
    """The options of this recording, as a command line that repeats it."""
    out = ["--robot", args.robot, "--behavior", args.behavior, "--side", args.side]
    if args.robot == "sim":
        out += ["--world", args.world, "--seed", str(args.seed)]
        if args.pose is not None:
            out += ["--pose", *(f"{v:g}" for v in args.pose)]
        elif args.start is not None:
            out += ["--start", str(args.start)]
        if not args.noise:
            out.append("--no-noise")
    out += ["--seconds", f"{args.seconds:g}"]
    if args.behavior == "manual":
        out += ["--speed", *(str(v) for v in args.speed), "--period", f"{args.period:g}"]
    if args.ambient:
        out.append("--ambient")
    if args.baud is not None:
        out += ["--baud", str(args.baud)]
    if args.calibration is not None:
        out += ["--calibration", args.calibration]
    out += ["--out", args.out]
    return out
