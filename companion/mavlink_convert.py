"""The companion's side of the MAVLink wire: every field conversion, once (STYLE.md, habit 4).

MAVSDK's direct-MAVLink plugin hands us messages as JSON field maps in wire units (degE7,
mm, cm/s, cm, µs). These functions turn them into SI dataclasses and reject what cannot be
used (missing fields, NaN, impossible values) with ``TelemetryError``, so the vehicle link
can count and drop a bad message instead of feeding it to the map.

Only two messages are read this way: GLOBAL_POSITION_INT, because its ``time_boot_ms`` is the
autopilot's clock (MAVSDK's Position has no timestamp), and OBSTACLE_DISTANCE, the range sweep,
which MAVSDK has no plugin for. Everything else comes through MAVSDK's typed plugins.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass

import numpy as np

UINT16_MAX = 65535
MAV_FRAME_GLOBAL = 0
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_BODY_FRD = 12


class TelemetryError(ValueError):
    """A MAVLink message whose fields cannot be turned into a usable measurement."""


@dataclass(frozen=True)
class Pose:
    """The vehicle's fused position at autopilot time ``time_ms`` (GLOBAL_POSITION_INT)."""

    time_ms: int
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    relative_alt_m: float
    velocity_ned_m_s: tuple[float, float, float]
    heading_deg: float | None  # None when the autopilot does not know it


@dataclass(frozen=True)
class Sweep:
    """One 360° range sweep (OBSTACLE_DISTANCE), north-aligned, in metres.

    ``distances_m[k]`` is the range along bearing ``angle_offset_deg + k·increment_deg``
    (from north, clockwise); ``np.inf`` means nothing within ``max_m``; ``np.nan`` means the
    sector has no reading (UINT16_MAX on the wire).
    """

    time_ms: int
    distances_m: np.ndarray
    increment_deg: float
    angle_offset_deg: float
    min_m: float
    max_m: float


def parse_fields(fields_json: str, name: str) -> dict:
    """The field map of a direct-MAVLink message, or ``TelemetryError`` naming the message."""
    try:
        fields = json.loads(fields_json)
    except json.JSONDecodeError as err:
        raise TelemetryError(f"{name}: fields are not JSON ({err.msg})") from err
    if not isinstance(fields, dict):
        raise TelemetryError(f"{name}: fields are not a JSON object")
    return fields


def pose_from_global_position_int(fields: dict) -> Pose:
    """GLOBAL_POSITION_INT (degE7, mm, cm/s, cdeg) -> ``Pose`` in degrees, metres, m/s."""
    lat = _number(fields, "lat", "GLOBAL_POSITION_INT") / 1e7
    lon = _number(fields, "lon", "GLOBAL_POSITION_INT") / 1e7
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise TelemetryError(f"GLOBAL_POSITION_INT: lat/lon out of range ({lat}, {lon})")
    hdg = _number(fields, "hdg", "GLOBAL_POSITION_INT")
    return Pose(
        time_ms=int(_number(fields, "time_boot_ms", "GLOBAL_POSITION_INT")),
        lat_deg=lat,
        lon_deg=lon,
        alt_amsl_m=_number(fields, "alt", "GLOBAL_POSITION_INT") / 1000.0,
        relative_alt_m=_number(fields, "relative_alt", "GLOBAL_POSITION_INT") / 1000.0,
        velocity_ned_m_s=tuple(_number(fields, k, "GLOBAL_POSITION_INT") / 100.0 for k in ("vx", "vy", "vz")),
        heading_deg=None if hdg == UINT16_MAX else hdg / 100.0,
    )


def sweep_from_obstacle_distance(fields: dict) -> Sweep:
    """OBSTACLE_DISTANCE (cm, µs) -> ``Sweep`` in metres, north-aligned.

    Per the MAVLink spec a distance of ``max_distance + 1`` means "no obstacle", UINT16_MAX
    "unknown", and values below ``min_distance`` are invalid (treated as unknown). Only
    north-aligned frames (GLOBAL/LOCAL_NED) are accepted: a body-frame sweep would need the
    heading at the sweep time, which this project's autopilots never send.
    """
    name = "OBSTACLE_DISTANCE"
    raw = fields.get("distances")
    if not isinstance(raw, list) or not raw or len(raw) > 72:
        raise TelemetryError(f"{name}: distances must be a list of 1..72 values, got {raw!r:.60}")
    distances_cm = np.asarray(raw, dtype=np.float64)
    frame = int(_number(fields, "frame", name)) if "frame" in fields else MAV_FRAME_GLOBAL
    if frame not in (MAV_FRAME_GLOBAL, MAV_FRAME_LOCAL_NED):
        raise TelemetryError(f"{name}: frame {frame} is not north-aligned")
    min_cm = _number(fields, "min_distance", name)
    max_cm = _number(fields, "max_distance", name)
    if not 0 <= min_cm < max_cm:
        raise TelemetryError(f"{name}: min_distance {min_cm} / max_distance {max_cm} are inconsistent")
    increment = _number(fields, "increment_f", name) if fields.get("increment_f") else 0.0
    if increment <= 0:
        increment = _number(fields, "increment", name)
    if increment <= 0:
        increment = 360.0 / len(raw)
    metres = distances_cm / 100.0
    metres[distances_cm == max_cm + 1] = np.inf
    metres[(distances_cm == UINT16_MAX) | (distances_cm < min_cm) | (distances_cm > max_cm + 1)] = np.nan
    return Sweep(
        time_ms=int(_number(fields, "time_usec", name) // 1000),
        distances_m=metres,
        increment_deg=float(increment),
        angle_offset_deg=_number(fields, "angle_offset", name) if "angle_offset" in fields else 0.0,
        min_m=min_cm / 100.0,
        max_m=max_cm / 100.0,
    )


def timesync_from_fields(fields: dict) -> tuple[int, int]:
    """TIMESYNC -> (``tc1``, ``ts1``) [ns], as whole numbers: a float would round the low digits that
    tell requests apart (``companion.link_lag``)."""
    values = tuple(fields.get(key) for key in ("tc1", "ts1"))
    if not all(type(value) is int for value in values):
        raise TelemetryError(f"TIMESYNC: tc1 and ts1 must be integers, got {values!r:.60}")
    return values


def _number(fields: dict, key: str, name: str) -> float:
    """A finite number field as a float (a bool is not a number here; its type is not int)."""
    value = fields.get(key)
    if type(value) is float or type(value) is int:
        number = float(value) if abs(value) <= sys.float_info.max else math.inf  # no OverflowError
        if math.isfinite(number):
            return number
    raise TelemetryError(f"{name}: field {key} is missing or not a finite number ({value!r:.40})")
