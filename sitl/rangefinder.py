"""The simulated 360° range sweep (thesis Appendix A, command 22) against terrain and buildings.

A sweep casts ``sectors`` horizontal beams at the vehicle's altitude; sector ``k`` points at
bearing ``k · 360 / sectors`` degrees from north, clockwise (north-aligned, as MAVLink's
OBSTACLE_DISTANCE with ``MAV_FRAME_GLOBAL`` and zero angle offset). A beam stops at the first
cell whose top height reaches the beam's altitude. A beam running exactly along a cell boundary
reads the cells on its south/east side (pixel membership is ``floor``, as ``World.pixel_of_xy``).

Decision: exact grid traversal, vectorized over all beams at once. Each beam's crossings of
the vertical and horizontal cell lines within range are computed in closed form, sorted, and
the cell of every segment between consecutive crossings is looked up in one fancy-indexing
step; the distance is the exact entry distance into the first tall cell. Rejected: ray
marching with a fixed sample step (quantizes distances to the step and can skip a cell
corner at grazing angles) and per-beam Python loops (too slow for 0.3 ms per sweep).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from maps.world import World

ZERO_LENGTH_M = 1e-9  # a beam through a lattice corner: the zero-length segment there is not a cell


@dataclass(frozen=True)
class RangefinderConfig:
    """The sensor: reach [m], beams per sweep, Gaussian noise [m] and nearest readable distance [m]."""

    range_m: float = 60.0
    sectors: int = 72
    noise_std_m: float = 0.0
    min_distance_m: float = 0.2

    def __post_init__(self) -> None:
        if not (math.isfinite(self.range_m) and self.range_m > 0):
            raise ValueError(f"RangefinderConfig: range_m must be positive, got {self.range_m!r}")
        if not (isinstance(self.sectors, int) and self.sectors >= 1):
            raise ValueError(f"RangefinderConfig: sectors must be a positive int, got {self.sectors!r}")
        if not (math.isfinite(self.noise_std_m) and self.noise_std_m >= 0):
            raise ValueError(f"RangefinderConfig: noise_std_m must be >= 0, got {self.noise_std_m!r}")
        if not (0 <= self.min_distance_m < self.range_m):
            raise ValueError(
                f"RangefinderConfig: min_distance_m must be in [0, range_m), got {self.min_distance_m!r}"
            )

    @property
    def sector_width_deg(self) -> float:
        return 360.0 / self.sectors


class Rangefinder:
    """Sweeps one world; ``seed`` makes the noise reproducible (one generator per sensor)."""

    def __init__(self, world: World, config: RangefinderConfig | None = None, seed: int | None = None):
        self.world = world
        self.config = config if config is not None else RangefinderConfig()
        self._rng = np.random.default_rng(seed)
        bearings_rad = np.radians(np.arange(self.config.sectors) * self.config.sector_width_deg)
        self._dir_x = np.sin(bearings_rad)[:, None]  # east component (world x)
        self._dir_y = -np.cos(bearings_rad)[:, None]  # south component (world y): north is -y
        self._dir_x[np.abs(self._dir_x) < 1e-12] = 0.0
        self._dir_y[np.abs(self._dir_y) < 1e-12] = 0.0
        cell = world.cell_size_m
        # Consecutive crossings of one family are >= one cell apart along the beam, so this many
        # per family always reach past range_m.
        steps = np.arange(1, math.ceil(self.config.range_m / cell) + 2, dtype=float)[None, :]
        self._parallel_x = self._dir_x[:, 0] == 0  # beams that never cross a vertical cell line
        self._parallel_y = self._dir_y[:, 0] == 0
        with np.errstate(divide="ignore"):
            # metres along the beam per cell of x (of y), signed as the beam's direction
            self._beam_m_per_x = np.where(self._parallel_x[:, None], 0.0, cell / self._dir_x)
            self._beam_m_per_y = np.where(self._parallel_y[:, None], 0.0, cell / self._dir_y)
        self._steps_x = steps * np.sign(self._dir_x)
        self._steps_y = steps * np.sign(self._dir_y)
        self._beams = np.arange(self.config.sectors)
        # A border of -inf around the top heights: beams leaving the image hit nothing there.
        self._top_padded_m = np.pad(world.top_height_m.astype(np.float64), 1, constant_values=-np.inf).ravel()
        self._padded_cols = world.cols + 2

    @property
    def bearings_deg(self) -> np.ndarray:
        """Bearing of each sector from north, clockwise [deg]; float64 (sectors,)."""
        return np.arange(self.config.sectors) * self.config.sector_width_deg

    def sweep(self, x_m: float, y_m: float, alt_m: float) -> np.ndarray:
        """Distances [m] per sector from world-frame ``(x_m, y_m)`` at ``alt_m`` above origin alt.

        float64 (sectors,); ``np.inf`` where nothing is within ``range_m``; obstacles nearer
        than ``min_distance_m`` (the vehicle's own cell included) read ``min_distance_m``.
        """
        config, world = self.config, self.world
        gx, gy = x_m / world.cell_size_m, y_m / world.cell_size_m  # position in cells
        first_x = np.where(self._dir_x > 0, math.floor(gx), math.ceil(gx))
        first_y = np.where(self._dir_y > 0, math.floor(gy), math.ceil(gy))
        t_x = (first_x + self._steps_x - gx) * self._beam_m_per_x  # distance to each line crossed
        t_y = (first_y + self._steps_y - gy) * self._beam_m_per_y
        t_x[self._parallel_x] = np.inf
        t_y[self._parallel_y] = np.inf
        crossings = np.concatenate([np.zeros((config.sectors, 1)), t_x, t_y], axis=1)
        starts = np.minimum(np.sort(crossings, axis=1), config.range_m)  # segments past range: length 0
        seg_start, seg_end = starts[:, :-1], starts[:, 1:]
        middle_cells = 0.5 * (seg_start + seg_end) / world.cell_size_m
        col = np.clip(np.floor(gx + middle_cells * self._dir_x), -1, world.cols) + 1
        row = np.clip(np.floor(gy + middle_cells * self._dir_y), -1, world.rows) + 1
        cell_index = (row * self._padded_cols + col).astype(np.intp)
        hit = (seg_end - seg_start > ZERO_LENGTH_M) & (self._top_padded_m[cell_index] >= alt_m)
        first = np.argmax(hit, axis=1)
        distance_m = np.where(hit[self._beams, first], seg_start[self._beams, first], np.inf)
        if config.noise_std_m > 0:
            noise_m = self._rng.normal(0.0, config.noise_std_m, config.sectors)
            noisy_m = np.minimum(distance_m + noise_m, config.range_m)
            distance_m = np.where(np.isfinite(distance_m), noisy_m, np.inf)  # noise never invents a hit
        return np.maximum(distance_m, config.min_distance_m)
