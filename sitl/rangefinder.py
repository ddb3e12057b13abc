"""The simulated 360° range sweep (thesis Appendix A, command 22) against terrain and buildings.

A sweep casts ``sectors`` horizontal beams at the vehicle's altitude; sector ``k`` points at
bearing ``k · 360 / sectors`` degrees from north, clockwise (north-aligned, as MAVLink's
OBSTACLE_DISTANCE with ``MAV_FRAME_GLOBAL`` and zero angle offset). A beam stops at the first
cell whose top height reaches the beam's altitude; beyond the image's edge nothing is hit.

The traversal is ``maps.raycast.BeamCaster`` (exact, one numba kernel over the beams; the mapping
benchmark casts the same fan against a boolean ground truth); this module adds what makes it a
sensor: the reading nearest the vehicle, seeded Gaussian noise, and the world's heights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from maps.raycast import BeamCaster
from maps.world import World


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
        self._caster = BeamCaster(world.grid_spec, self.config.sectors, self.config.range_m)
        self._top_padded_m = self._caster.padded(world.top_height_m, outside=-np.inf)

    @property
    def bearings_deg(self) -> np.ndarray:
        """Bearing of each sector from north, clockwise [deg]; float64 (sectors,)."""
        return np.arange(self.config.sectors) * self.config.sector_width_deg

    def sweep(self, x_m: float, y_m: float, alt_m: float) -> np.ndarray:
        """Distances [m] per sector from world-frame ``(x_m, y_m)`` at ``alt_m`` above origin alt.

        float64 (sectors,); ``np.inf`` where nothing is within ``range_m``; obstacles nearer
        than ``min_distance_m`` (the vehicle's own cell included) read ``min_distance_m``.
        """
        config = self.config
        distance_m = self._caster.cast(self._top_padded_m, x_m, y_m, alt_m)
        if config.noise_std_m > 0:
            noise_m = self._rng.normal(0.0, config.noise_std_m, config.sectors)
            noisy_m = np.minimum(distance_m + noise_m, config.range_m)
            distance_m = np.where(np.isfinite(distance_m), noisy_m, np.inf)  # noise never invents a hit
        return np.maximum(distance_m, config.min_distance_m)
