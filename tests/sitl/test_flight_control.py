"""The cascade's pure pieces: mixer signs and saturation, attitude from thrust, limits, idle."""

import math

from hypothesis import given
from hypothesis import strategies as st

from sitl import control
from sitl.control import ControlParams
from sitl.state import IDLE, Setpoint, VehicleState

PARAMS = ControlParams()
HOVERING = VehicleState(
    time_s=0.0,
    position_ned_m=(0.0, 0.0, -10.0),
    velocity_ned_m_s=(0.0, 0.0, 0.0),
    attitude_rpy_rad=(0.0, 0.0, 0.0),
    angular_rate_frd_rad_s=(0.0, 0.0, 0.0),
    on_ground=False,
    height_above_ground_m=10.0,
)
FR, AL, FL, AR = range(4)


def test_positive_roll_torque_raises_the_left_motors():
    motors = control.mix(0.4, (0.05, 0.0, 0.0))
    assert motors[AL] > 0.4 and motors[FL] > 0.4
    assert motors[FR] < 0.4 and motors[AR] < 0.4


def test_positive_pitch_torque_raises_the_front_motors():
    motors = control.mix(0.4, (0.0, 0.05, 0.0))
    assert motors[FR] > 0.4 and motors[FL] > 0.4
    assert motors[AL] < 0.4 and motors[AR] < 0.4


def test_positive_yaw_torque_raises_the_clockwise_pair():
    motors = control.mix(0.4, (0.0, 0.0, 0.05))
    assert motors[FR] > 0.4 and motors[AL] > 0.4
    assert motors[FL] < 0.4 and motors[AR] < 0.4


@given(
    st.floats(-1.0, 2.0),
    st.floats(-3.0, 3.0),
    st.floats(-3.0, 3.0),
    st.floats(-3.0, 3.0),
)
def test_mixer_output_stays_in_the_esc_range_and_keeps_roll_pitch_direction(collective, roll, pitch, yaw):
    motors = control.mix(collective, (roll, pitch, yaw))
    assert all(0.0 <= m <= 1.0 for m in motors)
    # the roll and pitch torques the motors give point the way that was asked (never reversed)
    roll_out = (motors[AL] + motors[FL]) - (motors[FR] + motors[AR])
    pitch_out = (motors[FR] + motors[FL]) - (motors[AL] + motors[AR])
    assert roll_out * roll >= -1e-9 and pitch_out * pitch >= -1e-9


def test_force_straight_up_at_the_setpoint_heading_asks_no_rates_and_hover_esc():
    up = (0.0, 0.0, -control.GRAVITY_M_S2)
    assert control.rate_setpoint(PARAMS, (0.0, 0.0, 0.7), up, 0.7) == (0.0, 0.0, 0.0)
    assert math.isclose(control.collective_esc(PARAMS, up), PARAMS.hover_esc)


def test_forward_force_pitches_nose_down_and_sideways_force_rolls():
    g = control.GRAVITY_M_S2
    north = (0.2 * g, 0.0, -g)
    tilt = math.atan(0.2)
    p, q, r = control.rate_setpoint(PARAMS, (0.0, 0.0, 0.0), north, 0.0)  # facing north
    assert math.isclose(q, -PARAMS.att_p_rp * tilt) and abs(p) < 1e-12 and r == 0.0
    p, q, r = control.rate_setpoint(PARAMS, (0.0, 0.0, math.pi / 2), north, math.pi / 2)  # facing east
    assert math.isclose(p, -PARAMS.att_p_rp * tilt) and abs(q) < 1e-12


def test_tilted_as_asked_leaves_only_the_heading_error():
    g = control.GRAVITY_M_S2
    pitched = (0.0, -math.atan(0.2), 0.0)
    p, q, r = control.rate_setpoint(PARAMS, pitched, (0.2 * g, 0.0, -g), 0.5)
    assert abs(p) < 1e-12 and abs(q) < 1e-12
    assert math.isclose(r, min(PARAMS.att_p_yaw * 0.5, PARAMS.max_rate_yaw_rad_s))


def test_velocity_setpoint_respects_speed_and_climb_limits():
    far = Setpoint(position_ned_m=(5000.0, 5000.0, -5000.0))
    vn, ve, vd = control.velocity_setpoint(PARAMS, (0.0, 0.0, 0.0), far)
    assert math.isclose(math.hypot(vn, ve), PARAMS.max_speed_xy_m_s)
    assert vd == -PARAMS.max_climb_m_s
    deep = Setpoint(position_ned_m=(math.nan, math.nan, 5000.0), velocity_ned_m_s=(3.0, 0.0, 0.0))
    vn, ve, vd = control.velocity_setpoint(PARAMS, (0.0, 0.0, 0.0), deep)
    assert (vn, ve, vd) == (3.0, 0.0, PARAMS.max_descent_m_s)


def test_thrust_vector_respects_the_tilt_limit():
    fast = (30.0, -30.0, 0.0)
    force, _ = control.thrust_vector(PARAMS, (0.0, 0.0, 0.0), HOVERING, fast, 0.01)
    tilt = math.atan2(math.hypot(force[0], force[1]), -force[2])
    assert tilt <= PARAMS.max_tilt_rad + 1e-12


def test_integrators_stop_growing_while_saturated():
    fast = (30.0, 0.0, 0.0)
    _, vel_int = control.thrust_vector(PARAMS, (0.0, 0.0, 0.0), HOVERING, fast, 0.01)
    assert vel_int[0] == 0.0


def test_idle_stops_the_motors_and_clears_the_integrators():
    dirty = control.ControllerState((1.0, 1.0, 1.0), (0.01, 0.01, 0.01), (0.0, 0.0, 0.0))
    motors, ctrl = control.step(PARAMS, dirty, HOVERING, IDLE, 0.01)
    assert motors == control.MOTORS_OFF and ctrl == control.INITIAL_STATE


def test_hover_at_the_setpoint_commands_hover_esc_on_all_motors():
    setpoint = Setpoint(position_ned_m=(0.0, 0.0, -10.0), yaw_rad=0.0)
    motors, _ = control.step(PARAMS, control.INITIAL_STATE, HOVERING, setpoint, 0.01)
    assert all(math.isclose(m, PARAMS.hover_esc) for m in motors)


def test_nan_velocity_and_yaw_mean_none():
    nan = math.nan
    setpoint = Setpoint(position_ned_m=(5.0, nan, -12.0), velocity_ned_m_s=(nan, nan, nan), yaw_rad=nan)
    motors, ctrl = control.step(PARAMS, control.INITIAL_STATE, HOVERING, setpoint, 0.01)
    assert all(0.0 <= m <= 1.0 for m in motors)
    assert all(math.isfinite(x) for x in ctrl.vel_int_ned_m_s2 + ctrl.rate_int_esc)
    assert control.velocity_setpoint(PARAMS, (0.0, 0.0, -10.0), setpoint) == (
        PARAMS.pos_p_xy * 5.0,
        0.0,
        -PARAMS.pos_p_z * 2.0,
    )


finite = st.floats(-1e4, 1e4)
angle = st.floats(-math.pi, math.pi)
vec = st.tuples(finite, finite, finite)


@given(
    position=vec,
    velocity=st.tuples(st.floats(-30, 30), st.floats(-30, 30), st.floats(-30, 30)),
    attitude=st.tuples(st.floats(-1.4, 1.4), st.floats(-1.4, 1.4), angle),
    rates=st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(-10, 10)),
    target=vec,
    feed_forward=st.none() | vec,
    yaw=st.none() | angle,
    on_ground=st.booleans(),
)
def test_any_state_and_setpoint_give_finite_commands_within_limits(
    position, velocity, attitude, rates, target, feed_forward, yaw, on_ground
):
    vehicle = VehicleState(0.0, position, velocity, attitude, rates, on_ground, 1.0)
    setpoint = Setpoint(position_ned_m=target, velocity_ned_m_s=feed_forward, yaw_rad=yaw)
    vel_sp = control.velocity_setpoint(PARAMS, position, setpoint)
    assert math.hypot(vel_sp[0], vel_sp[1]) <= PARAMS.max_speed_xy_m_s * (1 + 1e-9)
    assert -PARAMS.max_climb_m_s <= vel_sp[2] <= PARAMS.max_descent_m_s
    motors, ctrl = control.step(PARAMS, control.INITIAL_STATE, vehicle, setpoint, 1 / 60)
    assert all(0.0 <= m <= 1.0 for m in motors)
    assert all(abs(x) <= PARAMS.vel_int_max_z_m_s2 for x in ctrl.vel_int_ned_m_s2)
    assert all(abs(x) <= PARAMS.rate_int_max for x in ctrl.rate_int_esc)
