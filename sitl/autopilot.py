"""The PX4-style autopilot of one vehicle: the commander (arming, commands, flight modes) and the
setpoints each mode flies.

A pure state machine. The world loop calls ``update(state, battery, now_s)`` every control
step and gives the returned ``Setpoint`` to the controller; the MAVLink adapter calls
``handle_command`` / ``set_mission`` / ``offboard_setpoint`` as messages arrive and relays
``drain_events()`` as STATUSTEXT, MISSION_ITEM_REACHED, MISSION_CURRENT, HEARTBEAT changes.
Time is always passed in (sim seconds); nothing here reads a clock or does I/O, so every mode
transition is testable with a point-mass vehicle in milliseconds.

Behaviour follows what PX4 users expect (see docs/autopilot.md): takeoff is a mode that
climbs once armed; a mission flies straight legs at cruise speed with velocity feed-forward,
passing through intermediate waypoints and slowing only where it must stop; RTL climbs to
RTL_RETURN_ALT, flies home and lands; auto-disarm follows COM_DISARM_LAND after a landing.
Failsafes (battery, offboard loss, geofence) switch mode and say why in a STATUSTEXT.

The jobs around the commander live in their own modules, each testable alone:
``sitl.mission`` (items, validation, the navigator that walks a mission), ``sitl.legs`` (a
straight leg and the setpoint that follows it), ``sitl.land_detector`` (in the air or not),
``sitl.failsafes`` (the geofence and what each failsafe parameter asks for) and
``sitl.autopilot_events`` (what the adapter is told). This module re-exports the names that
used to be defined here (``__all__``), so ``from sitl.autopilot import FenceBox`` keeps working.
Rejected alternative: the one 1000-line class the autopilot was, where the land detector's
timers and the failsafe tables sat among the command handlers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from enum import Enum
from typing import Protocol

from maps.geo import GeoFrame
from sitl.autopilot_events import (
    Armed,
    AutopilotEvent,
    CommandOutcome,
    Disarmed,
    HomeChanged,
    HomePosition,
    LandedStateChanged,
    ModeChanged,
    StatusText,
)
from sitl.failsafes import (
    BATTERY_MODES,
    GEOFENCE_RESPONSES,
    BatteryStage,
    FenceBox,
    battery_stage,
    offboard_loss_response,
)
from sitl.land_detector import (
    LAND_DETECT_HEIGHT_M,
    LAND_DETECT_HORIZONTAL_M_S,
    LAND_DETECT_TIME_S,
    LAND_DETECT_VERTICAL_M_S,
    TAKEOFF_DETECT_HEIGHT_M,
    GroundTransition,
    LandDetector,
)
from sitl.legs import Leg
from sitl.mav_enums import (
    ARM_DISARM_FORCE_MAGIC,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    FlightMode,
    MavCmd,
    MavFrame,
    MavLandedState,
    MavMissionResult,
    MavResult,
    MavSeverity,
    MavState,
    MissionState,
    UnknownFlightMode,
)
from sitl.mission import (
    HORIZONTAL_SPEED_TYPES,
    MAX_ABS_ALT_M,
    MAX_SPEED_M_S,
    RELATIVE_FRAMES,
    SPEED_DEFAULT,
    SPEED_NO_CHANGE,
    SPEED_TYPES,
    Mission,
    MissionCurrentChanged,
    MissionItem,
    MissionItemReached,
    MissionRejected,
    NavAction,
    NavContext,
    Navigator,
    NavTarget,
    SpeedRequested,
)
from sitl.params import ParamSet
from sitl.state import IDLE, Setpoint, Vec3, VehicleState

__all__ = [  # the names other modules import from here, wherever they are defined now
    "HOLD_MODES",
    "LAND_DETECT_HEIGHT_M",
    "LAND_DETECT_HORIZONTAL_M_S",
    "LAND_DETECT_TIME_S",
    "LAND_DETECT_VERTICAL_M_S",
    "TAKEOFF_DETECT_HEIGHT_M",
    "Armed",
    "Autopilot",
    "AutopilotEvent",
    "BatteryLike",
    "CommandOutcome",
    "Disarmed",
    "FenceBox",
    "HomeChanged",
    "HomePosition",
    "LandedStateChanged",
    "Leg",
    "MissionCurrentChanged",
    "MissionItemReached",
    "ModeChanged",
    "RtlPhase",
    "StatusText",
]

OFFBOARD_STREAM_WINDOW_S = 0.5
"""OFFBOARD is refused unless a setpoint arrived within this many sim seconds."""

FENCE_CEILING_MARGIN_M = 2.0
"""RTL's return altitude stays this far below the geofence ceiling."""

LAND_APPROACH_RADIUS_M = 2.0
"""A LAND item with a position descends once this close to it horizontally."""

CommandParams = tuple[float, float, float, float, float, float, float]
"""A command's p1..p7 as ``handle_command`` pads them (NaN for a missing one)."""
CommandHandler = Callable[[CommandParams, float, int], CommandOutcome]

HOLD_MODES = frozenset(
    {FlightMode.MANUAL, FlightMode.ALTCTL, FlightMode.POSCTL, FlightMode.AUTO_READY, FlightMode.AUTO_LOITER}
)


class BatteryLike(Protocol):
    """What the autopilot reads of ``sitl.energy.BatteryState``."""

    remaining: float
    voltage_v: float
    current_a: float


class RtlPhase(Enum):
    """Where an RTL is: climbing to the return altitude, flying home at it, landing there."""

    CLIMB = "climb"
    RETURN = "return"
    LAND = "land"


class _Phase(Enum):
    """What the current setpoint is doing, for MAV_LANDED_STATE."""

    FLYING = "flying"
    TAKEOFF = "takeoff"
    LANDING = "landing"


def _distance_xy_m(a: Vec3, b: Vec3) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _whole(value: float) -> bool:
    return math.isfinite(value) and value == int(value)


class Autopilot:
    """One vehicle's autopilot. See the module docstring; positions are world NED [m]."""

    def __init__(self, params: ParamSet, geo: GeoFrame, home_ned_m: Vec3, fence: FenceBox | None = None):
        self._params = params
        self._geo = geo
        self._home = self._home_at(home_ned_m)
        self._fence = fence
        self._mode = FlightMode.AUTO_LOITER
        self._armed = False
        self._crash_reason: str | None = None
        self._land_detector = LandDetector()
        self._landed_state = MavLandedState.ON_GROUND
        self._flew_since_arm = False
        self._state: VehicleState | None = None
        self._battery: BatteryLike | None = None
        self._battery_stage = BatteryStage.OK  # latched: each stage fires once
        self._battery_thresholds: tuple[int, tuple[float, float, float]] | None = None
        self._navigator = Navigator()
        self._cruise_override_m_s: float | None = None
        self._offboard_setpoint: Setpoint | None = None
        self._offboard_last_s: float | None = None
        self._fence_breached = False
        self._last_inside_ned_m: Vec3 | None = None
        self._yaw_rad = 0.0
        self._events: list[AutopilotEvent] = []
        self._phase = _Phase.FLYING
        self._command_handlers = self._command_table()
        self._nav_context_cache: tuple[tuple[int, HomePosition], NavContext] | None = None
        self._reset_plan()

    # ----------------------------------------------------------------- read-only state

    @property
    def mode(self) -> FlightMode:
        return self._mode

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def is_crashed(self) -> bool:
        return self._crash_reason is not None

    @property
    def in_air(self) -> bool:
        return self._land_detector.in_air

    @property
    def landed_state(self) -> MavLandedState:
        return self._landed_state

    @property
    def system_status(self) -> MavState:
        if self._crash_reason is not None:
            return MavState.EMERGENCY
        if not self._armed:
            return MavState.STANDBY
        critical = self._battery_stage >= BatteryStage.CRITICAL or self._fence_breached
        return MavState.CRITICAL if critical else MavState.ACTIVE

    @property
    def mission(self) -> Mission:
        return self._navigator.mission

    @property
    def mission_current(self) -> int:
        return self._navigator.current

    @property
    def mission_state(self) -> MissionState:
        return self._navigator.state

    @property
    def home(self) -> HomePosition:
        return self._home

    @property
    def fence(self) -> FenceBox | None:
        return self._fence

    @property
    def params(self) -> ParamSet:
        return self._params

    @property
    def cruise_speed_m_s(self) -> float:
        speed = self._cruise_override_m_s or self._params.get("MPC_XY_CRUISE")
        return min(speed, self._params.get("MPC_XY_VEL_MAX"))

    def drain_events(self) -> list[AutopilotEvent]:
        """Everything that happened since the last call, oldest first."""
        events, self._events = self._events, []
        return events

    # ----------------------------------------------------------------- inputs

    def handle_command(
        self, command: int, params: tuple[float, ...], now_s: float, frame: int = MavFrame.GLOBAL
    ) -> CommandOutcome:
        """Answer one COMMAND_LONG/COMMAND_INT (params p1..p7; p5/p6 as degrees, p7 in ``frame``).

        Never raises on bad input: unknown commands are UNSUPPORTED, bad parameters DENIED.
        """
        p = tuple(float(v) for v in params[:7]) + (math.nan,) * max(0, 7 - len(params))
        handler = self._command_handlers.get(command)
        if handler is None:
            return CommandOutcome(MavResult.UNSUPPORTED, f"command {command} not supported")
        return handler(p, now_s, frame)

    def set_mission(self, items: Sequence[MissionItem]) -> MavMissionResult:
        """Replace the mission (validated as a whole). In mission mode the new one is flown at once."""
        try:
            mission = Mission.of(items)
        except MissionRejected as error:
            self._say(MavSeverity.WARNING, f"Mission rejected: {error}")
            return error.result
        outside = self._first_item_outside_fence(mission)
        if outside is not None:
            self._say(MavSeverity.WARNING, f"Mission rejected: item {outside} outside the geofence")
            return MavMissionResult.DENIED
        self._navigator.replace(mission)
        if self._mode is FlightMode.AUTO_MISSION and self._crash_reason is None:
            self._navigator.start()  # in mission mode a new mission is flown at once, finished or not
        self._replan_mission()
        return MavMissionResult.ACCEPTED

    def clear_mission(self) -> None:
        self._navigator.replace(Mission())
        self._replan_mission()

    def set_mission_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT; False when there is no such item."""
        changed = self._navigator.set_current(seq)
        if changed:
            self._replan_mission()
        return changed

    def _replan_mission(self) -> None:
        """The mission or its current item changed: the next leg starts where the vehicle is."""
        self._nav_seq = None
        self._nav_target = None
        self._mission_takeoff_leg = None
        self._forward_navigator_events()

    def offboard_setpoint(self, setpoint: Setpoint, now_s: float) -> None:
        """A SET_POSITION_TARGET_* already converted to world NED; flown only in OFFBOARD."""
        self._offboard_setpoint = setpoint
        self._offboard_last_s = now_s

    def crashed(self, reason: str, now_s: float) -> None:
        """The world saw this vehicle collide: its flight is over."""
        if self._crash_reason is not None:
            return
        self._crash_reason = reason
        self._say(MavSeverity.CRITICAL, f"Crash detected: {reason}")
        if self._armed:
            self._disarm(f"crash: {reason}")
        self._land_detector.put_down()
        self._set_landed_state(MavLandedState.ON_GROUND)

    def update(self, state: VehicleState, battery: BatteryLike, now_s: float) -> Setpoint:
        """One control step: detect takeoff/landing, run failsafes, fly the mode; the setpoint to track."""
        if self._state is None:
            self._yaw_rad = state.attitude_rpy_rad[2]
        self._state = state
        self._battery = battery
        if self._crash_reason is not None:
            return IDLE
        self._detect_takeoff_and_landing(state, now_s)
        self._check_battery(battery)
        if self._armed and self._land_detector.in_air:
            self._check_fence(state)
        if self._armed and self._mode is FlightMode.OFFBOARD:
            self._check_offboard_loss(now_s)
        self._phase = _Phase.FLYING
        setpoint = self._fly(state, now_s) if self._armed else IDLE
        self._update_landed_state()
        self._auto_disarm(now_s)
        self._forward_navigator_events()
        return setpoint

    # ----------------------------------------------------------------- commands

    def _command_table(self) -> dict[int, CommandHandler]:
        return {
            MavCmd.COMPONENT_ARM_DISARM: self._cmd_arm_disarm,
            MavCmd.NAV_TAKEOFF: self._cmd_takeoff,
            MavCmd.NAV_LAND: self._cmd_land,
            MavCmd.NAV_RETURN_TO_LAUNCH: self._cmd_rtl,
            MavCmd.DO_SET_MODE: self._cmd_set_mode,
            MavCmd.MISSION_START: self._cmd_mission_start,
            MavCmd.DO_REPOSITION: self._cmd_reposition,
            MavCmd.DO_CHANGE_SPEED: self._cmd_change_speed,
            MavCmd.DO_SET_HOME: self._cmd_set_home,
        }

    def _refuse(self, result: MavResult, text: str) -> CommandOutcome:
        self._say(MavSeverity.CRITICAL if result is MavResult.DENIED else MavSeverity.WARNING, text)
        return CommandOutcome(result, text)

    def _cmd_arm_disarm(self, p: CommandParams, now_s: float, frame: int) -> CommandOutcome:
        force = p[1] == ARM_DISARM_FORCE_MAGIC
        if p[0] == 1.0:
            return self._arm(force)
        if p[0] == 0.0:
            if not self._armed:
                return CommandOutcome(MavResult.ACCEPTED, "already disarmed")
            if self.in_air and not force:
                return self._refuse(MavResult.DENIED, "Disarming denied: not landed")
            self._disarm("forced in air" if self.in_air else "commanded")
            return CommandOutcome(MavResult.ACCEPTED)
        return self._refuse(MavResult.DENIED, f"Arming denied: param1 {p[0]} is neither 0 nor 1")

    def _arm(self, force: bool) -> CommandOutcome:
        if self._crash_reason is not None:
            return self._refuse(MavResult.DENIED, f"Arming denied: vehicle crashed ({self._crash_reason})")
        if self._armed:
            return CommandOutcome(MavResult.ACCEPTED, "already armed")
        if self._state is None or self._battery is None:
            return self._refuse(MavResult.TEMPORARILY_REJECTED, "Arming denied: system not ready")
        if not force and self._battery.remaining <= self._params.get("BAT_LOW_THR"):
            return self._refuse(
                MavResult.DENIED,
                f"Arming denied: battery low ({self._battery.remaining * 100:.0f}% remaining)",
            )
        self._armed = True
        self._flew_since_arm = self.in_air
        self._land_detector.forget_landing()
        self._events.append(Armed())
        self._say(MavSeverity.INFO, "Armed")
        return CommandOutcome(MavResult.ACCEPTED)

    def _disarm(self, reason: str) -> None:
        self._armed = False
        self._flew_since_arm = False
        self._events.append(Disarmed(reason))
        self._say(MavSeverity.INFO, f"Disarmed ({reason})")

    def _not_flyable(self) -> CommandOutcome | None:
        if self._crash_reason is not None:
            return self._refuse(MavResult.DENIED, f"Command denied: vehicle crashed ({self._crash_reason})")
        return None

    def _cmd_takeoff(self, p: CommandParams, now_s: float, frame: int) -> CommandOutcome:
        refusal = self._not_flyable() or self._check_lat_lon(p[4], p[5], "Takeoff")
        if refusal:
            return refusal
        if math.isnan(p[6]):
            alt_amsl_m = self._home.alt_amsl_m + self._params.get("MIS_TAKEOFF_ALT")
        else:
            alt_amsl_m = self._alt_amsl(p[6], frame)
            if not math.isfinite(alt_amsl_m) or abs(alt_amsl_m) > MAX_ABS_ALT_M:
                return self._refuse(MavResult.DENIED, f"Takeoff denied: altitude {p[6]} invalid")
            if alt_amsl_m <= self._home.alt_amsl_m:
                return self._refuse(
                    MavResult.DENIED, f"Takeoff denied: altitude {alt_amsl_m:.1f} m AMSL below home"
                )
        self._set_mode(FlightMode.AUTO_TAKEOFF)
        self._takeoff_down_m = self._geo.alt0_m - alt_amsl_m
        return CommandOutcome(MavResult.ACCEPTED)

    def _cmd_land(self, p: CommandParams, now_s: float, frame: int) -> CommandOutcome:
        refusal = self._not_flyable() or self._check_lat_lon(p[4], p[5], "Land")
        if refusal:
            return refusal
        self._set_mode(FlightMode.AUTO_LAND)
        if math.isfinite(p[4]) and math.isfinite(p[5]):
            north_m, east_m, _ = self._geo.ned_from_geodetic(p[4], p[5], self._home.alt_amsl_m)
            self._land_ne_m = (float(north_m), float(east_m))
        else:
            self._say(MavSeverity.INFO, "Landing at current position")
        return CommandOutcome(MavResult.ACCEPTED)

    def _cmd_rtl(self, p: CommandParams, now_s: float, frame: int) -> CommandOutcome:
        refusal = self._not_flyable()
        if refusal:
            return refusal
        self._set_mode(FlightMode.AUTO_RTL)
        self._say(MavSeverity.INFO, "Returning to launch")
        return CommandOutcome(MavResult.ACCEPTED)

    def _cmd_set_mode(self, p: CommandParams, now_s: float, frame: int) -> CommandOutcome:
        if not (_whole(p[0]) and _whole(p[1]) and (_whole(p[2]) or math.isnan(p[2]))):
            return self._refuse(MavResult.DENIED, f"Mode change denied: bad parameters {p[:3]}")
        if not int(p[0]) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return self._refuse(MavResult.DENIED, "Mode change denied: only PX4 custom modes are supported")
        try:
            mode = FlightMode.from_px4(int(p[1]), 0 if math.isnan(p[2]) else int(p[2]))
        except UnknownFlightMode as error:
            return self._refuse(MavResult.DENIED, f"Mode change denied: {error}")
        return self._request_mode(mode, now_s)

    def _request_mode(self, mode: FlightMode, now_s: float) -> CommandOutcome:
        refusal = self._not_flyable()
        if refusal:
            return refusal
        if mode is FlightMode.OFFBOARD and not self._offboard_streaming(now_s):
            return self._refuse(MavResult.TEMPORARILY_REJECTED, "Mode change denied: no offboard setpoints")
        if mode is FlightMode.AUTO_MISSION and not self._navigator.mission.items:
            return self._refuse(MavResult.TEMPORARILY_REJECTED, "Mode change denied: no mission uploaded")
        self._set_mode(mode)
        return CommandOutcome(MavResult.ACCEPTED)

    def _cmd_mission_start(self, p: CommandParams, now_s: float, frame: int) -> CommandOutcome:
        count = len(self._navigator.mission)
        if not (math.isnan(p[0]) or (_whole(p[0]) and 0 <= p[0] < max(count, 1))):
            return self._refuse(MavResult.DENIED, f"Mission start denied: first item {p[0]} invalid")
        if count and _whole(p[0]) and int(p[0]) != 0:
            self.set_mission_current(int(p[0]))
        return self._request_mode(FlightMode.AUTO_MISSION, now_s)

    def _cmd_reposition(self, p: CommandParams, now_s: float, frame: int) -> CommandOutcome:
        refusal = self._not_flyable() or self._check_lat_lon(p[4], p[5], "Reposition")
        if refusal:
            return refusal
        if not (math.isnan(p[0]) or p[0] == -1.0 or 0.0 < p[0] <= MAX_SPEED_M_S):
            return self._refuse(MavResult.DENIED, f"Reposition denied: speed {p[0]} invalid")
        if self._state is None or not self.in_air or not self._armed:
            return self._refuse(MavResult.TEMPORARILY_REJECTED, "Reposition denied: not flying")
        here = self._state.position_ned_m
        north_m, east_m = here[0], here[1]
        if math.isfinite(p[4]) and math.isfinite(p[5]):
            north, east, _ = self._geo.ned_from_geodetic(p[4], p[5], self._home.alt_amsl_m)
            north_m, east_m = float(north), float(east)
        down_m = here[2]
        if not math.isnan(p[6]):
            alt_amsl_m = self._alt_amsl(p[6], frame)
            if not (math.isfinite(alt_amsl_m) and abs(alt_amsl_m) <= MAX_ABS_ALT_M):
                return self._refuse(MavResult.DENIED, f"Reposition denied: altitude {p[6]} invalid")
            down_m = self._geo.alt0_m - alt_amsl_m
        target = (north_m, east_m, down_m)
        if self._fence is not None and not self._fence.contains(target):
            return self._refuse(MavResult.DENIED, "Reposition denied: target outside the geofence")
        speed_m_s = p[0] if math.isfinite(p[0]) and p[0] > 0 else self.cruise_speed_m_s
        self._set_mode(FlightMode.AUTO_LOITER)
        self._leg = self._make_leg(here, target, stop=True, speed_xy_m_s=speed_m_s)
        return CommandOutcome(MavResult.ACCEPTED)

    def _cmd_change_speed(self, p: CommandParams, now_s: float, frame: int) -> CommandOutcome:
        if p[0] not in SPEED_TYPES:
            return self._refuse(MavResult.DENIED, f"Speed change denied: speed type {p[0]} invalid")
        if not (p[1] in (SPEED_NO_CHANGE, SPEED_DEFAULT) or 0.0 < p[1] <= MAX_SPEED_M_S):  # False for NaN
            return self._refuse(MavResult.DENIED, f"Speed change denied: speed {p[1]} invalid")
        if p[0] in HORIZONTAL_SPEED_TYPES:
            self._change_speed(p[1])
        return CommandOutcome(MavResult.ACCEPTED)

    def _cmd_set_home(self, p: CommandParams, now_s: float, frame: int) -> CommandOutcome:
        if p[0] == 1.0:
            if self._state is None:
                return self._refuse(MavResult.TEMPORARILY_REJECTED, "Set home denied: position unknown")
            self._set_home(self._home_at(self._state.position_ned_m))
            return CommandOutcome(MavResult.ACCEPTED)
        if p[0] != 0.0:
            return self._refuse(MavResult.DENIED, f"Set home denied: param1 {p[0]} is neither 0 nor 1")
        if not (math.isfinite(p[4]) and math.isfinite(p[5]) and math.isfinite(p[6])):
            return self._refuse(MavResult.DENIED, "Set home denied: lat/lon/alt must be given")
        refusal = self._check_lat_lon(p[4], p[5], "Set home")
        alt_amsl_m = self._alt_amsl(p[6], frame)
        if refusal is None and abs(alt_amsl_m) > MAX_ABS_ALT_M:
            refusal = self._refuse(MavResult.DENIED, f"Set home denied: altitude {p[6]} invalid")
        if refusal:
            return refusal
        north, east, down = self._geo.ned_from_geodetic(p[4], p[5], alt_amsl_m)
        self._set_home(self._home_at((float(north), float(east), float(down))))
        return CommandOutcome(MavResult.ACCEPTED)

    def _check_lat_lon(self, lat_deg: float, lon_deg: float, what: str) -> CommandOutcome | None:
        """None when lat/lon are both NaN (keep) or both valid; else a DENIED outcome."""
        if math.isnan(lat_deg) and math.isnan(lon_deg):
            return None
        if not (abs(lat_deg) <= 90.0 and abs(lon_deg) <= 180.0):  # False for NaN and infinities
            return self._refuse(MavResult.DENIED, f"{what} denied: lat/lon ({lat_deg}, {lon_deg}) invalid")
        return None

    def _alt_amsl(self, alt_m: float, frame: int) -> float:
        return self._home.alt_amsl_m + alt_m if frame in RELATIVE_FRAMES else alt_m

    def _change_speed(self, speed_m_s: float) -> None:
        if speed_m_s == SPEED_DEFAULT:
            self._cruise_override_m_s = None
        elif speed_m_s != SPEED_NO_CHANGE:
            self._cruise_override_m_s = speed_m_s
        self._nav_seq = None if self._mode is FlightMode.AUTO_MISSION else self._nav_seq

    def _set_home(self, home: HomePosition) -> None:
        self._home = home
        self._events.append(HomeChanged(home))

    def _home_at(self, position_ned_m: Vec3) -> HomePosition:
        lat, lon, alt = self._geo.geodetic_from_ned(*position_ned_m)
        return HomePosition(tuple(float(v) for v in position_ned_m), lat, lon, alt)

    # ----------------------------------------------------------------- modes

    def _set_mode(self, mode: FlightMode) -> None:
        previous = self._mode
        if previous is FlightMode.AUTO_MISSION and mode is not FlightMode.AUTO_MISSION:
            self._navigator.pause()
        self._mode = mode
        self._reset_plan()
        if mode is FlightMode.AUTO_MISSION:
            self._navigator.start()
        if mode is not previous:
            self._events.append(ModeChanged(mode, previous))
        self._forward_navigator_events()

    def _reset_plan(self) -> None:
        """Forget how the previous mode was flying; the new one plans from where the vehicle is."""
        self._hold_ned_m: Vec3 | None = None
        self._leg: Leg | None = None
        self._takeoff_down_m: float | None = None
        self._land_ne_m: tuple[float, float] | None = None
        self._rtl_phase = RtlPhase.CLIMB
        self._nav_seq: int | None = None
        self._nav_target: NavTarget | None = None
        self._mission_takeoff_leg: Leg | None = None

    def _fly(self, state: VehicleState, now_s: float) -> Setpoint:
        mode = self._mode
        if mode is FlightMode.AUTO_MISSION:  # the common case first: a set lookup hashes the mode
            return self._fly_mission(state, now_s)
        if mode in HOLD_MODES:
            return self._fly_hold(state)
        if mode is FlightMode.AUTO_TAKEOFF:
            return self._fly_takeoff(state, now_s)
        if mode is FlightMode.AUTO_LAND:
            return self._fly_land(state)
        if mode is FlightMode.AUTO_RTL:
            return self._fly_rtl(state)
        return self._fly_offboard(state)

    def _fly_hold(self, state: VehicleState) -> Setpoint:
        if not self.in_air:
            return IDLE
        if self._leg is not None:
            return self._follow(self._leg, state)
        if self._hold_ned_m is None:
            self._hold_ned_m = state.position_ned_m
            self._yaw_rad = state.attitude_rpy_rad[2]
        return Setpoint(self._hold_ned_m, (0.0, 0.0, 0.0), self._yaw_rad)

    def _fly_takeoff(self, state: VehicleState, now_s: float) -> Setpoint:
        if self._takeoff_down_m is None:
            self._takeoff_down_m = self._home.position_ned_m[2] - self._params.get("MIS_TAKEOFF_ALT")
        if self._leg is None:
            here = state.position_ned_m
            self._leg = self._make_leg(
                here, (here[0], here[1], self._takeoff_down_m), stop=True, takeoff=True
            )
        if state.position_ned_m[2] <= self._takeoff_down_m + self._params.get("NAV_MC_ALT_RAD"):
            end = self._leg.end_ned_m
            self._set_mode(FlightMode.AUTO_LOITER)
            self._hold_ned_m = end
            return Setpoint(end, (0.0, 0.0, 0.0), self._yaw_rad)
        self._phase = _Phase.TAKEOFF
        return self._follow(self._leg, state)

    def _fly_land(self, state: VehicleState) -> Setpoint:
        if not self.in_air:
            return IDLE
        here = state.position_ned_m
        if self._land_ne_m is None:
            self._land_ne_m = (here[0], here[1])
        target = (self._land_ne_m[0], self._land_ne_m[1], here[2])
        if _distance_xy_m(here, target) > LAND_APPROACH_RADIUS_M:
            if self._leg is None:
                self._leg = self._make_leg(here, target, stop=True)
            return self._follow(self._leg, state)
        return self._descend(state, self._land_ne_m)

    def _descend(self, state: VehicleState, north_east_m: tuple[float, float]) -> Setpoint:
        """Land straight down at ``north_east_m``, slowing from MPC_Z_VEL_MAX_DN to MPC_LAND_SPEED.

        MPC_LAND_SPEED is capped at MPC_Z_VEL_MAX_DN, as PX4 caps it.
        """
        self._phase = _Phase.LANDING
        high_m, low_m = self._params.get("MPC_LAND_ALT1"), self._params.get("MPC_LAND_ALT2")
        fast = self._params.get("MPC_Z_VEL_MAX_DN")
        slow = min(self._params.get("MPC_LAND_SPEED"), fast)
        height_m = state.height_above_ground_m
        if height_m >= high_m:
            speed = fast
        elif height_m <= low_m or high_m <= low_m:
            speed = slow
        else:
            speed = slow + (fast - slow) * (height_m - low_m) / (high_m - low_m)
        return Setpoint((north_east_m[0], north_east_m[1], math.nan), (0.0, 0.0, speed), self._yaw_rad)

    def _fly_rtl(self, state: VehicleState) -> Setpoint:
        if not self.in_air:
            return IDLE
        here = state.position_ned_m
        home = self._home.position_ned_m
        if self._rtl_phase is RtlPhase.CLIMB:
            if self._leg is None:
                return_down_m = min(here[2], home[2] - self._params.get("RTL_RETURN_ALT"))
                if self._fence is not None:  # never climb through the fence ceiling
                    return_down_m = max(return_down_m, -(self._fence.alt_max_m - FENCE_CEILING_MARGIN_M))
                self._leg = self._make_leg(here, (here[0], here[1], return_down_m), stop=True)
                self._say(MavSeverity.INFO, "RTL: climbing to return altitude")
            if here[2] <= self._leg.end_ned_m[2] + self._params.get("NAV_MC_ALT_RAD"):
                top = self._leg.end_ned_m
                self._rtl_phase = RtlPhase.RETURN
                self._leg = self._make_leg(top, (home[0], home[1], top[2]), stop=True)
            else:
                return self._follow(self._leg, state)
        if self._rtl_phase is RtlPhase.RETURN:
            if _distance_xy_m(here, home) > LAND_APPROACH_RADIUS_M:
                return self._follow(self._leg, state)
            self._rtl_phase = RtlPhase.LAND
            self._say(MavSeverity.INFO, "RTL: landing at home")
        return self._descend(state, (home[0], home[1]))

    def _fly_offboard(self, state: VehicleState) -> Setpoint:
        if self._offboard_setpoint is None:
            return self._fly_hold(state)
        return self._offboard_setpoint

    def _fly_mission(self, state: VehicleState, now_s: float) -> Setpoint:
        here = state.position_ned_m
        target = self._navigator.update(here, now_s, self._nav_context())
        self._forward_navigator_events()
        if target is None:
            last = self._nav_target
            if self._hold_ned_m is None and last is not None and last.action is NavAction.GOTO:
                self._hold_ned_m = last.position_ned_m  # PX4 loiters at the last waypoint
            return self._fly_hold(state)
        self._hold_ned_m = None
        if target.seq != self._nav_seq:
            self._start_item(target, here)
        if target.action is NavAction.RTL:
            return self._fly_rtl(state)
        if target.action is NavAction.LAND:
            return self._fly_land(state)
        if target.action is NavAction.TAKEOFF:
            self._phase = _Phase.TAKEOFF
            return self._follow(self._leg, state)
        if self._mission_takeoff_leg is not None:
            if here[2] > self._mission_takeoff_leg.end_ned_m[2] + self._params.get("NAV_MC_ALT_RAD"):
                self._phase = _Phase.TAKEOFF
                return self._follow(self._mission_takeoff_leg, state)
            start = self._mission_takeoff_leg.end_ned_m
            self._mission_takeoff_leg = None
            self._leg = self._make_leg(start, target.position_ned_m, stop=target.stop)
        if target.holding:
            return Setpoint(target.position_ned_m, (0.0, 0.0, 0.0), self._yaw_rad)
        return self._follow(self._leg, state)

    def _start_item(self, target: NavTarget, here: Vec3) -> None:
        """A new current item: plan its leg from the previous target (or the vehicle)."""
        previous = self._nav_target
        consecutive = previous is not None and previous.seq < target.seq and previous.action is NavAction.GOTO
        start = previous.position_ned_m if consecutive else here
        self._nav_seq, self._nav_target = target.seq, target
        self._leg, self._land_ne_m, self._rtl_phase = None, None, RtlPhase.CLIMB
        if target.action is NavAction.TAKEOFF:
            self._leg = self._make_leg(
                here, (here[0], here[1], target.position_ned_m[2]), stop=True, takeoff=True
            )
        elif target.action is NavAction.LAND:
            self._land_ne_m = (target.position_ned_m[0], target.position_ned_m[1])
        elif target.action is NavAction.GOTO:
            self._leg = self._make_leg(start, target.position_ned_m, stop=target.stop)
            if not self.in_air and self._mission_takeoff_leg is None:
                climb_down_m = self._home.position_ned_m[2] - self._params.get("MIS_TAKEOFF_ALT")
                top = (here[0], here[1], min(climb_down_m, target.position_ned_m[2]))
                self._mission_takeoff_leg = self._make_leg(here, top, stop=True, takeoff=True)

    def _nav_context(self) -> NavContext:
        """The navigator's context, rebuilt only when home or a parameter changed (it caches by identity)."""
        key = (self._params.version, self._home)
        if self._nav_context_cache is None or self._nav_context_cache[0] != key:
            context = NavContext(
                geo=self._geo,
                home_alt_amsl_m=self._home.alt_amsl_m,
                takeoff_alt_m=self._params.get("MIS_TAKEOFF_ALT"),
                acceptance_radius_m=self._params.get("NAV_ACC_RAD"),
                alt_acceptance_m=self._params.get("NAV_MC_ALT_RAD"),
            )
            self._nav_context_cache = (key, context)
        return self._nav_context_cache[1]

    def _forward_navigator_events(self) -> None:
        for event in self._navigator.drain_events():
            if isinstance(event, SpeedRequested):
                self._change_speed(event.speed_m_s)
            else:
                self._events.append(event)
            if isinstance(event, MissionCurrentChanged) and event.state is MissionState.COMPLETE:
                self._say(MavSeverity.INFO, "Mission finished" + (", loitering" if self.in_air else ""))

    # ----------------------------------------------------------------- legs

    def _make_leg(
        self, start: Vec3, end: Vec3, stop: bool, speed_xy_m_s: float | None = None, takeoff: bool = False
    ) -> Leg:
        params = self._params
        # PX4 (1.14 on) climbs at MPC_TKO_SPEED in a takeoff and at MPC_Z_V_AUTO_UP in the other auto
        # modes, each capped at the highest climb rate (mc_pos_control)
        climb = "MPC_TKO_SPEED" if takeoff else "MPC_Z_V_AUTO_UP"
        up_m_s = min(params.get(climb), params.get("MPC_Z_VEL_MAX_UP"))
        speed = min(speed_xy_m_s or self.cruise_speed_m_s, params.get("MPC_XY_VEL_MAX"))
        accel = params.get("MPC_ACC_HOR") if stop else None
        return Leg.between(start, end, speed, up_m_s, params.get("MPC_Z_VEL_MAX_DN"), accel)

    def _follow(self, leg: Leg, state: VehicleState) -> Setpoint:
        """Fly ``leg`` (``Leg.setpoint``); the heading it gives is kept for the hold that follows."""
        setpoint = leg.setpoint(state.position_ned_m, self._yaw_rad)
        self._yaw_rad = setpoint.yaw_rad
        return setpoint

    # ----------------------------------------------------------------- detection and failsafes

    def _detect_takeoff_and_landing(self, state: VehicleState, now_s: float) -> None:
        transition = self._land_detector.update(state, now_s)
        if transition is GroundTransition.TAKEOFF and self._armed:
            self._flew_since_arm = True
            self._say(MavSeverity.INFO, "Takeoff detected")
        elif transition is GroundTransition.LANDING:
            self._say(MavSeverity.INFO, "Landing detected")
            if (
                self._mode is FlightMode.AUTO_MISSION
                and self._nav_target is not None
                and (self._nav_target.action in (NavAction.LAND, NavAction.RTL))
            ):
                self._navigator.complete_current()

    def _update_landed_state(self) -> None:
        if not self.in_air:
            self._set_landed_state(MavLandedState.ON_GROUND)
        elif self._phase is _Phase.TAKEOFF:
            self._set_landed_state(MavLandedState.TAKEOFF)
        elif self._phase is _Phase.LANDING:
            self._set_landed_state(MavLandedState.LANDING)
        else:
            self._set_landed_state(MavLandedState.IN_AIR)

    def _set_landed_state(self, landed_state: MavLandedState) -> None:
        if landed_state is not self._landed_state:
            self._landed_state = landed_state
            self._events.append(LandedStateChanged(landed_state))

    def _auto_disarm(self, now_s: float) -> None:
        landed_at_s = self._land_detector.landed_at_s
        if not (self._armed and self._flew_since_arm and not self.in_air and landed_at_s is not None):
            return
        if now_s - landed_at_s >= self._params.get("COM_DISARM_LAND"):
            self._disarm("auto disarm after landing")

    def _check_battery(self, battery: BatteryLike) -> None:
        remaining = battery.remaining
        low, critical, emergency = self._battery_limits()
        if remaining > low and remaining > critical and remaining > emergency:
            return  # the common case, without building a stage
        stage = battery_stage(remaining, low, critical, emergency)
        while self._battery_stage < stage:
            self._battery_stage = BatteryStage(self._battery_stage + 1)
            self._battery_failsafe(self._battery_stage, remaining)

    def _battery_limits(self) -> tuple[float, float, float]:
        """BAT_LOW_THR, BAT_CRIT_THR, BAT_EMERGEN_THR, read again only after a parameter set."""
        version = self._params.version
        if self._battery_thresholds is None or self._battery_thresholds[0] != version:
            names = ("BAT_LOW_THR", "BAT_CRIT_THR", "BAT_EMERGEN_THR")
            low, critical, emergency = (self._params.get(name) for name in names)
            self._battery_thresholds = (version, (low, critical, emergency))
        return self._battery_thresholds[1]

    def _battery_failsafe(self, stage: BatteryStage, remaining: float) -> None:
        wanted = BATTERY_MODES.get((stage, self._params.get_int("COM_LOW_BAT_ACT")))
        act = (
            self._armed
            and self.in_air
            and wanted is not None
            and self._mode is not FlightMode.AUTO_LAND
            and self._mode is not wanted
        )
        doing = ", returning" if wanted is FlightMode.AUTO_RTL else ", landing"
        text = f"{stage.label} battery level ({remaining * 100:.0f}% remaining){doing if act else ''}"
        self._say(stage.severity, text)
        if act:
            self._set_mode(wanted)

    def _check_fence(self, state: VehicleState) -> None:
        if self._fence is None:
            return
        here = state.position_ned_m
        if self._fence.contains(here):
            self._fence_breached = False
            self._last_inside_ned_m = here
            return
        if self._fence_breached:
            return
        self._fence_breached = True
        response = GEOFENCE_RESPONSES.get(self._params.get_int("GF_ACTION"))
        if response is None:
            return
        self._say(
            MavSeverity.CRITICAL, "Geofence violated" + (f", {response.doing}" if response.mode else "")
        )
        if response.mode is None:
            return
        self._set_mode(response.mode)
        if response.mode is FlightMode.AUTO_LOITER:
            self._hold_ned_m = self._last_inside_ned_m or here

    def _offboard_streaming(self, now_s: float) -> bool:
        return (
            self._offboard_last_s is not None
            and 0.0 <= now_s - self._offboard_last_s <= OFFBOARD_STREAM_WINDOW_S
        )

    def _check_offboard_loss(self, now_s: float) -> None:
        if self._offboard_last_s is not None and now_s - self._offboard_last_s <= self._params.get(
            "COM_OF_LOSS_T"
        ):
            return
        response = offboard_loss_response(self._params.get_int("COM_OBL_RC_ACT"))
        self._say(MavSeverity.CRITICAL, f"Offboard setpoints lost, {response.doing}")
        self._set_mode(response.mode)

    def _first_item_outside_fence(self, mission: Mission) -> int | None:
        if self._fence is None:
            return None
        for item in mission.items:
            if not item.has_position:
                continue
            north, east, _ = self._geo.ned_from_geodetic(item.lat_deg, item.lon_deg, self._home.alt_amsl_m)
            alt_amsl_m = item.z if item.frame not in RELATIVE_FRAMES else self._home.alt_amsl_m + item.z
            too_high = math.isfinite(item.z) and alt_amsl_m - self._geo.alt0_m > self._fence.alt_max_m
            if too_high or not self._fence.contains_xy(north, east):
                return item.seq
        return None

    def _say(self, severity: MavSeverity, text: str) -> None:
        self._events.append(StatusText(severity, text))
