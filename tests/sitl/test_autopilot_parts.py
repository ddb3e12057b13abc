"""The autopilot's parts on their own: legs, the land detector, the failsafe tables."""

from __future__ import annotations

import math

import pytest

from sitl.failsafes import (
    BATTERY_MODES,
    GEOFENCE_RESPONSES,
    BatteryStage,
    FenceBox,
    GeofenceAction,
    LowBatteryAction,
    battery_stage,
    offboard_loss_response,
)
from sitl.land_detector import LAND_DETECT_TIME_S, GroundTransition, LandDetector
from sitl.legs import Leg
from sitl.mav_enums import FlightMode, MavSeverity
from sitl.params import PARAMETERS
from sitl.state import VehicleState


def state(height_m: float, speed_down_m_s: float = 0.0, on_ground: bool = False) -> VehicleState:
    return VehicleState(
        0.0, (0.0, 0.0, -height_m), (0.0, 0.0, speed_down_m_s), (0.0,) * 3, (0.0,) * 3, on_ground, height_m
    )


def test_leg_setpoint_is_the_closest_point_with_the_along_leg_velocity():
    leg = Leg.between((0.0, 0.0, -10.0), (100.0, 0.0, -10.0), 8.0, 3.0, 1.5, None)
    setpoint = leg.setpoint((40.0, 3.0, -9.0), yaw_rad=1.0)
    assert setpoint.position_ned_m == pytest.approx((40.0, 0.0, -10.0))
    assert setpoint.velocity_ned_m_s == pytest.approx((8.0, 0.0, 0.0))
    assert setpoint.yaw_rad == pytest.approx(0.0)  # faces along the leg, not the yaw it was given


def test_stopping_leg_slows_to_rest_and_past_the_end_holds_the_end():
    leg = Leg.between((0.0, 0.0, -10.0), (0.0, 100.0, -10.0), 10.0, 3.0, 1.5, 2.0)
    near_end = leg.setpoint((0.0, 99.0, -10.0), 0.0)
    assert math.hypot(*near_end.velocity_ned_m_s) == pytest.approx(math.sqrt(2.0 * 2.0 * 1.0))
    past = leg.setpoint((0.0, 101.0, -10.0), yaw_rad=0.7)
    assert past.position_ned_m == (0.0, 100.0, -10.0)
    assert past.velocity_ned_m_s == (0.0, 0.0, 0.0)
    assert past.yaw_rad == 0.7


def test_climbing_leg_speed_is_limited_by_the_climb_rate_and_keeps_the_given_yaw():
    leg = Leg.between((0.0, 0.0, 0.0), (0.0, 0.0, -50.0), 10.0, 1.5, 1.5, None)
    assert leg.speed_m_s == pytest.approx(1.5)
    assert leg.yaw_rad is None
    assert leg.setpoint((0.0, 0.0, -5.0), yaw_rad=0.3).yaw_rad == 0.3


def test_land_detector_needs_slow_and_low_for_the_detect_time():
    detector = LandDetector()
    assert detector.update(state(0.4), 0.0) is GroundTransition.NONE  # below the takeoff height
    assert detector.update(state(2.0), 0.1) is GroundTransition.TAKEOFF
    assert detector.in_air
    assert detector.update(state(0.1, speed_down_m_s=0.8), 1.0) is GroundTransition.NONE  # too fast
    assert detector.update(state(0.0, on_ground=True), 2.0) is GroundTransition.NONE
    assert detector.update(state(0.0, on_ground=True), 2.0 + LAND_DETECT_TIME_S / 2) is GroundTransition.NONE
    assert detector.update(state(0.0, on_ground=True), 2.0 + LAND_DETECT_TIME_S) is GroundTransition.LANDING
    assert not detector.in_air
    assert detector.landed_at_s == 2.0 + LAND_DETECT_TIME_S
    detector.forget_landing()
    assert detector.landed_at_s is None


def test_battery_stage_counts_the_thresholds_reached():
    assert battery_stage(0.5, 0.15, 0.07, 0.05) is BatteryStage.OK
    assert battery_stage(0.15, 0.15, 0.07, 0.05) is BatteryStage.LOW
    assert battery_stage(0.06, 0.15, 0.07, 0.05) is BatteryStage.CRITICAL
    assert battery_stage(0.0, 0.15, 0.07, 0.05) is BatteryStage.EMERGENCY
    assert BatteryStage.CRITICAL.label == "Critical"
    assert BatteryStage.EMERGENCY.severity is MavSeverity.EMERGENCY


def test_failsafe_tables_follow_the_px4_parameter_values():
    assert BATTERY_MODES[(BatteryStage.LOW, LowBatteryAction.RETURN_THEN_LAND)] is FlightMode.AUTO_RTL
    assert BATTERY_MODES[(BatteryStage.CRITICAL, LowBatteryAction.RETURN_AT_CRITICAL)] is FlightMode.AUTO_RTL
    assert (BatteryStage.LOW, LowBatteryAction.RETURN_AT_CRITICAL) not in BATTERY_MODES  # warns only
    assert not any(action is LowBatteryAction.WARNING for _, action in BATTERY_MODES)
    assert GeofenceAction.NONE not in GEOFENCE_RESPONSES
    assert GEOFENCE_RESPONSES[GeofenceAction.RETURN].mode is FlightMode.AUTO_RTL
    assert offboard_loss_response(4).mode is FlightMode.AUTO_LAND
    assert offboard_loss_response(0).mode is FlightMode.AUTO_LOITER
    gf_action = next(spec for spec in PARAMETERS if spec.name == "GF_ACTION")
    assert set(gf_action.values) == {int(action) for action in GeofenceAction}


def test_fence_box_ceiling_is_height_above_the_origin():
    fence = FenceBox(-100.0, 0.0, 0.0, 100.0, 50.0)
    assert fence.contains((-50.0, 50.0, -49.0))
    assert not fence.contains((-50.0, 50.0, -51.0))
    assert not fence.contains((1.0, 50.0, -10.0))
