"""MAVLink 2 over UDP for one vehicle: PX4 SITL's socket layout, datagram-safe decoding.

Each vehicle has two links, as PX4 SITL has two MAVLink instances: the *companion* link
sends to 127.0.0.1:companion_base+i, the *gcs* link to 127.0.0.1:gcs_port, each from a socket
of its own bound to an ephemeral port (``local_port`` 0) or a given one. A client answers to
the source address of what it received, so the ground stations of all vehicles can share one
port and still reach each vehicle's own socket; every address that sends us valid MAVLink
becomes a peer of that link and receives its telemetry too ("answers whoever talks to it")
until it has been silent for 10 s of wall time.
A message addressed to another vehicle of the same world is handed to that vehicle, which
answers from its own socket: a ground station that replies to whichever vehicle spoke last
(pymavlink's ``udpin``, MAVProxy) still reaches every vehicle on the shared port. Messages for
systems not in the world are dropped and counted, as PX4 drops them.

Decoding is per datagram, not per stream: a UDP datagram holds whole packets, so a
truncated or corrupt one is dropped alone. pymavlink's streaming ``parse_buffer`` was
rejected because a truncated packet leaves bytes in its buffer that swallow the next good
packet (measured). Every rejected input is counted in ``InputCounters``; nothing raises.

pymavlink comes in through ``mavlink_convert``, which sets ``MAVLINK20=1`` before importing
it, in the ``common`` dialect (it has OBSTACLE_DISTANCE).
"""

from __future__ import annotations

import logging
import math
import socket
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sitl import mavlink_convert as convert
from sitl.autopilot import Armed, Autopilot, Disarmed, HomeChanged, ModeChanged, StatusText
from sitl.energy import BatteryState
from sitl.mav_enums import FlightMode, MavState
from sitl.mavlink_convert import GeoScale, WireValueError, mavlink
from sitl.mission import MissionCurrentChanged, MissionItemReached
from sitl.mission_protocol import MissionProtocol, PeerKey
from sitl.param_protocol import ParamProtocol
from sitl.params import ParamSet
from sitl.state import Vec3, VehicleState
from sitl.telemetry import HEARTBEAT_WALL_PERIOD_S, Stream, TelemetrySchedule, WallTimer

Address = tuple[str, int]

MAX_PEERS_PER_LINK = 8  # a link keeps answering this many distinct clients
# a client silent this long [s wall] is no longer sent telemetry (clients heartbeat at 1 Hz)
PEER_SILENCE_WALL_S = 10.0
DATAGRAM_MAX_BYTES = 65535
# a flush packs a peer's queued packets into datagrams of at most this size: under the 1500-byte
# Ethernet MTU less IP and UDP headers, so a link to a real network is not fragmented either
DATAGRAM_PACK_BYTES = 1400


@dataclass
class InputCounters:
    """What a vehicle received and dropped: garbage is counted, never raised."""

    packets: int = 0
    bad_bytes: int = 0  # bytes that were not the start of a packet
    bad_packets: int = 0  # truncated, bad CRC, bad length
    unknown_ids: int = 0  # valid framing, message id not in the dialect
    wrong_target: int = 0  # addressed to a system not in this world, or another component
    routed: int = 0  # addressed to another vehicle of this world: handed to it
    unhandled: int = 0  # valid messages this autopilot does not act on
    rejected: int = 0  # handled but refused (bad field values)


def new_mavlink(system_id: int, component_id: int) -> mavlink.MAVLink:
    """A pymavlink encoder/decoder for one vehicle (MAVLink 2, common dialect)."""
    mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    mav.robust_parsing = True
    return mav


def decode_datagram(
    mav: mavlink.MAVLink, data: bytes, counters: InputCounters
) -> list[mavlink.MAVLink_message]:
    """Every well-formed packet of one UDP datagram; the rest is counted and dropped."""
    messages: list[mavlink.MAVLink_message] = []
    i, size = 0, len(data)
    while i < size:
        total = convert.packet_size(data, i)
        if total is None:
            counters.bad_bytes += 1
            i += 1
            continue
        if i + total > size:
            counters.bad_packets += 1
            return messages
        try:
            message = mav.decode(bytearray(data[i : i + total]))
        except (mavlink.MAVError, ValueError, TypeError, IndexError, UnicodeDecodeError):
            counters.bad_packets += 1
            i += 1  # resynchronise on the next marker
            continue
        i += total
        if isinstance(message, mavlink.MAVLink_unknown):
            counters.unknown_ids += 1
            continue
        counters.packets += 1
        messages.append(message)
    return messages


class UdpLink:
    """One MAVLink link: our own UDP socket, a default peer, and the peers that talked to us.

    Packets are queued per destination and sent at ``flush`` (the world flushes once per physics
    step), packed several to a datagram as PX4's MAVLink module packs its UDP output: the streams
    due at one step (the 10 Hz ones fall on the same steps) wake a client's receive thread once
    instead of once each. Clients parse every packet of a datagram (MAVSDK, pymavlink, MAVProxy).
    The world's own CPU did not change measurably (41–53 ms per sim second for 6 vehicles).
    """

    def __init__(self, host: str, default_peer: Address, local_port: int = 0) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind((host, local_port))
        self.sock.setblocking(False)
        self.local_address: Address = self.sock.getsockname()
        self.default_peer = default_peer
        self.peers: list[Address] = [default_peer]
        self._heard_wall_s: dict[Address, float] = {}
        self.socket_errors = 0  # sends and receives the OS refused (no listener, ICMP)
        self._seq = 0  # this link's MAVLink sequence number (clients measure loss per link)
        self._outbox: dict[Address, bytearray] = {}  # packets queued per destination until flush
        self.queued = False  # something waits in the outbox (most physics steps queue nothing)

    def learn_peer(self, address: Address, wall_s: float) -> None:
        """Answer ``address`` from now on (it sent us valid MAVLink)."""
        if address not in self.peers:
            if len(self.peers) >= MAX_PEERS_PER_LINK:
                return
            self.peers.append(address)
        self._heard_wall_s[address] = wall_s

    def forget_silent_peers(self, wall_s: float) -> None:
        """Stop sending to peers silent for ``PEER_SILENCE_WALL_S`` (the default peer stays)."""
        for address, heard_s in list(self._heard_wall_s.items()):
            if wall_s - heard_s > PEER_SILENCE_WALL_S:
                del self._heard_wall_s[address]
                if address != self.default_peer:
                    self.peers.remove(address)

    def _stamp(self, data: bytes) -> bytes:
        stamped = convert.with_sequence(data, self._seq)
        self._seq = (self._seq + 1) & 0xFF
        return stamped

    def send(self, data: bytes) -> None:
        """Queue for every peer, with this link's next sequence number (sent at ``flush``)."""
        data = self._stamp(data)
        for peer in self.peers:
            self._queue(peer, data)

    def send_to(self, data: bytes, address: Address) -> None:
        """Queue for ``address`` alone (a reply), with this link's next sequence number."""
        self._queue(address, self._stamp(data))

    def _queue(self, address: Address, packet: bytes) -> None:
        box = self._outbox.setdefault(address, bytearray())
        if box and len(box) + len(packet) > DATAGRAM_PACK_BYTES:
            self._send(address, box)
            box.clear()
        box += packet
        self.queued = True

    def flush(self) -> None:
        """Send what was queued: one datagram per peer, more only past ``DATAGRAM_PACK_BYTES``."""
        if not self.queued:
            return
        for address, box in self._outbox.items():
            if box:
                self._send(address, box)
                box.clear()
        self.queued = False

    def _send(self, address: Address, datagram: bytearray) -> None:
        """A peer with no listener is not an error worth more than a count."""
        try:
            self.sock.sendto(datagram, address)
        except OSError:
            self.socket_errors += 1

    def receive(self) -> list[tuple[bytes, Address]]:
        """Every datagram waiting on the socket (non-blocking)."""
        datagrams: list[tuple[bytes, Address]] = []
        while True:
            try:
                datagrams.append(self.sock.recvfrom(DATAGRAM_MAX_BYTES))
            except (BlockingIOError, InterruptedError):
                return datagrams
            except OSError:
                self.socket_errors += 1  # ICMP "port unreachable" surfacing on recv
                return datagrams

    def close(self) -> None:
        self.flush()
        self.sock.close()


class TelemetrySource(Protocol):
    """What the endpoint reads about its vehicle when it publishes (the world's vehicle slot)."""

    state: VehicleState
    battery: BatteryState
    throttle: float  # mean ESC command, 0..1
    sweep_m: np.ndarray | None  # latest range sweep (72,), metres, inf = no hit
    range_min_m: float
    range_max_m: float


@dataclass
class _Link:
    """One of a vehicle's links with its own telemetry schedule."""

    link: UdpLink
    schedule: TelemetrySchedule


Send = Callable[[mavlink.MAVLink_message], None]  # a reply to the peer that sent the message
Handler = Callable[[mavlink.MAVLink_message, PeerKey, Send, _Link, float], bool | None]
"""``handle_<message>(msg, peer, send, link, wall_s)``; False counts the message as rejected."""


# Commands the endpoint answers itself (telemetry and mission bookkeeping); the rest go to the autopilot.
_CMD_SET_MESSAGE_INTERVAL = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
_CMD_GET_MESSAGE_INTERVAL = mavlink.MAV_CMD_GET_MESSAGE_INTERVAL
_CMD_REQUEST_MESSAGE = mavlink.MAV_CMD_REQUEST_MESSAGE
_CMD_REQUEST_CAPABILITIES = mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
_CMD_GET_HOME_POSITION = mavlink.MAV_CMD_GET_HOME_POSITION
_CMD_DO_SET_MISSION_CURRENT = mavlink.MAV_CMD_DO_SET_MISSION_CURRENT
_GLOBAL_FRAMES = {
    mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
}
# A broken handler (a bug, not bad input) must not take the world down: these are caught, counted, logged.
_HANDLER_ERRORS = (ValueError, ArithmeticError, TypeError, KeyError, IndexError, AttributeError)

log = logging.getLogger(__name__)


class VehicleEndpoint:
    """One vehicle's MAVLink face: decodes and dispatches what arrives, publishes what is due.

    ``links[0]`` is the companion link, ``links[1]`` the ground-station link; each has its own
    telemetry schedule. Handlers are named ``handle_<message>``; the mission and parameter
    protocols live in their own modules and are dispatched from the same table.
    """

    def __init__(
        self,
        system_id: int,
        links: list[tuple[UdpLink, TelemetrySchedule]],
        autopilot: Autopilot,
        params: ParamSet,
        geo: GeoScale,
        origin_ned_m: Vec3,
        epoch_unix_s: float,
        on_param_change: Callable[[str, float], None],
    ) -> None:
        self.system_id = system_id
        self.mav = new_mavlink(system_id, mavlink.MAV_COMP_ID_AUTOPILOT1)
        self.packer = convert.Packer(self.mav)
        self.counters = InputCounters()
        self.links = [_Link(link, schedule) for link, schedule in links]
        self._autopilot = autopilot
        self._params = params
        self._geo = geo
        self._origin_ned_m = origin_ned_m
        self._epoch_unix_s = epoch_unix_s
        self._heartbeat = WallTimer(HEARTBEAT_WALL_PERIOD_S)
        self.route: Callable[[int], VehicleEndpoint | None] | None = None  # system id -> its endpoint
        self._now_s = 0.0
        self._source: TelemetrySource | None = None
        self.missions = MissionProtocol(self.mav, autopilot, self.statustext)
        self.params = ParamProtocol(self.mav, params, self.broadcast, self.statustext, on_param_change)
        self._handlers: dict[str, Handler] = {
            "HEARTBEAT": self.handle_heartbeat,
            "COMMAND_LONG": self.handle_command_long,
            "COMMAND_INT": self.handle_command_int,
            "SET_POSITION_TARGET_LOCAL_NED": self.handle_set_position_target_local_ned,
            "SET_POSITION_TARGET_GLOBAL_INT": self.handle_set_position_target_global_int,
            "TIMESYNC": self.handle_timesync,
            "FILE_TRANSFER_PROTOCOL": self.handle_file_transfer_protocol,
        }
        for name, handler in self.missions.handlers.items():
            self._handlers[name] = self._mission_handler(handler)
        for name, handler in self.params.handlers.items():
            self._handlers[name] = self._param_handler(handler)
        self._encoders: dict[Stream, Callable[[TelemetrySource, float], bytes | None]] = {
            Stream.HEARTBEAT: lambda src, now_s: self._heartbeat_message(),
            Stream.SYS_STATUS: lambda src, now_s: convert.sys_status(
                self.packer, src.battery, self._armable(src), self._inside_fence(src)
            ),
            Stream.SYSTEM_TIME: lambda src, now_s: convert.system_time(
                self.packer, self._epoch_unix_s, now_s
            ),
            Stream.GPS_RAW_INT: lambda src, now_s: convert.gps_raw_int(
                self.packer, self._geo, now_s, src.state
            ),
            Stream.ATTITUDE: lambda src, now_s: convert.attitude(self.packer, now_s, src.state),
            Stream.ATTITUDE_QUATERNION: lambda src, now_s: convert.attitude_quaternion(
                self.packer, now_s, src.state
            ),
            Stream.LOCAL_POSITION_NED: lambda src, now_s: convert.local_position_ned(
                self.packer, now_s, src.state, self._origin_ned_m
            ),
            Stream.GLOBAL_POSITION_INT: lambda src, now_s: convert.global_position_int(
                self.packer, self._geo, now_s, src.state, self._home_ned_m()[2]
            ),
            Stream.MISSION_CURRENT: lambda src, now_s: self._mission_current_message(),
            Stream.VFR_HUD: lambda src, now_s: convert.vfr_hud(
                self.packer, self._geo, src.state, src.throttle
            ),
            Stream.BATTERY_STATUS: lambda src, now_s: convert.battery_status(self.packer, src.battery),
            Stream.AUTOPILOT_VERSION: lambda src, now_s: convert.autopilot_version(
                self.packer, self.system_id
            ),
            Stream.HOME_POSITION: lambda src, now_s: convert.home_position(
                self.packer, self._geo, now_s, self._home_ned_m(), self._origin_ned_m
            ),
            Stream.EXTENDED_SYS_STATE: lambda src, now_s: convert.extended_sys_state(
                self.packer, self._autopilot.landed_state
            ),
            Stream.OBSTACLE_DISTANCE: self._obstacle_distance_message,
        }

    # ---- output -------------------------------------------------------------------------

    def broadcast(self, message: mavlink.MAVLink_message) -> None:
        """To every peer of every link."""
        self.broadcast_packed(message.pack(self.mav))

    def broadcast_packed(self, data: bytes) -> None:
        """A packed packet to every peer of every link."""
        for entry in self.links:
            entry.link.send(data)

    def statustext(self, severity: int, text: str) -> None:
        self.broadcast_packed(convert.statustext(self.packer, severity, text))

    def publish(self, source: TelemetrySource, now_s: float, wall_s: float) -> None:
        """Heartbeat (wall time), autopilot events, then every stream due on each link (sim time)."""
        self._now_s = now_s
        self._source = source
        if self._heartbeat.due(wall_s):
            self.broadcast_packed(self._heartbeat_message())
            for entry in self.links:
                entry.link.forget_silent_peers(wall_s)
        events = self._autopilot.drain_events()
        for event in events:
            self._publish_event(event)
        packed: dict[Stream, bytes] | None = None
        for entry in self.links:
            due = entry.schedule.due(now_s)
            if not due:
                continue  # the usual case on a physics step
            if packed is None:
                packed = {}
            for stream in due:
                data = packed.get(stream)
                if data is None:
                    data = self._encoders[stream](source, now_s)
                    if data is None:
                        continue
                    packed[stream] = data
                entry.link.send(data)
        if self.missions.uploads_in_flight:
            self.missions.tick(wall_s)

    def _publish_event(self, event) -> None:
        if isinstance(event, StatusText):
            self.statustext(int(event.severity), event.text)
        elif isinstance(event, MissionItemReached):
            self.broadcast_packed(convert.mission_item_reached(self.packer, event.seq))
        elif isinstance(event, MissionCurrentChanged):
            self.broadcast_packed(self._mission_current_message())
        elif isinstance(event, HomeChanged):
            self.broadcast_packed(self._encoders[Stream.HOME_POSITION](self._source, self._now_s))
        elif isinstance(event, ModeChanged | Armed | Disarmed):
            self.broadcast_packed(
                self._heartbeat_message()
            )  # clients see the change without a heartbeat's wait

    def _heartbeat_message(self) -> bytes:
        ap = self._autopilot
        return convert.heartbeat(self.packer, ap.mode, ap.armed, ap.system_status)

    def _mission_current_message(self) -> bytes:
        ap = self._autopilot
        return convert.mission_current(
            self.packer,
            ap.mission_current,
            len(ap.mission),
            ap.mission_state,
            ap.mode == FlightMode.AUTO_MISSION,
        )

    def _obstacle_distance_message(self, source: TelemetrySource, now_s: float):
        if source.sweep_m is None:
            return None
        return convert.obstacle_distance(
            self.packer, now_s, source.sweep_m, source.range_min_m, source.range_max_m
        )

    def _armable(self, source: TelemetrySource) -> bool:
        """What the autopilot's arming check looks at: not crashed, battery above BAT_LOW_THR."""
        return (
            self._autopilot.system_status != MavState.EMERGENCY
            and source.battery.remaining > self._params.get("BAT_LOW_THR")
        )

    def _inside_fence(self, source: TelemetrySource) -> bool:
        """SYS_STATUS's geofence health: the vehicle inside the autopilot's fence (or none set).

        Derived from the fence and the position, the same test the autopilot's geofence failsafe
        makes, because the autopilot keeps its breach flag private.
        """
        fence = self._autopilot.fence
        return fence is None or fence.contains(source.state.position_ned_m)

    def _home_ned_m(self) -> Vec3:
        return self._autopilot.home.position_ned_m

    # ---- input --------------------------------------------------------------------------

    def dispatch_routed(
        self, msg: mavlink.MAVLink_message, entry_index: int, address: Address, now_s: float, wall_s: float
    ) -> None:
        """A message for us that reached another vehicle's socket: handled as if it had come here.

        Replies leave from our own socket of the same link, so the client learns our address.
        """
        self._now_s = now_s
        self._dispatch(msg, self.links[entry_index], address, wall_s)

    def receive(self, entry_index: int, now_s: float, wall_s: float) -> None:
        """Decode and dispatch every datagram waiting on one link."""
        self._now_s = now_s
        entry = self.links[entry_index]
        for data, address in entry.link.receive():
            for message in decode_datagram(self.mav, data, self.counters):
                self._dispatch(message, entry, address, wall_s)

    def _dispatch(self, msg: mavlink.MAVLink_message, entry: _Link, address: Address, wall_s: float) -> None:
        if msg.get_srcSystem() == self.system_id and msg.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1:
            self.counters.unhandled += 1  # our own packets looped back (a companion shares our system id)
            return
        entry.link.learn_peer(address, wall_s)
        target_system = getattr(msg, "target_system", 0)
        target_component = getattr(msg, "target_component", 0)
        if target_system not in (0, self.system_id):
            other = self.route(target_system) if self.route is not None else None
            if other is None:
                self.counters.wrong_target += 1
                return
            self.counters.routed += 1
            other.dispatch_routed(msg, self.links.index(entry), address, self._now_s, wall_s)
            return
        if target_component not in (0, mavlink.MAV_COMP_ID_AUTOPILOT1):
            self.counters.wrong_target += 1
            return
        handler = self._handlers.get(msg.get_type())
        if handler is None:
            self.counters.unhandled += 1
            return
        peer = (address, msg.get_srcSystem(), msg.get_srcComponent())
        link, mav = entry.link, self.mav

        def send(message: mavlink.MAVLink_message) -> None:
            link.send_to(message.pack(mav), address)

        try:
            handled = handler(msg, peer, send, entry, wall_s)
        except WireValueError as error:
            log.debug("vehicle %d: %s", self.system_id, error)
            handled = False
        except _HANDLER_ERRORS:
            log.exception("vehicle %d: handling %s failed", self.system_id, msg.get_type())
            handled = False
        if handled is False:
            self.counters.rejected += 1

    def _mission_handler(
        self, handler: Callable[[mavlink.MAVLink_message, PeerKey, Send, float], None]
    ) -> Handler:
        """The mission protocol's handler in the one dispatch signature (it needs no link)."""

        def handle(msg, peer, send, entry, wall_s):
            handler(msg, peer, send, wall_s)

        return handle

    def _param_handler(self, handler: Callable[[mavlink.MAVLink_message, Send], bool]) -> Handler:
        """The parameter protocol's handler in the one dispatch signature (it needs only ``send``)."""

        def handle(msg, peer, send, entry, wall_s):
            return handler(msg, send)

        return handle

    def handle_heartbeat(self, msg, peer, send, entry, wall_s) -> bool:
        return True  # a peer's heartbeat only makes it a peer (done in _dispatch)

    def handle_timesync(self, msg, peer, send, entry, wall_s) -> bool:
        reply = convert.timesync_reply(self.mav, msg, self._now_s)
        if reply is not None:
            send(reply)
        return True

    def handle_file_transfer_protocol(self, msg, peer, send, entry, wall_s) -> bool:
        """No MAVFTP here: NAK at once, so MAVProxy falls back to the parameter protocol."""
        send(convert.ftp_nak(self.mav, msg, peer[1], peer[2]))
        return True

    def handle_set_position_target_local_ned(self, msg, peer, send, entry, wall_s) -> bool:
        state = self._source.state if self._source is not None else None
        if state is None:
            return False
        setpoint = convert.setpoint_from_local_ned(msg, self._origin_ned_m, state)
        self._autopilot.offboard_setpoint(setpoint, self._now_s)
        return True

    def handle_set_position_target_global_int(self, msg, peer, send, entry, wall_s) -> bool:
        setpoint = convert.setpoint_from_global_int(msg, self._geo, self._home_ned_m()[2])
        self._autopilot.offboard_setpoint(setpoint, self._now_s)
        return True

    def handle_command_long(self, msg, peer, send, entry, wall_s) -> bool:
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        return self._command(int(msg.command), params, mavlink.MAV_FRAME_GLOBAL, peer, entry)

    def handle_command_int(self, msg, peer, send, entry, wall_s) -> bool:
        """COMMAND_INT -> COMMAND_LONG semantics: x/y [1e-7 deg] to degrees for global frames."""
        x, y = float(msg.x), float(msg.y)
        if msg.frame in _GLOBAL_FRAMES:
            x, y = x * 1e-7, y * 1e-7
        params = (msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z)
        return self._command(int(msg.command), params, int(msg.frame), peer, entry)

    def _command(self, command: int, params: tuple[float, ...], frame: int, peer, entry: _Link) -> bool:
        replies: list[bytes] = []
        result = self._telemetry_command(command, params, replies, entry)
        if result is None:
            outcome = self._autopilot.handle_command(command, params, self._now_s, frame)
            result = int(outcome.result)
        link, address = entry.link, peer[0]
        link.send_to(convert.command_ack(self.packer, command, result, peer[1], peer[2]), address)
        for data in replies:
            link.send_to(data, address)
        return result == mavlink.MAV_RESULT_ACCEPTED

    def _telemetry_command(
        self, command: int, params: tuple[float, ...], replies: list[bytes], entry: _Link
    ) -> int | None:
        """The commands about telemetry and mission bookkeeping (their answers, sent after the
        ACK, go to ``replies``); None: the autopilot's to answer."""
        if command == _CMD_SET_MESSAGE_INTERVAL:
            if not (math.isfinite(params[0]) and math.isfinite(params[1])):
                return mavlink.MAV_RESULT_DENIED
            ok = entry.schedule.set_interval_us(int(params[0]), params[1], self._now_s)
            return mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_UNSUPPORTED
        if command == _CMD_GET_MESSAGE_INTERVAL:
            if not math.isfinite(params[0]) or int(params[0]) not in Stream._value2member_map_:
                return mavlink.MAV_RESULT_UNSUPPORTED
            stream = Stream(int(params[0]))
            period_s = entry.schedule.period_s(stream) if stream in self._encoders else math.inf
            interval_us = -1 if math.isinf(period_s) else int(period_s * 1e6)
            replies.append(
                self.packer.pack(mavlink.MAVLink_message_interval_message, int(stream), interval_us)
            )
            return mavlink.MAV_RESULT_ACCEPTED
        if command in (_CMD_REQUEST_MESSAGE, _CMD_REQUEST_CAPABILITIES, _CMD_GET_HOME_POSITION):
            if command == _CMD_REQUEST_CAPABILITIES:
                msg_id = int(Stream.AUTOPILOT_VERSION)
            elif command == _CMD_GET_HOME_POSITION:
                msg_id = int(Stream.HOME_POSITION)
            elif math.isfinite(params[0]):
                msg_id = int(params[0])
            else:
                return mavlink.MAV_RESULT_DENIED
            if msg_id not in Stream._value2member_map_ or self._source is None:
                return mavlink.MAV_RESULT_UNSUPPORTED
            data = self._encoders[Stream(msg_id)](self._source, self._now_s)
            if data is None:
                return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
            replies.append(data)
            return mavlink.MAV_RESULT_ACCEPTED
        if command == _CMD_DO_SET_MISSION_CURRENT:
            if not math.isfinite(params[0]):
                return mavlink.MAV_RESULT_DENIED
            ok = self._autopilot.set_mission_current(int(params[0]))
            return mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_DENIED
        return None

    def flush(self) -> None:
        """Send what this step queued on every link (``UdpLink.flush``)."""
        for entry in self.links:
            if entry.link.queued:
                entry.link.flush()

    def close(self) -> None:
        for entry in self.links:
            entry.link.close()
