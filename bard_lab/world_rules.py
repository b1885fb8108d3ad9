"""The rules a world must pass: every door in a real gap, every turn of the block a place.

A world (:class:`bard_lab.world.World`) is checked on every load, and by
``bard-lab world check FILE``. The rules (docs/worlds.md explains each, with the fix):

1. Place names are unique.
2. A door's centre is the midpoint of a gap between two wall ends on one line, and its
   ``width_mm`` is the gap's width, both within ``DOOR_TOL_MM`` (1 mm).
3. The block's outline (its walls and door gaps, followed round the outside) is one simple loop;
   every place is on it, listed clockwise once round.
4. Every turn of the outline is a corner place, exactly at the turn, and every corner is a turn.
5. A door's nearer edge is at least ``min_door_clearance_mm`` (default ``DOOR_CLEARANCE_MM``,
   100 mm) from both ends of its block face.
6. Each office floor lies inside the block and covers its doorway from the inside.

Rule 2 comes first: the outline is only traced when every door has its gap (a door that is not
in a gap would leave a hole in it). A world with no places has no block, so only its walls are
checked (``data/worlds/calibration_wall.json`` is such a world).

Example:
    >>> from bard_lab.world import World
    >>> layout = find_problems(World.load("lshape"))[1]
    >>> layout.turn_kinds.count("inside"), len(layout.outline)
    (1, 6)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from .geometry import (
    Point,
    Segment,
    crossing_point,
    dist_to_polygon_edge_mm,
    point_in_polygon,
    polygon_edges,
    seg_point_dist_mm,
    segment_dist_mm,
)

if TYPE_CHECKING:
    from .world import Place, World

#: A door's centre and width may be off the gap's midpoint and width by this much, mm.
DOOR_TOL_MM = 1.0
#: The kit's rule: a door starts at least this far from both ends of its block face, mm, so a
#: robot that has just turned a corner follows some wall before a door opens beside it.
DOOR_CLEARANCE_MM = 100.0
#: Points closer than this are the same point (wall joints, corners on turns), mm.
JOIN_TOL_MM = 0.5
#: A bend of the outline sharper than this is a turn (degrees).
_TURN_DEG = 1.0
#: Floor edges are checked every this many mm.
_FLOOR_STEP_MM = 5.0


@dataclass(frozen=True)
class Problem:
    """One broken rule: the message (file, field, what is wrong, the fix) and where, if a point."""

    message: str
    at: Point | None = None


@dataclass
class Layout:
    """What the rules derived from the geometry.

    ``outline``: the block's turns, clockwise (empty without places or when the rules stopped
    early); ``turn_kinds``: ``"outside"`` or ``"inside"`` per turn; ``door_gaps``: office name
    -> the gap (wall end to wall end); ``door_clearances_mm``: office name -> distance from its
    nearer edge to the nearer end of its face; ``corridor_mm``: the narrowest gap between the
    block and any other wall (None if there is no other wall).
    """

    outline: tuple[Point, ...] = ()
    turn_kinds: tuple[str, ...] = ()
    door_gaps: dict[str, Segment] = field(default_factory=dict)
    door_clearances_mm: dict[str, float] = field(default_factory=dict)
    corridor_mm: float | None = None


def fmt_point(p: Point) -> str:
    """``[620.5, 632]``: a point as it is written in a world file."""
    return "[" + ", ".join(f"{round(v, 2):g}" for v in p) + "]"


def _place_field(i: int, p: Place) -> str:
    what = f"office {p.name}" if p.kind == "office" else f"corner {p.name}"
    return f"places[{i}] ({what})"


# ---- rule 2: doors in gaps ---------------------------------------------------------------------
def _unit(a: Point, b: Point) -> Point:
    d = math.dist(a, b)
    return ((b[0] - a[0]) / d, (b[1] - a[1]) / d)


def _line_intervals(walls: list[Segment], c: Point, u: Point) -> list[tuple[float, float]]:
    """The merged stretches, as distances along ``u`` from ``c``, of the walls lying on the
    line through ``c`` with direction ``u``."""
    spans = []
    for a, b in walls:
        offs = [abs((q[0] - c[0]) * u[1] - (q[1] - c[1]) * u[0]) for q in (a, b)]
        if max(offs) <= JOIN_TOL_MM:
            s = sorted((q[0] - c[0]) * u[0] + (q[1] - c[1]) * u[1] for q in (a, b))
            spans.append((s[0], s[1]))
    spans.sort()
    merged: list[list[float]] = []
    for lo, hi in spans:
        if merged and lo <= merged[-1][1] + JOIN_TOL_MM:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    return [(lo, hi) for lo, hi in merged]


def door_gap(walls: list[Segment], c: Point) -> tuple[str, Segment | None]:
    """Find the gap a door centre ``c`` sits in.

    Returns ``("gap", (a, b))`` (the gap from wall end to wall end), ``("solid", nearest gap
    on that line or None)`` if ``c`` is on a wall, or ``("none", None)``.
    """
    lines: list[Point] = []
    for a, b in walls:
        u = _unit(a, b)
        if abs((c[0] - a[0]) * u[1] - (c[1] - a[1]) * u[0]) <= JOIN_TOL_MM:
            if u[0] < -1e-9 or (abs(u[0]) <= 1e-9 and u[1] < 0):
                u = (-u[0], -u[1])
            if not any(abs(u[0] * v[1] - u[1] * v[0]) < 1e-6 for v in lines):
                lines.append(u)
    gaps: list[Segment] = []
    solid: list[Segment | None] = []
    for u in lines:
        spans = _line_intervals(walls, c, u)
        if any(lo - JOIN_TOL_MM <= 0.0 <= hi + JOIN_TOL_MM for lo, hi in spans):
            holes = [(spans[k][1], spans[k + 1][0]) for k in range(len(spans) - 1)]
            if holes:
                lo, hi = min(holes, key=lambda h: min(abs(h[0]), abs(h[1])))
                solid.append(((c[0] + lo * u[0], c[1] + lo * u[1]),
                              (c[0] + hi * u[0], c[1] + hi * u[1])))
            else:
                solid.append(None)
            continue
        left = [hi for lo, hi in spans if hi < 0]
        right = [lo for lo, hi in spans if lo > 0]
        if left and right:
            s0, s1 = max(left), min(right)
            gaps.append(((c[0] + s0 * u[0], c[1] + s0 * u[1]),
                         (c[0] + s1 * u[0], c[1] + s1 * u[1])))
    if gaps:
        return "gap", min(gaps, key=lambda g: math.dist(*g))
    if solid:
        return "solid", solid[0]
    return "none", None


def _check_doors(world: World, problems: list[Problem], layout: Layout) -> None:
    src = world.source
    for i, p in enumerate(world.places):
        if p.kind != "office" or p.door is None:
            continue
        where = _place_field(i, p)
        kind, gap = door_gap(world.walls, p.at)
        if kind == "none":
            problems.append(Problem(
                f"{src}: {where} door.centre {fmt_point(p.at)} is not in a gap of a wall: put "
                "it on the line of a block wall, midway between two wall ends", p.at))
            continue
        if kind == "solid":
            fix = ("the nearest gap on that line runs from "
                   f"{fmt_point(gap[0])} to {fmt_point(gap[1])}: set centre to "
                   f"{fmt_point(_mid(*gap))}" if gap else
                   "split the wall to leave a gap there, or move the centre into a gap")
            problems.append(Problem(
                f"{src}: {where} door.centre {fmt_point(p.at)} is on solid wall, not in a gap "
                f"of a wall (a door's centre is the midpoint of a gap between two wall ends); "
                f"{fix}", p.at))
            continue
        assert gap is not None
        width = math.dist(*gap)
        mid = _mid(*gap)
        off = math.dist(mid, p.at)
        if off > DOOR_TOL_MM:
            problems.append(Problem(
                f"{src}: {where} door.centre {fmt_point(p.at)} is {off:.1f} mm from the middle "
                f"of its gap ({fmt_point(gap[0])} to {fmt_point(gap[1])}): set centre to "
                f"{fmt_point(mid)}", p.at))
        if abs(width - p.door.width_mm) > DOOR_TOL_MM:
            problems.append(Problem(
                f"{src}: {where} door.width_mm is {p.door.width_mm:g} but its gap "
                f"({fmt_point(gap[0])} to {fmt_point(gap[1])}) is {width:.1f} mm wide: set "
                f"width_mm to {round(width, 2):g}", p.at))
        layout.door_gaps[p.name] = gap


def _mid(a: Point, b: Point) -> Point:
    return ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)


# ---- rule 3: the block's outline ---------------------------------------------------------------
class _Graph:
    """Walls and door gaps cut at every joint and crossing: nodes (points) and edges."""

    def __init__(self, segments: list[Segment]) -> None:
        self.nodes: list[Point] = []
        self.adj: dict[int, set[int]] = {}
        self.segment_nodes: list[list[int]] = []
        for i, (a, b) in enumerate(segments):
            length = math.dist(a, b)
            cuts = {0.0, 1.0}
            for j, (c, d) in enumerate(segments):
                if i == j:
                    continue
                for q in (c, d):
                    if seg_point_dist_mm(q, a, b) <= JOIN_TOL_MM:
                        cuts.add(self._param(q, a, b, length))
                x = crossing_point(a, b, c, d)
                if x is not None:
                    cuts.add(self._param(x, a, b, length))
            ids = []
            for t in sorted(cuts):
                k = self._node((a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])))
                if not ids or ids[-1] != k:
                    ids.append(k)
            for k0, k1 in zip(ids, ids[1:], strict=False):
                self.adj[k0].add(k1)
                self.adj[k1].add(k0)
            self.segment_nodes.append(ids)

    @staticmethod
    def _param(q: Point, a: Point, b: Point, length: float) -> float:
        t = ((q[0] - a[0]) * (b[0] - a[0]) + (q[1] - a[1]) * (b[1] - a[1])) / length ** 2
        return min(1.0, max(0.0, t))

    def _node(self, p: Point) -> int:
        for k, q in enumerate(self.nodes):
            if math.dist(p, q) <= JOIN_TOL_MM:
                return k
        self.nodes.append(p)
        self.adj[len(self.nodes) - 1] = set()
        return len(self.nodes) - 1

    def find(self, p: Point) -> int | None:
        for k, q in enumerate(self.nodes):
            if math.dist(p, q) <= JOIN_TOL_MM:
                return k
        return None

    def component(self, start: int) -> set[int]:
        seen, todo = {start}, [start]
        while todo:
            for w in self.adj[todo.pop()]:
                if w not in seen:
                    seen.add(w)
                    todo.append(w)
        return seen

    def outer_loop(self, nodes: set[int]) -> list[int]:
        """The outside of a connected group of nodes, walked clockwise (the group on the
        right): from the lowest point, always take the leftmost way on."""
        v0 = min(nodes, key=lambda k: (self.nodes[k][1], self.nodes[k][0]))
        heading = (-1.0, 0.0)
        loop, cur, first = [v0], v0, None
        for _ in range(4 * sum(len(self.adj[k]) for k in nodes) + 4):
            best, best_turn = None, -10.0
            for w in self.adj[cur]:
                e = _unit(self.nodes[cur], self.nodes[w])
                turn = math.atan2(heading[0] * e[1] - heading[1] * e[0],
                                  heading[0] * e[0] + heading[1] * e[1])
                if turn > math.pi - 1e-9:
                    turn = -4.0          # going back the way we came: only at a dead end
                if turn > best_turn:
                    best, best_turn = w, turn
            if best is None:
                return loop
            if first is None:
                first = (cur, best)
            elif (cur, best) == first:
                return loop[:-1]
            heading = _unit(self.nodes[cur], self.nodes[best])
            cur = best
            loop.append(cur)
        return loop


def _turns(points: list[Point]) -> list[tuple[int, str]]:
    """Indices of the loop's turns, with "outside" (right turn, walking clockwise) or
    "inside" (left turn)."""
    out = []
    n = len(points)
    for k in range(n):
        a, b, c = points[k - 1], points[k], points[(k + 1) % n]
        u, v = _unit(a, b), _unit(b, c)
        angle = math.degrees(math.atan2(u[0] * v[1] - u[1] * v[0], u[0] * v[0] + u[1] * v[1]))
        if abs(angle) > _TURN_DEG:
            out.append((k, "outside" if angle < 0 else "inside"))
    return out


def _position_mm(loop: list[Point], q: Point) -> tuple[float, int] | None:
    """(distance along the loop from its first point, edge index) of a point on it."""
    run = 0.0
    for k, (a, b) in enumerate(polygon_edges(tuple(loop))):
        if seg_point_dist_mm(q, a, b) <= JOIN_TOL_MM:
            return run + math.dist(a, q), k
        run += math.dist(a, b)
    return None


def _check_block(world: World, problems: list[Problem], layout: Layout) -> None:
    src = world.source
    segments = list(world.walls) + list(layout.door_gaps.values())
    graph = _Graph(segments)
    anchors: list[tuple[int, Place, int | None]] = []
    for i, p in enumerate(world.places):
        point = _mid(*layout.door_gaps[p.name]) if p.kind == "office" else p.at
        k = graph.find(point) if p.kind == "corner" else graph.find(layout.door_gaps[p.name][0])
        if k is None and p.kind == "corner":
            # a corner in the middle of a wall: find the wall's node group through any wall
            for ids, (a, b) in zip(graph.segment_nodes, segments, strict=True):
                if seg_point_dist_mm(point, a, b) <= JOIN_TOL_MM:
                    k = ids[0]
                    break
        anchors.append((i, p, k))
    unplaced = [(i, p) for i, p, k in anchors if k is None]
    for i, p in unplaced:
        problems.append(Problem(
            f"{src}: {_place_field(i, p)} at {fmt_point(p.at)} is not on any wall: a corner "
            "is a turn of the block's outline; put 'at' on the turn", p.at))
    groups: dict[int, list[str]] = {}
    for _i, p, k in anchors:
        if k is not None:
            root = min(graph.component(k))
            groups.setdefault(root, []).append(p.name)
    if not groups:
        return
    if len(groups) > 1:
        parts = "; ".join(", ".join(names) for names in groups.values())
        problems.append(Problem(
            f"{src}: places are on {len(groups)} separate groups of walls ({parts}): every "
            "office and corner is on the one block in the middle; join the block's walls or "
            "move the places onto it"))
        return
    block = graph.component(next(iter(groups)))
    loop_ids = graph.outer_loop(block)
    loop = [graph.nodes[k] for k in loop_ids]
    repeated = sorted({k for k in loop_ids if loop_ids.count(k) > 1})
    if repeated or len(loop) < 3:
        at = graph.nodes[repeated[0]] if repeated else None
        problems.append(Problem(
            f"{src}: walls: the block's outline is not a simple loop"
            + (f" (it passes {fmt_point(at)} twice)" if at else "")
            + ": a wall sticks out of the block, or two parts of the block touch at a point; "
            "make the block one solid shape whose outside the robot can follow", at))
        return
    turns = _turns(loop)
    layout.outline = tuple(loop[k] for k, _ in turns)
    layout.turn_kinds = tuple(kind for _, kind in turns)
    turn_at = {k: kind for k, kind in turns}
    others = [w for w, ids in zip(world.walls, graph.segment_nodes, strict=False)
              if ids[0] not in block]
    outline_edges = polygon_edges(layout.outline)
    if others:
        layout.corridor_mm = min(segment_dist_mm(w, e) for w in others for e in outline_edges)
    _check_corners(world, problems, layout, loop, turns)
    _check_order(world, problems, layout, loop)
    _check_clearances(world, problems, layout, loop, turn_at)
    _check_floors(world, problems, layout, loop)


def _check_corners(world: World, problems: list[Problem], layout: Layout, loop: list[Point],
                   turns: list[tuple[int, str]]) -> None:
    src = world.source
    corners = [(i, p) for i, p in enumerate(world.places) if p.kind == "corner"]
    for i, p in corners:
        if any(math.dist(p.at, t) <= JOIN_TOL_MM for t in layout.outline):
            continue
        nearest = min(layout.outline, key=lambda t: math.dist(t, p.at))
        problems.append(Problem(
            f"{src}: {_place_field(i, p)} at {fmt_point(p.at)} is not a turn of the block's "
            f"outline (the nearest turn is {fmt_point(nearest)}, "
            f"{math.dist(nearest, p.at):.1f} mm away): set 'at' to {fmt_point(nearest)}", p.at))
    names = [p.name for p in world.places]
    for k, kind in turns:
        t = loop[k]
        if any(math.dist(p.at, t) <= JOIN_TOL_MM for _, p in corners):
            continue
        before, after = _neighbours(world, loop, t)
        problems.append(Problem(
            f"{src}: places: the block's outline turns at {fmt_point(t)} (an {kind} corner) "
            f"but no corner place is there: add {{\"kind\": \"corner\", \"letter\": ..., "
            f"\"at\": {fmt_point(t)}}} to places, between {before} and {after}"
            if before else
            f"{src}: places: the block's outline turns at {fmt_point(t)} (an {kind} corner) "
            f"but no corner place is there: add {{\"kind\": \"corner\", \"letter\": ..., "
            f"\"at\": {fmt_point(t)}}} to places" + (f" ({', '.join(names)})" if names else ""),
            t))


def _neighbours(world: World, loop: list[Point], t: Point) -> tuple[str, str]:
    """The places just before and after point ``t`` going clockwise, by name."""
    here = _position_mm(loop, t)
    spots = []
    for p in world.places:
        q = p.door.centre if p.door is not None else p.at
        pos = _position_mm(loop, q)
        if pos is not None:
            spots.append((pos[0], p.name))
    if here is None or not spots:
        return "", ""
    spots.sort()
    after = next((n for s, n in spots if s > here[0]), spots[0][1])
    before = next((n for s, n in reversed(spots) if s < here[0]), spots[-1][1])
    return before, after


def _check_order(world: World, problems: list[Problem], layout: Layout,
                 loop: list[Point]) -> None:
    src = world.source
    spots = []
    for i, p in enumerate(world.places):
        q = _mid(*layout.door_gaps[p.name]) if p.kind == "office" else p.at
        pos = _position_mm(loop, q)
        if pos is None:
            if p.kind == "office":
                problems.append(Problem(
                    f"{src}: {_place_field(i, p)} door.centre {fmt_point(p.at)} is in a gap "
                    "that is not on the outside of the block: doors open from the corridor "
                    "onto the block's outline; move the door to a block face", p.at))
            continue
        spots.append((pos[0], p.name))
    if len(spots) < 2:
        return
    descents = sum(spots[(k + 1) % len(spots)][0] < spots[k][0] for k in range(len(spots)))
    if descents != 1:
        order = [n for _, n in sorted(spots)]
        start = order.index(spots[0][1])
        order = order[start:] + order[:start]
        problems.append(Problem(
            f"{src}: places must be listed clockwise round the block (seen from above), once "
            f"round: got {', '.join(n for _, n in spots)}; clockwise from {spots[0][1]} the "
            f"outline meets {', '.join(order)}"))


def _check_clearances(world: World, problems: list[Problem], layout: Layout,
                      loop: list[Point], turn_at: dict[int, str]) -> None:
    src = world.source
    letters = {p.at: p.name for p in world.places if p.kind == "corner"}
    n = len(loop)
    for i, p in enumerate(world.places):
        if p.kind != "office" or p.name not in layout.door_gaps:
            continue
        gap = layout.door_gaps[p.name]
        pos = _position_mm(loop, _mid(*gap))
        if pos is None:
            continue
        k = pos[1]
        start = k
        while start not in turn_at:
            start = (start - 1) % n
        end = (k + 1) % n
        while end not in turn_at:
            end = (end + 1) % n
        clear = []
        for t in (loop[start], loop[end]):
            d = min(math.dist(t, gap[0]), math.dist(t, gap[1]))
            name = next((f"corner {letter}" for at, letter in letters.items()
                         if math.dist(at, t) <= JOIN_TOL_MM), f"the turn at {fmt_point(t)}")
            clear.append((d, name))
        d, name = min(clear)
        layout.door_clearances_mm[p.name] = d
        need = world.min_door_clearance_mm
        if d < need - 1e-6:
            problems.append(Problem(
                f"{src}: {_place_field(i, p)} door: its nearer edge is {d:.1f} mm from {name} "
                f"at the end of its block face; a door must start at least {need:g} mm from "
                f"both ends of its face: move door.centre {need - d:.1f} mm further from "
                f"{name} (and the gap with it)", p.at))


def _check_floors(world: World, problems: list[Problem], layout: Layout,
                  loop: list[Point]) -> None:
    src = world.source
    block = layout.outline
    for i, p in enumerate(world.places):
        if p.floor is None or p.name not in layout.door_gaps:
            continue
        outside = None
        for j, (a, b) in enumerate(polygon_edges(p.floor)):
            steps = max(1, math.ceil(math.dist(a, b) / _FLOOR_STEP_MM))
            for s in range(steps + 1):
                q = (a[0] + (b[0] - a[0]) * s / steps, a[1] + (b[1] - a[1]) * s / steps)
                if not point_in_polygon(q, block) and dist_to_polygon_edge_mm(q, block) > \
                        JOIN_TOL_MM:
                    outside = (j, q)
                    break
            if outside is not None:
                break
        if outside is not None:
            j, q = outside
            k = (j + 1) % len(p.floor)
            problems.append(Problem(
                f"{src}: {_place_field(i, p)} floor leaves the block: its edge from floor[{j}] "
                f"to floor[{k}] is outside at {fmt_point(q)} (the block's outline runs "
                f"{', '.join(fmt_point(t) for t in block)}); an office floor lies inside the "
                "block: move its points onto or inside the outline", q))
            continue
        gap = layout.door_gaps[p.name]
        pos = _position_mm(loop, _mid(*gap))
        if pos is None:                 # a door off the outline: reported by the order rule
            continue
        a, b = polygon_edges(tuple(loop))[pos[1]]
        u = _unit(a, b)
        inward = (u[1], -u[0])       # walking clockwise, the block is on the right
        g = _unit(*gap)
        probes = []
        for along in (2.0, math.dist(*gap) / 2, math.dist(*gap) - 2.0):
            q = (gap[0][0] + g[0] * along + inward[0] * 2.0,
                 gap[0][1] + g[1] * along + inward[1] * 2.0)
            probes.append(q)
        missing = [q for q in probes if not point_in_polygon(q, p.floor)]
        if missing:
            problems.append(Problem(
                f"{src}: {_place_field(i, p)} floor is not behind its door: just inside the "
                f"doorway ({fmt_point(missing[0])}) is off the floor; the floor must reach the "
                f"door's gap ({fmt_point(gap[0])} to {fmt_point(gap[1])}) from inside the "
                "block", missing[0]))


# ---- all rules ---------------------------------------------------------------------------------
def find_problems(world: World) -> tuple[list[Problem], Layout]:
    """Every broken rule of ``world`` (see the module docstring), and the derived layout.

    Example:
        >>> from bard_lab.world import World
        >>> problems, layout = find_problems(World.load("bard"))
        >>> problems, round(layout.corridor_mm)
        ([], 130)
    """
    problems: list[Problem] = []
    layout = Layout()
    names = [p.name for p in world.places]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        problems.append(Problem(f"{world.source}: places: duplicate place name(s) {dupes}: "
                                "give every office a different number and every corner a "
                                "different letter"))
    _check_doors(world, problems, layout)
    if problems or not world.places:
        if problems:
            layout.door_gaps.clear()
        return problems, layout
    _check_block(world, problems, layout)
    return problems, layout


def summary(world: World, layout: Layout) -> str:
    """One line about a world that passes: places, offices, corners, doors, corridor.

    Example:
        >>> from bard_lab.world import World
        >>> w = World.load("lshape")
        >>> for part in summary(w, find_problems(w)[1]).split("; "):
        ...     print(part)
        10 places: 4 offices, 6 corners (1 inside)
        doors 85 mm
        nearest door to a corner 100 mm (rule: 100)
        corridor 130 mm
    """
    offices = [p for p in world.places if p.kind == "office"]
    if not world.places:
        walls = f"{len(world.walls)} wall{'s' if len(world.walls) != 1 else ''}"
        return f"{walls}, no places (no block: only the walls are checked)"
    inside = layout.turn_kinds.count("inside")
    widths = sorted({round(p.door.width_mm, 1) for p in offices if p.door is not None})
    doors = "-".join(f"{w:g}" for w in dict.fromkeys((widths[0], widths[-1]))) if widths \
        else ""
    parts = [f"{len(world.places)} places: {len(offices)} offices, "
             f"{len(world.places) - len(offices)} corners ({inside} inside)"]
    if doors:
        parts.append(f"doors {doors} mm")
    if layout.door_clearances_mm:
        nearest = min(layout.door_clearances_mm.values())
        rule = world.min_door_clearance_mm
        note = f"rule: {rule:g}" if rule == DOOR_CLEARANCE_MM else (
            f"rule: {rule:g}, set by min_door_clearance_mm; the kit's is {DOOR_CLEARANCE_MM:g}")
        parts.append(f"nearest door to a corner {nearest:.0f} mm ({note})")
    if layout.corridor_mm is not None:
        parts.append(f"corridor {layout.corridor_mm:.0f} mm")
    return "; ".join(parts)
