"""The SITL's pure pieces: clock pacing, telemetry schedules, collision rules, wire conversions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from maps.geo import GeoFrame
from maps.world import bundled_world, load_world
from sitl import mavlink_convert as convert
from sitl.clock import MAX_LAG_S, SimClock
from sitl.collisions import CollisionKind, check_collisions
from sitl.mavlink_convert import GeoScale, WireValueError, mavlink
from sitl.mavlink_endpoint import InputCounters, UdpLink, decode_datagram, new_mavlink
from sitl.mission import MissionItem
from sitl.state import VehicleState
from sitl.telemetry import Stream, TelemetrySchedule, WallTimer


class FakeWall:
    def __init__(self) -> None:
        self.now_s = 100.0
        self.slept_s: list[float] = []

    def __call__(self) -> float:
        return self.now_s

    def sleep(self, seconds: float) -> None:
        self.slept_s.append(seconds)
        self.now_s += seconds


def test_clock_sleeps_to_hold_the_speedup_and_reanchors_when_behind():
    wall = FakeWall()
    clock = SimClock(0.01, 10.0, wall, wall.sleep)
    for _ in range(100):  # 1 s sim = 0.1 s wall at 10x, the steps themselves cost nothing
        clock.advance()
        clock.pace()
    assert clock.now_s == pytest.approx(1.0)
    assert wall.now_s - 100.0 == pytest.approx(0.1, abs=0.002)

    wall.now_s += 5.0  # a stall: far behind
    clock.advance()
    clock.pace()
    slept_before = sum(wall.slept_s)
    for _ in range(10):
        clock.advance()
        clock.pace()
    assert sum(wall.slept_s) - slept_before < MAX_LAG_S  # no burst to catch up, pacing resumed
    report = clock.report()
    assert report is not None and report.behind and report.real_factor < 10.0
    assert report.dropped_wall_s == pytest.approx(5.0 - 0.001, abs=0.002)  # the stall less the step's 1 ms
    assert clock.dropped_wall_s == report.dropped_wall_s
    wall.now_s += 2.0  # a quiet window after it drops nothing
    assert clock.report().dropped_wall_s == 0.0


def test_clock_paces_from_its_anchor_not_from_its_construction():
    wall = FakeWall()
    clock = SimClock(0.01, 10.0, wall, wall.sleep)
    wall.now_s += 0.2  # building the world took 0.2 s wall, less than MAX_LAG_S
    clock.anchor()
    for _ in range(100):
        clock.advance()
        clock.pace()
    assert wall.now_s - 100.2 == pytest.approx(0.1, abs=0.002)  # 1 s sim in 0.1 s wall, no catch-up burst


def test_flat_out_clock_never_sleeps_and_reports_its_factor():
    wall = FakeWall()
    clock = SimClock(0.01, math.inf, wall, wall.sleep)
    for _ in range(300):
        clock.advance()
        clock.pace()
        wall.now_s += 0.01  # each step costs 10 ms of wall time
    assert wall.slept_s == []
    report = clock.report()
    assert report is not None and report.real_factor == pytest.approx(1.0) and not report.behind


def test_telemetry_schedule_runs_on_sim_time_and_obeys_intervals():
    schedule = TelemetrySchedule(
        {Stream.ATTITUDE: 10.0, Stream.SYS_STATUS: 1.0, Stream.AUTOPILOT_VERSION: 0.0}
    )
    dt_s = 1.0 / 120.0
    sent = {stream: 0 for stream in Stream}
    for step in range(240):  # 2 s sim
        for stream in schedule.due(step * dt_s):
            sent[stream] += 1
    assert (
        sent[Stream.ATTITUDE] == 20 and sent[Stream.SYS_STATUS] == 2 and sent[Stream.AUTOPILOT_VERSION] == 0
    )
    assert schedule.set_interval_us(Stream.ATTITUDE, -1, 2.0)
    assert not any(Stream.ATTITUDE in schedule.due(2.0 + k * dt_s) for k in range(120))
    assert schedule.set_interval_us(Stream.ATTITUDE, 0, 3.0)  # default again
    assert schedule.period_s(Stream.ATTITUDE) == pytest.approx(0.1)
    assert not schedule.set_interval_us(12345, 1000, 3.0)  # not a stream
    assert not schedule.set_interval_us(Stream.GPS_RAW_INT, 1000, 3.0)  # not on this link


def test_streams_rated_in_flight_leave_on_the_steps_of_the_others():
    """A rate set between grid points sends at once, then keeps to its grid: the 2 Hz stream's
    messages share physics steps (so datagrams) with the 10 Hz stream's."""
    schedule = TelemetrySchedule({Stream.GLOBAL_POSITION_INT: 10.0, Stream.SYS_STATUS: 2.0})
    dt_s = 1.0 / 120.0
    steps_of = {Stream.GLOBAL_POSITION_INT: [], Stream.SYS_STATUS: []}
    for step in range(600):  # 5 s sim
        if step == 37:  # 0.308 s: between two 10 Hz messages, as MAVSDK's requests at connect arrive
            schedule.set_interval_us(Stream.SYS_STATUS, 500_000, step * dt_s)
        for stream in schedule.due(step * dt_s):
            steps_of[stream].append(step)
    fast, slow = steps_of[Stream.GLOBAL_POSITION_INT], steps_of[Stream.SYS_STATUS]
    assert fast == list(range(0, 600, 12)), "10 Hz: every 12th step at 120 Hz, no drift"
    assert 37 in slow, "the changed stream sends at once"
    later = [step for step in slow if step > 37]
    assert later == list(range(60, 600, 60)) and set(later) <= set(fast)


def test_wall_timer_fires_once_per_period():
    timer = WallTimer(0.5)
    fired = [timer.due(t * 0.1) for t in range(20)]
    assert sum(fired) == 4


def state_at(north_m, east_m, down_m, vd_m_s=0.0, on_ground=False) -> VehicleState:
    return VehicleState(0.0, (north_m, east_m, down_m), (0.0, 0.0, vd_m_s), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                        on_ground, 0.0)  # fmt: skip


def top(x_m: float, y_m: float) -> float:
    """A wall 50 m high between x = 50 and 60 m, flat ground elsewhere."""
    return 50.0 if 50.0 <= x_m < 60.0 else 0.0


SMALL = load_world(bundled_world("small"))


@given(st.floats(-100.0, 800.0), st.floats(-100.0, 800.0))
def test_scalar_height_lookup_picks_the_pixel_numpy_picks(x_m, y_m):
    col, row = SMALL.pixel_of_xy(x_m, y_m)
    col, row = min(max(col, 0), SMALL.cols - 1), min(max(row, 0), SMALL.rows - 1)
    ground_m, top_m = SMALL.heights_at_xy(x_m, y_m)
    assert ground_m == SMALL.ground_height_m[row, col] and top_m == SMALL.top_height_m[row, col]


def test_scalar_height_lookup_sees_buildings():
    rows, cols = np.nonzero(SMALL.top_height_m > SMALL.ground_height_m + 1.0)
    x_m, y_m = SMALL.xy_of_pixel(int(cols[0]), int(rows[0]))
    ground_m, top_m = SMALL.heights_at_xy(x_m, y_m)
    assert top_m > ground_m + 1.0 and top_m == SMALL.top_height_at_xy(x_m, y_m)


def test_collisions_with_obstacles_hard_touchdowns_and_each_other():
    inside_building = state_at(-30.0, 55.0, -20.0)
    above_building = state_at(-30.0, 55.0, -60.0)
    resting = state_at(-30.0, 20.0, 0.0, on_ground=True)
    states = [inside_building, above_building, resting]
    crashes = check_collisions(
        states, states, [True, True, True], [top(s.position_ned_m[1], -s.position_ned_m[0]) for s in states]
    )
    assert [(c.vehicle, c.kind) for c in crashes] == [(0, CollisionKind.OBSTACLE)]

    falling, landed = (
        state_at(-30.0, 20.0, -0.5, vd_m_s=4.0),
        state_at(-30.0, 20.0, 0.0, vd_m_s=0.5, on_ground=True),
    )
    gentle = state_at(-30.0, 20.0, -0.5, vd_m_s=0.8)
    assert [c.kind for c in check_collisions([landed], [falling], [True], [0.0])] == [
        CollisionKind.HARD_TOUCHDOWN
    ]
    assert check_collisions([landed], [gentle], [True], [0.0]) == []

    a, b, far = state_at(-30.0, 20.0, -10.0), state_at(-30.5, 20.3, -10.2), state_at(-30.0, 30.0, -10.0)
    crashes = check_collisions([a, b, far], [a, b, far], [True, True, True], [0.0] * 3)
    assert sorted(c.vehicle for c in crashes) == [0, 1] and {c.kind for c in crashes} == {
        CollisionKind.VEHICLE
    }
    assert check_collisions([a, b], [a, b], [True, False], [0.0] * 2) == []  # a wreck takes no one down


GEO = GeoScale.of(GeoFrame(28.6024, -81.2001, 30.0))


@given(st.floats(-3000, 3000), st.floats(-3000, 3000))
def test_lat_lon_round_trip_within_a_centimetre(north_m, east_m):
    lat_e7, lon_e7 = GEO.lat_lon_e7(north_m, east_m)
    back_north_m, back_east_m = GEO.north_east_m(lat_e7, lon_e7)
    assert abs(back_north_m - north_m) < 0.012 and abs(back_east_m - east_m) < 0.012


def test_quaternion_matches_pymavlink_euler_convention():
    from pymavlink.quaternion import Quaternion

    for rpy in ((0.1, -0.2, 2.5), (0.0, 0.0, -1.0), (0.4, 0.3, 0.0)):
        ours = convert.quaternion_wxyz(*rpy)
        theirs = Quaternion(list(rpy)).q
        assert np.allclose(ours, theirs, atol=1e-9)


def test_obstacle_distance_encoding_uses_max_plus_one_for_no_hit():
    mav = new_mavlink(1, 1)
    distances = np.full(72, np.inf)
    distances[0], distances[18], distances[36] = 12.345, 0.05, 59.99
    message = mav.decode(bytearray(convert.obstacle_distance(convert.Packer(mav), 1.5, distances, 0.2, 60.0)))
    assert message.distances[0] == 1234 or message.distances[0] == 1235
    assert message.distances[18] == 20  # nearer than min reads min
    assert message.distances[36] == 5999
    assert message.distances[1] == 6001 and message.max_distance == 6000 and message.min_distance == 20
    assert message.time_usec == 1_500_000 and message.frame == mavlink.MAV_FRAME_LOCAL_NED


def test_setpoint_type_masks_and_frames():
    mav = new_mavlink(255, 190)
    here = state_at(-100.0, 50.0, -20.0)
    origin = (-90.0, 40.0, 0.0)
    position_only = 0b0000_1001_1111_1000  # velocity, acceleration, yaw rate ignored; yaw used
    msg = mav.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, position_only,
                                                   5.0, 6.0, -7.0, 0, 0, 0, 0, 0, 0, 0.5, 0)  # fmt: skip
    setpoint = convert.setpoint_from_local_ned(msg, origin, here)
    assert setpoint.position_ned_m == (-85.0, 46.0, -7.0) and setpoint.velocity_ned_m_s is None
    assert setpoint.yaw_rad == 0.5

    velocity_only = 0b0000_1101_1100_0111 | convert.IGNORE_YAW
    msg = mav.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_BODY_NED, velocity_only,
                                                   0, 0, 0, 2.0, 0.0, -1.0, 0, 0, 0, 0, 0)  # fmt: skip
    turned = state_at(-100.0, 50.0, -20.0)
    turned = VehicleState(
        0.0, turned.position_ned_m, (0, 0, 0), (0.0, 0.0, math.pi / 2), (0, 0, 0), False, 20.0
    )
    setpoint = convert.setpoint_from_local_ned(msg, origin, turned)
    assert setpoint.position_ned_m is None and np.allclose(setpoint.velocity_ned_m_s, (0.0, 2.0, -1.0))

    msg = mav.set_position_target_local_ned_encode(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, position_only,
                                                   math.nan, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip
    with pytest.raises(WireValueError):
        convert.setpoint_from_local_ned(msg, origin, here)
    lat_e7, lon_e7 = GEO.lat_lon_e7(-200.0, 300.0)
    frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    msg = mav.set_position_target_global_int_encode(0, 1, 1, frame, position_only, lat_e7, lon_e7, 15.0,
                                                    0, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip
    setpoint = convert.setpoint_from_global_int(msg, GEO, home_down_m=-5.0)
    assert np.allclose(setpoint.position_ned_m, (-200.0, 300.0, -20.0), atol=0.02)


def test_mission_items_and_params_survive_the_wire():
    mav = new_mavlink(1, 1)
    item = MissionItem(seq=3, frame=6, command=16, param1=2.0, param2=3.0, param4=math.nan, x=286024000,
                       y=-812001000, z=25.0)  # fmt: skip
    wire = convert.mission_item_int(mav, item, 255, 190)
    decoded = decode_datagram(new_mavlink(255, 190), wire.pack(mav), InputCounters())[0]
    back = convert.mission_item_from_wire(decoded)
    assert (
        back.seq == 3 and back.x == item.x and back.y == item.y and back.z == 25.0 and math.isnan(back.param4)
    )

    legacy = mav.mission_item_encode(255, 190, 0, 3, 16, 0, 1, 0, 0, 0, 0, 28.6024, -81.2001, 25.0)
    assert convert.mission_item_from_wire(legacy).x == 286024000

    value = convert.param_value(mav, "GF_ACTION", 3.0, True, 10, 2)
    assert convert.param_set_value(value.param_value, mavlink.MAV_PARAM_TYPE_INT32) == 3.0
    assert convert.param_id(b"NAV_ACC_RAD\x00\x00\x00\x00\x00") == "NAV_ACC_RAD"


def test_decode_datagram_drops_each_bad_packet_alone():
    tx, rx = new_mavlink(1, 1), new_mavlink(255, 190)
    good = tx.heartbeat_encode(2, 12, 1, 0, 3).pack(tx)
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    counters = InputCounters()
    messages = decode_datagram(rx, b"\x00\x01junk" + good + bytes(bad_crc) + good + good[:7], counters)
    assert [m.get_type() for m in messages] == ["HEARTBEAT", "HEARTBEAT"]
    assert counters.packets == 2 and counters.bad_packets >= 2 and counters.bad_bytes >= 6
    # the next datagram is not poisoned by the truncated tail of the last one
    assert [m.get_type() for m in decode_datagram(rx, good, counters)] == ["HEARTBEAT"]


@given(st.binary(max_size=400))
def test_decode_datagram_never_raises_on_garbage(data):
    counters = InputCounters()
    decode_datagram(new_mavlink(255, 190), data, counters)
    assert (
        counters.packets + counters.bad_packets + counters.bad_bytes + counters.unknown_ids <= len(data) + 1
    )


def test_links_answer_new_peers_and_forget_silent_ones():
    link = UdpLink("127.0.0.1", ("127.0.0.1", 14550))
    try:
        link.learn_peer(("127.0.0.1", 40001), wall_s=0.0)
        link.learn_peer(("127.0.0.1", 40002), wall_s=8.0)
        link.learn_peer(("127.0.0.1", 14550), wall_s=0.0)  # the default peer talking back
        assert link.peers == [("127.0.0.1", 14550), ("127.0.0.1", 40001), ("127.0.0.1", 40002)]
        link.forget_silent_peers(wall_s=12.0)
        assert link.peers == [("127.0.0.1", 14550), ("127.0.0.1", 40002)]  # the default peer is never dropped
    finally:
        link.close()


def test_stream_ids_are_the_mavlink_message_ids():
    for stream in Stream:
        assert mavlink.mavlink_map[stream.value].msgname == stream.name
