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

import math
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from numbers import Integral
from typing import Any

from .errors import BardLabError, RobotError
from .planner import HEADINGS, plan_next
from .topomap import Node, Topomap

#: The side of the robot the office block is on, for each travel direction (see TEAM.md).
SIDE = {"cw": "right", "ccw": "left"}

Planner = Callable[[int, str, dict, list], Any]

#: A corner counted in the simulator is right if the robot turned within this of its point.
CORNER_CHECK_MM = 100.0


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
            except RobotError as exc:
                raise MissionError(
                    f"{action} failed after {self.map.me} going {self.heading}: {exc}",
                    expected=f"{action} to finish", seen=str(exc),
                ) from exc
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
    def check_kind(self, node: Node, sighting: Sighting) -> None:
        """The opening met must be the kind the map says comes next."""
        if sighting.kind != node.kind:
            raise MissionError(
                f"expected {node} after {self.map.me} going {self.heading}, but the opening "
                f"looked like a {sighting.kind} (gap {sighting.gap_mm:.0f} mm)",
                expected=str(node), seen=f"{sighting.kind} (gap {sighting.gap_mm:.0f} mm)",
            )

    def check_truth(self, node: Node, sighting: Sighting) -> None:
        """In the simulator, the place counted must be the one the ground truth showed
        beside the robot while it crossed the opening (or turned the corner). The simulator
        names a corner only within IR range of its point, so a corner also counts when the
        robot has just turned within ``CORNER_CHECK_MM`` of that point."""
        where = f"after {self.map.me} going {self.heading}"
        label = f"{'door' if node.kind == 'office' else 'corner'}:{node.name}"
        if sighting.truth and label not in sighting.truth and not self.near_corner(node):
            raise MissionError(
                f"counted {node} {where}, but the simulator shows {sorted(sighting.truth)} "
                "beside the robot there",
                expected=label, seen=", ".join(sorted(sighting.truth)),
            )

    def near_corner(self, node: Node) -> bool:
        """True if ``node`` is a corner of the world whose point the simulated robot is near."""
        truth, world = getattr(self.robot, "truth", None), self.log.world
        if node.kind != "corner" or truth is None or not hasattr(world, "place"):
            return False
        t = truth()
        x_mm, y_mm = world.place(node.name).at
        return math.hypot(t.x_mm - x_mm, t.y_mm - y_mm) <= CORNER_CHECK_MM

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
            sighting = self.drive("find_place", side, node)
            self.check_kind(node, sighting)
            if node.kind == "corner":
                seen = self.drive("turn_corner", side, sighting)
                sighting = replace(sighting, truth=sighting.truth | frozenset(seen or ()))
            self.check_truth(node, sighting)
            self.map.advance(self.heading)
            self.event("pass", f"{node} (gap {sighting.gap_mm:.0f} mm)", office=node.office)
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


# ---- the driver: BARD's motion round the block --------------------------------------------------

@dataclass(frozen=True)
class DriveParams:
    """The driver's numbers, in sensor counts, Khepera speed units and mm.

    The side reading rises steeply as the wall gets closer (about 800 counts at 25 mm of clear
    space, 300 at 30 mm in the simulator's model), so the follower steers in proportion to how
    far the side reading is from ``target_counts``, and turns away when the 45-degree sensor
    shows the nose closing in. The opening detector of :mod:`bard_lab.detect` is fed one side
    reading every ``sample_mm`` of travel, so that a door's edge gives a drop well above its
    threshold at any speed, while drift stays below it.
    """

    speed_units: int = 8
    target_counts: int = 800
    deg_per_count: float = 0.016    # side error -> angle to the wall (degrees per count)
    max_angle_deg: float = 8.0       # never aim more than this off the wall's direction
    near_counts: int = 600           # 45-degree reading: nose closing in, aim away
    units_per_deg: float = 0.5       # heading error -> steering (speed units per degree)
    learn_mm: float = 60.0          # the wall's direction: mean heading over this distance
    learn_min_counts: int = 0        # ... of following with the side reading in this range
    learn_max_counts: int = 1024
    max_turn_units: int = 3
    front_counts: int = 450          # a wall ahead (an inside corner, or the corridor's end)
    sample_mm: float = 6.0
    settle_mm: float = 15.0          # follow this far before looking for openings
    threshold_counts: float = 150.0
    rearm_counts: float = 200.0      # the side wall is back at this reading
    low_counts: int = 100            # an opening is confirmed when the side reading is below
    noise_gap_mm: float = 25.0       # an opening not confirmed within this is noise
    door_min_mm: float = 45.0        # a door's opening is at least this long ...
    door_max_mm: float = 110.0       # ... and at most this; longer ones are corners
    door_slack: float = 1.35         # where the map has a door, allow this times door_max_mm
    corner_advance_mm: float = 45.0  # at an outside corner: from the confirmation to the turn
    seek_angle_deg: float = 8.0      # looking for the wall: aim this much towards it
    cross_angle_deg: float = 10.0    # crossing an opening: the same, to meet a door's far side
    clear_deg: float = 15.0          # a wall ahead at a door's far side: turn this much away
    clear_retries: int = 2           # ... at most this many times before calling it a corner
    inside_stop_counts: int = 750    # at an inside corner, creep up until the front reads this
    creep_mm: float = 30.0           # ... or at most this far
    inside_back_mm: float = 40.0     # an inside corner found where the side wall ends: back up
    enter_mm: float = 100.0          # from the corridor into an office (stops at a wall)
    office_wall_counts: int = 600
    exit_extra_mm: float = 0.0       # back out this much further than the robot went in
    seek_retries: int = 2            # not found: turn ``seek_turn_deg`` towards it, try again
    seek_turn_deg: float = 12.0
    seek_mm: float = 150.0           # furthest to drive looking for a wall
    stall_s: float = 2.0             # wheels still this long while driving: stuck
    lost_mm: float = 200.0           # following with no wall in view this far: lost


class BehaviourDriver:
    """Moves a robot round the office block for :func:`deliver`, on the Robot API: follows
    the block wall on one side, finds the next door or corner with the streaming opening
    detector (or a wall ahead: an inside corner), measures the opening by holding its course
    until the wall is back, turns corners, stops in a door, and enters, leaves and turns round
    with :func:`bard_lab.behaviors.enter_office`, ``exit_office`` and ``turn_around``.

    Between actions the robot is in the corridor beside the block, facing along it.
    ``trajectory_mm`` collects (t_s, x_mm, y_mm) in the simulator.
    """

    def __init__(self, robot: Any, world: Any = None, params: DriveParams | None = None) -> None:
        from . import khepera
        from .detect import OpeningDetector

        self.robot, self.p = robot, params or DriveParams()
        self.k, self.detector_class = khepera, OpeningDetector
        self.labels: list[str] = []
        self.trajectory_mm: list[tuple[float, float, float]] = []
        self.truth = getattr(robot, "truth", None)
        self.last: Sighting | None = None
        self.wall_deg = 0.0  # the odometry heading of the wall being followed
        self.confirmed_mm = 0.0  # from the detection to the confirmation of the last opening
        self.inside_at_wall_end = False  # stopped at an inside corner where the side wall ends
        self.stall_mm = 0.0  # the odometer when it last moved, and since when
        self.stall_since_s: float | None = None
        self.entered_mm = 0.0  # how far the robot drove into the office it is in
        self.after_inside_turn = False  # just turned an inside corner: a door may start here

    # ---- sensing and bookkeeping -------------------------------------------------------------
    def _read(self, side: str) -> tuple[int, int, int]:
        """(side 90, side 45, front) readings."""
        prox = self.robot.proximity()
        s, d = (5, 4) if side == "right" else (0, 1)
        self._record(side)
        return prox[s], prox[d], max(prox[2], prox[3])

    def _record(self, side: str | None = None) -> None:
        """Log the pose, and what the ground truth shows beside the robot (simulator only)."""
        if self.truth is not None:
            t = self.truth()
            self.trajectory_mm.append((self.robot.time, t.x_mm, t.y_mm))
            if side is not None:
                self.labels.append(getattr(t, side))

    def _odometer_mm(self) -> float:
        left, right = self.robot.wheel_counts()
        return (left + right) / 2 * self.k.MM_PER_PULSE

    def _check_time(self, deadline_s: float, doing: str) -> None:
        """Raise when the deadline has passed, or the robot has not gone 2 mm for
        ``stall_s`` while driving (it is pushing against a wall)."""
        now = self.robot.time
        if now > deadline_s:
            self.robot.stop()
            raise DeadlineReached(f"still {doing}", expected="the next place", seen=doing)
        travel_mm = self._odometer_mm()
        if self.stall_since_s is None or abs(travel_mm - self.stall_mm) > 2.0:
            self.stall_mm, self.stall_since_s = travel_mm, now
        elif now - self.stall_since_s > self.p.stall_s:
            self.robot.stop()
            raise MissionError(
                f"stuck while {doing}: the robot has not moved for {self.p.stall_s:g} s "
                "(pushing against a wall?)", expected="the robot moving", seen="no wheel motion")

    def _heading_deg(self) -> float:
        """The heading from the wheel encoders (odometry), degrees counter-clockwise."""
        left, right = self.robot.wheel_counts()
        return math.degrees((right - left) * self.k.MM_PER_PULSE / self.k.WHEEL_BASE_MM)

    def _steer(self, aim_deg: float) -> tuple[int, int]:
        """Speeds that turn the robot to the odometry heading ``aim_deg``."""
        p = self.p
        error = (aim_deg - self._heading_deg() + 180.0) % 360.0 - 180.0
        turn = max(-p.max_turn_units, min(p.max_turn_units, round(p.units_per_deg * error)))
        return p.speed_units - turn, p.speed_units + turn

    def _aim_deg(self, side: str, reading: int, diagonal: int) -> float:
        """Where to point: along the wall, turned away from it in proportion to how much
        the side reading is above the target (towards it when below), within
        ``max_angle_deg``; fully away when the 45-degree sensor shows the nose closing in
        (with the side reading near the target too: a door's jamb alone lights the 45)."""
        p = self.p
        closing_in = diagonal > p.near_counts and reading > p.target_counts * 3 // 4
        away = p.max_angle_deg if closing_in else max(
            -p.max_angle_deg, min(p.max_angle_deg, p.deg_per_count * (reading - p.target_counts)))
        return self.wall_deg + (away if side == "right" else -away)

    # ---- the driving loops -----------------------------------------------------------------
    def _follow(self, side: str, deadline_s: float, resume: bool = False) -> str:
        """Follow the wall until an opening starts ("opening") or a wall is ahead ("ahead").
        With ``resume`` (going on after a blip), a side reading already below ``low_counts``
        is an opening too: the detector's previous reading was taken before the blip."""
        p = self.p
        detector = self.detector_class(p.threshold_counts, p.rearm_counts)
        fed_mm = seen_mm = last_mm = start_mm = self._odometer_mm()
        first = True
        while True:
            self._check_time(deadline_s, f"following the wall on the {side}")
            reading, diagonal, front = self._read(side)
            now_mm = self._odometer_mm()
            if front >= p.front_counts:
                self.robot.stop()
                return "ahead"
            settled = resume or now_mm - start_mm >= p.settle_mm  # past a door's jamb
            if reading < p.low_counts and (resume or (settled and not first)):
                return "opening"  # a slow fall the detector missed, or still in an opening
            if not settled:
                pass
            elif first or now_mm - fed_mm >= p.sample_mm:
                first, fed_mm = False, now_mm
                if detector.update(reading):
                    return "opening"
            if p.learn_min_counts <= reading < p.learn_max_counts:
                # the odometry heading drifts (the wheels slip): re-learn where the wall runs
                # as the average heading over the last ``learn_mm`` of following, while the
                # wall is near the set-point (so the robot is running along it)
                weight = min(1.0, (now_mm - last_mm) / p.learn_mm)
                error = (self._heading_deg() - self.wall_deg + 180.0) % 360.0 - 180.0
                self.wall_deg += weight * error
            last_mm = now_mm
            if reading >= p.rearm_counts:
                seen_mm = now_mm
            elif now_mm - seen_mm > p.lost_mm:
                self.robot.stop()
                raise MissionError(
                    f"lost the wall on the {side}: not seen for {p.lost_mm:g} mm",
                    expected=f"the block wall on the {side}", seen=f"side reading {reading}")
            self.robot.set_speed(*self._steer(self._aim_deg(side, reading, diagonal)))

    def _straight(self, side: str, deadline_s: float, max_mm: float, doing: str,
                  until_low: bool = False, towards_deg: float = 0.0) -> tuple[str, float]:
        """Hold the course until the side wall is in view ("wall"; with ``until_low``: until
        the side reading is below ``low_counts``, "low"), a wall is ahead ("ahead") or
        ``max_mm`` is driven ("far"), aiming ``towards_deg`` off the wall's direction towards
        it. Returns why, and the distance driven."""
        p = self.p
        start_mm = self._odometer_mm()
        aim_deg = self.wall_deg + (-towards_deg if side == "right" else towards_deg)
        while True:
            self.robot.set_speed(*self._steer(aim_deg))
            self._check_time(deadline_s, doing)
            reading, _, front = self._read(side)
            gone_mm = self._odometer_mm() - start_mm
            side_why = ("low" if reading < p.low_counts else "") if until_low else (
                "wall" if reading >= p.rearm_counts else "")
            why = (side_why or ("ahead" if front >= p.front_counts else "")
                   or ("far" if gone_mm >= max_mm else ""))
            if why:
                self.robot.stop()
                return why, gone_mm

    # ---- actions for deliver() ---------------------------------------------------------------
    def start(self, side: str, deadline_s: float) -> None:
        """The robot starts beside its office's door, facing along the block."""
        self.wall_deg = self._heading_deg()
        self._record()

    def find_place(self, side: str, node: Node, deadline_s: float) -> Sighting:
        """Follow the wall to the next place (the map says ``node`` comes next) and judge it:
        an opening whose wall comes back within a door's length is a door; a longer one, or
        one that runs into a wall ahead before a door's length, is a corner; a wall ahead
        while following is an inside corner. Where the map has an inside corner, the end of
        the side wall is taken as the corner too (a door may follow it at once, so the wall
        ahead can be too short for the front sensors)."""
        p, kind = self.p, node.kind
        inside = kind == "corner" and node.inside
        if self.after_inside_turn:
            self.after_inside_turn = False
            reading, _, _ = self._read(side)
            if reading < p.rearm_counts:  # a door starts right after the inside corner
                return self._measure(side, kind, deadline_s)
        why, _ = self._straight(side, deadline_s, p.seek_mm, "looking for the wall",
                                towards_deg=p.seek_angle_deg)
        for _ in range(p.seek_retries):  # the paper's FindWall: turn towards it, go on
            if why != "far":
                break
            self.wall_deg += -p.seek_turn_deg if side == "right" else p.seek_turn_deg
            why, _ = self._straight(side, deadline_s, p.seek_mm, "looking for the wall",
                                    towards_deg=p.seek_angle_deg)
        if why == "far":
            raise MissionError(f"lost the wall on the {side}: not seen within {p.seek_mm:g} mm",
                               expected=f"the block wall on the {side}", seen="no wall")
        resume, clearings = False, 0
        while True:
            self.labels = []
            if why == "ahead" or self._follow(side, deadline_s, resume) == "ahead":
                if inside or clearings >= p.clear_retries:
                    return Sighting("corner", 0.0, frozenset(self.labels[-10:]))
                # the map has no inside corner here: a door's jamb or the corridor's far
                # wall is ahead, so turn a little away from the wall side and go on
                clearings, why, resume = clearings + 1, "", False
                self.wall_deg += p.clear_deg if side == "right" else -p.clear_deg
                self._turn_to(self.wall_deg)
                continue
            if inside:  # the side wall may have ended where the map has an inside corner
                why, self.confirmed_mm = self._straight(
                    side, deadline_s, p.noise_gap_mm, "checking an opening", until_low=True)
                if why != "far":
                    self.inside_at_wall_end = why == "low"
                    return Sighting("corner", 0.0, frozenset(self.labels[-10:]))
                resume, why = True, ""
                continue
            sighting = self._measure(side, kind, deadline_s)
            if sighting is not None:
                return sighting
            resume = True

    def _measure(self, side: str, kind: str, deadline_s: float) -> Sighting | None:
        """Cross an opening the detector has just reported. It is confirmed when the side
        reading falls below ``low_counts`` within ``noise_gap_mm`` (else it was noise: None),
        and ends when the wall is back, a wall is ahead, or it is longer than any door."""
        p = self.p
        self.labels = []
        why, gap_mm = self._straight(side, deadline_s, p.noise_gap_mm, "crossing an opening",
                                     until_low=True)
        if why == "far":
            return None
        self.confirmed_mm = gap_mm
        if why == "low":
            longest_mm = p.door_max_mm * (p.door_slack if kind == "office" else 1.0)
            why, more_mm = self._straight(side, deadline_s, longest_mm - gap_mm,
                                          "crossing an opening",
                                          towards_deg=p.cross_angle_deg if kind == "office" else 0)
            gap_mm += more_mm
        labels = frozenset(self.labels)
        if why == "wall":
            self.last = Sighting("office", gap_mm, labels)
        elif why == "ahead" and kind == "office" and gap_mm >= p.door_min_mm:
            # a door's far side (its jamb, or an inside corner just after it) ahead: turn a
            # little away from it, to follow on
            self.last = Sighting("office", gap_mm, labels)
            self._turn_to(self._heading_deg() + (p.clear_deg if side == "right" else -p.clear_deg))
        else:
            self.last = Sighting("corner", gap_mm, labels)
        return self.last

    def turn_corner(self, side: str, sighting: Sighting, deadline_s: float) -> set[str]:
        """Round the corner just found: towards ``side`` at an outside corner (the wall
        ended), away from it at an inside one (a wall ahead). Returns what the ground truth
        showed beside the robot meanwhile (simulator only)."""
        self.labels = []
        clockwise = -1.0 if side == "right" else 1.0  # turning towards the wall side
        if sighting.gap_mm == 0.0:
            if self.inside_at_wall_end:  # back up level with the corridor beyond the corner
                back_mm = self.p.inside_back_mm + self.confirmed_mm
                self.robot.move_forward(-back_mm, self.p.speed_units)
            else:
                self._creep(side, deadline_s)
            self.inside_at_wall_end = False
            self.wall_deg -= 90.0 * clockwise
            self.after_inside_turn = True
            seen = set(self.labels)
            self._turn_to(self.wall_deg)
            self._record()
            return seen
        else:
            back_mm = sighting.gap_mm - self.confirmed_mm  # driven since the confirmation
            self.robot.move_forward(self.p.corner_advance_mm - back_mm, self.p.speed_units)
            self._record(side)
            self.wall_deg += 90.0 * clockwise
        self._turn_to(self.wall_deg)
        self._record(side)
        return set(self.labels)

    def _turn_to(self, heading_deg: float) -> None:
        """Spin on the spot to the odometry heading ``heading_deg`` (the shorter way)."""
        turn = (heading_deg - self._heading_deg() + 180.0) % 360.0 - 180.0
        if turn > 0:
            self.robot.turn_left(turn, self.p.speed_units)
        elif turn < 0:
            self.robot.turn_right(-turn, self.p.speed_units)

    def _creep(self, side: str, deadline_s: float) -> None:
        """Up to the wall ahead, until a front sensor reads ``inside_stop_counts``."""
        p = self.p
        start_mm = self._odometer_mm()
        self.robot.set_speed(p.speed_units // 2, p.speed_units // 2)
        while self._read(side)[2] < p.inside_stop_counts:
            self._check_time(deadline_s, "creeping up to an inside corner")
            if self._odometer_mm() - start_mm >= p.creep_mm:
                break
        self.robot.stop()

    def stop_at_door(self, side: str, deadline_s: float) -> None:
        """Drive back from the far end of the door just measured to its middle: the edges
        were seen by the side sensor, which is ahead of the robot's centre."""
        last = self.last if self.last is not None and self.last.kind == "office" else None
        if last is not None:
            ahead_mm = self.k.SENSOR_POSES[self.k.RIGHT_SIDE].x_mm
            self.robot.move_forward(-(last.gap_mm / 2 - ahead_mm), self.p.speed_units)
        self.last = None
        self._record()

    def enter_office(self, side: str, deadline_s: float) -> None:
        """Turn square to the door and drive in, stopping short of a wall ahead."""
        p = self.p
        self._turn_to(self.wall_deg + (-90.0 if side == "right" else 90.0))
        start_mm = self._odometer_mm()
        self.robot.set_speed(p.speed_units, p.speed_units)
        while self._odometer_mm() - start_mm < p.enter_mm:
            self._check_time(deadline_s, "entering an office")
            prox = self.robot.proximity()
            self._record()
            if max(prox[2], prox[3]) >= p.office_wall_counts:
                break
        self.robot.stop()
        self.entered_mm = self._odometer_mm() - start_mm

    def exit_office(self, side: str, deadline_s: float) -> None:
        """Back out the way the robot came in and face along the corridor again."""
        self.robot.move_forward(-(self.entered_mm + self.p.exit_extra_mm), self.p.speed_units)
        self._turn_to(self.wall_deg)
        self._record()

    def turn_round(self, side: str, deadline_s: float) -> None:
        """Turn 180 degrees in the corridor; the block is then on ``side``."""
        self.wall_deg += 180.0
        self._turn_to(self.wall_deg)
        self._record()
