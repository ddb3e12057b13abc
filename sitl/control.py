"""The multicopter cascade, PX4-style, as pure functions on floats and tuples.

position P -> velocity PI (an acceleration setpoint, anti-windup) -> thrust vector with tilt and
thrust limits -> attitude P, tilt first (the error between the body z axis and the thrust
direction, the heading error apart) -> body-rate PID -> mixer with desaturation -> four ESC
commands in [0, 1], in the F450's engine order (front right, aft left, front left, aft right).

Decision: plain Python float math. One step runs about a hundred scalar operations; numpy
costs about a microsecond per call on 3-vectors, so a numpy version is several times slower
than this one, and numba would add a compile step at start-up and a second code path to keep
equal. The controller state (integrators, the last body rate for the D term) lives in a
small frozen dataclass passed in and returned, so a step has no hidden state and two runs
with the same inputs give the same commands.

The collective thrust is mapped to ESC with ``esc = hover_esc * sqrt(thrust / weight)``:
the F450's propellers give roughly thrust ~ ESC^1.8 at low advance ratio, so the square root
makes the vertical loop close to linear; the vertical integrator trims what is left (climb
speed lowers the propellers' thrust, so the trim is not constant). Torques are in ESC units,
scaled by ``hover_esc / collective`` (a step of ESC gives torque in proportion to the
collective, so the rate loop keeps its hover-tuned authority at any thrust), and add to
each motor's collective through the mixer signs below.

Motor layout (body FRD, arms at 0.1651 m on each axis, ``aircraft/F450/Propulsion.xml``):

    front left (2, CCW)   front right (0, CW)
    aft left   (1, CW)    aft right   (3, CCW)

Raising the left pair rolls right (positive roll), raising the front pair pitches nose-up
(positive pitch), raising front right and aft left yaws clockwise seen from above (positive
yaw rate; checked by spinning them up in JSBSim).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.state import Setpoint, Vec3, VehicleState

GRAVITY_M_S2 = 9.80665

MotorCommands = tuple[float, float, float, float]
MOTORS_OFF: MotorCommands = (0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ControlParams:
    """Gains and limits of the cascade (PX4 parameter names in the comments where one exists)."""

    # limits
    max_speed_xy_m_s: float = 12.0  # MPC_XY_VEL_MAX
    max_climb_m_s: float = 3.0  # MPC_Z_VEL_MAX_UP
    max_descent_m_s: float = 1.5  # MPC_Z_VEL_MAX_DN
    max_tilt_rad: float = math.radians(35.0)  # MPC_TILTMAX_AIR
    max_accel_xy_m_s2: float = 5.0  # MPC_ACC_HOR_MAX
    max_rate_rp_rad_s: float = math.radians(220.0)  # MC_ROLLRATE_MAX, MC_PITCHRATE_MAX
    max_rate_yaw_rad_s: float = math.radians(90.0)  # MC_YAWRATE_MAX
    # position P [1/s]
    pos_p_xy: float = 0.95  # MPC_XY_P
    pos_p_z: float = 1.0  # MPC_Z_P
    # velocity PI [m/s^2 per m/s, m/s^2 per m]
    vel_p_xy: float = 1.8  # MPC_XY_VEL_P_ACC
    vel_i_xy: float = 0.4  # MPC_XY_VEL_I_ACC
    vel_p_z: float = 4.0  # MPC_Z_VEL_P_ACC
    vel_i_z: float = 2.0  # MPC_Z_VEL_I_ACC
    vel_int_max_xy_m_s2: float = 3.0
    vel_int_max_z_m_s2: float = 6.0
    # thrust: ESC that holds the weight at rest, and the collective range
    hover_esc: float = 0.41  # MPC_THR_HOVER
    min_thrust_ratio: float = 0.15  # MPC_THR_MIN, as a fraction of the weight
    max_thrust_ratio: float = 2.2  # of the weight, below what ESC 1.0 gives
    min_authority_esc: float = 0.15  # below this collective the torque scaling stops growing
    # attitude P [rad/s per rad]
    att_p_rp: float = 5.0  # MC_ROLL_P, MC_PITCH_P
    att_p_yaw: float = 2.8  # MC_YAW_P
    # body-rate PID [ESC per rad/s, ESC per rad, ESC per rad/s^2]
    rate_p_rp: float = 0.05
    rate_i_rp: float = 0.05
    rate_d_rp: float = 0.0015
    rate_p_yaw: float = 0.1
    rate_i_yaw: float = 0.05
    rate_int_max: float = 0.05


@dataclass(frozen=True)
class ControllerState:
    """What the cascade carries between steps: integrators and the last measured body rate."""

    vel_int_ned_m_s2: Vec3 = (0.0, 0.0, 0.0)
    rate_int_esc: Vec3 = (0.0, 0.0, 0.0)
    last_rate_frd_rad_s: Vec3 | None = None


INITIAL_STATE = ControllerState()


def step(
    params: ControlParams, ctrl: ControllerState, vehicle: VehicleState, setpoint: Setpoint, dt_s: float
) -> tuple[MotorCommands, ControllerState]:
    """One control step of ``dt_s`` seconds: ESC commands (FR, AL, FL, AR) and the new state.

    An idle setpoint stops the motors and clears the integrators. While the vehicle rests on
    the ground the horizontal and rate integrators hold still (friction would wind them up).
    """
    if setpoint.idle:
        return MOTORS_OFF, INITIAL_STATE
    vel_sp = velocity_setpoint(params, vehicle.position_ned_m, setpoint)
    force, vel_int = thrust_vector(params, ctrl.vel_int_ned_m_s2, vehicle, vel_sp, dt_s)
    attitude = vehicle.attitude_rpy_rad
    yaw_sp = setpoint.yaw_rad
    if yaw_sp is None or yaw_sp != yaw_sp:  # none or NaN: no heading to hold
        yaw_sp = attitude[2]
    rate_sp = rate_setpoint(params, attitude, force, yaw_sp)
    torques, rate_int = rate_control(params, ctrl, vehicle, rate_sp, dt_s)
    collective = collective_esc(params, force)
    # thrust ~ ESC^2: one ESC step gives torque in proportion to the collective, so scale the
    # rate loop's output back to its hover-tuned authority (PX4's thrust-model factor)
    authority = params.hover_esc / max(collective, params.min_authority_esc)
    motors = mix(collective, (torques[0] * authority, torques[1] * authority, torques[2] * authority))
    return motors, ControllerState(vel_int, rate_int, vehicle.angular_rate_frd_rad_s)


def velocity_setpoint(params: ControlParams, position_ned_m: Vec3, setpoint: Setpoint) -> Vec3:
    """Position P plus velocity feed-forward, limited in speed [m/s, NED].

    An axis whose position is NaN (or a setpoint with no position) takes the setpoint's
    velocity on that axis: the velocity is then the command. A velocity that is absent or
    NaN on an axis counts as 0 there (no feed-forward; stop, if no position either).
    """
    pos = setpoint.position_ned_m
    vn, ve, vd = setpoint.velocity_ned_m_s or (0.0, 0.0, 0.0)
    if vn != vn:
        vn = 0.0
    if ve != ve:
        ve = 0.0
    if vd != vd:
        vd = 0.0
    if pos is not None:
        if pos[0] == pos[0]:  # not NaN
            vn += params.pos_p_xy * (pos[0] - position_ned_m[0])
        if pos[1] == pos[1]:
            ve += params.pos_p_xy * (pos[1] - position_ned_m[1])
        if pos[2] == pos[2]:
            vd += params.pos_p_z * (pos[2] - position_ned_m[2])
    speed_xy = math.hypot(vn, ve)
    if speed_xy > params.max_speed_xy_m_s:
        scale = params.max_speed_xy_m_s / speed_xy
        vn *= scale
        ve *= scale
    return vn, ve, _clamp(vd, -params.max_climb_m_s, params.max_descent_m_s)


def thrust_vector(
    params: ControlParams, vel_int: Vec3, vehicle: VehicleState, vel_sp: Vec3, dt_s: float
) -> tuple[Vec3, Vec3]:
    """Velocity PI -> the specific force the rotors must give [m/s^2, NED], and the new integrator.

    The force is the acceleration setpoint minus gravity, limited vertically to the thrust
    range, then horizontally to the tilt limit and to what thrust is left. An integrator
    axis only integrates while its output is not limited (conditional-integration
    anti-windup), and is clamped.
    """
    vel = vehicle.velocity_ned_m_s
    en = vel_sp[0] - vel[0]
    ee = vel_sp[1] - vel[1]
    ed = vel_sp[2] - vel[2]
    in_, ie, id_ = vel_int
    an = params.vel_p_xy * en + in_
    ae = params.vel_p_xy * ee + ie
    fd = params.vel_p_z * ed + id_ - GRAVITY_M_S2

    f_min = params.min_thrust_ratio * GRAVITY_M_S2
    f_max = params.max_thrust_ratio * GRAVITY_M_S2
    z_limited = False
    if fd > -f_min:
        fd = -f_min
        z_limited = ed > 0.0
    elif fd < -f_max:
        fd = -f_max
        z_limited = ed < 0.0

    a_xy = math.hypot(an, ae)
    a_xy_max = min(
        -fd * math.tan(params.max_tilt_rad),
        math.sqrt(max(f_max * f_max - fd * fd, 0.0)),
        params.max_accel_xy_m_s2,
    )
    xy_limited = a_xy > a_xy_max
    if xy_limited:
        scale = a_xy_max / a_xy
        an *= scale
        ae *= scale

    if not z_limited:
        limit = params.vel_int_max_z_m_s2
        id_ = _clamp(id_ + params.vel_i_z * ed * dt_s, -limit, limit)
    if not (xy_limited or vehicle.on_ground):
        limit = params.vel_int_max_xy_m_s2
        in_ = _clamp(in_ + params.vel_i_xy * en * dt_s, -limit, limit)
        ie = _clamp(ie + params.vel_i_xy * ee * dt_s, -limit, limit)
    return (an, ae, fd), (in_, ie, id_)


def collective_esc(params: ControlParams, force_ned: Vec3) -> float:
    """The ESC command all four motors share to give the specific force ``force_ned`` [m/s^2]."""
    fn, fe, fd = force_ned
    return params.hover_esc * math.sqrt(math.sqrt(fn * fn + fe * fe + fd * fd) / GRAVITY_M_S2)


def rate_setpoint(params: ControlParams, attitude_rpy_rad: Vec3, force_ned: Vec3, yaw_sp_rad: float) -> Vec3:
    """Attitude P -> body rates p, q, r [rad/s], tilt first (PX4's reduced attitude).

    The body z axis must point along minus the force. Its desired direction, expressed in
    body axes, gives the tilt error as a rotation about a horizontal body axis, turned into
    p and q; the heading error drives r alone, about the body z axis. The rejected
    alternative, P on Euler angle errors turned into body rates by the Euler kinematics,
    asks for roll and pitch rates that only cancel a yaw rate the weak yaw authority never
    delivers: a big heading change while tilted then overshot the 35° tilt limit by 9°.
    """
    roll, pitch, yaw = attitude_rpy_rad
    sr = math.sin(roll)
    cr = math.cos(roll)
    sp = math.sin(pitch)
    cp = math.cos(pitch)
    sy = math.sin(yaw)
    cy = math.cos(yaw)
    fn, fe, fd = force_ned
    inv_norm = -1.0 / math.sqrt(fn * fn + fe * fe + fd * fd)
    zn = fn * inv_norm
    ze = fe * inv_norm
    zd = fd * inv_norm
    # the desired body z axis in body coordinates (rows of the body-to-NED rotation, ZYX)
    bx = cy * cp * zn + sy * cp * ze - sp * zd
    by = (cy * sp * sr - sy * cr) * zn + (sy * sp * sr + cy * cr) * ze + cp * sr * zd
    bz = (cy * sp * cr + sy * sr) * zn + (sy * sp * cr - cy * sr) * ze + cp * cr * zd
    axis_norm = math.hypot(bx, by)
    limit = params.max_rate_rp_rad_s
    if axis_norm > 1e-12:
        gain = params.att_p_rp * math.atan2(axis_norm, bz) / axis_norm
        p = _clamp(-by * gain, -limit, limit)
        q = _clamp(bx * gain, -limit, limit)
    else:
        p = q = 0.0
    yaw_err = (yaw_sp_rad - yaw + math.pi) % (2.0 * math.pi) - math.pi
    yaw_limit = params.max_rate_yaw_rad_s
    r = _clamp(params.att_p_yaw * yaw_err, -yaw_limit, yaw_limit)
    return p, q, r


def rate_control(
    params: ControlParams, ctrl: ControllerState, vehicle: VehicleState, rate_sp: Vec3, dt_s: float
) -> tuple[Vec3, Vec3]:
    """Body-rate PID (D on the measured rate) -> roll, pitch, yaw torques [ESC units], new integrator."""
    rate = vehicle.angular_rate_frd_rad_s
    last = ctrl.last_rate_frd_rad_s or rate
    ep = rate_sp[0] - rate[0]
    eq = rate_sp[1] - rate[1]
    er = rate_sp[2] - rate[2]
    ip, iq, ir = ctrl.rate_int_esc
    if not vehicle.on_ground:
        limit = params.rate_int_max
        ip = _clamp(ip + params.rate_i_rp * ep * dt_s, -limit, limit)
        iq = _clamp(iq + params.rate_i_rp * eq * dt_s, -limit, limit)
        ir = _clamp(ir + params.rate_i_yaw * er * dt_s, -limit, limit)
    d_gain = params.rate_d_rp / dt_s
    tp = params.rate_p_rp * ep + ip - d_gain * (rate[0] - last[0])
    tq = params.rate_p_rp * eq + iq - d_gain * (rate[1] - last[1])
    tr = params.rate_p_yaw * er + ir
    return (tp, tq, tr), (ip, iq, ir)


def mix(collective_esc: float, torques: Vec3) -> MotorCommands:
    """Collective + (roll, pitch, yaw) torques -> four ESC commands in [0, 1] (FR, AL, FL, AR).

    Roll and pitch move the diagonal pairs: front right and aft left by ``±(pitch - roll)``,
    front left and aft right by ``±(pitch + roll)``; yaw raises the clockwise pair (FR, AL)
    and lowers the other. Desaturation in PX4's order of priority: roll and pitch are scaled
    down only if their spread alone exceeds the ESC range, the collective then moves to make
    room for them, and yaw gets whatever room is left.
    """
    tp, tq, tr = torques
    diag_a = tq - tp  # front right +, aft left -
    diag_b = tq + tp  # front left +, aft right -
    half_spread = max(abs(diag_a), abs(diag_b))
    if half_spread > 0.5:
        scale = 0.5 / half_spread
        diag_a *= scale
        diag_b *= scale
        half_spread = 0.5
    thrust = _clamp(collective_esc, half_spread, 1.0 - half_spread)
    room_a_up = 1.0 - thrust - abs(diag_a)
    room_a_down = thrust - abs(diag_a)
    room_b_up = 1.0 - thrust - abs(diag_b)
    room_b_down = thrust - abs(diag_b)
    yaw = _clamp(tr, -min(room_a_down, room_b_up), min(room_a_up, room_b_down))
    return (
        _clamp(thrust + diag_a + yaw, 0.0, 1.0),
        _clamp(thrust - diag_a + yaw, 0.0, 1.0),
        _clamp(thrust + diag_b - yaw, 0.0, 1.0),
        _clamp(thrust - diag_b - yaw, 0.0, 1.0),
    )


def _clamp(value: float, low: float, high: float) -> float:
    """``value`` limited to [low, high] (NaN stays NaN); five times cheaper than ``min(max())``."""
    return low if value < low else high if value > high else value
