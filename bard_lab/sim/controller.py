"""The Khepera's on-board motion controller (the ``C`` move), run in robot time.

On a real Khepera the position controller runs on the robot, once every control period
(``khepera.CONTROL_PERIOD_S``, 10 ms), whatever the host does: polling the counters every
millisecond or never makes no difference to the move. The virtual robot does the same.
:class:`OnboardController` steps a :class:`PositionMove` once for every whole control period
of robot time that has passed, at the period boundaries ``k * period`` (the remainder is
carried to the next call): at each boundary it reads the encoder counters and sets the wheel
speeds for the next period. Calling :meth:`OnboardController.run_until` often or rarely gives
the same move, step for step.

The controller knows no physics: it is given three callables (advance the world to a time,
read the counters, set the wheel speeds), which :class:`~bard_lab.sim.physics.Body` provides.

The model (the parts no source settles are marked UNCONFIRMED in docs/protocol.md):

- each wheel follows a trapezoidal speed profile from the ``J`` values at the time of the
  ``C``: it gains ``acc`` J units of speed per 10 ms up to ``max_speed``, and brakes at the
  same rate, planned so that it stops on its target (the braking distance from speed ``v``,
  braking ``a`` a period, is ``v + (v - a) + (v - 2a) + ...`` pulses, so the profile never
  asks for more speed than that sum allows over the distance left);
- the wheel is taken to hold the profile's speed (the speed and position PID loops, ``A``
  and ``F``, are assumed to track it: their gains are stored, not modelled);
- a wheel is at its target within :data:`AT_TARGET_PULSES`; the move ends when both are, and
  the motors stop (the robot stays in position mode until the next ``D`` or ``P``).

Example:
    >>> move = PositionMove((100, 100), (20, 64, 20, 64))
    >>> move.step((0, 0))        # 64 J units: 0.25 speed units more each 10 ms
    (0.25, 0.25)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from .. import khepera

#: A wheel whose counter is within this many pulses of its target is "at target": its motor
#: stops there, and K reports it. 0: the counter reads the target. The real robot's window is
#: UNCONFIRMED.
AT_TARGET_PULSES = 0


def speed_gain_per_period(acc_units: int, period_s: float = khepera.CONTROL_PERIOD_S) -> float:
    """Speed units gained in one control period at a J acceleration of ``acc_units``.

    One J unit is 3.125 mm/s^2 (``khepera.ACCEL_UNIT_MM_S2``), i.e. 1/256 speed unit per 10 ms.

    Example:
        >>> speed_gain_per_period(64)
        0.25
    """
    per_s = acc_units * khepera.ACCEL_UNIT_MM_S2 / khepera.SPEED_UNIT_MM_S
    return per_s * period_s


def braking_speed(remaining_pulses: float, gain_units: float,
                  period_s: float = khepera.CONTROL_PERIOD_S) -> float:
    """The highest speed (units) from which braking by ``gain_units`` a period covers at most
    ``remaining_pulses``: the positive root of ``p * (v**2 / (2 a) + v / 2) = remaining``,
    with ``p`` pulses per period for one unit. Exact when ``v`` is a whole multiple of ``a``.

    Example:
        >>> braking_speed(3.0, 1.0)      # 2 + 1 = 3 pulses: brake from 2 units
        2.0
    """
    pulses_per_unit = period_s * khepera.PULSES_PER_S_PER_UNIT
    a = gain_units
    return a * (math.sqrt(0.25 + 2.0 * remaining_pulses / (pulses_per_unit * a)) - 0.5)


def check_period(period_s: float, physics_dt_s: float) -> None:
    """ValueError unless the control period is a whole number (>= 1) of physics steps: the
    controller reads the counters at its boundaries, so the world must be stepped to them.

    Example: ``check_period(0.010, 0.010)`` passes; ``check_period(0.010, 0.004)`` raises.
    """
    steps = period_s / physics_dt_s
    if round(steps) < 1 or abs(steps - round(steps)) > 1e-9:
        raise ValueError(f"the control period ({period_s} s) must be a whole number of physics "
                         f"steps ({physics_dt_s} s)")


@dataclass
class _Wheel:
    target: int
    speed: float = 0.0  # the profile's speed now, units (pulses / 10 ms)
    direction: int = 0  # +1 / -1: the way to the target at the first step
    overshoot: float = 0.0  # the farthest the counter has been past the target, pulses


class PositionMove:
    """One ``C`` move: each wheel runs to its target counter on the ``J`` profile
    ``(max_speed_left, acc_left, max_speed_right, acc_right)``.

    ``step(counts)`` gives the wheel speeds (units, floats) for the next control period from
    the counters now; :meth:`done` says the move is over. ``start_speeds`` are the wheels'
    speeds when the move takes over (a ``C`` sent while driving starts from there).
    ``overshoot_pulses`` is the farthest either counter went past its target, seen at the
    control steps; ``started_s`` and ``finished_s`` are the robot times of the first and the
    last control step (set by :class:`OnboardController`).

    Example:
        >>> move = PositionMove((10, -10), (5, 255, 5, 255))
        >>> counts = (0, 0)
        >>> while not move.done(counts):
        ...     left, right = move.step(counts)
        ...     counts = (round(counts[0] + left), round(counts[1] + right))
        >>> counts, move.overshoot_pulses
        ((10, -10), 0.0)
    """

    def __init__(self, targets: tuple[int, int], profile: tuple[int, int, int, int],
                 start_speeds: tuple[float, float] = (0.0, 0.0),
                 period_s: float = khepera.CONTROL_PERIOD_S) -> None:
        if len(targets) != 2 or len(profile) != 4 or len(start_speeds) != 2:
            raise ValueError(f"a move takes 2 targets, a 4-value J profile and 2 start speeds, "
                             f"got {targets!r}, {profile!r}, {start_speeds!r}")
        if not period_s > 0:
            raise ValueError(f"the control period must be positive, got {period_s!r} s")
        self.targets = (int(targets[0]), int(targets[1]))
        self.profile = tuple(int(v) for v in profile)
        self.period_s = float(period_s)
        self.wheels = [_Wheel(t, float(v)) for t, v in zip(self.targets, start_speeds,
                                                            strict=True)]
        #: reached the targets; the robot stays in position mode until the next D or P
        self.finished = False
        self.started_s: float | None = None
        self.finished_s: float | None = None

    @property
    def overshoot_pulses(self) -> float:
        """The farthest either counter has gone past its target (0 if neither has)."""
        return max(w.overshoot for w in self.wheels)

    def step(self, counts: tuple[int, int]) -> tuple[float, float]:
        """The wheel speeds (units) for the next control period, from the counters now."""
        pulses_per_unit = self.period_s * khepera.PULSES_PER_S_PER_UNIT
        out = []
        for i, (wheel, count) in enumerate(zip(self.wheels, counts, strict=True)):
            vmax = self.profile[2 * i]
            gain = speed_gain_per_period(self.profile[2 * i + 1], self.period_s)
            remaining = wheel.target - count
            if wheel.direction == 0:
                wheel.direction = 1 if remaining >= 0 else -1
            wheel.overshoot = max(wheel.overshoot, -remaining * wheel.direction)
            if abs(remaining) <= AT_TARGET_PULSES or vmax == 0 or gain == 0:
                wheel.speed = 0.0
            else:
                toward = 1.0 if remaining > 0 else -1.0
                if wheel.speed * toward < 0:  # still going the other way: brake first
                    wheel.speed = math.copysign(max(0.0, abs(wheel.speed) - gain), wheel.speed)
                else:
                    v = min(float(vmax), abs(wheel.speed) + gain,
                            braking_speed(abs(remaining), gain, self.period_s),
                            abs(remaining) / pulses_per_unit)
                    wheel.speed = toward * v
            out.append(wheel.speed)
        return out[0], out[1]

    def at_target(self, counts: tuple[int, int]) -> tuple[bool, bool]:
        """Per wheel: the counter is within :data:`AT_TARGET_PULSES` of its target."""
        left, right = (abs(w.target - c) <= AT_TARGET_PULSES
                       for w, c in zip(self.wheels, counts, strict=True))
        return left, right

    def done(self, counts: tuple[int, int]) -> bool:
        """Both wheels at target and stopped."""
        return all(self.at_target(counts)) and all(w.speed == 0.0 for w in self.wheels)


class OnboardController:
    """Runs a :class:`PositionMove` in robot time, one step per whole control period.

    ``advance_to(t_s)`` brings the world to robot time ``t_s`` (a control-period boundary),
    ``counts()`` reads the counters the move aims at, ``set_wheels(left, right)`` sets the
    speeds (units) from then on. ``t_s`` is the robot time now: the first step is at the next
    boundary after it.

    Example:
        >>> import numpy as np
        >>> from bard_lab.sim.physics import Body
        >>> from bard_lab.sim.world import World
        >>> body = Body(World.load("bard"), (620.5, 679.5, 0.0), np.random.default_rng(0),
        ...             noise=False)
        >>> ctrl = OnboardController(body.advance_to, body.counts, body.set_wheels)
        >>> ctrl.start(PositionMove((500, 500), (20, 64, 20, 64)))
        >>> ctrl.run_until(5.0)
        >>> body.counts(), ctrl.move.finished_s
        ((500, 500), 0.88)
    """

    def __init__(self, advance_to: Callable[[float], None],
                 counts: Callable[[], tuple[int, int]],
                 set_wheels: Callable[[float, float], None], t_s: float = 0.0,
                 period_s: float = khepera.CONTROL_PERIOD_S) -> None:
        if not period_s > 0:
            raise ValueError(f"the control period must be positive, got {period_s!r} s")
        self.period_s = float(period_s)
        self._advance_to = advance_to
        self._counts = counts
        self._set_wheels = set_wheels
        self._tick = self._ticks_by(t_s)  # the last boundary already run (or passed)
        self.move: PositionMove | None = None

    def _ticks_by(self, t_s: float) -> int:
        return math.floor(t_s / self.period_s + 1e-9)

    @property
    def active(self) -> bool:
        """A move is under way (started and not yet at its targets)."""
        return self.move is not None and not self.move.finished

    def start(self, move: PositionMove) -> None:
        """Take over the wheels with ``move`` from the next control step on."""
        self.move = move

    def cancel(self) -> None:
        """Forget the move (a ``D`` or ``P`` took over, or the client went away)."""
        self.move = None

    def run_until(self, t_s: float) -> None:
        """Run every control step due by robot time ``t_s`` (none twice, none skipped)."""
        end = self._ticks_by(t_s)
        move = self.move
        tick = self._tick
        if move is not None and not move.finished:
            while tick < end:
                tick += 1
                t_step = tick * self.period_s
                self._advance_to(t_step)
                counts = self._counts()
                if move.started_s is None:
                    move.started_s = t_step
                self._set_wheels(*move.step(counts))
                if move.done(counts):  # at target, and the step has just stopped the motors
                    move.finished = True
                    move.finished_s = t_step
                    break
        self._tick = max(tick, end)
