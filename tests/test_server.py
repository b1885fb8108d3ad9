"""The virtual Khepera: the engine command by command (on a hand-driven clock), its framing,
both transports at the byte level (raw sockets and pty file descriptors, no KRobot), one client
at a time, stopping on disconnect, seeded fuzzing, and the ``bard-lab serve`` command.
"""

from __future__ import annotations

import os
import random
import select
import signal
import socket
import subprocess
import sys
import time

import pytest

from bard_lab import khepera
from bard_lab.protocol import KHEPERA
from bard_lab.sim.robot import SimRobot
from bard_lab.sim.server import (
    KheperaEngine,
    LineFramer,
    PositionMove,
    PtyServer,
    TcpServer,
    start_in_thread,
)


class Clock:
    """A clock the test moves by hand."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def eng():
    clock = Clock()
    engine = KheperaEngine(SimRobot(seed=3, noise=False, start=(101, "cw"), baud=0), clock=clock)
    engine.clock_ = clock
    yield engine
    engine.close()


def ask(engine: KheperaEngine, line: str) -> str:
    return engine.handle(line.encode()).decode()


def values(engine: KheperaEngine, line: str) -> tuple:
    return KHEPERA.parse_reply(line[0], engine.handle(line.encode()))


# ---- the engine, command by command ---------------------------------------------------------
def test_b_answers_the_virtual_version(eng):
    assert ask(eng, "B") == "b,{},{}\r\n".format(*khepera.VIRTUAL_VERSION)


def test_d_e_h_drive_in_real_time(eng):
    assert ask(eng, "D,10,10") == "d\r\n"
    eng.clock_.t += 1.0
    assert values(eng, "H") == (1000, 1000)  # 10 units = 1000 pulses/s, noise off
    assert values(eng, "E") == (10, 10)
    assert ask(eng, "D,0,0") == "d\r\n"
    eng.clock_.t += 0.5
    assert values(eng, "H") == (1000, 1000)
    assert values(eng, "E") == (0, 0)


def test_g_sets_the_counters(eng):
    assert ask(eng, "G,100,-50") == "g\r\n"
    assert values(eng, "H") == (100, -50)
    ask(eng, "D,5,-5")
    eng.clock_.t += 0.2
    assert values(eng, "H") == (200, -150)
    ask(eng, "G,0,0")
    assert values(eng, "H") == (0, 0)


def test_c_moves_to_the_target_with_the_j_profile(eng):
    assert ask(eng, "J,10,64,10,64") == "j\r\n"
    assert ask(eng, "C,800,-800") == "c\r\n"  # spin on the spot
    top = 0
    status_moving = values(eng, "K")
    assert status_moving[0] == 0 and status_moving[1] == 0  # moving, position mode
    for _ in range(200):  # 4 s in 20 ms steps
        eng.clock_.t += 0.02
        top = max(top, max(abs(v) for v in values(eng, "E")))
    left, right = values(eng, "H")
    assert abs(left - 800) <= 1 and abs(right + 800) <= 1
    assert top == 10  # cruises at J's max speed, no faster
    k = values(eng, "K")
    assert (k[0], k[1], k[3], k[4]) == (1, 0, 1, 0)  # at target, position mode
    assert not eng.busy()


def test_c_profile_accelerates_as_j_says():
    move = PositionMove((10_000, 10_000), (20, 64, 20, 4))
    speeds = [move.step((0, 0)) for _ in range(40)]
    # 64 J units = 200 mm/s^2 = 25 units/s: 0.25 units per 10 ms step (KiKS's unit)
    assert speeds[0] == (0.25, 0.25 / 16)
    assert speeds[39][0] == pytest.approx(10.0)
    assert PositionMove((5, 5), (20, 64, 20, 64)).done((5, 5))
    assert not PositionMove((5, 5), (20, 64, 20, 64)).done((5, 4))  # stops on the target


def test_d_after_c_is_speed_mode(eng):
    ask(eng, "C,10000,10000")
    eng.clock_.t += 0.1
    ask(eng, "D,3,3")
    eng.clock_.t += 0.5
    k = values(eng, "K")
    assert k[1] == 1 and k[4] == 1 and values(eng, "E") == (3, 3)


def test_l_switches_and_toggles(eng):
    assert ask(eng, "L,0,1") == "l\r\n"
    assert eng.robot.leds == [True, False]
    ask(eng, "L,1,2")
    ask(eng, "L,0,2")
    assert eng.robot.leds == [False, True] and eng.leds == [0, 1]


def test_n_and_o_are_the_simulated_sensors(eng):
    twin = SimRobot(seed=3, noise=False, start=(101, "cw"), baud=0)
    assert values(eng, "N") == tuple(twin.proximity())
    ambient = values(eng, "O")
    assert all(abs(v - khepera.AMBIENT_DARK) < 60 for v in ambient)
    twin.close()


def test_p_drives_by_duty(eng):
    assert ask(eng, "P,255,-255") == "p\r\n"
    eng.clock_.t += 0.1
    assert values(eng, "E") == (khepera.MAX_SPEED_UNITS, -khepera.MAX_SPEED_UNITS)


def test_a_f_stored_i_r_w_plausible(eng):
    assert ask(eng, "A,1,2,3") == "a\r\n" and eng.speed_pid == (1, 2, 3)
    assert ask(eng, "F,4,5,6") == "f\r\n" and eng.position_pid == (4, 5, 6)
    for ch in range(khepera.ADC_CHANNELS):
        assert 0 <= values(eng, f"I,{ch}")[0] <= 1023
    assert values(eng, "R,32") == (0,)
    assert ask(eng, "W,7,32") == "w\r\n"
    assert values(eng, "R,32") == (7,)


@pytest.mark.parametrize("line,answer", [
    ("T,1,B", "z,Turret order not supported\r\n"),
    ("X", "z,Command not found\r\n"), ("d,1,1", "z,Command not found\r\n"),
    ("D,1", "z,Protocol error\r\n"), ("D,1,200", "z,Protocol error\r\n"),
    ("I,6", "z,Protocol error\r\n"), ("N,1", "z,Protocol error\r\n"),
    ("D,1,x", "z,Protocol error\r\n"), ("\x00\xff", "z,Protocol error\r\n"),
])
def test_errors(eng, line, answer):
    assert eng.handle(line.encode("latin-1")).decode() == answer
    assert ask(eng, "B").startswith("b,")  # and it still works


def test_disconnect_stops_a_moving_robot(eng):
    ask(eng, "D,20,20")
    eng.clock_.t += 0.3
    eng.disconnect()
    h = values(eng, "H")
    eng.clock_.t += 1.0
    assert values(eng, "H") == h and values(eng, "E") == (0, 0)
    ask(eng, "C,99999,99999")
    eng.clock_.t += 0.3
    eng.disconnect()
    h = values(eng, "H")
    eng.clock_.t += 1.0
    assert values(eng, "H") == h


def test_engine_survives_seeded_random_lines(eng):
    """Any line gets exactly one reply line; when the line is a valid command, the reply
    parses as its answer."""
    rng = random.Random(7)
    alphabet = b"ABCDEFGHIJKLNOPRTWXZabdn0123456789,,,,---  \x00\xff"
    for _ in range(3000):
        line = bytes(rng.choice(alphabet) for _ in range(rng.randint(0, 14)))
        reply = eng.handle(line)
        assert reply.endswith(b"\r\n") and reply.count(b"\n") == 1
        try:
            letter, _ = KHEPERA.parse_command(line)
        except ValueError:
            assert KHEPERA.is_error_reply(reply)
            continue
        if letter != "T":
            KHEPERA.parse_reply(letter, reply)
        eng.clock_.t += 0.001
    ask(eng, "D,0,0")


def test_an_internal_error_is_answered_and_reported(eng, capsys):
    def broken() -> tuple:
        raise ZeroDivisionError("bug")

    eng._handlers["E"] = broken
    assert ask(eng, "E") == "z,Protocol error\r\n"
    assert "internal error answering b'E'" in capsys.readouterr().err
    assert ask(eng, "B").startswith("b,")


def test_engine_needs_a_linkless_simrobot():
    robot = SimRobot(seed=0, baud=9600)
    with pytest.raises(ValueError, match="baud=0"):
        KheperaEngine(robot)
    robot.close()


# ---- framing ---------------------------------------------------------------------------------
def test_framer_takes_cr_lf_or_both_as_one_end():
    f = LineFramer()
    assert [x[1] for x in f.feed(b"N\rH\nE\r\n\r\nB")] == [b"N", b"H", b"E"]
    assert [x[1] for x in f.feed(b",1\n")] == [b"B,1"]


def test_framer_drops_an_overlong_line_with_one_error():
    f = LineFramer(max_chars=10)
    assert f.feed(b"X" * 25) == []
    assert f.feed(b"YYY") == []
    assert f.feed(b"\nN\n") == [(0, None), (2, b"N")]


# ---- transports at the byte level --------------------------------------------------------
@pytest.fixture
def tcp():
    server = TcpServer(KheperaEngine.create(seed=1, noise=False), port=0, baud=0)
    thread = start_in_thread(server)
    yield server
    server.close()
    thread.join(2)


@pytest.fixture
def pty():
    server = PtyServer(KheperaEngine.create(seed=1, noise=False), baud=0)
    thread = start_in_thread(server)
    yield server
    server.close()
    thread.join(2)


def _tcp_client(server: TcpServer) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", server.port), timeout=2)
    return sock


def _read_lines(read, n: int, timeout_s: float = 2.0) -> list[bytes]:
    buf = b""
    end = time.monotonic() + timeout_s
    while buf.count(b"\n") < n and time.monotonic() < end:
        buf += read()
    return buf.splitlines(keepends=True)


def test_tcp_wire_format_and_pipelining(tcp):
    assert tcp.connect_string == f"socket://127.0.0.1:{tcp.port}"
    with _tcp_client(tcp) as sock:
        sock.sendall(b"B\r\nN\nH\rE\n")
        lines = _read_lines(lambda: sock.recv(4096), 4)
    assert lines[0] == b"b,0.00,5.01\r\n"
    assert [ln[:2] for ln in lines[1:]] == [b"n,", b"h,", b"e,"]
    assert all(ln.endswith(b"\r\n") for ln in lines)


def _open_pty(server: PtyServer) -> int:
    fd = os.open(server.connect_string, os.O_RDWR | os.O_NOCTTY)
    return fd


def _pty_read(fd: int) -> bytes:
    ready, _, _ = select.select([fd], [], [], 0.2)
    return os.read(fd, 4096) if ready else b""


def test_pty_wire_format(pty):
    assert pty.connect_string.startswith("/dev/")
    fd = _open_pty(pty)
    try:
        os.write(fd, b"B\nD,5,5\n")
        assert _read_lines(lambda: _pty_read(fd), 2) == [b"b,0.00,5.01\r\n", b"d\r\n"]
    finally:
        os.close(fd)


def _speeds_after_reconnect(open_client, write, read) -> tuple:
    client = open_client()
    try:
        write(client, b"H\n")
        h1 = _read_lines(lambda: read(client), 1)[0]
        time.sleep(0.3)
        write(client, b"H\nE\n")
        h2, e = _read_lines(lambda: read(client), 2)
        return h1, h2, e
    finally:
        if isinstance(client, int):
            os.close(client)
        else:
            client.close()


def test_tcp_client_that_leaves_while_driving_stops_the_robot(tcp):
    with _tcp_client(tcp) as sock:
        sock.sendall(b"D,30,30\n")
        assert _read_lines(lambda: sock.recv(4096), 1) == [b"d\r\n"]
        time.sleep(0.1)
    time.sleep(0.2)
    h1, h2, e = _speeds_after_reconnect(
        lambda: _tcp_client(tcp), lambda c, d: c.sendall(d), lambda c: c.recv(4096))
    assert h1 == h2 and e == b"e,0,0\r\n"
    assert tcp.clients_served == 2


def test_pty_client_that_leaves_while_driving_stops_the_robot(pty):
    fd = _open_pty(pty)
    os.write(fd, b"C,99999,99999\n")
    assert _read_lines(lambda: _pty_read(fd), 1) == [b"c\r\n"]
    time.sleep(0.2)
    os.close(fd)
    time.sleep(0.2)
    h1, h2, e = _speeds_after_reconnect(lambda: _open_pty(pty), os.write, _pty_read)
    assert h1 == h2 and h1 != b"h,0,0\r\n" and e == b"e,0,0\r\n"


def test_tcp_second_client_is_told_busy(tcp):
    with _tcp_client(tcp) as first:
        first.sendall(b"B\n")
        _read_lines(lambda: first.recv(4096), 1)
        with _tcp_client(tcp) as second:
            second.sendall(b"B\n")
            busy = _read_lines(lambda: second.recv(4096), 1)
            assert busy == [b"z,Busy, one client at a time\r\n"]
            assert second.recv(10) == b""  # then disconnected
        first.sendall(b"B\n")
        assert _read_lines(lambda: first.recv(4096), 1) == [b"b,0.00,5.01\r\n"]


def test_clients_in_turn(tcp):
    for i in range(3):
        with _tcp_client(tcp) as sock:
            sock.sendall(f"W,{i},5\nR,5\n".encode())
            assert _read_lines(lambda: sock.recv(4096), 2)[1] == f"r,{i}\r\n".encode()


def test_baud_emulation_holds_replies_back():
    server = TcpServer(KheperaEngine.create(seed=1), port=0, baud=9600)
    thread = start_in_thread(server)
    try:
        with _tcp_client(server) as sock:
            t0 = time.monotonic()
            sock.sendall(b"B\n")
            assert _read_lines(lambda: sock.recv(4096), 1) == [b"b,0.00,5.01\r\n"]
            elapsed = time.monotonic() - t0
    finally:
        server.close()
        thread.join(2)
    assert elapsed >= khepera.line_time_s(2 + 13, 9600)  # command + reply at 11 bits a char


def _fuzz(send, read, seed: int) -> None:
    rng = random.Random(seed)
    for _ in range(60):
        chunk = bytes(rng.randrange(256) for _ in range(rng.randint(1, 300)))
        send(chunk)
        read()
    send(b"\n" + b"x" * 400 + b"\nB\n")
    end = time.monotonic() + 3
    buf = b""
    while b"b,0.00,5.01\r\n" not in buf and time.monotonic() < end:
        buf += read()
    assert buf.endswith(b"z,Protocol error\r\nb,0.00,5.01\r\n")
    for line in buf.splitlines(keepends=True)[1:]:
        assert line.endswith(b"\r\n")


def test_tcp_survives_random_bytes(tcp):
    with _tcp_client(tcp) as sock:
        sock.settimeout(0.01)

        def read() -> bytes:
            try:
                return sock.recv(65536)
            except TimeoutError:
                return b""

        _fuzz(sock.sendall, read, seed=11)
    with _tcp_client(tcp) as sock:  # and serves the next client as usual
        sock.sendall(b"B\n")
        assert _read_lines(lambda: sock.recv(4096), 1) == [b"b,0.00,5.01\r\n"]


def test_pty_survives_random_bytes(pty):
    fd = _open_pty(pty)
    try:
        def read() -> bytes:
            ready, _, _ = select.select([fd], [], [], 0.01)
            return os.read(fd, 65536) if ready else b""

        _fuzz(lambda d: os.write(fd, d), read, seed=12)
    finally:
        os.close(fd)


def test_transport_rejects_bad_options():
    engine = KheperaEngine.create(seed=0)
    with pytest.raises(ValueError, match="baud"):
        TcpServer(engine, port=0, baud=-1)
    with pytest.raises(ValueError, match="port"):
        TcpServer(engine, port=70000)
    engine.close()


# ---- bard-lab serve ------------------------------------------------------------------------
def _serve(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "bard_lab.cli", "serve", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


@pytest.mark.parametrize("how,sig", [("--pty", signal.SIGINT), ("--tcp", signal.SIGTERM)])
def test_serve_prints_the_connect_string_and_stops_cleanly(how, sig):
    args = [how] + (["0"] if how == "--tcp" else [])
    proc = _serve(*args, "--baud", "0", "--no-noise", "--start", "102,ccw", "--seed", "4")
    try:
        target = proc.stdout.readline().strip()
        if how == "--pty":
            assert target.startswith("/dev/")
            fd = os.open(target, os.O_RDWR | os.O_NOCTTY)
            os.write(fd, b"B\n")
            assert _read_lines(lambda: _pty_read(fd), 1) == [b"b,0.00,5.01\r\n"]
            os.close(fd)
        else:
            assert target.startswith("socket://127.0.0.1:")
            port = int(target.rsplit(":", 1)[1])
            with socket.create_connection(("127.0.0.1", port), timeout=2) as sock:
                sock.sendall(b"B\nN\n")
                lines = _read_lines(lambda: sock.recv(99), 2)
            assert lines[0] == b"b,0.00,5.01\r\n"
            # the options reached the simulator: the same robot, standing still, sees the same
            twin = SimRobot(seed=4, noise=False, start=(102, "ccw"), baud=0)
            assert KHEPERA.parse_reply("N", lines[1]) == tuple(twin.proximity())
            twin.close()
        proc.send_signal(sig)
        assert proc.wait(10) == 0
        assert "served 1 client(s)" in proc.stderr.read()
        assert proc.stdout.read() == ""  # the connect string is the only stdout line
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.parametrize("args,message", [
    (["--pty", "--start", "101"], "OFFICE,HEADING"),
    (["--pty", "--pose", "1,2"], "X,Y,HEADING"),
    (["--pty", "--baud", "1234"], "--baud must be one of"),
    (["--tcp", "0", "--world", "nowhere"], "nowhere"),
    (["--tcp", "0", "--pose", "0,0,0"], "wall"),
    (["--tcp", "0", "--pose=-1,0,0"], "wall"),  # a negative X needs the = form
])
def test_serve_bad_options(args, message):
    proc = _serve(*args)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2 and message in err and out == ""
