"""Mission items, their validation, and the navigator that walks a mission.

``MissionItem`` mirrors MISSION_ITEM_INT field for field, so the MAVLink adapter converts a
message with one constructor call and a download returns exactly what was uploaded. Latitude
and longitude are always degE7 integers here (the adapter scales the float MISSION_ITEM if it
ever accepts one) and ``z`` is metres; ``frame`` says which altitude reference z uses.

Validation returns the specific MAV_MISSION_RESULT a ground station can show (which param is
bad) rather than a generic error; a ``Mission`` can only be built from items that pass, so the
navigator never meets a bad one. The navigator (``Navigator``) owns what PX4's navigator owns
for missions: the current item, when it counts as reached (acceptance radius, hold time,
immediate for DO items), the MISSION_CURRENT state, and the item-reached events clients use
to see progress. It does not fly: the autopilot turns its ``NavTarget`` into setpoints and
reports back when a LAND or RTL item has landed. Rejected alternative: one autopilot class
that also walks the mission; it mixed mode logic with item bookkeeping and could not be
tested without flying.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from enum import Enum

from maps.geo import GeoFrame
from sitl.mav_enums import MavCmd, MavFrame, MavMissionResult, MavMissionType, MissionState, SpeedType
from sitl.state import Vec3

MAX_MISSION_ITEMS = 1000
"""Items one mission may hold (MISSION_COUNT above this gets MAV_MISSION_NO_SPACE)."""

MAX_ABS_ALT_M = 10_000.0
"""Largest altitude magnitude accepted in an item's z (anything beyond is a unit mistake)."""

MAX_SPEED_M_S = 100.0
"""Largest speed DO_CHANGE_SPEED may name; the autopilot then limits it to MPC_XY_VEL_MAX."""

SPEED_NO_CHANGE = -1.0
SPEED_DEFAULT = -2.0
"""DO_CHANGE_SPEED param2 values: keep the current speed / go back to the default cruise speed."""

SPEED_TYPES = frozenset(SpeedType)
HORIZONTAL_SPEED_TYPES = frozenset({SpeedType.AIRSPEED, SpeedType.GROUNDSPEED})
"""DO_CHANGE_SPEED param1 values accepted / those that set the cruise speed (with no wind, air and
ground speed are the same; climb and descent speeds are accepted and leave the cruise speed alone)."""

GLOBAL_FRAMES = frozenset({MavFrame.GLOBAL, MavFrame.GLOBAL_INT})
RELATIVE_FRAMES = frozenset({MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT})
POSITION_FRAMES = GLOBAL_FRAMES | RELATIVE_FRAMES
NAV_COMMANDS = frozenset(
    {
        MavCmd.NAV_WAYPOINT,
        MavCmd.NAV_TAKEOFF,
        MavCmd.NAV_LAND,
        MavCmd.NAV_LOITER_TIME,
        MavCmd.NAV_RETURN_TO_LAUNCH,
    }
)
SUPPORTED_COMMANDS = NAV_COMMANDS | {MavCmd.DO_CHANGE_SPEED}
_FRAMES_FOR = {
    MavCmd.NAV_WAYPOINT: POSITION_FRAMES,
    MavCmd.NAV_TAKEOFF: POSITION_FRAMES,
    MavCmd.NAV_LAND: POSITION_FRAMES,
    MavCmd.NAV_LOITER_TIME: POSITION_FRAMES,
    MavCmd.NAV_RETURN_TO_LAUNCH: POSITION_FRAMES | {MavFrame.MISSION},
    MavCmd.DO_CHANGE_SPEED: POSITION_FRAMES | {MavFrame.MISSION},
}
_PASS_THROUGH_NEXT = frozenset({MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_TIME})


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT: x = latitude [degE7], y = longitude [degE7], z = altitude [m] in ``frame``."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MavMissionType.MISSION

    @property
    def lat_deg(self) -> float:
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        return self.y / 1e7

    @property
    def has_position(self) -> bool:
        """False for LAND/TAKEOFF/LOITER items at 0/0, which mean "where the vehicle is"."""
        return self.command in (MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_TIME) or (
            self.command in (MavCmd.NAV_LAND, MavCmd.NAV_TAKEOFF) and (self.x, self.y) != (0, 0)
        )


class MissionRejected(ValueError):
    """A mission (or one item of it) failed validation; ``result`` goes into MISSION_ACK."""

    def __init__(self, result: MavMissionResult, seq: int | None = None, why: str = ""):
        where = "mission" if seq is None else f"mission item {seq}"
        super().__init__(f"{where} rejected: {result.name}{': ' + why if why else ''}")
        self.result = result
        self.seq = seq


def _finite(value: float) -> bool:
    return isinstance(value, int | float) and math.isfinite(value)


def validate_item(item: MissionItem) -> MavMissionResult:
    """ACCEPTED, or the most specific MAV_MISSION_RESULT naming what is wrong with this item."""
    if item.mission_type != MavMissionType.MISSION:
        return MavMissionResult.UNSUPPORTED
    if item.command not in SUPPORTED_COMMANDS:
        return MavMissionResult.UNSUPPORTED
    command = MavCmd(item.command)
    if item.frame not in _FRAMES_FOR[command]:
        return MavMissionResult.UNSUPPORTED_FRAME
    if command in NAV_COMMANDS and command is not MavCmd.NAV_RETURN_TO_LAUNCH:
        if not -900_000_000 <= item.x <= 900_000_000:
            return MavMissionResult.INVALID_PARAM5_X
        if not -1_800_000_000 <= item.y <= 1_800_000_000:
            return MavMissionResult.INVALID_PARAM6_Y
        takeoff_default = command is MavCmd.NAV_TAKEOFF and math.isnan(item.z)
        if not takeoff_default and not (_finite(item.z) and abs(item.z) <= MAX_ABS_ALT_M):
            return MavMissionResult.INVALID_PARAM7
        if command is MavCmd.NAV_TAKEOFF and item.frame in RELATIVE_FRAMES and item.z <= 0.0:
            return MavMissionResult.INVALID_PARAM7
    if command is MavCmd.NAV_WAYPOINT:
        # MAVSDK leaves hold time and acceptance radius NaN when unset: NaN means "default".
        if not (math.isnan(item.param1) or 0.0 <= item.param1 <= 3600.0):
            return MavMissionResult.INVALID_PARAM1
        if not (math.isnan(item.param2) or 0.0 <= item.param2 <= 1000.0):
            return MavMissionResult.INVALID_PARAM2
    elif command is MavCmd.NAV_LOITER_TIME:
        if not (_finite(item.param1) and 0.0 <= item.param1 <= 86_400.0):
            return MavMissionResult.INVALID_PARAM1
    elif command is MavCmd.DO_CHANGE_SPEED:
        if not (_finite(item.param1) and item.param1 in SPEED_TYPES):
            return MavMissionResult.INVALID_PARAM1
        if not (
            _finite(item.param2)
            and (item.param2 in (SPEED_NO_CHANGE, SPEED_DEFAULT) or 0.0 < item.param2 <= MAX_SPEED_M_S)
        ):
            return MavMissionResult.INVALID_PARAM2
    return MavMissionResult.ACCEPTED


@dataclass(frozen=True)
class Mission:
    """A validated, immutable list of items: seq equals position, every item passes ``validate_item``."""

    items: tuple[MissionItem, ...] = ()

    def __post_init__(self):
        if len(self.items) > MAX_MISSION_ITEMS:
            raise MissionRejected(
                MavMissionResult.NO_SPACE, why=f"{len(self.items)} > {MAX_MISSION_ITEMS} items"
            )
        for index, item in enumerate(self.items):
            if item.seq != index:
                raise MissionRejected(
                    MavMissionResult.INVALID_SEQUENCE, index, f"seq {item.seq} at position {index}"
                )
            result = validate_item(item)
            if result is not MavMissionResult.ACCEPTED:
                raise MissionRejected(result, index, f"command {item.command}, frame {item.frame}")

    @classmethod
    def of(cls, items: Sequence[MissionItem]) -> Mission:
        """Validate and freeze; raises ``MissionRejected``."""
        return cls(tuple(items))

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, seq: int) -> MissionItem:
        return self.items[seq]

    @property
    def start_seq(self) -> int:
        """The item flagged ``current`` (as uploaded), else 0."""
        return next((item.seq for item in self.items if item.current), 0)


class NavAction(Enum):
    """What the autopilot must do to fly the current item."""

    GOTO = "goto"  # fly to position_ned_m (waypoints, loiter-time items)
    TAKEOFF = "takeoff"  # climb vertically to position_ned_m
    LAND = "land"  # fly to position_ned_m, land, then call Navigator.complete_current()
    RTL = "rtl"  # return to launch and land, then call Navigator.complete_current()


@dataclass(frozen=True)
class NavTarget:
    """The current item, resolved into world NED for the autopilot to fly."""

    seq: int
    action: NavAction
    position_ned_m: Vec3
    acceptance_radius_m: float
    hold_s: float
    stop: bool  # slow to a stop at the target (else pass through towards the next item)
    holding: bool  # inside the acceptance radius, counting the hold time


@dataclass(frozen=True)
class NavContext:
    """What resolving an item needs: the frame, home altitude and the acceptance defaults."""

    geo: GeoFrame
    home_alt_amsl_m: float
    takeoff_alt_m: float  # MIS_TAKEOFF_ALT
    acceptance_radius_m: float  # NAV_ACC_RAD
    alt_acceptance_m: float  # NAV_MC_ALT_RAD


@dataclass(frozen=True)
class MissionItemReached:
    """MISSION_ITEM_REACHED: sent for every item, DO items included."""

    seq: int


@dataclass(frozen=True)
class MissionCurrentChanged:
    """MISSION_CURRENT changed: a new current item, or a new mission state."""

    seq: int
    total: int
    state: MissionState


@dataclass(frozen=True)
class SpeedRequested:
    """A DO_CHANGE_SPEED item asked for this horizontal speed (``SPEED_DEFAULT`` = back to cruise)."""

    seq: int
    speed_m_s: float


NavigatorEvent = MissionItemReached | MissionCurrentChanged | SpeedRequested


class Navigator:
    """Walks one mission: current item, reached checks, mission state, events.

    ``update()`` is called every control step while the autopilot flies the mission; it skips
    over DO items (reached at once), checks the current nav item against the vehicle position
    and returns the target to fly, or None when the mission is complete or empty.
    """

    def __init__(self, mission: Mission | None = None):
        self._mission = mission or Mission()
        self._current = self._mission.start_seq
        self._state = MissionState.NOT_STARTED if self._mission.items else MissionState.NO_MISSION
        self._anchor_ned_m: Vec3 | None = None  # where a 0/0 item is flown: the vehicle on becoming current
        self._hold_since_s: float | None = None
        self._resolved: tuple[NavContext, NavTarget] | None = None  # the current item, resolved in a context
        self._events: list[NavigatorEvent] = []

    @property
    def mission(self) -> Mission:
        return self._mission

    @property
    def current(self) -> int:
        return self._current

    @property
    def state(self) -> MissionState:
        return self._state

    def drain_events(self) -> list[NavigatorEvent]:
        events, self._events = self._events, []
        return events

    def replace(self, mission: Mission) -> None:
        """A new mission: restart at its ``current`` item (or 0); an active mission stays active."""
        active = self._state is MissionState.ACTIVE
        self._mission = mission
        if not mission.items:
            self._state = MissionState.NO_MISSION
        else:
            self._state = MissionState.ACTIVE if active else MissionState.NOT_STARTED
        self._jump(mission.start_seq if mission.items else 0)

    def set_current(self, seq: int) -> bool:
        """Make ``seq`` the current item (a finished mission becomes resumable); False if no such item."""
        if not 0 <= seq < len(self._mission):
            return False
        if self._state is MissionState.COMPLETE:
            self._state = MissionState.PAUSED
        self._jump(seq)
        return True

    def start(self) -> bool:
        """Begin or resume flying; a complete mission restarts from item 0. False if there is no mission."""
        if not self._mission.items:
            return False
        if self._state is MissionState.COMPLETE:
            self._jump(0)
        self._set_state(MissionState.ACTIVE)
        return True

    def pause(self) -> None:
        """The autopilot left mission mode: an active mission becomes paused where it is."""
        if self._state is MissionState.ACTIVE:
            self._set_state(MissionState.PAUSED)
        self._anchor_ned_m = None
        self._hold_since_s = None
        self._resolved = None

    def update(self, position_ned_m: Vec3, now_s: float, ctx: NavContext) -> NavTarget | None:
        """The target to fly now (None: complete or empty), after marking whatever the vehicle reached."""
        if self._state is not MissionState.ACTIVE:
            return None
        items = self._mission.items
        for _ in range(len(items) + 1):
            if self._current >= len(items):
                self._finish()
                return None
            item = items[self._current]
            if item.command == MavCmd.DO_CHANGE_SPEED:
                self._do_change_speed(item)
                self._reached_and_advance()
                continue
            if self._resolved is None or self._resolved[0] is not ctx:
                self._resolved = (ctx, self._resolve(item, position_ned_m, ctx))
            target = self._resolved[1]
            if target.action in (NavAction.LAND, NavAction.RTL) or not self._reached(
                target, position_ned_m, ctx
            ):
                return target
            if target.hold_s > 0.0:
                if self._hold_since_s is None:
                    self._hold_since_s = now_s
                if now_s - self._hold_since_s < target.hold_s:
                    return replace(target, holding=True)
            self._reached_and_advance()
        return None

    def complete_current(self) -> None:
        """The autopilot finished the current LAND/RTL item (the vehicle has landed)."""
        if self._state is MissionState.ACTIVE and self._current < len(self._mission):
            self._reached_and_advance()
            if self._current >= len(self._mission):
                self._finish()

    def _resolve(self, item: MissionItem, position_ned_m: Vec3, ctx: NavContext) -> NavTarget:
        if self._anchor_ned_m is None:
            self._anchor_ned_m = position_ned_m
        command = MavCmd(item.command)
        if command is MavCmd.NAV_RETURN_TO_LAUNCH:
            return NavTarget(item.seq, NavAction.RTL, position_ned_m, 0.0, 0.0, True, False)
        if item.has_position:
            north_m, east_m, _ = ctx.geo.ned_from_geodetic(item.lat_deg, item.lon_deg, ctx.home_alt_amsl_m)
        else:
            north_m, east_m = self._anchor_ned_m[0], self._anchor_ned_m[1]
        if command is MavCmd.NAV_LAND:
            down_m = self._anchor_ned_m[2]
        elif command is MavCmd.NAV_TAKEOFF and math.isnan(item.z):
            down_m = ctx.geo.alt0_m - (ctx.home_alt_amsl_m + ctx.takeoff_alt_m)
        elif item.frame in RELATIVE_FRAMES:
            down_m = ctx.geo.alt0_m - (ctx.home_alt_amsl_m + item.z)
        else:
            down_m = ctx.geo.alt0_m - item.z
        position = (float(north_m), float(east_m), float(down_m))
        if command is MavCmd.NAV_TAKEOFF:
            return NavTarget(item.seq, NavAction.TAKEOFF, position, 0.0, 0.0, True, False)
        if command is MavCmd.NAV_LAND:
            return NavTarget(item.seq, NavAction.LAND, position, 0.0, 0.0, True, False)
        if command is MavCmd.NAV_LOITER_TIME:
            radius_m = item.param3 if _finite(item.param3) and item.param3 > 0 else ctx.acceptance_radius_m
            hold_s = item.param1
        else:
            radius_m = item.param2 if _finite(item.param2) and item.param2 > 0 else ctx.acceptance_radius_m
            hold_s = item.param1 if _finite(item.param1) else 0.0
        stop = hold_s > 0.0 or not self._next_passes_through()
        return NavTarget(item.seq, NavAction.GOTO, position, radius_m, hold_s, stop, False)

    def _next_passes_through(self) -> bool:
        for item in self._mission.items[self._current + 1 :]:
            if item.command in NAV_COMMANDS:
                return item.command in _PASS_THROUGH_NEXT
        return False

    @staticmethod
    def _reached(target: NavTarget, position_ned_m: Vec3, ctx: NavContext) -> bool:
        north_m, east_m, down_m = position_ned_m
        target_n, target_e, target_d = target.position_ned_m
        below_m = down_m - target_d
        if target.action is NavAction.TAKEOFF:
            return below_m <= ctx.alt_acceptance_m
        off_m = math.hypot(north_m - target_n, east_m - target_e)
        return off_m <= target.acceptance_radius_m and abs(below_m) <= ctx.alt_acceptance_m

    def _do_change_speed(self, item: MissionItem) -> None:
        if item.param1 in HORIZONTAL_SPEED_TYPES and item.param2 != SPEED_NO_CHANGE:
            self._events.append(SpeedRequested(item.seq, item.param2))

    def _reached_and_advance(self) -> None:
        self._events.append(MissionItemReached(self._current))
        if self._current + 1 < len(self._mission):
            self._jump(self._current + 1)
        else:
            self._current = len(self._mission)
            self._resolved = None

    def _finish(self) -> None:
        self._current = len(self._mission) - 1
        self._set_state(MissionState.COMPLETE)

    def _jump(self, seq: int) -> None:
        self._current = seq
        self._anchor_ned_m = None
        self._hold_since_s = None
        self._resolved = None
        self._events.append(MissionCurrentChanged(seq, len(self._mission), self._state))

    def _set_state(self, state: MissionState) -> None:
        if state is not self._state:
            self._state = state
            self._events.append(MissionCurrentChanged(self._current, len(self._mission), state))
