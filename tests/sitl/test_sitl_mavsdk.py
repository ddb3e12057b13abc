"""MAVSDK 4.x (asyncio) flies a whole mission against `skyscout sitl` run as a real process.

The bar of issue 2: discover, read telemetry, arm, take off, upload a 5-waypoint mission, watch
its progress to the end, RTL, land, disarm — over real UDP, at speed-up 20.
"""

from __future__ import annotations

import asyncio
import math
import os
import signal
import subprocess
import sys
import time

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission import MissionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.mission import MissionItem, MissionPlan
from mavsdk.plugins.offboard import PositionNedYaw
from mavsdk.plugins.telemetry import FlightMode

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(120)]

SPEEDUP = 20.0
TAKEOFF_ALT_M = 10.0
LEG_M = 25.0


def start_sitl(companion_port: int, gcs_port: int, *extra: str) -> subprocess.Popen:
    command = [
        sys.executable, "-m", "sitl.cli", "--world", "small", "--speedup", str(SPEEDUP),
        "--companion-port-base", str(companion_port), "--gcs-port", str(gcs_port),
        "--param", "RTL_RETURN_ALT=15", *extra,
    ]  # fmt: skip
    return subprocess.Popen(command, stderr=subprocess.PIPE, text=True, env={**os.environ, "MAVLINK20": "1"})


def stop_sitl(process: subprocess.Popen) -> tuple[int, str]:
    """SIGTERM, then the exit code and stderr (a clean shutdown exits 0)."""
    process.send_signal(signal.SIGTERM)
    try:
        _, stderr = process.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        process.kill()
        _, stderr = process.communicate()
    return process.returncode, stderr


async def wait_for(predicate, timeout_s: float, what: str, period_s: float = 0.1):
    """Poll an async ``predicate`` until it returns a truthy value (wall time)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = await predicate()
        if value:
            return value
        await asyncio.sleep(period_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def offset_deg(lat_deg: float, north_m: float, east_m: float) -> tuple[float, float]:
    return north_m / 111_000.0, east_m / (111_000.0 * math.cos(math.radians(lat_deg)))


async def fly_mission(port: int) -> dict:
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await mavsdk.first_autopilot(timeout_s=15.0)
        assert system is not None, "MAVSDK did not discover the autopilot"
        telemetry, action, mission = TelemetryAsync(system), ActionAsync(system), MissionAsync(system)

        home = await wait_for(lambda: _known(telemetry.home), 10, "home position")
        start = await wait_for(lambda: _known(telemetry.position), 10, "position")
        assert abs(start.latitude_deg - home.latitude_deg) < 1e-4
        assert abs(start.relative_altitude_m) < 0.5
        assert not await telemetry.in_air()
        health = await wait_for(_healthy(telemetry), 10, "health all ok")
        assert health.is_armable and health.is_global_position_ok and health.is_home_position_ok

        await action.set_takeoff_altitude(TAKEOFF_ALT_M)
        await action.arm()
        assert await wait_for(telemetry.armed, 5, "armed")
        await action.takeoff()
        await wait_for(lambda: _above(telemetry, TAKEOFF_ALT_M - 1.0), 20, f"takeoff to {TAKEOFF_ALT_M} m")

        lat0, lon0 = home.latitude_deg, home.longitude_deg
        corners = [(0, 0), (LEG_M, 0), (LEG_M, LEG_M), (0, LEG_M), (LEG_M / 2, -LEG_M / 2)]  # north, east [m]
        items = []
        for north_m, east_m in corners:
            dlat, dlon = offset_deg(lat0, north_m + 5.0, east_m)  # the base is near the south edge
            items.append(
                MissionItem(
                    latitude_deg=lat0 + dlat,
                    longitude_deg=lon0 + dlon,
                    relative_altitude_m=15.0,
                    speed_m_s=8.0,
                    is_fly_through=True,
                    acceptance_radius_m=2.0,
                )
            )
        await mission.upload_mission(MissionPlan(items))
        downloaded = await mission.download_mission()
        assert len(downloaded.mission_items) == 5
        assert abs(downloaded.mission_items[2].latitude_deg - items[2].latitude_deg) < 1e-6

        await mission.start_mission()
        progress_seen = []

        async def finished():
            progress = await mission.mission_progress()
            progress_seen.append((progress.current, progress.total))
            return await mission.is_mission_finished()

        await wait_for(finished, 40, "mission finished", period_s=0.2)
        await action.return_to_launch()
        await wait_for(lambda: _landed(telemetry), 40, "landed after RTL")
        await wait_for(lambda: _disarmed(telemetry), 15, "auto-disarm")
        end = await telemetry.position()
        return {"progress": progress_seen, "end": end, "home": home}
    finally:
        mavsdk.destroy()


async def _known(getter):
    """The value once it holds a real latitude (MAVSDK answers NaN before the first message)."""
    value = await getter()
    return value if math.isfinite(value.latitude_deg) else None


def _healthy(telemetry):
    async def check():
        health = await telemetry.health()
        return (
            health
            if health.is_armable and health.is_global_position_ok and health.is_home_position_ok
            else None
        )

    return check


async def _above(telemetry, alt_m: float) -> bool:
    return (await telemetry.position()).relative_altitude_m > alt_m


async def _landed(telemetry) -> bool:
    return not await telemetry.in_air()


async def _disarmed(telemetry) -> bool:
    return not await telemetry.armed()


def test_mavsdk_flies_a_mission_end_to_end(port_block):
    companion_port = port_block(1)
    gcs_port = port_block(1)
    process = start_sitl(companion_port, gcs_port)
    try:
        result = asyncio.run(fly_mission(companion_port))
    finally:
        code, stderr = stop_sitl(process)
    assert code == 0, stderr
    totals = {total for _, total in result["progress"]}
    assert max(totals) >= 5  # MAVSDK adds DO_CHANGE_SPEED items when a speed is set
    currents = [current for current, _ in result["progress"]]
    assert currents == sorted(currents) and currents[-1] == max(totals)
    end, home = result["end"], result["home"]
    north_m = (end.latitude_deg - home.latitude_deg) * 111_000.0
    east_m = (end.longitude_deg - home.longitude_deg) * 111_000.0 * math.cos(math.radians(home.latitude_deg))
    assert math.hypot(north_m, east_m) < 3.0, "RTL should land near home"


async def fly_offboard(port: int) -> tuple[object, object]:
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await mavsdk.first_autopilot(timeout_s=15.0)
        assert system is not None
        telemetry, action, offboard = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
        await wait_for(_healthy(telemetry), 10, "health all ok")
        await action.set_takeoff_altitude(8.0)
        await action.arm()
        await action.takeoff()
        await wait_for(lambda: _above(telemetry, 7.0), 20, "takeoff")
        await offboard.set_position_ned(
            PositionNedYaw(10.0, 5.0, -8.0, 0.0)
        )  # MAVSDK streams it at 20 Hz wall
        await offboard.start()

        async def arrived():
            ned = (await telemetry.position_velocity_ned()).position
            return math.dist((ned.north_m, ned.east_m, ned.down_m), (10.0, 5.0, -8.0)) < 1.0

        await wait_for(arrived, 15, "the offboard target")
        await asyncio.sleep(1.0)  # 20 s of sim time on a wall-time stream: no loss failsafe
        mode = await telemetry.flight_mode()
        await offboard.stop()
        return mode, await telemetry.in_air()
    finally:
        mavsdk.destroy()


def test_mavsdk_offboard_position_control_at_speedup(port_block):
    companion_port, gcs_port = port_block(1), port_block(1)
    process = start_sitl(companion_port, gcs_port)
    try:
        mode, in_air = asyncio.run(fly_offboard(companion_port))
    finally:
        code, stderr = stop_sitl(process)
    assert code == 0, stderr
    assert mode == FlightMode.OFFBOARD and in_air
