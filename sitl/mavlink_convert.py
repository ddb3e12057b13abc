"""Every conversion between the SITL's SI world and MAVLink's wire units, in one place.

Inside the SITL positions are world NED metres (``sitl/state.py``), time is sim seconds,
angles radians. On the wire they are lat/lon in 1e-7 degrees, millimetres AMSL, cm/s,
centidegrees, microseconds since boot, and each vehicle's LOCAL_POSITION_NED is relative to
its own local origin (where it booted; PX4's EKF origin, which is also its first home). The
telemetry encoders (heartbeat .. command_ack) take a ``Packer`` and plain values and return the
packed bytes; the protocol replies (mission items, parameters, TIMESYNC, FTP) take a pymavlink
``MAVLink`` object and return the message, as they are rare. Either way the endpoint only
decides *when* to send. The decoders turn incoming fields into SI dataclasses
and raise ``WireValueError`` (counted by the endpoint, never fatal) on values that make no
sense (NaN positions, unknown frames).

``GeoScale`` caches the metres-per-degree of the world origin: ``GeoFrame`` recomputes them
with trigonometry and numpy on every call, which would cost more than the rest of a
telemetry message at the rates a fast sim sends. ``Packer`` exists for the same reason (see
its docstring); pymavlink stays the reference its test compares against and the decoder.
"""

from __future__ import annotations

import inspect
import math
import operator
import os
import struct
from collections.abc import Callable, Sequence

os.environ["MAVLINK20"] = "1"  # before pymavlink is imported anywhere

from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from maps.geo import GeoFrame
from sitl.energy import BatteryState
from sitl.mav_enums import FlightMode, MavFrame, MavLandedState, MavState, Px4MainMode
from sitl.mission import MissionItem
from sitl.state import Setpoint, Vec3, VehicleState

MAV = mavlink.MAVLink
UINT16_MAX = 65535
INT16_MAX = 32767

CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
"""AUTOPILOT_VERSION.capabilities. No FTP (clients then skip MAVFTP), no fence/rally plans."""

FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255  # reads as PX4 v1.15.0, official release
SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
    | mavlink.MAV_SYS_STATUS_GEOFENCE
)
"""SYS_STATUS sensor bits: present, enabled and healthy (the simulated sensors never fail). The
geofence (the world's edges) is always on and healthy unless the vehicle is outside it; MAVProxy
says "fence breach" when its health bit is clear."""

# SET_POSITION_TARGET_*.type_mask: a set bit means "ignore this field".
IGNORE_X, IGNORE_Y, IGNORE_Z = 1, 2, 4
IGNORE_VX, IGNORE_VY, IGNORE_VZ = 8, 16, 32
IGNORE_YAW = 1024


class WireValueError(ValueError):
    """An incoming message whose fields cannot be turned into a valid SI value."""

    def __init__(self, message: str, field: str, value: object) -> None:
        super().__init__(f"{message}.{field} = {value!r} is not usable")
        self.message = message
        self.field = field
        self.value = value


@dataclass(frozen=True)
class GeoScale:
    """The world origin's geodetic frame with its metres-per-degree computed once."""

    frame: GeoFrame
    m_per_deg_lat: float
    m_per_deg_lon: float

    @classmethod
    def of(cls, frame: GeoFrame) -> GeoScale:
        return cls(frame, frame.metres_per_deg_lat, frame.metres_per_deg_lon)

    def lat_lon_e7(self, north_m: float, east_m: float) -> tuple[int, int]:
        """World NED -> (lat, lon) [1e-7 deg]."""
        lat = self.frame.lat0_deg + north_m / self.m_per_deg_lat
        lon = self.frame.lon0_deg + east_m / self.m_per_deg_lon
        return round(lat * 1e7), round(lon * 1e7)

    def north_east_m(self, lat_e7: int, lon_e7: int) -> tuple[float, float]:
        """(lat, lon) [1e-7 deg] -> world NED north, east [m]."""
        north_m = (lat_e7 * 1e-7 - self.frame.lat0_deg) * self.m_per_deg_lat
        east_m = (lon_e7 * 1e-7 - self.frame.lon0_deg) * self.m_per_deg_lon
        return north_m, east_m

    def amsl_m(self, down_m: float) -> float:
        return self.frame.alt0_m - down_m

    def down_m(self, amsl_m: float) -> float:
        return self.frame.alt0_m - amsl_m


@dataclass(frozen=True)
class _Layout:
    """How one message type goes on the wire, read once from pymavlink's generated class."""

    msg_id: int
    payload: struct.Struct
    crc_extra: bytes  # the one byte appended to the CRC input
    wire_order: Callable[[Sequence[object]], tuple]  # encode-argument order -> wire (size-sorted) order
    array_fields: tuple[bool, ...] | None  # per wire field: a numeric array to spread; None: no arrays
    defaults: tuple[object, ...]  # encode defaults of the trailing (extension) arguments
    required: int  # encode arguments without a default


def _layout(message_type: type[mavlink.MAVLink_message]) -> _Layout:
    names = message_type.fieldnames
    encode = getattr(mavlink.MAVLink, message_type.msgname.lower() + "_encode")
    arguments = list(inspect.signature(encode).parameters.values())[1:]
    if [a.name for a in arguments] != names:
        raise TypeError(f"{message_type.msgname}: encode arguments differ from the message fields")
    required = sum(a.default is inspect.Parameter.empty for a in arguments)
    types = dict(zip(names, message_type.fieldtypes, strict=True))
    spread = tuple(
        length > 0 and types[name] != "char"
        for name, length in zip(message_type.ordered_fieldnames, message_type.array_lengths, strict=True)
    )
    return _Layout(
        msg_id=message_type.id,
        payload=message_type.unpacker,
        crc_extra=bytes([message_type.crc_extra]),
        wire_order=_getter(tuple(names.index(n) for n in message_type.ordered_fieldnames)),
        array_fields=spread if any(spread) else None,
        defaults=tuple(a.default for a in arguments[required:]),
        required=required,
    )


def _getter(indices: tuple[int, ...]) -> Callable[[Sequence[object]], tuple]:
    """``itemgetter`` that gives a tuple for one index too."""
    if len(indices) == 1:
        index = indices[0]
        return lambda fields: (fields[index],)
    return operator.itemgetter(*indices)


class Packer:
    """MAVLink 2 packets from one sender, byte-identical to pymavlink's ``encode(...).pack(mav)``.

    pymavlink builds a message object, a header object and a CRC object per packet (10-30 µs);
    the telemetry of a fast world sends thousands a second, so the hot path packs the payload
    with the message type's precompiled ``struct.Struct``, writes the header by hand and takes
    the CRC in one C call (about 2 µs). Arguments are those of ``MAVLink.<name>_encode``, in its
    order, trailing extension fields optional. The sequence number is read from ``mav`` as
    pymavlink does; packets are never signed (the SITL does not sign). A test compares every
    telemetry message with pymavlink's bytes.
    """

    _HEADER = struct.Struct("<BBBBBBBHB")

    def __init__(self, mav: MAV) -> None:
        self._mav = mav
        self._layouts: dict[type[mavlink.MAVLink_message], _Layout] = {}

    def pack(self, message_type: type[mavlink.MAVLink_message], *fields: object) -> bytes:
        layout = self._layouts.get(message_type)
        if layout is None:
            layout = self._layouts[message_type] = _layout(message_type)
        if len(fields) < layout.required + len(layout.defaults):
            fields = fields + layout.defaults[len(fields) - layout.required :]
        values = layout.wire_order(fields)
        if layout.array_fields is not None:
            spread: list[object] = []
            for value, is_array in zip(values, layout.array_fields, strict=True):
                if is_array:
                    spread.extend(value)
                else:
                    spread.append(value)
            values = spread
        payload = layout.payload.pack(*values).rstrip(b"\0") or b"\0"  # MAVLink 2 trims trailing zeros
        mav = self._mav
        msg_id = layout.msg_id
        header = self._HEADER.pack(
            0xFD, len(payload), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent, msg_id & 0xFFFF, msg_id >> 16
        )
        crc = _crc16(header[1:] + payload + layout.crc_extra)
        return header + payload + _CRC.pack(crc)


_CRC = struct.Struct("<H")
MAVLINK1_MARKER, MAVLINK2_MARKER = 0xFE, 0xFD
_MAVLINK2_HEADER_LEN = 10
_MAVLINK1_OVERHEAD, _MAVLINK2_OVERHEAD = 8, 12  # header + checksum
_SIGNATURE_BYTES = 13


def packet_size(data: bytes, start: int) -> int | None:
    """Bytes of the MAVLink 1 or 2 packet that starts at ``data[start]``, read from its header alone.

    None when no packet marker is there or the length byte is cut off; the caller checks that the
    whole packet fits (a datagram may pack several, and its tail may be truncated).
    """
    marker, size = data[start], len(data)
    if marker == MAVLINK2_MARKER and start + 3 <= size:
        return data[start + 1] + _MAVLINK2_OVERHEAD + (_SIGNATURE_BYTES if data[start + 2] & 1 else 0)
    if marker == MAVLINK1_MARKER and start + 2 <= size:
        return data[start + 1] + _MAVLINK1_OVERHEAD
    return None


def with_sequence(packet: bytes, seq: int) -> bytes:
    """``packet`` (one unsigned MAVLink 2 packet) with sequence number ``seq`` and its CRC redone.

    A packet is packed once and may go out on several links, but MAVLink counts sequence
    numbers per link (PX4 does; MAVProxy and QGroundControl measure packet loss from the
    gaps), so each link stamps its own number as it sends. Anything that is not an unsigned
    MAVLink 2 packet of a known message is returned unchanged.
    """
    if len(packet) < _MAVLINK2_HEADER_LEN + 2 or packet[0] != MAVLINK2_MARKER or packet[2] & 0x01:
        return packet
    end = _MAVLINK2_HEADER_LEN + packet[1]
    msg_id = packet[7] | packet[8] << 8 | packet[9] << 16
    message_type = mavlink.mavlink_map.get(msg_id)
    if message_type is None or len(packet) != end + 2:
        return packet
    stamped = bytearray(packet)
    stamped[4] = seq & 0xFF
    crc = _crc16(bytes(stamped[1:end]) + bytes((message_type.crc_extra,)))
    stamped[end:] = _CRC.pack(crc)
    return bytes(stamped)


def _crc16(data: bytes) -> int:
    """CRC-16/MCRF4XX, MAVLink's checksum: pymavlink's C one (fastcrc) when installed."""
    if mavlink.mcrf4xx is not None:
        return mavlink.mcrf4xx(data, 0xFFFF)
    return mavlink.x25crc(data).crc


def time_ms(now_s: float) -> int:
    """time_boot_ms (uint32) from sim seconds."""
    return int(now_s * 1000.0) & 0xFFFFFFFF


def time_us(now_s: float) -> int:
    """time_usec (uint64) from sim seconds."""
    return int(now_s * 1e6)


def heading_cdeg(yaw_rad: float) -> int:
    """Yaw [rad, from north clockwise] -> heading [cdeg] in 0..35999."""
    return round(math.degrees(yaw_rad) * 100.0) % 36000


def base_mode(mode: FlightMode, armed: bool) -> int:
    """HEARTBEAT.base_mode as PX4 fills it: custom mode on, plus the flags its mode implies."""
    flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    if mode.px4_main_mode in (Px4MainMode.POSCTL, Px4MainMode.AUTO, Px4MainMode.OFFBOARD):
        flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    if mode.px4_main_mode == Px4MainMode.AUTO:
        flags |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return flags


def heartbeat(packer: Packer, mode: FlightMode, armed: bool, system_status: MavState) -> bytes:
    return packer.pack(
        mavlink.MAVLink_heartbeat_message,
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_AUTOPILOT_PX4,
        base_mode(mode, armed),
        mode.custom_mode,
        int(system_status),
    )


def sys_status(packer: Packer, battery: BatteryState, armable: bool, fence_healthy: bool) -> bytes:
    """``armable`` sets the PREARM_CHECK health bit (MAVSDK's ``health.is_armable``);
    ``fence_healthy`` False (a breach) clears the GEOFENCE health bit, as PX4 does."""
    sensors = SENSORS | mavlink.MAV_SYS_STATUS_PREARM_CHECK
    health = SENSORS if fence_healthy else SENSORS & ~mavlink.MAV_SYS_STATUS_GEOFENCE
    if armable:
        health |= mavlink.MAV_SYS_STATUS_PREARM_CHECK
    return packer.pack(
        mavlink.MAVLink_sys_status_message,
        sensors,
        sensors,
        health,
        0,
        int(battery.voltage_v * 1000.0),
        int(battery.current_a * 100.0),
        battery_percent(battery),
        0,
        0,
        0,
        0,
        0,
        0,
    )


def battery_percent(battery: BatteryState) -> int:
    return max(0, min(100, round(battery.remaining * 100.0)))


def battery_status(packer: Packer, battery: BatteryState) -> bytes:
    """Cell voltages unknown: the pack voltage in cell 0, the others UINT16_MAX (MAVLink spec)."""
    voltages = [min(int(battery.voltage_v * 1000.0), UINT16_MAX - 1)] + [UINT16_MAX] * 9
    return packer.pack(
        mavlink.MAVLink_battery_status_message,
        0,
        mavlink.MAV_BATTERY_FUNCTION_ALL,
        mavlink.MAV_BATTERY_TYPE_LIPO,
        INT16_MAX,
        voltages,
        int(battery.current_a * 100.0),
        int(battery.consumed_mah),
        -1,
        battery_percent(battery),
    )


def global_position_int(
    packer: Packer, geo: GeoScale, now_s: float, state: VehicleState, home_down_m: float
) -> bytes:
    """alt [mm AMSL]; relative_alt [mm] above home (``home_down_m``, world NED); velocities [cm/s]."""
    north_m, east_m, down_m = state.position_ned_m
    lat_e7, lon_e7 = geo.lat_lon_e7(north_m, east_m)
    vn, ve, vd = state.velocity_ned_m_s
    return packer.pack(
        mavlink.MAVLink_global_position_int_message,
        time_ms(now_s),
        lat_e7,
        lon_e7,
        int(geo.amsl_m(down_m) * 1000.0),
        int((home_down_m - down_m) * 1000.0),
        int(vn * 100.0),
        int(ve * 100.0),
        int(vd * 100.0),
        heading_cdeg(state.attitude_rpy_rad[2]),
    )


def local_position_ned(packer: Packer, now_s: float, state: VehicleState, origin_ned_m: Vec3) -> bytes:
    """Position [m] relative to the vehicle's local origin (``origin_ned_m``, world NED), velocity [m/s]."""
    n, e, d = state.position_ned_m
    vn, ve, vd = state.velocity_ned_m_s
    return packer.pack(
        mavlink.MAVLink_local_position_ned_message,
        time_ms(now_s),
        n - origin_ned_m[0],
        e - origin_ned_m[1],
        d - origin_ned_m[2],
        vn,
        ve,
        vd,
    )


def attitude(packer: Packer, now_s: float, state: VehicleState) -> bytes:
    roll, pitch, yaw = state.attitude_rpy_rad
    p, q, r = state.angular_rate_frd_rad_s
    return packer.pack(mavlink.MAVLink_attitude_message, time_ms(now_s), roll, pitch, yaw, p, q, r)


def quaternion_wxyz(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[float, float, float, float]:
    """Body-to-NED rotation of a ZYX (yaw, pitch, roll) Euler sequence, Hamilton (w, x, y, z)."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def attitude_quaternion(packer: Packer, now_s: float, state: VehicleState) -> bytes:
    w, x, y, z = quaternion_wxyz(*state.attitude_rpy_rad)
    p, q, r = state.angular_rate_frd_rad_s
    return packer.pack(
        mavlink.MAVLink_attitude_quaternion_message, time_ms(now_s), w, x, y, z, p, q, r, [0.0, 0.0, 0.0, 0.0]
    )


def ground_speed_m_s(state: VehicleState) -> float:
    vn, ve, _ = state.velocity_ned_m_s
    return math.hypot(vn, ve)


def course_cdeg(state: VehicleState) -> int:
    """Course over ground; UINT16_MAX when standing (MAVLink's "unknown")."""
    vn, ve, _ = state.velocity_ned_m_s
    if math.hypot(vn, ve) < 0.2:
        return UINT16_MAX
    return round(math.degrees(math.atan2(ve, vn)) * 100.0) % 36000


def gps_raw_int(packer: Packer, geo: GeoScale, now_s: float, state: VehicleState) -> bytes:
    """A perfect 3-D fix (the truth), with a plausible HDOP/VDOP and 12 satellites."""
    north_m, east_m, down_m = state.position_ned_m
    lat_e7, lon_e7 = geo.lat_lon_e7(north_m, east_m)
    alt_mm = int(geo.amsl_m(down_m) * 1000.0)
    return packer.pack(
        mavlink.MAVLink_gps_raw_int_message,
        time_us(now_s),
        mavlink.GPS_FIX_TYPE_3D_FIX,
        lat_e7,
        lon_e7,
        alt_mm,
        80,
        120,
        int(ground_speed_m_s(state) * 100.0),
        course_cdeg(state),
        12,
        alt_mm,
        300,
        500,
        100,
        0,
        0,
    )


def vfr_hud(packer: Packer, geo: GeoScale, state: VehicleState, throttle: float) -> bytes:
    """Airspeed = ground speed (no wind); ``throttle`` is the mean ESC command, 0..1."""
    speed_m_s = ground_speed_m_s(state)
    heading_deg = round(math.degrees(state.attitude_rpy_rad[2])) % 360
    return packer.pack(
        mavlink.MAVLink_vfr_hud_message,
        speed_m_s,
        speed_m_s,
        heading_deg,
        max(0, min(100, round(throttle * 100.0))),
        geo.amsl_m(state.position_ned_m[2]),
        -state.velocity_ned_m_s[2],
    )


def extended_sys_state(packer: Packer, landed_state: MavLandedState) -> bytes:
    return packer.pack(
        mavlink.MAVLink_extended_sys_state_message, mavlink.MAV_VTOL_STATE_UNDEFINED, int(landed_state)
    )


def home_position(packer: Packer, geo: GeoScale, now_s: float, home_ned_m: Vec3, origin_ned_m: Vec3) -> bytes:
    lat_e7, lon_e7 = geo.lat_lon_e7(home_ned_m[0], home_ned_m[1])
    return packer.pack(
        mavlink.MAVLink_home_position_message,
        lat_e7,
        lon_e7,
        int(geo.amsl_m(home_ned_m[2]) * 1000.0),
        home_ned_m[0] - origin_ned_m[0],
        home_ned_m[1] - origin_ned_m[1],
        home_ned_m[2] - origin_ned_m[2],
        [1.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
        time_us(now_s),
    )


def system_time(packer: Packer, epoch_unix_s: float, now_s: float) -> bytes:
    """Unix time = the boot epoch plus *sim* time since boot: the sim's own calendar."""
    return packer.pack(mavlink.MAVLink_system_time_message, int((epoch_unix_s + now_s) * 1e6), time_ms(now_s))


def autopilot_version(packer: Packer, system_id: int) -> bytes:
    return packer.pack(
        mavlink.MAVLink_autopilot_version_message,
        CAPABILITIES,
        FLIGHT_SW_VERSION,
        0,
        0,
        0,
        [0] * 8,
        [0] * 8,
        [0] * 8,
        0,
        0,
        0x5C5C0000 + system_id,
    )


def mission_current(packer: Packer, seq: int, total: int, mission_state: int, in_mission_mode: bool) -> bytes:
    """mission_mode: 1 in a mode that flies the mission, 2 suspended (any other mode); 0 is "unknown"."""
    return packer.pack(
        mavlink.MAVLink_mission_current_message, seq, total, int(mission_state), 1 if in_mission_mode else 2
    )


def mission_item_reached(packer: Packer, seq: int) -> bytes:
    return packer.pack(mavlink.MAVLink_mission_item_reached_message, seq)


STATUSTEXT_MAX_CHARS = 50


def statustext(packer: Packer, severity: int, text: str) -> bytes:
    """One STATUSTEXT; longer texts are cut (the SITL's texts are written to fit)."""
    data = text.encode("utf-8", "replace")[:STATUSTEXT_MAX_CHARS]
    return packer.pack(mavlink.MAVLink_statustext_message, int(severity), data)


def obstacle_distance(
    packer: Packer, now_s: float, distances_m: np.ndarray, min_distance_m: float, max_distance_m: float
) -> bytes:
    """A north-aligned sweep: sector k at bearing 5k° (MAV_FRAME_LOCAL_NED, angle_offset 0).

    Distances are cm, at least min_distance; no hit (inf) is max_distance + 1 (MAVLink spec).
    """
    min_cm = round(min_distance_m * 100.0)
    max_cm = round(max_distance_m * 100.0)
    # inf (and anything past max, which the sensor never returns) becomes max + 1
    cm = np.maximum(np.minimum(np.rint(distances_m * 100.0), max_cm + 1), min_cm).astype(np.uint16)
    increment_deg = 360.0 / len(distances_m)
    return packer.pack(
        mavlink.MAVLink_obstacle_distance_message,
        time_us(now_s),
        mavlink.MAV_DISTANCE_SENSOR_LASER,
        cm.tolist(),
        round(increment_deg),
        min_cm,
        max_cm,
        increment_deg,
        0.0,
        mavlink.MAV_FRAME_LOCAL_NED,
    )


def command_ack(
    packer: Packer, command: int, result: int, target_system: int, target_component: int
) -> bytes:
    """COMMAND_ACK to the sender (progress and result_param2 0: every command completes at once)."""
    return packer.pack(
        mavlink.MAVLink_command_ack_message, command, int(result), 0, 0, target_system, target_component
    )


def param_id(raw: bytes | str) -> str:
    """PARAM_*.param_id (16 chars, NUL-padded unless exactly 16) -> the name."""
    text = raw.decode("ascii", "replace") if isinstance(raw, bytes | bytearray) else str(raw)
    return text.split("\x00", 1)[0]


def param_value(
    mav: MAV, name: str, value: float, is_int32: bool, count: int, index: int
) -> mavlink.MAVLink_message:
    """PARAM_VALUE with PX4's bytewise encoding: an INT32's bytes travel in the float's bytes."""
    if is_int32:
        wire_value = float(np.array([int(value)], dtype=np.int32).view(np.float32)[0])
        param_type = mavlink.MAV_PARAM_TYPE_INT32
    else:
        wire_value = float(value)
        param_type = mavlink.MAV_PARAM_TYPE_REAL32
    return mav.param_value_encode(name.encode("ascii"), wire_value, param_type, count, index)


def param_set_value(param_value: float, param_type: int) -> float:
    """PARAM_SET.param_value -> the number meant (bytewise-decoded for the 32-bit integer types)."""
    if param_type == mavlink.MAV_PARAM_TYPE_INT32:
        return float(np.array([param_value], dtype=np.float32).view(np.int32)[0])
    if param_type == mavlink.MAV_PARAM_TYPE_UINT32:
        return float(np.array([param_value], dtype=np.float32).view(np.uint32)[0])
    return float(param_value)


def mission_item_int(mav: MAV, item: MissionItem, target_system: int, target_component: int):
    return mav.mission_item_int_encode(
        target_system,
        target_component,
        item.seq,
        int(item.frame),
        int(item.command),
        int(item.current),
        int(item.autocontinue),
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        int(item.x),
        int(item.y),
        item.z,
        int(item.mission_type),
    )


_FLOAT_COORDINATE_FRAMES = {int(MavFrame.GLOBAL), int(MavFrame.GLOBAL_RELATIVE_ALT)}


def mission_item_from_wire(msg: mavlink.MAVLink_message) -> MissionItem:
    """MISSION_ITEM_INT (or a legacy float MISSION_ITEM, coordinates scaled to 1e-7 deg)."""
    if msg.get_type() == "MISSION_ITEM_INT":
        x, y = int(msg.x), int(msg.y)
    else:
        scale = 1e7 if msg.frame in _FLOAT_COORDINATE_FRAMES else 1.0
        if not (math.isfinite(msg.x) and math.isfinite(msg.y)):
            raise WireValueError(msg.get_type(), "x", msg.x)
        x, y = round(msg.x * scale), round(msg.y * scale)
    return MissionItem(
        seq=int(msg.seq),
        frame=int(msg.frame),
        command=int(msg.command),
        current=int(msg.current),
        autocontinue=int(msg.autocontinue),
        param1=float(msg.param1),
        param2=float(msg.param2),
        param3=float(msg.param3),
        param4=float(msg.param4),
        x=x,
        y=y,
        z=float(msg.z),
        mission_type=int(msg.mission_type),
    )


def setpoint_from_local_ned(
    msg: mavlink.MAVLink_message, origin_ned_m: Vec3, state: VehicleState
) -> Setpoint:
    """SET_POSITION_TARGET_LOCAL_NED -> a world-NED Setpoint, honouring type_mask.

    Frames: LOCAL_NED (relative to the local origin), LOCAL_OFFSET_NED (relative to the
    vehicle), BODY_NED / BODY_OFFSET_NED (relative to the vehicle, rotated by its yaw).
    Ignored position axes become NaN, so velocity drives them.
    """
    name = "SET_POSITION_TARGET_LOCAL_NED"
    mask = int(msg.type_mask)
    frame = int(msg.coordinate_frame)
    n0, e0, d0 = state.position_ned_m
    yaw = state.attitude_rpy_rad[2]
    if frame == mavlink.MAV_FRAME_LOCAL_NED:
        base, rotate = origin_ned_m, False
    elif frame == mavlink.MAV_FRAME_LOCAL_OFFSET_NED:
        base, rotate = (n0, e0, d0), False
    elif frame in (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED):
        base, rotate = (n0, e0, d0), True
    else:
        raise WireValueError(name, "coordinate_frame", frame)

    def turn(a: float, b: float) -> tuple[float, float]:
        if not rotate:
            return a, b
        return a * math.cos(yaw) - b * math.sin(yaw), a * math.sin(yaw) + b * math.cos(yaw)

    position = None
    if mask & (IGNORE_X | IGNORE_Y | IGNORE_Z) != (IGNORE_X | IGNORE_Y | IGNORE_Z):
        x = msg.x if not mask & IGNORE_X else 0.0
        y = msg.y if not mask & IGNORE_Y else 0.0
        _require_finite(name, ("x", x), ("y", y), ("z", msg.z if not mask & IGNORE_Z else 0.0))
        dn, de = turn(x, y)
        position = (
            base[0] + dn if not mask & IGNORE_X else math.nan,
            base[1] + de if not mask & IGNORE_Y else math.nan,
            base[2] + msg.z if not mask & IGNORE_Z else math.nan,
        )
    velocity = None
    if mask & (IGNORE_VX | IGNORE_VY | IGNORE_VZ) != (IGNORE_VX | IGNORE_VY | IGNORE_VZ):
        vx = msg.vx if not mask & IGNORE_VX else 0.0
        vy = msg.vy if not mask & IGNORE_VY else 0.0
        vz = msg.vz if not mask & IGNORE_VZ else 0.0
        _require_finite(name, ("vx", vx), ("vy", vy), ("vz", vz))
        vn, ve = turn(vx, vy)
        velocity = (vn, ve, vz)
    yaw_sp = None
    if not mask & IGNORE_YAW:
        _require_finite(name, ("yaw", msg.yaw))
        yaw_sp = msg.yaw + (yaw if rotate else 0.0)
    if position is None and velocity is None and yaw_sp is None:
        raise WireValueError(name, "type_mask", mask)
    return Setpoint(position_ned_m=position, velocity_ned_m_s=velocity, yaw_rad=yaw_sp)


def setpoint_from_global_int(msg: mavlink.MAVLink_message, geo: GeoScale, home_down_m: float) -> Setpoint:
    """SET_POSITION_TARGET_GLOBAL_INT (frames GLOBAL_INT, GLOBAL_RELATIVE_ALT_INT) -> world-NED Setpoint."""
    name = "SET_POSITION_TARGET_GLOBAL_INT"
    mask = int(msg.type_mask)
    frame = int(msg.coordinate_frame)
    if frame not in (
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    ):
        raise WireValueError(name, "coordinate_frame", frame)
    relative = frame in (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT)
    position = None
    if mask & (IGNORE_X | IGNORE_Y | IGNORE_Z) != (IGNORE_X | IGNORE_Y | IGNORE_Z):
        if not (abs(msg.lat_int) <= 900_000_000 and abs(msg.lon_int) <= 1_800_000_000):
            raise WireValueError(name, "lat_int/lon_int", (msg.lat_int, msg.lon_int))
        _require_finite(name, ("alt", msg.alt))
        north_m, east_m = geo.north_east_m(msg.lat_int, msg.lon_int)
        down_m = home_down_m - msg.alt if relative else geo.down_m(msg.alt)
        position = (
            north_m if not mask & IGNORE_X else math.nan,
            east_m if not mask & IGNORE_Y else math.nan,
            down_m if not mask & IGNORE_Z else math.nan,
        )
    velocity = None
    if mask & (IGNORE_VX | IGNORE_VY | IGNORE_VZ) != (IGNORE_VX | IGNORE_VY | IGNORE_VZ):
        _require_finite(name, ("vx", msg.vx), ("vy", msg.vy), ("vz", msg.vz))
        velocity = (
            msg.vx if not mask & IGNORE_VX else 0.0,
            msg.vy if not mask & IGNORE_VY else 0.0,
            msg.vz if not mask & IGNORE_VZ else 0.0,
        )
    yaw_sp = None
    if not mask & IGNORE_YAW:
        _require_finite(name, ("yaw", msg.yaw))
        yaw_sp = float(msg.yaw)
    if position is None and velocity is None and yaw_sp is None:
        raise WireValueError(name, "type_mask", mask)
    return Setpoint(position_ned_m=position, velocity_ned_m_s=velocity, yaw_rad=yaw_sp)


def _require_finite(message: str, *fields: tuple[str, float]) -> None:
    for field, value in fields:
        if not math.isfinite(value):
            raise WireValueError(message, field, value)


def timesync_reply(mav: MAV, msg: mavlink.MAVLink_message, now_s: float) -> mavlink.MAVLink_message | None:
    """Answer a TIMESYNC request (tc1 == 0) with our sim time [ns]; responses are not ours to answer."""
    if msg.tc1 != 0:
        return None
    return mav.timesync_encode(int(now_s * 1e9), msg.ts1)


FTP_OPCODE_NAK = 129
FTP_ERROR_UNKNOWN_COMMAND = 7
"""MAVLink FTP: a NAK with 'unknown command' tells a client the vehicle has no MAVFTP."""


def ftp_nak(mav: MAV, msg: mavlink.MAVLink_message, target_system: int, target_component: int):
    """Refuse a FILE_TRANSFER_PROTOCOL request: header echoed (seq + 1), opcode NAK, one error byte."""
    request = bytes(msg.payload)
    seq = (request[0] | request[1] << 8) + 1
    payload = bytearray(251)
    payload[0], payload[1] = seq & 0xFF, (seq >> 8) & 0xFF
    payload[2] = request[2]  # session
    payload[3] = FTP_OPCODE_NAK
    payload[4] = 1  # data size
    payload[5] = request[3]  # the opcode refused
    payload[12] = FTP_ERROR_UNKNOWN_COMMAND
    return mav.file_transfer_protocol_encode(0, target_system, target_component, list(payload))
