"""Inverse sensor model: one 360° range sweep -> log-odds updates of the cells around the sensor.

The sweep has ``n`` sectors; sector k is centred on bearing ``angle_offset_deg + k·360/n``
(from north, clockwise; north is -y in the world frame) and its reading holds for its whole
wedge (the cone model). Every cell within range belongs to exactly one sector, the one its
centre's bearing falls in, so the swept disc is covered without holes at any resolution —
72 central rays alone would leave cells unseen between beams wherever the beams are more
than a cell apart (beyond ~57 m at 5 m cells, ~29 m at 2.5 m cells).

For a sector reading ``r`` (metres) and a cell whose centre is ``d`` from the sensor:

- ``r`` finite and below the max range: ``d < r - res/2`` is free (``l_free``), the band
  ``r <= d < r + res`` is occupied (``l_occ``), and so is the cell a quarter cell behind the hit
  point on the sector's central ray (at short range the band may contain no cell centre of that
  wedge). ``r`` is where the beam meets a surface, so the obstacle is the cell just beyond it:
  a band centred on ``r`` marked the free cell in front of a wall as often as the wall (5 % of
  a rooms world's classified cells were free cells beside walls read as occupied).
- ``r`` infinite or at/beyond the max range: cells with ``d <= max range`` are free, none
  occupied (max-range readings clear but do not mark);
- ``r`` NaN (no reading): nothing.

A cell gets at most one update per sweep, and occupied wins over free within a sweep (a hit
cell whose centre lies in a neighbouring, longer sector). Results are clamped (``SensorModel``
``clamp``) so cells can be re-learned.

One compiled pass over a square window of cells around the sensor: distance and bearing of
every cell centre from the sensor itself (no snapping of the sensor to a cell centre). The
NumPy expression of the same model over the window cost 100 µs a sweep (two dozen array
operations on 729 cells at 5 m and 60 m range, 10 sweeps a sim second in every companion's
event loop), the kernel 45 µs, with the same log-odds. Per-ray sample points with ``np.add.at`` were rejected:
they need de-duplication (a cell crossed by several rays or samples must be updated once) and
still leave gaps unless the rays are multiplied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from maps.grid import DEFAULT_CLAMP, CellBounds, GridSpec, LogOddsClamp, OccupancyGrid


@dataclass(frozen=True)
class SensorModel:
    """Log-odds increments per observation, the clamp, the sensor's max range [m]."""

    l_occ: float = 0.85         # p = 0.70 for a hit
    l_free: float = -0.4        # p = 0.40 for a pass-through
    clamp: LogOddsClamp = DEFAULT_CLAMP
    max_range_m: float = 60.0

    def __post_init__(self) -> None:
        if not (self.l_occ > 0.0 and self.l_free < 0.0):
            raise ValueError(f"sensor model needs l_occ > 0 > l_free, got {self.l_occ}, {self.l_free}")
        if not (math.isfinite(self.max_range_m) and self.max_range_m > 0.0):
            raise ValueError(f"max range must be a positive number of metres, got {self.max_range_m}")


def integrate_sweep(grid: OccupancyGrid, model: SensorModel, sensor_xy_m: tuple[float, float],
                    ranges_m: np.ndarray, angle_offset_deg: float = 0.0) -> CellBounds:
    """Apply one sweep to ``grid`` in place; returns the window of cells it may have changed.

    ``ranges_m``: (sectors,) metres; ``np.inf`` or ≥ ``model.max_range_m`` = nothing hit,
    ``np.nan`` = no reading. ``sensor_xy_m``: world frame (x east, y south).
    """
    ranges_m = np.asarray(ranges_m, dtype=np.float64)
    if ranges_m.ndim != 1 or ranges_m.size == 0:
        raise ValueError(f"ranges must be a non-empty 1-D array of sectors, got shape {ranges_m.shape}")
    if (ranges_m < 0.0).any():
        raise ValueError("ranges must not be negative")
    spec = grid.spec
    res = spec.resolution_m
    x_m = float(sensor_xy_m[0]) - spec.origin_xy_m[0]
    y_m = float(sensor_xy_m[1]) - spec.origin_xy_m[1]
    if not (math.isfinite(x_m) and math.isfinite(y_m)):
        raise ValueError(f"sensor position must be finite, got {sensor_xy_m}")
    col_s, row_s = math.floor(x_m / res), math.floor(y_m / res)
    reach = math.ceil(model.max_range_m / res) + 1  # the window's half width [cells]
    bounds = spec.clip(CellBounds(row_s - reach, row_s + reach + 1, col_s - reach, col_s + reach + 1))
    if bounds.empty:
        return bounds

    _apply_sweep(grid.log_odds, ranges_m, math.radians(angle_offset_deg), x_m, y_m, res, model.max_range_m,
                 bounds.row0, bounds.row1, bounds.col0, bounds.col1, row_s, col_s,
                 np.float32(model.l_free), np.float32(model.l_occ),
                 np.float32(model.clamp.min_l), np.float32(model.clamp.max_l))
    return bounds


def load_sweep_kernel() -> None:
    """Compile the sweep kernel now (or load it from numba's cache), not at the first sweep.

    On a cold cache (a fresh checkout) the compile takes 1.6 s, more on a loaded machine. A
    companion that met it at its first sweep at cruise altitude froze its event loop for that
    long, just as it began exploring. The SITL's caster loads its kernel the same way.
    """
    integrate_sweep(OccupancyGrid(GridSpec(1, 1, 1.0)), SensorModel(max_range_m=1.0), (0.5, 0.5),
                    np.full(4, np.inf))


@numba.njit(cache=True, nogil=True)
def _apply_sweep(log_odds, ranges_m, angle_offset_rad, x_m, y_m, res, max_range_m, row0, row1, col0, col1,
                 row_s, col_s, l_free, l_occ, min_l, max_l):  # pragma: no cover - compiled
    """The sweep's log-odds updates on the window ``[row0:row1, col0:col1]`` (grid-relative metres in).

    Per cell, as the module docstring says: the sector its centre's bearing falls in, then the
    free span and the occupied band of that sector's reading; then the cell a quarter cell behind
    each hit's central-ray end point (behind, so that a hit exactly on a cell boundary marks the
    obstacle); occupied wins over free; the window is clamped.
    """
    n = ranges_m.size
    half = 0.5 * res
    rows, cols = row1 - row0, col1 - col0
    occupied = np.zeros((rows, cols), dtype=np.bool_)
    free = np.zeros((rows, cols), dtype=np.bool_)
    # the sensor's offset within its cell; cell centres are (k + 0.5)·res from that cell's corner
    sub_x, sub_y = x_m - col_s * res, y_m - row_s * res
    sectors_per_rad = n / (2.0 * math.pi)
    reach_sq = (max_range_m + res) ** 2  # no reading marks a cell farther than this
    for i in range(rows):
        dy = (row0 + i - row_s + 0.5) * res - sub_y
        for j in range(cols):
            dx = (col0 + j - col_s + 0.5) * res - sub_x
            distance_sq = dx * dx + dy * dy
            if distance_sq >= reach_sq:
                continue
            distance = math.sqrt(distance_sq)
            k = math.floor((math.atan2(dx, -dy) - angle_offset_rad) * sectors_per_rad + 0.5) % n
            r = ranges_m[k]
            if math.isnan(r):
                continue
            if r < max_range_m:
                if r <= distance < r + res:
                    occupied[i, j] = True
                elif distance < r - half:
                    free[i, j] = True
            elif distance < max_range_m + 1e-9:
                free[i, j] = True
    for k in range(n):
        r = ranges_m[k]
        if not r < max_range_m:  # NaN or nothing hit
            continue
        bearing = angle_offset_rad + k * (2.0 * math.pi / n)
        reach = r + 0.25 * res
        i = math.floor((y_m - reach * math.cos(bearing)) / res) - row0
        j = math.floor((x_m + reach * math.sin(bearing)) / res) - col0
        if 0 <= i < rows and 0 <= j < cols:
            occupied[i, j] = True
            free[i, j] = False
    for i in range(rows):
        for j in range(cols):
            value = log_odds[row0 + i, col0 + j]
            if occupied[i, j]:
                value += l_occ
            elif free[i, j]:
                value += l_free
            log_odds[row0 + i, col0 + j] = min(max(value, min_l), max_l)
