"""The MAVLink numbers the autopilot core speaks, as IntEnums, so the core needs no pymavlink.

The values are copied from MAVLink's ``common.xml`` (checked against pymavlink 2.4.50's
``dialects/v20/common.py``); only the members the autopilot uses are declared. Importing
pymavlink's constants instead was rejected: the autopilot state machine is a pure core, and
enums give the core names, exhaustiveness and readable reprs that bare ints do not.

``FlightMode`` is PX4's flight mode as it travels in HEARTBEAT.custom_mode: main mode in bits
16-23, sub mode (for AUTO) in bits 24-31.
"""

from __future__ import annotations

from enum import Enum, IntEnum

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
"""DO_SET_MODE param1 must have this bit for params 2/3 to be read as a PX4 custom mode."""

ARM_DISARM_FORCE_MAGIC = 21196.0
"""COMPONENT_ARM_DISARM param2 value that forces arming/disarming (PX4 and ArduPilot)."""


class MavCmd(IntEnum):
    """MAV_CMD: the commands the autopilot (or its MAVLink adapter) answers."""

    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    DO_SET_MODE = 176
    DO_CHANGE_SPEED = 178
    DO_SET_HOME = 179
    DO_REPOSITION = 192
    MISSION_START = 300
    COMPONENT_ARM_DISARM = 400
    SET_MESSAGE_INTERVAL = 511
    REQUEST_MESSAGE = 512


class SpeedType(IntEnum):
    """SPEED_TYPE: which speed DO_CHANGE_SPEED param1 sets."""

    AIRSPEED = 0
    GROUNDSPEED = 1
    CLIMB_SPEED = 2
    DESCENT_SPEED = 3


class MavResult(IntEnum):
    """MAV_RESULT: the result carried by COMMAND_ACK."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5


class MavMissionResult(IntEnum):
    """MAV_MISSION_RESULT: the result carried by MISSION_ACK."""

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


class MavMissionType(IntEnum):
    """MAV_MISSION_TYPE: only MISSION is flown; fence and rally plans are refused."""

    MISSION = 0
    FENCE = 1
    RALLY = 2
    ALL = 255


class MavFrame(IntEnum):
    """MAV_FRAME: the altitude reference of a mission item or command."""

    GLOBAL = 0
    LOCAL_NED = 1
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6


class MavLandedState(IntEnum):
    """MAV_LANDED_STATE, as EXTENDED_SYS_STATE reports it."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


class MavState(IntEnum):
    """MAV_STATE: HEARTBEAT.system_status."""

    UNINIT = 0
    BOOT = 1
    CALIBRATING = 2
    STANDBY = 3
    ACTIVE = 4
    CRITICAL = 5
    EMERGENCY = 6
    POWEROFF = 7
    FLIGHT_TERMINATION = 8


class MissionState(IntEnum):
    """MISSION_STATE: MISSION_CURRENT.mission_state."""

    UNKNOWN = 0
    NO_MISSION = 1
    NOT_STARTED = 2
    ACTIVE = 3
    PAUSED = 4
    COMPLETE = 5


class MavSeverity(IntEnum):
    """MAV_SEVERITY: STATUSTEXT.severity."""

    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6
    DEBUG = 7


class MavParamType(IntEnum):
    """MAV_PARAM_TYPE: the two types PX4 parameters use."""

    INT32 = 6
    REAL32 = 9


class Px4MainMode(IntEnum):
    """PX4_CUSTOM_MAIN_MODE (px4_custom_mode.h)."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class Px4AutoSubMode(IntEnum):
    """PX4_CUSTOM_SUB_MODE_AUTO (px4_custom_mode.h)."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


class FlightMode(Enum):
    """The flight modes this autopilot flies, each with its PX4 (main, sub) mode.

    ACRO and STABILIZED need sticks and are not offered. With no sticks, MANUAL, ALTCTL and
    POSCTL hold position (what PX4 does in POSCTL with centred sticks).
    """

    MANUAL = (Px4MainMode.MANUAL, 0)
    ALTCTL = (Px4MainMode.ALTCTL, 0)
    POSCTL = (Px4MainMode.POSCTL, 0)
    AUTO_READY = (Px4MainMode.AUTO, Px4AutoSubMode.READY)
    AUTO_TAKEOFF = (Px4MainMode.AUTO, Px4AutoSubMode.TAKEOFF)
    AUTO_LOITER = (Px4MainMode.AUTO, Px4AutoSubMode.LOITER)
    AUTO_MISSION = (Px4MainMode.AUTO, Px4AutoSubMode.MISSION)
    AUTO_RTL = (Px4MainMode.AUTO, Px4AutoSubMode.RTL)
    AUTO_LAND = (Px4MainMode.AUTO, Px4AutoSubMode.LAND)
    OFFBOARD = (Px4MainMode.OFFBOARD, 0)

    @property
    def px4_main_mode(self) -> int:
        return int(self.value[0])

    @property
    def px4_sub_mode(self) -> int:
        return int(self.value[1])

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT.custom_mode: main mode << 16 | sub mode << 24."""
        return self.px4_main_mode << 16 | self.px4_sub_mode << 24

    @classmethod
    def from_px4(cls, main_mode: int, sub_mode: int = 0) -> FlightMode:
        """The mode for a PX4 (main, sub) pair; raises ``UnknownFlightMode`` for any other pair.

        Sub modes only mean something under AUTO; elsewhere they are ignored, as PX4 does.
        """
        if main_mode != Px4MainMode.AUTO:
            sub_mode = 0
        for mode in cls:
            if mode.value == (main_mode, sub_mode):
                return mode
        raise UnknownFlightMode(main_mode, sub_mode)

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> FlightMode:
        """The mode for a HEARTBEAT.custom_mode value."""
        return cls.from_px4((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)


class UnknownFlightMode(ValueError):
    """A PX4 (main, sub) mode pair this autopilot does not fly."""

    def __init__(self, main_mode: int, sub_mode: int):
        super().__init__(f"no flight mode for PX4 main mode {main_mode}, sub mode {sub_mode}")
        self.main_mode = main_mode
        self.sub_mode = sub_mode
