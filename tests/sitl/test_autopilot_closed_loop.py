"""The autopilot flying the real JSBSim F450 (``SimVehicle``) on flat ground: one short mission."""

from __future__ import annotations

import math

import pytest

from maps.geo import GeoFrame
from sitl.autopilot import Autopilot, Disarmed, FenceBox
from sitl.mav_enums import FlightMode, MavCmd, MavFrame, MavLandedState, MavResult, MissionState
from sitl.mission import MissionItem, MissionItemReached
from sitl.params import ParamSet
from sitl.vehicle import SimVehicle

GEO = GeoFrame(28.6024, -81.2001, 30.0)
START_NED_M = (-100.0, 100.0, 0.0)
NAN7 = (math.nan,) * 7


def item_at(seq: int, north_m: float, east_m: float, alt_m: float, command: int = MavCmd.NAV_WAYPOINT):
    lat, lon, _ = GEO.geodetic_from_ned(north_m, east_m, 0.0)
    return MissionItem(
        seq, MavFrame.GLOBAL_RELATIVE_ALT_INT, command, x=round(lat * 1e7), y=round(lon * 1e7), z=alt_m
    )


@pytest.mark.sitl
def test_jsbsim_vehicle_flies_takeoff_mission_rtl_and_disarms():
    vehicle = SimVehicle(GEO, START_NED_M, 0.0, 0.0)
    params = ParamSet({"MIS_TAKEOFF_ALT": 5.0, "RTL_RETURN_ALT": 15.0, "MPC_XY_CRUISE": 8.0})
    autopilot = Autopilot(params, GEO, vehicle.state.position_ned_m, FenceBox(-200.0, 0.0, 0.0, 200.0, 100.0))
    control_every = round(vehicle.control_dt_s / vehicle.physics_dt_s)
    events: list = []
    track: list = []
    setpoint = autopilot.update(vehicle.state, vehicle.battery, 0.0)
    steps = 0

    def fly_until(predicate, timeout_s: float) -> None:
        nonlocal setpoint, steps
        end_s = vehicle.state.time_s + timeout_s
        while not predicate():
            assert vehicle.state.time_s < end_s, f"timed out; mode {autopilot.mode}, events {events[-4:]}"
            if steps % control_every == 0:
                setpoint = autopilot.update(vehicle.state, vehicle.battery, vehicle.state.time_s)
                events.extend(autopilot.drain_events())
                track.append(vehicle.state)
            vehicle.step(setpoint, 0.0)
            steps += 1

    def command(cmd: int, *params: float):
        outcome = autopilot.handle_command(cmd, params + NAN7[len(params) :], vehicle.state.time_s)
        events.extend(autopilot.drain_events())
        return outcome.result

    assert command(MavCmd.COMPONENT_ARM_DISARM, 1.0) is MavResult.ACCEPTED
    assert command(MavCmd.NAV_TAKEOFF) is MavResult.ACCEPTED
    fly_until(lambda: autopilot.mode is FlightMode.AUTO_LOITER, 20.0)
    settled_s = vehicle.state.time_s + 3.0
    fly_until(lambda: vehicle.state.time_s >= settled_s, 5.0)
    home_down_m = autopilot.home.position_ned_m[2]
    assert home_down_m - vehicle.state.position_ned_m[2] == pytest.approx(5.0, abs=0.3)

    mission = [item_at(0, -100.0, 140.0, 10.0), item_at(1, -60.0, 140.0, 10.0)]
    assert autopilot.set_mission(mission) == 0
    assert command(MavCmd.DO_SET_MODE, 129, 4, 4) is MavResult.ACCEPTED
    fly_until(lambda: autopilot.mission_state is MissionState.COMPLETE, 60.0)
    assert [e.seq for e in events if isinstance(e, MissionItemReached)] == [0, 1]
    leg = [s for s in track if 110.0 < s.position_ned_m[1] < 130.0 and s.position_ned_m[0] < -90.0]
    assert max(abs(s.position_ned_m[0] + 100.0) for s in leg) < 2.0  # cross-track on the first leg

    assert command(MavCmd.NAV_RETURN_TO_LAUNCH) is MavResult.ACCEPTED
    fly_until(lambda: not autopilot.armed, 120.0)
    assert autopilot.landed_state is MavLandedState.ON_GROUND
    assert [e.reason for e in events if isinstance(e, Disarmed)] == ["auto disarm after landing"]
    assert math.dist(vehicle.state.position_ned_m[:2], START_NED_M[:2]) < 1.5
    assert vehicle.state.on_ground
