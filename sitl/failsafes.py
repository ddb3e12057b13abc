"""The failsafe decisions a PX4 user expects, as data: the geofence, battery stages, and what each
failsafe parameter value asks for.

The autopilot (``sitl.autopilot``) detects the condition and carries out the answer (a
STATUSTEXT, a mode change); this module only says what the answer is, so the tables can be
read against PX4's parameter documentation in one place and tested without flying. The
parameter values keep PX4's numbers (``GF_ACTION``, ``COM_LOW_BAT_ACT``, ``COM_OBL_RC_ACT``),
named by the IntEnums below. Rejected alternative: the if/elif chains and inline dicts keyed
by bare ints that the autopilot had, where a value's meaning was only in a comment.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from sitl.mav_enums import FlightMode, MavSeverity
from sitl.state import Vec3


@dataclass(frozen=True)
class FenceBox:
    """The geofence: a box in world NED [m]; ``alt_max_m`` is height above the world origin (up)."""

    north_min_m: float
    north_max_m: float
    east_min_m: float
    east_max_m: float
    alt_max_m: float

    def contains(self, position_ned_m: Vec3) -> bool:
        north, east, down = position_ned_m
        return self.contains_xy(north, east) and -down <= self.alt_max_m

    def contains_xy(self, north_m: float, east_m: float) -> bool:
        return (
            self.north_min_m <= north_m <= self.north_max_m and self.east_min_m <= east_m <= self.east_max_m
        )


@dataclass(frozen=True)
class FailsafeResponse:
    """What a failsafe does: switch to ``mode`` (None: warn only), said as ``doing`` in its STATUSTEXT."""

    mode: FlightMode | None
    doing: str


HOLD = FailsafeResponse(FlightMode.AUTO_LOITER, "holding")
RETURN = FailsafeResponse(FlightMode.AUTO_RTL, "returning")
LAND = FailsafeResponse(FlightMode.AUTO_LAND, "landing")
WARN = FailsafeResponse(None, "")


class GeofenceAction(IntEnum):
    """GF_ACTION (PX4's 4, flight termination, is not offered)."""

    NONE = 0
    WARNING = 1
    HOLD = 2
    RETURN = 3
    LAND = 5


GEOFENCE_RESPONSES: dict[GeofenceAction, FailsafeResponse] = {
    GeofenceAction.WARNING: WARN,
    GeofenceAction.HOLD: HOLD,
    GeofenceAction.RETURN: RETURN,
    GeofenceAction.LAND: LAND,
}
"""A breach under each GF_ACTION; NONE is absent: it says nothing."""


class OffboardLossAction(IntEnum):
    """COM_OBL_RC_ACT. With no sticks, the position, altitude, manual and hold answers all hold."""

    POSITION = 0
    ALTITUDE = 1
    MANUAL = 2
    RETURN = 3
    LAND = 4
    HOLD = 5


def offboard_loss_response(action: int) -> FailsafeResponse:
    """What losing the offboard setpoints does under COM_OBL_RC_ACT = ``action``."""
    if action == OffboardLossAction.RETURN:
        return RETURN
    if action == OffboardLossAction.LAND:
        return LAND
    return HOLD


class BatteryStage(IntEnum):
    """How far the pack has fallen: each stage is reached once per flight, in order."""

    OK = 0
    LOW = 1  # remaining <= BAT_LOW_THR
    CRITICAL = 2  # remaining <= BAT_CRIT_THR
    EMERGENCY = 3  # remaining <= BAT_EMERGEN_THR

    @property
    def label(self) -> str:
        """The word PX4's "<label> battery level" warning uses."""
        return self.name.capitalize()

    @property
    def severity(self) -> MavSeverity:
        return _STAGE_SEVERITY[self]


_STAGE_SEVERITY = {
    BatteryStage.OK: MavSeverity.INFO,
    BatteryStage.LOW: MavSeverity.WARNING,
    BatteryStage.CRITICAL: MavSeverity.CRITICAL,
    BatteryStage.EMERGENCY: MavSeverity.EMERGENCY,
}


class LowBatteryAction(IntEnum):
    """COM_LOW_BAT_ACT."""

    WARNING = 0
    RETURN_THEN_LAND = 1  # RTL at low, land at critical
    LAND = 2  # land at low
    RETURN_AT_CRITICAL = 3  # RTL at critical, land at emergency


BATTERY_MODES: dict[tuple[BatteryStage, LowBatteryAction], FlightMode] = {
    (BatteryStage.LOW, LowBatteryAction.RETURN_THEN_LAND): FlightMode.AUTO_RTL,
    (BatteryStage.LOW, LowBatteryAction.LAND): FlightMode.AUTO_LAND,
    (BatteryStage.CRITICAL, LowBatteryAction.RETURN_THEN_LAND): FlightMode.AUTO_LAND,
    (BatteryStage.CRITICAL, LowBatteryAction.LAND): FlightMode.AUTO_LAND,
    (BatteryStage.CRITICAL, LowBatteryAction.RETURN_AT_CRITICAL): FlightMode.AUTO_RTL,
    (BatteryStage.EMERGENCY, LowBatteryAction.RETURN_THEN_LAND): FlightMode.AUTO_LAND,
    (BatteryStage.EMERGENCY, LowBatteryAction.LAND): FlightMode.AUTO_LAND,
    (BatteryStage.EMERGENCY, LowBatteryAction.RETURN_AT_CRITICAL): FlightMode.AUTO_LAND,
}
"""The mode each stage asks for under each COM_LOW_BAT_ACT; a missing pair only warns."""


def battery_stage(remaining: float, low: float, critical: float, emergency: float) -> BatteryStage:
    """The stage of a pack with ``remaining`` charge (fraction) against the three thresholds."""
    return BatteryStage(sum(1 for threshold in (low, critical, emergency) if remaining <= threshold))
