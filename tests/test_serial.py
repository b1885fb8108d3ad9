"""KRobot against an independent minimal Khepera double and through a fault-injecting link.

The double below is written from the fact sheet (KHEPERA.md 1.2-1.3) with plain string
formatting; it shares no code with bard_lab.protocol or bard_lab.sim.server, so a
misunderstanding of the protocol shared by those two cannot pass here.
"""

from __future__ import annotations

import os
import random
import select
import socket
import threading
import time
from collections import deque

import pytest
import serial

import bard_lab
from bard_lab.protocol import RejectedCommand, ReplyError, WrongReply
from bard_lab.serial_robot import (
    KRobot,
    LinkLost,
    NotAKhepera,
    PortBusy,
    PortNotFound,
    ReplyTimeout,
    list_ports,
)


class FakeKhepera:
    """A tiny Khepera on 127.0.0.1: LF or CR ends a command; replies end in CR LF."""

    def __init__(self) -> None:
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port = self.server.getsockname()[1]
        self.received: list[str] = []
        self.speeds = [0, 0]
        self.counts = [0, 0]
        self.leds = [0, 0]
        self.n_count = 0
        self.last_values: tuple[int, ...] = ()
        self._stop = False
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def url(self) -> str:
        return f"socket://127.0.0.1:{self.port}"

    def reply(self, cmd: str) -> str:
        self.received.append(cmd)
        parts = cmd.split(",")
        try:
            c, a = parts[0], [int(x) for x in parts[1:]] if cmd[:1] != "T" else []
        except ValueError:
            return "z,Protocol error"
        if c == "B" and not a:
            return "b,5.02,5.01"
        if c == "D" and len(a) == 2:
            self.speeds = a
            return "d"
        if c == "E":
            return f"e,{self.speeds[0]},{self.speeds[1]}"
        if c == "G" and len(a) == 2:
            self.counts = a
            return "g"
        if c == "H":
            self.counts = [self.counts[0] + self.speeds[0], self.counts[1] + self.speeds[1]]
            return f"h,{self.counts[0]},{self.counts[1]}"
        if c == "N":
            self.n_count += 1
            self.last_values = tuple((self.n_count * 7 + 100 * i) % 1024 for i in range(8))
            return "n," + ",".join(str(v) for v in self.last_values)
        if c == "O":
            return "o,500,490,480,470,460,450,440,430"
        if c == "L" and len(a) == 2:
            self.leds[a[0]] = 1 - self.leds[a[0]] if a[1] == 2 else a[1]
            return "l"
        if c == "K":
            return "k,1,0,0,1,0,0"
        if c == "I" and len(a) == 1:
            return "i,512"
        if c == "R" and len(a) == 1:
            return "r,17"
        if c in "ACFJPW" and c:
            return c.lower()
        if c == "T":
            return "z,Turret order not supported"
        return "z,Protocol error"

    def _serve(self) -> None:
        self.server.settimeout(0.1)
        while not self._stop:
            try:
                conn, _ = self.server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            buf = b""
            with conn:
                conn.settimeout(0.1)
                while not self._stop:
                    try:
                        data = conn.recv(4096)
                    except TimeoutError:
                        continue
                    except OSError:
                        break
                    if not data:
                        break
                    buf += data.replace(b"\r", b"\n")
                    while b"\n" in buf:
                        line, buf = buf.split(b"\n", 1)
                        if line:
                            try:
                                answer = self.reply(line.decode("latin-1"))
                                conn.sendall(answer.encode() + b"\r\n")
                            except OSError:
                                break

    def close(self) -> None:
        self._stop = True
        self.server.close()
        self._thread.join(2)


class FaultyLink:
    """A TCP relay between KRobot and the double that can mangle, delay or cut the replies.

    ``faults`` holds one function per coming reply chunk (``bytes -> bytes``); ``"stall:S"``
    holds a reply back S seconds; ``"cut"`` closes the connection.
    """

    def __init__(self, upstream_port: int) -> None:
        self.upstream_port = upstream_port
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port = self.server.getsockname()[1]
        self.faults: deque = deque()
        self.always = None  # a fault applied to every reply
        self.up_faults: deque = deque()  # faults on the commands, host -> robot
        self._stop = False
        self._thread = threading.Thread(target=self._relay, daemon=True)
        self._thread.start()

    def url(self) -> str:
        return f"socket://127.0.0.1:{self.port}"

    def _relay(self) -> None:
        client, _ = self.server.accept()
        up = socket.create_connection(("127.0.0.1", self.upstream_port))
        late: list[tuple[float, bytes]] = []
        try:
            while not self._stop:
                wait = 0.05 if not late else max(0.0, min(t for t, _ in late) - time.monotonic())
                ready, _, _ = select.select([client, up], [], [], wait)
                now = time.monotonic()
                for item in [x for x in late if x[0] <= now]:
                    late.remove(item)
                    client.sendall(item[1])
                if client in ready:
                    data = client.recv(4096)
                    if not data:
                        return
                    if self.up_faults:
                        data = self.up_faults.popleft()(data)
                    up.sendall(data)
                if up in ready:
                    data = up.recv(4096)
                    if not data:
                        return
                    fault = self.faults.popleft() if self.faults else self.always
                    if fault == "cut":
                        return
                    if isinstance(fault, str) and fault.startswith("stall:"):
                        late.append((now + float(fault[6:]), data))
                        continue
                    if fault is not None:
                        data = fault(data)
                    if data:
                        client.sendall(data)
        finally:
            client.close()
            up.close()

    def close(self) -> None:
        self._stop = True
        self.server.close()
        self._thread.join(2)


@pytest.fixture
def fake():
    f = FakeKhepera()
    yield f
    f.close()


@pytest.fixture
def link(fake):
    lk = FaultyLink(fake.port)
    yield lk
    lk.close()


def _robot(url: str, **kw) -> KRobot:
    kw.setdefault("timeout_s", 0.15)
    return KRobot(url, **kw)


# ---- the API against the double ------------------------------------------------------------
def test_every_robot_method_against_the_double(fake):
    with bard_lab.connect(fake.url(), timeout_s=0.3) as robot:
        assert isinstance(robot, KRobot)
        assert robot.version() == ("5.02", "5.01")
        robot.set_speed(5, -5)
        assert fake.received[-1] == "D,5,-5"
        assert robot.wheel_speeds() == (5, -5)
        robot.reset_wheel_counts()
        assert fake.received[-1] == "G,0,0"
        assert robot.wheel_counts() == (5, -5)
        assert robot.proximity() == list(fake.last_values)
        assert robot.ambient() == [500, 490, 480, 470, 460, 450, 440, 430]
        robot.led(1, True)
        assert fake.leds == [0, 1] and fake.received[-1] == "L,1,1"
        robot.led(1, False)
        assert fake.leds == [0, 0]
        robot.stop()
        assert fake.speeds == [0, 0]
        t = robot.time
        robot.sleep(0.01)
        assert robot.time >= t + 0.01
    assert fake.received[-1] == "D,0,0"  # leaving the block stops the motors
    with pytest.raises(bard_lab.RobotClosedError):
        robot.proximity()


def test_the_rest_of_the_command_set(fake):
    robot = _robot(fake.url())
    robot.move_to(100, -100)
    robot.set_profile(20, 64, 20, 64)
    robot.set_speed_pid(3800, 800, 100)
    robot.set_position_pid(3000, 20, 4000)
    robot.set_pwm(-255, 255)
    robot.write_bus(7, 32)
    assert robot.status() == (1, 0, 0, 1, 0, 0)
    assert robot.analog(3) == 512
    assert robot.read_bus(32) == 17
    assert fake.received[-9:] == ["C,100,-100", "J,20,64,20,64", "A,3800,800,100",
                                  "F,3000,20,4000", "P,-255,255", "W,7,32", "K", "I,3", "R,32"]
    with pytest.raises(RejectedCommand, match="error reply"):
        robot.turret(1, "B")
    assert fake.received.count("T,1,B") == 1  # a turret command is never resent
    robot.close()


def test_krobot_follows_its_profile(fake, link):
    """A profile that ends commands in CR, and sends the LEDs' job to a made-up letter."""
    import dataclasses

    from bard_lab.protocol import KHEPERA, Command, Field

    commands = dict(KHEPERA.commands)
    commands["Q"] = Command("Q", "led, other robot", (Field("led", 0, 1), Field("on", 0, 1)))
    profile = dataclasses.replace(KHEPERA, terminator=b"\r",
                                  roles={**KHEPERA.roles, "led": "Q"}, commands=commands)
    seen: list[bytes] = []
    link.up_faults.extend([lambda d: seen.append(d) or d] * 3)
    robot = _robot(link.url(), profile=profile)
    assert robot.proximity() == list(fake.last_values)
    with pytest.raises(RejectedCommand):  # the double knows no Q
        robot.led(0, True)
    assert seen == [b"B\r", b"N\r", b"Q,0,1\r"]
    robot.close()


def test_bad_arguments_are_refused_before_sending(fake):
    robot = _robot(fake.url())
    n = len(fake.received)
    with pytest.raises(ValueError):
        robot.set_speed(200, 0)
    with pytest.raises(TypeError):
        robot.set_speed(1.5, 0)
    with pytest.raises(ValueError):
        robot.analog(9)
    with pytest.raises(ValueError):
        robot.led(2, True)
    assert len(fake.received) == n
    robot.close()


def test_transaction_log(fake, tmp_path):
    lines: list = []
    robot = _robot(fake.url(), log=True)
    robot.proximity()
    robot.close()
    path = tmp_path / "log.txt"
    with path.open("w") as fh:
        other = _robot(fake.url(), log=fh)
        other.set_speed(1, 1)
        other.close()
    entries = list(robot.transactions)
    assert [e.direction for e in entries[:4]] == [">", "<", ">", "<"]
    assert entries[0].data == b"B\n" and entries[2].data == b"N\n"
    assert entries[3].data.startswith(b"n,")
    times = [e.t_s for e in entries]
    assert times == sorted(times) and times[0] >= 0
    text = robot.log_text()
    assert "> N" in text and "< n," in text
    written = path.read_text().splitlines()
    assert written[2].endswith("> D,1,1") and written[3].endswith("< d")
    cb = _robot(fake.url(), log=lines.append)
    cb.close()
    assert lines[0].data == b"B\n" and lines[-1].data == b"d\r\n"
    with pytest.raises(TypeError, match="log"):
        _robot(fake.url(), log=42)


# ---- opening: missing, busy, not a Khepera ---------------------------------------------
def test_missing_port():
    with pytest.raises(PortNotFound, match="/dev/ttyNOPE.*bard-lab ports"):
        KRobot("/dev/ttyNOPE")
    with pytest.raises(PortNotFound, match="refused"):
        KRobot("socket://127.0.0.1:1")
    with pytest.raises(PortNotFound):
        KRobot("nosuchscheme://x")


def test_loopback_is_not_a_khepera():
    with pytest.raises(NotAKhepera, match="echoes") as err:
        KRobot("loop://", timeout_s=0.05)
    assert err.value.sent == b"B\n" and err.value.received == b"B\n"


def test_silent_port_is_not_a_khepera():
    master, slave = os.openpty()
    try:
        with pytest.raises(NotAKhepera, match="nothing answered within 0.05 s.*9600 baud"):
            KRobot(os.ttyname(slave), timeout_s=0.05, retries=0)
    finally:
        os.close(slave)
        os.close(master)


def test_busy_port():
    master, slave = os.openpty()
    holder = serial.Serial(os.ttyname(slave), exclusive=True)
    try:
        with pytest.raises(PortBusy, match="in use"):
            KRobot(os.ttyname(slave), timeout_s=0.05)
    finally:
        holder.close()
        os.close(slave)
        os.close(master)


def test_bad_options():
    for kw in ({"baud": 0}, {"baud": 9600.0}, {"timeout_s": 0}, {"retries": -1}):
        with pytest.raises(ValueError):
            KRobot("loop://", **kw)
    with pytest.raises(ValueError):
        KRobot("")


def test_list_ports_gives_device_and_description():
    ports = list_ports()
    assert all(isinstance(d, str) and isinstance(s, str) for d, s in ports)


# ---- faults ----------------------------------------------------------------------------------
def _drop_lf(data: bytes) -> bytes:
    return data[:-1]


def _drop_comma(data: bytes) -> bytes:
    j = data.rfind(b",")
    return data[:j] + data[j + 1:]


def _flip_high_bit(data: bytes) -> bytes:
    i = len(data) // 2
    return data[:i] + bytes([data[i] ^ 0x80]) + data[i + 1:]


def _digit_to_colon(data: bytes) -> bytes:  # '0'..'9' ^ 0x0A is never a digit or a comma
    i = next(i for i, b in enumerate(data) if 48 <= b <= 57)
    return data[:i] + bytes([data[i] ^ 0x0A]) + data[i + 1:]


def _stray_before(data: bytes) -> bytes:
    return b"\x00\xffjunk" + data


def _extra_line(data: bytes) -> bytes:
    return b"h,1,2\r\n" + data


def _truncate(data: bytes) -> bytes:
    return data[: len(data) // 2]


@pytest.mark.parametrize("fault", [_drop_lf, _drop_comma, _flip_high_bit, _digit_to_colon,
                                   _stray_before, _extra_line, _truncate, "stall:0.3"])
def test_one_bad_reply_is_retried_and_the_value_is_right(fake, link, fault):
    robot = _robot(link.url(), log=True)
    link.faults.append(fault)
    assert robot.proximity() == list(fake.last_values)
    assert fake.received.count("N") == 2  # sent once more after the resync
    robot.set_speed(3, 3)  # the link is in step again
    assert fake.speeds == [3, 3]
    robot.close()


@pytest.mark.parametrize("fault,seen", [
    # the command's LF lost: the robot sees nothing, then "D,5,5D,5,5" (rejected), then D,5,5
    (lambda d: d[:-1], ["D,5,5D,5,5", "D,5,5"]),
    (lambda d: d.replace(b"5", b"=", 1), ["D,=,5", "D,5,5"]),  # a damaged argument
    (lambda d: b"\x00" + d, ["\x00D,5,5", "D,5,5"]),            # line noise before it
])
def test_damaged_command_is_retried(fake, link, fault, seen):
    robot = _robot(link.url())
    link.up_faults.append(fault)
    robot.set_speed(5, 5)
    assert fake.speeds == [5, 5]
    assert fake.received[1:] == seen  # after B
    robot.close()


def test_stray_bytes_between_commands_are_discarded(fake, link):
    robot = _robot(link.url(), log=True)
    robot.proximity()
    link.faults.append(lambda d: d + b"\x13\x11noise")
    robot.set_speed(1, 1)
    time.sleep(0.05)
    assert robot.proximity() == list(fake.last_values)
    assert any(e.direction == "x" and b"noise" in e.data for e in robot.transactions)
    robot.close()


@pytest.mark.parametrize("fault,cls,shown", [
    (_flip_high_bit, ReplyError, "non-ASCII"),
    (_drop_comma, ReplyError, "7 value"),
    (_extra_line, WrongReply, "answers command H"),
    ("stall:5", ReplyTimeout, "no reply"),
    (_truncate, ReplyTimeout, "truncated reply"),
])
def test_persistent_fault_gives_a_typed_error_naming_both_sides(fake, link, fault, cls, shown):
    robot = _robot(link.url(), timeout_s=0.1)
    link.always = fault
    with pytest.raises(cls, match=shown) as err:
        robot.proximity()
    msg = str(err.value)
    assert "after 3 tries" in msg and "sent b'N\\n'" in msg and "received" in msg
    assert err.value.sent == b"N\n"
    assert fake.received.count("N") == 3  # bounded: 1 + 2 retries
    link.always = None
    time.sleep(0.2)
    assert robot.proximity() == list(fake.last_values)  # and it recovers afterwards
    robot.close()


def test_toggle_is_not_resent_after_a_bad_reply(fake, link):
    robot = _robot(link.url())
    link.faults.append(_flip_high_bit)
    with pytest.raises(ReplyError):
        robot.command("L", 0, 2)
    assert fake.received.count("L,0,2") == 1 and fake.leds[0] == 1
    robot.close()


@pytest.mark.parametrize("late_s", [0.0, 0.1])
def test_interrupted_exchange_leaves_the_link_usable(fake, link, late_s):
    """Ctrl-C between a command and its reply (here raised from the log hook right after the
    write): the reply, there already or still to come, must not be taken for the next one's."""
    armed = []

    def hook(entry) -> None:
        if armed and entry.direction == ">" and entry.data == b"H\n":
            armed.clear()
            raise KeyboardInterrupt

    robot = _robot(link.url(), log=hook)
    robot.set_speed(3, 4)
    armed.append(True)
    if late_s:
        link.faults.append(f"stall:{late_s}")
    with pytest.raises(KeyboardInterrupt):
        robot.wheel_counts()
    if not late_s:
        time.sleep(0.05)  # the H reply is there, unread
    assert robot.proximity() == list(fake.last_values)  # not the stale "h,..." line
    assert robot.wheel_counts() == tuple(fake.counts)
    robot.close()


def test_disconnect_is_link_lost(fake, link):
    robot = _robot(link.url())
    link.faults.append("cut")
    with pytest.raises(LinkLost, match="lost") as err:
        robot.proximity()
    assert err.value.sent == b"N\n"
    with pytest.raises(LinkLost, match="lost earlier"):
        robot.wheel_counts()
    with pytest.warns(RuntimeWarning, match="could not send the stop"):
        robot.close()
    assert robot.closed


def test_seeded_random_faults_never_yield_a_wrong_value(fake, link):
    """150 reads, a third of the replies damaged in ways the grammar can see: each read either
    returns exactly what the double sent last, or raises a typed error."""
    rng = random.Random(1234)
    damaged = []

    def damage(data: bytes) -> bytes:
        damaged.append(data)
        kind = rng.randrange(5)
        i = rng.randrange(len(data))
        if kind == 0:  # a dropped separator or line end
            seps = [j for j, b in enumerate(data) if b in b",\r\n"]
            i = rng.choice(seps)
            return data[:i] + data[i + 1:]
        if kind == 1:  # a flipped high bit
            return data[:i] + bytes([data[i] ^ 0x80]) + data[i + 1:]
        if kind == 2:  # inserted line noise
            noise = bytes(rng.choice(b"\x00\x7f\xfe#;: ") for _ in range(rng.randint(1, 4)))
            return data[:i] + noise + data[i:]
        if kind == 3:
            return data[:i]  # cut short
        return data + b"\x00"  # a trailing stray byte

    robot = _robot(link.url(), timeout_s=0.03)
    good = errors = 0
    for _ in range(150):
        link.always = damage if rng.random() < 0.33 else None
        try:
            values = robot.proximity()
        except (ReplyError, ReplyTimeout):
            errors += 1
            continue
        assert values == list(fake.last_values)
        good += 1
    link.always = None
    assert good > 100 and len(damaged) > 40
    robot.close()


def test_ports_command_lists_adapters(monkeypatch, capsys):
    from bard_lab import cli, serial_robot

    fake_ports = [("/dev/ttyUSB0", "FT232R USB UART [USB VID:PID=0403:6001]"), ("/dev/ttyS0", "")]
    monkeypatch.setattr(serial_robot, "list_ports", lambda: fake_ports)
    assert cli.main(["ports"]) == 0
    out = capsys.readouterr().out
    assert "/dev/ttyUSB0  FT232R USB UART" in out and "/dev/ttyS0" not in out
    assert cli.main(["ports", "--all"]) == 0
    assert "/dev/ttyS0" in capsys.readouterr().out
    monkeypatch.setattr(serial_robot, "list_ports", lambda: [("/dev/ttyS0", "")])
    assert cli.main(["ports"]) == 0
    out = capsys.readouterr().out
    assert "no serial adapters found (1 without a description: --all shows them)" in out
    assert "bard-lab serve --pty" in out
