"""The vehicle link against nothing (fails fast) and its mission encoding; flights are in SITL tests."""

import asyncio
import math
import time
from dataclasses import replace
from types import SimpleNamespace

import pytest
from mavsdk.plugins.param import ParamError, ParamResult

from companion.mavlink_convert import Pose
from companion.vehicle_link import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_WAYPOINT,
    NoAutopilotError,
    VehicleCommandError,
    VehicleLink,
    Waypoint,
    _Wake,
    interpolate_pose,
    mission_items,
)


def test_a_vehicle_that_never_answers_fails_fast_with_the_url(udp_port):
    url = f"udpin://127.0.0.1:{udp_port}"

    async def connect():
        async with VehicleLink(url, connect_timeout_s=1.0):
            pass

    started = time.monotonic()
    with pytest.raises(NoAutopilotError, match=f"no autopilot answered on {url} within 1 s"):
        asyncio.run(connect())
    assert time.monotonic() - started < 5.0


def test_mission_items_are_a_speed_change_then_waypoints():
    items = mission_items([Waypoint(28.6, -81.2, 120.0), Waypoint(28.601, -81.2005, 120.0)], 10.0, 3.0)
    assert [i.command for i in items] == [MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_WAYPOINT]
    assert [i.seq for i in items] == [0, 1, 2] and items[0].current == 1
    assert items[0].param2 == 10.0
    assert items[2].x == 286010000 and items[2].y == -812005000 and items[2].z == 120.0
    assert items[1].param2 == 3.0 and math.isnan(items[1].param4)


def test_a_sweep_between_two_position_reports_gets_the_pose_interpolated_at_its_time():
    before = Pose(1000, 28.6, -81.2, 150.0, 120.0, (10.0, 0.0, 0.0), 0.0)
    after = Pose(1100, 28.6000090, -81.2, 150.4, 120.4, (10.0, 2.0, 0.0), 10.0)
    pose = interpolate_pose(before, after, 1025)
    assert pose.time_ms == 1025
    assert pose.lat_deg == pytest.approx(28.60000225, abs=1e-9)
    assert pose.relative_alt_m == pytest.approx(120.1) and pose.velocity_ned_m_s[1] == pytest.approx(0.5)
    assert interpolate_pose(before, after, 5000).lat_deg == after.lat_deg  # clamped, never extrapolated


def test_a_mission_uploaded_right_after_a_hold_is_started_though_the_mode_still_reads_mission():
    """The mode telemetry lags a mode command by up to a heartbeat (0.5 s wall)."""
    calls = []

    def plugin(name):
        async def call(*args):
            calls.append(name)
        return call

    link = VehicleLink("udpin://127.0.0.1:0")
    link._action = SimpleNamespace(hold=plugin("hold"))
    link._mission = SimpleNamespace(upload_mission=plugin("upload"), start_mission=plugin("start"))
    link.status = replace(link.status, flight_mode="MISSION")
    point = Waypoint(28.6, -81.2, 20.0)

    async def fly():
        await link.fly_waypoints([point], 8.0, 2.0)  # in MISSION already: no start
        await link.hold()
        await link.fly_waypoints([point], 8.0, 2.0)  # the mode still reads MISSION
        await link.fly_waypoints([point], 8.0, 2.0)

    asyncio.run(fly())
    assert calls == ["upload", "hold", "upload", "start", "upload"]


@pytest.mark.parametrize("timeout_s", [None, 5.0])
def test_a_wait_cancelled_as_its_report_arrives_ends_cancelled(timeout_s):
    """The guard's wait for the next report, cancelled in the loop pass that sets its future (at the
    mission's end): ``asyncio.wait_for`` on Python 3.11 returned instead, the guard looped on, and
    the companion never exited."""

    async def race():
        wake = _Wake()
        waiter = asyncio.create_task(wake.wait(0, timeout_s))
        await asyncio.sleep(0)  # the waiter now awaits its future
        wake.offer(10)
        waiter.cancel()
        with pytest.raises(asyncio.CancelledError):
            await waiter
        assert waiter.cancelled()

    asyncio.run(race())


class _Params:
    """MAVSDK's param plugin as an autopilot with ``values`` answers it; a set in ``refused`` times out."""

    def __init__(self, values: dict, refused: frozenset = frozenset()) -> None:
        self.values, self.refused = dict(values), refused

    async def get_param_float(self, name):
        return self.values[name]

    async def set_param_float(self, name, value):
        if name in self.refused or name not in self.values:
            raise ParamError(ParamResult.TIMEOUT, "set_param_float()", name, value)
        self.values[name] = value


def test_the_climb_speed_raises_the_climb_cap_first_and_flies_without_mpc_z_v_auto_up():
    link = VehicleLink("udpin://0.0.0.0:1")
    link._param = _Params({"MPC_Z_VEL_MAX_UP": 3.0, "MPC_Z_V_AUTO_UP": 3.0})
    asyncio.run(link.set_climb_speed(6.0))
    assert link._param.values == {"MPC_Z_VEL_MAX_UP": 6.0, "MPC_Z_V_AUTO_UP": 6.0}
    link._param = _Params({"MPC_Z_VEL_MAX_UP": 8.0})  # PX4 before 1.14: missions climb at the cap
    asyncio.run(link.set_climb_speed(6.0))
    assert link._param.values == {"MPC_Z_VEL_MAX_UP": 8.0}, "a higher cap is left as it is"
    link._param = _Params({"MPC_Z_VEL_MAX_UP": 3.0}, refused=frozenset({"MPC_Z_VEL_MAX_UP"}))
    with pytest.raises(VehicleCommandError, match=r"set_param_float\(MPC_Z_VEL_MAX_UP\).*TIMEOUT"):
        asyncio.run(link.set_climb_speed(6.0))
