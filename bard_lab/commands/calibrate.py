"""``bard-lab calibrate``: fit the simulator's IR model to real Khepera I wall readings.

The data: ``khepera_wall_samples.csv`` in the team's shared data folder (Nolfi, evorobotpy2,
``khepera-wall.sample``): a real Khepera I in front of a straight wall at gaps of 5..43 mm and
every 4 degrees of bearing, eight readings each. The file is not part of the kit; this command
reads it where it is (``--data PATH``), fits the model of ``bard_lab.sim.ir`` sensor by sensor,
prints the mean absolute error per sensor with noise off, and writes the derived figures (fitted
parameters, fit errors, and a small table of smoothed on-axis readings) to the calibration table
the simulator ships (``bard_lab/sim/ir_calibration.json``, or ``--out PATH``).

The model, per sensor ``i`` (see ``bard_lab/sim/ir.py``): a fan of rays round the sensor's beam
direction (its pose angle from ``khepera.SENSOR_POSES`` plus a fitted offset), Gaussian weights;
each ray that meets the wall at ``d`` mm contributes ``1 / (1 + exp((d - d50) / width))``; the
reading is ``gain * sum``, clipped to 0..1023. Fitted per sensor: gain, d50, width, beam offset;
shared: the fan's spread (chosen by the lowest total error).

Example:
    $ bard-lab calibrate --data ../shared/data/khepera_wall_samples.csv
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from .. import khepera
from ..sim.ir import CALIBRATION_PATH

HELP = "fit the simulator's IR model to real Khepera wall readings and write its table"

#: Where the team keeps the real readings (the kit never ships them).
DEFAULT_DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "khepera_wall_samples.csv"
DATA_SOURCE = ("Nolfi, evorobotpy2, khepera-wall.sample (GPL-3.0), as converted to "
               "khepera_wall_samples.csv (0..1023) in the team's shared data folder")
#: The fan of rays per sensor: offsets in units of the spread, and their Gaussian weights.
FAN_STEPS = (-2.0, -1.0, 0.0, 1.0, 2.0)
#: Candidate spreads (degrees between neighbouring rays) tried by the fit.
SPREADS_DEG = (6.0, 9.0, 12.0, 15.0, 18.0)
#: Readings per sensor in the shipped table: smoothed over the peak bearing and its neighbours.
TABLE_GAPS_MM = (5, 9, 13, 17, 21, 25, 29, 33, 37, 41)
#: Relative reading noise in range: the Khepera Simulator's x U(0.90, 1.10) (sd 0.2 / sqrt(12);
#: KHEPERA.md section 3). The real data cannot separate sensor noise from placement error in
#: range; its own figure (an upper bound) goes to the fit report.
NOISE_REL = round(0.2 / math.sqrt(12), 4)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA,
                        help="the real readings (CSV: gap_mm, wall_bearing_deg, s0..s7); "
                             f"default {DEFAULT_DATA}")
    parser.add_argument("--out", type=Path, default=CALIBRATION_PATH,
                        help=f"calibration table to write (default {CALIBRATION_PATH})")
    parser.add_argument("--dry-run", action="store_true",
                        help="fit and print the errors, but write nothing")
    parser.add_argument("--spread", type=float, default=None, metavar="DEG",
                        help="use this fan spread (degrees between rays) instead of choosing "
                             f"the best of {', '.join(f'{v:g}' for v in SPREADS_DEG)}")


def load_samples(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(gap_mm, bearing_deg clockwise, readings (N, 8)) from the CSV; ValueError if malformed."""
    if not path.exists():
        raise FileNotFoundError(f"no data file at {path} (give --data PATH)")
    data = np.genfromtxt(path, delimiter=",", names=True)
    names = ("gap_mm", "wall_bearing_deg", *[f"s{i}" for i in range(khepera.SENSOR_COUNT)])
    if data.dtype.names is None or any(n not in data.dtype.names for n in names):
        raise ValueError(f"{path}: expected columns {', '.join(names)}")
    readings = np.stack([data[f"s{i}"] for i in range(khepera.SENSOR_COUNT)], axis=1)
    if not np.isfinite(readings).all():
        raise ValueError(f"{path}: readings must all be numbers")
    return data["gap_mm"].astype(float), data["wall_bearing_deg"].astype(float), readings


def fan(spread_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Ray offsets (deg) and normalised Gaussian weights for a spread."""
    steps = np.asarray(FAN_STEPS)
    weights = np.exp(-0.5 * steps ** 2)
    return steps * spread_deg, weights / weights.sum()


def predict(sensor: int, params: np.ndarray, spread_deg: float, gap_mm: np.ndarray,
            bearing_deg: np.ndarray) -> np.ndarray:
    """Model reading of ``sensor`` (before noise) facing an infinite straight wall.

    ``params`` = (gain, d50_mm, width_mm, beam_offset_deg). The wall's nearest point is at
    ``bearing_deg`` clockwise from the heading, ``gap_mm`` from the body.
    """
    gain, d50, width, offset = params
    pose = khepera.SENSOR_POSES[sensor]
    phi = np.radians(-bearing_deg)                       # wall normal, counter-clockwise
    nx, ny = np.cos(phi), np.sin(phi)
    dist = khepera.RADIUS_MM + gap_mm - (nx * pose.x_mm + ny * pose.y_mm)
    offs, weights = fan(spread_deg)
    total = np.zeros_like(gap_mm, dtype=float)
    for off, w in zip(offs, weights, strict=True):
        a = math.radians(pose.angle_deg + offset + off)
        cos_inc = nx * math.cos(a) + ny * math.sin(a)
        with np.errstate(divide="ignore"):
            t = np.where(cos_inc > 1e-9, dist / np.maximum(cos_inc, 1e-9), np.inf)
        total += w / (1.0 + np.exp(np.minimum((t - d50) / width, 700.0)))
    return np.clip(gain * total, 0.0, khepera.SENSOR_MAX)


def nelder_mead(f, x0: np.ndarray, scale: np.ndarray, iters: int = 400) -> tuple[np.ndarray, float]:
    """Minimise ``f`` from ``x0`` (a plain Nelder-Mead simplex; deterministic)."""
    n = len(x0)
    pts = [np.asarray(x0, dtype=float)] + [x0 + np.eye(n)[i] * scale[i] for i in range(n)]
    vals = [f(p) for p in pts]
    for _ in range(iters):
        order = np.argsort(vals)
        pts = [pts[i] for i in order]
        vals = [vals[i] for i in order]
        centroid = np.mean(pts[:-1], axis=0)
        worst = pts[-1]
        xr = centroid + (centroid - worst)
        fr = f(xr)
        if fr < vals[0]:
            xe = centroid + 2.0 * (centroid - worst)
            fe = f(xe)
            pts[-1], vals[-1] = (xe, fe) if fe < fr else (xr, fr)
        elif fr < vals[-2]:
            pts[-1], vals[-1] = xr, fr
        else:
            xc = centroid + 0.5 * (worst - centroid)
            fc = f(xc)
            if fc < vals[-1]:
                pts[-1], vals[-1] = xc, fc
            else:
                best = pts[0]
                pts = [best] + [best + 0.5 * (p - best) for p in pts[1:]]
                vals = [vals[0]] + [f(p) for p in pts[1:]]
    i = int(np.argmin(vals))
    return pts[i], float(vals[i])


def fit_sensor(sensor: int, spread_deg: float, gap: np.ndarray, bearing: np.ndarray,
               readings: np.ndarray) -> tuple[np.ndarray, float]:
    """Best (gain, d50, width, offset) for one sensor and its mean absolute error."""
    y = readings[:, sensor]

    def mae(p: np.ndarray) -> float:
        if p[0] <= 0 or p[2] <= 0.3:
            return 1e9
        return float(np.mean(np.abs(predict(sensor, p, spread_deg, gap, bearing) - y)))

    best, best_val = None, math.inf
    for gain0 in (1200.0, 2500.0):
        for d50_0 in (20.0, 30.0):
            for off0 in (-10.0, 10.0):
                p, v = nelder_mead(mae, np.array([gain0, d50_0, 3.0, off0]),
                                   np.array([300.0, 4.0, 1.0, 10.0]))
                if v < best_val:
                    best, best_val = p, v
    assert best is not None
    best, best_val = nelder_mead(mae, best, np.array([100.0, 1.0, 0.5, 3.0]), iters=300)
    return best, best_val


def relative_roughness(gap: np.ndarray, bearing: np.ndarray, readings: np.ndarray) -> float:
    """Robust relative sd of the readings' second differences across neighbouring gaps
    (readings 100..900), divided by sqrt(6): an upper bound of the in-range noise."""
    ratios = []
    gaps = np.unique(gap)
    for b in np.unique(bearing):
        m = bearing == b
        order = np.argsort(gap[m])
        r = readings[m][order]
        if len(r) != len(gaps):
            continue
        d2 = r[:-2] - 2 * r[1:-1] + r[2:]
        mid = r[1:-1]
        ok = (mid > 100) & (mid < 900)
        ratios.append(np.abs(d2[ok] / mid[ok]))
    all_r = np.concatenate(ratios) if ratios else np.zeros(1)
    return float(np.median(all_r) * 1.4826 / math.sqrt(6))


def derived_table(gap: np.ndarray, bearing: np.ndarray,
                  readings: np.ndarray) -> dict[str, object]:
    """Per sensor: its peak bearing and the mean reading over that bearing and its two
    neighbours at each of ``TABLE_GAPS_MM`` (a small smoothed summary, not the data)."""
    bearings = np.unique(bearing)
    step = float(np.median(np.diff(bearings)))
    rows = []
    for i in range(khepera.SENSOR_COUNT):
        score = [readings[(bearing == b) & (gap >= 21) & (gap <= 29), i].mean() for b in bearings]
        peak = float(bearings[int(np.argmax(score))])
        near = [(peak + k * step) % 360.0 for k in (-1, 0, 1)]
        row = []
        for g in TABLE_GAPS_MM:
            m = (gap == g) & np.isin(bearing, near)
            row.append(round(float(readings[m, i].mean())))
        rows.append({"sensor": i, "peak_bearing_deg": peak, "readings": row})
    return {"gaps_mm": list(TABLE_GAPS_MM), "sensors": rows,
            "how": "mean over the peak bearing and its two neighbours (4-degree steps)"}


def fit(gap: np.ndarray, bearing: np.ndarray, readings: np.ndarray,
        log=print, spreads: tuple[float, ...] = SPREADS_DEG) -> dict[str, object]:
    """The whole fit: returns the calibration table (the contents of ir_calibration.json)."""
    if not spreads or any(not (0.0 < v <= 45.0) for v in spreads):
        raise ValueError(f"fan spreads must be in (0, 45] degrees, got {spreads}")
    best = None
    for spread in spreads:
        params, errs = [], []
        for i in range(khepera.SENSOR_COUNT):
            p, e = fit_sensor(i, spread, gap, bearing, readings)
            params.append(p)
            errs.append(e)
        log(f"fan spread {spread:4.1f} deg: mean absolute error {np.mean(errs):6.2f} counts")
        if best is None or np.mean(errs) < np.mean(best[2]):
            best = (spread, params, errs)
    assert best is not None
    spread, params, errs = best
    offs, weights = fan(spread)
    preds = np.stack([predict(i, params[i], spread, gap, bearing)
                      for i in range(khepera.SENSOR_COUNT)], axis=1)
    resid = readings - preds
    far = gap >= np.sort(np.unique(gap))[-3]
    noise_sd = float(readings[far].std())
    rel_bound = relative_roughness(gap, bearing, readings)
    in_range = readings > 20
    mae_in = [float(np.mean(np.abs(resid[in_range[:, i], i]))) for i in range(8)]
    # range: the gap at which the strongest sensor, square to the wall, falls to 2 noise sd
    gaps_fine = np.arange(0.0, 80.0, 0.25)
    strongest = np.zeros_like(gaps_fine)
    for i in range(khepera.SENSOR_COUNT):
        peak_b = (-(khepera.SENSOR_POSES[i].angle_deg + params[i][3])) % 360.0
        strongest = np.maximum(strongest, predict(i, params[i], spread, gaps_fine,
                                                  np.full_like(gaps_fine, peak_b)))
    range_mm = float(gaps_fine[np.flatnonzero(strongest >= 2 * noise_sd)[-1]])
    r2 = lambda v: round(float(v), 2)  # noqa: E731
    return {
        "source": f"Fitted by `bard-lab calibrate` to {DATA_SOURCE}. Derived figures only.",
        "model": {
            "ray_offsets_deg": [r2(v) for v in offs],
            "ray_weights": [round(float(v), 4) for v in weights],
            "gain": [r2(p[0]) for p in params],
            "d50_mm": [r2(p[1]) for p in params],
            "width_mm": [r2(p[2]) for p in params],
            "beam_offset_deg": [r2(p[3]) for p in params],
            "noise_sd_counts": r2(noise_sd),
            "noise_rel": NOISE_REL,
            "range_mm": r2(range_mm),
            "ambient_offsets": [0.0] * khepera.SENSOR_COUNT,
        },
        "fit": {
            "samples": int(len(gap)),
            "fan_spread_deg": spread,
            "mae_counts_noise_off": [r2(e) for e in errs],
            "mae_counts_mean": r2(np.mean(errs)),
            "mae_counts_where_reading_over_20": [r2(e) for e in mae_in],
            "noise_sd_far_counts": r2(noise_sd),
            "roughness_rel_upper_bound": round(rel_bound, 3),
            "noise_rel_note": "noise_rel is the Khepera Simulator's x U(0.9, 1.1); the data's "
                              "own relative roughness (robust sd of second differences across "
                              "neighbouring gaps, readings 100..900) includes placement error "
                              "and curvature, so it only bounds the sensor noise from above",
            "range_note": "gap where the strongest sensor square to the wall reads 2 noise sd",
        },
        "table": derived_table(gap, bearing, readings),
    }


def run(args: argparse.Namespace) -> int:
    if args.spread is not None and not 0.0 < args.spread <= 45.0:
        print(f"bard-lab calibrate: --spread must be in (0, 45] degrees, got {args.spread:g}",
              file=sys.stderr)
        return 2
    try:
        gap, bearing, readings = load_samples(args.data)
    except (FileNotFoundError, ValueError) as exc:
        print(f"bard-lab calibrate: {exc}", file=sys.stderr)
        return 2
    print(f"fitting the IR model to {len(gap)} samples from {args.data}")
    spreads = SPREADS_DEG if args.spread is None else (args.spread,)
    try:
        table = fit(gap, bearing, readings, spreads=spreads)
    except ValueError as exc:
        print(f"bard-lab calibrate: {exc}", file=sys.stderr)
        return 2
    print("mean absolute error per sensor, noise off (counts):")
    for i, e in enumerate(table["fit"]["mae_counts_noise_off"]):
        print(f"  s{i} {khepera.SENSOR_NAMES[i]:<12} {e:7.2f}")
    print(f"  mean            {table['fit']['mae_counts_mean']:7.2f}")
    print(f"IR range (gap): {table['model']['range_mm']} mm; far-field noise sd "
          f"{table['model']['noise_sd_counts']} counts")
    if args.dry_run:
        return 0
    args.out.write_text(json.dumps(table, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")
    return 0
