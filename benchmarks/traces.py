"""Trace recorder and loader figures: time per row written (flushed), load speed, file size.

    python benchmarks/traces.py

Prints the figures; no targets are asserted here (the issue sets none for traces), but a
recorder that costs more than a fraction of a control step (about 90 ms at 9600 baud) would
slow the robot down, so the per-row cost is what matters.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from bard_lab.robot import Robot
from bard_lab.traces import Recorder, load_trace

REPO = Path(__file__).resolve().parent.parent


class _Still(Robot):
    """A robot that costs nothing, so only the recorder is timed."""

    def __init__(self) -> None:
        self._t = 0.0
        super().__init__()

    def _set_speed(self, left: int, right: int) -> None: ...
    def proximity(self) -> list[int]:
        return [512, 3, 0, 7, 20, 800, 1, 0]
    def ambient(self) -> list[int]:
        return [500] * 8
    def wheel_counts(self) -> tuple[int, int]:
        return (123456, 123400)
    def reset_wheel_counts(self) -> None: ...
    def wheel_speeds(self) -> tuple[int, int]:
        return (5, 5)
    def _led(self, index: int, on: bool) -> None: ...
    def version(self) -> tuple[str, str]:
        return ("5.02", "5.01")
    def sleep(self, seconds: float) -> None:
        self._t += seconds
    @property
    def time(self) -> float:
        self._t += 0.087
        return self._t
    def _close(self) -> None: ...


def main() -> None:
    rows = 20_000
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.csv"
        robot = _Still()
        with Recorder(robot, path, ambient=True) as rec:
            t0 = time.perf_counter()
            for _ in range(rows):
                rec.robot.proximity()
            write_s = time.perf_counter() - t0
        size = path.stat().st_size
        t0 = time.perf_counter()
        trace = load_trace(path)
        load_s = time.perf_counter() - t0
        robot.close()
    assert len(trace) == rows
    print(f"recorder: {write_s / rows * 1e6:.1f} us per row (written and flushed), "
          f"{rows} rows with ambient")
    print(f"loader:   {rows / load_s:,.0f} rows/s ({load_s:.2f} s for {rows} rows)")
    print(f"size:     {size / rows:.0f} bytes per row with ambient, no truth")
    shipped = sorted((REPO / "data").glob("*.csv"))
    if shipped:
        biggest = max(shipped, key=lambda p: p.stat().st_size)
        t0 = time.perf_counter()
        big = load_trace(biggest)
        dt = time.perf_counter() - t0
        total = sum(p.stat().st_size for p in shipped)
        print(f"data/:    {len(shipped)} traces, {total / 1024:.0f} KiB; largest {biggest.name} "
              f"{biggest.stat().st_size / 1024:.0f} KiB, {len(big)} rows, loads in "
              f"{dt * 1000:.0f} ms ({biggest.stat().st_size / len(big):.0f} bytes per row "
              f"with truth)")


if __name__ == "__main__":
    main()
