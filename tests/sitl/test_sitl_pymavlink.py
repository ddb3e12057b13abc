"""A pymavlink ground station against the world process (run in a thread, real UDP sockets).

Covers the multi-vehicle GCS port, missions both ways, parameters, message intervals, the
range sweep on the companion link, offboard setpoints and bad input.
"""

from __future__ import annotations

import collections
import math
import os
import socket
import threading
import time
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mavlink

from maps.geo import GeoFrame
from maps.world import World, bundled_world
from sitl.world_process import SitlConfig, WorldProcess

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(60)]

GCS_SYSID, GCS_COMPID = 255, 190


class Gcs:
    """A bare pymavlink ground station on one UDP port: remembers where each system speaks from."""

    def __init__(self, port: int, sysid: int = GCS_SYSID, compid: int = GCS_COMPID) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)  # 20x telemetry on a busy machine
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.05)
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.addresses: dict[int, tuple[str, int]] = {}
        self.latest: dict[tuple[int, str], object] = {}
        self._unread: collections.deque = collections.deque()  # the rest of a datagram's messages

    def close(self) -> None:
        self.sock.close()

    def poll(self, timeout_s: float = 0.05):
        """Messages of one datagram (or none)."""
        self.sock.settimeout(timeout_s)
        try:
            data, address = self.sock.recvfrom(65535)
        except TimeoutError:
            return []
        messages = [
            m for m in (self.mav.parse_buffer(data) or []) if not isinstance(m, mavlink.MAVLink_bad_data)
        ]
        for message in messages:
            self.addresses[message.get_srcSystem()] = address
            self.latest[(message.get_srcSystem(), message.get_type())] = message
        return messages

    def wait(self, predicate, timeout_s: float = 5.0, what: str = "a message"):
        """The first message for which ``predicate(message)`` holds (wall time)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if not self._unread:
                self._unread.extend(self.poll())
            while self._unread:  # a datagram packs several messages: the ones after a match wait
                message = self._unread.popleft()
                if predicate(message):
                    return message
        raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")

    def wait_type(self, sysid: int, msg_type: str, timeout_s: float = 5.0, where=lambda m: True):
        return self.wait(
            lambda m: m.get_srcSystem() == sysid and m.get_type() == msg_type and where(m),
            timeout_s,
            f"{msg_type} from system {sysid}",
        )

    def send(self, sysid: int, message) -> None:
        self.sock.sendto(message.pack(self.mav), self.addresses[sysid])

    def send_raw(self, sysid: int, data: bytes) -> None:
        self.sock.sendto(data, self.addresses[sysid])

    def command(self, sysid: int, command: int, *params: float, attempts: int = 3) -> int:
        """COMMAND_LONG, resent after 1 s without an answer (as MAVSDK does); the COMMAND_ACK result."""
        p = [*params, *([0.0] * (7 - len(params)))]
        for confirmation in range(attempts):
            self.send(sysid, self.mav.command_long_encode(sysid, 1, command, confirmation, *p))
            try:
                ack = self.wait_type(sysid, "COMMAND_ACK", 1.0, where=lambda m: m.command == command)
            except AssertionError:
                continue
            return ack.result
        raise AssertionError(f"no COMMAND_ACK for command {command} after {attempts} attempts")


@contextmanager
def running(config: SitlConfig, world: World | None = None):
    """The world process stepping in a background thread until the block ends."""
    process = WorldProcess(config, world)
    thread = threading.Thread(target=process.run, daemon=True)
    thread.start()
    try:
        yield process
    finally:
        process.stop()
        thread.join(timeout=10)
        process.close()
    assert not thread.is_alive()


@contextmanager
def sitl_and_gcs(port_block, vehicles=1, world=None, **options):
    companion_base = port_block(vehicles)
    gcs_port = port_block(1)
    config = SitlConfig(
        world=bundled_world("small") if world is None else Path("<arrays>"),
        vehicles=vehicles,
        speedup=options.pop("speedup", 20.0),
        companion_port_base=companion_base,
        gcs_port=gcs_port,
        **options,
    )
    gcs = Gcs(gcs_port)
    try:
        with running(config, world) as process:
            yield process, gcs, companion_base
    finally:
        gcs.close()


def take_off(gcs: Gcs, sysid: int, alt_m: float) -> None:
    assert (
        gcs.command(sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, math.nan) == mavlink.MAV_RESULT_ACCEPTED
    )
    nan = math.nan
    result = gcs.command(sysid, mavlink.MAV_CMD_NAV_TAKEOFF, nan, nan, nan, nan, nan, nan, nan)
    assert result == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait_type(sysid, "GLOBAL_POSITION_INT", 15, where=lambda m: m.relative_alt > (alt_m - 0.5) * 1000)
    time.sleep(0.3)  # settle into the hover


def test_gcs_port_sees_every_vehicle_with_its_own_system_id(port_block):
    with sitl_and_gcs(port_block, vehicles=3) as (process, gcs, _):
        heartbeats = {}
        deadline = time.monotonic() + 5
        while len(heartbeats) < 3 and time.monotonic() < deadline:
            for m in gcs.poll():
                if m.get_type() == "HEARTBEAT":
                    heartbeats[m.get_srcSystem()] = m
        assert sorted(heartbeats) == [1, 2, 3]
        assert len(set(gcs.addresses.values())) == 3  # each vehicle speaks from its own socket
        for hb in heartbeats.values():
            assert hb.type == mavlink.MAV_TYPE_QUADROTOR and hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
            assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            assert hb.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1
        positions = [gcs.wait_type(i, "GLOBAL_POSITION_INT") for i in (1, 2, 3)]
        frame = GeoFrame(28.6024, -81.2001, 30.0)
        ned = [frame.ned_from_geodetic(p.lat * 1e-7, p.lon * 1e-7, p.alt * 1e-3) for p in positions]
        for i in range(3):
            for j in range(i + 1, 3):
                gap_m = math.hypot(ned[i][0] - ned[j][0], ned[i][1] - ned[j][1])
                assert 2.0 < gap_m < 30.0  # a few metres apart, not on top of each other
        truth = process.truth()
        assert abs(ned[1][0] - truth[1].position_ned_m[0]) < 0.5

        # a command for vehicle 3 sent to vehicle 1's socket is answered by vehicle 3
        gcs.sock.sendto(
            gcs.mav.command_long_encode(3, 1, 31000, 0, 0, 0, 0, 0, 0, 0, 0).pack(gcs.mav), gcs.addresses[1]
        )
        ack = gcs.wait(lambda m: m.get_type() == "COMMAND_ACK", 3, "COMMAND_ACK")
        assert ack.get_srcSystem() == 3 and ack.result == mavlink.MAV_RESULT_UNSUPPORTED
        assert process.slots[0].endpoint.counters.routed == 1


def upload(gcs: Gcs, sysid: int, items: list, timeout_s: float = 5.0) -> int:
    """The MISSION_ACK result of uploading ``items`` (MISSION_ITEM_INT messages)."""
    gcs.send(sysid, gcs.mav.mission_count_encode(sysid, 1, len(items), 0))
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for m in gcs.poll():
            if m.get_srcSystem() != sysid:
                continue
            if m.get_type() == "MISSION_REQUEST_INT":
                gcs.send(sysid, items[m.seq])
            elif m.get_type() == "MISSION_ACK":
                return m.type
    raise AssertionError("no MISSION_ACK")


def download(gcs: Gcs, sysid: int) -> list:
    gcs.send(sysid, gcs.mav.mission_request_list_encode(sysid, 1, 0))
    count = gcs.wait_type(sysid, "MISSION_COUNT").count
    items = []
    for seq in range(count):
        gcs.send(sysid, gcs.mav.mission_request_int_encode(sysid, 1, seq, 0))
        items.append(gcs.wait_type(sysid, "MISSION_ITEM_INT", where=lambda m, s=seq: m.seq == s))
    gcs.send(sysid, gcs.mav.mission_ack_encode(sysid, 1, 0, 0))
    return items


def waypoints(gcs: Gcs, sysid: int, home, count: int, command: int = mavlink.MAV_CMD_NAV_WAYPOINT) -> list:
    frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    return [
        gcs.mav.mission_item_int_encode(
            sysid, 1, seq, frame, command, 0, 1, 0.0, 2.0, 0.0, math.nan,
            home.latitude + 200 * (seq + 1), home.longitude + 150 * seq, 12.0 + seq, 0,
        )
        for seq in range(count)
    ]  # fmt: skip


def test_mission_download_returns_what_was_uploaded_and_bad_plans_are_refused(port_block):
    with sitl_and_gcs(port_block, vehicles=3) as (_, gcs, _):
        home = gcs.wait_type(2, "HOME_POSITION", 5)
        items = waypoints(gcs, 2, home, 4)
        assert upload(gcs, 2, items) == mavlink.MAV_MISSION_ACCEPTED
        back = download(gcs, 2)
        fields = ("seq", "frame", "command", "param1", "param2", "param3", "x", "y", "z")
        assert [[getattr(m, f) for f in fields] for m in back] == [
            [getattr(m, f) for f in fields] for m in items
        ]
        assert all(math.isnan(m.param4) for m in back)
        gcs.send(2, gcs.mav.mission_request_encode(2, 1, 1, 0))  # legacy request: answered with _INT
        assert gcs.wait_type(2, "MISSION_ITEM_INT", where=lambda m: m.seq == 1).x == items[1].x
        gcs.send(2, gcs.mav.mission_request_int_encode(2, 1, 9, 0))
        assert gcs.wait_type(2, "MISSION_ACK").type == mavlink.MAV_MISSION_INVALID_SEQUENCE
        assert download(gcs, 1) == []  # the other vehicles keep their own (empty) plans

        bad = waypoints(gcs, 2, home, 3, command=31999)  # not a command this autopilot flies
        assert upload(gcs, 2, bad) == mavlink.MAV_MISSION_UNSUPPORTED
        assert len(download(gcs, 2)) == 4  # the refused plan did not replace the good one

        gcs.send(2, gcs.mav.mission_request_list_encode(2, 1, mavlink.MAV_MISSION_TYPE_FENCE))
        assert gcs.wait_type(2, "MISSION_COUNT", where=lambda m: m.mission_type == 1).count == 0
        gcs.send(2, gcs.mav.mission_count_encode(2, 1, 3, mavlink.MAV_MISSION_TYPE_RALLY))
        ack = gcs.wait_type(2, "MISSION_ACK")
        assert (ack.type, ack.mission_type) == (
            mavlink.MAV_MISSION_UNSUPPORTED,
            mavlink.MAV_MISSION_TYPE_RALLY,
        )

        gcs.send(2, gcs.mav.mission_clear_all_encode(2, 1, 0))
        assert gcs.wait_type(2, "MISSION_ACK").type == mavlink.MAV_MISSION_ACCEPTED
        assert download(gcs, 2) == []


def test_an_upload_that_stalls_is_retried_in_wall_time(port_block):
    with sitl_and_gcs(port_block) as (_, gcs, _):
        home = gcs.wait_type(1, "HOME_POSITION", 5)
        items = waypoints(gcs, 1, home, 2)
        gcs.send(1, gcs.mav.mission_count_encode(1, 1, 2, 0))
        first = gcs.wait_type(1, "MISSION_REQUEST_INT")
        started = time.monotonic()
        again = gcs.wait_type(1, "MISSION_REQUEST_INT", 3)  # we did not answer: asked again
        assert (first.seq, again.seq) == (0, 0)
        assert 0.3 < time.monotonic() - started < 1.5
        gcs.send(1, items[0])
        assert gcs.wait_type(1, "MISSION_REQUEST_INT").seq == 1
        gcs.send(1, items[1])
        assert gcs.wait_type(1, "MISSION_ACK").type == mavlink.MAV_MISSION_ACCEPTED


def test_parameters_read_by_list_name_and_index_and_refused_sets_keep_the_old_value(port_block):
    with sitl_and_gcs(port_block) as (process, gcs, _):
        gcs.wait_type(1, "HEARTBEAT")
        gcs.send(1, gcs.mav.param_request_list_encode(1, 1))
        first = gcs.wait_type(1, "PARAM_VALUE")
        values = {first.param_id: first}
        while len(values) < first.param_count:
            m = gcs.wait_type(1, "PARAM_VALUE")
            values[m.param_id] = m
        assert len(values) == len(process.slots[0].params)
        assert values["MPC_XY_CRUISE"].param_type == mavlink.MAV_PARAM_TYPE_REAL32

        gcs.send(1, gcs.mav.param_request_read_encode(1, 1, b"NAV_ACC_RAD", -1))
        by_name = gcs.wait_type(1, "PARAM_VALUE", where=lambda m: m.param_id == "NAV_ACC_RAD")
        gcs.send(1, gcs.mav.param_request_read_encode(1, 1, b"", by_name.param_index))
        by_index = gcs.wait_type(1, "PARAM_VALUE", where=lambda m: m.param_index == by_name.param_index)
        assert by_index.param_id == "NAV_ACC_RAD" and by_index.param_value == by_name.param_value

        gcs.send(1, gcs.mav.param_set_encode(1, 1, b"MPC_XY_CRUISE", 7.5, mavlink.MAV_PARAM_TYPE_REAL32))
        assert (
            gcs.wait_type(1, "PARAM_VALUE", where=lambda m: m.param_id == "MPC_XY_CRUISE").param_value == 7.5
        )
        assert process.slots[0].params.get("MPC_XY_CRUISE") == 7.5

        gcs.send(1, gcs.mav.param_set_encode(1, 1, b"MPC_XY_CRUISE", 500.0, mavlink.MAV_PARAM_TYPE_REAL32))
        assert (
            gcs.wait_type(1, "PARAM_VALUE", where=lambda m: m.param_id == "MPC_XY_CRUISE").param_value == 7.5
        )
        assert "MPC_XY_CRUISE" in gcs.wait_type(1, "STATUSTEXT").text

        # an INT32 travels bytewise in the float, both ways (PX4's encoding)
        raw = float(np.array([3], dtype=np.int32).view(np.float32)[0])
        gcs.send(1, gcs.mav.param_set_encode(1, 1, b"GF_ACTION", raw, mavlink.MAV_PARAM_TYPE_INT32))
        echo = gcs.wait_type(1, "PARAM_VALUE", where=lambda m: m.param_id == "GF_ACTION")
        assert np.array([echo.param_value], dtype=np.float32).view(np.int32)[0] == 3
        assert process.slots[0].params.get("GF_ACTION") == 3


def test_a_raised_velocity_limit_reaches_the_controller(port_block):
    with sitl_and_gcs(port_block, params=(("MPC_Z_VEL_MAX_UP", 4.0),)) as (process, gcs, _):
        vehicle = process.slots[0].vehicle
        assert vehicle.control_params.max_climb_m_s == 4.0  # from the parameter set at start
        assert vehicle.control_params.max_speed_xy_m_s == 12.0
        gcs.wait_type(1, "HEARTBEAT")
        gcs.send(1, gcs.mav.param_set_encode(1, 1, b"MPC_XY_VEL_MAX", 16.0, mavlink.MAV_PARAM_TYPE_REAL32))
        gcs.wait_type(1, "PARAM_VALUE", where=lambda m: m.param_id == "MPC_XY_VEL_MAX")
        deadline = time.monotonic() + 2.0
        while vehicle.control_params.max_speed_xy_m_s != 16.0 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert vehicle.control_params.max_speed_xy_m_s == 16.0
        assert vehicle.control_params.max_climb_m_s == 4.0


def test_sys_status_reports_the_geofence_unhealthy_outside_it(port_block):
    """Stepped by hand: the vehicle is put north of the world (outside the fence) between steps,
    and the SYS_STATUS asked for in that step is built from that position."""
    companion_base, gcs_port = port_block(1), port_block(1)
    config = SitlConfig(world=bundled_world("small"), speedup=math.inf, companion_port_base=companion_base,
                        gcs_port=gcs_port)  # fmt: skip
    gcs = Gcs(gcs_port)
    process = WorldProcess(config)
    try:
        process.step()
        inside = gcs.wait_type(1, "SYS_STATUS")
        assert inside.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_GEOFENCE
        slot = process.slots[0]
        _, east_m, down_m = slot.state.position_ned_m
        slot.state = replace(slot.state, position_ned_m=(50.0, east_m, down_m))
        request = gcs.mav.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 1, 0, 0, 0, 0, 0, 0)
        gcs.send(1, request)
        time.sleep(0.05)
        process.step()
        outside = gcs.wait_type(1, "SYS_STATUS")
        assert not outside.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_GEOFENCE
        assert outside.onboard_control_sensors_present & mavlink.MAV_SYS_STATUS_GEOFENCE
    finally:
        process.close()
        gcs.close()


def collect(gcs: Gcs, sysid: int, msg_type: str, wall_s: float) -> list:
    deadline, found = time.monotonic() + wall_s, []
    while time.monotonic() < deadline:
        found += [m for m in gcs.poll() if m.get_srcSystem() == sysid and m.get_type() == msg_type]
    return found


def count_of(gcs: Gcs, sysid: int, msg_type: str, wall_s: float) -> int:
    return len(collect(gcs, sysid, msg_type, wall_s))


def sim_rate_hz(messages: list) -> float:
    """Messages per second of *sim* time, from their time_boot_ms (the machine may not hold the speed-up)."""
    span_s = (messages[-1].time_boot_ms - messages[0].time_boot_ms) / 1000.0
    return (len(messages) - 1) / span_s


def test_message_intervals_and_requested_messages(port_block):
    with sitl_and_gcs(port_block, speedup=10.0) as (_, gcs, _):
        gcs.wait_type(1, "HEARTBEAT")
        cmd = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
        assert gcs.command(1, cmd, 30, -1) == mavlink.MAV_RESULT_ACCEPTED  # ATTITUDE off
        assert count_of(gcs, 1, "ATTITUDE", 0.5) <= 1
        assert gcs.command(1, cmd, 30, 20_000) == mavlink.MAV_RESULT_ACCEPTED  # 50 Hz of sim time
        assert 45.0 < sim_rate_hz(collect(gcs, 1, "ATTITUDE", 1.0)) < 55.0
        assert gcs.command(1, cmd, 30, 0) == mavlink.MAV_RESULT_ACCEPTED  # back to the default
        assert gcs.command(1, cmd, 12345, 1000) == mavlink.MAV_RESULT_UNSUPPORTED
        assert gcs.command(1, cmd, math.nan, 1000) == mavlink.MAV_RESULT_DENIED

        result = gcs.command(1, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert result == mavlink.MAV_RESULT_ACCEPTED
        version = gcs.wait_type(1, "AUTOPILOT_VERSION")
        for capability in (
            mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
            mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
            mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT,
            mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
            mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
        ):
            assert version.capabilities & capability
        assert gcs.command(1, mavlink.MAV_CMD_REQUEST_MESSAGE, 397) == mavlink.MAV_RESULT_UNSUPPORTED
        # COMMAND_INT carries the same commands (MAVSDK's goto_location is a COMMAND_INT DO_REPOSITION)
        gcs.send(
            1,
            gcs.mav.command_int_encode(1, 1, 0, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 0, 242, 0, 0, 0, 0, 0, 0),
        )
        ack = gcs.wait_type(1, "COMMAND_ACK", where=lambda m: m.command == mavlink.MAV_CMD_REQUEST_MESSAGE)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        home = gcs.wait_type(1, "HOME_POSITION", 2)
        frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        reposition = gcs.mav.command_int_encode(
            1,
            1,
            frame,
            mavlink.MAV_CMD_DO_REPOSITION,
            0,
            0,
            -1,
            1,
            0,
            math.nan,
            home.latitude + 500,
            home.longitude,
            5.0,
        )
        gcs.send(1, reposition)
        ack = gcs.wait_type(1, "COMMAND_ACK", where=lambda m: m.command == mavlink.MAV_CMD_DO_REPOSITION)
        assert ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # understood; refused on the ground
        gcs.send(1, gcs.mav.timesync_encode(0, 123456))
        reply = gcs.wait_type(1, "TIMESYNC")
        assert reply.ts1 == 123456 and reply.tc1 > 0  # our sim time, in ns
        assert gcs.command(1, 31000) == mavlink.MAV_RESULT_UNSUPPORTED  # unknown command: still answered


def walls_world() -> World:
    """Open water (0 m) with two north-south building walls: x in [120, 125) and [70, 75) m."""
    grey = np.full((40, 40), 100, dtype=np.uint8)
    grey[:, 24] = 20
    grey[:, 14] = 20
    return World.from_arrays(
        grey, cell_size_m=5.0, base_px=(20, 20), flight_altitude_m=30.0, building_height_m=50.0,
        origin=GeoFrame(28.6, -81.2, 10.0),
    )  # fmt: skip


def expected_sweep_m(x_m: float, range_m: float = 60.0) -> np.ndarray:
    bearings = np.radians(np.arange(72) * 5.0)
    east = np.sin(bearings)
    with np.errstate(divide="ignore"):
        distance = np.where(
            east > 1e-9, (120.0 - x_m) / east, np.where(east < -1e-9, (x_m - 75.0) / -east, np.inf)
        )
    return np.where(distance <= range_m, distance, np.inf)


def test_obstacle_distance_on_the_companion_link_matches_the_walls(port_block):
    with sitl_and_gcs(port_block, world=walls_world(), params=(("MIS_TAKEOFF_ALT", 10.0),)) as (
        process,
        gcs,
        companion_port,
    ):
        # a companion computer shares its autopilot's system id (MAVSDK's COMPANION_COMPUTER does)
        companion = Gcs(companion_port, sysid=1, compid=mavlink.MAV_COMP_ID_ONBOARD_COMPUTER)
        try:
            companion.wait_type(1, "HEARTBEAT")
            take_off(companion, 1, 10.0)
            sweep = companion.wait_type(1, "OBSTACLE_DISTANCE")
            x_m = process.truth()[0].position_ned_m[1]
        finally:
            companion.close()
        assert sweep.frame == mavlink.MAV_FRAME_LOCAL_NED and sweep.angle_offset == 0.0
        assert sweep.increment == 5 and sweep.increment_f == 5.0
        assert (sweep.min_distance, sweep.max_distance) == (20, 6000)
        measured = np.array(sweep.distances, dtype=float)
        expected = expected_sweep_m(x_m)
        no_hit = ~np.isfinite(expected)
        assert np.all(measured[no_hit] == 6001)  # max_distance + 1: no obstacle
        assert np.allclose(measured[~no_hit] / 100.0, expected[~no_hit], atol=0.6, rtol=0.03)
        assert abs(measured[18] / 100.0 - (120.0 - x_m)) < 0.3  # due east, the nearer wall
        assert count_of(gcs, 1, "OBSTACLE_DISTANCE", 0.3) == 0  # not on the ground-station link


def test_offboard_position_setpoints_move_the_vehicle(port_block):
    """PX4's rule (setpoints streaming before the switch) is in sim time: at 10x a companion must
    stream faster than 20 Hz wall, so the setpoints go out from a thread every 5 ms."""
    with sitl_and_gcs(port_block, speedup=10.0, params=(("MIS_TAKEOFF_ALT", 8.0),)) as (process, gcs, _):
        gcs.wait_type(1, "HEARTBEAT")
        take_off(gcs, 1, 8.0)
        mask = 0b0000_1101_1111_1000  # position only (velocity, acceleration, yaw, yaw rate ignored)
        target = (10.0, 5.0, -8.0)  # local NED: 10 m north, 5 m east of home, 8 m up
        companion = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)  # its own encoder
        setpoint = companion.set_position_target_local_ned_encode(
            0, 1, 1, 1, mask, *target, 0, 0, 0, 0, 0, 0, 0, 0
        )
        data = setpoint.pack(companion)
        streaming = threading.Event()
        streaming.set()

        def stream() -> None:
            while streaming.is_set():
                gcs.send_raw(1, data)
                time.sleep(0.005)

        streamer = threading.Thread(target=stream, daemon=True)
        streamer.start()
        try:
            time.sleep(0.1)
            assert (
                gcs.command(1, mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) == mavlink.MAV_RESULT_ACCEPTED
            )  # OFFBOARD
            local = gcs.wait_type(
                1, "LOCAL_POSITION_NED", 8, where=lambda m: math.dist((m.x, m.y, m.z), target) < 1.0
            )
        finally:
            streaming.clear()
            streamer.join(timeout=2)
        assert math.dist((local.x, local.y, local.z), target) < 1.0
        assert process.slots[0].autopilot.mode.name == "OFFBOARD"


def test_bad_input_is_ignored_and_counted_while_the_vehicle_flies_on(port_block):
    with sitl_and_gcs(port_block, params=(("MIS_TAKEOFF_ALT", 10.0),)) as (process, gcs, _):
        gcs.wait_type(1, "HEARTBEAT")
        take_off(gcs, 1, 10.0)
        before = process.truth()[0].position_ned_m
        rng = np.random.default_rng(7)
        good = gcs.mav.command_long_encode(1, 1, 31000, 0, 0, 0, 0, 0, 0, 0, 0).pack(gcs.mav)
        bad_crc = bytearray(good)
        bad_crc[-1] ^= 0xFF
        unknown_id = bytearray(good)
        unknown_id[7] = 0xEE  # message id 0x??EE not in the dialect (CRC fails too, or unknown)
        for _ in range(200):
            gcs.send_raw(1, rng.integers(0, 256, rng.integers(1, 300)).astype(np.uint8).tobytes())
        for garbage in (good[:5], good[:-3], bytes(bad_crc), bytes(unknown_id), b"\xfd", b"\xfe\x09"):
            gcs.send_raw(1, garbage)
        other = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        gcs.send_raw(1, other.command_long_encode(9, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0).pack(other))  # not us
        nan, inf = math.nan, math.inf
        for command, params in (
            (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (nan, nan)),
            (mavlink.MAV_CMD_DO_REPOSITION, (-1, 0, 0, 0, 400.0, 900.0, inf)),
            (mavlink.MAV_CMD_DO_CHANGE_SPEED, (1, -50.0, -1)),
            (mavlink.MAV_CMD_DO_SET_MODE, (1, 99, 99)),
            (mavlink.MAV_CMD_REQUEST_MESSAGE, (nan,)),
        ):
            assert gcs.command(1, command, *params) in (
                mavlink.MAV_RESULT_DENIED,
                mavlink.MAV_RESULT_UNSUPPORTED,
            )
        gcs.send(
            1, gcs.mav.set_position_target_local_ned_encode(0, 1, 1, 1, 0, nan, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
        )
        gcs.send(1, gcs.mav.param_set_encode(1, 1, b"NO_SUCH_PARAM", 1.0, mavlink.MAV_PARAM_TYPE_REAL32))
        gcs.send(
            1, gcs.mav.mission_item_int_encode(1, 1, 5, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0)
        )  # stray item

        assert gcs.command(1, 31000) == mavlink.MAV_RESULT_UNSUPPORTED  # still answering
        gcs.wait_type(1, "HEARTBEAT", 3)
        counters = process.slots[0].endpoint.counters
        assert counters.bad_bytes + counters.bad_packets > 100
        assert counters.bad_packets >= 3 and counters.wrong_target >= 1 and counters.rejected >= 2
        after = process.truth()[0].position_ned_m
        assert math.dist(before, after) < 1.0  # the hover held through it all
        assert process.slots[0].autopilot.armed and not process.slots[0].crashed


def test_a_vehicle_flown_into_a_wall_crashes_alone(port_block):
    world = walls_world()
    with sitl_and_gcs(port_block, vehicles=2, world=world, params=(("MIS_TAKEOFF_ALT", 10.0),)) as (
        process,
        gcs,
        _,
    ):
        gcs.wait_type(1, "HEARTBEAT")
        gcs.wait_type(2, "HEARTBEAT")
        take_off(gcs, 1, 10.0)
        take_off(gcs, 2, 10.0)
        nan = math.nan
        # vehicle 2 starts 5 m east of vehicle 1, on its way to the wall: it moves 30 m north first
        # (altitude NaN: it keeps its hover altitude)
        north_2, east_2, _ = process.truth()[1].position_ned_m
        lat_2, lon_2, _ = world.origin.geodetic_from_ned(north_2 + 30.0, east_2)
        assert gcs.command(2, mavlink.MAV_CMD_DO_REPOSITION, -1, 1, 0, nan, lat_2, lon_2, nan) \
            == mavlink.MAV_RESULT_ACCEPTED
        gcs.wait_type(2, "GLOBAL_POSITION_INT", 15,
                      where=lambda _: process.truth()[1].position_ned_m[0] > north_2 + 25.0)
        north_m, _, _ = process.truth()[0].position_ned_m
        lat_deg, lon_deg, _ = world.origin.geodetic_from_ned(north_m, 135.0)  # beyond the wall at x = 120 m
        result = gcs.command(1, mavlink.MAV_CMD_DO_REPOSITION, -1, 1, 0, nan, lat_deg, lon_deg, 20.0)
        assert result == mavlink.MAV_RESULT_ACCEPTED
        crash = gcs.wait_type(1, "STATUSTEXT", 10, where=lambda m: "rash" in m.text)
        assert crash.severity == mavlink.MAV_SEVERITY_CRITICAL and "obstacle" in crash.text
        heartbeat = gcs.wait_type(
            1, "HEARTBEAT", 3, where=lambda m: m.system_status == mavlink.MAV_STATE_EMERGENCY
        )
        assert not heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        landed = gcs.wait_type(1, "EXTENDED_SYS_STATE", 3)
        assert landed.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
        wreck = process.truth()[0].position_ned_m
        assert 117.0 < wreck[1] < 125.5  # stopped at the wall, not through it
        still = gcs.wait_type(1, "GLOBAL_POSITION_INT", 3)
        assert (still.vx, still.vy, still.vz) == (0, 0, 0)  # a wreck does not move
        assert process.slots[0].crashed and not process.slots[1].crashed
        assert process.slots[1].autopilot.armed and process.truth()[1].position_ned_m[2] < -8.0  # flies on
        result = gcs.command(1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, nan)
        assert result == mavlink.MAV_RESULT_DENIED  # a wreck does not re-arm


def test_a_speedup_the_machine_cannot_hold_is_reported(port_block):
    with sitl_and_gcs(port_block, speedup=1e6) as (process, gcs, _):
        notice = gcs.wait_type(1, "STATUSTEXT", 6, where=lambda m: "SITL slow" in m.text)
        assert notice.severity == mavlink.MAV_SEVERITY_NOTICE
        assert 1.0 < process.real_factor < 1e6
        gcs.wait_type(1, "HEARTBEAT", 2)  # flat out, heartbeats still go out in wall time
