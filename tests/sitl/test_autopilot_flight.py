"""The autopilot flying a point-mass vehicle: takeoff, missions, RTL, landing, failsafes.

The vehicle in this file tracks a setpoint the way the cascaded controller does (commanded
velocity = feed-forward + gain x position error, reached with a first-order lag), falls when
idle, and stops at the ground. It is enough to check every mode transition in milliseconds;
the JSBSim closed loop is tested in the SITL's own tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from maps.geo import GeoFrame
from sitl.autopilot import (
    Autopilot,
    Disarmed,
    FenceBox,
    LandedStateChanged,
    ModeChanged,
    StatusText,
)
from sitl.mav_enums import FlightMode, MavCmd, MavFrame, MavLandedState, MavResult, MavSeverity, MissionState
from sitl.mission import MissionCurrentChanged, MissionItem, MissionItemReached
from sitl.params import ParamSet
from sitl.state import Setpoint, VehicleState

GEO = GeoFrame(28.6024, -81.2001, 30.0)
HOME_NED_M = (-300.0, 300.0, 0.0)
FENCE = FenceBox(north_min_m=-600.0, north_max_m=0.0, east_min_m=0.0, east_max_m=600.0, alt_max_m=150.0)
REL = MavFrame.GLOBAL_RELATIVE_ALT_INT
NAN7 = (math.nan,) * 7
DT_S = 0.02


@dataclass
class Battery:
    remaining: float = 1.0
    voltage_v: float = 16.0
    current_a: float = 12.0


class PointMass:
    """Velocity = feed-forward + gain * position error, lagged by ``tau_s``; gravity when idle."""

    def __init__(self, position_ned_m, gain=1.0, tau_s=0.25, max_speed_m_s=20.0):
        self.position = list(position_ned_m)
        self.velocity = [0.0, 0.0, 0.0]
        self.gain, self.tau_s, self.max_speed_m_s = gain, tau_s, max_speed_m_s

    @property
    def on_ground(self) -> bool:
        return self.position[2] >= -1e-6

    def state(self, now_s: float) -> VehicleState:
        return VehicleState(
            now_s, tuple(self.position), tuple(self.velocity), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
            self.on_ground, -self.position[2],
        )  # fmt: skip

    def step(self, setpoint: Setpoint, dt_s: float) -> None:
        if setpoint.idle:
            command = [0.0, 0.0, self.velocity[2] + 9.81 * dt_s if not self.on_ground else 0.0]
            self.velocity = command if self.on_ground else [self.velocity[0], self.velocity[1], command[2]]
        else:
            feed = setpoint.velocity_ned_m_s or (0.0, 0.0, 0.0)
            target = setpoint.position_ned_m or (math.nan,) * 3
            command = [f + (0.0 if math.isnan(t) else self.gain * (t - p))
                       for f, t, p in zip(feed, target, self.position, strict=True)]  # fmt: skip
            norm = math.sqrt(sum(c * c for c in command))
            if norm > self.max_speed_m_s:
                command = [c * self.max_speed_m_s / norm for c in command]
            self.velocity = [
                v + (c - v) * dt_s / self.tau_s for v, c in zip(self.velocity, command, strict=True)
            ]
        self.position = [p + v * dt_s for p, v in zip(self.position, self.velocity, strict=True)]
        if self.position[2] > 0.0:
            self.position[2] = 0.0
            self.velocity = [0.0, 0.0, 0.0]


class Flight:
    """An autopilot and its point-mass vehicle on one sim clock."""

    def __init__(self, params: dict | None = None, fence: FenceBox | None = FENCE, start_ned_m=HOME_NED_M):
        self.params = ParamSet(params)
        self.autopilot = Autopilot(self.params, GEO, HOME_NED_M, fence)
        self.vehicle = PointMass(start_ned_m)
        self.battery = Battery()
        self.now_s = 0.0
        self.events: list = []
        self.track: list[tuple[float, tuple, tuple]] = []  # (time, position, velocity)
        self.step()

    def step(self) -> Setpoint:
        setpoint = self.autopilot.update(self.vehicle.state(self.now_s), self.battery, self.now_s)
        self.vehicle.step(setpoint, DT_S)
        self.now_s += DT_S
        self.events += self.autopilot.drain_events()
        self.track.append((self.now_s, tuple(self.vehicle.position), tuple(self.vehicle.velocity)))
        return setpoint

    def run(self, duration_s: float) -> None:
        for _ in range(round(duration_s / DT_S)):
            self.step()

    def run_until(self, predicate, timeout_s: float) -> float:
        """Step until ``predicate()`` holds; the sim seconds it took. Fails the test on timeout."""
        start_s = self.now_s
        while not predicate():
            assert self.now_s - start_s < timeout_s, (
                f"timed out after {timeout_s} s; last events {self.events[-5:]}"
            )
            self.step()
        return self.now_s - start_s

    def command(self, command: int, *params: float, frame: int = MavFrame.GLOBAL):
        outcome = self.autopilot.handle_command(
            command, tuple(params) + NAN7[len(params) :], self.now_s, frame
        )
        self.events += self.autopilot.drain_events()
        return outcome

    def set_mode(self, mode: FlightMode):
        return self.command(MavCmd.DO_SET_MODE, 129, mode.px4_main_mode, mode.px4_sub_mode)

    def texts(self, severity_at_most: MavSeverity = MavSeverity.DEBUG) -> list[str]:
        return [e.text for e in self.events if isinstance(e, StatusText) and e.severity <= severity_at_most]

    def of_type(self, kind) -> list:
        return [e for e in self.events if isinstance(e, kind)]

    def take_off(self) -> None:
        assert self.command(MavCmd.COMPONENT_ARM_DISARM, 1.0).result is MavResult.ACCEPTED
        assert self.command(MavCmd.NAV_TAKEOFF).result is MavResult.ACCEPTED
        self.run_until(lambda: self.autopilot.mode is FlightMode.AUTO_LOITER, 30.0)

    @property
    def position(self):
        return tuple(self.vehicle.position)

    @property
    def altitude_m(self) -> float:
        return -self.vehicle.position[2]


def latlon(north_m: float, east_m: float) -> tuple[float, float]:
    lat, lon, _ = GEO.geodetic_from_ned(north_m, east_m, 0.0)
    return lat, lon


def waypoint(
    seq: int, north_m: float, east_m: float, alt_m: float = 20.0, hold_s: float = 0.0
) -> MissionItem:
    lat, lon = latlon(north_m, east_m)
    return MissionItem(
        seq, REL, MavCmd.NAV_WAYPOINT, param1=hold_s, x=round(lat * 1e7), y=round(lon * 1e7), z=alt_m
    )


def square_mission(alt_m: float = 20.0) -> list[MissionItem]:
    """Five waypoints 100 m apart around home, as MAVSDK sends them (a DO_CHANGE_SPEED after each)."""
    corners = [(-300, 400), (-200, 400), (-200, 500), (-300, 500), (-300, 450)]
    items: list[MissionItem] = []
    for north, east in corners:
        items.append(waypoint(len(items), north, east, alt_m))
        items.append(
            MissionItem(len(items), MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, param1=1.0, param2=8.0)
        )
    return items


def test_takeoff_mission_rtl_land_and_auto_disarm():
    flight = Flight()
    flight.take_off()
    assert flight.altitude_m == pytest.approx(2.5, abs=0.8)
    items = square_mission()
    assert flight.autopilot.set_mission(items) == 0
    assert flight.autopilot.mission_state is MissionState.NOT_STARTED
    assert flight.set_mode(FlightMode.AUTO_MISSION).result is MavResult.ACCEPTED
    assert flight.autopilot.mission_state is MissionState.ACTIVE
    flight.run_until(lambda: flight.autopilot.mission_state is MissionState.COMPLETE, 200.0)
    reached = [e.seq for e in flight.of_type(MissionItemReached)]
    assert reached == list(range(len(items)))
    states = [e.state for e in flight.of_type(MissionCurrentChanged)]
    assert states[-1] is MissionState.COMPLETE and MissionState.ACTIVE in states
    assert flight.autopilot.mission_current == len(items) - 1
    last = items[-2]
    assert math.dist(flight.position[:2], (-300.0, 450.0)) < 10.0, last
    assert flight.autopilot.cruise_speed_m_s == 8.0  # the DO_CHANGE_SPEED items took effect

    assert flight.set_mode(FlightMode.AUTO_RTL).result is MavResult.ACCEPTED
    flight.run_until(lambda: not flight.autopilot.armed, 300.0)
    assert math.dist(flight.position[:2], HOME_NED_M[:2]) < 1.0
    assert flight.vehicle.on_ground
    assert flight.autopilot.landed_state is MavLandedState.ON_GROUND
    assert "Landing detected" in flight.texts()
    assert flight.of_type(Disarmed)[-1].reason == "auto disarm after landing"
    landed_states = [e.landed_state for e in flight.of_type(LandedStateChanged)]
    assert landed_states[:2] == [MavLandedState.TAKEOFF, MavLandedState.IN_AIR]
    assert landed_states[-2:] == [MavLandedState.LANDING, MavLandedState.ON_GROUND]
    peak_alt_m = max(-position[2] for _, position, _ in flight.track)
    assert peak_alt_m == pytest.approx(60.0, abs=1.5)  # RTL climbed to RTL_RETURN_ALT


def test_mission_legs_fly_at_cruise_speed_and_pass_through_intermediate_waypoints():
    flight = Flight({"MPC_XY_CRUISE": 6.0})
    flight.take_off()
    flight.autopilot.set_mission(
        [waypoint(0, -300, 300, 20), waypoint(1, -300, 420, 20), waypoint(2, -200, 420, 20)]
    )
    flight.set_mode(FlightMode.AUTO_MISSION)
    flight.run_until(lambda: flight.autopilot.mission_state is MissionState.COMPLETE, 200.0)
    samples = [(position, velocity) for _, position, velocity in flight.track if -position[2] > 19.0]
    mid_leg = [math.hypot(v[0], v[1]) for p, v in samples if 340.0 < p[1] < 400.0 and p[0] < -290.0]
    assert mid_leg and min(mid_leg) == pytest.approx(6.0, abs=0.3)
    cross_track_m = max(abs(p[0] + 300.0) for p, _ in samples if 320.0 < p[1] < 405.0)
    assert cross_track_m < 0.5
    corner = [math.hypot(v[0], v[1]) for p, v in samples if math.dist(p[:2], (-300.0, 420.0)) < 12.0]
    assert min(corner) > 3.0  # no stop at the intermediate waypoint
    flight.run(5.0)
    assert math.hypot(*flight.vehicle.velocity[:2]) < 0.1  # but it stops at the last one
    assert math.dist(flight.position, (-200.0, 420.0, -20.0)) < 0.2


def test_a_mission_started_on_the_ground_climbs_before_it_flies():
    flight = Flight()
    flight.autopilot.set_mission([waypoint(0, -300, 380, 15.0)])
    assert flight.set_mode(FlightMode.AUTO_MISSION).result is MavResult.ACCEPTED
    flight.run(2.0)
    assert flight.vehicle.on_ground  # disarmed: nothing happens
    flight.command(MavCmd.COMPONENT_ARM_DISARM, 1.0)
    flight.run_until(lambda: flight.altitude_m > 2.0, 10.0)
    assert math.dist(flight.position[:2], HOME_NED_M[:2]) < 0.5  # straight up first
    flight.run_until(lambda: flight.autopilot.mission_state is MissionState.COMPLETE, 100.0)
    assert flight.altitude_m == pytest.approx(15.0, abs=0.8)


def test_takeoff_and_land_items_end_the_mission_on_the_ground_and_disarmed():
    flight = Flight()
    lat, lon = latlon(-280.0, 320.0)
    items = [
        MissionItem(0, REL, MavCmd.NAV_TAKEOFF, z=12.0),
        waypoint(1, -300, 330, 12.0, hold_s=2.0),
        MissionItem(2, REL, MavCmd.NAV_LAND, x=round(lat * 1e7), y=round(lon * 1e7)),
    ]
    flight.autopilot.set_mission(items)
    flight.command(MavCmd.COMPONENT_ARM_DISARM, 1.0)
    flight.command(MavCmd.MISSION_START, 0, 0)
    flight.run_until(lambda: not flight.autopilot.armed, 200.0)
    assert [e.seq for e in flight.of_type(MissionItemReached)] == [0, 1, 2]
    assert flight.autopilot.mission_state is MissionState.COMPLETE
    assert math.dist(flight.position[:2], (-280.0, 320.0)) < 2.5
    stay = [t for t, p, _ in flight.track if math.dist(p[:2], (-300.0, 330.0)) < 10.0 and -p[2] > 11.0]
    assert max(stay) - min(stay) >= 2.0  # held at the waypoint


def test_a_new_mission_replaces_the_one_being_flown_from_its_first_item():
    flight = Flight()
    flight.take_off()
    flight.autopilot.set_mission(square_mission())
    flight.set_mode(FlightMode.AUTO_MISSION)
    flight.run_until(lambda: flight.autopilot.mission_current >= 2, 60.0)
    flight.events.clear()
    replacement = [waypoint(0, -350, 350, 25.0), waypoint(1, -400, 350, 25.0)]
    assert flight.autopilot.set_mission(replacement) == 0
    assert flight.autopilot.mission_current == 0
    assert flight.autopilot.mission_state is MissionState.ACTIVE
    flight.run_until(lambda: flight.autopilot.mission_state is MissionState.COMPLETE, 100.0)
    assert [e.seq for e in flight.of_type(MissionItemReached)] == [0, 1]
    assert math.dist(flight.position[:2], (-400.0, 350.0)) < 10.0


def test_hold_keeps_position_and_reposition_goes_there_and_stays():
    flight = Flight()
    flight.take_off()
    flight.run(5.0)
    before = flight.position
    flight.run(30.0)
    assert math.dist(before, flight.position) < 0.05
    lat, lon = latlon(-250.0, 350.0)
    outcome = flight.command(MavCmd.DO_REPOSITION, -1, 1, 0, math.nan, lat, lon, GEO.alt0_m + 30.0)
    assert outcome.result is MavResult.ACCEPTED
    flight.run(60.0)
    assert math.dist(flight.position, (-250.0, 350.0, -30.0)) < 0.2
    assert flight.autopilot.mode is FlightMode.AUTO_LOITER
    outside = latlon(-250.0, 700.0)
    assert (
        flight.command(MavCmd.DO_REPOSITION, -1, 1, 0, math.nan, *outside, math.nan).result
        is MavResult.DENIED
    )


def test_land_descends_where_it_is_slowing_near_the_ground():
    flight = Flight()
    flight.take_off()
    flight.command(MavCmd.DO_REPOSITION, -1, 1, 0, math.nan, math.nan, math.nan, GEO.alt0_m + 20.0)
    flight.run(20.0)
    assert flight.command(MavCmd.NAV_LAND).result is MavResult.ACCEPTED
    flight.run_until(lambda: flight.vehicle.on_ground, 60.0)
    descents = {round(-p[2]): v[2] for _, p, v in flight.track[-2000:]}
    assert descents[15] == pytest.approx(1.5, abs=0.1)
    assert descents[2] == pytest.approx(0.7, abs=0.1)
    flight.run_until(lambda: not flight.autopilot.armed, 5.0)
    assert math.dist(flight.position[:2], HOME_NED_M[:2]) < 0.2


def test_offboard_needs_a_stream_and_its_loss_lands():
    flight = Flight()
    flight.take_off()
    outcome = flight.set_mode(FlightMode.OFFBOARD)
    assert outcome.result is MavResult.TEMPORARILY_REJECTED
    assert "no offboard setpoints" in outcome.text
    target = Setpoint((-320.0, 320.0, -10.0), None, 0.0)
    for _ in range(10):
        flight.autopilot.offboard_setpoint(target, flight.now_s)
        flight.run(0.1)
    assert flight.set_mode(FlightMode.OFFBOARD).result is MavResult.ACCEPTED
    for _ in range(200):
        flight.autopilot.offboard_setpoint(target, flight.now_s)
        flight.run(0.1)
    assert math.dist(flight.position, target.position_ned_m) < 0.1
    flight.run_until(lambda: flight.autopilot.mode is not FlightMode.OFFBOARD, 1.2)
    assert flight.autopilot.mode is FlightMode.AUTO_LAND
    assert "Offboard setpoints lost, landing" in flight.texts(MavSeverity.CRITICAL)
    flight.run_until(lambda: not flight.autopilot.armed, 60.0)


def test_offboard_loss_returns_home_when_the_parameter_says_so():
    flight = Flight({"COM_OBL_RC_ACT": 3})
    flight.take_off()
    flight.autopilot.offboard_setpoint(Setpoint(None, (2.0, 0.0, -1.0), 0.0), flight.now_s)
    assert flight.set_mode(FlightMode.OFFBOARD).result is MavResult.ACCEPTED
    flight.run(1.1)
    assert flight.autopilot.mode is FlightMode.AUTO_RTL


def test_low_battery_returns_and_critical_battery_lands():
    flight = Flight()
    flight.take_off()
    flight.command(MavCmd.DO_REPOSITION, -1, 1, 0, math.nan, *latlon(-200.0, 400.0), GEO.alt0_m + 20.0)
    flight.run(40.0)
    flight.battery.remaining = 0.14
    flight.step()
    assert flight.autopilot.mode is FlightMode.AUTO_RTL
    assert any(text.startswith("Low battery level") and "returning" in text for text in flight.texts())
    flight.run(5.0)
    flight.battery.remaining = 0.06
    flight.step()
    assert flight.autopilot.mode is FlightMode.AUTO_LAND
    assert any("Critical battery level" in text for text in flight.texts(MavSeverity.CRITICAL))
    flight.run_until(lambda: not flight.autopilot.armed, 120.0)
    arm = flight.command(MavCmd.COMPONENT_ARM_DISARM, 1.0)
    assert arm.result is MavResult.DENIED and "battery low" in arm.text


def test_a_battery_threshold_raised_in_flight_fires_at_the_next_step():
    flight = Flight()
    flight.take_off()
    flight.battery.remaining = 0.3
    flight.run(2.0)
    assert flight.autopilot.mode is FlightMode.AUTO_LOITER
    flight.params.set("BAT_LOW_THR", 0.35)  # the autopilot caches the thresholds by parameter version
    flight.step()
    assert flight.autopilot.mode is FlightMode.AUTO_RTL
    assert any(text.startswith("Low battery level (30% remaining)") for text in flight.texts())


def test_leaving_the_fence_holds_inside_it():
    flight = Flight()
    flight.take_off()
    flight.autopilot.offboard_setpoint(Setpoint(None, (0.0, 8.0, 0.0), 0.0), flight.now_s)
    flight.set_mode(FlightMode.OFFBOARD)
    for _ in range(300):
        flight.autopilot.offboard_setpoint(Setpoint(None, (0.0, 8.0, 0.0), 0.0), flight.now_s)
        flight.run(0.2)
        if flight.autopilot.mode is not FlightMode.OFFBOARD:
            break
    assert flight.autopilot.mode is FlightMode.AUTO_LOITER
    assert "Geofence violated, holding" in flight.texts(MavSeverity.CRITICAL)
    flight.run(20.0)
    assert FENCE.contains(flight.position)
    assert flight.position[1] == pytest.approx(600.0, abs=0.5)


def test_leaving_the_fence_returns_home_when_the_parameter_says_so():
    flight = Flight({"GF_ACTION": 3}, fence=FenceBox(-400.0, -200.0, 200.0, 400.0, 40.0))
    flight.take_off()
    setpoint = Setpoint(None, (0.0, 0.0, -3.0), 0.0)  # straight up through the ceiling
    flight.autopilot.offboard_setpoint(setpoint, flight.now_s)
    flight.set_mode(FlightMode.OFFBOARD)
    while flight.autopilot.mode is FlightMode.OFFBOARD:
        flight.autopilot.offboard_setpoint(setpoint, flight.now_s)
        flight.run(0.2)
    assert flight.autopilot.mode is FlightMode.AUTO_RTL
    assert flight.altitude_m == pytest.approx(40.0, abs=1.0)


def test_disarm_in_air_is_refused_unless_forced_and_a_crash_ends_the_flight():
    flight = Flight()
    flight.take_off()
    refused = flight.command(MavCmd.COMPONENT_ARM_DISARM, 0.0)
    assert refused.result is MavResult.DENIED and "not landed" in refused.text
    assert flight.autopilot.armed
    assert flight.command(MavCmd.COMPONENT_ARM_DISARM, 0.0, 21196.0).result is MavResult.ACCEPTED
    flight.run_until(lambda: flight.vehicle.on_ground, 5.0)  # it falls
    flight.autopilot.crashed("hit terrain", flight.now_s)
    flight.step()
    assert flight.autopilot.system_status == 6  # MAV_STATE_EMERGENCY
    assert "Crash detected: hit terrain" in flight.texts(MavSeverity.CRITICAL)
    arm = flight.command(MavCmd.COMPONENT_ARM_DISARM, 1.0, 21196.0)
    assert arm.result is MavResult.DENIED and "crashed" in arm.text
    assert flight.step().idle


def test_takeoff_before_arming_waits_and_mode_changes_are_reported():
    flight = Flight({"MIS_TAKEOFF_ALT": 6.0})
    assert flight.command(MavCmd.NAV_TAKEOFF).result is MavResult.ACCEPTED  # PX4 accepts it disarmed
    flight.run(3.0)
    assert flight.vehicle.on_ground
    flight.command(MavCmd.COMPONENT_ARM_DISARM, 1.0, math.nan)
    flight.run_until(lambda: flight.autopilot.mode is FlightMode.AUTO_LOITER, 20.0)
    assert flight.altitude_m == pytest.approx(6.0, abs=0.8)
    modes = [(e.previous, e.mode) for e in flight.of_type(ModeChanged)]
    assert modes == [
        (FlightMode.AUTO_LOITER, FlightMode.AUTO_TAKEOFF),
        (FlightMode.AUTO_TAKEOFF, FlightMode.AUTO_LOITER),
    ]


def test_rtl_never_climbs_through_the_fence_ceiling():
    flight = Flight({"RTL_RETURN_ALT": 100.0}, fence=FenceBox(-600.0, 0.0, 0.0, 600.0, 30.0))
    flight.take_off()
    flight.command(MavCmd.DO_REPOSITION, -1, 1, 0, math.nan, *latlon(-250.0, 350.0), GEO.alt0_m + 20.0)
    flight.run(30.0)
    flight.command(MavCmd.NAV_RETURN_TO_LAUNCH)
    flight.run_until(lambda: not flight.autopilot.armed, 200.0)
    assert max(-position[2] for _, position, _ in flight.track) == pytest.approx(28.0, abs=0.5)
    assert not [text for text in flight.texts() if "Geofence" in text]
    too_high = waypoint(0, -250.0, 350.0, alt_m=40.0)
    assert flight.autopilot.set_mission([too_high]) == 14  # MAV_MISSION_DENIED


def test_a_parameter_set_in_flight_takes_effect_on_the_current_item():
    flight = Flight()
    flight.take_off()
    flight.autopilot.set_mission([waypoint(0, -300, 340, 10.0), waypoint(1, -300, 380, 10.0)])
    flight.set_mode(FlightMode.AUTO_MISSION)
    flight.run(3.0)
    flight.params.set("NAV_ACC_RAD", 0.5)
    flight.run_until(lambda: flight.of_type(MissionItemReached), 60.0)
    assert math.dist(flight.position[:2], (-300.0, 340.0)) <= 0.5


def test_hold_pauses_a_mission_and_mission_mode_resumes_it_at_the_same_item():
    flight = Flight()
    flight.take_off()
    flight.autopilot.set_mission(square_mission())
    flight.set_mode(FlightMode.AUTO_MISSION)
    flight.run_until(lambda: flight.autopilot.mission_current == 2, 60.0)
    flight.run(3.0)
    for mode in (FlightMode.AUTO_LOITER, FlightMode.POSCTL, FlightMode.ALTCTL):
        assert flight.set_mode(mode).result is MavResult.ACCEPTED
        flight.run(10.0)
        held = flight.position
        flight.run(10.0)
        assert math.dist(held, flight.position) < 0.05
        assert flight.autopilot.mission_state is MissionState.PAUSED
    flight.events.clear()
    flight.set_mode(FlightMode.AUTO_MISSION)
    flight.run_until(lambda: flight.autopilot.mission_state is MissionState.COMPLETE, 200.0)
    assert [e.seq for e in flight.of_type(MissionItemReached)] == list(range(2, 10))


def test_a_mission_uploaded_in_mission_mode_after_the_last_one_finished_is_flown_at_once():
    flight = Flight()
    flight.take_off()
    flight.autopilot.set_mission([waypoint(0, -300, 330, 10.0)])
    flight.set_mode(FlightMode.AUTO_MISSION)
    flight.run_until(lambda: flight.autopilot.mission_state is MissionState.COMPLETE, 60.0)
    flight.run(5.0)
    companion_style = [
        MissionItem(
            0, MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, current=1, param1=1.0, param2=7.0, param3=-1.0
        ),
        waypoint(1, -260, 330, 12.0),
    ]
    assert flight.autopilot.set_mission(companion_style) == 0
    assert flight.autopilot.mission_state is MissionState.ACTIVE  # no start_mission() needed
    flight.run_until(lambda: flight.autopilot.mission_state is MissionState.COMPLETE, 60.0)
    assert math.dist(flight.position[:2], (-260.0, 330.0)) < 10.0
    assert flight.autopilot.cruise_speed_m_s == 7.0


def climb_rate_m_s(flight: Flight) -> float:
    """The fastest climb [m/s] of a takeoff to 40 m (the point mass follows the setpoint closely)."""
    flight.params.set("MIS_TAKEOFF_ALT", 40.0)
    flight.take_off()
    return max(-velocity[2] for _, _, velocity in flight.track)


def test_takeoff_climbs_at_mpc_tko_speed_capped_at_the_highest_climb_rate():
    assert climb_rate_m_s(Flight()) == pytest.approx(1.5, abs=0.1)  # PX4's default MPC_TKO_SPEED
    assert climb_rate_m_s(Flight({"MPC_TKO_SPEED": 2.5})) == pytest.approx(2.5, abs=0.1)
    capped = Flight({"MPC_TKO_SPEED": 5.0, "MPC_Z_VEL_MAX_UP": 3.0})
    assert climb_rate_m_s(capped) == pytest.approx(3.0, abs=0.1)


def mission_climb_rate_m_s(params: dict) -> float:
    """The fastest climb [m/s] of a mission waypoint straight above a vehicle lifted off to 3 m."""
    flight = Flight({"MIS_TAKEOFF_ALT": 3.0, **params})
    flight.take_off()
    here = flight.position
    flight.track.clear()
    flight.autopilot.set_mission([waypoint(0, here[0], here[1], 40.0)])
    flight.command(MavCmd.MISSION_START, 0, 0)
    flight.run_until(lambda: flight.autopilot.mission_state is MissionState.COMPLETE, 60.0)
    return max(-velocity[2] for _, _, velocity in flight.track)


def test_a_mission_climbs_at_mpc_z_v_auto_up_capped_at_the_highest_climb_rate():
    assert mission_climb_rate_m_s({}) == pytest.approx(3.0, abs=0.1)  # PX4's default MPC_Z_V_AUTO_UP
    raised = {"MPC_Z_V_AUTO_UP": 6.0, "MPC_Z_VEL_MAX_UP": 8.0}
    assert mission_climb_rate_m_s(raised) == pytest.approx(6.0, abs=0.1)
    assert mission_climb_rate_m_s({"MPC_Z_V_AUTO_UP": 6.0}) == pytest.approx(3.0, abs=0.1)  # MPC_Z_VEL_MAX_UP


def test_land_speed_is_capped_at_the_highest_descent_rate():
    flight = Flight({"MPC_LAND_SPEED": 2.0, "MPC_Z_VEL_MAX_DN": 1.0, "MIS_TAKEOFF_ALT": 10.0})
    flight.take_off()
    assert flight.set_mode(FlightMode.AUTO_LAND).result is MavResult.ACCEPTED
    flight.run_until(lambda: not flight.autopilot.in_air, 60.0)
    landing = flight.track[-round(3.0 / DT_S) :]
    assert max(velocity[2] for _, _, velocity in landing) == pytest.approx(1.0, abs=0.1)
