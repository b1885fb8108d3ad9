"""A client talking to a virtual Khepera over an emulated serial line, on a clock moved by hand.

For tests and benchmarks that must be exact and repeatable: :class:`ClockedClient` holds a
:class:`~bard_lab.sim.server.KheperaEngine` whose clock is a plain number, and sends it command
lines the way a serial line would deliver them. A command acts when its last character has
arrived (11 bits a character at ``baud``, 8N2, as ``khepera.line_time_s``), and the client has
the reply once the reply's characters have come back; ``baud=0`` makes the line instant. So
the engine sees exactly the robot times it would see from a real client at that baud rate,
with none of the host's scheduling jitter.

Example:
    >>> client = ClockedClient(baud=9600, seed=0, noise=False)
    >>> client.send("D,10,10")        # acts after 8 characters (9.2 ms), replied after 3 more
    b'd\\r\\n'
    >>> client.wait(1.0)
    >>> client.send("H")              # arrives at 1.015 s: 101 whole 10 ms steps at 10 pulses
    b'h,1010,1010\\r\\n'
    >>> round(client.now_s, 4)
    1.0298
    >>> client.close()
"""

from __future__ import annotations

from .. import khepera
from .robot import SimRobot
from .server import KheperaEngine


class ManualClock:
    """A clock that moves only when told: ``clock.t_s += 0.01``. Example: ``ManualClock()()``."""

    def __init__(self, t_s: float = 0.0) -> None:
        self.t_s = float(t_s)

    def __call__(self) -> float:
        return self.t_s


class ClockedClient:
    """A virtual Khepera (``KheperaEngine`` on a new ``SimRobot``; ``sim`` options as
    ``KheperaEngine.create``) and a client on a ``baud`` line to it, on a :class:`ManualClock`.

    :attr:`now_s` is the robot time (s since the robot started); :attr:`last_arrival_s` is when
    the last command acted on the robot.
    """

    def __init__(self, baud: int = khepera.DEFAULT_BAUD, **sim: object) -> None:
        if isinstance(baud, bool) or not isinstance(baud, int) or baud < 0:
            raise ValueError(f"baud must be 0 (no line delay) or a rate such as 9600, "
                             f"got {baud!r}")
        self.baud = baud
        self.char_s = khepera.line_time_s(1, baud)
        self.clock = ManualClock()
        self.engine = KheperaEngine(SimRobot(baud=0, **sim), clock=self.clock)  # type: ignore[arg-type]
        self.last_arrival_s = 0.0

    @property
    def now_s(self) -> float:
        return self.clock.t_s

    def send(self, line: str) -> bytes:
        """Send one command (without terminator; one LF goes with it) and wait for its reply."""
        self.clock.t_s += (len(line) + 1) * self.char_s
        self.last_arrival_s = self.clock.t_s
        reply = self.engine.handle(line.encode("ascii"))
        self.clock.t_s += len(reply) * self.char_s
        return reply

    def wait(self, seconds: float) -> None:
        """Let ``seconds`` pass on the client's side, sending nothing."""
        if not seconds >= 0:
            raise ValueError(f"wait() takes a non-negative time, got {seconds!r}")
        self.clock.t_s += seconds

    def close(self) -> None:
        self.engine.close()
