"""A square grid of cells laid over a world's walls, for precomputed look-ups (which walls an IR
ray can reach from a cell, how far a cell is from every wall), and the distances from points to
wall segments that those look-ups are made of (the IR model's culling and the physics'
clearance both use :func:`segment_distances`).

Example:
    >>> import numpy as np
    >>> walls = np.array([((0.0, 0.0), (100.0, 0.0))])
    >>> g = cell_centres(walls, pad_mm=10.0, cell_mm=20.0)
    >>> g.nx, g.ny, float(g.px[0]), float(g.px[-1])
    (6, 1, 0.0, 100.0)
    >>> segment_distances(np.array([50.0, 130.0]), np.array([40.0, 0.0]), walls).tolist()
    [[40.0], [30.0]]
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


class Grid(NamedTuple):
    """Grid origin (``x0_mm``, ``y0_mm``), size in cells, and the centres of all cells as flat
    arrays (``px``, ``py``), cell ``(i, j)`` at index ``i * ny + j``."""

    x0_mm: float
    y0_mm: float
    nx: int
    ny: int
    px: np.ndarray
    py: np.ndarray


def cell_centres(walls: np.ndarray, pad_mm: float, cell_mm: float) -> Grid:
    """Cells of ``cell_mm`` covering the walls' bounding box plus ``pad_mm`` on each side.
    ``walls`` has shape (n, 2, 2): n segments, two end points, (x, y) in mm."""
    x0, y0 = walls[:, :, 0].min() - pad_mm, walls[:, :, 1].min() - pad_mm
    x1, y1 = walls[:, :, 0].max() + pad_mm, walls[:, :, 1].max() + pad_mm
    nx = int(math.ceil((x1 - x0) / cell_mm))
    ny = int(math.ceil((y1 - y0) / cell_mm))
    cx = x0 + (np.arange(nx) + 0.5) * cell_mm
    cy = y0 + (np.arange(ny) + 0.5) * cell_mm
    px, py = np.meshgrid(cx, cy, indexing="ij")
    return Grid(float(x0), float(y0), nx, ny, px.ravel(), py.ravel())


def _offsets(px: np.ndarray, py: np.ndarray,
             walls: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(dx, dy): each point (rows) minus each wall's first end (columns); (ex, ey): each wall's
    first end to its second."""
    ax, ay = walls[:, 0, 0], walls[:, 0, 1]
    ex, ey = walls[:, 1, 0] - ax, walls[:, 1, 1] - ay
    return px[:, None] - ax[None, :], py[:, None] - ay[None, :], ex, ey


def segment_distances(px: np.ndarray, py: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """Distance (mm) from each of the P points ``px``, ``py`` to each of the W segments
    ``walls`` (shape (W, 2, 2)), as a (P, W) array: to the nearest point of the segment, its
    ends included. ``.min(axis=1)`` is each point's distance to the nearest wall."""
    dx, dy, ex, ey = _offsets(px, py, walls)
    s = np.clip((dx * ex + dy * ey) / (ex * ex + ey * ey), 0.0, 1.0)
    return np.hypot(dx - s * ex, dy - s * ey)


def end_distances(px: np.ndarray, py: np.ndarray,
                  walls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances (mm) from each point to each wall's first and to its second end, two (P, W)
    arrays."""
    dx, dy, ex, ey = _offsets(px, py, walls)
    return np.hypot(dx, dy), np.hypot(dx - ex, dy - ey)
