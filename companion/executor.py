"""Commands as data -> vehicle link calls and team announcements, in one place (STYLE.md, habit 6).

The CxBR agent returns commands; this module is the only one that turns them into MAVLink
(through ``VehicleLink``) and into the team's allocation traffic (intents). Paths become
missions here: world-frame waypoints [m] -> geodetic at the cruise altitude above home, with
the scenario's speed and an acceptance radius of one cell (a larger one cuts corners past the
planner's safety margin).

A command the autopilot refuses or does not acknowledge is logged, counted and retried every
``retry_period_ms`` of sim time, up to ``max_tries``, unless a later vehicle command succeeded
meanwhile (it would be overridden by the stale retry). The rejected alternative, raising into
the loop, would end the mission on one lost acknowledgement of a radio link.
"""

from __future__ import annotations

import asyncio
import itertools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from companion.cxbr.commands import Command
from companion.mapping_behaviours import Reposition
from companion.mapping_planner import MappingPlanner, ReplanReason
from companion.mavlink_convert import Pose
from companion.mission_uploads import UploadTimes, passed_first_waypoint
from companion.missions.mapping import (
    Arm,
    FlyToGoal,
    HoldPosition,
    Land,
    ReleaseFrontier,
    ReturnToBase,
    ScanArea,
    SelectFrontier,
    Takeoff,
)
from companion.protocol import Intent
from companion.speed_governor import SpeedGovernor, SpeedLimits
from companion.vehicle_link import VehicleCommandError, VehicleLink, Waypoint
from maps.allocation import Allocation
from maps.geo import GeoFrame, ned_from_world_xy, world_xy_from_ned
from maps.paths import OutsideGridError
from maps.search import NoPathError
from maps.team_mapping import Decision, Status

log = logging.getLogger("skyscout.companion.executor")

CLEARANCE_ALT_M = 3.0
"""Take-off height before the climb to cruise: PX4 climbs a take-off at MPC_TKO_SPEED (1.5 m/s)
but a mission leg at MPC_Z_V_AUTO_UP (3 m/s, or the scenario's ``climb_speed_m_s``), so lifting off
and then flying a waypoint straight above the base reaches 60 m in 20 s of sim time instead of 38
(measured on the SITL)."""


HOVER_M_S = 1.0
"""Below this ground speed the vehicle has no heading to speak of: the speed governor looks all round."""


@dataclass(frozen=True)
class ClimbToCruise(Command):
    """The executor's own follow-up of ``Takeoff``: straight up over the base to the cruise altitude."""


@dataclass(frozen=True)
class Situation:
    """What the executor needs to know at the moment a command runs (sim ms, world frame m)."""

    now_ms: int
    own_xy_m: tuple[float, float]
    log_odds: np.ndarray  # the merged map's float32 log-odds (rows, cols)
    claims: list[Allocation]

    def map_snapshot(self) -> np.ndarray:
        """A copy of the map for a decision in a worker thread: the guard integrates the sweeps that
        arrive meanwhile into the live one (``Companion._guard``)."""
        return self.log_odds.copy()


@dataclass(frozen=True)
class Flight:
    """The fixed numbers of flying: the area's frame, cruise altitude above home, speed, radii."""

    geo: GeoFrame
    cruise_alt_m: float
    speed_m_s: float
    acceptance_radius_m: float
    base_xy_m: tuple[float, float]
    base_acceptance_m: float


@dataclass
class ExecutorState:
    """What executed commands left behind, for the facts of the next tick."""

    scan_done: bool = False
    flown_plan_id: int = 0
    path_xy_m: tuple[tuple[float, float], ...] = ()  # the waypoints uploaded
    route_xy_m: tuple[tuple[float, float], ...] = ()  # the same, after where the vehicle was then
    failures: int = 0
    slowed_ms: int = 0  # sim time flown below cruise speed (the speed governor's cost)
    executed: dict[str, int] = field(default_factory=dict)


def world_xy_of(geo: GeoFrame, pose: Pose) -> tuple[float, float]:
    """Where a reported pose is in the world frame [m]."""
    north_m, east_m, _ = geo.ned_from_geodetic(pose.lat_deg, pose.lon_deg, pose.alt_amsl_m)
    x_m, y_m, _ = world_xy_from_ned(north_m, east_m)
    return float(x_m), float(y_m)


def _timed(call: Callable, *args, **kwargs) -> tuple:
    """``call``'s result and the CPU time [ms] its thread spent on it: a decision's wall time at
    speed-up 10 is mostly waiting for a core that five teammates and the SITL share."""
    started_s = time.thread_time()
    result = call(*args, **kwargs)
    return result, 1000 * (time.thread_time() - started_s)


def where_it_goes(decision: Decision, own_xy_m: tuple[float, float]) -> str:
    """A GO decision's goal, route length and expected gain for the log ('' otherwise).

    The reason names the kind of goal; where it lies and what it should see is what a review of
    a run's end game needs (which frontiers the team chased, and how far it flew for each).
    """
    if decision.status is not Status.GO or decision.goal_xy_m is None:
        return ""
    points = (own_xy_m, *decision.waypoints_xy_m)
    route_m = sum(math.dist(a, b) for a, b in itertools.pairwise(points))
    gain = "" if decision.frontier is None else f", gain {decision.frontier.gain_cells:.0f} cells"
    x_m, y_m = decision.goal_xy_m
    return f", goal ({x_m:.0f}, {y_m:.0f}) m, {route_m:.0f} m away{gain}"


class Executor:
    """Runs the mapping mission's commands against one vehicle link and one team publisher."""

    def __init__(self, link: VehicleLink, planner: MappingPlanner, flight: Flight,
                 announce: Callable[[Intent], None], own_id: int,
                 retry_period_ms: int = 1_000, max_tries: int = 5) -> None:
        self.link = link
        self.planner = planner
        self.flight = flight
        self.announce = announce
        self.own_id = own_id
        self.retry_period_ms = retry_period_ms
        self.max_tries = max_tries
        self.state = ExecutorState()
        self.uploads = UploadTimes()
        self.governor = SpeedGovernor(SpeedLimits(cruise_m_s=flight.speed_m_s))
        # the companion's measured reaction time [s sim], set by its guard (``runtime.CheckGaps``):
        # the longest recent gap between its checks, each with the link's lag (``companion.link_lag``)
        self.reaction_s = 0.0
        self._governed_ms: int | None = None
        self._stopped_route: tuple[tuple[float, float], ...] | None = None  # the route the guard held
        self._retry: tuple[Command, int, int] | None = None  # command, tries so far, due at sim ms
        self._climb_pending = False
        self._handlers = {
            Arm: self._arm, Takeoff: self._takeoff, SelectFrontier: self._select,
            FlyToGoal: self._fly_to_goal, ScanArea: self._scan, ReleaseFrontier: self._release,
            HoldPosition: self._hold, ReturnToBase: self._return, Land: self._land,
            Reposition: self._reposition, ClimbToCruise: self._climb,
        }

    async def execute(self, commands: tuple[Command, ...], situation: Situation) -> None:
        """Run ``commands`` in order."""
        for command in commands:
            await self._run(command, situation, tries=0)

    async def tend(self, situation: Situation) -> None:
        """Once per agent tick: a due retry of a refused command, the climb once clear of the ground."""
        if self._retry is not None and situation.now_ms >= self._retry[2]:
            command, tries, _ = self._retry
            self._retry = None
            await self._run(command, situation, tries)
        pose = self.link.status.pose
        if self._climb_pending and self.link.status.in_air and pose.relative_alt_m >= CLEARANCE_ALT_M - 1.0:
            self._climb_pending = False
            await self._run(ClimbToCruise(), situation, tries=0)

    async def _run(self, command: Command, situation: Situation, tries: int) -> None:
        handler = self._handlers[type(command)]
        try:
            vehicle_call = await handler(command, situation)
        except VehicleCommandError as error:
            self.state.failures += 1
            if tries + 1 < self.max_tries:
                self._retry = (command, tries + 1, situation.now_ms + self.retry_period_ms)
                log.warning("%s failed (%s); retry %d of %d", command.describe(), error, tries + 1,
                            self.max_tries - 1)
            else:
                log.error("%s failed %d times, giving up: %s", command.describe(), self.max_tries, error)
            return
        if vehicle_call:
            self._retry = None  # a later vehicle command supersedes a pending retry
        self.state.executed[command.kind] = self.state.executed.get(command.kind, 0) + 1

    # --- handlers: each returns True when it sent something to the vehicle --------------------

    async def _arm(self, command: Arm, situation: Situation) -> bool:
        if not self.link.status.armed:
            await self.link.arm()
        return True

    async def _takeoff(self, command: Takeoff, situation: Situation) -> bool:
        """Lift off to ``CLEARANCE_ALT_M``, then climb to cruise as a mission (see ``tend``)."""
        await self.link.takeoff(min(CLEARANCE_ALT_M, self.flight.cruise_alt_m))
        self._climb_pending = self.flight.cruise_alt_m > CLEARANCE_ALT_M
        return True

    async def _select(self, command: SelectFrontier, situation: Situation) -> bool:
        decision = await asyncio.to_thread(self.planner.select, situation.map_snapshot(), situation.own_xy_m,
                                           situation.claims, situation.now_ms,
                                           fresh_ms=self.planner.await_period_ms)
        self.state.scan_done = False
        log.info("t=%.1f decision %s: %s%s", situation.now_ms / 1000, decision.status.value, decision.reason,
                 where_it_goes(decision, situation.own_xy_m))
        if decision.status is Status.GO:
            self._announce_claim(situation.now_ms)
        return False

    async def govern_speed(self, situation: Situation) -> None:
        """Command the speed the nearest known wall allows (``companion.speed_governor``) with the
        measured ``reaction_s``, when it changes. A refused command is tried again on the next call:
        the governor keeps the speed flown.
        """
        before_m_s = self.governor.speed_m_s
        if self._governed_ms is not None and before_m_s < self.flight.speed_m_s:
            self.state.slowed_ms += situation.now_ms - self._governed_ms
        self._governed_ms = situation.now_ms
        clearance_m = self.planner.clearance_m(situation.log_odds, situation.own_xy_m,
                                               heading_xy=self._heading_xy())
        speed_m_s = self.governor.update(clearance_m, self.reaction_s)
        if speed_m_s is None:
            return
        try:
            await self.link.set_speed(speed_m_s)
        except VehicleCommandError as error:
            self.governor.speed_m_s = before_m_s
            self.state.failures += 1
            log.warning("speed %.0f m/s not set (%s); trying again", speed_m_s, error)
            return
        log.debug("t=%.1f speed %.0f m/s, %.0f m from a wall", situation.now_ms / 1000, speed_m_s,
                  clearance_m)

    def _ground_speed_m_s(self) -> float:
        pose = self.link.status.pose
        return 0.0 if pose is None else math.hypot(*pose.velocity_ned_m_s[:2])

    def _heading_xy(self) -> tuple[float, float] | None:
        """Where the vehicle is going (world frame), or None when it hovers (any wall may be ahead)."""
        pose = self.link.status.pose
        if pose is None:
            return None
        north_m_s, east_m_s = pose.velocity_ned_m_s[:2]
        if math.hypot(north_m_s, east_m_s) < HOVER_M_S:
            return None
        x_m_s, y_m_s, _ = world_xy_from_ned(north_m_s, east_m_s)
        return x_m_s, y_m_s

    async def replan(self, situation: Situation, reason: ReplanReason) -> None:
        """Decide again for a held plan that failed a check; announce the new claim or its loss."""
        clearance_m = self.planner.clearance_m(situation.log_odds, situation.own_xy_m)
        speed_m_s = self._ground_speed_m_s()
        started_s = time.perf_counter()
        decision, cpu_ms = await asyncio.to_thread(_timed, self.planner.select, situation.map_snapshot(),
                                                   situation.own_xy_m, situation.claims, situation.now_ms,
                                                   keep_route=reason is not ReplanReason.BLOCKED)
        decided_ms = 1000 * (time.perf_counter() - started_s)
        x_m, y_m = situation.own_xy_m
        log.info("t=%.1f re-plan (%s) at (%.0f, %.0f) m, %.1f m/s, %.0f m from a wall -> %s: %s%s "
                 "(%.0f ms wall, %.0f ms CPU)", situation.now_ms / 1000, reason.value, x_m, y_m, speed_m_s,
                 clearance_m, decision.status.value, decision.reason,
                 where_it_goes(decision, situation.own_xy_m), decided_ms, cpu_ms)
        if decision.status is Status.GO:
            self._announce_claim(situation.now_ms)
        else:
            self.announce(Intent(self.own_id, situation.now_ms, None, 0.0, situation.now_ms, 0.0))

    async def stop_short_of_a_blocked_route(self, situation: Situation) -> None:
        """Hold the vehicle when the route it flies is blocked within its stopping distance.

        The cycles' route check re-plans a blocked route, but the cycles wait for each decision,
        and one takes seconds of sim time on a loaded machine at a high speed-up while the vehicle
        flies on. The guard checks meanwhile, on a map its own sweeps keep current: a UAV at
        11 m/s flew 4.5 s sim on a map without the ridge ahead during a re-plan at 25× (valley, one
        agent). The block counts when it is nearer along the route than the vehicle needs to stop
        (``SpeedGovernor.stopping_distance_m`` with the measured ``reaction_s``): a route blocked far
        ahead is re-planned at cruise. Held once per flown route; the next one is uploaded by the
        re-plan the hold asks for (``stopped_short``). The rejected rule before it, a hold once the
        re-plan of a blocked route ran 1 s sim, came 1.3 s and 0.1 s before two crashes into a ridge.
        """
        route = self.state.route_xy_m
        if not route or route is self._stopped_route:
            return
        speed_m_s = self._ground_speed_m_s()
        reach_m = self.governor.stopping_distance_m(speed_m_s, self.reaction_s)
        if self.planner.route_ahead_clear(situation.log_odds, situation.own_xy_m, route, within_m=reach_m):
            return
        self._stopped_route = route
        # The plan held now is re-planned whatever it is: the flown one, or a newer one whose upload
        # is under way and whose mission the hold may reach the vehicle after. Marked only when it
        # was the flown one, a UAV held that way hovered for 1,240 s of a valley run while its
        # re-plans kept the unflown route (6 agents, seventeenth stop).
        self.planner.mark_blocked()
        log.info("t=%.1f route blocked within %.0f m at %.1f m/s: holding", situation.now_ms / 1000, reach_m,
                 speed_m_s)
        try:
            await self.link.hold()
        except VehicleCommandError as error:
            self.state.failures += 1
            self._stopped_route = None  # the next check tries again
            log.warning("hold short of a blocked route failed (%s)", error)

    @property
    def stopped_short(self) -> bool:
        """The guard held the vehicle on the route it was flying: that route must be planned again."""
        return self._stopped_route is not None and self._stopped_route is self.state.route_xy_m

    def renew_claim(self, now_ms: int) -> None:
        """Re-announce the held claim (its lease runs on)."""
        self._announce_claim(now_ms)

    async def _fly_to_goal(self, command: FlyToGoal, situation: Situation) -> bool:
        """Fly the plan's route from where the vehicle is now, or hold if it is blocked within the
        vehicle's stopping distance.

        A decision takes sim time (seconds at speed-up 10 on a loaded machine), so the vehicle is
        no longer where the route starts: the autopilot would fly a straight, unchecked leg from
        here to the first waypoint. So the route is flown from its waypoint nearest the vehicle,
        unless it is blocked from here within the vehicle's stopping distance (with the guard's
        measured ``reaction_s``): then the vehicle holds and the next tick's check re-plans. Flown
        as planned, a route decided 40 m back took a UAV into a cliff (a 4-agent valley run); checked
        with the governor's 0.6 s, a route blocked 23 m ahead at 9.1 m/s went up, and the guard's
        hold right after it came too late (6 agents at 12x, 1.2 s of check gaps). The map here is
        newer than the decision's (the guard integrated the sweeps of its sim time): a route
        blocked only farther on is flown and marked for the next check's re-plan, as the guard
        leaves it (``stop_short_of_a_blocked_route``). Holding for those too stopped UAVs that followed a
        ridge's edge 4–32 times each in the first 620 s (valley, 6 agents).
        """
        plan = self.planner.plan
        if plan is None:
            return False
        lead_m = self._ground_speed_m_s() * self.uploads.expected_s
        route = self.planner.route_ahead(situation.log_odds, situation.own_xy_m, plan.route_xy_m,
                                         lead_m=lead_m, heading_xy=self._heading_xy())
        if route is None:
            reach_m = self.governor.stopping_distance_m(self._ground_speed_m_s(), self.reaction_s)
            route = self.planner.route_ahead(situation.log_odds, situation.own_xy_m, plan.route_xy_m, reach_m)
            self.planner.mark_blocked()
            if route is None:
                log.info("t=%.1f plan %d blocked within %.0f m of (%.0f, %.0f) m: holding",
                         situation.now_ms / 1000, plan.plan_id, reach_m, *situation.own_xy_m)
                await self._hold(HoldPosition(), situation)
                return True
        await self._fly(route, self.flight.acceptance_radius_m, situation.own_xy_m)
        self.state.flown_plan_id = plan.plan_id
        self._announce_claim(situation.now_ms)
        return True

    async def _scan(self, command: ScanArea, situation: Situation) -> bool:
        # the range sweep covers 360 degrees in every message: being at the goal is the scan
        self.state.scan_done = True
        return False

    async def _release(self, command: ReleaseFrontier, situation: Situation) -> bool:
        self.planner.release()
        self.state.path_xy_m = self.state.route_xy_m = ()
        self.announce(Intent(self.own_id, situation.now_ms, None, 0.0, situation.now_ms, 0.0))
        return False

    async def _climb(self, command: ClimbToCruise, situation: Situation) -> bool:
        await self._fly((self.flight.base_xy_m,), self.flight.acceptance_radius_m, situation.own_xy_m)
        return True

    async def _hold(self, command: HoldPosition, situation: Situation) -> bool:
        self.state.path_xy_m = self.state.route_xy_m = ()
        await self.link.hold()
        return True

    async def _reposition(self, command: Reposition, situation: Situation) -> bool:
        route = self.planner.reposition
        if route is None or not route.waypoints_xy_m:
            return False
        await self._fly(route.waypoints_xy_m, self.flight.acceptance_radius_m, situation.own_xy_m)
        return True

    async def _return(self, command: ReturnToBase, situation: Situation) -> bool:
        return await self.return_home(situation)

    async def return_home(self, situation: Situation) -> bool:
        """Fly a route home planned on the merged map; the autopilot's RTL if there is none."""
        try:
            route = await asyncio.to_thread(self.planner.route_to, situation.map_snapshot(),
                                            situation.own_xy_m, self.flight.base_xy_m)
        except (NoPathError, OutsideGridError) as error:
            log.warning("no route home on the map (%s): the autopilot's RTL flies it", error)
            self.state.path_xy_m = self.state.route_xy_m = ()
            await self.link.return_to_launch()
            return True
        await self._fly(route, self.flight.base_acceptance_m, situation.own_xy_m)
        return True

    async def _land(self, command: Land, situation: Situation) -> bool:
        self.state.path_xy_m = self.state.route_xy_m = ()
        await self.link.land()
        return True

    # --- helpers ---------------------------------------------------------------------------

    async def _fly(self, waypoints_xy_m: tuple[tuple[float, float], ...], acceptance_m: float,
                   from_xy_m: tuple[float, float]) -> None:
        """Upload and fly a route from ``from_xy_m`` at the governed speed (again after the upload if
        the guard changed it)."""
        points = [self._waypoint(xy) for xy in waypoints_xy_m]
        speed_m_s = self.governor.speed_m_s
        before = self.link.status.pose
        await self.link.fly_waypoints(points, speed_m_s, acceptance_m)
        after = self.link.status.pose
        if before is not None and after is not None:
            here_xy_m = world_xy_of(self.flight.geo, after)
            passed = passed_first_waypoint(from_xy_m, waypoints_xy_m[0], here_xy_m, acceptance_m)
            self.uploads.add(after.time_ms - before.time_ms, passed)
            if passed:
                log.info("t=%.1f the upload took %.1f s sim: the vehicle, at (%.0f, %.0f) m, flew past the "
                         "first waypoint (%.0f, %.0f) m", after.time_ms / 1000,
                         (after.time_ms - before.time_ms) / 1000, *here_xy_m, *waypoints_xy_m[0])
        self.state.path_xy_m = tuple(waypoints_xy_m)
        self.state.route_xy_m = (from_xy_m, *waypoints_xy_m)
        if self.governor.speed_m_s != speed_m_s:
            # the guard slowed (or sped up) the old mission during the upload; the new mission's
            # DO_CHANGE_SPEED item would undo that
            wanted_m_s = self.governor.speed_m_s
            try:
                await self.link.set_speed(wanted_m_s)
            except VehicleCommandError as error:
                self.governor.speed_m_s = speed_m_s  # the speed flown: the guard commands it again
                log.warning("speed %.0f m/s not set after the upload (%s)", wanted_m_s, error)

    def _waypoint(self, xy_m: tuple[float, float]) -> Waypoint:
        north_m, east_m, _ = ned_from_world_xy(xy_m[0], xy_m[1])
        lat_deg, lon_deg, _ = self.flight.geo.geodetic_from_ned(north_m, east_m, 0.0)
        return Waypoint(lat_deg, lon_deg, self.flight.cruise_alt_m)

    def _announce_claim(self, now_ms: int) -> None:
        plan = self.planner.plan
        if plan is None:
            return
        claim = plan.allocation
        self.announce(Intent(self.own_id, now_ms, claim.goal_xy_m, claim.radius_m,
                             max(claim.lease_expiry_ms, now_ms + 1), claim.path_cost_m))
