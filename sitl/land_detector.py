"""PX4's land detector, reduced to what the simulated truth needs: in the air or on the ground.

Takeoff is detected as soon as the vehicle is off the ground and higher than
``TAKEOFF_DETECT_HEIGHT_M``; a landing when it has been near the ground (touching it, or
lower than ``LAND_DETECT_HEIGHT_M``) and slow for ``LAND_DETECT_TIME_S``. The time condition
is what keeps a fast descent through the last decimetres, or a bounce, from counting as a
landing. PX4's detector works on estimated states with its own thresholds per stage (ground
contact, maybe landed, landed); with true states one stage is enough, and a separate class
lets the autopilot's failsafes and auto-disarm read one answer.
"""

from __future__ import annotations

import math
from enum import Enum

from sitl.state import VehicleState

TAKEOFF_DETECT_HEIGHT_M = 0.5
LAND_DETECT_HEIGHT_M = 0.3
LAND_DETECT_VERTICAL_M_S = 0.5
LAND_DETECT_HORIZONTAL_M_S = 1.0
LAND_DETECT_TIME_S = 1.0
"""Land detector: near the ground (or touching it), slow, for this long."""


class GroundTransition(Enum):
    """What one ``LandDetector.update`` saw happen."""

    NONE = "none"
    TAKEOFF = "takeoff"
    LANDING = "landing"


class LandDetector:
    """In the air or not, from one vehicle's states; times are sim seconds."""

    def __init__(self) -> None:
        self._in_air = False
        self._candidate_since_s: float | None = None
        self._landed_at_s: float | None = None

    @property
    def in_air(self) -> bool:
        return self._in_air

    @property
    def landed_at_s(self) -> float | None:
        """When the last landing was detected (None: none since takeoff, or since ``forget_landing``)."""
        return self._landed_at_s

    def update(self, state: VehicleState, now_s: float) -> GroundTransition:
        """Look at one state; a takeoff or a landing is reported once, when it is detected."""
        if not self._in_air:
            if not state.on_ground and state.height_above_ground_m > TAKEOFF_DETECT_HEIGHT_M:
                self._in_air = True
                self._candidate_since_s = None
                self._landed_at_s = None
                return GroundTransition.TAKEOFF
            return GroundTransition.NONE
        vn, ve, vd = state.velocity_ned_m_s
        near_ground = state.on_ground or state.height_above_ground_m < LAND_DETECT_HEIGHT_M
        slow = abs(vd) < LAND_DETECT_VERTICAL_M_S and math.hypot(vn, ve) < LAND_DETECT_HORIZONTAL_M_S
        if not (near_ground and slow):
            self._candidate_since_s = None
            return GroundTransition.NONE
        if self._candidate_since_s is None:
            self._candidate_since_s = now_s
        if now_s - self._candidate_since_s >= LAND_DETECT_TIME_S:
            self._in_air = False
            self._landed_at_s = now_s
            return GroundTransition.LANDING
        return GroundTransition.NONE

    def forget_landing(self) -> None:
        """Arming starts a new flight: the last landing no longer counts for auto-disarm."""
        self._landed_at_s = None

    def put_down(self) -> None:
        """The vehicle is down without a detected landing (it crashed): on the ground from now."""
        self._in_air = False
