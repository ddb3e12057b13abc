"""The JSBSim F450 under the cascade: hover, take-off and landing, a leg, limits, ground, determinism."""

import math
import random
from dataclasses import replace

import pytest

from sitl import flight_bench
from sitl import jsbsim_props as props
from sitl.control import ControlParams
from sitl.flight_bench import BENCH_FRAME, fly, hold, new_vehicle
from sitl.state import IDLE, Setpoint
from sitl.vehicle import GEAR_HEIGHT_M, GROUND_RISE_M_S, SimVehicle, VehicleError, _load_quiet, _sane

LAND_SPEED_M_S = 0.7  # PX4 MPC_LAND_SPEED


def test_loading_prints_nothing(capfd):
    SimVehicle(BENCH_FRAME, (0.0, 0.0, 0.0), 0.0, 0.0)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_starts_at_rest_on_the_ground_at_its_world_position():
    vehicle = SimVehicle(BENCH_FRAME, (120.0, -40.0, 0.0), math.radians(90.0), 0.0)
    state = vehicle.state
    assert state.on_ground
    assert abs(state.position_ned_m[0] - 120.0) < 1e-6 and abs(state.position_ned_m[1] + 40.0) < 1e-6
    assert abs(state.height_above_ground_m) < 0.01
    assert abs(state.attitude_rpy_rad[2] - math.radians(90.0)) < 1e-6
    assert vehicle.battery.remaining == 1.0


def test_hover_holds_altitude_within_half_a_metre():
    assert flight_bench.hover_alt_err_m(new_vehicle()) < 0.5


def test_leg_at_ten_metres_a_second_tracks_within_two_metres():
    assert flight_bench.leg_crosstrack_m(new_vehicle()) < 2.0


def test_controller_step_costs_less_than_the_required_fifty_microseconds():
    # CPU time, so a loaded machine does not fail it; measured ~5 us, the bar is issue 2's
    assert flight_bench.controller_step_us(new_vehicle(), batch=500, repeats=3) < 50.0


@pytest.mark.parametrize("physics_hz", [120.0, 60.0])  # 60 Hz: the FDM sub-steps near the ground
def test_takes_off_to_ten_metres_and_lands_gently(physics_hz):
    vehicle = SimVehicle(BENCH_FRAME, (0.0, 0.0, 0.0), 0.0, 0.0, physics_hz=physics_hz, control_hz=60.0)
    states = fly(vehicle, hold((0.0, 0.0, -10.0)), 10.0)
    assert not states[-1].on_ground
    assert abs(states[-1].position_ned_m[2] + 10.0) < 0.3
    assert abs(states[-1].height_above_ground_m - (10.0 - 0.1524)) < 0.3

    descend = Setpoint(position_ned_m=(0.0, 0.0, math.nan), velocity_ned_m_s=(0.0, 0.0, LAND_SPEED_M_S))
    states = fly(vehicle, lambda _t: descend, 20.0)
    touchdown = next(i for i, state in enumerate(states) if state.on_ground)
    assert states[touchdown - 1].velocity_ned_m_s[2] < 1.0
    assert states[touchdown].velocity_ned_m_s[2] < 1.0
    assert math.hypot(*states[touchdown].position_ned_m[:2]) < 0.5

    states = fly(vehicle, lambda _t: IDLE, 2.0)
    assert all(state.on_ground for state in states[len(states) // 2 :])
    assert abs(states[-1].velocity_ned_m_s[2]) < 0.05 and abs(states[-1].height_above_ground_m) < 0.02
    assert vehicle.motor_commands == (0.0, 0.0, 0.0, 0.0)


def test_tilt_and_speed_limits_hold_in_flight():
    params = ControlParams(max_tilt_rad=math.radians(15.0), max_speed_xy_m_s=6.0, max_accel_xy_m_s2=9.0)
    vehicle = SimVehicle(BENCH_FRAME, (0.0, 0.0, 0.0), 0.0, 0.0, control_params=params)
    fly(vehicle, hold((0.0, 0.0, -15.0)), 8.0)
    far = Setpoint(position_ned_m=(800.0, -600.0, -15.0), yaw_rad=0.0)
    states = fly(vehicle, lambda _t: far, 25.0)
    tilts = [math.acos(math.cos(s.attitude_rpy_rad[0]) * math.cos(s.attitude_rpy_rad[1])) for s in states]
    speeds = [math.hypot(*s.velocity_ned_m_s[:2]) for s in states]
    assert max(tilts) < math.radians(15.0 + 1.0)
    assert max(tilts) > math.radians(12.0)  # the limit is what held it, not a tame setpoint
    assert max(speeds) < 6.0 * 1.05 and speeds[-1] > 5.5


def test_climb_and_descent_rates_are_limited():
    vehicle = new_vehicle()
    climb = fly(vehicle, hold((0.0, 0.0, -200.0)), 20.0)
    assert min(s.velocity_ned_m_s[2] for s in climb) > -3.0 * 1.1
    descend = fly(vehicle, hold((0.0, 0.0, 0.0)), 10.0)
    assert max(s.velocity_ned_m_s[2] for s in descend) < 1.5 * 1.1


@pytest.mark.parametrize("physics_hz", [120.0, 60.0])
def test_rests_on_raised_ground_and_feels_it_rise(physics_hz):
    ground_m = 50.0
    vehicle = SimVehicle(
        BENCH_FRAME, (30.0, 30.0, 0.0), 0.0, ground_m, physics_hz=physics_hz, control_hz=60.0
    )
    states = fly(vehicle, lambda _t: IDLE, 3.0, ground_height_m=ground_m)
    assert all(state.on_ground for state in states)
    assert abs(states[-1].position_ned_m[2] + ground_m + 0.1524) < 0.02
    assert max(abs(state.velocity_ned_m_s[2]) for state in states) < 0.05

    fly(vehicle, hold((30.0, 30.0, -ground_m - 10.0)), 8.0, ground_height_m=ground_m)
    risen = fly(vehicle, hold((30.0, 30.0, -ground_m - 10.0)), 1.0, ground_height_m=ground_m + 6.0)
    assert abs(risen[-1].height_above_ground_m - (4.0 - 0.1524)) < 0.3


@pytest.mark.parametrize("drop_m", [0.3, 0.9])
def test_a_vehicle_dropped_with_idle_motors_comes_to_rest(drop_m):
    """At 120 Hz of gear integration the drop from 0.3 m bounced it 54 m up and the one from 0.9 m
    diverged; sub-stepped at CONTACT_HZ it lands and rests."""
    vehicle = SimVehicle(BENCH_FRAME, (0.0, 0.0, -drop_m), 0.0, 0.0)
    states = fly(vehicle, lambda _t: IDLE, 4.0)
    assert max(-state.position_ned_m[2] for state in states) <= drop_m + GEAR_HEIGHT_M + 0.01
    assert states[-1].on_ground and abs(states[-1].position_ned_m[2] + GEAR_HEIGHT_M) < 0.02


def test_a_ledge_under_the_gear_lifts_the_vehicle_no_faster_than_the_ground_may_rise():
    """A vehicle at rest whose cell's ground rises 1 m at once (it skimmed into a higher cell): put
    under the gear in one step, the ground threw it 65 m up at 54 m/s."""
    vehicle = SimVehicle(BENCH_FRAME, (0.0, 0.0, 0.0), 0.0, 0.0)
    fly(vehicle, lambda _t: IDLE, 1.0)
    states = fly(vehicle, lambda _t: IDLE, 2.0, ground_height_m=1.0)
    assert max(math.hypot(*state.velocity_ned_m_s) for state in states) <= GROUND_RISE_M_S * 1.1
    assert abs(states[-1].position_ned_m[2] + 1.0 + GEAR_HEIGHT_M) < 0.02


def test_a_diverged_state_ends_the_vehicle_with_an_error_not_a_wild_state():
    state = SimVehicle(BENCH_FRAME, (0.0, 0.0, 0.0), 0.0, 0.0).state
    assert _sane(state) is state
    with pytest.raises(VehicleError, match="diverged: state not finite"):
        _sane(replace(state, position_ned_m=(math.nan, 0.0, 0.0)))
    for wild in ((math.inf, 0.0, 0.0), (0.0, -math.inf, math.inf)):  # infinities, also ones that cancel
        with pytest.raises(VehicleError, match="diverged: state not finite"):
            _sane(replace(state, angular_rate_frd_rad_s=wild))
    with pytest.raises(VehicleError, match="diverged: 1764 m/s"):
        _sane(replace(state, velocity_ned_m_s=(0.0, 0.0, -1764.0)))


def test_battery_drains_faster_when_climbing_than_hovering():
    vehicle = new_vehicle()
    target = flight_bench.climb_to_hover(vehicle, alt_m=10.0, settle_s=10.0)
    before = vehicle.battery.consumed_mah
    fly(vehicle, hold(target), 5.0)
    hover_mah = vehicle.battery.consumed_mah - before
    before = vehicle.battery.consumed_mah
    fly(vehicle, hold((target[0], target[1], target[2] - 100.0)), 5.0)
    climb_mah = vehicle.battery.consumed_mah - before
    assert climb_mah > hover_mah * 1.05 > 0.0
    assert vehicle.battery.remaining < 1.0


def test_control_rate_must_divide_the_physics_rate():
    with pytest.raises(ValueError, match="must divide"):
        SimVehicle(BENCH_FRAME, (0.0, 0.0, 0.0), 0.0, 0.0, physics_hz=120.0, control_hz=50.0)


def test_two_runs_of_the_same_setpoints_give_identical_states():
    def run():
        vehicle = new_vehicle((10.0, 20.0, 0.0))
        fly(vehicle, hold((10.0, 20.0, -8.0), yaw_rad=0.5), 6.0)
        return fly(vehicle, flight_bench.leg((10.0, 20.0, -8.0), 1.0, 40.0, 8.0), 6.0), vehicle.battery

    assert run() == run()


def test_freeze_stops_the_vehicle_where_it_is():
    vehicle = new_vehicle()
    fly(vehicle, hold((0.0, 0.0, -5.0)), 5.0)
    vehicle.freeze()
    frozen = vehicle.state
    states = fly(vehicle, hold((0.0, 0.0, -50.0)), 1.0)
    assert vehicle.frozen and all(state is frozen for state in states)
    assert vehicle.motor_commands == (0.0, 0.0, 0.0, 0.0)


def test_throttle_positions_with_the_fcs_off_fly_like_the_f450_esc_inputs():
    """The vehicle's shortcut (FCS off, throttle positions written) is the model's ESC path.

    The FCS hands a command on one step later, so the direct path leads by one step.
    """
    commands = (0.45, 0.40, 0.43, 0.41)

    def attitude_trajectory(use_esc_inputs):
        fdm = _load_quiet(props.AIRCRAFT_F450)
        fdm[props.IC_H_AGL_FT] = 300.0
        fdm.run_ic()
        if use_esc_inputs:
            names = props.ESC_COMMANDS
        else:
            fdm[props.FCS_ENABLED] = 0.0
            names = props.THROTTLE_POS_NORM
        for name, esc in zip(names, commands, strict=True):
            fdm[name] = esc
        states = []
        for _ in range(61):
            fdm.run()
            states.append((fdm[props.ROLL_RAD], fdm[props.PITCH_RAD], fdm[props.R_RAD_S]))
        return states

    via_fcs, direct = attitude_trajectory(True), attitude_trajectory(False)
    assert abs(via_fcs[-1][0]) > 0.1 and abs(via_fcs[-1][2]) > 0.01  # the uneven commands roll and yaw it
    for a, b in zip(via_fcs[1:], direct[:-1], strict=True):
        assert all(math.isclose(x, y, rel_tol=1e-2, abs_tol=1e-9) for x, y in zip(a, b, strict=True))


def test_abrupt_setpoints_keep_the_vehicle_within_its_tilt_limit():
    """Far jumps in position and heading, with and without velocity, some asking for a descent."""
    rng = random.Random(1)
    vehicle = new_vehicle()
    flight_bench.climb_to_hover(vehicle, alt_m=30.0, settle_s=8.0)
    limit_rad = vehicle.control_params.max_tilt_rad
    worst_rad = 0.0
    for index in range(20):
        target = (rng.uniform(-200, 200), rng.uniform(-200, 200), -rng.uniform(5, 80))
        velocity = (
            (rng.uniform(-12, 12), rng.uniform(-12, 12), rng.uniform(-3, 2)) if index % 3 == 0 else None
        )
        setpoint = Setpoint(
            position_ned_m=target, velocity_ned_m_s=velocity, yaw_rad=rng.uniform(-math.pi, math.pi)
        )
        for state in fly(vehicle, lambda _t, sp=setpoint: sp, 6.0):
            roll, pitch, _ = state.attitude_rpy_rad
            worst_rad = max(worst_rad, math.acos(math.cos(roll) * math.cos(pitch)))
            assert not state.on_ground
    assert limit_rad * 0.8 < worst_rad < limit_rad + math.radians(2.0)
