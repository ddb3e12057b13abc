"""Exact beam casting on a grid: how far each of a fan of horizontal beams runs before it enters a tall cell.

Both simulated range sensors of the project cast the same fan — the SITL's rangefinder against
terrain and building heights, the mapping benchmark and tests against a boolean ground truth —
so the traversal lives here once, in the pure core; each caller only says which cells stop a
beam (a value at or above a level: a height against the beam's altitude, or 1.0 against 0.5).

Beam ``k`` of ``sectors`` points at bearing ``k · 360 / sectors`` degrees from north, clockwise
(north is -y in the world frame, ``maps.geo``). A beam running exactly along a cell boundary
reads the cells on its south/east side (cell membership is ``floor``, as ``GridSpec.cell_of_xy``).

Decision: exact grid traversal, vectorized over all beams at once. Each beam's crossings of the
vertical and horizontal cell lines within range are computed in closed form, sorted, and the
cell of every segment between consecutive crossings is looked up in one fancy-indexing step; the
distance is the exact entry distance into the first stopping cell. Rejected: ray marching with a
fixed sample step (quantizes distances to the step and can skip a cell corner at grazing angles)
and per-beam Python loops (too slow for the SITL's 0.3 ms per sweep).
"""

from __future__ import annotations

import math

import numpy as np

from maps.grid import GridSpec

ZERO_LENGTH_M = 1e-9  # a beam through a lattice corner: the zero-length segment there is not a cell


class BeamCaster:
    """A fan of ``sectors`` beams reaching ``range_m`` [m] over the cells of ``spec``, geometry precomputed.

    ``cast`` reads a flat, padded copy of the per-cell values (``padded``): the one-cell border
    says what lies beyond the grid's edge (``-inf``: nothing, the beam runs on; ``inf``: the
    edge stops the beam like a wall).
    """

    def __init__(self, spec: GridSpec, sectors: int, range_m: float) -> None:
        if not (isinstance(sectors, int) and sectors >= 1):
            raise ValueError(f"BeamCaster: sectors must be a positive int, got {sectors!r}")
        if not (math.isfinite(range_m) and range_m > 0):
            raise ValueError(f"BeamCaster: range_m must be a positive number of metres, got {range_m!r}")
        self.spec = spec
        self.sectors = sectors
        self.range_m = float(range_m)
        bearings_rad = np.radians(np.arange(sectors) * (360.0 / sectors))
        self._dir_x = np.sin(bearings_rad)[:, None]  # east component (world x)
        self._dir_y = -np.cos(bearings_rad)[:, None]  # south component (world y): north is -y
        self._dir_x[np.abs(self._dir_x) < 1e-12] = 0.0
        self._dir_y[np.abs(self._dir_y) < 1e-12] = 0.0
        cell_m = spec.resolution_m
        # Consecutive crossings of one family are >= one cell apart along the beam, so this many
        # per family always reach past range_m.
        steps = np.arange(1, math.ceil(range_m / cell_m) + 2, dtype=float)[None, :]
        self._parallel_x = self._dir_x[:, 0] == 0  # beams that never cross a vertical cell line
        self._parallel_y = self._dir_y[:, 0] == 0
        with np.errstate(divide="ignore"):
            # metres along the beam per cell of x (of y), signed as the beam's direction
            self._beam_m_per_x = np.where(self._parallel_x[:, None], 0.0, cell_m / self._dir_x)
            self._beam_m_per_y = np.where(self._parallel_y[:, None], 0.0, cell_m / self._dir_y)
        self._steps_x = steps * np.sign(self._dir_x)
        self._steps_y = steps * np.sign(self._dir_y)
        self._beams = np.arange(sectors)
        self._padded_cols = spec.cols + 2

    def padded(self, values: np.ndarray, outside: float) -> np.ndarray:
        """``values`` (rows, cols) as the flat float64 array ``cast`` reads, with a border of ``outside``."""
        values = np.asarray(values, dtype=np.float64)
        if values.shape != self.spec.shape:
            raise ValueError(f"BeamCaster: values of shape {values.shape}, the grid is {self.spec.shape}")
        return np.pad(values, 1, constant_values=outside).ravel()

    def cast(self, padded_values: np.ndarray, x_m: float, y_m: float, level: float) -> np.ndarray:
        """Distance [m] along each beam from world ``(x_m, y_m)`` into the first cell valued >= ``level``.

        float64 ``(sectors,)``; ``np.inf`` where no such cell is entered within ``range_m``; 0 when
        the start cell itself stops the beam.
        """
        spec = self.spec
        cell_m = spec.resolution_m
        gx = (x_m - spec.origin_xy_m[0]) / cell_m  # position in cells
        gy = (y_m - spec.origin_xy_m[1]) / cell_m
        first_x = np.where(self._dir_x > 0, math.floor(gx), math.ceil(gx))
        first_y = np.where(self._dir_y > 0, math.floor(gy), math.ceil(gy))
        t_x = (first_x + self._steps_x - gx) * self._beam_m_per_x  # distance to each line crossed
        t_y = (first_y + self._steps_y - gy) * self._beam_m_per_y
        t_x[self._parallel_x] = np.inf
        t_y[self._parallel_y] = np.inf
        crossings = np.concatenate([np.zeros((self.sectors, 1)), t_x, t_y], axis=1)
        starts = np.minimum(np.sort(crossings, axis=1), self.range_m)  # segments past range: length 0
        seg_start, seg_end = starts[:, :-1], starts[:, 1:]
        middle_cells = 0.5 * (seg_start + seg_end) / cell_m
        col = np.clip(np.floor(gx + middle_cells * self._dir_x), -1, spec.cols) + 1
        row = np.clip(np.floor(gy + middle_cells * self._dir_y), -1, spec.rows) + 1
        cell_index = (row * self._padded_cols + col).astype(np.intp)
        hit = (seg_end - seg_start > ZERO_LENGTH_M) & (padded_values[cell_index] >= level)
        first = np.argmax(hit, axis=1)
        return np.where(hit[self._beams, first], seg_start[self._beams, first], np.inf)
