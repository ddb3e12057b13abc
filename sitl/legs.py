"""A straight leg to fly, and the setpoint that follows it: closest point plus along-leg velocity.

The setpoint's position part is the point of the leg closest to the vehicle, so it corrects
cross-track error only, and its velocity part (the feed-forward) sets the speed along the leg,
slowing at a constant deceleration where the leg must end at rest. The vehicle then flies the
line at the wanted speed whatever the position gain. The rejected alternative, a carrot point
running ahead of the vehicle, makes the speed depend on the controller's gain and overshoots
turns. A ``Leg`` works out its direction, length and speed once, when it is planned, because
it is followed every control step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.state import Setpoint, Vec3

_AT_REST = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Leg:
    """A straight line to fly in world NED [m], with what following it needs worked out once."""

    start_ned_m: Vec3
    end_ned_m: Vec3
    unit: Vec3  # direction, start to end
    length_m: float
    speed_m_s: float  # along the line: the horizontal and vertical limits applied
    stop_accel_m_s2: float | None  # slow down at this to arrive at rest; None: keep speed through the end
    yaw_rad: float | None  # facing along the line, or None for a (nearly) vertical leg

    @classmethod
    def between(
        cls,
        start: Vec3,
        end: Vec3,
        speed_xy_m_s: float,
        up_m_s: float,
        down_m_s: float,
        stop_accel_m_s2: float | None,
    ) -> Leg:
        """The leg from ``start`` to ``end`` at horizontal ``speed_xy_m_s``, climb and descent limited."""
        delta = (end[0] - start[0], end[1] - start[1], end[2] - start[2])
        length_m = math.sqrt(delta[0] ** 2 + delta[1] ** 2 + delta[2] ** 2)
        if length_m < 1e-6:
            return cls(start, end, (0.0, 0.0, 0.0), 0.0, 0.0, stop_accel_m_s2, None)
        unit = (delta[0] / length_m, delta[1] / length_m, delta[2] / length_m)
        horizontal = math.hypot(unit[0], unit[1])
        speed = speed_xy_m_s / horizontal if horizontal > 1e-9 else math.inf
        if unit[2] < -1e-9:
            speed = min(speed, up_m_s / -unit[2])
        elif unit[2] > 1e-9:
            speed = min(speed, down_m_s / unit[2])
        yaw_rad = math.atan2(unit[1], unit[0]) if horizontal * length_m > 1.0 else None
        return cls(start, end, unit, length_m, speed, stop_accel_m_s2, yaw_rad)

    def setpoint(self, position_ned_m: Vec3, yaw_rad: float) -> Setpoint:
        """Where to be and how fast, for a vehicle at ``position_ned_m``.

        Past the end: the end point, at rest, still facing ``yaw_rad``. On the leg: the closest
        point and the along-leg velocity, facing along the leg (``yaw_rad`` for a vertical one).
        """
        (sn, se, sd), (un, ue, ud), (hn, he, hd) = self.start_ned_m, self.unit, position_ned_m
        along_m = (hn - sn) * un + (he - se) * ue + (hd - sd) * ud
        if along_m >= self.length_m:
            return Setpoint(self.end_ned_m, _AT_REST, yaw_rad)
        if along_m < 0.0:
            along_m = 0.0
        speed = self.speed_m_s
        if self.stop_accel_m_s2 is not None:
            speed = min(speed, math.sqrt(2.0 * self.stop_accel_m_s2 * (self.length_m - along_m)))
        if self.yaw_rad is not None:
            yaw_rad = self.yaw_rad
        closest = (sn + un * along_m, se + ue * along_m, sd + ud * along_m)
        return Setpoint(closest, (un * speed, ue * speed, ud * speed), yaw_rad)
