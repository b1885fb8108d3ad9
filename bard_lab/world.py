"""The world: wall segments, the ring of places (offices and corners), start poses, truth.

The world is both the simulator's input and the robot's map: the simulator (``bard_lab.sim``),
the ring map (:mod:`bard_lab.topomap`) and the mission all read it. ``bard_lab.sim.world``
re-exports everything here, so older imports keep working.

A world is a flat table top seen from above: x to the right, y up, millimetres; headings in
degrees counter-clockwise from +x. Walls are line segments (zero thickness for the IR model and
for collisions). A central block of offices sits inside an exterior wall; the robot drives in the
corridor between them. The places (each office's door, each block corner) are listed in clockwise
order round the block, as seen from above.

Worlds ship as JSON files in ``bard_lab/sim/worlds/<name>.json`` (format and rules in
docs/worlds.md) and are checked on loading (:mod:`bard_lab.world_rules`): a world that breaks a
rule raises :class:`WorldError` listing every problem, each naming the file, the field and the
fix. ``bard-lab world check FILE`` runs the same checks.

Example:
    >>> from bard_lab.world import World
    >>> world = World.load("bard")
    >>> world.offices
    [101, 102, 103, 104]
    >>> [p.name for p in world.places]
    ['101', 'A', '102', 'B', '103', 'C', '104', 'D']
    >>> world.start_pose(101, "cw")
    (620.5, 679.5, 0.0)
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from . import khepera
from .geometry import Point, Segment, point_in_polygon, polygon_area, ray_hit, seg_point_dist_mm
from .world_rules import DOOR_CLEARANCE_MM, JOIN_TOL_MM, Problem, find_problems

#: Directory of the shipped world files (beside the simulator, where the package data is).
WORLDS_DIR = Path(__file__).parent / "sim" / "worlds"
#: Gap between the robot's body and the block wall in start poses (a wall follower's set point).
FOLLOW_GAP_MM = 20.0
#: Default wall height when a world does not give one: about 2 in (the BARD paper's suite).
DEFAULT_WALL_HEIGHT_MM = 51.0
#: Points closer than this are the same point (corner positions, wall joints).
_JOIN_TOL_MM = JOIN_TOL_MM
#: A robot is "in contact" when its body is this close to a wall (pymunk's collision slop).
CONTACT_TOL_MM = 0.5


class WorldError(ValueError):
    """A world file or World() argument is malformed; the message names the bad field.

    ``problems`` lists every broken rule (one message each); the error's text is all of them.
    """

    def __init__(self, message: str, problems: list[Problem] | None = None) -> None:
        super().__init__(message)
        self.problems: list[Problem] = problems if problems is not None else [Problem(message)]


class Door(NamedTuple):
    """An office door: the centre of the gap in the wall, and its width."""

    centre: Point
    width_mm: float


@dataclass(frozen=True)
class Place:
    """One place on the ring round the block: an office (its door) or a block corner.

    ``kind`` is ``"office"`` or ``"corner"``; ``name`` is ``"101"`` or ``"A"``; ``office`` is the
    office number (offices only); ``door`` and ``floor`` (polygon, mm) are for offices only;
    ``at`` is the reference point on the block: the door centre or the corner point.
    """

    kind: str
    name: str
    at: Point
    office: int | None = None
    door: Door | None = None
    floor: tuple[Point, ...] | None = None


@dataclass(frozen=True)
class Truth:
    """Ground truth about a simulated robot (simulator only; see ``SimRobot.truth()``).

    ``left``/``right``: what is beside the robot on that side within IR range: ``"wall"``,
    ``"door:101"``, ``"corner:A"`` or ``"none"``. ``office``: the office whose floor the robot's
    centre is on, or None. ``contact``: the body is touching a wall.
    """

    x_mm: float
    y_mm: float
    heading_deg: float
    left: str
    right: str
    office: int | None
    contact: bool


def _num(value: Any, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise WorldError(f"{field} must be a finite number (mm), got {value!r}")
    return float(value)


def _point(value: Any, field: str) -> Point:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise WorldError(f"{field} must be a point [x_mm, y_mm], got {value!r}")
    return (_num(value[0], f"{field}[0]"), _num(value[1], f"{field}[1]"))


def _segment(value: Any, field: str) -> Segment:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise WorldError(f"{field} must be a segment [[x0, y0], [x1, y1]], got {value!r}")
    a = _point(value[0], f"{field}[0]")
    b = _point(value[1], f"{field}[1]")
    if math.dist(a, b) < _JOIN_TOL_MM:
        raise WorldError(f"{field} has zero length: {value!r}")
    return (a, b)


class World:
    """A world: walls, and the clockwise ring of places round the central block.

    Build one from data (``World(walls=[((x0, y0), (x1, y1)), ...])``) or load a shipped or
    custom file (``World.load("bard")``, ``World.load("my_world.json")``).

    Example:
        >>> w = World(walls=[((0, 0), (500, 0))], name="one wall")
        >>> w.offices, len(w.walls)
        ([], 1)

    Every world is checked against the rules of :mod:`bard_lab.world_rules` (docs/worlds.md);
    ``min_door_clearance_mm`` lowers (or raises) rule 5's 100 mm for this world only.
    ``block_outline`` holds the block's turns, clockwise (empty for a world without places).
    """

    def __init__(
        self,
        walls: list[Segment] | tuple[Segment, ...],
        places: list[Place] | tuple[Place, ...] = (),
        *,
        name: str = "custom",
        wall_height_mm: float = DEFAULT_WALL_HEIGHT_MM,
        description: str = "",
        source: str = "World()",
        min_door_clearance_mm: float = DOOR_CLEARANCE_MM,
    ) -> None:
        if not isinstance(name, str) or not name:
            raise WorldError(f"{source}: name must be a non-empty string, got {name!r}")
        if not isinstance(walls, (list, tuple)) or not walls:
            raise WorldError(f"{source}: walls must be a non-empty list of segments")
        self.name = name
        self.description = description
        self.source = source
        self.walls: list[Segment] = [
            _segment(w, f"{source}: walls[{i}]") for i, w in enumerate(walls)
        ]
        self.wall_height_mm = _num(wall_height_mm, f"{source}: wall_height_mm")
        if self.wall_height_mm <= 0:
            raise WorldError(f"{source}: wall_height_mm must be positive, got {wall_height_mm!r}")
        for i, p in enumerate(places):
            if not isinstance(p, Place):
                raise WorldError(f"{source}: places[{i}] must be a Place, got {p!r}")
        self.places: list[Place] = list(places)
        self.min_door_clearance_mm = _num(min_door_clearance_mm,
                                          f"{source}: min_door_clearance_mm")
        if self.min_door_clearance_mm < 0:
            raise WorldError(f"{source}: min_door_clearance_mm must be >= 0, got "
                             f"{min_door_clearance_mm!r}")
        problems, self.layout = find_problems(self)
        if problems:
            text = problems[0].message if len(problems) == 1 else (
                f"{source}: {len(problems)} problems:\n"
                + "\n".join(f"  {k}. {p.message}" for k, p in enumerate(problems, start=1)))
            raise WorldError(text, problems)
        self.block_outline: tuple[Point, ...] = self.layout.outline
        self._door_spans = self._make_door_spans()
        self._corner_zones = self._make_corner_zones()

    # ---- loading -----------------------------------------------------------------------
    @classmethod
    def load(cls, name_or_path: str | Path) -> World:
        """Load a shipped world by name (``"bard"``, ``"bard8"``, ``"lshape"``) or a JSON file.

        Raises ValueError (WorldError) naming the world and the bad field, FileNotFoundError
        never: an unknown name lists the shipped worlds.
        """
        if isinstance(name_or_path, World):
            return name_or_path
        path, data = cls.read(name_or_path)
        return cls.from_dict(data, source=path.name)

    @classmethod
    def read(cls, name_or_path: str | Path) -> tuple[Path, Any]:
        """The file a world name or path stands for, and its parsed JSON (not yet checked).

        Raises WorldError for an unknown name (listing the shipped worlds), a missing file or
        invalid JSON. Example: ``World.read("bard")[0].name == "bard.json"``.
        """
        if not isinstance(name_or_path, (str, Path)):
            raise TypeError(f"world must be a name, a path or a World, got {name_or_path!r}")
        text = str(name_or_path)
        path = Path(text)
        if path.suffix.lower() != ".json" and "/" not in text and "\\" not in text:
            path = WORLDS_DIR / f"{text}.json"
            if not path.exists():
                raise WorldError(
                    f"unknown world {text!r}; shipped worlds: {', '.join(cls.shipped())} "
                    "(or give the path of a .json world file)"
                )
        if not path.exists():
            raise WorldError(f"world file {str(path)!r} does not exist")
        try:
            return path, json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise WorldError(f"{path.name}: not valid JSON: {exc}") from exc

    @staticmethod
    def shipped() -> list[str]:
        """Names of the worlds shipped with the kit. Example: ``'bard' in World.shipped()``."""
        return sorted(p.stem for p in WORLDS_DIR.glob("*.json"))

    @classmethod
    def from_dict(cls, data: Any, source: str = "world") -> World:
        """Build a World from the parsed contents of a world file (see docs/worlds.md)."""
        return cls(**cls.fields_from_dict(data, source))

    @classmethod
    def fields_from_dict(cls, data: Any, source: str = "world") -> dict[str, Any]:
        """The keyword arguments of ``World(...)`` from a parsed world file: each field's type
        and shape checked (WorldError naming the field), the geometry rules not yet run.

        Example: ``World.fields_from_dict(World.read("bard")[1])["name"] == "bard"``.
        """
        if not isinstance(data, dict):
            raise WorldError(
                f"{source}: a world file holds a JSON object, got {type(data).__name__}"
            )
        known = {"name", "description", "wall_height_mm", "walls", "places",
                 "min_door_clearance_mm"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise WorldError(f"{source}: unknown field(s) {unknown}; known: {sorted(known)}")
        for key in ("name", "walls", "places"):
            if key not in data:
                raise WorldError(f"{source}: missing field {key!r}")
        if not isinstance(data["walls"], list) or not data["walls"]:
            raise WorldError(f"{source}: walls must be a non-empty list of segments")
        if not isinstance(data["places"], list):
            raise WorldError(f"{source}: places must be a list")
        places = [cls._place_from_dict(p, f"{source}: places[{i}]")
                  for i, p in enumerate(data["places"])]
        description = data.get("description", "")
        if not isinstance(description, str):
            raise WorldError(f"{source}: description must be a string")
        return dict(
            walls=data["walls"],
            places=places,
            name=data["name"],
            wall_height_mm=data.get("wall_height_mm", DEFAULT_WALL_HEIGHT_MM),
            description=description,
            source=source,
            min_door_clearance_mm=data.get("min_door_clearance_mm", DOOR_CLEARANCE_MM),
        )

    @staticmethod
    def _place_from_dict(d: Any, field: str) -> Place:
        if not isinstance(d, dict):
            raise WorldError(f"{field} must be an object, got {d!r}")
        kind = d.get("kind")
        if kind == "office":
            allowed = {"kind", "number", "door", "floor"}
            unknown = sorted(set(d) - allowed)
            if unknown:
                raise WorldError(f"{field}: unknown field(s) {unknown} for an office")
            number = d.get("number")
            if isinstance(number, bool) or not isinstance(number, int) or number <= 0:
                raise WorldError(f"{field}.number must be a positive integer, got {number!r}")
            door = d.get("door")
            if not isinstance(door, dict) or set(door) != {"centre", "width_mm"}:
                raise WorldError(f"{field}.door must be {{\"centre\": [x, y], \"width_mm\": w}}, "
                                 f"got {door!r}")
            centre = _point(door["centre"], f"{field}.door.centre")
            width = _num(door["width_mm"], f"{field}.door.width_mm")
            if width <= khepera.DIAMETER_MM:
                raise WorldError(f"{field}.door.width_mm must exceed the robot's "
                                 f"{khepera.DIAMETER_MM:g} mm diameter, got {width:g}")
            floor = d.get("floor")
            if not isinstance(floor, list) or len(floor) < 3:
                raise WorldError(f"{field}.floor must be a polygon of at least 3 points")
            poly = tuple(_point(q, f"{field}.floor[{j}]") for j, q in enumerate(floor))
            if abs(polygon_area(poly)) < 1.0:
                raise WorldError(f"{field}.floor has no area")
            return Place("office", str(number), centre, number, Door(centre, width), poly)
        if kind == "corner":
            allowed = {"kind", "letter", "at"}
            unknown = sorted(set(d) - allowed)
            if unknown:
                raise WorldError(f"{field}: unknown field(s) {unknown} for a corner")
            letter = d.get("letter")
            if not isinstance(letter, str) or not letter or not letter.isalpha():
                raise WorldError(f"{field}.letter must be a letter such as 'A', got {letter!r}")
            return Place("corner", letter, _point(d.get("at"), f"{field}.at"))
        raise WorldError(f"{field}.kind must be 'office' or 'corner', got {kind!r}")

    # ---- checks and derived geometry -----------------------------------------------------
    def _corner_sector(self, place: Place) -> tuple[Point, Point, bool]:
        """The corridor side of a corner: unit vectors along the two block walls that meet
        there (toward the neighbouring turns of the block's outline), and whether it is an
        inside (concave) corner."""
        turns = self.layout.outline
        k = min(range(len(turns)), key=lambda j: math.dist(turns[j], place.at))
        here = turns[k]
        arms = []
        for other in (turns[k - 1], turns[(k + 1) % len(turns)]):
            d = math.dist(here, other)
            arms.append(((other[0] - here[0]) / d, (other[1] - here[1]) / d))
        arms.sort(key=lambda u: math.atan2(u[1], u[0]))
        inside = self.layout.turn_kinds[k] == "inside"
        span = (math.atan2(arms[1][1], arms[1][0]) - math.atan2(arms[0][1], arms[0][0])) \
            % (2 * math.pi)
        a1, a2 = arms if (span < math.pi) == inside else (arms[1], arms[0])
        return (a1, a2, inside)

    def _door_frame(self, place: Place) -> tuple[Point, Point]:
        """(unit vector along the door's wall, unit outward normal toward the corridor)."""
        gap = self.layout.door_gaps.get(place.name)
        assert gap is not None and place.floor is not None
        (ax, ay), (bx, by) = gap
        length = math.hypot(bx - ax, by - ay)
        along = ((bx - ax) / length, (by - ay) / length)
        normal = (-along[1], along[0])
        probe = (place.at[0] + normal[0] * 5.0, place.at[1] + normal[1] * 5.0)
        if point_in_polygon(probe, place.floor):
            normal = (-normal[0], -normal[1])
        return along, normal

    def _make_door_spans(self) -> list[tuple[Segment, str]]:
        spans = []
        for p in self.places:
            if p.kind == "office" and p.door is not None:
                along, _ = self._door_frame(p)
                h = p.door.width_mm / 2
                a = (p.at[0] - along[0] * h, p.at[1] - along[1] * h)
                b = (p.at[0] + along[0] * h, p.at[1] + along[1] * h)
                spans.append(((a, b), f"door:{p.name}"))
        return spans

    def _make_corner_zones(self) -> list[tuple[Place, Point, Point, bool]]:
        zones = []
        for p in self.places:
            if p.kind == "corner":
                zones.append((p, *self._corner_sector(p)))
        return zones

    # ---- public queries --------------------------------------------------------------------
    @property
    def offices(self) -> list[int]:
        """Office numbers in clockwise order. Example: ``World.load('bard').offices[0] == 101``."""
        return [p.office for p in self.places if p.office is not None]

    @property
    def corners(self) -> list[str]:
        """Corner letters in clockwise order."""
        return [p.name for p in self.places if p.kind == "corner"]

    def corner_kind(self, letter: str) -> str:
        """``"inside"`` for a concave corner (met as a wall ahead), ``"outside"`` for one where
        the wall ends. Example: ``World.load("lshape").corner_kind("B") == "inside"``."""
        for p, _a1, _a2, inside in self._corner_zones:
            if p.name == letter:
                return "inside" if inside else "outside"
        raise ValueError(f"world {self.name!r} has no corner {letter!r}; corners: "
                         f"{', '.join(self.corners) or '(none)'}")

    def place(self, name: str | int) -> Place:
        """The place called ``name`` (``101``, ``"101"`` or ``"A"``); ValueError if none."""
        key = str(name)
        for p in self.places:
            if p.name == key:
                return p
        raise ValueError(f"world {self.name!r} has no place {name!r}; places: "
                         f"{', '.join(p.name for p in self.places) or '(none)'}")

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of all walls, mm."""
        xs = [c[0] for w in self.walls for c in w]
        ys = [c[1] for w in self.walls for c in w]
        return (min(xs), min(ys), max(xs), max(ys))

    def start_pose(self, office: int, heading: str = "cw") -> tuple[float, float, float]:
        """The pose beside ``office``'s door in the corridor, facing round the block.

        The robot's centre is on the door's centre line, ``FOLLOW_GAP_MM`` (20 mm) of clear
        space between its body and the block wall, heading along the wall: ``"cw"`` keeps the
        block on the robot's right, ``"ccw"`` on its left. Returns (x_mm, y_mm, heading_deg).

        Example:
            >>> World.load("bard").start_pose(102, "ccw")
            (831.5, 255.5, 90.0)
        """
        if heading not in ("cw", "ccw"):
            raise ValueError(f"heading must be 'cw' or 'ccw', got {heading!r}")
        if isinstance(office, bool) or not isinstance(office, int):
            raise TypeError(f"office must be an office number (int), got {office!r}")
        if office not in self.offices:
            raise ValueError(f"world {self.name!r} has no office {office}; offices: "
                             f"{self.offices or '(none)'}")
        place = self.place(office)
        _, normal = self._door_frame(place)
        off = khepera.RADIUS_MM + FOLLOW_GAP_MM
        x = place.at[0] + normal[0] * off
        y = place.at[1] + normal[1] * off
        # cw: outward normal turned 90 degrees clockwise (block on the right)
        hx, hy = (normal[1], -normal[0]) if heading == "cw" else (-normal[1], normal[0])
        heading_deg = math.degrees(math.atan2(hy, hx)) % 360.0
        return (round(x, 6) + 0.0, round(y, 6) + 0.0, round(heading_deg, 6) + 0.0)

    def office_at(self, x_mm: float, y_mm: float) -> int | None:
        """The office whose floor contains the point, or None."""
        for p in self.places:
            if p.floor is not None and point_in_polygon((x_mm, y_mm), p.floor):
                return p.office
        return None

    def encloses(self, x_mm: float, y_mm: float) -> bool:
        """True if walls surround the point: rays in 16 directions from it all meet a wall.
        Example: ``World.load("bard").encloses(-500, 0) is False``."""
        for k in range(16):
            a = 2 * math.pi * (k + 0.5) / 16
            u = (math.cos(a), math.sin(a))
            if not any(ray_hit((x_mm, y_mm), u, p, q) is not None for p, q in self.walls):
                return False
        return True

    def clearance_mm(self, x_mm: float, y_mm: float) -> float:
        """Distance from the point to the nearest wall, mm."""
        return min(seg_point_dist_mm((x_mm, y_mm), a, b) for a, b in self.walls)

    def side_beam(self, x_mm: float, y_mm: float, heading_deg: float, side: str,
                  range_mm: float) -> tuple[Point, Point, float]:
        """The side sensor's beam at this pose: its start (the sensor's position on the body,
        ``khepera.SENSOR_POSES``), its unit direction (the sensor's mounting angle) and its
        length, mm: from the sensor to the body's edge along the beam, plus ``range_mm`` (the
        IR model's range is a gap between body and wall).

        Example:
            >>> (sx, sy), u, length = World.load("bard").side_beam(0, 0, 0, "right", 49.25)
            >>> (sx, sy), round(u[1], 9), round(length, 2)
            ((9.5, -23.0), -1.0, 52.06)
        """
        if side not in ("left", "right"):
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        pose = khepera.SENSOR_POSES[khepera.LEFT_SIDE if side == "left" else khepera.RIGHT_SIDE]
        h = math.radians(heading_deg)
        c, s = math.cos(h), math.sin(h)
        start = (x_mm + c * pose.x_mm - s * pose.y_mm, y_mm + s * pose.x_mm + c * pose.y_mm)
        a = h + math.radians(pose.angle_deg)
        u = (math.cos(a), math.sin(a))
        # from the sensor (inside the body's circle, in the robot frame) out to the body's edge
        bx, by = pose.x_mm, pose.y_mm
        ux, uy = math.cos(math.radians(pose.angle_deg)), math.sin(math.radians(pose.angle_deg))
        along = bx * ux + by * uy
        inset = -along + math.sqrt(max(0.0, along * along - (bx * bx + by * by)
                                       + khepera.RADIUS_MM ** 2))
        return start, u, inset + float(range_mm)

    def beside(self, x_mm: float, y_mm: float, heading_deg: float, side: str,
               range_mm: float) -> str:
        """What the side sensor on ``side`` ("left"/"right") faces at this pose, from the
        world's geometry and the pose only: ``"wall"``, ``"door:N"``, ``"corner:X"`` or
        ``"none"``.

        The rule (docs/simulator.md, "Ground truth"): the sensor's beam (:meth:`side_beam`:
        from the sensor, along its mounting angle, reaching ``range_mm`` past the body) is
        followed to the first thing it meets. A wall: ``"wall"``. A door's gap span (the
        segment across the door, centre +- width/2): ``"door:N"``, an opening. Nothing: an
        opening, named after the nearest outside corner whose point is within
        ``RADIUS_MM + range_mm`` of the robot's centre, on that side (``"corner:X"``), or
        ``"none"`` if there is none (open floor, not a place). An inside corner is never an
        opening: its side wall runs on until the wall ahead, so the beam meets a wall there.

        Example:
            >>> w = World.load("bard")
            >>> w.beside(500.0, 679.5, 0.0, "right", 49.25), w.beside(620.5, 679.5, 0.0,
            ...                                                         "right", 49.25)
            ('wall', 'door:101')
        """
        o, u, length = self.side_beam(x_mm, y_mm, heading_deg, side, range_mm)
        best = length
        what = "none"
        for a, b in self.walls:
            t = ray_hit(o, u, a, b)
            if t is not None and t <= best:
                best, what = t, "wall"
        for (a, b), label in self._door_spans:
            t = ray_hit(o, u, a, b)
            if t is not None and t < best:
                best, what = t, label
        if what != "none":
            return what
        # an opening with no door across the beam: the end of a block face (outside corner)
        h = math.radians(heading_deg)
        side_u = (-math.sin(h), math.cos(h)) if side == "left" else (math.sin(h), -math.cos(h))
        reach = khepera.RADIUS_MM + range_mm
        nearest, label = reach, "none"
        for p, _a1, _a2, inside in self._corner_zones:
            if inside:
                continue
            dx, dy = p.at[0] - x_mm, p.at[1] - y_mm
            d = math.hypot(dx, dy)
            if d <= nearest and dx * side_u[0] + dy * side_u[1] > 0:
                nearest, label = d, f"corner:{p.name}"
        return label

    def truth_at(self, x_mm: float, y_mm: float, heading_deg: float, range_mm: float) -> Truth:
        """Ground truth for a robot at this pose (see :class:`Truth`)."""
        contact = self.clearance_mm(x_mm, y_mm) <= khepera.RADIUS_MM + CONTACT_TOL_MM
        return Truth(
            x_mm=x_mm,
            y_mm=y_mm,
            heading_deg=heading_deg,
            left=self.beside(x_mm, y_mm, heading_deg, "left", range_mm),
            right=self.beside(x_mm, y_mm, heading_deg, "right", range_mm),
            office=self.office_at(x_mm, y_mm),
            contact=contact,
        )

    def __repr__(self) -> str:
        return (f"World({self.name!r}: {len(self.walls)} walls, offices {self.offices}, "
                f"corners {self.corners})")
