"""The Khepera I's infrared sensors in the simulator: proximity (N) and ambient light (O).

Proximity model. Each of the eight sensors (positions from ``bard_lab.khepera.SENSOR_POSES``)
casts a small fan of rays round its beam direction (its pose angle plus a fitted offset). A ray
that meets a wall at distance ``d`` mm from the sensor contributes
``weight / (1 + exp((d - d50_mm) / width_mm))``: a smooth step, strong when close, about nothing
beyond a few centimetres. A sensor reads ``gain * (sum of its rays)`` clipped to 0..1023, so it
saturates near a wall. ``gain``, ``d50_mm``, ``width_mm`` and the beam offset are per sensor (the
real sensors differ), fitted to real Khepera I readings (``bard_lab/sim/ir_calibration.json``;
``bard-lab calibrate`` redoes the fit).

Noise (when on): each reading gets Gaussian noise of ``noise_sd_counts + noise_rel * value``
before clipping (the real sensors show sd of about 10 counts with nothing in range, so their
far readings average about 4), and each simulated robot's sensors get their own small gain error.

Ambient model: with no lamps in the worlds, every sensor reads the dark level (about 500,
``khepera.AMBIENT_DARK``) plus a fixed per-sensor offset and a little noise.

Example:
    >>> import math, numpy as np
    >>> from bard_lab.sim.world import World
    >>> from bard_lab.sim.ir import IRModel
    >>> wall = World(walls=[((0, 0), (0, 1000))])
    >>> ir = IRModel(wall, np.random.default_rng(0), noise=False)
    >>> near = ir.proximity(27.5 + 10, 500, math.radians(180.0))   # wall 10 mm ahead
    >>> far = ir.proximity(27.5 + 80, 500, math.radians(180.0))
    >>> near[2] > 900 and far[2] == 0
    True
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import khepera
from .grid import cell_centres, end_distances, segment_distances
from .world import World

#: The shipped calibration table (derived figures only; see docs/simulator.md).
CALIBRATION_PATH = Path(__file__).with_name("ir_calibration.json")
#: Per-robot relative gain error of each sensor when noise is on (standard deviation).
SENSOR_GAIN_SD = 0.03
#: Per-robot ambient offset of each sensor when noise is on (counts, standard deviation).
AMBIENT_OFFSET_SD = 6.0
#: Ambient reading noise (counts, standard deviation).
AMBIENT_NOISE_SD = 2.0
#: Culling grid cell (mm).
_CELL_MM = 25.0
_NOISE_BLOCK = 1024


@dataclass(frozen=True)
class IRCalibration:
    """The IR model's figures (one entry per sensor where a tuple has 8 values)."""

    ray_offsets_deg: tuple[float, ...]
    ray_weights: tuple[float, ...]
    gain: tuple[float, ...]
    d50_mm: tuple[float, ...]
    width_mm: tuple[float, ...]
    beam_offset_deg: tuple[float, ...]
    noise_sd_counts: float
    noise_rel: float
    range_mm: float
    ambient_offsets: tuple[float, ...]
    source: str = ""
    fit: dict = field(default_factory=dict)

    @classmethod
    def load(cls, path: str | Path = CALIBRATION_PATH) -> IRCalibration:
        """Read a calibration table (JSON). Example: ``IRCalibration.load().range_mm``."""
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        model = data["model"]
        n = khepera.SENSOR_COUNT
        cal = cls(
            ray_offsets_deg=tuple(float(v) for v in model["ray_offsets_deg"]),
            ray_weights=tuple(float(v) for v in model["ray_weights"]),
            gain=tuple(float(v) for v in model["gain"]),
            d50_mm=tuple(float(v) for v in model["d50_mm"]),
            width_mm=tuple(float(v) for v in model["width_mm"]),
            beam_offset_deg=tuple(float(v) for v in model.get("beam_offset_deg", [0.0] * n)),
            noise_sd_counts=float(model["noise_sd_counts"]),
            noise_rel=float(model["noise_rel"]),
            range_mm=float(model["range_mm"]),
            ambient_offsets=tuple(float(v) for v in model["ambient_offsets"]),
            source=str(data.get("source", "")),
            fit=dict(data.get("fit", {})),
        )
        for name in ("gain", "d50_mm", "width_mm", "beam_offset_deg", "ambient_offsets"):
            if len(getattr(cal, name)) != n:
                raise ValueError(f"{path}: model.{name} must have {n} values")
        if len(cal.ray_offsets_deg) != len(cal.ray_weights):
            raise ValueError(f"{path}: model.ray_offsets_deg and ray_weights differ in length")
        return cal


def ray_geometry(offsets_deg: tuple[float, ...],
                 beam_offset_deg: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Ray origins and unit directions in the robot frame (complex numbers, x forward, y left),
    sensor-major: ray ``k`` of sensor ``i`` is element ``i * len(offsets_deg) + k``. Sensor
    ``i``'s beam points ``beam_offset_deg[i]`` off its pose angle (a fitted figure)."""
    origins, dirs = [], []
    for pose, beam in zip(khepera.SENSOR_POSES, beam_offset_deg, strict=True):
        for off in offsets_deg:
            a = math.radians(pose.angle_deg + beam + off)
            origins.append(complex(pose.x_mm, pose.y_mm))
            dirs.append(complex(math.cos(a), math.sin(a)))
    return np.array(origins), np.array(dirs)


def wall_lines(walls: np.ndarray) -> np.ndarray:
    """Walls (W, 2, 2) as homogeneous line pairs (3, 2W): columns ``0..W-1`` are each wall's
    line ``n . p - c`` (n its unit normal), columns ``W..2W-1`` its own axis measured from the
    wall's middle, ``tau . p - mid``; a point ``(x, y, 1)`` or a direction ``(ux, uy, 0)``
    times this matrix gives both at once."""
    a, b = walls[:, 0, :], walls[:, 1, :]
    e = b - a
    length = np.hypot(e[:, 0], e[:, 1])
    tau = e / length[:, None]
    n = np.stack([-tau[:, 1], tau[:, 0]], axis=1)
    mid = 0.5 * (a + b)
    lines = np.empty((3, 2 * len(walls)))
    lines[0, :len(walls)], lines[1, :len(walls)] = n[:, 0], n[:, 1]
    lines[2, :len(walls)] = -(n * a).sum(axis=1)
    lines[0, len(walls):], lines[1, len(walls):] = tau[:, 0], tau[:, 1]
    lines[2, len(walls):] = -(tau * mid).sum(axis=1)
    return lines


def ray_distances(rays_world: np.ndarray, lines: np.ndarray, half_len: np.ndarray) -> np.ndarray:
    """Distance along each of ``R`` rays to the nearest wall, ``inf`` where a ray meets none.

    ``rays_world`` (2R, 3): the rays' origins ``(x, y, 1)`` then their unit directions
    ``(ux, uy, 0)``; ``lines`` from :func:`wall_lines`; ``half_len`` (W,) half wall lengths.
    """
    n_rays = rays_world.shape[0] // 2
    n_walls = half_len.shape[0]
    g = rays_world @ lines
    with np.errstate(divide="ignore", invalid="ignore"):
        neg_t = g[:n_rays, :n_walls] / g[n_rays:, :n_walls]     # -(distance along the ray)
    along = g[:n_rays, n_walls:] - neg_t * g[n_rays:, n_walls:]  # hit point from wall middle
    hit = (neg_t < 0.0) & (np.abs(along) <= half_len)
    return -np.where(hit, neg_t, -np.inf).max(axis=1)


def ray_distances_unbounded(rays_world: np.ndarray, lines: np.ndarray) -> np.ndarray:
    """As :func:`ray_distances` for walls taken as infinite lines (``lines`` (3, W), normal
    rows only): exact where no wall end is within the rays' reach."""
    n_rays = rays_world.shape[0] // 2
    g = rays_world @ lines
    with np.errstate(divide="ignore", invalid="ignore"):
        neg_t = g[:n_rays] / g[n_rays:]
    return -np.where(neg_t < 0.0, neg_t, -np.inf).max(axis=1)


class IRModel:
    """Proximity and ambient readings for a robot in ``world``.

    ``proximity(x_mm, y_mm, theta_rad)`` computes all eight readings at one pose (the
    SimRobot calls it at most once per 20 ms refresh). ``rng`` supplies all noise. A model
    serves one robot, driven from one thread at a time (it reuses a work array).
    """

    def __init__(self, world: World, rng: np.random.Generator, noise: bool = True,
                 calibration: IRCalibration | None = None) -> None:
        self.world = world
        self.noise = noise
        self.cal = calibration or IRCalibration.load()
        cal = self.cal
        k = len(cal.ray_offsets_deg)
        self._n_rays = k
        local_o, local_u = ray_geometry(cal.ray_offsets_deg, cal.beam_offset_deg)
        n_rays = len(local_o)
        # homogeneous ray rows: origins (x, y, 1), then directions (ux, uy, 0)
        rays = np.zeros((2 * n_rays, 3))
        rays[:n_rays, 0], rays[:n_rays, 1], rays[:n_rays, 2] = local_o.real, local_o.imag, 1.0
        rays[n_rays:, 0], rays[n_rays:, 1] = local_u.real, local_u.imag
        self._rays_local = rays
        self._to_world = np.zeros((3, 3))
        self._to_world[2, 2] = 1.0
        rep = lambda v: np.repeat(np.asarray(v, dtype=float), k)  # noqa: E731
        self._inv_width = 1.0 / rep(cal.width_mm)
        self._d50_scaled = rep(cal.d50_mm) * self._inv_width
        gain = np.asarray(cal.gain, dtype=float)
        amb = khepera.AMBIENT_DARK + np.asarray(cal.ambient_offsets, dtype=float)
        self._rng = rng
        if noise:
            gain = gain * (1.0 + SENSOR_GAIN_SD * rng.standard_normal(khepera.SENSOR_COUNT))
            amb = amb + AMBIENT_OFFSET_SD * rng.standard_normal(khepera.SENSOR_COUNT)
        # weight matrix: rays -> sensors, gains folded in
        w = np.zeros((khepera.SENSOR_COUNT * k, khepera.SENSOR_COUNT))
        for i in range(khepera.SENSOR_COUNT):
            w[i * k:(i + 1) * k, i] = np.asarray(cal.ray_weights) * gain[i]
        self._weights = w
        self._ambient = amb
        self._noise_block: list[list[float]] = []
        self._noise_i = 0
        self._zero = [0] * khepera.SENSOR_COUNT
        # reach of a ray from the robot centre where the response is still above 0.5 count
        resp_floor = 0.5 / max(max(cal.gain), 1.0)
        d_cut = max(d + w_ * math.log(1.0 / resp_floor) for d, w_ in zip(cal.d50_mm, cal.width_mm,
                                                                         strict=True))
        sensor_r = max(math.hypot(p.x_mm, p.y_mm) for p in khepera.SENSOR_POSES)
        self.reach_mm = sensor_r + d_cut
        self._build_cull_grid()

    @property
    def range_mm(self) -> float:
        """Gap (body to wall) beyond which a wall gives no reading above the noise, mm."""
        return self.cal.range_mm

    def _build_cull_grid(self) -> None:
        """Per 25 mm cell, the walls within reach (computed once per set of walls and reach,
        shared by every robot in them)."""
        (self._all, self._gx0, self._gy0, self._gnx, self._gny,
         self._cells) = _cull_grid(tuple(self.world.walls), round(self.reach_mm, 6))

    def _candidates(self, x_mm: float, y_mm: float) -> tuple[np.ndarray, np.ndarray] | None:
        i = int((x_mm - self._gx0) / _CELL_MM)
        j = int((y_mm - self._gy0) / _CELL_MM)
        if 0 <= i < self._gnx and 0 <= j < self._gny:
            return self._cells[i * self._gny + j]
        return self._all

    def _next_noise(self) -> list[float]:
        if self._noise_i >= len(self._noise_block):
            self._noise_block = self._rng.standard_normal(
                (_NOISE_BLOCK, khepera.SENSOR_COUNT)).tolist()
            self._noise_i = 0
        row = self._noise_block[self._noise_i]
        self._noise_i += 1
        return row

    def _response(self, cand: tuple[np.ndarray, np.ndarray], x_mm: float, y_mm: float,
                  theta_rad: float) -> np.ndarray:
        c, s = math.cos(theta_rad), math.sin(theta_rad)
        # robot frame -> world frame, applied to the homogeneous ray rows: rows (c, s, 0),
        # (-s, c, 0), (x, y, 1), written into one array per model (cheaper than a new one)
        to_world = self._to_world
        to_world[0, 0] = to_world[1, 1] = c
        to_world[0, 1] = s
        to_world[1, 0] = -s
        to_world[2, 0] = x_mm
        to_world[2, 1] = y_mm
        lines, half = cand
        if half is None:
            d = ray_distances_unbounded(self._rays_local @ to_world, lines)
        else:
            d = ray_distances(self._rays_local @ to_world, lines, half)
        # beyond 500 mm every ray's response is 0 to double precision; clamp (no overflow)
        d = np.minimum(d, 500.0)
        return (1.0 / (1.0 + np.exp(d * self._inv_width - self._d50_scaled))) @ self._weights

    def expected(self, x_mm: float, y_mm: float, theta_rad: float) -> np.ndarray:
        """The noise-free response (float, before clipping) of the 8 sensors at a pose."""
        cand = self._candidates(x_mm, y_mm)
        if cand is None:
            return np.zeros(khepera.SENSOR_COUNT)
        return self._response(cand, x_mm, y_mm, theta_rad)

    def proximity(self, x_mm: float, y_mm: float, theta_rad: float) -> list[int]:
        """The 8 proximity readings (ints 0..1023, K-Team order) for a robot at this pose."""
        cand = self._candidates(x_mm, y_mm)
        if cand is None:
            if not self.noise:
                return list(self._zero)
            values = [0.0] * khepera.SENSOR_COUNT
        else:
            values = self._response(cand, x_mm, y_mm, theta_rad).tolist()
        top = khepera.SENSOR_MAX
        if self.noise:
            sd, rel = self.cal.noise_sd_counts, self.cal.noise_rel
            values = [v + (sd + rel * v) * n for v, n in zip(values, self._next_noise(),
                                                             strict=True)]
        # round half up, then clip to 0..1023 (int() truncates toward zero)
        return [0 if v < 0.0 else top if v >= top else int(v + 0.5) for v in values]

    def ambient(self) -> list[int]:
        """The 8 ambient readings (ints, about 500 in the dark)."""
        value = self._ambient
        if self.noise:
            value = value + AMBIENT_NOISE_SD * np.asarray(self._next_noise())
        return np.rint(np.clip(value, 0.0, khepera.SENSOR_MAX)).astype(int).tolist()


@functools.lru_cache(maxsize=16)
def _cull_grid(wall_list: tuple, reach_mm: float) -> tuple:
    """(all walls as lines, grid origin x, y, size nx, ny, per-cell candidate walls)."""
    walls = np.asarray(wall_list, dtype=float)
    half = 0.5 * np.hypot(walls[:, 1, 0] - walls[:, 0, 0], walls[:, 1, 1] - walls[:, 0, 1])
    all_walls = (wall_lines(walls), half)
    gx0, gy0, gnx, gny, px, py = cell_centres(walls, pad_mm=150.0, cell_mm=_CELL_MM)
    reach = reach_mm + _CELL_MM * math.sqrt(0.5) + 1.0
    near = segment_distances(px, py, walls) <= reach
    # a cell whose nearby walls all have both ends out of reach: every hit that matters
    # lies inside its segment, so the walls can be treated as infinite lines
    end_a, end_b = end_distances(px, py, walls)
    ends_near = near & ((end_a <= reach) | (end_b <= reach))
    cache: dict[bytes, tuple | None] = {}
    cells: list[tuple | None] = []
    for row, ends in zip(near, ends_near.any(axis=1), strict=True):
        key = row.tobytes() + (b"e" if ends else b"-")
        if key not in cache:
            idx = np.flatnonzero(row)
            if not idx.size:
                cache[key] = None
            elif ends:
                cache[key] = (wall_lines(walls[idx]), half[idx])
            else:
                cache[key] = (np.ascontiguousarray(wall_lines(walls[idx])[:, :idx.size]),
                              None)
        cells.append(cache[key])
    return all_walls, gx0, gy0, gnx, gny, cells
