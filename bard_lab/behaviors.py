"""BARD's behaviours: find a wall, follow it, turn corners, enter and leave an office.

After McClarigan & Harlan, BARD (2000): the robot looks for a wall by alternately turning and
moving forward; it follows a wall keeping its side reading below a *too-close* limit (turning
away slightly above it) and turning back when the reading shows it drifting off; it tells a
door or a corner from drift by how fast the side reading falls (:mod:`bard_lab.detect`); and it
does everything on either side, so it can go round the office block both ways.

The wall follower keeps that rule (above the set-point between the too-far and too-close
limits, turn away; below it, the robot has drifted off: turn back), and by default
(``rule="heading"``) measures the robot's angle to the wall with the wheel encoders rather
than from the side reading's trend, which the sensor's steep, saturating response makes a poor
guide; ``rule="paper"`` is the readings-only form and ``rule="bang_bang"`` the rule word for
word (see :class:`WallFollower` and docs/behaviors.md for how they compare).

Every behaviour takes any :class:`bard_lab.Robot` (simulator or serial) and uses only the
common API; times come from ``robot.time``. All the tunable numbers are in
:class:`WallFollowParams`, in sensor counts, Khepera speed units, mm and degrees.

``side`` is the side of the robot the wall is on: ``"right"`` (sensors 5 = right 90 and
4 = right 45; going clockwise round the block) or ``"left"`` (sensors 0 and 1; counter-clockwise).

Example:
    >>> import bard_lab
    >>> from bard_lab.behaviors import follow_wall
    >>> with bard_lab.connect("sim", seed=1, start=(101, "cw")) as robot:  # doctest: +SKIP
    ...     result = follow_wall(robot, "right", until={"opening"}, max_s=30)
    >>> result.reason                                                      # doctest: +SKIP
    'opening'
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field, replace
from numbers import Real

from . import khepera
from .detect import OpeningDetector
from .errors import MotionTimeout
from .robot import Robot

__all__ = [
    "BlockRun",
    "CornerResult",
    "CrossResult",
    "FindWallResult",
    "FollowResult",
    "FollowSample",
    "OfficeVisit",
    "PlaceEvent",
    "WallFollowParams",
    "WallFollower",
    "cross_opening",
    "enter_office",
    "exit_office",
    "find_wall",
    "follow_block",
    "follow_wall",
    "odometry_heading_deg",
    "opposite",
    "side_sensors",
    "turn_around",
    "turn_corner",
]

SIDES = ("left", "right")
#: The wall-following rules (see :class:`WallFollower`).
RULES = ("heading", "paper", "bang_bang")
#: Why :func:`follow_wall` can stop (besides a time or distance limit).
STOP_REASONS = frozenset({"opening", "wall_back", "wall_ahead"})


@dataclass(frozen=True)
class WallFollowParams:
    """Every tunable number of the behaviours, with its unit. Change one with
    ``dataclasses.replace(WallFollowParams(), too_close_counts=900)``.

    Control step (:func:`follow_wall`):

    - ``period_s``: shortest control step (robot time; the loop sleeps to fill it). With the
      default 10 units (80 mm/s) a step is about 10 mm of travel, which makes a door's edge a
      drop of several hundred counts from one step to the next.
    - ``reads_per_step``: proximity reads (N commands) averaged per step, to halve the noise.
    - ``cruise_speed_units``: forward speed of both wheels when going straight.
    - ``turn_delta_units``: largest wheel-speed difference of a steering turn.

    Wall following, ``rule="heading"`` (the default; see :class:`WallFollower`): the paper's
    too-close/too-far idea, steering to a heading measured by the wheel encoders:

    - ``deg_per_count`` / ``max_angle_deg``: how far from the wall's direction to aim, per
      count the side reading is above the set-point (away) or below it (towards), at most
      this; saturated, or the 45 degree sensor above ``diag_too_close_counts``: fully away.
    - ``units_per_deg``: wheel-speed difference per degree of heading error (at most
      ``turn_delta_units``).
    - ``learn_mm``: the wall's direction is the robot's mean heading over about this much
      following (re-learnt all the time).
    - ``drift_learn_mm``: the encoders' heading turns by a steady amount per mm (the wheels
      are not quite equal); that drift is learnt as the rate the wall's direction keeps moving
      at, over a few times this distance, carried on across openings and corners, and handed
      from follower to follower (``drift_deg_per_mm``).
    - ``drift_settle_mm``: a follower learns the drift only once it has followed this far (the
      heading is still settling onto the wall before that, which is not drift); 0: at once.
    - ``seek_angle_deg``: looking for the wall (a new follower, or after a corner), aim this
      much towards it; across an opening it holds the wall's direction.

    Wall following, ``rule="paper"`` (readings only, no encoders):

    - ``too_close_counts`` / ``too_far_counts``: the paper's limits on the side (90 degree)
      reading. The robot keeps the reading at the set-point, the middle of the two (or
      ``set_point_counts`` if given); above it is "too close" and turns away, the more the
      further above (``kp_units_per_count`` per count, at most ``kp_max_units``); below it
      turns back.
    - ``kd_units_per_count`` and ``drift_steps``: the drift term: the change of the side reading
      over the last ``drift_steps`` steps (a slow fall is the robot drifting off) turns it back
      towards the wall; a rise turns it away.
    - ``ki_units_per_count`` / ``integral_max_units``: a slow integral of the error that
      learns this robot's motor imperfection (so the reading settles at the set-point).
    - ``settle_steps``: after the wall comes back, the drift term waits this many steps (the
      reading is still rising past the wall's end, which is not the robot closing in).
    - ``diag_too_close_counts`` / ``nose_turn_units``: the 45 degree sensor on the wall side
      above this (the nose closing in, or a door's far jamb) adds this turn away, in every state.
    - ``saturated_counts`` / ``saturated_turn_units``: at or above this the side reading says
      nothing more (the sensor saturates near 1023): turn away gently, at most this.
    - ``rule="bang_bang"`` uses the limits literally: ``too_close_counts`` (turn away
      above), ``too_far_counts`` (turn back below), ``drift_counts`` (turn back after a fall
      of more than this over ``drift_steps`` steps) and ``max_turn_steps`` (a turn lasts at
      most this many steps in a row); each turn is ``turn_delta_units``.

    Openings (:mod:`bard_lab.detect` runs on the side reading):

    - ``opening_threshold_counts``: a fall of the side reading from one step to the next
      larger than this is an opening (door or corner).
    - ``rearm_counts``: the detector re-arms when the reading is at least this again; None:
      equal to ``opening_threshold_counts``.
    - ``wall_back_counts``: across an opening the follower holds its course; the wall is back
      when the side reading rises to at least this (or, seeking, first reaches it).
    - ``confirm_counts`` / ``confirm_steps``: a real opening takes the side reading below
      ``confirm_counts`` within ``confirm_steps`` steps of the detection; if it does not,
      the follower counts a false opening (``false_openings``) and goes back to following
      (the detector itself keeps its exact definition).
    - ``slide_counts``: while following, a side reading below this, after the reading was at
      least the re-arm level, is an opening too (the wall ended while the robot was heading
      away, so the reading slid down in steps each below the threshold); None: off. The
      detector itself keeps its exact definition (``slid`` tells the two apart).
    - ``seek_turn_units``: while seeking the wall (a new follower), bend towards the wall side
      by this many units on one wheel (0: straight on).
    - ``hold_steps``: across an opening, steer the mean turn of the last this many steps of
      following (the motors' bias); 0: straight on.
    - ``wall_ahead_counts``: a front sensor (2 or 3) at or above this: a wall ahead (an inside
      corner, or the end of the corridor).
    - ``slow_ahead_counts``: a front sensor at or above this: something ahead, so the follower
      slows to ``move_speed_units`` (a step at cruise speed is about 10 mm, and the front
      sensors see only about 25 mm ahead); None: never slows.

    Corners, doors and offices (mm are distances travelled by the robot's centre):

    - ``move_speed_units``: speed of the straight moves and spins of the other behaviours.
    - ``door_max_gap_mm`` / ``corner_ahead_counts``: :func:`cross_opening` calls an opening a
      corner when the wall has not come back within ``door_max_gap_mm``, or a front sensor
      reads ``corner_ahead_counts`` (the corridor's outer wall across the end of the block).
    - ``door_min_gap_mm``: :func:`follow_block` ignores openings shorter than this (a dip of
      the reading, not a place).
    - ``corner_advance_mm``: from the detection at an outside corner to the turn.
    - ``corner_turn_deg``: the spin at a corner (both kinds; 89 allows for the spin's
      overshoot of about a degree).
    - ``reacquire_max_mm``: after a turn, how far it may drive looking for the new wall.
    - ``inside_back_off_mm``: at an inside corner, if a front sensor reads above
      ``inside_stop_counts`` (it came in too close), it backs up until it does not, at most
      this far, before turning.
    - ``inside_stop_counts``: at an inside corner it creeps forward until a front sensor reads
      this, then turns.
    - ``door_centre_mm``: from the detection at a door to the door's centre.
    - ``enter_max_mm`` / ``office_wall_counts``: an office entry drives in this far at most,
      less if a front sensor reads ``office_wall_counts``.

    Finding a wall (the paper's FindWall):

    - ``find_turn_deg`` / ``find_step_mm``: each step of the search turns by this and moves
      forward this far; ``find_step_growth_mm`` lengthens every step, so the path is a spiral
      that leaves open floor instead of circling; ``find_max_steps`` bounds the search.
    - ``wall_seen_counts``: any of the six front/side sensors at or above this: wall in view.
    - ``align_step_deg``: after finding it, the robot turns in these steps until the wall is
      on the requested side.
    - ``align_scan_deg`` / ``align_scan_step_deg`` / ``align_peak_left_deg`` /
      ``align_peak_right_deg``: then it turns parallel to the wall: it scans this far either
      way in these steps for the largest side reading, which comes with the nose turned this
      much towards the wall (the side sensors sit 9.5 mm ahead of the wheel axle, and their
      beams point a little forward: 20 degrees on the left, 6 on the right in the calibrated
      IR model, so the figures are that model's, at 25-35 mm from the wall; check them on a
      real robot), and turns back by that. ``align_scan_deg=0``: no scan.
    """

    # wall following
    cruise_speed_units: int = 10
    turn_delta_units: int = 3
    rule: str = "heading"
    deg_per_count: float = 0.016
    max_angle_deg: float = 6.5
    units_per_deg: float = 0.5
    learn_mm: float = 60.0
    drift_learn_mm: float = 150.0
    drift_settle_mm: float = 0.0
    seek_angle_deg: float = 5.0
    set_point_counts: float | None = None
    kp_units_per_count: float = 0.004
    kp_max_units: float = 0.6
    recover_steps: int = 8
    recover_kp_max_units: float = 1.5
    kd_units_per_count: float = 0.015
    ki_units_per_count: float = 0.0002
    integral_max_units: float = 0.8
    drift_steps: int = 3
    settle_steps: int = 3
    diag_too_close_counts: int = 200
    nose_turn_units: float = 3.0
    saturated_counts: int = 1000
    saturated_turn_units: float = 1.0
    too_close_counts: int = 1000
    too_far_counts: int = 760
    drift_counts: float | None = 150.0
    max_turn_steps: int = 3
    seek_turn_units: int = 1
    hold_steps: int = 0
    wall_back_counts: int = 45
    confirm_counts: int = 150
    confirm_steps: int = 2
    slide_counts: int | None = 100
    opening_threshold_counts: float = 275.0
    rearm_counts: float | None = None
    wall_ahead_counts: int = 500
    slow_ahead_counts: int | None = 100
    period_s: float = 0.12
    reads_per_step: int = 2
    # corners, doors, offices
    move_speed_units: int = 5
    corner_advance_mm: float = 55.0
    corner_turn_deg: float = 89.0
    reacquire_max_mm: float = 150.0
    door_max_gap_mm: float = 100.0
    door_min_gap_mm: float = 30.0
    corner_ahead_counts: int = 150
    door_centre_mm: float = 40.0
    enter_max_mm: float = 150.0
    office_wall_counts: int = 600
    inside_stop_counts: int = 700
    inside_back_off_mm: float = 30.0
    # finding a wall
    find_turn_deg: float = 20.0
    find_step_mm: float = 20.0
    find_step_growth_mm: float = 2.0
    find_max_steps: int = 200
    wall_seen_counts: int = 200
    align_step_deg: float = 10.0
    align_scan_deg: float = 30.0
    align_scan_step_deg: float = 5.0
    align_peak_left_deg: float = 21.0
    align_peak_right_deg: float = 14.0

    def __post_init__(self) -> None:
        for name in ("cruise_speed_units", "turn_delta_units", "move_speed_units"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise TypeError(f"{name} must be an int (Khepera speed units), got {value!r}")
        if not 0 < self.cruise_speed_units <= khepera.MAX_SPEED_UNITS:
            raise ValueError(f"cruise_speed_units must be 1..{khepera.MAX_SPEED_UNITS}, "
                             f"got {self.cruise_speed_units}")
        if not 0 <= self.turn_delta_units <= self.cruise_speed_units:
            raise ValueError(
                f"turn_delta_units must be 0..cruise_speed_units ({self.cruise_speed_units}), "
                f"got {self.turn_delta_units}"
            )
        if self.cruise_speed_units + self.turn_delta_units > khepera.MAX_SPEED_UNITS:
            raise ValueError("cruise_speed_units + turn_delta_units exceeds "
                             f"{khepera.MAX_SPEED_UNITS}")
        if not 0 < self.move_speed_units <= khepera.MAX_SPEED_UNITS:
            raise ValueError(f"move_speed_units must be 1..{khepera.MAX_SPEED_UNITS}, "
                             f"got {self.move_speed_units}")
        if self.rule not in RULES:
            raise ValueError(f"rule must be one of {RULES}, got {self.rule!r}")
        if self.too_far_counts >= self.too_close_counts:
            raise ValueError(
                f"too_far_counts ({self.too_far_counts}) must be below too_close_counts "
                f"({self.too_close_counts})"
            )
        for name in (
            "opening_threshold_counts", "period_s", "corner_advance_mm", "reacquire_max_mm",
            "inside_back_off_mm",
            "door_max_gap_mm", "door_centre_mm", "enter_max_mm", "find_step_mm",
            "find_step_growth_mm", "align_step_deg", "find_turn_deg", "deg_per_count",
            "align_scan_deg", "align_scan_step_deg", "align_peak_left_deg",
            "align_peak_right_deg",
            "max_angle_deg", "units_per_deg", "seek_angle_deg",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
                raise TypeError(f"{name} must be a finite number, got {value!r}")
            if value < 0:
                raise ValueError(f"{name} must be >= 0, got {value!r}")
        if not (isinstance(self.learn_mm, Real) and self.learn_mm > 0):
            raise ValueError(f"learn_mm must be a number > 0, got {self.learn_mm!r}")
        if self.align_scan_step_deg <= 0:
            raise ValueError("align_scan_step_deg must be > 0")
        if self.align_step_deg <= 0:
            raise ValueError("align_step_deg must be > 0")
        if self.find_max_steps < 1:
            raise ValueError("find_max_steps must be >= 1")

    @property
    def set_point(self) -> float:
        """The side reading the paper rule keeps (counts): ``set_point_counts``, or the middle
        of ``too_far_counts`` and ``too_close_counts``."""
        if self.set_point_counts is not None:
            return float(self.set_point_counts)
        return (self.too_close_counts + self.too_far_counts) / 2

    @property
    def rearm(self) -> float:
        """The re-arm level in counts (``rearm_counts`` or the threshold)."""
        return self.opening_threshold_counts if self.rearm_counts is None else self.rearm_counts


def _side(side: object) -> str:
    if side not in SIDES:
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    return str(side)


def opposite(side: str) -> str:
    """The other side. Example: ``opposite("left") == "right"``."""
    return "right" if _side(side) == "left" else "left"


def side_sensors(side: str) -> tuple[int, int]:
    """(90 degree, 45 degree) sensor indices on ``side``: right (5, 4), left (0, 1)."""
    if _side(side) == "right":
        return khepera.RIGHT_SIDE, khepera.RIGHT_DIAGONAL
    return khepera.LEFT_SIDE, khepera.LEFT_DIAGONAL


#: The six front and side sensors (left 90 ... right 90), as a slice of the readings.
_SIX = slice(khepera.LEFT_SIDE, khepera.RIGHT_SIDE + 1)


def _front(readings: Sequence[float]) -> float:
    """The larger of the two front sensors' readings (a wall ahead)."""
    return max(readings[khepera.FRONT_LEFT], readings[khepera.FRONT_RIGHT])


def _check_readings(readings: Sequence[object]) -> list[int]:
    try:
        values = list(readings)
    except TypeError:
        raise TypeError(f"readings must be the 8 proximity values, got {readings!r}") from None
    if len(values) != khepera.SENSOR_COUNT:
        raise ValueError(f"readings must hold 8 proximity values, got {len(values)}")
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, Real) or not math.isfinite(v):
            raise TypeError(f"readings[{i}] must be a number of counts, got {v!r}")
    return values  # type: ignore[return-value]


# ---- wall following -----------------------------------------------------------------------
class WallFollower:
    """The wall follower as a controller: ``step(readings) -> (left, right)`` speeds.

    Feed it the 8 proximity readings of each control step (and, for the default rule, the
    wheel encoder counts) and send the speeds it returns; it runs the opening detector
    (:class:`~bard_lab.detect.OpeningDetector`) on the side sensor as it goes, so it fits inside
    anyone's control loop.

    The default rule, ``rule="heading"``: the paper's too-close limit and drift idea, with the
    robot's angle to the wall taken from its wheel encoders instead of from how the side
    reading changes (the reading rises steeply close to the wall and saturates, so its changes
    are a poor measure of the angle). The encoders give a heading (odometry); the wall's
    direction in it is learnt as the mean heading over the last ``learn_mm`` of following
    (``wall_heading_deg``; a new follower takes its heading at the first step, or the one it is
    given). The robot aims off the wall's direction in proportion to the side reading's error
    (``deg_per_count`` per count above the set-point: away; below: towards; at most
    ``max_angle_deg``; fully away when saturated or the nose closes in), and steers to that aim
    (``units_per_deg``). Across an opening it holds the wall's direction, so it meets a door's
    far side square; seeking, it aims ``seek_angle_deg`` towards the wall.

    The readings-only rule, ``rule="paper"``: McClarigan & Harlan's, made graded. A steering
    turn (a
    wheel-speed difference, positive away from the wall) is the sum of

    - a *too-close* term: ``kp_units_per_count * (side - set_point)`` (the set-point is the
      middle of ``too_far_counts`` and ``too_close_counts``), at most
      ``kp_max_units`` either way (above the set-point: turn away slightly; below: back);
    - a *drift* term: ``kd_units_per_count`` times the change of the side reading per step over
      the last ``drift_steps`` steps: when it falls slowly the robot is drifting off and turns
      back towards the wall (a fast fall is an opening instead, and stops the steering);
    - a slow integral (the motors' bias), and a turn away when the 45 degree sensor sees the
      nose closing in;

    limited to ``turn_delta_units`` and dithered into whole speed units. ``rule="bang_bang"``
    is the paper's rule word for word (fixed turns at the too-close and too-far limits).

    State after each step:

    - ``state``: ``"seeking"`` (no wall in view yet: go on until the side reading reaches
      ``wall_back_counts``), ``"following"``, or ``"opening"`` (an opening was detected: hold
      the course until the reading rises back to ``wall_back_counts``);
    - ``opening``: True on the step an opening starts (the detector fired, or the reading
      slid below ``slide_counts``; ``slid`` is True for the latter);
    - ``wall_back``: True on the step the side wall came back into view (or was found);
    - ``wall_ahead``: a front sensor reads at least ``wall_ahead_counts``;
    - ``slow``: a front sensor reads at least ``slow_ahead_counts`` (the speeds are slower);
    - ``action``: ``"straight"``, ``"away"`` or ``"towards"``;
    - ``detector``: the opening detector (its ``detections`` are step indices).

    Example (the heading rule; wheel counts are (left, right) encoder pulses):
        >>> f = WallFollower("right")
        >>> f.step([0, 0, 0, 0, 0, 880, 0, 0], (0, 0))        # wall at the set-point: on
        (10, 10)
        >>> f.step([0, 0, 0, 0, 0, 1023, 0, 0], (125, 125))   # saturated: aim well away
        (9, 12)
        >>> f.step([0, 0, 0, 0, 0, 1023, 0, 0], (240, 260))   # turning away (ccw) now
        (9, 12)
        >>> f.step([0, 0, 0, 0, 0, 40, 0, 0], (350, 390)), f.opening, f.state   # a door
        ((11, 9), True, 'opening')
        >>> round(f.heading_deg, 1), round(f.wall_heading_deg, 1)   # back to the wall's way
        (3.5, 0.3)

    and the readings-only rule:
        >>> from dataclasses import replace
        >>> f = WallFollower("right", replace(WallFollowParams(), rule="paper"))
        >>> f.step([0, 0, 0, 0, 0, 880, 0, 0])     # wall at the set-point: straight on
        (10, 10)
        >>> f.step([0, 0, 0, 0, 0, 1010, 0, 0])    # too close (and closing): turn away
        (10, 11)
    """

    def __init__(self, side: str, params: WallFollowParams | None = None,
                 wall_heading_deg: float | None = None,
                 drift_deg_per_mm: float = 0.0) -> None:
        self.side = _side(side)
        self.params = params if params is not None else WallFollowParams()
        self.sensor, self.diag_sensor = side_sensors(self.side)
        if wall_heading_deg is not None and not (
                isinstance(wall_heading_deg, Real) and math.isfinite(wall_heading_deg)):
            raise TypeError(f"wall_heading_deg must be a finite number, got {wall_heading_deg!r}")
        if not (isinstance(drift_deg_per_mm, Real) and math.isfinite(drift_deg_per_mm)):
            raise TypeError(f"drift_deg_per_mm must be a finite number, got {drift_deg_per_mm!r}")
        self._initial_wall_deg = wall_heading_deg
        self._initial_drift = float(drift_deg_per_mm)
        self.reset()

    @property
    def away_sign(self) -> int:
        """+1 if turning away from the wall is counter-clockwise (wall on the right), else -1."""
        return 1 if self.side == "right" else -1

    def reset(self) -> None:
        """Back to the start: seeking the wall, detector armed, no steps taken."""
        p = self.params
        #: the wall's direction, odometry degrees counter-clockwise (heading rule); None until
        #: the first step (or as given)
        self.wall_heading_deg: float | None = self._initial_wall_deg
        #: the robot's odometry heading at the last step (heading rule), degrees
        self.heading_deg: float | None = None
        #: how fast the encoders' heading drifts from the true one, degrees per mm (learnt)
        self.drift_deg_per_mm = self._initial_drift
        self._odometer_mm: float | None = None
        self._followed_mm = 0.0  # mm driven in the following state (heading rule)
        self.detector = OpeningDetector(p.opening_threshold_counts, p.rearm_counts)
        self.state = "seeking"
        self.opening = False
        self.wall_back = False
        self.wall_ahead = False
        self.slow = False
        self.action = "straight"
        self.steps = 0
        self._history: list[float] = []
        self._turns: list[int] = []
        self._carry = 0.0
        self._carry_turn = 0.0
        self._integral = 0.0
        self._settle = 0
        self._opened_at = 0
        self._confirmed = True
        self._seen_high = False
        self.slid = False
        self.false_openings = 0
        self._recover = 0
        self._last_side: float | None = None
        self._turn_run = 0

    def step(self, readings: Sequence[int],
             wheel_counts: Sequence[int] | None = None) -> tuple[int, int]:
        """One control step: the 8 proximity readings (and, for ``rule="heading"``, the
        (left, right) wheel encoder counts) in, the (left, right) speeds out."""
        values = _check_readings(readings)
        p = self.params
        ds_mm = 0.0
        if p.rule == "heading":
            if wheel_counts is None:
                raise ValueError("rule='heading' steers by the wheel encoders: pass "
                                 "step(readings, robot.wheel_counts())")
            ds_mm = self._odometry(wheel_counts)
        side = values[self.sensor]
        self.steps += 1
        self.opening = self.detector.update(side)
        self.slid = False
        if self.state == "following" and side >= p.rearm:
            self._seen_high = True
        if (not self.opening and self.state == "following" and self._seen_high
                and p.slide_counts is not None and side < p.slide_counts):
            # the wall ended but the reading slid down in steps too small for the detector
            # (the robot was already heading away): an opening all the same
            self.opening = self.slid = True
        self.wall_back = False
        if self.opening:
            self._seen_high = False
            self.state = "opening"
            self._opened_at = self.steps
            self._confirmed = False
        elif self.state == "opening" and not self._confirmed:
            if side < p.confirm_counts:
                self._confirmed = True
            elif self.steps - self._opened_at >= p.confirm_steps:
                # the reading never fell low: drift or noise, not a door or corner
                self.state = "following"
                self.wall_back = True
                self.false_openings += 1
                # the wall was there: if it ends now, with the reading sliding down in
                # small steps, that is an opening (``slide_counts``)
                self._seen_high = True
        if not (self.opening or self.wall_back) and (
                (self.state == "seeking" and side >= p.wall_back_counts) or (
                self.state == "opening" and self._confirmed and side >= p.wall_back_counts
                and self._last_side is not None and side > self._last_side)):
            # (after an opening the wall is back only once the opening is confirmed and the
            # reading rises again)
            self.state = "following"
            self.wall_back = True
            # the reading still rises for a few steps as the sensor passes the wall's end:
            # that is not the robot closing in, so the drift term waits
            self._settle = p.settle_steps
            self._recover = p.recover_steps
        self.wall_ahead = _front(values) >= p.wall_ahead_counts
        self.slow = p.slow_ahead_counts is not None and _front(values) >= p.slow_ahead_counts
        diag = values[self.diag_sensor]
        if p.rule == "heading":
            turn = self._heading_turn(side, diag, ds_mm)
        elif self.state == "following":
            turn = self._follow(side, diag)
            self._history = [*self._history[-p.drift_steps:], float(side)]
            self._turns = [*self._turns[-p.hold_steps + 1:], turn] if p.hold_steps else []
            self._carry = 0.0
        elif self.state == "opening":
            self._history = []
            turn = self._hold()
        else:
            self._history = []
            # seeking: bend gently towards the wall side
            turn = -p.seek_turn_units if self.state == "seeking" else 0
        if (self.state != "following" and diag > p.diag_too_close_counts
                and p.rule != "heading"):
            # the nose is closing in on something on the wall side (a door's far jamb):
            # turn away whatever the state
            turn = round(p.nose_turn_units)
        self.action = "away" if turn > 0 else "towards" if turn < 0 else "straight"
        self._last_side = side
        return self._speeds(turn)

    def _odometry(self, wheel_counts: Sequence[int]) -> float:
        """Update the odometry heading from the encoder counts; return the mm travelled since
        the last step."""
        try:
            left, right = wheel_counts
        except (TypeError, ValueError):
            raise TypeError(
                f"wheel_counts must be (left, right) pulses, got {wheel_counts!r}") from None
        for name, v in (("left", left), ("right", right)):
            if isinstance(v, bool) or not isinstance(v, Real) or not math.isfinite(v):
                raise TypeError(f"wheel_counts {name} must be a number of pulses, got {v!r}")
        self.heading_deg = odometry_heading_deg((left, right))
        odometer = (left + right) / 2 * khepera.MM_PER_PULSE
        ds_mm = 0.0 if self._odometer_mm is None else abs(odometer - self._odometer_mm)
        self._odometer_mm = odometer
        if self.wall_heading_deg is None:
            self.wall_heading_deg = self.heading_deg  # a new follower: parallel to the wall
        return ds_mm

    def _heading_turn(self, side: float, diag: float, ds_mm: float) -> int:
        """The heading rule: the aim off the wall's direction (degrees, positive away from the
        wall) for this state, then the turn that steers to it."""
        p = self.params
        assert self.heading_deg is not None and self.wall_heading_deg is not None
        # the encoders' heading drifts steadily (unequal wheels): so does the wall's direction
        self.wall_heading_deg += self.drift_deg_per_mm * ds_mm
        if self.state == "following":
            if side >= p.saturated_counts or diag > p.diag_too_close_counts:
                aim = p.max_angle_deg  # too close to tell how close: fully away
            else:
                aim = max(-p.max_angle_deg,
                          min(p.max_angle_deg, p.deg_per_count * (side - p.set_point)))
            # learn the wall's direction as the mean heading over about learn_mm of following,
            # and the encoders' drift as the rate that direction keeps moving at (an
            # alpha-beta tracker, in mm travelled)
            error = (self.heading_deg - self.wall_heading_deg + 180.0) % 360.0 - 180.0
            self.wall_heading_deg += error * min(1.0, ds_mm / p.learn_mm)
            self._followed_mm += ds_mm
            if self._followed_mm > p.drift_settle_mm:
                self.drift_deg_per_mm += error * ds_mm / p.drift_learn_mm ** 2
        elif self.state == "opening":
            aim = p.max_angle_deg if diag > p.diag_too_close_counts else 0.0
        else:
            aim = p.max_angle_deg if diag > p.diag_too_close_counts else -p.seek_angle_deg
        return self._steer_turn(aim)

    def _steer_turn(self, aim: float) -> int:
        """The turn (whole units, dithered; positive away from the wall) that steers the
        encoder heading to ``aim`` degrees off the wall's direction (positive away)."""
        p = self.params
        assert self.heading_deg is not None and self.wall_heading_deg is not None
        away_deg = self.away_sign * (
            (self.heading_deg - self.wall_heading_deg + 180.0) % 360.0 - 180.0)
        u = max(-p.turn_delta_units, min(p.turn_delta_units, p.units_per_deg * (aim - away_deg)))
        self._carry_turn += u
        turn = round(self._carry_turn)
        self._carry_turn -= turn
        return turn

    def carry(self, wheel_counts: Sequence[int]) -> float:
        """Bring the odometry up to date without steering (``rule="heading"``): the wall's
        direction moves on by the learnt drift for the mm driven since the last call (forwards
        or backwards: a move the follower did not steer, such as a spin, a back-up or a drive
        into an office and out again), and the encoder heading is returned. Nothing is learnt
        and the state and the detector are unchanged.

        Example: ``WallFollower("right").carry((0, 0)) == 0.0``."""
        self._require_heading_rule("carry")
        before = self._odometer_mm
        self._odometry(wheel_counts)
        assert self.wall_heading_deg is not None and self._odometer_mm is not None
        if before is not None:
            self.wall_heading_deg += self.drift_deg_per_mm * (self._odometer_mm - before)
        assert self.heading_deg is not None
        return self.heading_deg

    def hold(self, wheel_counts: Sequence[int], towards_deg: float = 0.0) -> tuple[int, int]:
        """Speeds that hold a course by the encoders (``rule="heading"``): the wall's direction
        (``wall_heading_deg``, carried on by the drift as in :meth:`carry`) turned
        ``towards_deg`` towards the wall (negative: away), as :meth:`step` does across an
        opening, but with no readings: nothing is learnt, and the state and the detector are
        unchanged. For a caller that crosses an opening or looks for a wall its own way.

        Example (heading 0, the wall's direction 0): aiming 10 degrees towards a right-hand
        wall turns clockwise:
            >>> WallFollower("right").hold((0, 0), towards_deg=10.0)
            (12, 9)
        """
        self.carry(wheel_counts)
        return self._speeds(self._steer_turn(-float(towards_deg)))

    def dismiss_opening(self) -> None:
        """The caller has judged the opening just reported to be noise (say, the side reading
        did not fall low within its own distance): back to following, as after a false
        opening of the follower's own (``false_openings`` counts it). The wall was there, so
        if it ends now with the reading sliding down in small steps, that is an opening
        (``slide_counts``); the detector re-arms as usual.

        Example:
            >>> f = WallFollower("right")
            >>> f.dismiss_opening(); f.state, f.false_openings
            ('following', 1)
        """
        self.state = "following"
        self._confirmed = True
        self.false_openings += 1
        self._seen_high = True

    def _require_heading_rule(self, what: str) -> None:
        if self.params.rule != "heading":
            raise ValueError(f"{what}() steers by the encoders: it needs rule='heading', "
                             f"not {self.params.rule!r}")

    def _hold(self) -> int:
        """Hold the course: the mean turn of the last ``hold_steps`` steps of following (what
        this robot's imperfect motors needed to go straight along the wall), at most one unit,
        dithered into whole units; straight on if the wall was not followed that long."""
        p = self.params
        if not p.hold_steps or len(self._turns) < p.hold_steps:
            return 0
        bias = sum(self._turns) / len(self._turns)
        self._carry += max(-1.0, min(1.0, bias))
        turn = round(self._carry)
        self._carry -= turn
        return turn

    def _speeds(self, turn: int) -> tuple[int, int]:
        """Wheel speeds for a turn of ``turn`` units of wheel-speed difference (positive away
        from the wall): the outer wheel gains the larger half, the inner loses the rest."""
        p = self.params
        c = min(p.cruise_speed_units, p.move_speed_units) if self.slow else p.cruise_speed_units
        turn = max(-c, min(c, turn))
        # away from a right-hand wall is counter-clockwise: the right wheel runs faster
        ccw = turn if self.side == "right" else -turn
        up = (abs(ccw) + 1) // 2
        down = abs(ccw) - up
        if ccw >= 0:
            return (c - down, c + up)
        return (c + up, c - down)

    def _follow(self, side: float, diag: float) -> int:
        p = self.params
        if p.rule == "bang_bang":
            return self._bang_bang(side, diag)
        # the paper's rule, graded: above the set-point (too close) turn away, the more the
        # closer; a falling reading (drifting off) turns back towards the wall, the faster
        # it falls the more (and a rising one away): the change over the last steps is the
        # robot's heading relative to the wall
        error = side - p.set_point
        if side < p.saturated_counts:
            # the integral learns this robot's motor imperfection (the turn it needs to go
            # straight), so the reading settles at the set-point, not beside it
            self._integral = max(-p.integral_max_units, min(
                p.integral_max_units, self._integral + p.ki_units_per_count * error))
        cap = p.recover_kp_max_units if self._recover > 0 else p.kp_max_units
        self._recover -= 1
        u = max(-cap, min(cap, p.kp_units_per_count * error))
        u += self._integral
        hist = self._history
        if hist and self._settle <= 0:
            k = min(len(hist), p.drift_steps)
            u += p.kd_units_per_count * (side - hist[-k]) / k
        self._settle -= 1
        if side >= p.saturated_counts:
            # saturated: the reading says nothing of the heading: turn away gently
            u = min(u, p.saturated_turn_units)
        if diag > p.diag_too_close_counts:
            u += p.nose_turn_units  # the nose closing in: away, saturated or not
        u = max(-p.turn_delta_units, min(p.turn_delta_units, u))
        # whole speed units only: carry the fraction to the next step
        self._carry_turn += u
        turn = round(self._carry_turn)
        self._carry_turn -= turn
        return turn

    def _bang_bang(self, side: float, diag: float) -> int:
        p = self.params
        mid = (p.too_close_counts + p.too_far_counts) / 2
        hist = self._history
        falling = (p.drift_counts is not None and len(hist) > p.drift_steps
                   and hist[-1 - p.drift_steps] - side > p.drift_counts)
        if side > p.too_close_counts or diag > p.diag_too_close_counts:
            action = "away"
        elif side < p.too_far_counts or falling:
            action = "towards"
        elif self.action == "away" and side > mid:
            action = "away"
        elif self.action == "towards" and side < mid:
            action = "towards"
        else:
            action = "straight"
        if action != "straight" and action == self.action:
            self._turn_run += 1
            if p.max_turn_steps and self._turn_run > p.max_turn_steps:
                return 0
        else:
            self._turn_run = 1 if action != "straight" else 0
        return {"straight": 0, "away": 1, "towards": -1}[action] * p.turn_delta_units


@dataclass(frozen=True)
class FollowSample:
    """One control step of :func:`follow_wall`: robot time ``t_s``, the 8 ``proximity``
    readings, ``wheel_counts`` (pulses), ``distance_mm`` travelled since the call began, the
    ``speeds`` sent (units), the follower's ``state`` and whether an ``opening`` started."""

    t_s: float
    proximity: tuple[int, ...]
    wheel_counts: tuple[int, int]
    distance_mm: float
    speeds: tuple[int, int]
    state: str
    opening: bool


@dataclass
class FollowResult:
    """What :func:`follow_wall` did: ``reason`` it stopped (``"opening"``, ``"wall_back"``,
    ``"wall_ahead"``, ``"time_limit"``, ``"distance_limit"`` or ``"callback"``), the
    ``samples`` of every step, ``distance_mm`` travelled, ``duration_s`` (robot time), and the
    ``follower`` (pass it to the next call to keep its state)."""

    reason: str
    samples: list[FollowSample]
    distance_mm: float
    duration_s: float
    follower: WallFollower
    side: str = ""

    def side_readings(self) -> list[int]:
        """The wall-side 90 degree sensor's reading at every step."""
        return [s.proximity[self.follower.sensor] for s in self.samples]

    def opening_indices(self) -> list[int]:
        """Indices into ``samples`` where an opening started."""
        return [i for i, s in enumerate(self.samples) if s.opening]


def _distance(start: tuple[int, int], now: tuple[int, int]) -> float:
    return (abs(now[0] - start[0]) + abs(now[1] - start[1])) / 2 * khepera.MM_PER_PULSE


def _read_proximity(robot: Robot, n: int) -> tuple[int, ...]:
    """The 8 proximity readings, averaged over ``n`` reads (rounded to whole counts)."""
    if n <= 1:
        return tuple(robot.proximity())
    total = [0] * khepera.SENSOR_COUNT
    for _ in range(n):
        for i, v in enumerate(robot.proximity()):
            total[i] += v
    return tuple(round(t / n) for t in total)


def follow_wall(
    robot: Robot,
    side: str,
    until: Collection[str] = ("opening", "wall_ahead"),
    max_s: float | None = 60.0,
    max_mm: float | None = None,
    params: WallFollowParams | None = None,
    *,
    follower: WallFollower | None = None,
    deadline_s: float | None = None,
    on_step: Callable[[FollowSample], object] | None = None,
    stop: bool = True,
) -> FollowResult:
    """Follow the wall on ``side`` until one of the events in ``until`` happens, or a limit.

    ``until`` holds any of ``"opening"`` (a door or corner starts), ``"wall_back"`` (the side
    wall is in view again after an opening, or found after seeking) and ``"wall_ahead"``.
    Limits: ``max_s`` seconds of robot time, ``max_mm`` of travel, ``deadline_s`` (an absolute
    ``robot.time``); at least one must be set. ``follower`` continues an earlier follower's
    state (say, across the end of a door); ``on_step(sample)`` is called at every step (a
    recorder, a plot) and stops the run by returning True. The motors are stopped on return
    unless ``stop=False`` (they are always stopped if an exception escapes).

    Example:
        >>> import bard_lab                                               # doctest: +SKIP
        >>> robot = bard_lab.connect("sim", start=(101, "cw"))            # doctest: +SKIP
        >>> r = follow_wall(robot, "right", until={"opening"}, max_s=30)  # doctest: +SKIP
        >>> r.reason, round(r.distance_mm)                                # doctest: +SKIP
        ('opening', 212)
    """
    side = _side(side)
    unknown = set(until) - STOP_REASONS
    if isinstance(until, str) or unknown:
        raise ValueError(
            f"until must be a collection of {sorted(STOP_REASONS)}, got {until!r}"
        )
    if max_s is None and max_mm is None and deadline_s is None:
        raise ValueError("follow_wall needs a limit: max_s, max_mm or deadline_s")
    if follower is None:
        follower = WallFollower(side, params)
    elif follower.side != side:
        raise ValueError(f"follower follows the {follower.side} wall, not the {side}")
    p = follower.params
    t0 = robot.time
    end_s = math.inf if max_s is None else t0 + max_s
    if deadline_s is not None:
        end_s = min(end_s, deadline_s)
    start_counts = robot.wheel_counts()
    samples: list[FollowSample] = []
    sent: tuple[int, int] | None = None
    distance = 0.0
    reason = ""
    try:
        while True:
            t = robot.time
            if t >= end_s:
                reason = "time_limit"
                break
            prox = _read_proximity(robot, p.reads_per_step)
            counts = tuple(robot.wheel_counts())
            distance = _distance(start_counts, counts)  # type: ignore[arg-type]
            speeds = follower.step(prox, counts)
            sample = FollowSample(t, prox, counts, distance, speeds,  # type: ignore[arg-type]
                                  follower.state, follower.opening)
            samples.append(sample)
            if on_step is not None and on_step(sample) is True:
                reason = "callback"
            elif follower.opening and "opening" in until:
                reason = "opening"
            elif follower.wall_back and "wall_back" in until:
                reason = "wall_back"
            elif follower.wall_ahead and "wall_ahead" in until:
                reason = "wall_ahead"
            elif max_mm is not None and distance >= max_mm:
                reason = "distance_limit"
            if reason:
                break
            if speeds != sent:
                robot.set_speed(*speeds)
                sent = speeds
            if p.period_s > 0:
                wait = t + p.period_s - robot.time
                if wait > 0:
                    robot.sleep(wait)
    except BaseException:
        robot.stop()
        raise
    if stop:
        robot.stop()
    return FollowResult(reason, samples, distance, robot.time - t0, follower, side)


@dataclass(frozen=True)
class CrossResult:
    """What :func:`cross_opening` found: ``kind`` ``"door"`` (the side wall came back),
    ``"corner"`` (a wall came up ahead across the corridor, or the opening went on longer than
    ``door_max_gap_mm``) or ``"time_limit"``; ``gap_mm`` driven from the detection; the
    ``follower`` to go on with after a door."""

    kind: str
    gap_mm: float
    follower: WallFollower


def cross_opening(
    robot: Robot,
    side: str,
    follower: WallFollower,
    params: WallFollowParams | None = None,
    *,
    deadline_s: float | None = None,
    on_step: Callable[[FollowSample], object] | None = None,
) -> CrossResult:
    """Right after an opening was detected, drive on (holding the course) until it is clear
    what it was: a door when the side wall comes back, a corner when a front sensor reads
    ``corner_ahead_counts`` (the corridor's outer wall, across the end of the block) or after
    ``door_max_gap_mm``. The motors keep running; follow with :func:`follow_wall` (door,
    passing ``follower``) or :func:`turn_corner` with ``travelled_mm=gap_mm`` (corner).

    Example:
        >>> r = follow_wall(robot, "right", until={"opening"}, stop=False)   # doctest: +SKIP
        >>> cross_opening(robot, "right", r.follower).kind                   # doctest: +SKIP
        'door'
    """
    p = params if params is not None else follower.params
    seen_ahead = False

    def watch(sample: FollowSample) -> object:
        nonlocal seen_ahead
        if on_step is not None:
            on_step(sample)
        seen_ahead = _front(sample.proximity) >= p.corner_ahead_counts
        return seen_ahead

    r = follow_wall(robot, side, until={"wall_back"}, max_mm=p.door_max_gap_mm,
                    max_s=None if deadline_s is not None else 60.0, deadline_s=deadline_s,
                    follower=follower, on_step=watch, stop=False)
    if r.reason == "wall_back":
        return CrossResult("door", r.distance_mm, r.follower)
    if r.reason == "time_limit":
        return CrossResult("time_limit", r.distance_mm, r.follower)
    return CrossResult("corner", r.distance_mm, r.follower)


# ---- corners ------------------------------------------------------------------------------
@dataclass(frozen=True)
class CornerResult:
    """What :func:`turn_corner` did: ``kind`` of corner, ``found_wall`` (the new wall is in
    view on the side), ``distance_mm`` driven looking for it, and the ``follower`` to go on
    with (already in the ``following`` state when the wall was found)."""

    kind: str
    found_wall: bool
    distance_mm: float
    follower: WallFollower


def _spin(robot: Robot, towards: str, degrees: float, speed: int) -> None:
    if degrees <= 0:
        return
    if towards == "right":
        robot.turn_right(degrees, speed)
    else:
        robot.turn_left(degrees, speed)


def odometry_heading_deg(wheel_counts: Sequence[int]) -> float:
    """The robot's heading from its (left, right) encoder counts, degrees counter-clockwise
    from where the counts were 0 (they drift: the wheels are not quite equal).

    Example: ``odometry_heading_deg((0, 0)) == 0.0``; ``odometry_heading_deg((-100, 100))``
    is about 17.3 (the right wheel 16 mm ahead of the left on a 53 mm wheel base)."""
    left, right = wheel_counts
    return math.degrees((right - left) * khepera.MM_PER_PULSE / khepera.WHEEL_BASE_MM)


def _spin_to(robot: Robot, heading_deg: float, speed: int) -> None:
    """Spin on the spot to the odometry heading ``heading_deg`` (the shorter way)."""
    turn = (heading_deg - odometry_heading_deg(robot.wheel_counts()) + 180.0) % 360.0 - 180.0
    if turn > 0:
        robot.turn_left(turn, speed)
    elif turn < 0:
        robot.turn_right(-turn, speed)


def _back_off(robot: Robot, p: WallFollowParams) -> None:
    """Back up while a front sensor reads above ``inside_stop_counts``, at most
    ``inside_back_off_mm``."""
    start = robot.wheel_counts()
    if _front(robot.proximity()) <= p.inside_stop_counts:
        return
    limit_s = robot.time + 3.0 * p.inside_back_off_mm / khepera.units_to_mm_s(
        p.move_speed_units) + 1.0
    try:
        robot.set_speed(-p.move_speed_units, -p.move_speed_units)
        while (_front(robot.proximity()) > p.inside_stop_counts
               and _distance(start, robot.wheel_counts()) < p.inside_back_off_mm):
            if robot.time > limit_s:
                raise MotionTimeout("backing off an inside corner stalled (a wall behind?)")
    finally:
        robot.stop()


def turn_corner(
    robot: Robot,
    side: str,
    kind: str = "outside",
    travelled_mm: float = 0.0,
    params: WallFollowParams | None = None,
    on_step: Callable[[FollowSample], object] | None = None,
    heading_error_deg: float = 0.0,
    follower: WallFollower | None = None,
) -> CornerResult:
    """Take a corner of the wall on ``side`` and pick up the next wall on the same side.

    ``kind="outside"``: the wall ended (an opening was detected ``travelled_mm`` ago): drive on
    to ``corner_advance_mm`` past that point, turn ``corner_turn_deg`` towards the wall side,
    and drive (holding the course) until the new wall is seen, at most ``reacquire_max_mm``.
    ``kind="inside"``: a wall is ahead: creep up (at ``move_speed_units``) until a front sensor
    reads ``inside_stop_counts``, or back off to that if it came in closer, then turn
    ``corner_turn_deg`` away from the wall side; the wall that was ahead is now beside the
    robot.

    With ``follower`` (the heading rule's follower of the wall just left), the spin goes by the
    encoders to the new wall's direction, 90 degrees from the old one's
    (``follower.wall_heading_deg``), which also takes out the robot's angle to the old wall,
    and the new follower starts from that direction; otherwise it spins ``corner_turn_deg``
    plus ``heading_error_deg``.

    Example:
        >>> r = turn_corner(robot, "right", "outside", travelled_mm=12)   # doctest: +SKIP
        >>> r.found_wall                                                  # doctest: +SKIP
        True
    """
    side = _side(side)
    p = params if params is not None else WallFollowParams()
    if kind not in ("outside", "inside"):
        raise ValueError(f"corner kind must be 'outside' or 'inside', got {kind!r}")
    if follower is not None and follower.side != side:
        raise ValueError(f"follower follows the {follower.side} wall, not the {side}")
    old_wall = follower.wall_heading_deg if follower is not None else None
    new_wall: float | None = None
    if old_wall is not None:
        # outside: turn towards the wall side (clockwise for a right-hand wall)
        sign = -1 if (kind == "outside") == (side == "right") else 1
        new_wall = old_wall + sign * 90.0
    if kind == "outside":
        ahead = p.corner_advance_mm - float(travelled_mm)
        if ahead != 0:
            try:
                robot.move_forward(ahead, p.move_speed_units)  # backwards if it went too far
            except MotionTimeout:
                pass  # blocked (a wall behind or ahead): turn from where it is
        if new_wall is None:
            _spin(robot, side, p.corner_turn_deg + heading_error_deg, p.move_speed_units)
    else:
        prox = robot.proximity()
        if _front(prox) < p.inside_stop_counts:
            # creep up slowly (at the cruise speed one step could go too far)
            creep = replace(p, wall_ahead_counts=p.inside_stop_counts,
                            cruise_speed_units=p.move_speed_units,
                            turn_delta_units=min(p.turn_delta_units, p.move_speed_units))
            follow_wall(robot, side, until={"wall_ahead"}, max_mm=p.reacquire_max_mm,
                        max_s=30.0, params=creep, on_step=on_step)
        # came in too close (saturated ahead): back off before turning, or the wall that was
        # ahead is too close beside the robot once it has turned
        _back_off(robot, p)
        if new_wall is None:
            _spin(robot, opposite(side), p.corner_turn_deg - heading_error_deg,
                  p.move_speed_units)
    if new_wall is not None:
        _spin_to(robot, new_wall, p.move_speed_units)
    result = follow_wall(robot, side, until={"wall_back"}, max_mm=p.reacquire_max_mm,
                         max_s=60.0, on_step=on_step,
                         follower=WallFollower(
                             side, p, wall_heading_deg=new_wall,
                             drift_deg_per_mm=follower.drift_deg_per_mm if follower else 0.0))
    return CornerResult(kind, result.reason == "wall_back", result.distance_mm, result.follower)


@dataclass(frozen=True)
class PlaceEvent:
    """A place met by :func:`follow_block`: ``kind`` (``"door"``, ``"corner"`` for an outside
    corner, ``"inside_corner"``), robot time ``t_s`` and odometer ``at_mm`` (distance travelled
    since the start of the run) where it began, and ``gap_mm``, the length of the opening
    (0 for an inside corner; for a corner, as far as the robot drove before turning)."""

    kind: str
    t_s: float
    at_mm: float
    gap_mm: float


@dataclass
class BlockRun:
    """What :func:`follow_block` did: the ``places`` met in order, every control-step
    ``samples`` (of every wall-following stretch; the moves inside corners are not sampled),
    ``reason`` it stopped (``"time_limit"``, ``"places"``, ``"lost"``, ``"stuck"``), and
    ``glitches``: openings shorter than ``door_min_gap_mm`` (a dip of the reading, not a
    place), which were ignored."""

    places: list[PlaceEvent]
    samples: list[FollowSample]
    reason: str
    glitches: int = 0


def follow_block(
    robot: Robot,
    side: str,
    max_s: float = 120.0,
    max_places: int | None = None,
    params: WallFollowParams | None = None,
    on_step: Callable[[FollowSample], object] | None = None,
) -> BlockRun:
    """Go round the office block with its wall on ``side``: follow the wall, cross doors,
    turn outside corners (the wall ends and does not come back within ``door_max_gap_mm``)
    and inside corners (a wall ahead), until ``max_s`` of robot time or ``max_places``.

    This is the mission's driving loop without the map; the recorder and the laps benchmark
    use it. Example:
        >>> run = follow_block(robot, "right", max_s=60)        # doctest: +SKIP
        >>> [e.kind for e in run.places][:3]                    # doctest: +SKIP
        ['corner', 'door', 'corner']
    """
    side = _side(side)
    p = params if params is not None else WallFollowParams()
    end_s = robot.time + max_s
    start = robot.wheel_counts()
    places: list[PlaceEvent] = []
    samples: list[FollowSample] = []

    def log(sample: FollowSample) -> object:
        samples.append(sample)
        return on_step(sample) if on_step is not None else None

    def odometer() -> float:
        return _distance(start, robot.wheel_counts())

    follower: WallFollower | None = None
    reason = "time_limit"
    glitches = 0
    try:
        while robot.time < end_s:
            if max_places is not None and len(places) >= max_places:
                reason = "places"
                break
            r = follow_wall(robot, side, until={"opening", "wall_ahead"}, max_s=None,
                            deadline_s=end_s, params=p, follower=follower, on_step=log,
                            stop=False)
            if r.reason == "opening":
                t_s, at_mm = robot.time, odometer()
                cross = cross_opening(robot, side, r.follower, p, deadline_s=end_s, on_step=log)
                if cross.kind == "time_limit":
                    break
                if cross.gap_mm < p.door_min_gap_mm:
                    glitches += 1  # a dip in the reading, not a place
                    follower = cross.follower
                    continue
                places.append(PlaceEvent(cross.kind, t_s, at_mm, cross.gap_mm))
                if cross.kind == "door":
                    follower = cross.follower
                    continue
                corner = turn_corner(robot, side, "outside", cross.gap_mm, p, on_step=log,
                                     follower=cross.follower)
            elif r.reason == "wall_ahead":
                places.append(PlaceEvent("inside_corner", robot.time, odometer(), 0.0))
                corner = turn_corner(robot, side, "inside", 0.0, p, on_step=log,
                                     follower=r.follower)
            else:
                break
            if not corner.found_wall:
                reason = "lost"
                break
            follower = corner.follower
    except MotionTimeout:
        reason = "stuck"  # a move at a corner was blocked by a wall
    finally:
        robot.stop()
    return BlockRun(places, samples, reason, glitches)


def turn_around(robot: Robot, side: str, params: WallFollowParams | None = None) -> str:
    """Spin 180 degrees on the spot, away from the wall on ``side``; return the side the wall
    is on now (the other one). Used to reverse direction round the block.

    Example:
        >>> turn_around(robot, "right")    # doctest: +SKIP
        'left'
    """
    side = _side(side)
    p = params if params is not None else WallFollowParams()
    _spin(robot, opposite(side), 180.0, p.move_speed_units)
    return opposite(side)


# ---- offices ------------------------------------------------------------------------------
@dataclass(frozen=True)
class OfficeVisit:
    """An office entry by :func:`enter_office`: ``entered_mm`` driven in through the door
    (what :func:`exit_office` drives back), the ``side`` the door was on, and whether the
    entry stopped at the office's far wall (``reached_wall``)."""

    side: str
    entered_mm: float
    reached_wall: bool


def enter_office(
    robot: Robot,
    side: str,
    travelled_mm: float = 0.0,
    params: WallFollowParams | None = None,
) -> OfficeVisit:
    """Go in through the door on ``side``, whose opening was detected ``travelled_mm`` ago.

    Drives on to the door's centre (``door_centre_mm`` past the detection), turns 90 degrees
    towards the door, and drives in until a front sensor reads ``office_wall_counts`` or
    ``enter_max_mm`` is reached (``MotionTimeout`` if it is blocked on the way). Returns an
    :class:`OfficeVisit` for :func:`exit_office`.

    Example:
        >>> visit = enter_office(robot, "right")     # doctest: +SKIP
        >>> robot.truth().office                     # doctest: +SKIP
        102
    """
    side = _side(side)
    p = params if params is not None else WallFollowParams()
    ahead = p.door_centre_mm - float(travelled_mm)
    if ahead != 0:
        robot.move_forward(ahead, p.move_speed_units)  # backwards if it overshot
    _spin(robot, side, 90.0, p.move_speed_units)
    start = robot.wheel_counts()
    reached = False
    speed = p.move_speed_units
    # three times as long as the drive should take, then give up (blocked by a jamb?)
    limit_s = robot.time + 3.0 * p.enter_max_mm / khepera.units_to_mm_s(speed) + 2.0
    try:
        robot.set_speed(speed, speed)
        while True:
            done = _distance(start, robot.wheel_counts())
            prox = robot.proximity()
            if _front(prox) >= p.office_wall_counts:
                reached = True
                break
            if done >= p.enter_max_mm:
                break
            if robot.time > limit_s:
                raise MotionTimeout(
                    f"entering the office stalled after {done:.0f} mm (blocked by a wall?)")
    finally:
        robot.stop()
    return OfficeVisit(side, _distance(start, robot.wheel_counts()), reached)


def exit_office(
    robot: Robot,
    visit: OfficeVisit,
    direction: str = "same",
    params: WallFollowParams | None = None,
) -> str:
    """Come back out of the office of ``visit`` and face along the corridor.

    Backs out the ``visit.entered_mm`` it drove in, then turns 90 degrees: ``direction="same"``
    faces the way the robot was going before it entered (the block on the same side as
    before), ``"reverse"`` the other way (the block now on the other side). Returns the side
    the block wall is on now; follow it with :func:`follow_wall`, which first seeks the wall
    beyond the door (no opening is counted for it).

    Example:
        >>> exit_office(robot, visit, "reverse")    # doctest: +SKIP
        'left'
    """
    if direction not in ("same", "reverse"):
        raise ValueError(f"direction must be 'same' or 'reverse', got {direction!r}")
    p = params if params is not None else WallFollowParams()
    if visit.entered_mm > 0:
        robot.move_forward(-visit.entered_mm, p.move_speed_units)
    if direction == "same":
        _spin(robot, opposite(visit.side), 90.0, p.move_speed_units)
        return visit.side
    _spin(robot, visit.side, 90.0, p.move_speed_units)
    return opposite(visit.side)


# ---- finding a wall -----------------------------------------------------------------------
@dataclass(frozen=True)
class FindWallResult:
    """What :func:`find_wall` did: ``found``, the search ``steps`` taken, and the ``readings``
    when it stopped (aligned with the wall on the requested side when found)."""

    found: bool
    steps: int
    readings: tuple[int, ...] = field(default=())


def find_wall(
    robot: Robot,
    side: str = "right",
    params: WallFollowParams | None = None,
    align: bool = True,
) -> FindWallResult:
    """The paper's FindWall: while no wall is in view, turn a little and move forward.

    A wall is in view when any of the six front and side sensors (0-5) reads at least
    ``wall_seen_counts``. Each step turns ``find_turn_deg`` (right for ``side="right"``, as in
    the paper; left for ``"left"``) and moves ``find_step_mm`` plus ``find_step_growth_mm``
    per step already taken. With ``align``, it then turns in ``align_step_deg`` steps, away
    from the wall, until the wall is on ``side`` (the 90 degree sensor is the strongest of the
    six and no front sensor reads ``wall_ahead_counts``), ready for :func:`follow_wall`.

    Example:
        >>> find_wall(robot, "right").found      # doctest: +SKIP
        True
    """
    side = _side(side)
    p = params if params is not None else WallFollowParams()

    def in_view(prox: Sequence[int]) -> bool:
        return max(prox[_SIX]) >= p.wall_seen_counts

    prox = tuple(robot.proximity())
    steps = 0
    while not in_view(prox):
        if steps >= p.find_max_steps:
            return FindWallResult(False, steps, prox)
        _spin(robot, side, p.find_turn_deg, p.move_speed_units)
        prox = tuple(robot.proximity())
        if in_view(prox):
            break
        robot.move_forward(p.find_step_mm + steps * p.find_step_growth_mm, p.move_speed_units)
        steps += 1
        prox = tuple(robot.proximity())
    if align:
        sensor, _diag = side_sensors(side)
        for _ in range(round(360 / p.align_step_deg)):
            if (_front(prox) < p.wall_ahead_counts
                    and prox[sensor] == max(prox[_SIX]) and prox[sensor] >= p.wall_seen_counts):
                break
            _spin(robot, opposite(side), p.align_step_deg, p.move_speed_units)
            prox = tuple(robot.proximity())
        if p.align_scan_deg > 0:
            prox = _align_parallel(robot, side, p)
    return FindWallResult(True, steps, prox)


def _align_parallel(robot: Robot, side: str, p: WallFollowParams) -> tuple[int, ...]:
    """Turn parallel to the wall on ``side``: scan ``align_scan_deg`` either way for the
    largest side reading (the middle of its plateau, if it saturates), then turn to
    ``align_peak_*_deg`` short of it (headings by the encoders). Returns the readings there."""
    sensor, _diag = side_sensors(side)
    away = 1 if side == "right" else -1  # turning away from a right-hand wall is ccw
    step = p.align_scan_step_deg
    n = max(1, round(p.align_scan_deg / step))
    _spin(robot, opposite(side), n * step, p.move_speed_units)
    scan: list[tuple[float, int]] = []
    for k in range(2 * n + 1):
        if k:
            _spin(robot, side, step, p.move_speed_units)
        value = sum(robot.proximity()[sensor] for _ in range(2))
        scan.append((odometry_heading_deg(robot.wheel_counts()), value))
    best = max(v for _h, v in scan)
    peak = [h for h, v in scan if v == best]
    offset = p.align_peak_right_deg if side == "right" else p.align_peak_left_deg
    _spin_to(robot, (peak[0] + peak[-1]) / 2 + away * offset, p.move_speed_units)
    return tuple(robot.proximity())
