"""`skyscout bench sitl`: real-time factors of the world process, sweep cost, flight figures.

``rtf_N`` is sim seconds per wall second of the whole world process, flat out (no pacing),
with N vehicles each flying a square mission at cruise speed and every stream on: the
default telemetry of both links (sent over UDP to ports nobody listens on: the same sendto
calls, slightly dearer than to a listener as the kernel answers with ICMP), OBSTACLE_DISTANCE
at SIM_RANGE_HZ and the range sweeps behind it. The vehicles are armed, taken off and given
their mission through the autopilot API directly (no client in the loop to steal CPU);
measuring starts once they are cruising. ``sweep_ms`` is the median cost of one 72-beam sweep
at flight altitude over the ``small`` world. The flight figures come from
``sitl.flight_bench.measure()``.

``rtf_1_cpu``/``rtf_6_cpu`` divide by the process's CPU time (``time.process_time``) instead:
on a machine loaded by other work the wall figure measures the queue for a core as much as
the SITL, the CPU figure mostly the SITL (it still varies by ±20 % with cache and frequency
contention). The load average is printed beside them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import statistics
import time

from maps.world import bundled_world, load_world
from sitl import flight_bench
from sitl.mav_enums import FlightMode, MavCmd, MavFrame
from sitl.mission import MissionItem
from sitl.rangefinder import Rangefinder
from sitl.world_process import SitlConfig, WorldProcess

WARMUP_S = 10.0  # sim: arm, take off, start the mission (at 5 s), be on the first leg
MEASURE_S = 60.0  # sim
MISSION_ALT_M = 20.0
SQUARE_M = 80.0


def _free_udp_port_block(count: int) -> int:
    """A base port whose next ``count`` ports are free now (telemetry goes there, unheard)."""
    for _ in range(100):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind(("127.0.0.1", 0))
            base = probe.getsockname()[1]
        if base + count < 65535:
            return base
    raise RuntimeError("no free UDP ports")


def _square_mission(process: WorldProcess, index: int) -> list[MissionItem]:
    slot = process.slots[index]
    north0, east0, _ = slot.origin_ned_m
    corners = [(SQUARE_M, 0.0), (SQUARE_M, SQUARE_M), (0.0, SQUARE_M), (0.0, 0.0)] * 3
    items = []
    for seq, (north_m, east_m) in enumerate(corners):
        lat_e7, lon_e7 = process.geo.lat_lon_e7(north0 + 5.0 + north_m, east0 + east_m - SQUARE_M / 2)
        items.append(
            MissionItem(
                seq=seq,
                frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
                command=MavCmd.NAV_WAYPOINT,
                param2=2.0,
                x=lat_e7,
                y=lon_e7,
                z=MISSION_ALT_M + 2.0 * index,
            )
        )
    return items


def real_time_factor(vehicles: int, measure_s: float = MEASURE_S) -> dict:
    """Flat-out sim seconds per wall second (``rtf``) and per CPU second of this process
    (``rtf_cpu``) with ``vehicles`` flying missions."""
    base = _free_udp_port_block(vehicles + 1)
    config = SitlConfig(
        world=bundled_world("small"),
        vehicles=vehicles,
        speedup=math.inf,
        companion_port_base=base,
        gcs_port=base + vehicles,
    )
    process = WorldProcess(config)
    try:
        nan = math.nan
        for index, slot in enumerate(process.slots):
            slot.autopilot.handle_command(MavCmd.COMPONENT_ARM_DISARM, (1.0, nan), 0.0)
            slot.autopilot.handle_command(MavCmd.NAV_TAKEOFF, (nan,) * 6 + (nan,), 0.0)
            slot.autopilot.set_mission(_square_mission(process, index))
        process.run_for(5.0)
        for slot in process.slots:
            slot.autopilot.handle_command(MavCmd.MISSION_START, (0.0, 0.0), process.clock.now_s)
        process.run_for(WARMUP_S - 5.0)
        modes = {slot.autopilot.mode for slot in process.slots}
        start_wall_s, start_cpu_s = time.perf_counter(), time.process_time()
        process.run_for(measure_s)
        wall_s = time.perf_counter() - start_wall_s
        cpu_s = time.process_time() - start_cpu_s
        return {
            "rtf": measure_s / wall_s,
            "rtf_cpu": measure_s / cpu_s,
            "in_mission": modes == {FlightMode.AUTO_MISSION},
            "crashed": sum(slot.crashed for slot in process.slots),
        }
    finally:
        process.close()


def sweep_ms(repeats: int = 2000) -> float:
    world = load_world(bundled_world("small"))
    rangefinder = Rangefinder(world, seed=1)
    x_m, y_m = world.base_xy_m
    alt_m = world.flight_altitude_m - 5.0
    times = []
    for i in range(repeats):
        start = time.perf_counter()
        rangefinder.sweep(x_m + (i % 50), y_m - (i % 70) * 3.0, alt_m)
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1000.0


def measure(measure_s: float = MEASURE_S) -> dict:
    one = real_time_factor(1, measure_s)
    six = real_time_factor(6, measure_s)
    figures = {
        "rtf_1": round(one["rtf"], 1),
        "rtf_6": round(six["rtf"], 1),
        "rtf_1_cpu": round(one["rtf_cpu"], 1),
        "rtf_6_cpu": round(six["rtf_cpu"], 1),
        "rtf_workload": "vehicles flying square missions at MPC_XY_CRUISE, all default streams + sweeps on",
        "rtf_vehicles_in_mission": one["in_mission"] and six["in_mission"],
        "sweep_ms": round(sweep_ms(), 4),
    }
    figures.update(flight_bench.measure())
    figures["load_avg_1min"] = round(os.getloadavg()[0], 2)  # the machine is shared: read the factors with it
    return figures


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="skyscout bench sitl", description=__doc__.splitlines()[0])
    parser.add_argument("--measure-s", type=float, default=MEASURE_S, help="sim seconds timed per factor")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    print(json.dumps(measure(args.measure_s)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
