"""The BARD delivery mission: plan, drive round the office block counting places, deliver,
re-plan, until the bag of mail is empty (McClarigan & Harlan, BARD (2000)).

The robot keeps its place on the topological map (:class:`bard_lab.topomap.Topomap`): "Me"
moves one node each time it passes a door or a corner, and the map says which of the two
should come next. Every step goes into an event log, returned by :func:`deliver`.

Example:
    >>> import bard_lab
    >>> with bard_lab.connect("sim", start=(101, "cw")) as robot:   # doctest: +SKIP
    ...     log = bard_lab.deliver(robot, [102, 104, 104, 103], start=101, heading="cw")
    >>> print(log)                                                  # doctest: +SKIP
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from numbers import Integral
from typing import Any

from .errors import BardLabError
from .planner import HEADINGS, plan_next
from .topomap import Node, Topomap

#: The side of the robot the office block is on, for each travel direction (see TEAM.md).
SIDE = {"cw": "right", "ccw": "left"}

Planner = Callable[[int, str, dict, list], Any]


class MissionError(BardLabError):
    """The mission could not go on. ``expected`` and ``seen`` say what went wrong."""

    def __init__(self, message: str, expected: str = "", seen: str = "") -> None:
        super().__init__(message)
        self.expected = expected
        self.seen = seen
        self.log: MissionLog | None = None  # the log up to the failure, set by deliver()


class PlannerError(MissionError):
    """The planner raised, or answered something that is not a usable plan."""


class DeadlineReached(MissionError):
    """Raised by a driver when the deadline it was given passes; ``deliver`` turns it into a
    MissionError that names the limit (no progress, or the whole mission's time)."""


@dataclass(frozen=True)
class Sighting:
    """What the robot met at a place: ``kind`` "door" or "corner" as judged by the driver,
    ``gap_mm`` the length of the opening along the wall (0 at an inside corner, where a wall
    comes up ahead), and ``truth`` the simulator's labels beside the robot meanwhile
    (such as ``"door:102"``; empty on a real robot)."""

    kind: str
    gap_mm: float
    truth: frozenset[str] = frozenset()


@dataclass(frozen=True)
class Event:
    """One line of the mission log. ``kind`` is one of "start", "plan", "turn", "pass",
    "deliver", "done"; ``place`` is where "Me" was; ``mail`` is the bag a plan was made on."""

    t_s: float
    kind: str
    place: str
    text: str
    office: int | None = None
    heading: str | None = None
    mail: dict[int, int] | None = None
    xy_mm: tuple[float, float] | None = None  # where the robot was (simulator only)

    def __str__(self) -> str:
        return f"{self.t_s:7.1f} s  {self.kind:<8} {self.text}"


@dataclass
class MissionLog:
    """The events of a mission in time order, and the trajectory when the robot knows it."""

    events: list[Event] = field(default_factory=list)
    trajectory_mm: list[tuple[float, float, float]] = field(default_factory=list)
    world: Any = None

    def of_kind(self, kind: str) -> list[Event]:
        return [e for e in self.events if e.kind == kind]

    @property
    def deliveries(self) -> list[tuple[int, int]]:
        """(office, number of messages) for each delivery, in order."""
        return [(e.office, sum(e.mail.values())) for e in self.of_kind("deliver")]

    @property
    def route(self) -> list[tuple[int, str]]:
        """The plan decisions (office, heading), in order."""
        return [(e.office, e.heading) for e in self.of_kind("plan")]

    @property
    def places(self) -> list[str]:
        """The names of the places passed or reached, in order."""
        return [e.place for e in self.of_kind("pass")]

    @property
    def t_s(self) -> float:
        return self.events[-1].t_s if self.events else 0.0

    def text(self) -> str:
        return "\n".join(str(e) for e in self.events)

    def __str__(self) -> str:
        return self.text()

    def __iter__(self):
        return iter(self.events)

    def __len__(self) -> int:
        return len(self.events)


def make_bag(mail: Mapping[int, int] | Iterable[int], ring: list[int]) -> Counter:
    """The bag of mail as a Counter office -> messages, from a mapping or a list of offices.

    Example:
        >>> make_bag([102, 104, 104], [101, 102, 103, 104])
        Counter({104: 2, 102: 1})
    """
    if isinstance(mail, Mapping):
        items = list(mail.items())
    else:
        try:
            items = [(office, 1) for office in mail]
        except TypeError:
            raise ValueError(f"mail must be a mapping or a list of offices, got {mail!r}") from None
    bag: Counter = Counter()
    for office, count in items:
        if isinstance(office, bool) or office not in ring:
            raise ValueError(f"mail for office {office!r}, which is not on the map {ring}")
        if isinstance(count, bool) or not isinstance(count, Integral) or count < 0:
            raise ValueError(f"mail count for office {office} must be an int >= 0, got {count!r}")
        bag[int(office)] += int(count)
    bag = Counter({o: c for o, c in bag.items() if c > 0})
    if not bag:
        raise ValueError("the bag of mail is empty: nothing to deliver")
    return bag


def ask_planner(
    planner: Planner, here: int, heading: str, bag: Mapping[int, int], ring: list[int]
) -> tuple[int, str]:
    """Call ``planner`` on copies of the situation and check its answer.

    Raises PlannerError if it raises, or returns anything but ``(office, "cw"|"ccw")`` with
    an office that still has mail.
    """
    name = getattr(planner, "__name__", repr(planner))
    situation = f"here={here}, heading={heading!r}, mail={dict(bag)}, ring={ring}"
    expected = f"(office, 'cw' or 'ccw') with an office that has mail: {sorted(bag)}"
    try:
        answer = planner(here, heading, dict(bag), list(ring))
    except Exception as exc:  # noqa: BLE001 - any failure of the planner is reported
        raise PlannerError(
            f"planner {name} raised {type(exc).__name__}: {exc} (asked with {situation})",
            expected=expected, seen=f"{type(exc).__name__}: {exc}",
        ) from exc
    ok = isinstance(answer, (tuple, list)) and len(answer) == 2
    office, way = answer if ok else (None, None)
    ok = ok and isinstance(office, Integral) and not isinstance(office, bool)
    ok = ok and int(office) in bag and way in HEADINGS
    if not ok:
        raise PlannerError(
            f"planner {name} returned {answer!r} when asked with {situation}; expected {expected}",
            expected=expected, seen=repr(answer),
        )
    return int(office), way


class Mission:
    """One delivery run: the bookkeeping of :func:`deliver` (map, bag, log, limits, checks).

    The motion is left to ``driver`` (see :class:`BehaviourDriver`), so this logic can be
    tested with a scripted driver and runs unchanged on every robot.
    """

    def __init__(self, robot: Any, driver: Any, topomap: Topomap, bag: Counter, heading: str,
                 planner: Planner, time_limit_s: float, place_limit_s: float,
                 echo: Callable[[str], None] | None) -> None:
        self.robot, self.driver, self.map, self.bag = robot, driver, topomap, bag
        self.heading, self.planner, self.echo = heading, planner, echo
        self.t0_s = robot.time
        self.deadline_s = self.t0_s + time_limit_s
        self.place_limit_s = place_limit_s
        self.log = MissionLog()

    # ---- log ------------------------------------------------------------------------------
    def event(self, kind: str, text: str, **info: Any) -> None:
        truth = getattr(self.robot, "truth", None)
        if truth is not None and "xy_mm" not in info:
            pose = truth()
            info["xy_mm"] = (getattr(pose, "x_mm", None), getattr(pose, "y_mm", None))
        event = Event(self.robot.time - self.t0_s, kind, self.map.me.name, text, **info)
        self.log.events.append(event)
        if self.echo is not None:
            self.echo(str(event))

    def drive(self, action: str, *args: Any) -> Any:
        """Run one driver action with a deadline: the next place must come within
        ``place_limit_s``, and the whole mission within ``time_limit_s``."""
        now = self.robot.time
        if now <= self.deadline_s:
            try:
                return getattr(self.driver, action)(
                    *args, min(self.deadline_s, now + self.place_limit_s))
            except DeadlineReached as exc:
                if self.robot.time <= self.deadline_s:
                    raise MissionError(
                        f"no progress: {action} took more than {self.place_limit_s:g} s "
                        f"after {self.map.me} going {self.heading} ({exc})",
                        expected=f"the next place within {self.place_limit_s:g} s",
                        seen=exc.seen or str(exc),
                    ) from exc
        raise MissionError(
            f"mission time limit of {self.deadline_s - self.t0_s:g} s passed with mail "
            f"{dict(self.bag)} still in the bag",
            expected="every message delivered in time", seen=f"{dict(self.bag)} left",
        )

    # ---- checks ---------------------------------------------------------------------------
    def check_place(self, node: Node, sighting: Sighting) -> None:
        """The opening met must be the kind the map says comes next, and (in the simulator)
        the place the ground truth shows beside the robot."""
        where = f"after {self.map.me} going {self.heading}"
        if sighting.kind != node.kind:
            raise MissionError(
                f"expected {node} {where}, but the opening looked like a {sighting.kind} "
                f"(gap {sighting.gap_mm:.0f} mm)",
                expected=str(node), seen=f"{sighting.kind} (gap {sighting.gap_mm:.0f} mm)",
            )
        label = f"{'door' if node.kind == 'office' else 'corner'}:{node.name}"
        if sighting.truth and label not in sighting.truth:
            raise MissionError(
                f"counted {node} {where}, but the simulator shows {sorted(sighting.truth)} "
                "beside the robot there",
                expected=label, seen=", ".join(sorted(sighting.truth)),
            )

    def check_in_office(self, office: int) -> None:
        truth = getattr(self.robot, "truth", None)
        if truth is None:
            return
        inside = truth().office
        if inside != office:
            raise MissionError(
                f"delivery to {office} does not count: the robot is on the floor of "
                f"{inside if inside is not None else 'no office'}",
                expected=f"on the floor of office {office}", seen=f"office {inside}",
            )

    # ---- the mission ----------------------------------------------------------------------
    def run(self) -> MissionLog:
        self.event("start", f"at {self.map.me} facing {self.heading}, mail {dict(self.bag)}",
                   office=self.map.me.office, heading=self.heading, mail=dict(self.bag))
        self.drive("start", SIDE[self.heading])
        while self.bag:
            here = self.map.me.office
            office, way = ask_planner(self.planner, here, self.heading, self.bag, self.map.ring)
            self.event("plan", f"at {here} facing {self.heading}: go {way} to {office} "
                       f"(mail {dict(self.bag)})", office=office, heading=way, mail=dict(self.bag))
            if way != self.heading:
                self.drive("turn_round", SIDE[way])
                self.heading = way
                self.event("turn", f"turned round, now going {way}", heading=way)
            self.go_to(office)
            self.deliver_here(office)
        self.event("done", f"all mail delivered in {self.robot.time - self.t0_s:.1f} s")
        return self.log

    def go_to(self, office: int) -> None:
        """Follow the block to ``office`` counting every place on the way; stop in its door."""
        side = SIDE[self.heading]
        for node in self.map.path(office, self.heading):
            sighting = self.drive("find_place", side)
            self.check_place(node, sighting)
            self.map.advance(self.heading)
            self.event("pass", f"{node} (gap {sighting.gap_mm:.0f} mm)", office=node.office)
            if node.kind == "corner":
                self.drive("turn_corner", side, sighting)
        self.drive("stop_at_door", side)

    def deliver_here(self, office: int) -> None:
        side = SIDE[self.heading]
        self.drive("enter_office", side)
        self.check_in_office(office)
        count = self.bag.pop(office)
        self.robot.led(0, True)
        self.event("deliver", f"{count} message{'s' * (count != 1)} for {office}",
                   office=office, mail={office: count})
        self.robot.led(0, False)
        self.drive("exit_office", side)


def deliver(
    robot: Any,
    mail: Mapping[int, int] | Iterable[int],
    start: int,
    heading: str,
    planner: Planner = plan_next,
    world: Any = None,
    *,
    time_limit_s: float = 900.0,
    place_limit_s: float = 60.0,
    echo: Callable[[str], None] | None = None,
    driver: Any = None,
) -> MissionLog:
    """Deliver a bag of mail with ``robot``, placed in the corridor at office ``start`` facing
    ``heading`` ("cw" or "ccw"), choosing each next office with ``planner``.

    ``mail`` is a mapping office -> messages or a list of offices (one per message). The map
    comes from ``world`` or, on the simulator, from ``robot.world``. ``echo`` (for example
    ``print``) receives each log line as it happens. ``time_limit_s`` bounds the whole
    mission and ``place_limit_s`` the time from one place to the next (robot time). On any
    failure the robot is stopped and a :class:`MissionError` says what was expected and seen.

    Example:
        >>> robot = bard_lab.connect("sim", world="bard", start=(101, "cw"))  # doctest: +SKIP
        >>> deliver(robot, {102: 1, 104: 2}, 101, "cw").deliveries             # doctest: +SKIP
        [(102, 1), (104, 2)]
    """
    if heading not in HEADINGS:
        raise ValueError(f"heading must be 'cw' or 'ccw', got {heading!r}")
    if not callable(planner):
        raise TypeError(f"planner must be a function like plan_next, got {planner!r}")
    world = world if world is not None else getattr(robot, "world", None)
    if world is None:
        raise ValueError("no map: pass world=... (a World or world name) for a real robot")
    if isinstance(world, str):
        from .sim.world import World

        world = World.load(world)
    topomap = Topomap.from_world(world)
    if start not in topomap.ring:
        raise ValueError(f"start office {start!r} is not on the map {topomap.ring}")
    topomap.place_me(start)
    bag = make_bag(mail, topomap.ring)
    if driver is None:
        driver = BehaviourDriver(robot, world)
    mission = Mission(robot, driver, topomap, bag, heading, planner, time_limit_s,
                      place_limit_s, echo)
    mission.log.world = world
    try:
        mission.run()
    except BaseException as exc:
        _stop_quietly(robot)
        mission.log.trajectory_mm = list(getattr(driver, "trajectory_mm", []))
        if isinstance(exc, MissionError):
            exc.log = mission.log  # what happened up to the failure, for a picture
        raise
    robot.stop()
    mission.log.trajectory_mm = list(getattr(driver, "trajectory_mm", []))
    return mission.log


def _stop_quietly(robot: Any) -> None:
    """Stop the motors without hiding the error that is already on its way up."""
    try:
        robot.stop()
    except Exception:  # noqa: BLE001 - the original error matters more
        pass


def _door_centre(place: Any) -> tuple[float, float] | None:
    """The centre (x_mm, y_mm) of an office's door, from a World place (None if unknown)."""
    door = getattr(place, "door", None)
    if door is None:
        return None
    centre = getattr(door, "centre", None) or getattr(door, "center", None)
    if centre is None and isinstance(door, (tuple, list)) and door:
        centre = door[0]
    return (float(centre[0]), float(centre[1])) if centre is not None else None


def plot_run(log: MissionLog, ax: Any = None) -> Any:
    """Draw a mission: the world's walls, its doors, the trajectory (simulator) and the
    deliveries numbered in order. Returns the matplotlib Axes.

    Example:
        >>> plot_run(log).figure.savefig("run.png")   # doctest: +SKIP
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7, 6))
    world = log.world
    for (x0, y0), (x1, y1) in getattr(world, "walls", []):
        ax.plot([x0, x1], [y0, y1], color="black", lw=2)
    for place in getattr(world, "places", []):
        centre = _door_centre(place)
        if centre is not None:
            ax.plot(*centre, "s", color="tab:blue", ms=5)
            ax.annotate(place.name, centre, xytext=(4, 4), textcoords="offset points",
                        color="tab:blue", fontsize=8)
    if log.trajectory_mm:
        xs = [p[1] for p in log.trajectory_mm]
        ys = [p[2] for p in log.trajectory_mm]
        ax.plot(xs, ys, color="tab:orange", lw=1, label="trajectory")
        ax.plot(xs[0], ys[0], "o", color="tab:green", label="start")
    for k, event in enumerate(log.of_kind("deliver"), start=1):
        if event.xy_mm is not None and None not in event.xy_mm:
            ax.plot(*event.xy_mm, "o", color="tab:red", ms=14, alpha=0.6)
            ax.annotate(str(k), event.xy_mm, ha="center", va="center", color="white",
                        fontweight="bold")
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    delivered = ", ".join(f"{o}" for o, _ in log.deliveries) or "none"
    ax.set_title(f"BARD on {getattr(world, 'name', 'the map')}: delivered to {delivered}")
    if log.trajectory_mm:
        ax.legend(loc="upper right", fontsize=8)
    return ax


# ---- the driver: BARD's motion round the block, on the Robot API -------------------------------

@dataclass
class DriveParams:
    """The driver's settings, in sensor counts, Khepera speed units and mm."""

    speed_units: int = 8             # cruising speed (64 mm/s)
    target_counts: int = 250         # side reading held while following the wall
    gain_units_per_count: float = 0.02  # steering (speed units) per count of side error
    max_steer_units: int = 4         # steering limit
    near_counts: int = 700           # diagonal reading: too close, turn away (the paper's limit)
    front_counts: int = 500          # front reading: a wall ahead (an inside corner)
    threshold_counts: int = 120      # opening detector: drop between two readings
    rearm_counts: int = 150          # the wall is back (detector re-arms, the opening ends)
    noise_gap_mm: float = 12.0       # openings shorter than this are noise, not places
    corner_gap_mm: float = 0.0       # longer openings are corners; 0: 1.5 x the widest door
    corner_run_mm: float = 25.0      # run on past a wall's end before turning round it
    enter_mm: float = 95.0           # drive from the door line into the office
    find_mm: float = 160.0           # at most this far to see the wall again after a turn
    lost_mm: float = 250.0           # following with the wall out of sight this far: lost


class BehaviourDriver:
    """Moves a robot round the office block for :func:`deliver`: follows the block wall on one
    side, finds the next opening with the streaming opening detector, measures how long it is
    (a door is short, a corner long, an inside corner is a wall ahead), turns corners, stops in
    a door, enters and leaves offices, and turns round.

    State between calls: the robot is in the corridor beside the block, facing along it; after
    :meth:`find_place` it is at the far end of the opening it measured.
    """

    def __init__(self, robot: Any, world: Any, params: DriveParams | None = None) -> None:
        from . import khepera
        from .detect import OpeningDetector

        self.robot, self.p = robot, params or DriveParams()
        self.khepera, self._detector_class = khepera, OpeningDetector
        widths = [p.door.width_mm for p in getattr(world, "places", [])
                  if getattr(p, "door", None) is not None]
        self.corner_gap_mm = self.p.corner_gap_mm or 1.5 * max(widths, default=70.0)
        self.last: Sighting | None = None
        self.trajectory_mm: list[tuple[float, float, float]] = []
        self.truth = getattr(robot, "truth", None)

    # ---- low-level -------------------------------------------------------------------------
    def _sensors(self, side: str) -> tuple[int, int, int]:
        """(side, diagonal, front) readings for ``side``."""
        prox = self.robot.proximity()
        if side == "right":
            return prox[5], prox[4], max(prox[2], prox[3])
        return prox[0], prox[1], max(prox[2], prox[3])

    def _odometer_mm(self) -> float:
        left, right = self.robot.wheel_counts()
        return (left + right) / 2 * self.khepera.MM_PER_PULSE

    def _record(self) -> Any:
        """Log the pose and return the ground truth (simulator only; None on a real robot)."""
        if self.truth is None:
            return None
        t = self.truth()
        self.trajectory_mm.append((self.robot.time, t.x_mm, t.y_mm))
        return t

    def _check_time(self, deadline_s: float, doing: str) -> None:
        if self.robot.time > deadline_s:
            self.robot.stop()
            raise DeadlineReached(f"still {doing}", expected="the next place", seen=doing)

    def _steer(self, side: str, reading: int, diagonal: int) -> tuple[int, int]:
        """Wheel speeds that hold the side reading at the target (positive turns to the wall)."""
        p = self.p
        if diagonal > p.near_counts:
            turn = -p.max_steer_units
        else:
            turn = p.gain_units_per_count * (p.target_counts - max(reading, diagonal // 2))
            turn = max(-p.max_steer_units, min(p.max_steer_units, round(turn)))
        towards = turn if side == "right" else -turn
        return p.speed_units + towards, p.speed_units - towards

    # ---- actions for deliver() ---------------------------------------------------------------
    def start(self, side: str, deadline_s: float) -> None:
        """The robot starts beside a door, facing along the block: nothing to do but log."""
        self._record()

    def find_place(self, side: str, deadline_s: float) -> Sighting:
        """Follow the wall to the next opening and measure it. Starting beside an opening
        (a door just left), first drive straight on until the wall is back in view."""
        self._regain_wall(side, deadline_s)
        while True:
            sighting = self._next_opening(side, deadline_s)
            if sighting.kind == "corner" or sighting.gap_mm >= self.p.noise_gap_mm:
                self.last = sighting
                return sighting

    def _next_opening(self, side: str, deadline_s: float) -> Sighting:
        p = self.p
        detector = self._detector_class(p.threshold_counts, p.rearm_counts)
        lost_from = None
        while True:
            self._check_time(deadline_s, f"following the wall on the {side}")
            reading, diagonal, front = self._sensors(side)
            truth = self._record()
            if front > p.front_counts:  # a wall ahead: an inside corner
                self.robot.stop()
                seen = {getattr(truth, side)} if truth is not None else set()
                return Sighting("corner", 0.0, frozenset(seen))
            if detector.update(reading):
                return self._measure(side, deadline_s)
            if reading < p.rearm_counts // 2:
                lost_from = self._odometer_mm() if lost_from is None else lost_from
                if self._odometer_mm() - lost_from > p.lost_mm:
                    self.robot.stop()
                    raise MissionError(f"lost the wall on the {side}: nothing seen for "
                                       f"{p.lost_mm:g} mm", expected=f"the block wall on the "
                                       f"{side}", seen=f"side reading {reading}")
            else:
                lost_from = None
            self.robot.set_speed(*self._steer(side, reading, diagonal))

    def _measure(self, side: str, deadline_s: float) -> Sighting:
        """Drive straight through an opening until the wall is back (a door) or it has gone on
        longer than any door (a corner). Returns the sighting; the robot is at its far end."""
        p = self.p
        start_mm, seen = self._odometer_mm(), set()
        self.robot.set_speed(p.speed_units, p.speed_units)
        while True:
            self._check_time(deadline_s, "crossing an opening")
            reading, _, front = self._sensors(side)
            truth = self._record()
            if truth is not None:
                seen.add(getattr(truth, side))
            gap = self._odometer_mm() - start_mm
            if reading >= p.rearm_counts:
                self.robot.stop()
                return Sighting("office", gap, frozenset(seen))
            if gap > self.corner_gap_mm or front > p.front_counts:
                self.robot.stop()
                return Sighting("corner", gap, frozenset(seen))

    def turn_corner(self, side: str, sighting: Sighting, deadline_s: float) -> None:
        """Round a corner: an outside one (the wall ended) turns towards ``side``, an inside
        one (a wall ahead) turns away from it."""
        towards = self.robot.turn_right if side == "right" else self.robot.turn_left
        away = self.robot.turn_left if side == "right" else self.robot.turn_right
        if sighting.gap_mm == 0.0:
            away(90)
        else:
            self.robot.move_forward(self.p.corner_run_mm - sighting.gap_mm)
            towards(90)
        self._record()

    def _regain_wall(self, side: str, deadline_s: float) -> None:
        """Drive straight until the side sensor sees the wall again."""
        start_mm = self._odometer_mm()
        self.robot.set_speed(self.p.speed_units, self.p.speed_units)
        while self._sensors(side)[0] < self.p.rearm_counts:
            self._check_time(deadline_s, f"looking for the wall on the {side}")
            self._record()
            if self._odometer_mm() - start_mm > self.p.find_mm:
                self.robot.stop()
                raise MissionError(f"lost the wall on the {side}: not seen within "
                                   f"{self.p.find_mm:g} mm", expected=f"a wall on the {side}",
                                   seen="nothing")
        self.robot.stop()

    def stop_at_door(self, side: str, deadline_s: float) -> None:
        """Back up from the far end of the door just measured to its middle."""
        if self.last is not None and self.last.kind == "office":
            self.robot.move_forward(-self.last.gap_mm / 2)
        self.last = None
        self._record()

    def enter_office(self, side: str, deadline_s: float) -> None:
        (self.robot.turn_right if side == "right" else self.robot.turn_left)(90)
        self.robot.move_forward(self.p.enter_mm)
        self._record()

    def exit_office(self, side: str, deadline_s: float) -> None:
        self.robot.move_forward(-self.p.enter_mm)
        (self.robot.turn_left if side == "right" else self.robot.turn_right)(90)
        self._record()

    def turn_round(self, side: str, deadline_s: float) -> None:
        """Turn 180 degrees in the corridor; the block is then on ``side``."""
        self.robot.turn_left(180)
        self._record()
