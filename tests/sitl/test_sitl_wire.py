"""The hand-written MAVLink 2 packer gives pymavlink's bytes for every message the SITL streams.

Each encoder of ``sitl.mavlink_convert`` runs twice, once with ``Packer`` and once with a
reference packer that goes through pymavlink's ``<name>_encode(...).pack(mav)``; the bytes must
be identical, over random vehicle states (hypothesis), a non-zero sequence number and a large
system id.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from maps.geo import GeoFrame
from sitl import mavlink_convert as convert
from sitl.energy import BatteryState
from sitl.mav_enums import FlightMode, MavLandedState, MavState
from sitl.mavlink_convert import GeoScale, mavlink
from sitl.mavlink_endpoint import new_mavlink
from sitl.state import VehicleState


class PymavlinkPacker:
    """The reference: pymavlink's own message objects and ``pack``."""

    def __init__(self, mav: mavlink.MAVLink) -> None:
        self.mav = mav

    def pack(self, message_type: type[mavlink.MAVLink_message], *fields: object) -> bytes:
        encode = getattr(self.mav, message_type.msgname.lower() + "_encode")
        return encode(*fields).pack(self.mav)


GEO = GeoScale.of(GeoFrame(47.397742, 8.545594, 488.0))
finite = st.floats(-2000.0, 2000.0, allow_nan=False)
small = st.floats(-20.0, 20.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)
vec = st.tuples(finite, finite, st.floats(-400.0, 0.0))
states = st.builds(
    VehicleState,
    st.floats(0.0, 1e5),
    vec,
    st.tuples(small, small, small),
    st.tuples(angle, angle, angle),
    st.tuples(small, small, small),
    st.booleans(),
    st.floats(0.0, 400.0),
)
batteries = st.builds(
    BatteryState,
    st.floats(0.0, 1.0),
    st.floats(10.0, 17.0),
    st.floats(0.0, 80.0),
    st.floats(0.0, 5000.0),
    st.just(5000.0),
)


def encodings(packer, state: VehicleState, battery: BatteryState, now_s: float) -> list[bytes]:
    """Every telemetry packet the endpoint sends, built with ``packer``."""
    sweep_m = np.where(np.arange(72) % 3 == 0, np.inf, np.linspace(0.1, 70.0, 72))
    return [
        convert.heartbeat(packer, FlightMode.AUTO_MISSION, True, MavState.ACTIVE),
        convert.heartbeat(packer, FlightMode.OFFBOARD, False, MavState.STANDBY),
        convert.sys_status(packer, battery, True, True),
        convert.sys_status(packer, battery, False, False),
        convert.battery_status(packer, battery),
        convert.global_position_int(packer, GEO, now_s, state, -3.0),
        convert.local_position_ned(packer, now_s, state, (-10.0, 5.0, -1.0)),
        convert.attitude(packer, now_s, state),
        convert.attitude_quaternion(packer, now_s, state),
        convert.gps_raw_int(packer, GEO, now_s, state),
        convert.vfr_hud(packer, GEO, state, 0.42),
        convert.extended_sys_state(packer, MavLandedState.IN_AIR),
        convert.home_position(packer, GEO, now_s, (1.0, 2.0, -3.0), (0.5, 0.5, 0.0)),
        convert.system_time(packer, 1.7e9, now_s),
        convert.autopilot_version(packer, 7),
        convert.mission_current(packer, 3, 12, 3, True),
        convert.mission_item_reached(packer, 0),
        convert.statustext(packer, 2, "Geofence violated, returning"),
        convert.obstacle_distance(packer, now_s, sweep_m, 0.2, 60.0),
        convert.command_ack(packer, 400, 0, 255, 190),
    ]


@settings(max_examples=60, deadline=None)
@given(state=states, battery=batteries, now_s=st.floats(0.0, 4e6), seq=st.integers(0, 255))
def test_packer_bytes_equal_pymavlink_for_every_stream(state, battery, now_s, seq):
    ours_mav, theirs_mav = new_mavlink(250, 1), new_mavlink(250, 1)
    ours_mav.seq = theirs_mav.seq = seq
    ours = encodings(convert.Packer(ours_mav), state, battery, now_s)
    theirs = encodings(PymavlinkPacker(theirs_mav), state, battery, now_s)
    assert ours == theirs


def test_packed_messages_decode_to_what_was_encoded():
    mav = new_mavlink(3, 1)
    packer = convert.Packer(mav)
    decoded = mav.decode(bytearray(convert.mission_item_reached(packer, 0)))  # all-zero payload: 1 byte kept
    assert decoded.get_type() == "MISSION_ITEM_REACHED" and decoded.seq == 0
    assert decoded.get_srcSystem() == 3 and decoded.get_srcComponent() == 1
    text = mav.decode(bytearray(convert.statustext(packer, 4, "SITL slow")))
    assert text.text == "SITL slow" and text.severity == 4


@settings(max_examples=40, deadline=None)
@given(seq=st.integers(0, 255))
def test_a_restamped_packet_equals_pymavlink_packing_at_that_sequence(seq):
    packed_at_zero, theirs_mav = new_mavlink(7, 1), new_mavlink(7, 1)
    theirs_mav.seq = seq
    ours = convert.with_sequence(convert.statustext(convert.Packer(packed_at_zero), 4, "restamped"), seq)
    assert ours == PymavlinkPacker(theirs_mav).pack(mavlink.MAVLink_statustext_message, 4, b"restamped")
    assert new_mavlink(1, 1).decode(bytearray(ours)).get_seq() == seq


def test_each_link_counts_its_own_sequence_numbers():
    import socket

    from sitl.mavlink_endpoint import InputCounters, UdpLink, decode_datagram

    receivers = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2)]
    for sock in receivers:
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(2.0)
    links = [UdpLink("127.0.0.1", sock.getsockname()) for sock in receivers]
    packet = convert.mission_item_reached(convert.Packer(new_mavlink(2, 1)), 5)
    for _ in range(3):
        links[0].send(packet)  # the companion link sends more than the gcs link
    links[1].send(packet)
    links[0].send_to(packet, receivers[0].getsockname())
    for link in links:
        link.flush()
    decoder = new_mavlink(255, 190)
    seqs = [[message.get_seq() for message in decode_datagram(decoder, sock.recv(2048), InputCounters())]
            for sock in receivers]
    assert seqs == [[0, 1, 2, 3], [0]]  # one datagram per peer, every packet in it
    for sock in receivers:
        sock.close()
    for link in links:
        link.sock.close()
