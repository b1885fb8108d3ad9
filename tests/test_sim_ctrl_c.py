"""Ctrl-C always reaches a script driving the simulated robot, even while pymunk runs Python
callbacks from C (where a KeyboardInterrupt would otherwise be printed and swallowed)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

SCRIPT = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)  # even if started with SIGINT ignored
import bard_lab
robot = bard_lab.connect("sim", seed=0, noise=False, pose=(300.0, 700.0, 80.0), baud=0)
robot.set_speed(20, 21)          # push into the outer wall: pymunk resolves contacts every step
print("ready", flush=True)
try:
    while True:
        robot.sleep(0.5)
        robot.proximity()
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(3)
"""


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals only")
def test_ctrl_c_is_never_swallowed_while_the_robot_pushes_against_a_wall():
    # Without the fix about half of these runs kept going after Ctrl-C.
    for attempt in range(6):
        proc = subprocess.Popen([sys.executable, "-c", SCRIPT], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        try:
            assert proc.stdout.readline().strip() == "ready"
            time.sleep(0.2 + 0.05 * attempt)
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        assert proc.returncode == 3, f"run {attempt}: Ctrl-C was lost\n{err}"
        assert out.strip() == "interrupted"
