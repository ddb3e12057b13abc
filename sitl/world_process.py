"""The world process: N vehicles on one sim clock, their autopilots, sensors and MAVLink links.

The multi-rate loop is written out once, in ``WorldProcess.step``; every rate is a whole
number of physics steps of the one ``SimClock``:

| what | rate | clock |
|---|---|---|
| receive + dispatch MAVLink (non-blocking, all sockets) | every physics step | — |
| physics (JSBSim F450) | ``physics_hz`` (120) | sim |
| autopilot ``update`` → setpoint (the controller runs then too) | ``control_hz`` (60) | sim |
| collisions | every physics step | sim |
| range sweep | ``SIM_RANGE_HZ`` (10) | sim |
| telemetry streams | per message and link (``sitl/telemetry.py``) | sim |
| heartbeats | 2 Hz | wall |
| mission-upload retries | 0.5 s | wall |
| pacing (sleep to hold S×) and real-factor report | every step / 2 s | wall |

Vehicles are stepped in index order and seeded per index, so a run without pacing
(``speedup = inf``) that receives the same commands at the same sim times gives the same
trajectories. Ground truth (``truth()``) is for scoring and tests only; it never goes out on
MAVLink. The rejected alternative, one thread or process per vehicle, would need a barrier
per physics step for the shared clock and collisions, and the GIL would serialise it anyway.
"""

from __future__ import annotations

import logging
import math
import selectors
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from maps.world import World, load_world
from sitl.autopilot import Autopilot, FenceBox
from sitl.clock import BACK_FRACTION, SimClock
from sitl.collisions import check_collisions
from sitl.control import ControlParams
from sitl.energy import BatteryState
from sitl.mav_enums import MavSeverity
from sitl.mavlink_convert import GeoScale
from sitl.mavlink_endpoint import UdpLink, VehicleEndpoint
from sitl.params import ParamSet
from sitl.rangefinder import Rangefinder, RangefinderConfig
from sitl.state import Setpoint, Vec3, VehicleState
from sitl.telemetry import COMPANION_RATES_HZ, GCS_RATES_HZ, Stream, TelemetrySchedule
from sitl.vehicle import DEFAULT_CONTROL_HZ, DEFAULT_PHYSICS_HZ, SimVehicle, VehicleError

log = logging.getLogger(__name__)

SPAWN_SPACING_M = 5.0  # vehicles start in a row (or on a grid) this far apart around the base
FENCE_CEILING_ABOVE_FLIGHT_M = 100.0  # geofence ceiling = flight altitude + this
SLOW_REPORT_WALL_S = 30.0  # while behind, say so (log + STATUSTEXT) at most this often
OFFBOARD_LOSS_WALL_S = 0.25  # COM_OF_LOSS_T default: at least this much wall time (see _speedup_defaults)


CONTROL_LIMIT_PARAMS = ("MPC_XY_VEL_MAX", "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_MAX_DN", "MPC_TILTMAX_AIR")
"""Parameters that set the controller's limits (``ControlParams``), not only the autopilot's."""


def control_params_of(params: ParamSet) -> ControlParams:
    """The controller's limits from a vehicle's parameters, the gains at their defaults.

    Without this the cascade clipped at its own fixed defaults, so a client raising
    MPC_XY_VEL_MAX got an autopilot asking for more than the controller would fly.
    MPC_TILTMAX_AIR [deg] is used when the parameter set has it.
    """
    limits = {
        "max_speed_xy_m_s": params.get("MPC_XY_VEL_MAX"),
        "max_climb_m_s": params.get("MPC_Z_VEL_MAX_UP"),
        "max_descent_m_s": params.get("MPC_Z_VEL_MAX_DN"),
    }
    if "MPC_TILTMAX_AIR" in params:
        limits["max_tilt_rad"] = math.radians(params.get("MPC_TILTMAX_AIR"))
    return ControlParams(**limits)


@dataclass(frozen=True)
class SitlConfig:
    """Everything ``skyscout sitl`` takes, in SI units (the CLI converts)."""

    world: Path
    vehicles: int = 1
    speedup: float = 1.0  # math.inf: flat out, no pacing (lock-step)
    seed: int = 0
    companion_port_base: int = 14540
    gcs_port: int = 14550
    host: str = "127.0.0.1"
    companion_local_port_base: int = 0  # 0: each link sends from an ephemeral port; PX4 uses 14580
    gcs_local_port_base: int = 0  # PX4 uses 18570
    physics_hz: float = DEFAULT_PHYSICS_HZ
    control_hz: float = DEFAULT_CONTROL_HZ
    gcs_obstacle_distance: bool = False  # also stream OBSTACLE_DISTANCE to ground stations
    params: tuple[tuple[str, float], ...] = ()  # parameter overrides for every vehicle
    epoch_unix_s: float | None = None  # SYSTEM_TIME at boot; None: the wall clock's

    def __post_init__(self) -> None:
        if not 1 <= self.vehicles <= 250:
            raise ValueError(f"SitlConfig.vehicles must be in 1..250, got {self.vehicles}")
        if not self.speedup > 0:
            raise ValueError(f"SitlConfig.speedup must be > 0, got {self.speedup}")


@dataclass
class VehicleSlot:
    """One vehicle in the world: physics, autopilot, sensor, MAVLink endpoint and latest data."""

    index: int
    vehicle: SimVehicle
    autopilot: Autopilot
    params: ParamSet
    rangefinder: Rangefinder
    endpoint: VehicleEndpoint
    origin_ned_m: Vec3
    state: VehicleState
    battery: BatteryState
    setpoint: Setpoint
    sweep_every_steps: int
    ground_m: float  # ground and top height of the cell the vehicle is in [m above origin]
    top_m: float
    sweep_m: np.ndarray | None = None
    crashed: bool = False
    throttle: float = 0.0
    previous: VehicleState = field(init=False)

    def __post_init__(self) -> None:
        self.previous = self.state

    @property
    def system_id(self) -> int:
        return self.index + 1

    @property
    def range_min_m(self) -> float:
        return self.rangefinder.config.min_distance_m

    @property
    def range_max_m(self) -> float:
        return self.rangefinder.config.range_m


class WorldProcess:
    """Builds the world's vehicles and runs the loop. ``__init__`` opens the sockets."""

    def __init__(
        self,
        config: SitlConfig,
        world: World | None = None,
        wall_s: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.config = config
        self.world = world if world is not None else load_world(config.world)
        self.geo = GeoScale.of(self.world.origin)
        self.clock = SimClock(1.0 / config.physics_hz, config.speedup, wall_s, sleep)
        self._control_every = max(round(config.physics_hz / config.control_hz), 1)
        self._epoch_unix_s = config.epoch_unix_s if config.epoch_unix_s is not None else time.time()
        self._selector = selectors.DefaultSelector()
        self._stop = threading.Event()
        self._last_slow_report_wall_s = -math.inf
        self._slow = False
        self.real_factor = math.nan
        self.slots: list[VehicleSlot] = []
        try:
            for index, (north_m, east_m, ground_m) in enumerate(self._spawn_points(config.vehicles)):
                self.slots.append(self._make_slot(index, (north_m, east_m, -ground_m)))
        except BaseException:
            self.close()
            raise
        endpoints = {slot.system_id: slot.endpoint for slot in self.slots}
        for slot in self.slots:
            slot.endpoint.route = endpoints.get

    # ---- construction -------------------------------------------------------------------

    def _spawn_points(self, count: int) -> list[tuple[float, float, float]]:
        """Where the vehicles start: (north, east, ground), ``SPAWN_SPACING_M`` apart, in id order.

        A west-to-east row centred on the base when it fits (no building, inside the world), so
        that vehicles whose work lies in id order across the area (a coverage team's lane blocks)
        fly apart from the start instead of across each other; else the free cells around the
        base, nearest first.
        """
        base_x, base_y = self.world.base_xy_m
        first = -((count - 1) // 2)
        row = [self._spawn_point(base_x + dx * SPAWN_SPACING_M, base_y) for dx in range(first, first + count)]
        if all(point is not None for point in row):
            return row
        reach = math.ceil(math.sqrt(count)) + 2
        offsets = sorted(
            ((dx, dy) for dx in range(-reach, reach + 1) for dy in range(-reach, reach + 1)),
            key=lambda d: (d[0] ** 2 + d[1] ** 2, d[1], d[0]),
        )
        points = []
        for dx, dy in offsets:
            point = self._spawn_point(base_x + dx * SPAWN_SPACING_M, base_y + dy * SPAWN_SPACING_M)
            if point is not None:
                points.append(point)
                if len(points) == count:
                    return points
        raise ValueError(f"world {self.world.name}: no room for {count} vehicles around the base")

    def _spawn_point(self, x: float, y: float) -> tuple[float, float, float] | None:
        """(north, east, ground) of world ``(x, y)`` [m], or None outside the world or on a building."""
        if not (0 <= x < self.world.width_m and 0 <= y < self.world.height_m):
            return None
        ground_m, top_m = self.world.heights_at_xy(x, y)
        if top_m > ground_m + 0.01:
            return None  # a building stands there
        return (-y, x, ground_m)

    def _speedup_defaults(self) -> dict[str, float]:
        """Parameter defaults that depend on the speed-up (an explicit ``--param`` wins).

        The offboard-loss timeout COM_OF_LOSS_T is sim seconds, but clients stream setpoints on
        wall time (MAVSDK's Offboard plugin at 20 Hz): at 20x its setpoints arrive 1 s of sim time
        apart and PX4's 1 s default would fire the failsafe while the client is fine. So the
        timeout is at least ``OFFBOARD_LOSS_WALL_S`` of wall time.
        """
        if not math.isfinite(self.config.speedup):
            return {}
        return {"COM_OF_LOSS_T": min(max(1.0, OFFBOARD_LOSS_WALL_S * self.config.speedup), 60.0)}

    def _fence(self) -> FenceBox:
        world = self.world
        return FenceBox(
            north_min_m=-world.height_m,
            north_max_m=0.0,
            east_min_m=0.0,
            east_max_m=world.width_m,
            alt_max_m=world.flight_altitude_m + FENCE_CEILING_ABOVE_FLIGHT_M,
        )

    def _make_slot(self, index: int, start_ned_m: Vec3) -> VehicleSlot:
        config = self.config
        params = ParamSet({**self._speedup_defaults(), **dict(config.params)})
        vehicle = SimVehicle(
            self.world.origin,
            start_ned_m,
            0.0,
            -start_ned_m[2],
            config.physics_hz,
            config.control_hz,
            control_params=control_params_of(params),
        )
        origin_ned_m = vehicle.state.position_ned_m
        autopilot = Autopilot(params, self.world.origin, origin_ned_m, self._fence())
        companion = UdpLink(
            config.host,
            ("127.0.0.1", config.companion_port_base + index),
            config.companion_local_port_base + index if config.companion_local_port_base else 0,
        )
        gcs = UdpLink(
            config.host,
            ("127.0.0.1", config.gcs_port),
            config.gcs_local_port_base + index if config.gcs_local_port_base else 0,
        )
        gcs_rates = dict(GCS_RATES_HZ)
        if config.gcs_obstacle_distance:
            gcs_rates[Stream.OBSTACLE_DISTANCE] = params.get("SIM_RANGE_HZ")
        companion_rates = {**COMPANION_RATES_HZ, Stream.OBSTACLE_DISTANCE: params.get("SIM_RANGE_HZ")}
        slot_holder: list[VehicleSlot] = []
        endpoint = VehicleEndpoint(
            index + 1,
            [(companion, TelemetrySchedule(companion_rates)), (gcs, TelemetrySchedule(gcs_rates))],
            autopilot,
            params,
            self.geo,
            origin_ned_m,
            self._epoch_unix_s,
            lambda name, value: self._on_param_change(slot_holder[0], name, value),
        )
        for link_index, entry in enumerate(endpoint.links):
            self._selector.register(entry.link.sock, selectors.EVENT_READ, (endpoint, link_index))
        slot = VehicleSlot(
            index=index,
            vehicle=vehicle,
            autopilot=autopilot,
            params=params,
            rangefinder=self._rangefinder(params, index),
            endpoint=endpoint,
            origin_ned_m=origin_ned_m,
            state=vehicle.state,
            battery=vehicle.battery,
            setpoint=Setpoint(idle=True),
            sweep_every_steps=self._steps_per(params.get("SIM_RANGE_HZ")),
            ground_m=-start_ned_m[2],
            top_m=self.world.top_height_at_xy(start_ned_m[1], -start_ned_m[0]),
        )
        slot_holder.append(slot)
        log.info(
            "vehicle %d (sysid %d): companion link %s:%d -> 127.0.0.1:%d, gcs link %s:%d -> 127.0.0.1:%d",
            index,
            index + 1,
            *companion.local_address,
            config.companion_port_base + index,
            *gcs.local_address,
            config.gcs_port,
        )
        return slot

    def _rangefinder(self, params: ParamSet, index: int) -> Rangefinder:
        config = RangefinderConfig(
            range_m=params.get("SIM_RANGE_M"), noise_std_m=params.get("SIM_RANGE_NOISE")
        )
        return Rangefinder(self.world, config, seed=self.config.seed * 1000 + index)

    def _steps_per(self, rate_hz: float) -> int:
        return max(round(self.config.physics_hz / rate_hz), 1)

    def _on_param_change(self, slot: VehicleSlot, name: str, value: float) -> None:
        """Sensor and controller-limit parameters take effect at once; the autopilot reads its own
        on every use."""
        if name in CONTROL_LIMIT_PARAMS:
            slot.vehicle.control_params = control_params_of(slot.params)
        elif name in ("SIM_RANGE_M", "SIM_RANGE_NOISE"):
            slot.rangefinder = self._rangefinder(slot.params, slot.index)
        elif name == "SIM_RANGE_HZ":
            slot.sweep_every_steps = self._steps_per(value)
            now_s = self.clock.now_s
            slot.endpoint.links[0].schedule.set_rate_hz(Stream.OBSTACLE_DISTANCE, value, now_s)
            if self.config.gcs_obstacle_distance:
                slot.endpoint.links[1].schedule.set_rate_hz(Stream.OBSTACLE_DISTANCE, value, now_s)

    # ---- the loop -----------------------------------------------------------------------

    def step(self) -> None:
        """One physics step of every vehicle, with everything that is due at it."""
        clock = self.clock
        now_s, steps = clock.now_s, clock.steps
        wall_s = clock.wall_s()
        for key, _ in self._selector.select(0):
            endpoint, link_index = key.data
            endpoint.receive(link_index, now_s, wall_s)
        control_due = steps % self._control_every == 0
        heights_at_xy = self.world.heights_at_xy
        for slot in self.slots:
            if slot.crashed:
                continue
            if control_due:
                slot.setpoint = slot.autopilot.update(slot.state, slot.battery, now_s)
            slot.previous = slot.state
            try:
                slot.state = state = slot.vehicle.step(slot.setpoint, slot.ground_m)
            except VehicleError as error:  # the FDM gave up: that vehicle's flight ends, the world goes on
                self._crash(slot, f"physics failed: {error}"[:34], now_s)
                continue
            slot.battery = slot.vehicle.battery
            north_m, east_m, _ = state.position_ned_m
            slot.ground_m, slot.top_m = heights_at_xy(east_m, -north_m)
        self._apply_collisions(now_s)
        for slot in self.slots:
            if steps % slot.sweep_every_steps == 0 and not slot.crashed:
                north_m, east_m, down_m = slot.state.position_ned_m
                slot.sweep_m = slot.rangefinder.sweep(east_m, -north_m, -down_m)
        clock.advance()
        now_s = clock.now_s
        for slot in self.slots:
            if control_due:
                slot.throttle = sum(slot.vehicle.motor_commands) / 4.0
            slot.endpoint.publish(slot, now_s, wall_s)
        for slot in self.slots:
            slot.endpoint.flush()  # every vehicle: a routed message may have queued a reply on any
        clock.pace()
        self._report_pace()

    def _apply_collisions(self, now_s: float) -> None:
        slots = self.slots
        crashes = check_collisions(
            [s.state for s in slots],
            [s.previous for s in slots],
            [not s.crashed for s in slots],
            [s.top_m for s in slots],
        )
        for crash in crashes:
            self._crash(slots[crash.vehicle], crash.text, now_s)

    def _crash(self, slot: VehicleSlot, reason: str, now_s: float) -> None:
        """End one vehicle's flight: physics frozen (a wreck does not move), autopilot told."""
        slot.crashed = True
        slot.vehicle.freeze()
        slot.state = replace(
            slot.state, velocity_ned_m_s=(0.0, 0.0, 0.0), angular_rate_frd_rad_s=(0.0, 0.0, 0.0)
        )
        slot.autopilot.crashed(reason, now_s)
        slot.setpoint = Setpoint(idle=True)
        log.warning("vehicle %d (sysid %d) crashed at %.1f s: %s", slot.index, slot.system_id, now_s, reason)

    def _report_pace(self) -> None:
        """Keep ``real_factor`` current; say so when the requested speed-up is not held, and when it is again.

        The log and every link hear it when the world falls behind, then at most every
        ``SLOW_REPORT_WALL_S`` while it stays behind (a slow world on a busy machine would
        otherwise fill its log with a line every 2 s).
        """
        report = self.clock.report()
        if report is None:
            return
        self.real_factor = report.real_factor
        if report.dropped_wall_s > 0:
            log.info("SITL %.2f s wall behind at %.1f s sim: not made up (a burst would outrun the clients)",
                     report.dropped_wall_s, self.clock.now_s)
        if not report.behind:
            if self._slow and report.real_factor >= BACK_FRACTION * self.config.speedup:
                self._slow = False
                log.info("SITL back to %gx real time", self.config.speedup)
            return
        wall_s = self.clock.wall_s()
        if self._slow and wall_s - self._last_slow_report_wall_s < SLOW_REPORT_WALL_S:
            return
        self._slow = True
        self._last_slow_report_wall_s = wall_s
        text = f"SITL slow: {report.real_factor:.1f}x of {self.config.speedup:g}x"
        log.warning("%s real time over the last %.1f s wall", text, report.wall_s)
        for slot in self.slots:
            slot.endpoint.statustext(MavSeverity.NOTICE, text)  # sent with the next step's flush

    def run(self, until_s: float | None = None) -> None:
        """Step until ``stop()`` (from a signal handler or another thread) or sim time ``until_s``."""
        self.clock.anchor()
        while not self._stop.is_set():
            if until_s is not None and self.clock.now_s >= until_s:
                return
            self.step()

    def run_for(self, duration_s: float) -> None:
        """Step for ``duration_s`` of sim time (tests and benchmarks)."""
        self.run(self.clock.now_s + duration_s)

    def stop(self) -> None:
        self._stop.set()

    def truth(self) -> list[VehicleState]:
        """Every vehicle's true state (ground truth for scoring; never sent on MAVLink)."""
        return [slot.state for slot in self.slots]

    def close(self) -> None:
        """Close the sockets; log what each vehicle received and dropped (``InputCounters``)."""
        log.info("SITL clock: %.1f s sim, %.2f s wall of lag not made up", self.clock.now_s,
                 self.clock.dropped_wall_s)
        self._selector.close()
        for slot in self.slots:
            counters = asdict(slot.endpoint.counters)
            log.info("vehicle %d (sysid %d) input: %s", slot.index, slot.system_id, counters)
            slot.endpoint.close()
