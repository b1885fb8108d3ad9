"""IR model: monotone, saturating, sensor order, calibration figures, noise, refresh, ambient."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bard_lab import khepera
from bard_lab.commands import calibrate
from bard_lab.sim import SimRobot, World
from bard_lab.sim.ir import CALIBRATION_PATH, IRCalibration, IRModel

WALL = World(walls=[((0.0, -2000.0), (0.0, 2000.0))], name="one long wall")


def reading_facing(ir: IRModel, gap_mm: float, bearing_deg: float) -> list[int]:
    """Readings with the wall's nearest point ``bearing_deg`` clockwise from the heading."""
    # the wall is the line x = 0 and the robot is at x > 0: the wall lies at world angle 180
    heading = math.radians(180.0 + bearing_deg)
    return ir.proximity(khepera.RADIUS_MM + gap_mm, 0.0, heading)


@pytest.fixture(scope="module")
def quiet_ir() -> IRModel:
    return IRModel(WALL, np.random.default_rng(0), noise=False)


@pytest.fixture(scope="module")
def table() -> dict:
    return json.loads(CALIBRATION_PATH.read_text())


def peak_bearing(table: dict, sensor: int) -> float:
    return table["table"]["sensors"][sensor]["peak_bearing_deg"]


def test_monotone_in_distance_and_saturating(quiet_ir, table):
    for sensor in range(khepera.SENSOR_COUNT):
        bearing = peak_bearing(table, sensor)
        values = [reading_facing(quiet_ir, g, bearing)[sensor] for g in np.arange(1.0, 80.0, 1.0)]
        assert all(a >= b for a, b in zip(values, values[1:], strict=False)), sensor
        assert values[0] == khepera.SENSOR_MAX        # saturates against the wall
        assert values[-1] == 0                        # a few centimetres of range only
        assert max(values) <= khepera.SENSOR_MAX


def test_range_is_a_few_centimetres(quiet_ir, table):
    assert 30.0 <= quiet_ir.range_mm <= 60.0
    gap = table["model"]["range_mm"] + 15.0
    for sensor in range(khepera.SENSOR_COUNT):
        assert reading_facing(quiet_ir, gap, peak_bearing(table, sensor))[sensor] < 20


@pytest.mark.parametrize(
    ("bearing_deg", "strong", "weak"),
    [
        (270.0, (0,), (3, 4, 5, 6)),        # wall on the left
        (90.0, (5,), (0, 1, 2, 7)),         # wall on the right
        (0.0, (2, 3), (0, 5, 6, 7)),        # wall ahead
        (180.0, (6, 7), (1, 2, 3, 4)),      # wall behind
        (315.0, (1,), (4, 5, 6)),           # front-left
        (45.0, (4,), (0, 1, 7)),            # front-right
    ],
)
def test_sensor_order_is_k_team(quiet_ir, bearing_deg, strong, weak):
    values = reading_facing(quiet_ir, 15.0, bearing_deg)
    for s in strong:
        assert values[s] > 200, (values, s)
    for w in weak:
        assert values[w] < 50, (values, w)


def test_model_reproduces_the_shipped_table_of_real_readings(quiet_ir, table):
    """The derived table (smoothed real readings on each sensor's peak bearing) against the
    model with noise off: the per-sensor mean absolute error stays small."""
    gaps = table["table"]["gaps_mm"]
    for row in table["table"]["sensors"]:
        i, bearing = row["sensor"], row["peak_bearing_deg"]
        step = 4.0
        model = [np.mean([reading_facing(quiet_ir, g, bearing + k * step)[i] for k in (-1, 0, 1)])
                 for g in gaps]
        mae = np.mean(np.abs(np.array(model) - np.array(row["readings"])))
        assert mae < 30.0, (i, mae, model, row["readings"])   # measured: 11-24 counts


def test_calibration_figures_are_recorded(table):
    fit = table["fit"]
    maes = fit["mae_counts_noise_off"]
    assert len(maes) == khepera.SENSOR_COUNT
    assert all(0.0 < e < 20.0 for e in maes)
    assert fit["mae_counts_mean"] == pytest.approx(np.mean(maes), abs=0.01)
    assert "khepera-wall.sample" in table["source"]
    cal = IRCalibration.load()
    assert len(cal.gain) == len(cal.d50_mm) == len(cal.beam_offset_deg) == khepera.SENSOR_COUNT
    assert cal.noise_sd_counts == pytest.approx(fit["noise_sd_far_counts"])


def test_shipped_model_matches_the_fit_predictor(quiet_ir, table):
    """SimRobot's ray caster and the fitting script's infinite-wall formula agree."""
    cal = IRCalibration.load()
    spread = table["fit"]["fan_spread_deg"]
    gaps = np.array([8.0, 16.0, 24.0, 32.0])
    for i in range(khepera.SENSOR_COUNT):
        bearing = peak_bearing(table, i)
        params = np.array([cal.gain[i], cal.d50_mm[i], cal.width_mm[i], cal.beam_offset_deg[i]])
        fitted = calibrate.predict(i, params, spread, gaps, np.full_like(gaps, bearing))
        cast = [reading_facing(quiet_ir, g, bearing)[i] for g in gaps]
        assert np.allclose(cast, fitted, atol=1.0), (i, cast, fitted)


def test_sensors_differ_from_each_other(quiet_ir):
    # the real robot's left and right side sensors respond differently to the same wall
    left = reading_facing(quiet_ir, 25.0, 270.0)[0]
    right = reading_facing(quiet_ir, 25.0, 90.0)[5]
    assert abs(left - right) > 50


def test_noise_far_from_walls_matches_the_real_floor():
    ir = IRModel(WALL, np.random.default_rng(5), noise=True)
    far = np.array([ir.proximity(500.0, 0.0, 0.0) for _ in range(2000)])
    assert far.min() == 0
    assert 2.0 < far.mean() < 6.0                    # real robot: mean 3.8 (sd ~10, clipped)
    quiet = IRModel(WALL, np.random.default_rng(5), noise=False)
    assert quiet.proximity(500.0, 0.0, 0.0) == [0] * 8


def test_noise_near_a_wall_varies_the_readings():
    ir = IRModel(WALL, np.random.default_rng(1), noise=True)
    values = np.array([reading_facing(ir, 28.0, 90.0) for _ in range(300)])[:, 5]
    assert values.std() > 5.0
    assert len(set(values.tolist())) > 10


def test_each_noisy_robot_has_its_own_sensor_gains():
    a = IRModel(WALL, np.random.default_rng(1), noise=True)
    b = IRModel(WALL, np.random.default_rng(2), noise=True)
    assert not np.allclose(a._weights, b._weights)


def test_readings_refresh_every_20_ms():
    robot = SimRobot(world="bard", seed=4, start=(101, "cw"), baud=0)
    robot.sleep(0.0405)
    first = robot.proximity()
    robot.sleep(0.010)                               # same 20 ms slot: the same reading
    assert robot.proximity() == first
    robot.sleep(0.010)                               # next slot: a fresh (noisy) reading
    assert robot.proximity() != first


def test_a_reading_costs_its_link_time():
    robot = SimRobot(world="bard", seed=0, start=(101, "cw"), noise=False)
    values = robot.proximity()
    chars = len("N\n") + len("n," + ",".join(map(str, values)) + "\r\n")
    assert robot.time == pytest.approx(khepera.line_time_s(chars, 9600))
    fast = SimRobot(world="bard", seed=0, start=(101, "cw"), noise=False, baud=0)
    fast.proximity()
    assert fast.time == 0.0


def test_reading_reflects_the_pose_when_the_command_arrives():
    # driving straight at a wall: a reading at 9600 baud sees the robot where it was when
    # the N command had arrived (2 characters in), not after its reply
    box = World(walls=[((300.0, -500.0), (300.0, 500.0))], name="wall ahead")
    a = SimRobot(world=box, pose=(200.0, 0.0, 0.0), noise=False)
    a.set_speed(5, 5)
    a.sleep(0.5 - a.time)
    seen = a.proximity()
    b = SimRobot(world=box, pose=(200.0, 0.0, 0.0), noise=False, baud=0)
    b.set_speed(5, 5)
    b.sleep(0.5 + khepera.line_time_s(2, 9600) - khepera.line_time_s(11, 9600))
    assert b.proximity() == seen


def test_ambient_reads_about_500_in_the_dark():
    robot = SimRobot(world="bard", seed=2, start=(101, "cw"))
    for _ in range(20):
        values = robot.ambient()
        assert len(values) == 8 and all(isinstance(v, int) for v in values)
        assert all(470 <= v <= 530 for v in values)
    quiet = SimRobot(world="bard", seed=2, start=(101, "cw"), noise=False)
    assert quiet.ambient() == [khepera.AMBIENT_DARK] * 8


def test_fit_recovers_known_parameters_from_synthetic_readings():
    rng = np.random.default_rng(0)
    gaps = np.repeat(np.arange(5.0, 45.0, 2.0), 90)
    bearings = np.tile(np.arange(0.0, 360.0, 4.0), 20)
    true = np.array([1500.0, 24.0, 3.0, -8.0])
    readings = np.zeros((len(gaps), 8))
    readings[:, 5] = calibrate.predict(5, true, 12.0, gaps, bearings)
    readings[:, 5] += rng.normal(0, 1.0, len(gaps))
    params, mae = calibrate.fit_sensor(5, 12.0, gaps, bearings, readings)
    assert mae < 1.5
    assert params[1] == pytest.approx(24.0, abs=1.0)
    assert params[3] == pytest.approx(-8.0, abs=3.0)


def test_calibrate_command_reports_a_missing_data_file(tmp_path, capsys):
    import argparse

    parser = argparse.ArgumentParser()
    calibrate.configure(parser)
    args = parser.parse_args(["--data", str(tmp_path / "none.csv"), "--dry-run"])
    assert calibrate.run(args) == 2
    assert "no data file" in capsys.readouterr().err
    args = parser.parse_args(["--data", str(tmp_path / "none.csv"), "--spread", "90"])
    assert calibrate.run(args) == 2
    assert "--spread must be in (0, 45]" in capsys.readouterr().err


def test_calibrate_rejects_wrong_columns(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="expected columns"):
        calibrate.load_samples(path)


def test_calibrate_command_end_to_end_on_synthetic_readings(tmp_path, capsys):
    """A CSV made from known parameters: the command fits it, prints per-sensor errors,
    and writes a table the simulator loads, without the samples themselves."""
    import argparse

    cal = IRCalibration.load()
    gaps = np.repeat(np.arange(5.0, 45.0, 2.0), 30)
    bearings = np.tile(np.arange(0.0, 360.0, 12.0), 20)
    cols = [calibrate.predict(i, np.array([cal.gain[i], cal.d50_mm[i], cal.width_mm[i],
                                           cal.beam_offset_deg[i]]), 15.0, gaps, bearings)
            for i in range(8)]
    lines = ["gap_mm,wall_bearing_deg," + ",".join(f"s{i}" for i in range(8))]
    for k in range(len(gaps)):
        lines.append(f"{gaps[k]:g},{bearings[k]:g}," + ",".join(f"{c[k]:.1f}" for c in cols))
    data = tmp_path / "synthetic.csv"
    data.write_text("\n".join(lines) + "\n")
    out = tmp_path / "table.json"
    parser = argparse.ArgumentParser()
    calibrate.configure(parser)
    args = parser.parse_args(["--data", str(data), "--out", str(out), "--spread", "15"])
    assert calibrate.run(args) == 0
    printed = capsys.readouterr().out
    assert "s5 right 90" in printed and f"wrote {out}" in printed
    table = json.loads(out.read_text())
    assert table["fit"]["fan_spread_deg"] == 15.0
    assert all(e < 3.0 for e in table["fit"]["mae_counts_noise_off"])
    fitted = IRCalibration.load(out)
    assert np.allclose(fitted.d50_mm, cal.d50_mm, atol=1.5)
    assert out.stat().st_size < data.stat().st_size / 2     # derived figures, not the data
