"""What the autopilot tells its MAVLink adapter: command outcomes, home, and the event queue.

The autopilot core does no I/O, so everything a client must hear about (a mode change, a
refusal's reason, arming, the landed state, a new home) is queued as one of these frozen
dataclasses and drained by the adapter, which turns each into its MAVLink message. The
rejected alternative, callbacks into the adapter, would make the core's order of effects
depend on the adapter and need a fake adapter in every test. Mission events come from the
navigator (``sitl.mission``) and travel in the same queue.
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl.mav_enums import FlightMode, MavLandedState, MavResult, MavSeverity
from sitl.mission import MissionCurrentChanged, MissionItemReached
from sitl.state import Vec3


@dataclass(frozen=True)
class HomePosition:
    """Home in world NED [m] and geodetic (deg, m AMSL), as HOME_POSITION carries it."""

    position_ned_m: Vec3
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


@dataclass(frozen=True)
class CommandOutcome:
    """COMMAND_ACK's result, and why (the reason is also queued as a StatusText event)."""

    result: MavResult
    text: str = ""


@dataclass(frozen=True)
class StatusText:
    """A STATUSTEXT to send."""

    severity: MavSeverity
    text: str


@dataclass(frozen=True)
class ModeChanged:
    """The flight mode changed (HEARTBEAT.custom_mode)."""

    mode: FlightMode
    previous: FlightMode


@dataclass(frozen=True)
class Armed:
    """The vehicle armed (HEARTBEAT's armed flag)."""


@dataclass(frozen=True)
class Disarmed:
    """The vehicle disarmed, and why (commanded, auto disarm after landing, crash)."""

    reason: str


@dataclass(frozen=True)
class LandedStateChanged:
    """EXTENDED_SYS_STATE.landed_state changed."""

    landed_state: MavLandedState


@dataclass(frozen=True)
class HomeChanged:
    """A new home (HOME_POSITION is sent again)."""

    home: HomePosition


AutopilotEvent = (
    StatusText
    | ModeChanged
    | Armed
    | Disarmed
    | LandedStateChanged
    | HomeChanged
    | MissionItemReached
    | MissionCurrentChanged
)
