"""Mission items: validation results, whole-mission checks, and the navigator's bookkeeping."""

from __future__ import annotations

import math

import pytest

from maps.geo import GeoFrame
from sitl.mav_enums import MavCmd, MavFrame, MavMissionResult, MissionState
from sitl.mission import (
    MAX_MISSION_ITEMS,
    Mission,
    MissionCurrentChanged,
    MissionItem,
    MissionItemReached,
    MissionRejected,
    NavAction,
    NavContext,
    Navigator,
    SpeedRequested,
    validate_item,
)

GEO = GeoFrame(28.6024, -81.2001, 30.0)
CTX = NavContext(GEO, home_alt_amsl_m=30.0, takeoff_alt_m=2.5, acceptance_radius_m=10.0, alt_acceptance_m=0.8)
REL = MavFrame.GLOBAL_RELATIVE_ALT_INT


def at(north_m: float, east_m: float) -> tuple[int, int]:
    lat, lon, _ = GEO.geodetic_from_ned(north_m, east_m, 0.0)
    return round(lat * 1e7), round(lon * 1e7)


def waypoint(seq, north_m, east_m, alt_m=20.0, hold_s=0.0, radius_m=0.0, **fields) -> MissionItem:
    x, y = at(north_m, east_m)
    return MissionItem(
        seq, REL, MavCmd.NAV_WAYPOINT, param1=hold_s, param2=radius_m, x=x, y=y, z=alt_m, **fields
    )


def speed(seq, speed_m_s) -> MissionItem:
    return MissionItem(seq, MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, param1=1.0, param2=speed_m_s)


def test_supported_items_are_accepted():
    items = [
        MissionItem(0, REL, MavCmd.NAV_TAKEOFF, z=math.nan),
        waypoint(1, 10, 0, hold_s=math.nan, radius_m=math.nan),
        speed(2, 8.0),
        MissionItem(3, REL, MavCmd.NAV_LOITER_TIME, param1=5.0, x=at(0, 10)[0], y=at(0, 10)[1], z=20.0),
        MissionItem(4, MavFrame.MISSION, MavCmd.NAV_RETURN_TO_LAUNCH),
        MissionItem(5, MavFrame.GLOBAL_INT, MavCmd.NAV_LAND),
        MissionItem(6, MavFrame.GLOBAL, MavCmd.NAV_WAYPOINT, x=at(1, 1)[0], y=at(1, 1)[1], z=50.0),
    ]
    assert [validate_item(item) for item in items] == [MavMissionResult.ACCEPTED] * len(items)
    assert len(Mission.of(items)) == 7


@pytest.mark.parametrize(
    ("item", "result"),
    [
        (MissionItem(0, REL, 183), MavMissionResult.UNSUPPORTED),  # DO_SET_SERVO
        (MissionItem(0, REL, MavCmd.NAV_WAYPOINT, mission_type=1), MavMissionResult.UNSUPPORTED),
        (MissionItem(0, MavFrame.LOCAL_NED, MavCmd.NAV_WAYPOINT), MavMissionResult.UNSUPPORTED_FRAME),
        (MissionItem(0, MavFrame.MISSION, MavCmd.NAV_WAYPOINT), MavMissionResult.UNSUPPORTED_FRAME),
        (MissionItem(0, 99, MavCmd.NAV_LAND), MavMissionResult.UNSUPPORTED_FRAME),
        (MissionItem(0, REL, MavCmd.NAV_WAYPOINT, x=900_000_001), MavMissionResult.INVALID_PARAM5_X),
        (MissionItem(0, REL, MavCmd.NAV_WAYPOINT, y=-1_800_000_001), MavMissionResult.INVALID_PARAM6_Y),
        (MissionItem(0, REL, MavCmd.NAV_WAYPOINT, z=math.nan), MavMissionResult.INVALID_PARAM7),
        (MissionItem(0, REL, MavCmd.NAV_WAYPOINT, z=math.inf), MavMissionResult.INVALID_PARAM7),
        (MissionItem(0, REL, MavCmd.NAV_TAKEOFF, z=-3.0), MavMissionResult.INVALID_PARAM7),
        (MissionItem(0, REL, MavCmd.NAV_WAYPOINT, param1=-1.0), MavMissionResult.INVALID_PARAM1),
        (MissionItem(0, REL, MavCmd.NAV_WAYPOINT, param2=-5.0), MavMissionResult.INVALID_PARAM2),
        (MissionItem(0, REL, MavCmd.NAV_LOITER_TIME, param1=math.nan), MavMissionResult.INVALID_PARAM1),
        (MissionItem(0, 2, MavCmd.DO_CHANGE_SPEED, param1=7.0, param2=5.0), MavMissionResult.INVALID_PARAM1),
        (
            MissionItem(0, 2, MavCmd.DO_CHANGE_SPEED, param1=1.0, param2=math.nan),
            MavMissionResult.INVALID_PARAM2,
        ),
        (MissionItem(0, 2, MavCmd.DO_CHANGE_SPEED, param1=1.0, param2=0.0), MavMissionResult.INVALID_PARAM2),
    ],
)
def test_each_bad_item_gets_its_specific_error(item, result):
    assert validate_item(item) is result
    with pytest.raises(MissionRejected) as error:
        Mission.of([item])
    assert error.value.result is result
    assert error.value.seq == 0


def test_a_mission_checks_sequence_numbers_and_size():
    with pytest.raises(MissionRejected) as error:
        Mission.of([waypoint(0, 0, 0), waypoint(2, 1, 1)])
    assert (error.value.result, error.value.seq) == (MavMissionResult.INVALID_SEQUENCE, 1)
    with pytest.raises(MissionRejected) as error:
        Mission.of([speed(i, 5.0) for i in range(MAX_MISSION_ITEMS + 1)])
    assert error.value.result is MavMissionResult.NO_SPACE


def test_the_current_flag_chooses_the_start_item():
    mission = Mission.of([waypoint(0, 0, 0), waypoint(1, 10, 0, current=1), waypoint(2, 20, 0)])
    assert mission.start_seq == 1
    assert Navigator(mission).current == 1


def test_navigator_states_and_events_through_a_mission():
    mission = Mission.of([waypoint(0, 0, 50), speed(1, 9.0), waypoint(2, 0, 100)])
    nav = Navigator(mission)
    assert nav.state is MissionState.NOT_STARTED
    assert nav.update((0.0, 0.0, -20.0), 0.0, CTX) is None  # not started: nothing to fly
    assert nav.start()
    target = nav.update((0.0, 0.0, -20.0), 0.0, CTX)
    assert target.action is NavAction.GOTO and target.seq == 0
    assert target.position_ned_m == pytest.approx((0.0, 50.0, -20.0), abs=0.02)
    assert not target.stop  # waypoint 2 follows: pass through
    nav.drain_events()
    target = nav.update((0.0, 45.0, -20.0), 1.0, CTX)  # within 10 m: reached; the DO item at once
    assert target.seq == 2 and target.stop
    events = nav.drain_events()
    assert MissionItemReached(0) in events and MissionItemReached(1) in events
    assert SpeedRequested(1, 9.0) in events
    assert nav.update((0.0, 99.0, -20.3), 2.0, CTX) is None
    events = nav.drain_events()
    assert MissionItemReached(2) in events
    assert MissionCurrentChanged(2, 3, MissionState.COMPLETE) in events
    assert nav.state is MissionState.COMPLETE and nav.current == 2


def test_hold_time_delays_reaching_and_the_altitude_must_match():
    nav = Navigator(Mission.of([waypoint(0, 0, 0, alt_m=20.0, hold_s=3.0)]))
    nav.start()
    assert nav.update((0.0, 0.0, -10.0), 0.0, CTX).holding is False  # 10 m low: not there
    assert nav.update((0.0, 0.0, -20.0), 1.0, CTX).holding is True
    assert nav.update((0.0, 0.0, -20.0), 3.9, CTX).holding is True
    assert nav.update((0.0, 0.0, -20.0), 4.0, CTX) is None
    assert nav.state is MissionState.COMPLETE


def test_takeoff_without_altitude_uses_the_default_and_land_waits_for_the_autopilot():
    mission = Mission.of(
        [MissionItem(0, REL, MavCmd.NAV_TAKEOFF, z=math.nan), MissionItem(1, REL, MavCmd.NAV_LAND)]
    )
    nav = Navigator(mission)
    nav.start()
    target = nav.update((3.0, 4.0, 0.0), 0.0, CTX)
    assert target.action is NavAction.TAKEOFF
    assert target.position_ned_m == pytest.approx((3.0, 4.0, -2.5))
    target = nav.update((3.0, 4.0, -2.0), 1.0, CTX)
    assert target.action is NavAction.LAND and target.position_ned_m[:2] == pytest.approx((3.0, 4.0))
    assert nav.update((3.0, 4.0, 0.0), 9.0, CTX).action is NavAction.LAND  # landing is reported, not guessed
    nav.complete_current()
    assert nav.state is MissionState.COMPLETE


def test_replacing_restarts_and_keeps_an_active_mission_active():
    nav = Navigator(Mission.of([waypoint(0, 0, 0), waypoint(1, 50, 0), waypoint(2, 100, 0)]))
    nav.start()
    nav.update((0.0, 0.0, -20.0), 0.0, CTX)
    assert nav.current == 1
    nav.replace(Mission.of([waypoint(0, 0, 200), waypoint(1, 0, 300)]))
    assert (nav.current, nav.state) == (0, MissionState.ACTIVE)
    nav.pause()
    assert nav.state is MissionState.PAUSED
    nav.replace(Mission())
    assert nav.state is MissionState.NO_MISSION
    assert not nav.start()


def test_set_current_rejects_unknown_items_and_a_complete_mission_restarts_from_zero():
    nav = Navigator(Mission.of([waypoint(0, 0, 0), waypoint(1, 0, 30)]))
    assert not nav.set_current(2) and not nav.set_current(-1)
    assert nav.set_current(1)
    nav.start()
    assert nav.update((0.0, 30.0, -20.0), 0.0, CTX) is None
    assert nav.state is MissionState.COMPLETE
    nav.start()
    assert (nav.current, nav.state) == (0, MissionState.ACTIVE)
