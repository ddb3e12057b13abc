"""The ground station's MAVLink side: every autopilot on one UDP port, per-sysid state, safety overrides.

Vehicles send MAVLink 2 to the ground-station port (PX4 SITL convention, 14550), all on one
socket, told apart by system id; each answers whoever talks to it. The monitor owns a plain
UDP socket and pymavlink's parser instead of ``mavutil.mavlink_connection``: a ``udpin``
mavutil connection replies to whichever address spoke last, so with six vehicles on one port
a command for UAV 2 could go to UAV 5. Here the source address is remembered per system id.

It is poll-driven (``poll`` drains the socket without blocking, from the UI's timer thread),
so nothing is shared with a reader thread. Safety overrides (``COMMAND_LONG``) are sent at
once and confirmed later: each waits for its ``COMMAND_ACK`` (same command, from that system)
and is re-sent with ``confirmation`` + 1 up to ``COMMAND_TRIES`` times, one ``ACK_TIMEOUT_S``
apart, as MAVLink's command protocol says; the outcome — accepted, the result name on
refusal, or no answer — goes into the event log. Every packet in and out is handed to
``on_packet`` (the recorder's ``.tlog``) with its wall-clock µs timestamp.
"""

from __future__ import annotations

import math
import os
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

os.environ.setdefault("MAVLINK20", "1")  # pymavlink reads this at import: MAVLink 2 framing
from pymavlink.dialects.v20 import common as mavlink

from groundstation.app.picture import EventKind, TeamPicture, Telemetry
from groundstation.commands import CommandRefused, TeamAction

GCS_SYSID, GCS_COMPID = 255, 190  # MAVProxy and QGroundControl's ground-station identity
AUTOPILOT_COMPID = 1
ACK_TIMEOUT_S = 1.0
COMMAND_TRIES = 3
MAX_DATAGRAMS_PER_POLL = 2000
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
PX4_MAIN_AUTO = 4
PX4_SUB_LOITER, PX4_SUB_MISSION = 3, 4

# PX4's custom_mode (px4_custom_mode.h), written out here rather than taken from sitl.mav_enums:
# the ground station flies real PX4s too and does not depend on the simulator.
PX4_MODES = {  # (main, sub) of PX4's custom_mode -> the name PX4's ground stations show
    (1, 0): "MANUAL",
    (2, 0): "ALTCTL",
    (3, 0): "POSCTL",
    (5, 0): "ACRO",
    (6, 0): "OFFBOARD",
    (7, 0): "STABILIZED",
    (4, 1): "AUTO_READY",
    (4, 2): "AUTO_TAKEOFF",
    (4, 3): "AUTO_LOITER",
    (4, 4): "AUTO_MISSION",
    (4, 5): "AUTO_RTL",
    (4, 6): "AUTO_LAND",
}

NAN = math.nan
OVERRIDES: dict[TeamAction, tuple[int, tuple[float, ...]]] = {  # action -> MAV_CMD and its 7 params
    TeamAction.RTL: (mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, (0, 0, 0, 0, 0, 0, 0)),
    TeamAction.LAND: (mavlink.MAV_CMD_NAV_LAND, (0, 0, 0, NAN, NAN, NAN, NAN)),
    TeamAction.HOLD: (
        mavlink.MAV_CMD_DO_SET_MODE,
        (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_AUTO, PX4_SUB_LOITER, 0, 0, 0, 0),
    ),
    TeamAction.PAUSE: (
        mavlink.MAV_CMD_DO_SET_MODE,
        (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_AUTO, PX4_SUB_LOITER, 0, 0, 0, 0),
    ),
    TeamAction.RESUME: (
        mavlink.MAV_CMD_DO_SET_MODE,
        (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_AUTO, PX4_SUB_MISSION, 0, 0, 0, 0),
    ),
}


class MavlinkUrlError(ValueError):
    """A ``--mavlink`` URL this monitor cannot listen on; the message says which forms it takes."""


def parse_udpin(url: str) -> tuple[str, int]:
    """``udpin:HOST:PORT`` (or ``udpin://HOST:PORT``, ``udp:`` alike) -> (host, port)."""
    scheme, sep, rest = url.partition(":")
    rest = rest.removeprefix("//")
    host, _, port = rest.rpartition(":")
    if not sep or scheme not in ("udpin", "udp") or not host or not port.isdigit() or int(port) > 65535:
        raise MavlinkUrlError(f"--mavlink {url!r}: the ground station listens on UDP: udpin:0.0.0.0:14550")
    return host, int(port)


def mode_name(custom_mode: int) -> str:
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    return PX4_MODES.get((main, sub if main == PX4_MAIN_AUTO else 0), f"custom {custom_mode:#x}")


def _enum_name(enum: str, value: int, prefix: str) -> str:
    entry = mavlink.enums.get(enum, {}).get(value)
    return entry.name.removeprefix(prefix) if entry is not None else str(value)


@dataclass
class _Pending:
    """A COMMAND_LONG sent and not yet settled by its COMMAND_ACK (or by running out of tries)."""

    sysid: int
    command: int
    params: tuple[float, ...]
    sent_s: float
    tries: int = 1


class MavlinkMonitor:
    """Listens on the ground-station port; see the module docstring."""

    def __init__(
        self,
        url: str,
        on_packet: Callable[[int, bytes], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.address = parse_udpin(url)
        self.on_packet = on_packet
        self.clock = clock
        self.mav = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self.mav.robust_parsing = True
        self.addresses: dict[int, tuple[str, int]] = {}
        self.telemetry: dict[int, Telemetry] = {}
        self.pending: list[_Pending] = []
        self.bad_packets = 0
        self._sock: socket.socket | None = None
        self._updated: set[int] = set()

    def open(self) -> MavlinkMonitor:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(self.address)
        except OSError as error:
            sock.close()
            host, port = self.address
            raise MavlinkUrlError(f"cannot listen on udp {host}:{port}: {error}") from None
        sock.setblocking(False)
        self._sock = sock
        return self

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    @property
    def port(self) -> int:
        return self._sock.getsockname()[1] if self._sock else self.address[1]

    # ------------------------------------------------------------------------------------ receiving

    def poll(self, picture: TeamPicture) -> int:
        """Read every waiting datagram into ``picture``, settle ACKs and retries; returns messages read."""
        count = 0
        now_s = self.clock()
        for _ in range(MAX_DATAGRAMS_PER_POLL):
            try:
                data, address = self._sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            stamp_us = int(time.time() * 1e6)
            for message in self.mav.parse_buffer(data) or ():
                if isinstance(message, mavlink.MAVLink_bad_data):
                    self.bad_packets += 1
                    continue
                count += 1
                if self.on_packet is not None:
                    self.on_packet(stamp_us, bytes(message.get_msgbuf()))
                self.handle_message(message, address, now_s, picture)
        for sysid in self._updated:
            picture.apply_telemetry(self.telemetry[sysid])
        self._updated.clear()
        self._retry(now_s, picture)
        return count

    def handle_message(self, message, address: tuple[str, int], now_s: float, picture: TeamPicture) -> None:
        sysid, kind = message.get_srcSystem(), message.get_type()
        if message.get_srcComponent() != AUTOPILOT_COMPID or sysid == GCS_SYSID:
            return
        self.addresses[sysid] = address
        held = self.telemetry.get(sysid) or Telemetry(sysid, now_s)
        update: dict = {"received_s": now_s}
        if kind == "HEARTBEAT":
            update |= {
                "vehicle_type": _enum_name("MAV_TYPE", message.type, "MAV_TYPE_"),
                "mode": mode_name(message.custom_mode),
                "armed": bool(message.base_mode & MAV_MODE_FLAG_SAFETY_ARMED),
            }
        elif kind == "GLOBAL_POSITION_INT":
            update |= {
                "alt_m": message.relative_alt / 1000.0,
                "lat_deg": message.lat / 1e7,
                "lon_deg": message.lon / 1e7,
                "time_boot_ms": int(message.time_boot_ms),
                "ground_speed_m_s": math.hypot(message.vx, message.vy) / 100.0,
            }
            if message.hdg != 65535:
                update["heading_deg"] = message.hdg / 100.0
        elif kind == "VFR_HUD":
            update |= {"ground_speed_m_s": float(message.groundspeed), "heading_deg": float(message.heading)}
        elif kind == "SYS_STATUS" and message.battery_remaining >= 0:
            update["battery_frac"] = message.battery_remaining / 100.0
        elif kind == "GPS_RAW_INT":
            satellites = None if message.satellites_visible == 255 else message.satellites_visible
            update |= {
                "gps_fix": _enum_name("GPS_FIX_TYPE", message.fix_type, "GPS_FIX_TYPE_"),
                "satellites": satellites,
            }
        elif kind == "STATUSTEXT":
            severity = _enum_name("MAV_SEVERITY", message.severity, "MAV_SEVERITY_")
            picture.apply_statustext(now_s, sysid, severity, message.text)
        elif kind == "COMMAND_ACK":
            self._settle(sysid, message.command, message.result, now_s, picture)
        self.telemetry[sysid] = replace(held, **update)
        self._updated.add(sysid)

    # ----------------------------------------------------------------------------------- commanding

    def override(self, action: TeamAction, sysids: tuple[int, ...], picture: TeamPicture) -> list[str]:
        """Send the MAVLink side of ``action`` to each UAV; returns one line per UAV (ACKs come later)."""
        command, params = OVERRIDES[action]
        name = _enum_name("MAV_CMD", command, "MAV_CMD_")
        lines = []
        for sysid in sysids:
            if sysid not in self.addresses:
                lines.append(f"UAV {sysid}: not heard on MAVLink, {name} not sent")
                continue
            self.pending = [p for p in self.pending if not (p.sysid == sysid and p.command == command)]
            self.pending.append(_Pending(sysid, command, params, self.clock()))
            self._send_command(sysid, command, params, confirmation=0)
            lines.append(f"UAV {sysid}: {name} sent over MAVLink, waiting for its ACK")
        targets = ", ".join(map(str, sysids))
        picture.log(self.clock(), EventKind.COMMAND, f"{action.value} override → UAV {targets}")
        return lines

    def send_command(self, sysid: int, command: int, params: tuple[float, ...]) -> None:
        """Send one COMMAND_LONG to an autopilot heard before (used by overrides and tests' set-up)."""
        if sysid not in self.addresses:
            raise CommandRefused(f"UAV {sysid} not heard on MAVLink")
        self._send_command(sysid, command, params, 0)

    def _send_command(self, sysid: int, command: int, params: tuple[float, ...], confirmation: int) -> None:
        message = self.mav.command_long_encode(sysid, AUTOPILOT_COMPID, command, confirmation, *params)
        data = message.pack(self.mav)
        if self.on_packet is not None:
            self.on_packet(int(time.time() * 1e6), data)
        self._sock.sendto(data, self.addresses[sysid])

    def _settle(self, sysid: int, command: int, result: int, now_s: float, picture: TeamPicture) -> None:
        for pending in [p for p in self.pending if p.sysid == sysid and p.command == command]:
            if result == mavlink.MAV_RESULT_IN_PROGRESS:
                pending.sent_s = now_s
                continue
            self.pending.remove(pending)
            name = _enum_name("MAV_CMD", command, "MAV_CMD_")
            if result == mavlink.MAV_RESULT_ACCEPTED:
                picture.log(now_s, EventKind.COMMAND, f"UAV {sysid}: {name} accepted", sysid)
            else:
                verdict = _enum_name("MAV_RESULT", result, "MAV_RESULT_")
                picture.warn(now_s, f"UAV {sysid}: {name} refused by the autopilot ({verdict})", sysid)

    def _retry(self, now_s: float, picture: TeamPicture) -> None:
        for pending in list(self.pending):
            if now_s - pending.sent_s < ACK_TIMEOUT_S:
                continue
            name = _enum_name("MAV_CMD", pending.command, "MAV_CMD_")
            if pending.tries >= COMMAND_TRIES:
                self.pending.remove(pending)
                picture.warn(
                    now_s,
                    f"UAV {pending.sysid}: {name} got no ACK after {pending.tries} tries",
                    pending.sysid,
                )
                continue
            self._send_command(pending.sysid, pending.command, pending.params, pending.tries)
            pending.tries += 1
            pending.sent_s = now_s
