"""Geodetic <-> local conversions about one origin, shared by the SITL and the companion.

A world is at most a few kilometres across, so a local tangent plane with the WGS-84 radii
of curvature at the origin (meridian radius M, prime-vertical radius N) is exact to well under
a centimetre per kilometre there, and it is linear, hence exactly invertible: a position sent
as lat/lon by the autopilot and turned back into metres by the companion lands where it was.
The rejected alternative, full ECEF/ENU transforms, costs trigonometry per point for no gain
at this scale.

Frames (metres):
- world frame: x east, y south, (0, 0) at the world's top-left corner, as the height map is
  drawn; z is height above the origin altitude.
- NED: north = -y, east = x, down = -z, same origin. MAVLink speaks NED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3


@dataclass(frozen=True)
class GeoFrame:
    """A local tangent plane at ``(lat0_deg, lon0_deg)``, altitudes relative to ``alt0_m`` AMSL."""

    lat0_deg: float
    lon0_deg: float
    alt0_m: float = 0.0

    @property
    def metres_per_deg_lat(self) -> float:
        s = math.sin(math.radians(self.lat0_deg))
        meridian_m = WGS84_A_M * (1 - WGS84_E2) / (1 - WGS84_E2 * s * s) ** 1.5
        return math.radians(1.0) * meridian_m

    @property
    def metres_per_deg_lon(self) -> float:
        phi = math.radians(self.lat0_deg)
        prime_vertical_m = WGS84_A_M / math.sqrt(1 - WGS84_E2 * math.sin(phi) ** 2)
        return math.radians(1.0) * prime_vertical_m * math.cos(phi)

    def ned_from_geodetic(self, lat_deg, lon_deg, alt_amsl_m):
        """(lat [deg], lon [deg], alt [m AMSL]) -> (north, east, down) [m]; scalars or arrays."""
        north = (np.asarray(lat_deg, dtype=float) - self.lat0_deg) * self.metres_per_deg_lat
        east = (np.asarray(lon_deg, dtype=float) - self.lon0_deg) * self.metres_per_deg_lon
        down = self.alt0_m - np.asarray(alt_amsl_m, dtype=float)
        return _unwrap(north), _unwrap(east), _unwrap(down)

    def geodetic_from_ned(self, north_m, east_m, down_m=0.0):
        """(north, east, down) [m] -> (lat [deg], lon [deg], alt [m AMSL]); scalars or arrays."""
        lat = self.lat0_deg + np.asarray(north_m, dtype=float) / self.metres_per_deg_lat
        lon = self.lon0_deg + np.asarray(east_m, dtype=float) / self.metres_per_deg_lon
        alt = self.alt0_m - np.asarray(down_m, dtype=float)
        return _unwrap(lat), _unwrap(lon), _unwrap(alt)


def ned_from_world_xy(x_m, y_m, z_m=0.0):
    """World frame (x east, y south, z up) -> NED, same origin."""
    return y_m * -1.0, x_m * 1.0, z_m * -1.0


def world_xy_from_ned(north_m, east_m, down_m=0.0):
    """NED -> world frame (x east, y south, z up), same origin."""
    return east_m * 1.0, north_m * -1.0, down_m * -1.0


def _unwrap(value: np.ndarray):
    return float(value) if value.ndim == 0 else value
