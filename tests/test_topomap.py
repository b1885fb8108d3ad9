"""Topological map tests: the ring, "Me", paths, distances, text and picture."""

from dataclasses import dataclass

import pytest

from bard_lab.topomap import Node, Topomap, ring_distance

BARD = ["101", "A", "102", "B", "103", "C", "104", "D"]
R4 = [101, 102, 103, 104]


@pytest.mark.parametrize(
    "here, dest, expected",
    [
        (103, 102, (3, 1)),  # the paper's example
        (103, 103, (0, 0)),
        (101, 102, (1, 3)),
        (101, 104, (3, 1)),  # wrap-around
        (104, 101, (1, 3)),
        (101, 103, (2, 2)),  # straight across
    ],
)
def test_ring_distance(here, dest, expected):
    assert ring_distance(here, dest, R4) == expected


def test_ring_distance_other_rings():
    assert ring_distance(5, 5, [5]) == (0, 0)
    assert ring_distance(1, 2, [1, 2]) == (1, 1)
    assert ring_distance(3, 7, [7, 1, 3]) == (1, 2)  # clockwise order need not be sorted


@pytest.mark.parametrize(
    "here, dest, ring, message",
    [
        (105, 101, R4, "here 105 is not on the ring"),
        (101, 99, R4, "dest 99 is not on the ring"),
        (101, 101, [], "ring is empty"),
        (101, 102, [101, 102, 101], "repeats"),
    ],
)
def test_ring_distance_bad_input(here, dest, ring, message):
    with pytest.raises(ValueError, match=message):
        ring_distance(here, dest, ring)


def test_figure4_links():
    m = Topomap(BARD, me=103)
    assert m.me.name == "103" and m.me.kind == "office" and m.me.office == 103
    assert [m.next("cw").name, m.next("cw", m.next("cw")).name] == ["C", "104"]
    assert [m.next("ccw").name, m.next("ccw", "B").name] == ["B", "102"]
    assert m.next("cw", "D").name == "101" and m.next("ccw", 101).name == "D"  # wrap-around
    assert m.node("A").kind == "corner" and m.node("A").office is None
    assert m.ring == R4
    for node in m.nodes:
        assert node.cw.ccw is node and node.ccw.cw is node


def test_advance_and_place_me():
    m = Topomap(BARD)
    assert m.me.name == "101"  # default: the first office
    assert [m.advance("ccw").name for _ in range(3)] == ["D", "104", "C"]
    assert m.advance("cw").name == "104"
    m.place_me("B")
    assert m.me.name == "B"
    with pytest.raises(ValueError, match="not at an office"):
        m.distance(101)
    assert m.distance(101, here=103) == (2, 2)


def test_path_lists_nodes_passed():
    m = Topomap(BARD, me=101)
    assert [n.name for n in m.path(103, "cw")] == ["A", "102", "B", "103"]
    assert [n.name for n in m.path(103, "ccw")] == ["D", "104", "C", "103"]
    assert m.path(101, "cw") == []


def test_distance_from_me():
    m = Topomap(BARD, me=103)
    assert m.distance(102) == (3, 1)
    assert m.distance(103) == (0, 0)


def test_built_from_places_like_the_world():
    @dataclass
    class Place:  # the shape of bard_lab.sim.Place
        kind: str
        name: str
        office: int | None = None

    places = [Place("office", "201", 201), Place("corner", "X"), Place("office", "202", 202),
              Place("corner", "Y")]
    m = Topomap(places, me="202")
    assert m.ring == [201, 202] and m.next("cw").name == "Y" and m.next("ccw").kind == "corner"

    class FakeWorld:
        pass

    world = FakeWorld()
    world.places = places
    assert Topomap.from_world(world).names == ["201", "X", "202", "Y"]
    assert Topomap([301, ("K", "corner"), 302]).names == ["301", "K", "302"]


def test_built_from_real_world():
    world_module = pytest.importorskip("bard_lab.sim.world")
    world = world_module.World.load("bard")
    m = Topomap.from_world(world)
    assert m.names == BARD
    assert m.ring == world.offices
    assert not any(n.inside for n in m.nodes)
    lshape = Topomap.from_world(world_module.World.load("lshape"))
    assert [n.name for n in lshape.nodes if n.inside] == ["B"]


@pytest.mark.parametrize(
    "places, message",
    [
        ([], "at least one place"),
        (["A", "B"], "at least one office"),
        (["101", "A", "101"], "repeated"),
        ([("101", "room")], "kind 'room'"),
        ([("Z", "office")], "needs a number"),
        ([None], "cannot make a place"),
    ],
)
def test_bad_maps(places, message):
    with pytest.raises(ValueError, match=message):
        Topomap(places)


def test_bad_lookups():
    m = Topomap(BARD)
    with pytest.raises(ValueError, match="no place 'E'"):
        m.node("E")
    with pytest.raises(ValueError, match="heading"):
        m.next("left")
    with pytest.raises(ValueError, match="heading"):
        m.path(103, "up")


def test_text_form():
    m = Topomap(BARD, me="103")
    assert m.text() == (
        "Me: office 103\n"
        "clockwise: 101 -> A -> 102 -> B -> [103] -> C -> 104 -> D -> (back to 101)"
    )
    assert str(m) == m.text()
    assert "me='103'" in repr(m)
    assert str(Node("A", "corner")) == "corner A"


def test_plot_marks_me():
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    m = Topomap(BARD, me="C")
    ax = m.plot()
    labels = [t.get_text() for t in ax.texts if t.get_text()]
    assert sorted(labels) == sorted(BARD + ["Me"])
    me = next(t for t in ax.texts if t.get_text() == "Me")
    x, y = me.xy  # the arrow points at C, lower left of the ring
    assert x < 0 and y < 0
    import matplotlib.pyplot as plt

    plt.close(ax.figure)
