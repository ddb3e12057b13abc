"""The data that passes between a vehicle's physics, its controller and its autopilot.

Every position here is in the world NED frame of ``maps.geo`` (origin at the world's
top-left corner at the origin altitude), so the world process, collision checks and sensors
need no per-vehicle offsets; the MAVLink adapter alone turns positions into each vehicle's
own home-relative LOCAL_POSITION_NED and into lat/lon. Vectors are plain tuples: small,
immutable and cheaper than numpy arrays at three elements.
"""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class VehicleState:
    """What the vehicle's physics says at one instant (the simulated truth, not an estimate)."""

    time_s: float  # sim time
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    attitude_rpy_rad: Vec3  # roll, pitch, yaw (yaw from north, clockwise)
    angular_rate_frd_rad_s: Vec3  # body rates p, q, r
    on_ground: bool
    height_above_ground_m: float


@dataclass(frozen=True)
class Setpoint:
    """What the autopilot asks of the controller, PX4 trajectory-setpoint style.

    Any axis of ``position_ned_m`` may be NaN to leave it to ``velocity_ned_m_s`` (which is
    then the commanded velocity, otherwise a feed-forward). ``idle`` spins the motors down
    (disarmed or landed).
    """

    position_ned_m: Vec3 | None = None
    velocity_ned_m_s: Vec3 | None = None
    yaw_rad: float | None = None
    idle: bool = False


IDLE = Setpoint(idle=True)
