"""The virtual Khepera: a simulated robot that speaks the serial protocol on a pty or TCP port.

``bard-lab serve --pty`` (or ``--tcp PORT``) runs one of these. A :class:`KheperaEngine` holds a
:class:`~bard_lab.sim.robot.SimRobot` (with its own link clock off, ``baud=0``) and answers
command lines with the protocol codec; it keeps the simulation in step with the wall clock, so
the robot moves in real time like the one it stands for. A transport (:class:`PtyServer`,
:class:`TcpServer`) moves the bytes and, by default, holds every reply back until it would have
arrived over a 9600-baud 8N2 line (11 bits a character, command and reply; ``baud=0`` turns
this off for fast tests).

What the virtual robot does with each command (details in docs/protocol.md):

- really simulated: ``B`` (answers ``khepera.VIRTUAL_VERSION``), ``C`` (move to position with
  the ``J`` profile, on the on-board controller in robot time: ``sim/controller.py``),
  ``D``, ``E``, ``G``, ``H``, ``J``, ``K``, ``L``, ``N``, ``O``, ``P`` (duty mapped to a speed);
- stored and acknowledged: ``A`` and ``F`` (the simulated motors have no PID to tune);
- plausible: ``I`` (fixed channel values), ``R``/``W`` (a 64-byte extension-bus memory);
- ``T``: the turret error (no turret fitted); anything malformed or unknown: the error reply.

One client at a time; a client that goes away stops the robot, and the next may connect.

Example (in a terminal: ``bard-lab serve --tcp 0``; or in-process as here)::

    >>> from bard_lab.sim.server import KheperaEngine
    >>> engine = KheperaEngine.create(seed=0, noise=False)
    >>> engine.handle(b"B")
    b'b,0.00,5.01\\r\\n'
    >>> engine.handle(b"D,5,5"), engine.handle(b"X")
    (b'd\\r\\n', b'z,Command not found\\r\\n')
    >>> engine.close()
"""

from __future__ import annotations

import errno
import os
import select
import socket
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable

from .. import khepera
from ..protocol import KHEPERA, CommandError, Profile, UnknownCommand
from .controller import OnboardController, PositionMove, check_period
from .robot import SimRobot

__all__ = ["KheperaEngine", "LineFramer", "PositionMove", "PtyServer", "TcpServer",
           "WakeLatency", "start_in_thread"]

#: Values the virtual robot answers to I (A/D channels 0..5): which signal sits on which channel
#: is UNCONFIRMED in the fact sheet, so the inside channels read mid-scale and the user ones 0.
ADC_VALUES = (512, 512, 512, 0, 0, 0)
#: How often the simulation is caught up with the wall clock while the motors run (s).
TICK_S = 0.02
#: How long a refused second TCP client may stay connected without sending a command (s).
REFUSED_LINGER_S = 5.0


def _wrap32(value: int) -> int:
    """A signed 32-bit counter's value after ``value`` pulses (it wraps like the robot's)."""
    return (value - khepera.COUNTER_MIN) % 2**32 + khepera.COUNTER_MIN


class KheperaEngine:
    """The robot side of the protocol on top of a SimRobot, in real time (no I/O here).

    ``handle(line)`` answers one command line (terminator removed) with one reply line;
    ``advance()`` catches the simulation up with ``clock()``; ``disconnect()`` stops the robot.
    """

    def __init__(self, robot: SimRobot, profile: Profile = KHEPERA,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if robot.baud != 0:
            raise ValueError("the engine needs a SimRobot with baud=0: the transport, not the "
                             "simulator, emulates the line")
        self.robot = robot
        self.profile = profile
        self.clock = clock
        self._t0 = clock() - robot.time
        self.speed_pid = khepera.DEFAULT_SPEED_PID
        self.position_pid = khepera.DEFAULT_POSITION_PID
        self.profile_j = khepera.DEFAULT_PROFILE
        self.leds = [0] * khepera.LED_COUNT
        self.bus = bytearray(khepera.EXT_BUS_ADDR_MAX + 1)
        self.offset = (0, 0)  # G sets the counters: reported = simulated + offset
        self.commanded = (0, 0)  # the speed the controller is asked for (D, P, or C's profile)
        body = robot.body
        check_period(khepera.CONTROL_PERIOD_S, body.dt_s)
        # the on-board position controller, on the counters the client sees (G's offset in)
        self.controller = OnboardController(body.advance_to, self._counts, self._profile_speeds,
                                            t_s=robot.time)
        self.commands_served = 0
        self._handlers = {
            "A": self._a, "B": self._b, "C": self._c, "D": self._d, "E": self._e, "F": self._f,
            "G": self._g, "H": self._h, "I": self._i, "J": self._j, "K": self._k, "L": self._l,
            "N": self._n, "O": self._o, "P": self._p, "R": self._r, "T": self._t, "W": self._w,
        }

    @classmethod
    def create(cls, world: str = "bard", seed: int = 0, noise: bool = True,
               pose: tuple[float, float, float] | None = None,
               start: tuple[int, str] | None = None) -> KheperaEngine:
        """An engine on a new SimRobot. Example: ``KheperaEngine.create(seed=1)``."""
        return cls(SimRobot(world=world, seed=seed, noise=noise, pose=pose, start=start, baud=0))

    # ---- time ------------------------------------------------------------------------------
    @property
    def move(self) -> PositionMove | None:
        """The last ``C`` move (finished or not), until a ``D`` or ``P`` takes over."""
        return self.controller.move

    def advance(self) -> None:
        """Run the simulation up to the wall clock. The position controller steps once for
        every whole control period of robot time (``khepera.CONTROL_PERIOD_S``), whenever
        this is called: the move does not depend on how often the client polls."""
        robot = self.robot
        target = self.clock() - self._t0
        self.controller.run_until(target)
        if target > robot.time:
            robot.sleep(target - robot.time)
        if self.commanded != (0, 0):
            robot.wheel_counts()  # keep the body stepping while it drives (no catch-up later)

    def busy(self) -> bool:
        """True while the motors are driven (the transport then ticks the simulation)."""
        return self.controller.active or self.commanded != (0, 0)

    def disconnect(self) -> None:
        """The client went away: stop the robot (and any position move)."""
        self.advance()
        self.controller.cancel()
        self._drive(0, 0)

    def close(self) -> None:
        """Stop the robot and close the simulation."""
        self.disconnect()
        self.robot.close()

    # ---- commands --------------------------------------------------------------------------
    def handle(self, line: bytes) -> bytes:
        """The reply to one command line (no terminator). Never raises for bad input."""
        self.commands_served += 1
        try:
            letter, args = self.profile.parse_command(line)
        except UnknownCommand:
            return self.profile.error_reply("unknown")
        except CommandError:
            return self.profile.error_reply("protocol")
        try:
            self.advance()
            reply = self._handlers[letter](*args)
            if isinstance(reply, bytes):
                return reply
            return self.profile.encode_reply(letter, reply)
        except Exception:  # noqa: BLE001 - a bug here must not take the lesson's robot down
            print(f"virtual Khepera: internal error answering {line!r}:", file=sys.stderr)
            traceback.print_exc(file=sys.stderr)
            return self.profile.error_reply("protocol")

    def _counts(self) -> tuple[int, int]:
        left, right = self.robot.wheel_counts()
        return _wrap32(left + self.offset[0]), _wrap32(right + self.offset[1])

    def _drive(self, left: int, right: int) -> None:
        self.commanded = (left, right)
        self.robot.set_speed(left, right)

    def _profile_speeds(self, left: float, right: float) -> None:
        """The position controller sets the wheels (the body is at the control step's time;
        the profile runs below one unit)."""
        self.commanded = (round(left), round(right))
        self.robot.body.set_wheels(left, right)

    def _a(self, kp: int, ki: int, kd: int) -> tuple:
        self.speed_pid = (kp, ki, kd)
        return ()

    def _b(self) -> tuple:
        return khepera.VIRTUAL_VERSION

    def _c(self, left: int, right: int) -> tuple:
        # the profile is J's at the time of the C, and starts from the wheels' speeds now
        running = self.controller.move
        if running is not None and not running.finished:
            start = tuple(w.speed for w in running.wheels)
        else:
            start = tuple(float(v) for v in self.commanded)
        self.controller.start(PositionMove((left, right), self.profile_j, start))
        return ()

    def _d(self, left: int, right: int) -> tuple:
        self.controller.cancel()
        self._drive(left, right)
        return ()

    def _e(self) -> tuple:
        return self.robot.wheel_speeds()

    def _f(self, kp: int, ki: int, kd: int) -> tuple:
        self.position_pid = (kp, ki, kd)
        return ()

    def _g(self, left: int, right: int) -> tuple:
        sim = self.robot.wheel_counts()
        self.offset = (left - sim[0], right - sim[1])
        return ()

    def _h(self) -> tuple:
        return self._counts()

    def _i(self, channel: int) -> tuple:
        return (ADC_VALUES[channel],)

    def _j(self, vmax_l: int, acc_l: int, vmax_r: int, acc_r: int) -> tuple:
        self.profile_j = (vmax_l, acc_l, vmax_r, acc_r)
        return ()

    def _k(self) -> tuple:
        measured = self.robot.wheel_speeds()
        out: list[int] = []
        if self.move is not None:
            at = self.move.at_target(self._counts())
            for i in range(2):
                out += [int(at[i]), 0, self.commanded[i] - measured[i]]
        else:
            for i in range(2):
                out += [int(measured[i] == self.commanded[i]), 1,
                        self.commanded[i] - measured[i]]
        return tuple(out)

    def _l(self, led: int, action: int) -> tuple:
        on = (1 - self.leds[led]) if action == 2 else action
        self.leds[led] = on
        self.robot.led(led, bool(on))
        return ()

    def _n(self) -> tuple:
        return tuple(self.robot.proximity())

    def _o(self) -> tuple:
        return tuple(self.robot.ambient())

    def _p(self, left: int, right: int) -> tuple:
        self.controller.cancel()
        scale = khepera.MAX_SPEED_UNITS / khepera.MAX_PWM
        self._drive(round(left * scale), round(right * scale))
        return ()

    def _r(self, address: int) -> tuple:
        return (self.bus[address],)

    def _t(self, turret_id: int, text: str) -> bytes:
        return self.profile.error_reply("turret")

    def _w(self, data: int, address: int) -> tuple:
        self.bus[address] = data
        return ()


class LineFramer:
    """Cuts a byte stream into command lines. CR or LF ends a line; empty lines (the LF of a
    CR LF pair) are skipped; a line longer than the profile allows is thrown away and answered
    with one error when its end arrives. ``feed`` returns ``(end_index, line)`` pairs.

    Example:
        >>> LineFramer().feed(b"N\\r\\nD,1,1\\nH")
        [(1, b'N'), (8, b'D,1,1')]
    """

    def __init__(self, max_chars: int = KHEPERA.max_line_chars) -> None:
        self.max_chars = max_chars
        self._buf = bytearray()
        self._overflow = False

    def feed(self, data: bytes) -> list[tuple[int, bytes | None]]:
        """``None`` as a line means "too long: answer with an error"."""
        out: list[tuple[int, bytes | None]] = []
        start = 0
        for i, b in enumerate(data):
            if b in (10, 13):
                chunk = data[start:i]
                start = i + 1
                if self._overflow:
                    out.append((i, None))
                    self._overflow = False
                    self._buf.clear()
                    continue
                self._buf += chunk
                if self._buf:
                    out.append((i, bytes(self._buf)))
                    self._buf.clear()
        rest = data[start:]
        if not self._overflow:
            self._buf += rest
            if len(self._buf) > self.max_chars:
                self._overflow = True
                self._buf.clear()
        return out

    def reset(self) -> None:
        self._buf.clear()
        self._overflow = False


class WakeLatency:
    """How late the serving loop wakes from its timed waits: the low quartile of the last
    ``keep`` samples, at most ``cap_s``. A serial line has no such delay (the UART sends on
    its own), so the transport wakes that much early for a due reply and waits out the rest
    by polling the clock: replies leave on time, never early. (A command's arrival is dated
    when the loop notices it, which may be a little late; dating it earlier could make a
    reply beat the line.)

    Example:
        >>> w = WakeLatency()
        >>> for late in (0.0002, 0.0001, 0.0003, 0.0002):
        ...     w.add(late)
        >>> w.estimate()
        0.0002
    """

    def __init__(self, keep: int = 64, cap_s: float = 0.001) -> None:
        self.samples: deque[float] = deque(maxlen=keep)
        self.cap_s = cap_s
        self._estimate = 0.0
        self._fresh = True

    def add(self, late_s: float) -> None:
        if late_s >= 0.0:
            self.samples.append(min(late_s, self.cap_s))
            self._fresh = False

    def estimate(self) -> float:
        if not self._fresh:
            ordered = sorted(self.samples)
            self._estimate = ordered[len(ordered) // 4]
            self._fresh = True
        return self._estimate


class _Transport:
    """What both servers share: the line clock (baud emulation) and the serving loop."""

    def __init__(self, engine: KheperaEngine, baud: int = khepera.DEFAULT_BAUD) -> None:
        if isinstance(baud, bool) or not isinstance(baud, int) or baud < 0:
            raise ValueError(f"baud must be 0 (no line delay) or a rate such as 9600, "
                             f"got {baud!r}")
        self.engine = engine
        self.baud = baud
        self.char_s = khepera.line_time_s(1, baud)
        self.framer = LineFramer(engine.profile.max_line_chars)
        self.latency = WakeLatency()
        # a plain flag, not a threading.Event: stop() runs in signal handlers, and Event.set()
        # there can deadlock on the lock the interrupted Event.wait() holds
        self._stopping = False
        # a socket pair, not a pipe: select() takes sockets on every system, Windows too
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_w.setblocking(False)
        self._running = threading.Event()
        self._finished = threading.Event()
        self._serving_ident = 0
        self.clients_served = 0
        self._new_client()

    connect_string: str

    def _new_client(self) -> None:
        self.framer.reset()
        self._rx_free = 0.0  # when the emulated line will have delivered what came so far
        self._tx_free = 0.0
        self._inbox: list[tuple[float, bytes | None]] = []  # (due, command line)
        self._outbox: list[tuple[float, bytes]] = []  # (due, reply)

    def stop(self) -> None:
        """Ask :meth:`serve_forever` to return (from any thread or a signal handler)."""
        self._stopping = True
        try:
            self._wake_w.send(b"!")  # wake the loop from its select()
        except OSError:
            pass

    def _received(self, data: bytes, now: float) -> None:
        start = max(now, self._rx_free)
        self._rx_free = start + len(data) * self.char_s
        for end, line in self.framer.feed(data):
            self._inbox.append((start + (end + 1) * self.char_s, line))

    def _due_work(self, now: float) -> None:
        """Answer the commands that have arrived (on the emulated line) by ``now``."""
        engine = self.engine
        while self._inbox and self._inbox[0][0] <= now:
            due, line = self._inbox.pop(0)
            reply = engine.profile.error_reply("protocol") if line is None else engine.handle(line)
            begin = max(due, self._tx_free)
            self._tx_free = begin + len(reply) * self.char_s
            self._outbox.append((self._tx_free, reply))

    def _next_due(self) -> float | None:
        times = [q[0][0] for q in (self._inbox, self._outbox) if q]
        return min(times) if times else None

    def _timeout(self, now: float) -> float:
        """How long the loop may wait: until the next reply is due (less the loop's usual
        wake-up delay, see :class:`WakeLatency`), or the next tick."""
        due = self._next_due()
        idle = TICK_S if self.engine.busy() else 0.25
        if due is None:
            return idle
        return max(0.0, min(idle, due - now - self.latency.estimate()))

    def _wait(self, fds: list, timeout: float) -> tuple[list, float]:
        """select() on ``fds``; returns the ready ones and the time of waking. A timed wait
        that ran out adds a sample to :attr:`latency`."""
        began = time.monotonic()
        readable, _, _ = select.select(fds, [], [], timeout)
        woke = time.monotonic()
        if not readable and timeout > 0:
            self.latency.add(woke - began - timeout)
        return readable, woke

    def _spin_to_due(self) -> None:
        """The loop woke a little early for a due reply: poll the clock for the rest (at most
        the wake-up delay estimate), so that no reply leaves before its time."""
        due = self._next_due()
        if due is None:
            return
        left = due - time.monotonic()
        if 0.0 < left <= self.latency.estimate() + 1e-4:
            while time.monotonic() < due:
                pass

    def _take_outgoing(self, now: float) -> bytes:
        out = bytearray()
        while self._outbox and self._outbox[0][0] <= now:
            out += self._outbox.pop(0)[1]
        return bytes(out)

    def _client_gone(self) -> None:
        self.engine.disconnect()
        self._new_client()

    def serve_forever(self) -> None:
        """Serve clients, one at a time, until :meth:`stop` (or :meth:`close`) is called."""
        self._serving_ident = threading.get_ident()
        self._running.set()
        try:
            self._serve()
        finally:
            self._running.clear()
            self._finished.set()

    def _close_wake(self) -> None:
        for sock in (self._wake_r, self._wake_w):
            sock.close()

    def _serve(self) -> None:  # pragma: no cover - each transport has its own
        raise NotImplementedError

    def _wait_stopped(self) -> None:
        self.stop()
        if self._running.is_set() and threading.get_ident() != self._serving_ident:
            self._finished.wait(2.0)


class PtyServer(_Transport):
    """The virtual Khepera on a new pseudo-terminal; :attr:`connect_string` is its device path
    (``/dev/pts/N``). Each open of the device is one client; closing it stops the robot.

    Example:
        >>> server = PtyServer(KheperaEngine.create(seed=0), baud=0)   # doctest: +SKIP
        >>> server.connect_string                                     # doctest: +SKIP
        '/dev/pts/7'
    """

    def __init__(self, engine: KheperaEngine, baud: int = khepera.DEFAULT_BAUD) -> None:
        if not hasattr(os, "openpty"):
            raise OSError("this system has no pseudo-terminals (Windows?): use "
                          "`bard-lab serve --tcp 0` and connect to the socket:// address")
        self.master, slave = os.openpty()
        import tty  # POSIX only (the pty server is; the TCP one runs everywhere)

        tty.setraw(slave)  # kept by the pty for every client that opens it
        self.connect_string = os.ttyname(slave)
        # Hold no slave fd: the master then reports a hang-up whenever no client has it open,
        # which is how a client leaving is noticed.
        os.close(slave)
        os.set_blocking(self.master, False)
        self._connected = False
        super().__init__(engine, baud)

    def _serve(self) -> None:
        master = self.master
        while not self._stopping:
            now = time.monotonic()
            timeout = self._timeout(now) if self._connected else 0.02
            readable, arrived = self._wait([master, self._wake_r], min(timeout, 0.25))
            if self._stopping:
                break
            readable = [fd for fd in readable if fd == master]
            if readable or not self._connected:
                alive = True
                data = b""
                try:
                    data = os.read(master, 4096)
                except BlockingIOError:
                    pass  # a client has the device open, and sent nothing yet
                except OSError as exc:
                    if exc.errno != errno.EIO:
                        raise
                    alive = False  # EIO: no client has the device open
                if not alive:
                    if self._connected:
                        self._connected = False
                        self._client_gone()
                    self.engine.advance()
                    select.select([self._wake_r], [], [], 0.02)  # look again shortly
                    continue
                if not self._connected:
                    self._connected = True
                    self.clients_served += 1
                if data:
                    self._received(data, arrived)
            self._spin_to_due()
            now = time.monotonic()
            self._due_work(now)
            out = self._take_outgoing(now)
            if out:
                self._write(out)
            elif self.engine.busy():
                self.engine.advance()

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        deadline = time.monotonic() + 1.0
        while view and time.monotonic() < deadline:
            try:
                n = os.write(self.master, view)
                view = view[n:]
            except BlockingIOError:
                select.select([], [self.master], [], 0.05)
            except OSError:
                return  # the client went away mid-write

    def close(self) -> None:
        """Stop serving, close the pty and the simulation."""
        self._wait_stopped()
        try:
            os.close(self.master)
        except OSError:
            pass
        self._close_wake()
        self.engine.close()


class TcpServer(_Transport):
    """The virtual Khepera on 127.0.0.1:``port`` (0 picks a free one); :attr:`connect_string`
    is ``socket://127.0.0.1:PORT``. One client at a time: a second one gets
    ``z,Busy, one client at a time`` to its first command and is disconnected.
    """

    def __init__(self, engine: KheperaEngine, port: int = 0,
                 baud: int = khepera.DEFAULT_BAUD, host: str = "127.0.0.1") -> None:
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise ValueError(f"TCP port must be 0..65535, got {port!r}")
        self.listener = socket.create_server((host, port))
        self.listener.setblocking(False)
        self.port = self.listener.getsockname()[1]
        self.connect_string = f"socket://{host}:{self.port}"
        self.client: socket.socket | None = None
        self._refused: dict[socket.socket, float] = {}  # second clients -> when to hang up
        super().__init__(engine, baud)

    def _serve(self) -> None:
        while not self._stopping:
            now = time.monotonic()
            watch = [self.listener, self._wake_r, *self._refused]
            if self.client is not None:
                watch.append(self.client)
            timeout = min(self._timeout(now), 0.25)
            readable, arrived = self._wait(watch, timeout)
            if self._stopping:
                break
            now = time.monotonic()
            if self.client is not None and self.client in readable:
                try:
                    data = self.client.recv(4096)
                except OSError:
                    data = b""
                if data:
                    self._received(data, arrived)
                else:
                    self._drop_client()
            if self.listener in readable:
                self._accept()
            for conn in list(self._refused):
                if conn in readable or self._refused[conn] < now:
                    self._refuse(conn)
            self._spin_to_due()
            now = time.monotonic()
            self._due_work(now)
            out = self._take_outgoing(now)
            if out and self.client is not None:
                try:
                    self.client.sendall(out)
                except OSError:
                    self._drop_client()
            elif self.engine.busy():
                self.engine.advance()

    def _accept(self) -> None:
        try:
            conn, _ = self.listener.accept()
        except BlockingIOError:
            return
        if self.client is not None and self._client_left():
            self._drop_client()
        if self.client is not None:
            # answered "busy" once it sends its first command, then closed (see _refuse)
            conn.setblocking(False)
            self._refused[conn] = time.monotonic() + REFUSED_LINGER_S
            return
        conn.setblocking(True)
        conn.settimeout(1.0)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.client = conn
        self.clients_served += 1

    def _refuse(self, conn: socket.socket) -> None:
        """Answer a second client's first command with the busy error, then hang up."""
        try:
            data = conn.recv(4096)
            if data and (b"\n" in data or b"\r" in data):
                conn.setblocking(True)
                conn.sendall(self.engine.profile.error_reply("busy"))
            elif data and self._refused[conn] >= time.monotonic():
                return  # no whole command yet
        except OSError:
            pass
        del self._refused[conn]
        conn.close()

    def _client_left(self) -> bool:
        client = self.client
        assert client is not None
        client.setblocking(False)
        try:
            return client.recv(1, socket.MSG_PEEK) == b""
        except BlockingIOError:
            return False  # open, nothing to read
        except OSError:
            return True
        finally:
            client.settimeout(1.0)

    def _drop_client(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        self._client_gone()

    def close(self) -> None:
        """Stop serving, close the sockets and the simulation."""
        self._wait_stopped()
        if self.client is not None:
            self.client.close()
            self.client = None
        for conn in self._refused:
            conn.close()
        self._refused.clear()
        self.listener.close()
        self._close_wake()
        self.engine.close()


def start_in_thread(server: _Transport) -> threading.Thread:
    """Run ``server.serve_forever()`` in a daemon thread (tests, notebooks); stop it with
    ``server.close()``. Example: ``start_in_thread(TcpServer(KheperaEngine.create(), baud=0))``.
    """
    thread = threading.Thread(target=server.serve_forever, name="virtual-khepera", daemon=True)
    thread.start()
    return thread
