"""The vehicle link against nothing (fails fast) and its mission encoding; flights are in SITL tests."""

import asyncio
import math
import time

import pytest

from companion.vehicle_link import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_WAYPOINT,
    NoAutopilotError,
    VehicleLink,
    Waypoint,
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
