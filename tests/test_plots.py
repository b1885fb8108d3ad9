"""The plot helpers draw what they are given (checked on the matplotlib artists)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from bard_lab import detect  # noqa: E402
from bard_lab.plots import (  # noqa: E402
    plot_calibration,
    plot_openings,
    plot_proximity,
    plot_sweep,
    plot_trace,
    plot_world,
    truth_spans,
)
from bard_lab.traces import Trace  # noqa: E402

READINGS = [400, 410, 395, 40, 0, 5, 380, 390, 20]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _line(ax, label):
    return next(ln for ln in ax.get_lines() if ln.get_label() == label)


def _on_line(p, wall) -> bool:
    (x0, y0), (x1, y1) = wall
    cross = (p[0] - x0) * (y1 - y0) - (p[1] - y0) * (x1 - x0)
    return abs(cross) / np.hypot(x1 - x0, y1 - y0) < 1e-6


def test_openings_shows_drop_threshold_detections_and_truth() -> None:
    top, bottom = plot_openings(READINGS, threshold=100, truth=[3, 8],
                                truth_spans=[(3, 5, "door:101")])
    drop = _line(bottom, "drop (previous - current)").get_ydata()
    assert np.isnan(drop[0])
    assert drop[1:].tolist() == [-10, 15, 355, 40, -5, -375, -10, 370]
    thr = _line(bottom, "threshold 100")
    assert list(thr.get_ydata()) == [100, 100]
    det = _line(top, "detected (2)")
    assert det.get_xdata().tolist() == [3, 8] and det.get_ydata().tolist() == [40, 20]
    truth_lines = [ln for ln in top.get_lines() if ln.get_linestyle() == "--"]
    assert sorted(ln.get_xdata()[0] for ln in truth_lines) == [3, 8]
    assert len(top.patches) == 1  # the shaded span of door:101
    assert bottom.get_xlabel() == "sample"


def test_openings_uses_given_detections_times_and_rearm() -> None:
    t = np.arange(len(READINGS)) * 0.1
    top, _ = plot_openings(READINGS, 50, t_s=t, detected=[6], rearm=300)
    det = _line(top, "detected (1)")
    assert det.get_xdata().tolist() == pytest.approx([0.6])
    assert list(_line(top, "re-arm 300").get_ydata()) == [300, 300]
    with pytest.raises(ValueError, match="9 readings"):
        plot_openings(READINGS, 50, t_s=t[:3])
    with pytest.raises(ValueError, match="1-D"):
        plot_openings(np.zeros((3, 2)), 50)


def test_proximity_one_line_per_sensor() -> None:
    prox = np.arange(40).reshape(5, 8)
    ax = plot_proximity(np.arange(5) * 0.05, prox, sensors=[0, 5])
    assert [ln.get_label() for ln in ax.get_lines()] == ["0: left 90", "5: right 90"]
    assert ax.get_lines()[1].get_ydata().tolist() == prox[:, 5].tolist()
    assert len(plot_proximity(np.arange(5), prox).get_lines()) == 8
    with pytest.raises(ValueError, match=r"\(n, 8\)"):
        plot_proximity(np.arange(5), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="sensor index 9"):
        plot_proximity(np.arange(5), prox, sensors=[9])


def test_truth_spans() -> None:
    labels = ["wall", "door:101", "door:101", "wall", "corner:A", "corner:A", "none", "corner:A"]
    assert truth_spans(labels) == [(1, 2, "door:101"), (4, 5, "corner:A"), (7, 7, "corner:A")]


def test_world_walls_doors_trajectory_markers() -> None:
    world = pytest.importorskip("bard_lab.sim.world").World.load("bard")
    xs, ys = np.array([600.0, 700, 800]), np.array([680.0, 680, 680])
    ax = plot_world(world, xs, ys, markers=[(700, 680), (800, 680, "101")])
    black = [ln for ln in ax.get_lines() if ln.get_color() == "black"]
    assert len(black) == len(world.walls)
    doors = [ln for ln in ax.get_lines() if ln.get_color() == "tab:cyan"]
    assert len(doors) == len(world.offices)
    for line, place in zip(doors, [p for p in world.places if p.door], strict=True):
        x, y = line.get_xdata(), line.get_ydata()
        assert np.hypot(x[1] - x[0], y[1] - y[0]) == pytest.approx(place.door.width_mm)
        assert ((x[0] + x[1]) / 2, (y[0] + y[1]) / 2) == pytest.approx(place.door.centre)
        # along its wall: both ends of the drawn door lie on the line of one wall
        assert any(_on_line((x[0], y[0]), w) and _on_line((x[1], y[1]), w) for w in world.walls)
    assert _line(ax, "trajectory").get_xdata().tolist() == xs.tolist()
    texts = [t.get_text() for t in ax.texts]
    assert "1" in texts and "101" in texts and "A" in texts
    with pytest.raises(ValueError, match="differ in length"):
        plot_world(world, xs, ys[:2])


def test_world_marker_label_names_the_markers_once_in_the_legend() -> None:
    world = pytest.importorskip("bard_lab.sim.world").World.load("bard")
    ax = plot_world(world, markers=[(700, 680), (800, 680)], marker_label="delivery")
    assert ax.get_legend_handles_labels()[1] == ["delivery"]  # no trajectory: markers only
    assert ax.get_legend() is not None
    unnamed = plot_world(world, markers=[(700, 680)])
    assert unnamed.get_legend() is None and unnamed.get_legend_handles_labels()[1] == []


def test_trace_figure_and_sweep_and_calibration() -> None:
    rows = []
    labels = ["wall"] * 3 + ["door:101"] * 3 + ["wall"] * 3
    for i, r in enumerate(READINGS):
        rows.append({"t_s": i * 0.05, **{f"prox{k}": (r if k == 5 else 0) for k in range(8)},
                     "count_left": 100 * i, "count_right": 100 * i, "cmd_left": 5,
                     "cmd_right": 5, "x_mm": 8.0 * i, "y_mm": 0.0, "heading_deg": 0.0,
                     "beside_left": "none", "beside_right": labels[i], "office": -1,
                     "contact": 0})
    trace = Trace.from_rows({"robot": "simulated", "world": "bard"}, rows)
    fig = plot_trace(trace, "right", 100)
    assert len(fig.axes) == 3
    assert _line(fig.axes[1], "detected (2)").get_xdata().tolist() == pytest.approx([0.15, 0.4])
    run = trace.labelled_run("right")
    sweep = detect.sweep_thresholds([run], [10, 100, 300], 5)
    ax = plot_sweep(sweep)
    assert _line(ax, "F1").get_ydata().tolist() == [r.f1 for r in sweep]


def test_an_undefined_sweep_score_is_a_gap_named_in_the_legend() -> None:
    run = detect.LabelledRun([300, 290, 300, 100, 300], [0.0, 5.0, 10.0, 15.0, 20.0], [3])
    sweep = detect.sweep_thresholds([run], [5, 100, 300, 400], 3)  # nothing detected >= 300
    ax = plot_sweep(sweep)
    line = _line(ax, "precision (– at 300..400: nothing detected)")
    y = line.get_ydata()
    assert y[:2].tolist() == [0.5, 1.0] and np.isnan(y[2:]).all()  # a gap, not 1.0
    assert _line(ax, "recall").get_ydata().tolist() == [1.0, 1.0, 0.0, 0.0]
    cal = plot_calibration([5, 10, 20], np.array([[900, 880], [600, 610], [200, 190]]),
                           sensors=[2, 3])
    assert [ln.get_label() for ln in cal.get_lines()] == ["2: front-left", "3: front-right"]
    with pytest.raises(ValueError, match="2 sensor indices"):
        plot_calibration([5, 10], np.zeros((2, 3)), sensors=[1, 2])


def test_the_robot_is_a_purple_disc_to_scale_with_its_label_beside_it() -> None:
    from matplotlib.patches import Circle

    from bard_lab import khepera

    world = pytest.importorskip("bard_lab.sim.world").World.load("bard")
    ax = plot_world(world, robot=(450, 697, 0), title="from above")
    discs = [p for p in ax.patches if isinstance(p, Circle)]
    assert len(discs) == 1 and discs[0].get_radius() == khepera.RADIUS_MM
    assert discs[0].center == (450, 697)
    assert matplotlib.colors.same_color(discs[0].get_facecolor()[:3], "tab:purple")
    assert "robot" in ax.get_legend_handles_labels()[1]
    heading = [ln for ln in ax.get_lines() if ln.get_color() == "white"]
    assert heading[0].get_xdata().tolist() == [450, 450 + khepera.RADIUS_MM]  # facing east
    # the label is whole: below the disc, not inside it where its edge would cut it
    fig = ax.figure
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    label = next(t for t in ax.texts if t.get_text() == "robot")
    box = label.get_window_extent(renderer)
    disc = discs[0].get_window_extent(renderer)
    assert box.y1 <= disc.y0 + 1 and fig.bbox.contains(box.x0, box.y0)
    assert fig.bbox.contains(box.x1, box.y1)
    with pytest.raises(ValueError, match="robot must be"):
        plot_world(world, robot=(1, 2, 3, 4))


def test_a_long_marker_text_is_written_beside_its_circle() -> None:
    world = pytest.importorskip("bard_lab.sim.world").World.load("bard")
    ax = plot_world(world, markers=[(700, 680, "12"), (800, 680, "start here")])
    short = next(t for t in ax.texts if t.get_text() == "12")
    long = next(t for t in ax.texts if t.get_text() == "start here")
    assert short.get_color() == "white"  # fits inside the circle
    assert long.get_color() != "white" and long.get_position() != (800, 680)
