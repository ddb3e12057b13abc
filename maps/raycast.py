"""Exact beam casting on a grid: how far each of a fan of horizontal beams runs before it enters a tall cell.

Both simulated range sensors of the project cast the same fan — the SITL's rangefinder against
terrain and building heights, the mapping benchmark and tests against a boolean ground truth —
so the traversal lives here once, in the pure core; each caller only says which cells stop a
beam (a value at or above a level: a height against the beam's altitude, or 1.0 against 0.5).

Beam ``k`` of ``sectors`` points at bearing ``k · 360 / sectors`` degrees from north, clockwise
(north is -y in the world frame, ``maps.geo``). A beam running exactly along a cell boundary
reads the cells on its south/east side (cell membership is ``floor``, as ``GridSpec.cell_of_xy``).

Decision: exact grid traversal, one numba kernel over the beams. A beam's crossings of the
vertical and of the horizontal cell lines are each in order along it (closed form), so one merge
walks the segments between consecutive crossings; the distance is the exact entry distance into
the first stopping cell, and the walk stops there. It replaced the same traversal vectorized in
NumPy (every crossing of every beam computed, sorted and looked up: 0.11 ms a 72-beam, 60 m sweep
on valley against 0.017 ms, the same distances bit for bit; the SITL sweeps each vehicle at
10 Hz). Rejected: ray marching with a fixed sample step (quantizes distances to the step and can
skip a cell corner at grazing angles).
"""

from __future__ import annotations

import math

import numba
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
        self._dir_x = np.sin(bearings_rad)  # east component (world x)
        self._dir_y = -np.cos(bearings_rad)  # south component (world y): north is -y
        self._dir_x[np.abs(self._dir_x) < 1e-12] = 0.0
        self._dir_y[np.abs(self._dir_y) < 1e-12] = 0.0
        cell_m = spec.resolution_m
        # Consecutive crossings of one family are >= one cell apart along the beam, so this many
        # per family always reach past range_m.
        self._crossings = math.ceil(range_m / cell_m) + 1
        with np.errstate(divide="ignore"):
            # metres along the beam per cell of x (of y), signed as the beam's direction; 0 for a
            # beam parallel to that family of cell lines (it never crosses one)
            self._beam_m_per_x = np.where(self._dir_x == 0, 0.0, cell_m / self._dir_x)
            self._beam_m_per_y = np.where(self._dir_y == 0, 0.0, cell_m / self._dir_y)
        # load (or compile) the kernel now, on a one-cell grid, not at the first sweep: numba's
        # first-use set-up (0.5 s with a warm cache) would stall the SITL's running clock there
        _cast(np.zeros(9), 1.0, 0.5, 0.5, 1.0, 0.5, 1, 1, self._dir_x, self._dir_y, self._beam_m_per_x,
              self._beam_m_per_y, 1)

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
        return _cast(padded_values, float(level), gx, gy, cell_m, self.range_m, spec.rows, spec.cols,
                     self._dir_x, self._dir_y, self._beam_m_per_x, self._beam_m_per_y, self._crossings)


@numba.njit(cache=True, nogil=True)
def _cast(padded, level, gx, gy, cell_m, range_m, rows, cols, dir_x, dir_y, m_per_x, m_per_y, crossings):
    """``BeamCaster.cast`` beam by beam: each family's crossings are already in order along the
    beam, so one merge walks the segments between them, and the walk stops at the first hit."""
    out = np.empty(dir_x.shape[0])
    padded_cols = cols + 2
    for beam in range(dir_x.shape[0]):
        dx, dy = dir_x[beam], dir_y[beam]
        sx = 1.0 if dx > 0 else (-1.0 if dx < 0 else 0.0)
        sy = 1.0 if dy > 0 else (-1.0 if dy < 0 else 0.0)
        first_x = math.floor(gx) if dx > 0 else math.ceil(gx)
        first_y = math.floor(gy) if dy > 0 else math.ceil(gy)
        i = j = 0
        start = 0.0
        out[beam] = math.inf
        while start < range_m:
            # the next crossing of either family (a beam parallel to one never crosses it)
            t_x = (first_x + (i + 1) * sx - gx) * m_per_x[beam] if sx != 0.0 and i < crossings else math.inf
            t_y = (first_y + (j + 1) * sy - gy) * m_per_y[beam] if sy != 0.0 and j < crossings else math.inf
            if t_x <= t_y:
                end = t_x
                i += 1
            else:
                end = t_y
                j += 1
            end = min(end, range_m)
            if end - start > ZERO_LENGTH_M:
                middle_cells = 0.5 * (start + end) / cell_m
                col = min(max(math.floor(gx + middle_cells * dx), -1.0), float(cols)) + 1.0
                row = min(max(math.floor(gy + middle_cells * dy), -1.0), float(rows)) + 1.0
                if padded[int(row * padded_cols + col)] >= level:
                    out[beam] = start
                    break
            start = end
    return out
