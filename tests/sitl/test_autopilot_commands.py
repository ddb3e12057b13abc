"""Commands and modes without flying: results, refusals, PX4 mode numbers, and no exceptions ever."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from maps.geo import GeoFrame
from sitl.autopilot import Autopilot, FenceBox, HomeChanged, StatusText
from sitl.mav_enums import (
    FlightMode,
    MavCmd,
    MavFrame,
    MavMissionResult,
    MavResult,
    MissionState,
    UnknownFlightMode,
)
from sitl.mission import MissionItem
from sitl.params import ParamSet
from sitl.state import VehicleState

GEO = GeoFrame(28.6024, -81.2001, 30.0)
HOME_NED_M = (-300.0, 300.0, 0.0)
FENCE = FenceBox(-600.0, 0.0, 0.0, 600.0, 150.0)
NAN = math.nan


@dataclass
class Battery:
    remaining: float = 1.0
    voltage_v: float = 16.0
    current_a: float = 0.0


def vehicle_state(position_ned_m=HOME_NED_M, now_s=0.0) -> VehicleState:
    height_m = -position_ned_m[2]
    return VehicleState(
        now_s, position_ned_m, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), height_m <= 0, height_m
    )


def ready_autopilot(battery: Battery | None = None) -> Autopilot:
    autopilot = Autopilot(ParamSet(), GEO, HOME_NED_M, FENCE)
    autopilot.update(vehicle_state(), battery or Battery(), 0.0)
    return autopilot


def command(autopilot: Autopilot, cmd: int, *params: float, frame: int = MavFrame.GLOBAL):
    return autopilot.handle_command(cmd, tuple(params) + (NAN,) * (7 - len(params)), 1.0, frame)


@pytest.mark.parametrize(
    ("mode", "main", "sub", "custom"),
    [
        (FlightMode.MANUAL, 1, 0, 0x10000),
        (FlightMode.ALTCTL, 2, 0, 0x20000),
        (FlightMode.POSCTL, 3, 0, 0x30000),
        (FlightMode.AUTO_READY, 4, 1, 0x01040000),
        (FlightMode.AUTO_TAKEOFF, 4, 2, 0x02040000),
        (FlightMode.AUTO_LOITER, 4, 3, 0x03040000),
        (FlightMode.AUTO_MISSION, 4, 4, 0x04040000),
        (FlightMode.AUTO_RTL, 4, 5, 0x05040000),
        (FlightMode.AUTO_LAND, 4, 6, 0x06040000),
        (FlightMode.OFFBOARD, 6, 0, 0x60000),
    ],
)
def test_flight_modes_carry_the_px4_custom_mode_numbers(mode, main, sub, custom):
    assert (mode.px4_main_mode, mode.px4_sub_mode, mode.custom_mode) == (main, sub, custom)
    assert FlightMode.from_px4(main, sub) is mode
    assert FlightMode.from_custom_mode(custom) is mode


def test_unknown_px4_modes_raise_a_typed_error():
    for main, sub in [(5, 0), (7, 0), (4, 0), (4, 9), (0, 0), (99, 1)]:
        with pytest.raises(UnknownFlightMode):
            FlightMode.from_px4(main, sub)
    assert FlightMode.from_px4(3, 7) is FlightMode.POSCTL  # sub modes only count under AUTO


def test_mavsdk_mode_requests_switch_modes():
    autopilot = ready_autopilot()
    lat, lon, _ = GEO.geodetic_from_ned(-300.0, 350.0)
    autopilot.set_mission(
        [MissionItem(0, 6, MavCmd.NAV_WAYPOINT, x=round(lat * 1e7), y=round(lon * 1e7), z=10.0)]
    )
    for (main, sub), mode in [((4, 4), FlightMode.AUTO_MISSION), ((4, 3), FlightMode.AUTO_LOITER),
                              ((4, 5), FlightMode.AUTO_RTL), ((3, 0), FlightMode.POSCTL)]:  # fmt: skip
        assert command(autopilot, MavCmd.DO_SET_MODE, 129, main, sub).result is MavResult.ACCEPTED
        assert autopilot.mode is mode
    assert autopilot.mission_state is MissionState.PAUSED


@pytest.mark.parametrize(
    "params",
    [
        (129, 5, 0),
        (129, 7, 0),
        (129, 4, 0),
        (129, 4, 9),
        (129, NAN, 4),
        (128, 4, 4),
        (NAN, 4, 4),
        (129, 4.5, 4),
    ],
)
def test_unknown_or_malformed_modes_are_denied(params):
    autopilot = ready_autopilot()
    outcome = command(autopilot, MavCmd.DO_SET_MODE, *params)
    assert outcome.result is MavResult.DENIED
    assert autopilot.mode is FlightMode.AUTO_LOITER
    assert any(isinstance(e, StatusText) and "Mode change denied" in e.text for e in autopilot.drain_events())


def test_mission_mode_needs_a_mission():
    autopilot = ready_autopilot()
    assert command(autopilot, MavCmd.MISSION_START, 0, 0).result is MavResult.TEMPORARILY_REJECTED
    assert command(autopilot, MavCmd.DO_SET_MODE, 129, 4, 4).result is MavResult.TEMPORARILY_REJECTED
    assert autopilot.mission_state is MissionState.NO_MISSION


def test_arming_is_refused_before_the_first_update_and_on_low_battery_unless_forced():
    fresh = Autopilot(ParamSet(), GEO, HOME_NED_M)
    assert command(fresh, MavCmd.COMPONENT_ARM_DISARM, 1, NAN).result is MavResult.TEMPORARILY_REJECTED
    low = ready_autopilot(Battery(remaining=0.1))
    outcome = command(low, MavCmd.COMPONENT_ARM_DISARM, 1, NAN)
    assert outcome.result is MavResult.DENIED and "battery low (10% remaining)" in outcome.text
    assert not low.armed
    assert command(low, MavCmd.COMPONENT_ARM_DISARM, 1, 21196).result is MavResult.ACCEPTED
    assert low.armed
    assert command(low, MavCmd.COMPONENT_ARM_DISARM, 0).result is MavResult.ACCEPTED  # landed: fine
    assert command(low, MavCmd.COMPONENT_ARM_DISARM, 2).result is MavResult.DENIED


def test_takeoff_altitude_comes_from_the_parameter_or_p7_above_home():
    autopilot = ready_autopilot()
    assert command(autopilot, MavCmd.NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 20.0).result is MavResult.DENIED
    assert command(autopilot, MavCmd.NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 50.0).result is MavResult.ACCEPTED
    assert (
        command(autopilot, MavCmd.NAV_TAKEOFF, frame=MavFrame.GLOBAL_RELATIVE_ALT_INT).result
        is MavResult.ACCEPTED
    )
    assert command(autopilot, MavCmd.NAV_TAKEOFF, 0, 0, 0, 0, 91.0, 0.0).result is MavResult.DENIED
    assert autopilot.mode is FlightMode.AUTO_TAKEOFF


def test_speed_changes_are_checked_and_limited_by_the_maximum():
    autopilot = ready_autopilot()
    assert command(autopilot, MavCmd.DO_CHANGE_SPEED, 1, 9.0).result is MavResult.ACCEPTED
    assert autopilot.cruise_speed_m_s == 9.0
    assert command(autopilot, MavCmd.DO_CHANGE_SPEED, 1, 50.0).result is MavResult.ACCEPTED
    assert autopilot.cruise_speed_m_s == 12.0  # MPC_XY_VEL_MAX
    assert command(autopilot, MavCmd.DO_CHANGE_SPEED, 1, -2.0).result is MavResult.ACCEPTED
    assert autopilot.cruise_speed_m_s == 5.0
    for params in [(1, NAN), (1, 0.0), (1, -7.0), (NAN, 5.0), (4, 5.0), (1, 1000.0)]:
        assert command(autopilot, MavCmd.DO_CHANGE_SPEED, *params).result is MavResult.DENIED


def test_set_home_to_here_or_to_a_position():
    autopilot = ready_autopilot()
    autopilot.update(vehicle_state((-310.0, 305.0, 0.0)), Battery(), 0.1)
    assert command(autopilot, MavCmd.DO_SET_HOME, 1).result is MavResult.ACCEPTED
    assert autopilot.home.position_ned_m == pytest.approx((-310.0, 305.0, 0.0))
    lat, lon, _ = GEO.geodetic_from_ned(-100.0, 200.0)
    assert command(autopilot, MavCmd.DO_SET_HOME, 0, 0, 0, 0, lat, lon, 35.0).result is MavResult.ACCEPTED
    assert autopilot.home.position_ned_m == pytest.approx((-100.0, 200.0, -5.0))
    assert autopilot.home.alt_amsl_m == pytest.approx(35.0)
    assert sum(isinstance(e, HomeChanged) for e in autopilot.drain_events()) == 2
    for params in [(0, 0, 0, 0, NAN, lon, 35.0), (0, 0, 0, 0, 95.0, lon, 35.0), (NAN,), (3,)]:
        assert command(autopilot, MavCmd.DO_SET_HOME, *params).result is MavResult.DENIED


def test_reposition_needs_a_flying_vehicle():
    autopilot = ready_autopilot()
    assert command(autopilot, MavCmd.DO_REPOSITION, -1, 1).result is MavResult.TEMPORARILY_REJECTED


def test_telemetry_commands_are_left_to_the_mavlink_adapter():
    autopilot = ready_autopilot()
    for cmd in (MavCmd.REQUEST_MESSAGE, MavCmd.SET_MESSAGE_INTERVAL, 183, 0, 65535):
        assert command(autopilot, cmd).result is MavResult.UNSUPPORTED


def test_invalid_missions_are_refused_whole_and_leave_the_old_one():
    autopilot = ready_autopilot()
    lat, lon, _ = GEO.geodetic_from_ned(-300.0, 350.0)
    good = MissionItem(0, 6, MavCmd.NAV_WAYPOINT, x=round(lat * 1e7), y=round(lon * 1e7), z=10.0)
    assert autopilot.set_mission([good]) is MavMissionResult.ACCEPTED
    bad = MissionItem(1, 6, MavCmd.NAV_WAYPOINT, x=round(lat * 1e7), y=2_000_000_000, z=10.0)
    assert autopilot.set_mission([good, bad]) is MavMissionResult.INVALID_PARAM6_Y
    far_lat, far_lon, _ = GEO.geodetic_from_ned(-300.0, 900.0)
    outside = MissionItem(1, 6, MavCmd.NAV_WAYPOINT, x=round(far_lat * 1e7), y=round(far_lon * 1e7), z=10.0)
    assert autopilot.set_mission([good, outside]) is MavMissionResult.DENIED
    assert len(autopilot.mission) == 1
    assert autopilot.set_mission_current(0) and not autopilot.set_mission_current(1)
    autopilot.clear_mission()
    assert autopilot.mission_state is MissionState.NO_MISSION


floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, 1.0, -1.0, -2.0, 4.0, 129.0, 21196.0, 1e9]),
)


@settings(max_examples=300, deadline=None)
@given(
    cmd=st.one_of(st.sampled_from(list(MavCmd)), st.integers(0, 70000)),
    params=st.lists(floats, min_size=0, max_size=9),
    frame=st.sampled_from([0, 1, 2, 3, 5, 6, 11]),
    airborne=st.booleans(),
)
def test_any_command_gets_a_result_and_never_an_exception(cmd, params, frame, airborne):
    autopilot = ready_autopilot()
    if airborne:
        command(autopilot, MavCmd.COMPONENT_ARM_DISARM, 1)
        autopilot.update(vehicle_state((-300.0, 300.0, -20.0), 0.5), Battery(), 0.5)
    outcome = autopilot.handle_command(cmd, tuple(params), 1.0, frame)
    assert isinstance(outcome.result, MavResult)
    setpoint = autopilot.update(
        vehicle_state((-300.0, 300.0, -20.0 if airborne else 0.0), 1.1), Battery(), 1.1
    )
    values = [*(setpoint.position_ned_m or ()), *(setpoint.velocity_ned_m_s or ())]
    assert all(math.isfinite(v) for v in values[:2] + values[3:])  # only a landing's down may be NaN
