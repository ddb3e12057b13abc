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

Vectorized over a square window of cells around the sensor: the window's cell-centre offsets
are precomputed once per (resolution, max range); per sweep only the sensor's sub-cell
offset changes, so distance and bearing are recomputed exactly (no snapping of the sensor to
a cell centre) with a handful of numpy array operations. Per-ray sample points with
``np.add.at`` were rejected: they need de-duplication (a cell crossed by several rays or
samples must be updated once) and still leave gaps unless the rays are multiplied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from maps.grid import DEFAULT_CLAMP, CellBounds, LogOddsClamp, OccupancyGrid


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


@dataclass(frozen=True)
class _Footprint:
    """Cell-centre offsets [m] of a (2·reach+1)² window, relative to the sensor cell's top-left corner."""

    reach: int
    centre_x_m: np.ndarray      # (1, 2·reach+1), columns
    centre_y_m: np.ndarray      # (2·reach+1, 1), rows


@lru_cache(maxsize=16)
def _footprint(resolution_m: float, max_range_m: float) -> _Footprint:
    reach = math.ceil(max_range_m / resolution_m) + 1
    centres = (np.arange(-reach, reach + 1, dtype=np.float64) + 0.5) * resolution_m
    return _Footprint(reach, centres[np.newaxis, :], centres[:, np.newaxis])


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
    fp = _footprint(res, model.max_range_m)
    x_m = float(sensor_xy_m[0]) - spec.origin_xy_m[0]
    y_m = float(sensor_xy_m[1]) - spec.origin_xy_m[1]
    if not (math.isfinite(x_m) and math.isfinite(y_m)):
        raise ValueError(f"sensor position must be finite, got {sensor_xy_m}")
    col_s, row_s = math.floor(x_m / res), math.floor(y_m / res)
    reach = fp.reach
    bounds = spec.clip(CellBounds(row_s - reach, row_s + reach + 1, col_s - reach, col_s + reach + 1))
    if bounds.empty:
        return bounds

    n = ranges_m.size
    half = 0.5 * res
    seen = ~np.isnan(ranges_m)
    hit = seen & (ranges_m < model.max_range_m)
    free_limit = np.where(hit, ranges_m - half, np.where(seen, model.max_range_m + 1e-9, -np.inf))
    band_lo = np.where(hit, ranges_m, np.inf)
    band_hi = np.where(hit, ranges_m + res, -np.inf)

    local_rows = slice(bounds.row0 - (row_s - reach), bounds.row1 - (row_s - reach))
    local_cols = slice(bounds.col0 - (col_s - reach), bounds.col1 - (col_s - reach))
    dx = fp.centre_x_m[:, local_cols] - (x_m - col_s * res)
    dy = fp.centre_y_m[local_rows, :] - (y_m - row_s * res)
    distance = np.hypot(dx, dy)
    bearing_deg = np.degrees(np.arctan2(dx, -dy))
    sector = np.floor((bearing_deg - angle_offset_deg) * (n / 360.0) + 0.5).astype(np.intp) % n

    occupied = (distance >= band_lo[sector]) & (distance < band_hi[sector])
    _mark_central_hits(occupied, ranges_m, hit, angle_offset_deg, x_m, y_m, res, bounds.row0, bounds.col0)
    free = (distance < free_limit[sector]) & ~occupied

    window = grid.log_odds[bounds.slices]
    window[free] += np.float32(model.l_free)
    window[occupied] += np.float32(model.l_occ)
    np.clip(window, model.clamp.min_l, model.clamp.max_l, out=window)
    return bounds


def _mark_central_hits(occupied: np.ndarray, ranges_m: np.ndarray, hit: np.ndarray, angle_offset_deg: float,
                       x_m: float, y_m: float, res: float, row0: int, col0: int) -> None:
    """Mark the cell a quarter cell behind each hit sector's central-ray end point (grid-relative
    metres in, window out): behind, so that a hit exactly on a cell boundary marks the obstacle."""
    k = np.flatnonzero(hit)
    if k.size == 0:
        return
    bearing = np.radians(angle_offset_deg + k * (360.0 / ranges_m.size))
    r = ranges_m[k] + 0.25 * res
    rows = np.floor((y_m - r * np.cos(bearing)) / res).astype(np.intp) - row0
    cols = np.floor((x_m + r * np.sin(bearing)) / res).astype(np.intp) - col0
    inside = (rows >= 0) & (rows < occupied.shape[0]) & (cols >= 0) & (cols < occupied.shape[1])
    occupied[rows[inside], cols[inside]] = True
