"""`skyscout bench gcs`: redraw time of the whole screen and CPU share while watching a team; one JSON object.

- ``redraw_ms``: median wall time of one full redraw of the textual screen (progress line,
  team table, map, event log: ``GcsApp.redraw`` and then the screen update textual's refresh
  timer runs — layout if needed, compositing, painting to the headless driver) at
  ``--width × --height`` with ``--agents`` UAVs on a 400 × 400 map whose cells are a
  worst-case mix of classes; ``redraw_cpu_ms`` the same in process time (the machine is
  shared, so wall time is the pessimistic figure); ``map_render_ms`` is the map renderer alone.
- ``cpu_share``: ``time.process_time()`` of the ground-station process over a wall interval,
  divided by that interval, while a synthetic team in a *separate process* (so its work is
  not counted) publishes through a real Zenoh router at realistic rates — states at 2 Hz,
  intents every 5 s, each agent's own tiles at most once a second per tile as it sweeps —
  and sends each UAV's autopilot telemetry at the SITL's ground-station rates to the
  ground station's MAVLink port. The screen runs headless with its normal timers.

:class:`SyntheticTeam` is also what the ground station's tests publish with: real team links,
real protocol messages, no companion needed.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import multiprocessing
import os
import socket
import statistics
import time
from dataclasses import dataclass

import numpy as np

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink

from companion import protocol, zenoh_config
from companion.protocol import AgentState, Intent
from companion.team import TeamLink, TeamLinkConfig
from companion.zenoh_config import ZenohSettings
from maps.allocation import Allocation
from maps.geo import GeoFrame
from maps.grid import CellBounds, GridSpec

BENCH_SPEC = GridSpec(400, 400, 5.0)
ORIGIN = GeoFrame(28.6024, -81.2001, 30.0)
STATE_HZ = 2.0
INTENT_PERIOD_S = 5.0
TILE_MIN_INTERVAL_MS = 1000
SWEEP_RADIUS_M = 60.0
SPEED_M_S = 10.0
# The SITL's ground-station stream rates [Hz] (sitl/telemetry.py GCS_RATES_HZ, heartbeat 2 Hz wall).
MAVLINK_RATES_HZ = {
    "HEARTBEAT": 2.0,
    "GLOBAL_POSITION_INT": 4.0,
    "ATTITUDE": 4.0,
    "VFR_HUD": 4.0,
    "SYS_STATUS": 2.0,
    "GPS_RAW_INT": 2.0,
    "BATTERY_STATUS": 1.0,
    "SYSTEM_TIME": 1.0,
}


@dataclass
class _Agent:
    link: TeamLink
    centre_xy_m: tuple[float, float]
    phase_rad: float


class SyntheticTeam:
    """``agents`` real team links flying circles over ``spec`` and sweeping their own grids free.

    ``step(sim_time_ms)`` advances every agent to that sim time and publishes what is due;
    ``malformed(key_suffix, payload)`` puts raw bytes on a team key (for the warning tests).
    """

    def __init__(
        self,
        settings: ZenohSettings,
        agents: int,
        spec: GridSpec = BENCH_SPEC,
        team: str = "team",
        orbit_m: float = 150.0,
    ) -> None:
        self.settings = settings
        self.spec = spec
        self.team = team
        self.orbit_m = orbit_m
        self._agents: list[_Agent] = []
        self._count = agents
        self._next_state_ms = 0
        self._next_intent_ms = 0
        self._raw = None

    def open(self) -> SyntheticTeam:
        width_m, height_m = self.spec.cols * self.spec.resolution_m, self.spec.rows * self.spec.resolution_m
        ox, oy = self.spec.origin_xy_m
        for i in range(self._count):
            link = TeamLink(TeamLinkConfig(self.team, i, self.spec, self.settings)).open()
            angle = 2 * math.pi * i / max(self._count, 1)
            centre = (
                ox + width_m / 2 + width_m / 4 * math.cos(angle),
                oy + height_m / 2 + height_m / 4 * math.sin(angle),
            )
            self._agents.append(_Agent(link, centre, angle))
        return self

    def close(self) -> None:
        for agent in self._agents:
            agent.link.close()
        self._agents.clear()
        if self._raw is not None:
            self._raw.close()
            self._raw = None

    def __enter__(self) -> SyntheticTeam:
        return self.open()

    def __exit__(self, *_exc) -> None:
        self.close()

    def position(self, index: int, sim_time_ms: int) -> tuple[float, float, float]:
        """World xy [m] and heading [deg] of agent ``index`` at ``sim_time_ms`` (a circle at SPEED_M_S)."""
        agent = self._agents[index]
        omega = SPEED_M_S / self.orbit_m
        angle = agent.phase_rad + omega * sim_time_ms / 1000.0
        x = agent.centre_xy_m[0] + self.orbit_m * math.cos(angle)
        y = agent.centre_xy_m[1] + self.orbit_m * math.sin(angle)
        # velocity (x east, y south) = (-sin, cos) * speed; heading from north, clockwise
        heading_deg = math.degrees(math.atan2(-math.sin(angle), -math.cos(angle))) % 360.0
        return x, y, heading_deg

    def step(self, sim_time_ms: int) -> int:
        """Sweep and publish what is due at ``sim_time_ms``; returns the tiles published."""
        tiles = 0
        for index, agent in enumerate(self._agents):
            x, y, _ = self.position(index, sim_time_ms)
            self._sweep(agent.link, x, y)
            tiles += agent.link.publish_tiles(sim_time_ms, TILE_MIN_INTERVAL_MS)
        if sim_time_ms >= self._next_state_ms:
            self._next_state_ms = sim_time_ms + int(1000 / STATE_HZ)
            for index, agent in enumerate(self._agents):
                agent.link.publish_state(self.state(index, sim_time_ms))
        if sim_time_ms >= self._next_intent_ms:
            self._next_intent_ms = sim_time_ms + int(1000 * INTENT_PERIOD_S)
            for index, agent in enumerate(self._agents):
                x, y, _ = self.position(index, sim_time_ms + 20_000)
                agent.link.publish_intent(
                    Intent(index, sim_time_ms, (x, y), 40.0, sim_time_ms + 60_000, 200.0)
                )
        return tiles

    def state(self, index: int, sim_time_ms: int, context: str = "Mapping") -> AgentState:
        """Agent ``index``'s state at ``sim_time_ms``: on its circle, its path the next 20 s of it."""
        x, y, heading_deg = self.position(index, sim_time_ms)
        path = tuple(
            self.position(index, sim_time_ms + dt_ms)[:2] for dt_ms in (5_000, 10_000, 15_000, 20_000)
        )
        north, east = -y, x
        lat, lon, _ = ORIGIN.geodetic_from_ned(north, east, 0.0)
        heading = math.radians(heading_deg)
        velocity = (SPEED_M_S * math.cos(heading), SPEED_M_S * math.sin(heading), 0.0)
        return AgentState(
            index,
            sim_time_ms,
            float(lat),
            float(lon),
            40.0,
            x,
            y,
            velocity,
            "AUTO_MISSION",
            context,
            1.0,
            0.9,
            1.0,
            subcontext="GoToFrontier",
            armed=True,
            in_air=True,
            goal_xy_m=path[-1],
            path_xy_m=path,
            distance_m=SPEED_M_S * sim_time_ms / 1000.0,
            status="exploring",
            takeoff_time_ms=0,
        )

    def inbox(self, index: int, sim_time_ms: int) -> list:
        """The FIPA messages agent ``index`` received since the last call (polls its link)."""
        link = self._agents[index].link
        link.poll(sim_time_ms)
        return link.take_messages()

    def publish_state(self, index: int, state: AgentState) -> None:
        self._agents[index].link.publish_state(state)

    def malformed(self, key_suffix: str, payload: bytes) -> None:
        """Put raw bytes on ``skyscout/<team>/<key_suffix>`` from a session of no agent."""
        import zenoh

        if self._raw is None:
            self._raw = zenoh.open(self.settings.to_config())
        self._raw.put(f"{protocol.team_prefix(self.team)}/{key_suffix}", payload)

    def _sweep(self, link: TeamLink, x_m: float, y_m: float) -> None:
        spec = self.spec
        reach = math.ceil(SWEEP_RADIUS_M / spec.resolution_m)
        row, col = (int(v) for v in spec.cell_of_xy(x_m, y_m))
        bounds = spec.clip(CellBounds(row - reach, row + reach + 1, col - reach, col + reach + 1))
        if bounds.empty:
            return
        rows, cols = np.ogrid[bounds.row0 : bounds.row1, bounds.col0 : bounds.col1]
        disk = (rows - row) ** 2 + (cols - col) ** 2 <= reach * reach
        window = link.own_grid.log_odds[bounds.slices]
        window[disk] = -1.5
        window[disk & ((rows + cols) % 17 == 0)] = 2.0  # a sprinkle of obstacles
        link.mark_changed(bounds)


class SyntheticAutopilots:
    """UDP senders of each UAV's ground-station telemetry at the SITL's rates (for the CPU figure)."""

    def __init__(self, target: tuple[str, int], vehicles: int, team: SyntheticTeam | None = None) -> None:
        self.target = target
        self.vehicles = vehicles
        self.team = team
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._mavs = [mavlink.MAVLink(None, srcSystem=i + 1, srcComponent=1) for i in range(vehicles)]
        self._next = {name: 0.0 for name in MAVLINK_RATES_HZ}

    def close(self) -> None:
        self._sock.close()

    def step(self, wall_s: float, sim_time_ms: int) -> None:
        for name, rate_hz in MAVLINK_RATES_HZ.items():
            if wall_s < self._next[name]:
                continue
            self._next[name] = wall_s + 1.0 / rate_hz
            for i, mav in enumerate(self._mavs):
                self._sock.sendto(self._message(name, mav, i, sim_time_ms).pack(mav), self.target)

    def _message(self, name: str, mav, index: int, sim_time_ms: int):
        boot_ms = sim_time_ms & 0xFFFFFFFF
        if name == "HEARTBEAT":
            return mav.heartbeat_encode(
                mavlink.MAV_TYPE_QUADROTOR,
                mavlink.MAV_AUTOPILOT_PX4,
                129,
                4 << 16 | 4 << 24,
                mavlink.MAV_STATE_ACTIVE,
            )
        if name == "GLOBAL_POSITION_INT":
            return mav.global_position_int_encode(
                boot_ms, 286024000, -812001000, 70000, 40000, 700, 700, 0, 4500
            )
        if name == "ATTITUDE":
            return mav.attitude_encode(boot_ms, 0.01, 0.02, 0.785, 0.0, 0.0, 0.0)
        if name == "VFR_HUD":
            return mav.vfr_hud_encode(10.0, 10.0, 45, 50, 70.0, 0.0)
        if name == "SYS_STATUS":
            return mav.sys_status_encode(0, 0, 0, 500, 15800, 2000, 88, 0, 0, 0, 0, 0, 0)
        if name == "GPS_RAW_INT":
            return mav.gps_raw_int_encode(
                sim_time_ms * 1000, 3, 286024000, -812001000, 70000, 100, 100, 1000, 4500, 12
            )
        if name == "BATTERY_STATUS":
            return mav.battery_status_encode(0, 0, 0, 2500, [15800] + [65535] * 9, 2000, -1, -1, 88)
        return mav.system_time_encode(int(time.time() * 1e6), boot_ms)


# --------------------------------------------------------------------------------------- the figures


def _publisher(endpoint: str, mavlink_port: int, agents: int, ready, stop) -> None:
    """The synthetic team's process: a router, ``agents`` links and their autopilots' telemetry."""
    import zenoh

    router = zenoh.open(zenoh_config.router((endpoint,)).to_config())
    team = SyntheticTeam(zenoh_config.client(endpoint), agents).open()
    autopilots = SyntheticAutopilots(("127.0.0.1", mavlink_port), agents)
    ready.set()
    wall0 = time.monotonic()
    try:
        while not stop.is_set():
            wall_s = time.monotonic() - wall0
            sim_ms = int(wall_s * 1000)
            team.step(sim_ms)
            autopilots.step(wall_s, sim_ms)
            time.sleep(0.05)
    finally:
        autopilots.close()
        team.close()
        router.close()


def _bench_app(
    width: int,
    height: int,
    agents: int,
    redraws: int,
    watch_s: float,
    endpoint: str | None,
    mavlink_port: int | None,
) -> dict:
    from groundstation.app.picture import TeamPicture, Telemetry
    from groundstation.app.screen import GcsApp
    from groundstation.app.station import Station
    from groundstation.app.team_feed import TeamFeed
    from groundstation.commands import build_registry
    from groundstation.mavlink_monitor import MavlinkMonitor

    result: dict = {}

    async def drive() -> None:
        picture = TeamPicture(BENCH_SPEC)
        picture.apply_cells(np.random.default_rng(0).integers(0, 3, (400, 400)).astype(np.uint8))
        for i in range(agents):
            picture.apply_state(
                AgentState(
                    i, 1000, 0.0, 0.0, 40.0, 300.0 + 250 * i, 900.0, (7.0, 7.0, 0.0), "AUTO_MISSION",
                    "Mapping.GoToFrontier", 1.0, 0.9, 1.0,
                ),
                time.monotonic(),
            )
            picture.apply_telemetry(
                Telemetry(
                    i + 1,
                    time.monotonic(),
                    "QUADROTOR",
                    "AUTO_MISSION",
                    True,
                    40.0,
                    10.0,
                    45.0,
                    0.88,
                    "3D_FIX",
                    12,
                )
            )
        goals = {i: Allocation(i, (400.0 + 250 * i, 1200.0), 60.0, 99_000, 0.0) for i in range(agents)}
        picture.apply_goals(goals, time.monotonic())
        for i in range(40):
            picture.warn(time.monotonic(), f"synthetic event {i}", 1 + i % agents)
        station = Station(picture)
        app = GcsApp(station, build_registry(), "bench", tick_hz=10.0, redraw_hz=0.001)
        async with app.run_test(size=(width, height)) as pilot:
            await pilot.pause()
            times, cpu_times = [], []
            for _ in range(redraws):
                await pilot.pause()
                start, cpu_start = time.perf_counter(), time.process_time()
                app.redraw()
                await (
                    pilot._wait_for_screen()
                )  # every widget has handled its refresh (pilot.pause minus its sleep)
                app.screen._on_timer_update()  # what textual's update timer runs: layout if needed, paint
                times.append((time.perf_counter() - start) * 1000.0)
                cpu_times.append((time.process_time() - cpu_start) * 1000.0)
            result["redraw_ms"] = round(statistics.median(times), 2)
            result["redraw_cpu_ms"] = round(statistics.median(cpu_times), 2)
            frame_start = time.perf_counter()
            for _ in range(redraws):
                station.map_frame(app.last_map.lines[0].cell_len, len(app.last_map.lines))
            result["map_render_ms"] = round((time.perf_counter() - frame_start) * 1000.0 / redraws, 2)
        if endpoint is None:
            return
        feed = TeamFeed("team", BENCH_SPEC, zenoh_config.client(endpoint)).open()
        monitor = MavlinkMonitor(f"udpin:127.0.0.1:{mavlink_port}").open()
        try:
            live = Station(TeamPicture(BENCH_SPEC), feed, monitor)
            app = GcsApp(live, build_registry(), "bench", tick_hz=10.0, redraw_hz=4.0)
            async with app.run_test(size=(width, height)) as pilot:
                await pilot.pause(1.0)  # joined, first tiles and telemetry in
                wall0, cpu0 = time.monotonic(), time.process_time()
                await pilot.pause(watch_s)
                wall, cpu = time.monotonic() - wall0, time.process_time() - cpu0
            result["cpu_share"] = round(cpu / wall, 3)
            result["watched_uavs"] = len(live.picture.sysids())
            result["coverage"] = round(live.picture.progress(time.monotonic()).coverage_frac, 4)
            result["team_rx_kb_s"] = round(
                sum(live.picture.progress(time.monotonic()).traffic_bytes_s.values()) / 1000.0, 1
            )
            result["app_redraws"] = app.redraws
        finally:
            feed.close()
            monitor.close()

    asyncio.run(drive())
    return result


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="skyscout bench gcs", description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=6)
    parser.add_argument("--width", type=int, default=200, help="terminal columns")
    parser.add_argument("--height", type=int, default=60, help="terminal lines")
    parser.add_argument("--redraws", type=int, default=30)
    parser.add_argument("--watch", type=float, default=10.0, help="wall seconds of the CPU measurement")
    parser.add_argument("--no-cpu", action="store_true", help="only the redraw figures")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    endpoint = mavlink_port = process = None
    context = multiprocessing.get_context("spawn")
    stop = context.Event()
    if not args.no_cpu:
        with (
            socket.socket(socket.AF_INET, socket.SOCK_STREAM) as tcp,
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp,
        ):
            tcp.bind(("127.0.0.1", 0))
            udp.bind(("127.0.0.1", 0))
            endpoint, mavlink_port = f"tcp/127.0.0.1:{tcp.getsockname()[1]}", udp.getsockname()[1]
        ready = context.Event()
        process = context.Process(
            target=_publisher, args=(endpoint, mavlink_port, args.agents, ready, stop), daemon=True
        )
        process.start()
        if not ready.wait(30.0):
            raise SystemExit("skyscout bench gcs: the synthetic team did not start")
    try:
        result = _bench_app(
            args.width, args.height, args.agents, args.redraws, args.watch, endpoint, mavlink_port
        )
    finally:
        stop.set()
        if process is not None:
            process.join(10.0)
    result |= {
        "agents": args.agents,
        "map_cells": [BENCH_SPEC.rows, BENCH_SPEC.cols],
        "screen": [args.width, args.height],
        "cores": os.cpu_count(),
        "load_1min": round(os.getloadavg()[0], 2),
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
