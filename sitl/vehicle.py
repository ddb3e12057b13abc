"""One simulated quadrotor: the JSBSim F450 flown by the cascade of ``sitl.control``.

``SimVehicle`` owns one ``FGFDMExec``. Every physics step it feeds JSBSim the ground height
under the vehicle (so gear contact happens on the world's terrain, not on a sea-level plane),
runs the controller at the control rate, writes the four ESC commands, runs the FDM one step
and reads back the state in the world NED frame.

Decisions:
- Property I/O goes through ``FGPropertyNode`` handles looked up once (about 0.06 µs a read,
  against 0.3 µs for ``get_property_value`` with a path string, which parses the path on
  every call). Only the properties the state needs are read.
- Lat/lon are turned into metres with the linear ``GeoFrame`` scale factors taken once, in
  plain float math: numpy scalars would cost more than the physics step.
- JSBSim prints its banner, a config-version warning and "Failed to tie property" lines for
  the F450's sensor systems through its logger, by default to stdout. A logger bridge sends
  them to Python ``logging`` instead (load-time records at DEBUG). JSBSim's logger is per
  thread: it is installed in the thread that builds the vehicle, which must be the thread
  that steps it. The rejected alternative, pointing file descriptor 1 at /dev/null while
  loading, misses JSBSim's Python-level default logger and silences the whole process.
- The ESC commands go straight to the engines' throttle positions with JSBSim's FCS model
  switched off. The F450's FCS only passes its ``fcs/cmd*_ext_nd`` inputs through, clipped
  to [0, 1] (its own loops are disengaged), but it costs about half of a JSBSim step, mostly
  for the model's IMU, barometer and GPS systems that nothing reads. The mixer clips to
  [0, 1] itself; a test checks both paths fly the same.
- Every state is integrated with rectangular Euler. JSBSim's default Adams-Bashforth
  schemes for translation make the F450's stiff landing-gear springs chatter at 120 Hz (the
  resting vehicle hops by millimetres at up to 0.36 m/s and loses weight-on-wheels every few
  steps); Euler rests still, and hover and tracking figures are unchanged.
- In the air the F450 flies as well at a 60 Hz physics rate as at 120 Hz, but its gear
  springs need at least 90 Hz to rest (at 80 Hz the resting vehicle is thrown off the ground),
  and 480 Hz to take an impact: at 120 Hz, dropped with its motors idle from 0.3 m (2.4 m/s, a
  touchdown the collision rule lets pass), it bounced and was thrown 54 m up, and from 0.9 m
  the integration diverged; at 480 Hz both come to rest. Below ``CONTACT_HEIGHT_M`` the FDM
  therefore sub-steps to ``CONTACT_HZ``, so that ``physics_hz`` may be 60 (half the cost of
  every per-step task in the world process) with physical ground contact, and only a take-off
  or a landing pays the sub-steps. Euler integration is what makes changing JSBSim's step size
  harmless (no multi-step history).
- The world's heights are steps from cell to cell: the ground fed to JSBSim rises at most at
  ``GROUND_RISE_M_S`` (it falls at once), and a state that is not finite or faster than
  ``MAX_SANE_SPEED_M_S`` raises ``VehicleError`` (the world process ends that vehicle's flight).
- The reported position is the centre of gravity; ``height_above_ground_m`` is that of the
  landing gear, so it reads 0 at rest.
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Iterator
from typing import ClassVar

import jsbsim

from maps.geo import GeoFrame
from sitl import control, energy
from sitl import jsbsim_props as props
from sitl.control import ControlParams, MotorCommands
from sitl.energy import BatteryParams, BatteryState
from sitl.state import Setpoint, Vec3, VehicleState

FT_PER_M = 1.0 / 0.3048
M_PER_FT = 0.3048
N_PER_LBF = 4.4482216152605
GEAR_HEIGHT_M = 0.1524  # the F450's contact points below its centre of gravity (Gear.xml)
RESTING_COMPRESSION_M = 0.0015  # its three 3000 N/m gear springs under 1.4 kg
DEFAULT_PHYSICS_HZ = 120.0
DEFAULT_CONTROL_HZ = 60.0
CONTACT_HZ = 480.0  # the gear springs need this integration rate to take an impact (above)
CONTACT_HEIGHT_M = 1.0  # below this height the FDM sub-steps to CONTACT_HZ
BATTERY_HZ = 10.0  # the pack changes slowly; draining it every control step would cost 2 µs a step
GROUND_RISE_M_S = 2.0
"""How fast the ground fed to JSBSim may rise under the vehicle: the world's heights are steps from
cell to cell, and a step of 1 m put under the gear at once (a vehicle skimming the ground into a
higher cell, inside the collision rule's 0.5 m margin) had the stiff gear springs, integrated at
120 Hz, throw the vehicle 65 m up at 54 m/s, and its next GLOBAL_POSITION_INT overflowed the int16
velocity field and ended the SITL. Ramped at this rate, the gear meets the step below the 3 m/s a
touchdown takes. A falling ground is fed at once (nothing pushes back). The collision rule still
judges the true heights."""
MAX_SANE_SPEED_M_S = 150.0
"""A quadrotor's state faster than this (or not finite) is a diverged integration, not a flight:
``step`` raises, and the world process ends that vehicle's flight instead of its own loop."""


class VehicleError(RuntimeError):
    """JSBSim refused to load or run the vehicle."""


class SimVehicle:
    """A JSBSim F450 at a world NED position, stepped one physics step at a time.

    ``start_ned_m`` gives north and east; the vehicle starts resting on the ground at
    ``ground_height_m`` (world height above the origin altitude [m]) unless the start's
    down component puts it higher. ``control_hz`` must divide ``physics_hz``: the
    controller runs every ``physics_hz / control_hz`` physics steps and the ESC commands
    hold in between. ``physics_hz`` may be as low as 60 (see the module docstring).
    """

    def __init__(
        self,
        frame: GeoFrame,
        start_ned_m: Vec3,
        yaw_rad: float,
        ground_height_m: float,
        physics_hz: float = DEFAULT_PHYSICS_HZ,
        control_hz: float = DEFAULT_CONTROL_HZ,
        control_params: ControlParams | None = None,
        battery_params: BatteryParams | None = None,
    ) -> None:
        ratio = physics_hz / control_hz
        if ratio < 1.0 or abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"control_hz {control_hz} must divide physics_hz {physics_hz}")
        self.physics_dt_s = 1.0 / physics_hz
        self.control_dt_s = 1.0 / control_hz
        self._control_every = round(ratio)
        self._battery_every = max(round(control_hz / BATTERY_HZ), 1)
        self.control_params = control_params or ControlParams()
        self.battery_params = battery_params or BatteryParams()
        self._frame = frame
        self._m_per_deg_lat = frame.metres_per_deg_lat
        self._m_per_deg_lon = frame.metres_per_deg_lon

        self._contact_substeps = math.ceil(CONTACT_HZ * self.physics_dt_s - 1e-9)
        self._substeps = 1
        self._fdm = _load_quiet(props.AIRCRAFT_F450)
        self._fdm.set_dt(self.physics_dt_s)
        for integrator in (
            props.INTEGRATOR_ROTATIONAL_RATE,
            props.INTEGRATOR_TRANSLATIONAL_RATE,
            props.INTEGRATOR_ROTATIONAL_POSITION,
            props.INTEGRATOR_TRANSLATIONAL_POSITION,
        ):
            self._fdm[integrator] = float(props.Integrator.RECT_EULER)
        self._fdm[props.FCS_ENABLED] = 0.0
        start_height_m = max(ground_height_m, -start_ned_m[2])
        lat_deg, lon_deg, _ = frame.geodetic_from_ned(start_ned_m[0], start_ned_m[1], 0.0)
        self._fdm[props.IC_LAT_GEOD_DEG] = lat_deg
        self._fdm[props.IC_LON_DEG] = lon_deg
        self._fdm[props.IC_TERRAIN_ELEVATION_FT] = (frame.alt0_m + ground_height_m) * FT_PER_M
        self._fdm[props.IC_H_AGL_FT] = (
            start_height_m - ground_height_m + GEAR_HEIGHT_M - RESTING_COMPRESSION_M
        ) * FT_PER_M
        self._fdm[props.IC_PSI_TRUE_DEG] = math.degrees(yaw_rad)
        if not self._fdm.run_ic():
            raise VehicleError(f"JSBSim run_ic failed for F450 at NED {start_ned_m}")

        node = self._fdm.get_property_manager().get_node
        self._terrain_node = node(props.TERRAIN_ELEVATION_ASL_FT)
        self._esc_setters = [node(name).set_double_value for name in props.THROTTLE_POS_NORM]
        self._thrust_getters = [node(name).get_double_value for name in props.ENGINE_THRUST_LBS]
        self._state_getters = [
            node(name).get_double_value
            for name in (
                props.LAT_GEOD_DEG,
                props.LON_DEG,
                props.ALT_ASL_M,
                props.V_NORTH_FPS,
                props.V_EAST_FPS,
                props.V_DOWN_FPS,
                props.ROLL_RAD,
                props.PITCH_RAD,
                props.YAW_RAD,
                props.P_RAD_S,
                props.Q_RAD_S,
                props.R_RAD_S,
                props.WEIGHT_ON_WHEELS,
            )
        ]
        self._steps = 0
        self._control_steps = 0
        self._energy_j = 0.0
        self._frozen = False
        self._fed_ground_m = ground_height_m  # what JSBSim's terrain is (GROUND_RISE_M_S)
        self._ctrl = control.INITIAL_STATE
        self._motors: MotorCommands = control.MOTORS_OFF
        self.battery: BatteryState = energy.full(self.battery_params)
        self.state: VehicleState = self._read_state(ground_height_m)

    @property
    def motor_commands(self) -> MotorCommands:
        """The ESC commands (FR, AL, FL, AR) in force since the last control step."""
        return self._motors

    @property
    def frozen(self) -> bool:
        """True after ``freeze()``: ``step`` returns the last state unchanged."""
        return self._frozen

    def step(self, setpoint: Setpoint, ground_height_m: float) -> VehicleState:
        """Advance one physics step under ``setpoint``; ``ground_height_m`` is the ground below now."""
        if self._frozen:
            return self.state
        if self._steps % self._control_every == 0:
            self._motors, self._ctrl = control.step(
                self.control_params, self._ctrl, self.state, setpoint, self.control_dt_s
            )
            for set_esc, esc in zip(self._esc_setters, self._motors, strict=True):
                set_esc(esc)
            self._drain_battery()
        self._fed_ground_m = min(ground_height_m, self._fed_ground_m + GROUND_RISE_M_S * self.physics_dt_s)
        self._terrain_node.set_double_value((self._frame.alt0_m + self._fed_ground_m) * FT_PER_M)
        substeps = self._contact_substeps if self.state.height_above_ground_m < CONTACT_HEIGHT_M else 1
        if substeps != self._substeps:
            self._fdm.set_dt(self.physics_dt_s / substeps)
            self._substeps = substeps
        for _ in range(substeps):
            if not self._fdm.run():
                raise VehicleError(f"JSBSim run failed at sim time {self.state.time_s:.3f} s")
        self._steps += 1
        self.state = _sane(self._read_state(ground_height_m))
        return self.state

    def _drain_battery(self) -> None:
        """Add this control step's energy; hand it to the pack every ``_battery_every`` steps."""
        thrusts_n = [get() * N_PER_LBF for get in self._thrust_getters]
        self._energy_j += energy.rotor_power_w(self.battery_params, thrusts_n) * self.control_dt_s
        self._control_steps += 1
        if self._control_steps % self._battery_every == 0:
            period_s = self._battery_every * self.control_dt_s
            power_w = self._energy_j / period_s
            self.battery = energy.drain(self.battery_params, self.battery, power_w, period_s)
            self._energy_j = 0.0

    def freeze(self) -> None:
        """Stop integrating (after a crash): the state stays as it is, the motors stop."""
        self._frozen = True
        self._motors = control.MOTORS_OFF

    def _read_state(self, ground_height_m: float) -> VehicleState:
        """JSBSim's state now, in world NED and SI; ``ground_height_m`` [m] gives the height above ground."""
        lat, lon, alt, vn, ve, vd, roll, pitch, yaw, p, q, r, wow = [get() for get in self._state_getters]
        frame = self._frame
        height_m = alt - frame.alt0_m
        if yaw > math.pi:
            yaw -= 2.0 * math.pi
        return VehicleState(
            time_s=self._steps * self.physics_dt_s,
            position_ned_m=(
                (lat - frame.lat0_deg) * self._m_per_deg_lat,
                (lon - frame.lon0_deg) * self._m_per_deg_lon,
                -height_m,
            ),
            velocity_ned_m_s=(vn * M_PER_FT, ve * M_PER_FT, vd * M_PER_FT),
            attitude_rpy_rad=(roll, pitch, yaw),
            angular_rate_frd_rad_s=(p, q, r),
            on_ground=wow > 0.5,
            height_above_ground_m=height_m - ground_height_m - GEAR_HEIGHT_M,
        )


def _sane(state: VehicleState) -> VehicleState:
    """``state``, or VehicleError when the integration diverged (``MAX_SANE_SPEED_M_S``)."""
    velocity = state.velocity_ned_m_s
    # one sum: it is finite only when every term is (a sum that overflows is a divergence too);
    # checked every physics step of every vehicle: 1.0 µs, the per-value test 2.1 µs
    total = sum(state.position_ned_m) + sum(velocity) + sum(state.attitude_rpy_rad)
    if not math.isfinite(total + sum(state.angular_rate_frd_rad_s)):
        raise VehicleError("diverged: state not finite")  # short: it becomes a STATUSTEXT
    speed_sq = velocity[0] * velocity[0] + velocity[1] * velocity[1] + velocity[2] * velocity[2]
    if speed_sq > MAX_SANE_SPEED_M_S * MAX_SANE_SPEED_M_S:
        raise VehicleError(f"diverged: {math.sqrt(speed_sq):.0f} m/s")
    return state


def _load_quiet(model: str) -> jsbsim.FGFDMExec:
    """An FGFDMExec with ``model`` loaded, its start-up chatter logged at DEBUG."""
    jsbsim.set_logger(_JSBSIM_LOG)
    with _JSBSIM_LOG.loading():
        fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
        fdm.set_debug_level(0)
        loaded = fdm.load_model(model)
    if not loaded:
        raise VehicleError(f"JSBSim could not load aircraft {model!r} from {jsbsim.get_default_root_dir()}")
    return fdm


class _JsbsimLog(jsbsim.FGLogger):
    """Routes JSBSim's log records to the ``sitl.jsbsim`` Python logger instead of stdout.

    JSBSim tags its load-time noise for the F450 (a config-version warning, "Failed to tie
    property" for the sensor systems) as errors, so levels cannot tell it from real trouble;
    records made while a model loads go out at DEBUG, records made in flight at their level.
    """

    _LEVELS: ClassVar[dict[int, int]] = {
        jsbsim.LogLevel.BULK: logging.DEBUG,
        jsbsim.LogLevel.DEBUG: logging.DEBUG,
        jsbsim.LogLevel.INFO: logging.INFO,
        jsbsim.LogLevel.WARN: logging.WARNING,
        jsbsim.LogLevel.ERROR: logging.ERROR,
        jsbsim.LogLevel.FATAL: logging.CRITICAL,
        jsbsim.LogLevel.STDOUT: logging.INFO,
    }

    def __init__(self) -> None:
        super().__init__()
        self._level = logging.INFO
        self._parts: list[str] = []
        self._loading = 0

    @contextlib.contextmanager
    def loading(self) -> Iterator[None]:
        self._loading += 1
        try:
            yield
        finally:
            self._loading -= 1

    def set_level(self, level: jsbsim.LogLevel) -> None:
        self._level = self._LEVELS.get(int(level), logging.INFO)
        self._parts = []

    def file_location(self, filename: str, line: int) -> None:
        self._parts.append(f"{filename}:{line}: ")

    def message(self, message: str) -> None:
        self._parts.append(message)

    def format(self, format: jsbsim.LogFormat) -> None:
        """Colour and emphasis hints mean nothing in a log file."""

    def flush(self) -> None:
        text = "".join(self._parts).strip()
        self._parts = []
        if text:
            _LOG.log(logging.DEBUG if self._loading else self._level, "%s", text)


_LOG = logging.getLogger("sitl.jsbsim")
_JSBSIM_LOG = _JsbsimLog()
