"""The speed governor: a vehicle at the allowed speed can react and stop before the nearest known wall."""

from __future__ import annotations

import asyncio
import itertools
import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

from companion.executor import Executor, Flight, Situation
from companion.mapping_planner import MappingPlanner, Plan, ReplanReason
from companion.missions.mapping import FlyToGoal
from companion.speed_governor import SpeedGovernor, SpeedLimits, stopping_distance_m, stopping_speed_m_s
from companion.vehicle_link import VehicleCommandError
from maps.allocation import Allocation
from maps.geo import GeoFrame
from maps.grid import GridSpec
from maps.team_mapping import Decision, MappingParams, Status


@pytest.mark.parametrize("distance_m", [0.5, 5.0, 12.0, 40.0])
def test_the_stopping_speed_reacts_and_stops_exactly_within_the_distance(distance_m):
    limits = SpeedLimits(cruise_m_s=10.0)
    speed = stopping_speed_m_s(distance_m, limits.reaction_s, limits.braking_m_s2)
    assert stopping_distance_m(speed, limits.reaction_s, limits.braking_m_s2) == pytest.approx(distance_m)


def test_no_distance_allows_no_speed_and_no_wall_any():
    assert stopping_speed_m_s(0.0, 1.0, 4.0) == 0.0
    assert stopping_speed_m_s(math.inf, 1.0, 4.0) == math.inf


@pytest.mark.parametrize("clearance_m", [3.0, 8.0, 10.0, 12.0, 15.0, 19.0])
def test_the_allowed_speed_stops_the_vehicle_short_of_the_wall(clearance_m):
    limits = SpeedLimits(cruise_m_s=10.0)
    allowed = SpeedGovernor(limits).allowed_m_s(clearance_m)
    assert allowed < limits.cruise_m_s
    assert allowed == int(allowed), "whole steps"
    if allowed > limits.min_m_s:
        stopping_m = stopping_distance_m(allowed, limits.reaction_s, limits.braking_m_s2)
        assert stopping_m <= clearance_m - limits.buffer_m


def test_open_country_is_flown_at_cruise_and_a_canyon_slowly():
    governor = SpeedGovernor(SpeedLimits(cruise_m_s=10.0))
    assert governor.allowed_m_s(math.inf) == 10.0
    assert governor.allowed_m_s(20.0) == 10.0
    assert governor.allowed_m_s(10.0) == 5.0  # 10 m short of a canyon's end wall
    assert governor.allowed_m_s(1.0) == 2.0  # never below the floor: the vehicle must still leave


def test_the_governor_slows_at_once_and_speeds_up_only_clear_of_the_step():
    governor = SpeedGovernor(SpeedLimits(cruise_m_s=10.0))
    assert governor.update(100.0) is None  # cruise is what a mission starts with
    assert governor.update(10.0) == 5.0
    assert governor.update(10.0) is None  # one command per change
    assert governor.update(11.0) is None  # 6 m/s would be allowed here, but only just
    assert governor.update(13.0) == 6.0
    assert governor.update(5.0) == 2.0
    assert governor.update(40.0) == 10.0
    assert governor.speed_m_s == 10.0


def test_bad_limits_are_refused_by_name():
    with pytest.raises(ValueError, match="braking_m_s2"):
        SpeedLimits(cruise_m_s=10.0, braking_m_s2=0.0)
    with pytest.raises(ValueError, match="buffer_m"):
        SpeedLimits(cruise_m_s=10.0, buffer_m=-1.0)


def pose_moving(velocity_ned_m_s, time_ms: int = 0) -> SimpleNamespace:
    """A reported pose at the frame's origin (the executor measures uploads between two of them)."""
    return SimpleNamespace(velocity_ned_m_s=velocity_ned_m_s, time_ms=time_ms, lat_deg=28.6, lon_deg=-81.2,
                           alt_amsl_m=50.0)


class RecordingLink:
    """The vehicle link's speed and mission calls, recorded; ``refuse`` makes the next ones fail."""

    def __init__(self, velocity_ned_m_s=None):
        self.speeds, self.missions, self.refuse = [], [], False
        pose = None if velocity_ned_m_s is None else pose_moving(velocity_ned_m_s)
        self.status = SimpleNamespace(pose=pose)

    async def set_speed(self, speed_m_s):
        if self.refuse:
            raise VehicleCommandError("set_current_speed()", "DENIED")
        self.speeds.append(speed_m_s)

    async def fly_waypoints(self, waypoints, speed_m_s, acceptance_m):
        self.missions.append(speed_m_s)


def governed(link: RecordingLink) -> Executor:
    planner = MappingPlanner(GridSpec(60, 60, 1.0), own_id=0, params=MappingParams(sensor_range_m=8.0))
    flight = Flight(GeoFrame(28.6, -81.2, 30.0), 20.0, 10.0, 1.0, (5.5, 5.5), 1.0)
    return Executor(link, planner, flight, announce=lambda intent: None, own_id=0)


def at(now_ms: int, log_odds: np.ndarray) -> Situation:
    return Situation(now_ms, (20.5, 30.5), log_odds, [])


OPEN = np.full((60, 60), -2.0, dtype=np.float32)


def test_the_executor_commands_each_new_speed_once_and_flies_missions_at_it():
    """Against a recording link: near a wall the speed goes down, and the next upload keeps it."""
    link = RecordingLink()  # no pose yet: every wall counts
    executor = governed(link)
    walled = OPEN.copy()
    walled[30, 30] = 3.0  # 10 m east: 5 m/s

    async def fly():
        await executor.govern_speed(at(0, OPEN))
        link.refuse = True
        await executor.govern_speed(at(500, walled))  # refused: tried again next time
        link.refuse = False
        await executor.govern_speed(at(1_000, walled))
        await executor.govern_speed(at(1_500, walled))
        await executor._fly(((30.5, 30.5),), 1.0, (20.5, 30.5))
        await executor.govern_speed(at(2_000, OPEN))

    asyncio.run(fly())
    assert link.speeds == [5.0, 10.0]
    assert link.missions == [5.0], "an upload near the wall keeps the governed speed"
    assert executor.state.failures == 1
    assert executor.state.slowed_ms == 1_000


def test_a_wall_beside_the_flight_does_not_slow_it_one_ahead_does():
    beside, ahead = OPEN.copy(), OPEN.copy()
    beside[30, 30] = 3.0  # 10 m east
    ahead[20, 20] = 3.0  # 10 m north
    for log_odds, expected in ((beside, []), (ahead, [5.0])):
        link = RecordingLink(velocity_ned_m_s=(10.0, 0.0, 0.0))  # flying north
        asyncio.run(governed(link).govern_speed(at(0, log_odds)))
        assert link.speeds == expected


def test_a_speed_the_guard_set_during_an_upload_is_commanded_after_it():
    """The new mission's DO_CHANGE_SPEED item is the speed at the upload's start; the guard may have
    slowed the vehicle meanwhile, and that must win."""
    link = RecordingLink()
    executor = governed(link)
    walled = OPEN.copy()
    walled[30, 30] = 3.0  # 10 m east: 5 m/s

    async def slow_upload(waypoints, speed_m_s, acceptance_m):
        link.missions.append(speed_m_s)
        await executor.govern_speed(at(0, walled))  # the guard's check, while the upload runs

    link.fly_waypoints = slow_upload
    asyncio.run(executor._fly(((30.5, 30.5),), 1.0, (20.5, 30.5)))
    assert link.missions == [10.0]
    assert link.speeds == [5.0, 5.0], "once by the guard, once more after the upload"


def test_a_decision_runs_in_a_worker_thread_beside_the_event_loop():
    """While ``replan`` decides, the loop's other tasks (the guard) keep running."""
    link = RecordingLink(velocity_ned_m_s=(0.0, 0.0, 0.0))
    executor = governed(link)
    intents = []
    executor.announce = intents.append

    def slow_select(*args, **kwargs):
        time.sleep(0.3)
        return SimpleNamespace(status=Status.DONE, reason="nothing left")

    executor.planner.select = slow_select

    async def fly():
        ticks = 0

        async def guard():
            nonlocal ticks
            while True:
                await asyncio.sleep(0.01)
                ticks += 1

        task = asyncio.create_task(guard())
        await executor.replan(at(0, OPEN), ReplanReason.STALE)
        task.cancel()
        return ticks

    assert asyncio.run(fly()) >= 10
    assert [intent.goal_xy_m for intent in intents] == [None], "the lost claim is announced"


class HoldingLink(RecordingLink):
    """A recording link that also records hold commands and the uploaded routes' first points."""

    def __init__(self):
        super().__init__(velocity_ned_m_s=(0.0, 0.0, 0.0))
        self.holds, self.routes = 0, []

    async def hold(self):
        self.holds += 1

    async def fly_waypoints(self, waypoints, speed_m_s, acceptance_m):
        self.routes.append(len(waypoints))


def planned(executor: Executor, waypoints) -> None:
    goal = waypoints[-1]
    decision = Decision(Status.GO, "test", goal, tuple(waypoints), Allocation(0, goal, 8.0, 60_000, 1.0))
    executor.planner.plan = Plan(7, decision, made_ms=0)


def test_a_route_decided_further_back_is_flown_from_its_waypoint_nearest_the_vehicle():
    link = HoldingLink()
    executor = governed(link)
    planned(executor, [(20.5, 20.5), (40.5, 20.5), (40.5, 50.5)])
    moved_on = Situation(3_000, (38.5, 22.5), OPEN, [])  # the decision took 3 s of sim time
    asyncio.run(executor._fly_to_goal(FlyToGoal(20.0, 10.0), moved_on))
    assert link.routes == [2], "the waypoint already passed is not flown back to"
    assert executor.state.path_xy_m == ((40.5, 20.5), (40.5, 50.5))
    assert executor.state.flown_plan_id == 7


def test_a_route_on_a_lane_starts_past_what_the_vehicle_flies_during_the_last_uploads():
    """An upload of 2 s sim at 10 m/s: the next route leaves out the lane's waypoints within 20 m,
    which the vehicle flies past on its old mission while the new one is uploaded."""
    link = HoldingLink()
    link.status.pose = pose_moving((0.0, 10.0, 0.0))  # east, along the lane

    async def upload_of_2_s(waypoints, speed_m_s, acceptance_m):
        link.routes.append(len(waypoints))
        link.status.pose = pose_moving((0.0, 10.0, 0.0), time_ms=link.status.pose.time_ms + 2_000)

    link.fly_waypoints = upload_of_2_s
    executor = governed(link)
    lane = [(float(x), 20.5) for x in range(10, 60, 10)]
    planned(executor, lane)
    asyncio.run(executor._fly_to_goal(FlyToGoal(20.0, 10.0), Situation(0, (10.5, 20.5), OPEN, [])))
    assert executor.state.path_xy_m == tuple(lane[1:]), "no upload measured yet: from the next waypoint"
    assert executor.uploads.expected_s == 2.0
    asyncio.run(executor._fly_to_goal(FlyToGoal(20.0, 10.0), Situation(2_000, (12.5, 20.5), OPEN, [])))
    assert executor.state.path_xy_m == tuple(lane[3:]), "20 and 30 m are within the 20 m lead"


@pytest.mark.parametrize(("speed_west_m_s", "flown"), [(10.0, False), (0.0, True)])
def test_a_route_blocked_from_where_the_vehicle_is_now_is_flown_only_if_the_vehicle_can_stop_short(
        speed_west_m_s, flown):
    """Blocked 12 m on, a vehicle at 10 m/s (20 m to stop) holds; one hovering flies off and the
    next check re-plans the route (the map is newer than the decision's: it was seen meanwhile)."""
    link = HoldingLink()
    link.status.pose = pose_moving((0.0, -speed_west_m_s, 0.0))
    executor = governed(link)
    planned(executor, [(15.5, 45.5), (15.5, 10.5)])
    walled = OPEN.copy()
    walled[35:60, 30] = 3.0  # a wall 15 m east of the route: the route is clear
    assert executor.planner.route_ahead_clear(walled, (15.5, 50.5), executor.planner.plan.waypoints_xy_m)
    moved_on = Situation(3_000, (45.5, 45.5), walled, [])  # but the vehicle is now east of the wall
    asyncio.run(executor._fly_to_goal(FlyToGoal(20.0, 10.0), moved_on))
    assert (link.routes, link.holds) == (([2], 0) if flown else ([], 1))
    reason = executor.planner.replan_reason(walled, (45.5, 45.5), [], 3_000)
    assert reason is ReplanReason.BLOCKED, "the next check re-plans it"


def test_a_companion_that_reacts_late_flies_slower_near_walls():
    governor = SpeedGovernor(SpeedLimits(cruise_m_s=10.0))
    assert governor.allowed_m_s(20.0, reaction_s=0.2) == 10.0, "the limits' reaction time is the least"
    late = governor.allowed_m_s(20.0, reaction_s=2.0)
    assert late < 10.0
    assert late * 2.0 + late**2 / (2 * 4.5) <= 20.0 - 2.5, "it still stops short of the wall"


def test_the_reaction_time_is_the_longest_gap_and_lag_of_a_check_in_the_last_ten_seconds():
    from companion.runtime import CheckGaps

    gaps = CheckGaps()
    gaps.record(200, 1_000)
    gaps.record(2_400, 3_400)
    gaps.record(200, 3_600, lag_ms=300)
    assert gaps.reaction_s == 2.4
    gaps.record(200, 13_500, lag_ms=300)
    assert gaps.reaction_s == 0.5, "ten seconds on, the late check is forgotten; a lag adds to its check"
    assert (gaps.longest_ms, gaps.over_1s) == (2_400, 1)


def test_the_start_up_objects_are_frozen_out_of_the_full_collections_that_stopped_the_guard():
    import gc

    from companion.runtime import freeze_start_up_objects

    tracked = len(gc.get_objects())
    try:
        frozen = freeze_start_up_objects()  # collects first: what was garbage is not kept
        assert frozen == gc.get_freeze_count() > 0.5 * tracked
        assert len(gc.get_objects()) < 0.01 * tracked, "a full collection has little left to traverse"
    finally:
        gc.unfreeze()


@pytest.mark.parametrize(("report_hz", "checks_every"), [(5.0, 1), (10.0, 2)])
def test_the_guard_checks_at_its_rate_though_reports_jitter_by_a_physics_step(report_hz, checks_every):
    from companion.runtime import next_wake_ms

    step_s = 1 / 120  # the SITL's physics step: a report leaves at the first step on or after its due time
    reports_ms = [math.floor(math.ceil(k / report_hz / step_s - 1e-9 + (k % 3 == 1)) * step_s * 1000)
                  for k in range(1, 60)]  # every third report a step late
    checks, next_ms = [], 0
    for now_ms in reports_ms:
        if now_ms >= next_ms:
            checks.append(now_ms)
            next_ms = next_wake_ms(now_ms, 5.0)
    assert len(checks) == math.ceil(len(reports_ms) / checks_every)
    assert max(b - a for a, b in itertools.pairwise(checks)) <= 210


def test_the_guard_holds_a_vehicle_whose_route_is_blocked_within_its_stopping_distance():
    """A wall across the lane 30 m ahead at 10 m/s is the cycles' re-plan to make; 15 m ahead it is
    the guard's hold, once per route; at 2 m/s the vehicle stops in 4 m and flies on."""
    walled = OPEN.copy()
    walled[20, 5:36] = 3.0  # a wall across the lane x = 20.5, flown north (towards y = 5.5)
    lane = ((20.5, 5.5),)

    def flying(speed_north_m_s: float) -> tuple[HoldingLink, Executor]:
        link = HoldingLink()
        link.status.pose = pose_moving((speed_north_m_s, 0.0, 0.0))
        executor = governed(link)
        asyncio.run(executor._fly(lane, 1.0, (20.5, 55.5)))
        return link, executor

    link, executor = flying(10.0)
    far = Situation(1_000, (20.5, 50.5), walled, [])
    assert not executor.planner.route_ahead_clear(walled, far.own_xy_m, executor.state.route_xy_m)
    asyncio.run(executor.stop_short_of_a_blocked_route(far))
    assert link.holds == 0 and not executor.stopped_short, "blocked 27 m on: re-planned at cruise"

    near = Situation(2_000, (20.5, 38.5), walled, [])
    asyncio.run(executor.stop_short_of_a_blocked_route(near))
    asyncio.run(executor.stop_short_of_a_blocked_route(near))
    assert link.holds == 1, "once per route"
    assert executor.stopped_short, "the cycles must plan the route again"
    asyncio.run(executor._fly(((40.5, 38.5),), 1.0, near.own_xy_m))
    assert not executor.stopped_short, "a new route is the guard's to watch again"

    link, executor = flying(2.0)
    asyncio.run(executor.stop_short_of_a_blocked_route(near))
    assert link.holds == 0, "at 2 m/s the vehicle stops in 4 m"
    executor.reaction_s = 8.0
    asyncio.run(executor.stop_short_of_a_blocked_route(near))
    assert link.holds == 1, "a companion 8 s behind its vehicle must stop now"


@pytest.mark.parametrize(("reaction_s", "flown"), [(0.0, True), (1.2, False)])
def test_a_new_route_is_held_back_by_the_reaction_time_the_guard_measured(reaction_s, flown):
    """A route blocked 20 m on at 9 m/s: beyond the 17 m the governor's 0.6 s needs, within the 22 m
    of the 1.2 s the guard measured. Checked with 0.6 s, such a route went up and its UAV hit a
    ridge (6 agents at 12x): the guard's hold right after the upload came too late."""
    walled = OPEN.copy()
    walled[25, 5:36] = 3.0  # a wall across the lane x = 20.5, 20 m north of the vehicle
    link = HoldingLink()
    link.status.pose = pose_moving((9.0, 0.0, 0.0))
    executor = governed(link)
    executor.reaction_s = reaction_s
    planned(executor, [(20.5, 5.5)])
    asyncio.run(executor._fly_to_goal(FlyToGoal(20.0, 10.0), Situation(1_000, (20.5, 45.5), walled, [])))
    assert (link.routes, link.holds) == (([1], 0) if flown else ([], 1))


def test_a_hold_during_the_upload_of_a_newer_route_has_that_route_planned_again():
    """The guard held the vehicle for the route it flew while the next plan's upload was under way:
    the hold may reach the vehicle after the new mission, so the new plan is re-planned (and flown
    again). Unmarked, a UAV hovered for 1,240 s of a valley run while its re-plans kept that route."""
    walled = OPEN.copy()
    walled[20, 5:36] = 3.0  # a wall across the lane x = 20.5, 18 m north of the vehicle
    link = HoldingLink()
    link.status.pose = pose_moving((10.0, 0.0, 0.0))
    executor = governed(link)
    planned(executor, [(20.5, 5.5)])
    flying = Situation(1_000, (20.5, 38.5), OPEN, [])
    asyncio.run(executor._fly_to_goal(FlyToGoal(20.0, 10.0), flying))
    decision = Decision(Status.GO, "test", (40.5, 38.5), ((40.5, 38.5),), Allocation(0, (40.5, 38.5), 8.0,
                                                                                    60_000, 1.0))
    executor.planner.plan = Plan(8, decision, made_ms=2_000)  # the re-plan's route east, off the wall
    near = Situation(2_000, (20.5, 38.5), walled, [])

    async def upload_with_a_guard_check(waypoints, speed_m_s, acceptance_m):
        await executor.stop_short_of_a_blocked_route(near)  # the old route is still the flown one
        link.routes.append(len(waypoints))

    link.fly_waypoints = upload_with_a_guard_check
    asyncio.run(executor._fly_to_goal(FlyToGoal(20.0, 10.0), near))
    assert link.holds == 1 and executor.state.flown_plan_id == 8
    reason = executor.planner.replan_reason(walled, near.own_xy_m, [], 2_000)
    assert reason is ReplanReason.BLOCKED, "the next check plans it again, so its mission is sent again"


def test_a_decision_in_a_worker_thread_plans_on_a_copy_of_the_map():
    """The guard integrates sweeps into the live map while a decision runs (``Companion._guard``)."""
    link = RecordingLink(velocity_ned_m_s=(0.0, 0.0, 0.0))
    executor = governed(link)
    live = OPEN.copy()
    seen = []

    def select(log_odds, *args, **kwargs):
        seen.append(log_odds)
        return SimpleNamespace(status=Status.DONE, reason="nothing left")

    executor.planner.select = select
    asyncio.run(executor.replan(at(0, live), ReplanReason.BLOCKED))
    assert seen[0] is not live and np.array_equal(seen[0], live)


def test_a_periodic_step_on_slower_cycles_keeps_its_average_rate():
    from companion.runtime import next_due_ms

    runs, due_ms = [], 0
    for now_ms in range(0, 10_000, 200):  # cycles at 5 Hz, a step at 2 Hz
        if now_ms >= due_ms:
            runs.append(now_ms)
            due_ms = next_due_ms(due_ms, now_ms, 2.0)
    assert runs[:5] == [0, 600, 1000, 1600, 2000]
    assert len(runs) == 20, "2 Hz over 10 s, not every 600 ms"
    assert next_due_ms(500, 9_000, 2.0) == 9_500, "after a stall it restarts from now, without a burst"


def test_the_guard_integrates_the_sweeps_before_each_check():
    """While the cycles wait for a decision only the guard takes the sweeps: the map it checks the
    speed and the route on must have them (a UAV flew 4.5 s sim at 11 m/s on a map without the ridge
    it hit, valley, 25×)."""
    from companion.runtime import CheckGaps, Companion, Rates

    events = []

    class Link:
        now_ms = 0
        status = SimpleNamespace(in_air=True)

        async def next_pose(self, timeout_s, not_before_ms=0):
            self.now_ms = max(self.now_ms + 100, not_before_ms)

        def drain_sweeps(self):
            return [f"sweep at {self.now_ms}"]

        lag = SimpleNamespace(probes=0, latest_ms=500)

        def probe_lag(self):
            self.lag.probes += 1

    class Guarded:
        reaction_s = 0.0

        async def govern_speed(self, situation):
            events.append(("speed", situation))

        async def stop_short_of_a_blocked_route(self, situation):
            events.append(("route", situation))
            if len(events) >= 9:
                raise asyncio.CancelledError

    companion = SimpleNamespace(
        config=SimpleNamespace(rates=Rates()), link=Link(), _vehicle_lost=False,
        operator=SimpleNamespace(in_control=False), guard_gaps=CheckGaps(), executor=Guarded(),
        _record_gap=lambda gap_ms, now_ms: Companion._record_gap(companion, gap_ms, now_ms),
        _integrate=lambda sweeps: events.append(("map", sweeps)),
        _situation=lambda now_ms: f"map at {now_ms}")
    with pytest.raises(asyncio.CancelledError):
        asyncio.run(Companion._guard(companion))
    assert [kind for kind, _ in events] == ["map", "speed", "route"] * 3
    assert companion.link.lag.probes == 3, "the guard sends the TIMESYNC requests (the link paces them)"
    gap_s = companion.guard_gaps.longest_ms / 1000
    assert gap_s > 0 and companion.executor.reaction_s == pytest.approx(gap_s + 0.5), "a gap and the lag"
    first_sweep, first_situation = events[0][1], events[1][1]
    assert first_sweep == ["sweep at 100"] and first_situation == "map at 100"
