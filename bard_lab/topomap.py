"""BARD's topological map: a ring of places and "Me", the robot's current place.

As in Figure 4 of McClarigan & Harlan, BARD (2000), the office suite is a circular, doubly
linked list of nodes, each with a name and a type (office or corner). "Me" points at the node
the robot is at. Following the clockwise links from office 103 on the default world gives
corner C, then office 104; following the counter-clockwise links gives corner B, then 102.

The map knows nothing of robots or of the planner: build it from a World
(``Topomap.from_world``) or from a plain list of places (``Topomap(["101", "A", "102", ...])``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from numbers import Integral
from typing import Any

HEADINGS = ("cw", "ccw")
KINDS = ("office", "corner")


def ring_distance(here: int, dest: int, ring: Sequence[int]) -> tuple[int, int]:
    """Steps from office ``here`` to office ``dest``, going clockwise and counter-clockwise.

    ``ring`` holds the office numbers in clockwise order. The office next door is 1 step away;
    both counts are 0 when ``dest == here``.

    Example:
        >>> ring_distance(103, 102, [101, 102, 103, 104])
        (3, 1)
    """
    ring = list(ring)
    if not ring:
        raise ValueError("ring is empty: it needs at least one office")
    if len(set(ring)) != len(ring):
        raise ValueError(f"ring {ring} repeats an office: each office must appear once")
    for name, office in (("here", here), ("dest", dest)):
        if isinstance(office, bool) or office not in ring:
            raise ValueError(f"{name} {office!r} is not on the ring {ring}")
    n, i, j = len(ring), ring.index(here), ring.index(dest)
    return (j - i) % n, (i - j) % n


def build_ring(places_seen: Sequence[int | str], heading: str) -> list[int]:
    """The ring (office numbers in clockwise order, starting at "Me") from one lap's count.

    The robot leaves its own office going ``heading`` ("cw" or "ccw"), goes once round the
    block and stops at its office again, noting each place it passes: an office number for
    a door, the string ``"corner"`` for a corner. ``places_seen`` is that list, in the order
    passed; its last item is the robot's own office, where "Me" is. The ring starts there and
    lists the other offices clockwise: in the order seen on a clockwise lap, in the reverse
    order on a counter-clockwise one. Corners are not offices: they are left out.

    ValueError, naming the problem, for an empty lap, a heading other than "cw"/"ccw", an
    item that is neither an int office number nor "corner", a lap that does not end at an
    office, or an office counted twice.

    Example:
        >>> build_ring(["corner", 102, "corner", 103, 104, "corner", 101], "cw")
        [101, 102, 103, 104]
        >>> build_ring([102, "corner", 101, 104, "corner", 103], "ccw")
        [103, 104, 101, 102]
    """
    _check_heading(heading)
    seen = list(places_seen)
    if not seen:
        raise ValueError("places_seen is empty: a lap ends at the robot's own office")
    offices = []
    for k, place in enumerate(seen):
        if isinstance(place, Integral) and not isinstance(place, bool):
            offices.append(int(place))
        elif not (isinstance(place, str) and place == "corner"):
            raise ValueError(f"places_seen[{k}] = {place!r}: each place is an int office "
                             f"number or 'corner'")
    last = seen[-1]
    if isinstance(last, str):
        raise ValueError(f"the lap ends at {last!r}: it must end at the robot's own office")
    twice = sorted({o for o in offices if offices.count(o) > 1})
    if twice:
        raise ValueError(f"office(s) {twice} counted twice: one lap passes each office once")
    me, others = offices[-1], offices[:-1]
    return [me, *(others if heading == "cw" else reversed(others))]


@dataclass(eq=False)
class Node:
    """One place on the ring: ``name`` ("101", "A"), ``kind`` ("office" | "corner"),
    ``office`` number (int, offices only), ``inside`` (a concave corner, met as a wall ahead)
    and links to the neighbours each way."""

    name: str
    kind: str
    office: int | None = None
    inside: bool = False
    cw: Node | None = field(default=None, repr=False)
    ccw: Node | None = field(default=None, repr=False)

    def next(self, heading: str) -> Node:
        """The neighbouring node in direction ``heading`` ("cw" or "ccw")."""
        _check_heading(heading)
        return self.cw if heading == "cw" else self.ccw

    def __str__(self) -> str:
        return f"{self.kind} {self.name}"


def _check_heading(heading: str) -> None:
    if heading not in HEADINGS:
        raise ValueError(f"heading must be 'cw' or 'ccw', got {heading!r}")


def _make_node(place: Any) -> Node:
    """A Node from a World Place, a (name, kind) pair, an office number or a name string."""
    if isinstance(place, Node):
        return Node(place.name, place.kind, place.office, place.inside)
    if hasattr(place, "kind") and hasattr(place, "name"):
        name, kind, office = str(place.name), place.kind, getattr(place, "office", None)
    elif isinstance(place, tuple) and len(place) == 2:
        name, kind, office = str(place[0]), place[1], None
    elif isinstance(place, Integral) and not isinstance(place, bool):
        name, kind, office = str(place), "office", int(place)
    elif isinstance(place, str) and place:
        name, kind, office = place, ("office" if place.isdigit() else "corner"), None
    else:
        raise ValueError(f"cannot make a place from {place!r}: give a name, number or Place")
    if kind not in KINDS:
        raise ValueError(f"place {name!r} has kind {kind!r}; expected 'office' or 'corner'")
    if kind == "office" and office is None:
        if not name.isdigit():
            raise ValueError(f"office {name!r} needs a number as its name")
        office = int(name)
    inside = bool(getattr(place, "inside", False)) and kind == "corner"
    return Node(name, kind, int(office) if kind == "office" else None, inside)


class Topomap:
    """The ring of places in clockwise order, with "Me" at one of them.

    Example:
        >>> m = Topomap(["101", "A", "102", "B", "103", "C", "104", "D"], me="103")
        >>> m.next("cw").name, m.next("ccw").name
        ('C', 'B')
        >>> m.distance(102)
        (3, 1)
        >>> m.advance("cw").name
        'C'
    """

    def __init__(self, places: Iterable[Any], me: str | int | None = None) -> None:
        self.nodes = [_make_node(p) for p in places]
        if not self.nodes:
            raise ValueError("a map needs at least one place")
        names = [n.name for n in self.nodes]
        repeated = sorted({x for x in names if names.count(x) > 1})
        if repeated:
            raise ValueError(f"places repeated on the ring: {repeated}")
        if not self.ring:
            raise ValueError("a map needs at least one office")
        for node, after in zip(self.nodes, self.nodes[1:] + self.nodes[:1], strict=True):
            node.cw, after.ccw = after, node
        self.me = self.node(self.ring[0] if me is None else me)

    @classmethod
    def from_world(cls, world: Any, me: str | int | None = None) -> Topomap:
        """The map of a ``bard_lab.sim.World`` (its ``places`` are in clockwise order);
        corners the world calls "inside" (``world.corner_kind``) are marked ``inside``."""
        topomap = cls(world.places, me=me)
        kind_of = getattr(world, "corner_kind", None)
        for node in topomap.nodes:
            if node.kind == "corner" and kind_of is not None:
                node.inside = kind_of(node.name) == "inside"
        return topomap

    @property
    def ring(self) -> list[int]:
        """The office numbers in clockwise order (the planner's ``ring``)."""
        return [n.office for n in self.nodes if n.kind == "office"]

    def node(self, place: str | int | Node) -> Node:
        """The node called ``place`` (a name such as "A", or an office number)."""
        name = place.name if isinstance(place, Node) else str(place)
        for node in self.nodes:
            if node.name == name:
                return node
        raise ValueError(f"no place {place!r} on this map; places are {self.names}")

    @property
    def names(self) -> list[str]:
        return [n.name for n in self.nodes]

    def place_me(self, place: str | int) -> Node:
        """Put "Me" at ``place`` and return that node."""
        self.me = self.node(place)
        return self.me

    def next(self, heading: str, node: str | int | Node | None = None) -> Node:
        """The node after ``node`` (default "Me") going ``heading``."""
        return (self.me if node is None else self.node(node)).next(heading)

    def advance(self, heading: str) -> Node:
        """Move "Me" one node in direction ``heading`` (a place was passed); return it."""
        self.me = self.me.next(heading)
        return self.me

    def path(self, dest: str | int, heading: str) -> list[Node]:
        """The nodes met going ``heading`` from "Me" up to and including ``dest``
        (empty when "Me" is already at ``dest``)."""
        _check_heading(heading)
        target, node, nodes = self.node(dest), self.me, []
        while node is not target:
            node = node.next(heading)
            nodes.append(node)
        return nodes

    def distance(self, dest: int, here: int | None = None) -> tuple[int, int]:
        """Office steps (cw, ccw) from ``here`` (default: the office "Me" is at) to ``dest``."""
        if here is None:
            if self.me.kind != "office":
                raise ValueError(f"Me is at {self.me}, not at an office: give `here`")
            here = self.me.office
        return ring_distance(here, dest, self.ring)

    def text(self) -> str:
        """A readable text form: the ring clockwise, with Me marked by brackets."""
        parts = [f"[{n.name}]" if n is self.me else n.name for n in self.nodes]
        return (
            f"Me: {self.me}\n"
            f"clockwise: {' -> '.join(parts)} -> (back to {self.nodes[0].name})"
        )

    def __str__(self) -> str:
        return self.text()

    def __repr__(self) -> str:
        return f"Topomap({self.names!r}, me={self.me.name!r})"

    def plot(self, ax: Any = None) -> Any:
        """Draw the ring (offices as squares, corners as circles) with "Me" in the centre
        pointing at its node, clockwise from the top. Returns the matplotlib Axes."""
        import math

        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(4.5, 4.5))
        n = len(self.nodes)
        xy = [
            (math.sin(2 * math.pi * k / n), math.cos(2 * math.pi * k / n)) for k in range(n)
        ]
        for k, node in enumerate(self.nodes):
            (x, y), (x1, y1) = xy[k], xy[(k + 1) % n]
            ax.annotate(
                "", xy=(x + 0.85 * (x1 - x), y + 0.85 * (y1 - y)),
                xytext=(x + 0.15 * (x1 - x), y + 0.15 * (y1 - y)),
                arrowprops={"arrowstyle": "<->", "color": "0.5"},
            )
            office = node.kind == "office"
            ax.plot(x, y, "s" if office else "o", ms=26 if office else 20,
                    color="tab:blue" if office else "tab:orange", alpha=0.3)
            ax.text(x, y, node.name, ha="center", va="center", fontsize=10)
        mx, my = xy[self.nodes.index(self.me)]
        ax.annotate("Me", xy=(0.8 * mx, 0.8 * my), xytext=(0, 0), ha="center", va="center",
                    fontsize=12, fontweight="bold", arrowprops={"arrowstyle": "->", "lw": 2})
        ax.set_xlim(-1.4, 1.4)
        ax.set_ylim(-1.4, 1.4)
        ax.set_aspect("equal")
        ax.axis("off")
        ax.set_title("BARD's map (clockwise from the top)")
        return ax
