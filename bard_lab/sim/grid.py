"""A square grid of cells laid over a world's walls, for precomputed look-ups (which walls an IR
ray can reach from a cell, how far a cell is from every wall).

Example:
    >>> import numpy as np
    >>> g = cell_centres(np.array([((0.0, 0.0), (100.0, 0.0))]), pad_mm=10.0, cell_mm=20.0)
    >>> g.nx, g.ny, float(g.px[0]), float(g.px[-1])
    (6, 1, 0.0, 100.0)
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
