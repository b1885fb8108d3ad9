"""Proximity reads per second through KRobot over the virtual Khepera's pty.

For each line rate (``--baud 0``, 9600 and 38400 by default) this starts ``bard-lab serve --pty
--baud B`` in its own process, connects a KRobot to the printed device, and calls
``robot.proximity()`` as fast as it can for ``--seconds``. With baud emulation it also prints
the rate the line itself allows: ``baud / (11 bits * bytes per transaction)``, where the bytes
are the ``N`` command and the replies actually received (8N2: 1 start, 8 data, 2 stop bits).

Targets (issue 3): at least 2000 reads/s with ``--baud 0``; at least 95% of the line's limit
with baud emulation.

    $ python benchmarks/serial_roundtrip.py
    $ python benchmarks/serial_roundtrip.py --bauds 0 115200 --seconds 5
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

from bard_lab import khepera
from bard_lab.protocol import KHEPERA
from bard_lab.serial_robot import KRobot

TARGET_READS_S_NO_DELAY = 2000
TARGET_LINE_FRACTION = 0.95


def measure(baud: int, seconds: float) -> tuple[float, float, float]:
    """(reads per second, the median read's rate, mean bytes per transaction) at one rate."""
    server = subprocess.Popen(
        [sys.executable, "-m", "bard_lab.cli", "serve", "--pty", "--baud", str(baud),
         "--seed", "0"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )
    try:
        device = server.stdout.readline().strip()
        robot = KRobot(device, baud=baud or khepera.DEFAULT_BAUD, timeout_s=1.0)
        command_bytes = len(KHEPERA.encode_command("N"))
        for _ in range(20):  # warm up
            robot.proximity()
        n = 0
        reply_bytes = 0
        durations = []
        t0 = time.perf_counter()
        end = t0 + seconds
        now = t0
        while now < end:
            values = robot.proximity()
            t = time.perf_counter()
            durations.append(t - now)
            now = t
            reply_bytes += len(KHEPERA.encode_reply("N", values))
            n += 1
        elapsed = now - t0
        robot.close()
    finally:
        server.terminate()
        server.wait(10)
    return n / elapsed, 1.0 / statistics.median(durations), command_bytes + reply_bytes / n


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bauds", type=int, nargs="+", default=[0, 9600, 38400])
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args(argv)
    ok = True
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"# {args.seconds:g} s per rate; {os.cpu_count()} CPUs, load average {load:.2f} "
          f"(other processes delay every wake-up, and each read needs three)")
    print(f"{'baud':>7}  {'reads/s':>9}  {'median/s':>9}  {'bytes/txn':>9}  "
          f"{'line limit/s':>12}  {'of limit':>8}  {'median':>7}  target (on reads/s)")
    for baud in args.bauds:
        rate, median_rate, txn_bytes = measure(baud, args.seconds)
        if baud == 0:
            passed = rate >= TARGET_READS_S_NO_DELAY
            print(f"{baud:>7}  {rate:>9.0f}  {median_rate:>9.0f}  {txn_bytes:>9.1f}  "
                  f"{'-':>12}  {'-':>8}  {'-':>7}  "
                  f">= {TARGET_READS_S_NO_DELAY}/s: {'met' if passed else 'MISSED'}")
        else:
            limit = baud / (khepera.BITS_PER_CHAR * txn_bytes)
            fraction = rate / limit
            passed = fraction >= TARGET_LINE_FRACTION
            print(f"{baud:>7}  {rate:>9.1f}  {median_rate:>9.1f}  {txn_bytes:>9.1f}  "
                  f"{limit:>12.1f}  {fraction:>8.1%}  {median_rate / limit:>7.1%}  "
                  f">= {TARGET_LINE_FRACTION:.0%}: {'met' if passed else 'MISSED'}")
        ok = ok and passed
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
