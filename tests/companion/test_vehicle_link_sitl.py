"""The vehicle link against `skyscout sitl` run as a real process: MAVSDK 4.x over real UDP.

One flight covers what the companion relies on: discovery (vehicle 0, system id 1, which a
link borrowing MAVSDK's companion id would never reach), telemetry on the autopilot's clock,
sweeps paired with the pose at their timestamp, arm and take-off, the climb speed set and flown
as a mission to cruise altitude, a waypoint mission flown to its end, a speed change in flight,
a replacement mission while one is active, TIMESYNC probes of the link's lag, hold, RTL and land.
"""

from __future__ import annotations

import asyncio
import math
import time

import numpy as np
import pytest

from companion.vehicle_link import UNUSED_STREAMS, VehicleLink, Waypoint
from maps.geo import GeoFrame

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(90)]

SPEEDUP = 20.0
ALT_M = 25.0
LIFT_OFF_M = 3.0  # as the companion's executor: lift off, then climb to cruise as a mission
CLIMB_M_S = 6.0


async def until(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        await asyncio.sleep(0.05)


def ground_speed(link: VehicleLink) -> float:
    return math.hypot(*link.status.pose.velocity_ned_m_s[:2])


async def fly(url: str) -> dict:
    link = VehicleLink(url, connect_timeout_s=15.0)
    async with link:
        await until(lambda: link.status.pose is not None and link.status.landed_state == "ON_GROUND",
                    10, "telemetry")
        first_ms = link.now_ms
        await asyncio.sleep(0.5)
        clock_advance_ms = link.now_ms - first_ms
        home = link.status.pose
        await link.arm()
        await link.takeoff(LIFT_OFF_M)
        await until(lambda: link.status.pose.relative_alt_m > LIFT_OFF_M - 0.5 and link.status.in_air,
                    20, "take-off")
        await link.set_climb_speed(CLIMB_M_S)
        await link.fly_waypoints([Waypoint(home.lat_deg, home.lon_deg, ALT_M)], 8.0, 2.0)
        climb_m_s = 0.0

        def climbed() -> bool:
            nonlocal climb_m_s
            climb_m_s = max(climb_m_s, -link.status.pose.velocity_ned_m_s[2])
            return link.mission_finished and link.status.pose.relative_alt_m > ALT_M - 1.0

        await until(climbed, 20, "the climb to cruise")

        def answered() -> bool:  # the link paces the requests: one a second of the autopilot's clock
            link.probe_lag()
            return link.lag.answered >= 5

        await until(answered, 10, "answers to TIMESYNC requests")
        frame = GeoFrame(home.lat_deg, home.lon_deg, home.alt_amsl_m)
        far = frame.geodetic_from_ned(40.0, 30.0)
        await link.fly_waypoints([Waypoint(far[0], far[1], ALT_M)], 8.0, 2.0)
        assert not link.mission_finished  # the counters start over with the upload
        await until(lambda: link.status.flight_mode == "MISSION", 5, "mission mode")
        await until(lambda: ground_speed(link) > 6.0, 5, "the mission's speed")
        await link.set_speed(3.0)  # the speed governor's command, mid-mission
        await until(lambda: ground_speed(link) < 3.3, 5, "the mission to slow down")
        slow = link.status.pose
        slow_ned = frame.ned_from_geodetic(slow.lat_deg, slow.lon_deg, slow.alt_amsl_m)
        left_m = math.hypot(40.0 - slow_ned[0], 30.0 - slow_ned[1])  # slowed mid-leg, not on arrival
        back = frame.geodetic_from_ned(0.0, 10.0)
        await link.fly_waypoints([Waypoint(back[0], back[1], ALT_M)], 8.0, 2.0)  # replace it mid-flight
        await until(lambda: link.mission_finished, 30, "the replacement mission to finish")
        end = link.status.pose
        north_m, east_m, _ = frame.ned_from_geodetic(end.lat_deg, end.lon_deg, end.alt_amsl_m)
        sweeps = link.drain_sweeps()
        await link.hold()
        await until(lambda: link.status.flight_mode == "HOLD", 5, "hold")
        await link.return_to_launch()
        await until(lambda: link.status.flight_mode == "RETURN_TO_LAUNCH", 5, "RTL")
        await link.land()
        await until(lambda: not link.status.in_air, 30, "landing")
        return {"clock_advance_ms": clock_advance_ms, "end_ne_m": (north_m, east_m), "sweeps": sweeps,
                "rejected": link.counters.rejected, "slowed_with_m_left": left_m,
                "stopped_streams": link.stopped_streams, "climb_m_s": climb_m_s,
                "lag_answers": link.lag.answered, "longest_lag_ms": link.lag.longest_ms}


def test_the_link_flies_a_replaced_mission_and_pairs_sweeps_with_poses(port_block, sitl_on_small):
    companion_port, gcs_port = port_block(1), port_block(1)
    sitl_on_small(companion_port, gcs_port, SPEEDUP)
    result = asyncio.run(fly(f"udpin://127.0.0.1:{companion_port}"))
    # "now" is the autopilot's clock: 0.5 s wall at speed-up 20 is about 10 s of it
    assert 5_000 < result["clock_advance_ms"] < 15_000
    north_m, east_m = result["end_ne_m"]
    assert math.hypot(north_m - 0.0, east_m - 10.0) < 4.0, "the replacement mission, not the first, was flown"
    assert result["slowed_with_m_left"] > 20.0, "DO_CHANGE_SPEED slowed the leg being flown"
    sweeps = result["sweeps"]
    assert len(sweeps) > 50
    paired = sum(sweep.time_ms == pose.time_ms for sweep, pose in sweeps)
    assert paired >= 0.9 * len(sweeps), "sweeps carry the pose interpolated at their own timestamp"
    for sweep, _ in sweeps:
        assert sweep.distances_m.shape == (72,) and sweep.max_m > 0
        readings = sweep.distances_m[~np.isnan(sweep.distances_m)]
        assert ((readings >= sweep.min_m) & ((readings <= sweep.max_m) | np.isinf(readings))).all()
    assert result["climb_m_s"] == pytest.approx(CLIMB_M_S, abs=0.5), "the mission climbed at the speed set"
    assert result["rejected"] == 0, "MAVSDK's own TIMESYNC answers are not ours, and not bad either"
    assert result["lag_answers"] >= 5, "the autopilot answered the TIMESYNC requests"
    assert 0 <= result["longest_lag_ms"] < 5_000, "the lag is the autopilot's clock against the pose in hand"
    assert result["stopped_streams"] == UNUSED_STREAMS, "the autopilot stopped the streams nothing reads"
