"""Flight figures of one vehicle: controller cost, physics-step cost, hover hold, leg tracking.

``measure()`` returns the figures as a dict (``sitl/bench.py`` folds them into ``skyscout bench
sitl``); the flight helpers here are also what the flight tests fly, so a test and the bench
cannot drift apart. Timings are medians over batches of this process's CPU time
(``time.process_time``), the only place in the flight code where a clock is read: it measures
the code, it does not drive the simulation. Wall time was rejected for these figures: on a
machine shared by a dozen busy processes it measured the queue for a core (a 5 µs controller
step read 60-120 µs), not the code. The real-time factors of ``sitl/bench.py`` are wall time,
as they must be.

- ``hover_alt_err_m``: take off to 20 m, settle 15 s, then the largest |altitude error| over 30 s.
- ``leg_crosstrack_m``: from a hover, a 300 m leg at 10 m/s on a heading of 30° (so that roll
  and pitch both work), the setpoint a point moving along the line at 10 m/s with the leg
  velocity as feed-forward and the yaw held at north; the largest distance from the line once
  the vehicle is 20 m along it, until the end of the line.
"""

from __future__ import annotations

import json
import math
import statistics
import time
from collections.abc import Callable

from maps.geo import GeoFrame
from sitl import control
from sitl.state import Setpoint, Vec3, VehicleState
from sitl.vehicle import SimVehicle

BENCH_FRAME = GeoFrame(28.6024, -81.2001, 30.0)
HOVER_ALT_M = 20.0
SETTLE_S = 15.0
HOVER_S = 30.0
LEG_LENGTH_M = 300.0
LEG_SPEED_M_S = 10.0
LEG_HEADING_RAD = math.radians(30.0)
LEG_SKIP_M = 20.0

SetpointAt = Callable[[float], Setpoint]


def new_vehicle(start_ned_m: Vec3 = (0.0, 0.0, 0.0), ground_height_m: float = 0.0) -> SimVehicle:
    """A vehicle resting on flat ground in the bench frame, nose north."""
    return SimVehicle(BENCH_FRAME, start_ned_m, 0.0, ground_height_m)


def fly(
    vehicle: SimVehicle, setpoint_at: SetpointAt, duration_s: float, ground_height_m: float = 0.0
) -> list[VehicleState]:
    """Step ``vehicle`` for ``duration_s`` sim seconds under ``setpoint_at(t)`` (t from the start)."""
    start_s = vehicle.state.time_s
    steps = round(duration_s / vehicle.physics_dt_s)
    return [vehicle.step(setpoint_at(vehicle.state.time_s - start_s), ground_height_m) for _ in range(steps)]


def hold(position_ned_m: Vec3, yaw_rad: float = 0.0) -> SetpointAt:
    """Hold a fixed position."""
    setpoint = Setpoint(position_ned_m=position_ned_m, yaw_rad=yaw_rad)
    return lambda _t: setpoint


def climb_to_hover(vehicle: SimVehicle, alt_m: float = HOVER_ALT_M, settle_s: float = SETTLE_S) -> Vec3:
    """Take off straight up to ``alt_m`` above the start and settle; returns the hover point."""
    north, east, down = vehicle.state.position_ned_m
    target = (north, east, down - alt_m)
    fly(vehicle, hold(target), settle_s)
    return target


def hover_alt_err_m(vehicle: SimVehicle) -> float:
    """Largest |altitude error| [m] over ``HOVER_S`` of hover after the climb and settling."""
    target = climb_to_hover(vehicle)
    states = fly(vehicle, hold(target), HOVER_S)
    return max(abs(state.position_ned_m[2] - target[2]) for state in states)


def leg(start_ned_m: Vec3, heading_rad: float, length_m: float, speed_m_s: float) -> SetpointAt:
    """A point moving from ``start_ned_m`` along ``heading_rad`` at ``speed_m_s``, stopping at the end."""
    dn = math.cos(heading_rad)
    de = math.sin(heading_rad)
    travel_s = length_m / speed_m_s
    moving = (speed_m_s * dn, speed_m_s * de, 0.0)
    stopped = (0.0, 0.0, 0.0)

    def setpoint_at(t_s: float) -> Setpoint:
        along_m = speed_m_s * min(t_s, travel_s)
        position = (start_ned_m[0] + along_m * dn, start_ned_m[1] + along_m * de, start_ned_m[2])
        velocity = moving if t_s < travel_s else stopped
        return Setpoint(position_ned_m=position, velocity_ned_m_s=velocity, yaw_rad=0.0)

    return setpoint_at


def leg_crosstrack_m(vehicle: SimVehicle) -> float:
    """Largest cross-track error [m] of a ``LEG_LENGTH_M`` leg at ``LEG_SPEED_M_S`` after ``LEG_SKIP_M``."""
    start = climb_to_hover(vehicle)
    duration_s = LEG_LENGTH_M / LEG_SPEED_M_S + 5.0
    states = fly(vehicle, leg(start, LEG_HEADING_RAD, LEG_LENGTH_M, LEG_SPEED_M_S), duration_s)
    dn = math.cos(LEG_HEADING_RAD)
    de = math.sin(LEG_HEADING_RAD)
    worst_m = 0.0
    for state in states:
        rel_n = state.position_ned_m[0] - start[0]
        rel_e = state.position_ned_m[1] - start[1]
        along_m = rel_n * dn + rel_e * de
        if LEG_SKIP_M <= along_m <= LEG_LENGTH_M:
            worst_m = max(worst_m, abs(-rel_n * de + rel_e * dn))
    return worst_m


def _median_us(run_batch: Callable[[], None], batch: int, repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        started = time.process_time()
        run_batch()
        samples.append((time.process_time() - started) / batch * 1e6)
    return statistics.median(samples)


def controller_step_us(vehicle: SimVehicle, batch: int = 2000, repeats: int = 7) -> float:
    """Median CPU time [µs] of one ``control.step`` on a state taken from a hovering vehicle."""
    target = climb_to_hover(vehicle, settle_s=5.0)
    state = vehicle.state
    setpoint = Setpoint(position_ned_m=target, velocity_ned_m_s=(1.0, 0.5, 0.0), yaw_rad=0.3)
    params = vehicle.control_params
    ctrl = control.INITIAL_STATE
    dt_s = vehicle.control_dt_s

    def run_batch() -> None:
        for _ in range(batch):
            control.step(params, ctrl, state, setpoint, dt_s)

    return _median_us(run_batch, batch, repeats)


def physics_step_us(vehicle: SimVehicle, batch: int = 1200, repeats: int = 5) -> float:
    """Median CPU time [µs] of one ``SimVehicle.step`` (JSBSim, property I/O, controller, battery)."""
    target = climb_to_hover(vehicle, settle_s=5.0)
    setpoint = Setpoint(position_ned_m=target, yaw_rad=0.0)

    def run_batch() -> None:
        for _ in range(batch):
            vehicle.step(setpoint, 0.0)

    return _median_us(run_batch, batch, repeats)


def measure() -> dict:
    """All flight figures, one fresh vehicle each."""
    return {
        "controller_step_ms": controller_step_us(new_vehicle()) / 1000.0,
        "physics_step_us": physics_step_us(new_vehicle()),
        "hover_alt_err_m": hover_alt_err_m(new_vehicle()),
        "leg_crosstrack_m": leg_crosstrack_m(new_vehicle()),
    }


def main() -> int:
    """Print the figures as one JSON object."""
    print(json.dumps(measure()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
