"""The companion's loop: sweeps into the map, the team picture, the CxBR agent, commands out.

One asyncio task, the cycles, runs the mapping work in a fixed order (a second, the guard, watches
the speed: below), on the autopilot's clock (``now_ms`` from GLOBAL_POSITION_INT): nothing here
assumes how fast sim time runs against wall time, so the same code flies at speed-up 1 and 20.
Each cycle wakes at ``Rates.cycle_hz`` (5 Hz sim) of range sweeps: on every second one of the
autopilot's 10 Hz, at most ``Rates.wake_timeout_s`` wall without one, which only bounds latency.
A wake-up costs more than most of a cycle's work, and the map is at most 0.2 s sim (2 m of flight)
behind its sweeps:

1. drain the sweeps (the guard drains them too, between cycles); each one taken at cruise
   altitude (± the mission's tolerance: a sweep on the climb would see terrain below the flight
   level as walls) is turned from lat/lon into the world frame and integrated into the agent's
   OWN evidence grid; the touched tiles are marked;
2. poll the team link (teammates' tiles merged, claims, states; bad samples are dropped there);
3. every ``1 / tile_hz`` sim s publish the changed tiles, each at most once per
   ``tile_min_interval_ms`` (``TileStore``'s rate limit);
4. every ``1 / agent_hz`` sim s: the planner's checks for the active context (re-plan a held goal
   that was seen, blocked, taken or is stale; look again while starved), then the facts, then
   ``Agent.tick()`` — repeated at the same instant while a tick emits commands, so a chain of
   switches (SelectFrontier → Transit) does not wait one period per step — and the executor;
5. every ``1 / state_hz`` sim s publish ``AgentState``; the intent goes out when the claim
   changes, and again at half its lease.

Decisions (``team_mapping.decide``, a route home) run in a worker thread on a copy of the map,
and a second task, the guard, integrates the sweeps, governs the speed from the nearest wall ahead
and holds the vehicle short of a blocked route every ``1 / guard_hz`` sim s of position reports
meanwhile (``Companion._guard``): a decision takes tens to hundreds of milliseconds of wall time,
several seconds of flight at speed-up 10 to 25. The cycles wait for the decision.
``CheckGaps`` measures the longest unwatched flight, ``companion.link_lag`` how far the vehicle
runs ahead of the poses in hand; a check's gap and the latest lag make the reaction time the
guard assumes.

Decide() is never run on a timer of its own: only through the planner's triggers (module
``mapping_planner``), which keeps the companion cheap enough for six of them, a router and the
SITL on two cores at speed-up 10.

Team done: an agent whose decision is DONE reports status ``done`` (and holds); when it and every
teammate alive on the link report ``done``, ``team_done`` is latched and the mission's
ReturnToBase context takes everyone home. ``done`` stays the status from then on (through the
return and the landing), so a watcher sees the whole team done at once.

Lost vehicle link: positions missing for ``LINK_LOST_AFTER_S`` wall → status ``vehicle_lost``
and a warning (the autopilot's own failsafes fly the vehicle, the mission upload already on it
keeps flying); missing for ``vehicle_lost_after_s`` since the last one → the fact
``vehicle_lost`` fails the mission (objective ``failed``), the state says ``failed`` and
:meth:`Companion.run` returns.
"""

from __future__ import annotations

import asyncio
import contextlib
import faulthandler
import gc
import logging
import math
import sys
import time
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from enum import StrEnum

import zenoh

from companion.background import in_daemon_thread
from companion.cxbr.agent import Agent, AgentState
from companion.cxbr.trace import EventKind, Trace, TraceEvent, log_sink
from companion.executor import Executor, Flight, Situation, world_xy_of
from companion.landing_spacing import LandingSpacing, Mover
from companion.launch_spacing import Climber, LaunchSpacing
from companion.mapping_behaviours import EXTRA_FACTS, PLAN_ID, REPOSITION_ID, load_live_mission
from companion.mapping_planner import MappingPlanner, mapping_params
from companion.mavlink_convert import Pose, Sweep
from companion.missions.mapping import HoldPosition
from companion.operator import OperatorControl
from companion.protocol import MAX_PATH_POINTS, Intent, ProtocolError
from companion.protocol import AgentState as StateMessage
from companion.scenario import Scenario
from companion.team import TeamLink, TeamLinkConfig
from companion.team_start import TeamStart
from companion.vehicle_link import VehicleCommandError, VehicleLink
from companion.zenoh_config import ZenohSettings
from maps.geo import GeoFrame
from maps.grid import OccupancyGrid
from maps.sensor_model import SensorModel, integrate_sweep, load_sweep_kernel
from maps.team_mapping import load_decision_kernels

log = logging.getLogger("skyscout.companion")


LONG_GAP_MS = 2_000  # sim time between two speed checks worth a warning in the log (CheckGaps)


class CompanionError(RuntimeError):
    """The companion cannot fly this mission (bad start situation); the message says why."""


def _route_flown_in(agent: Agent, executor: Executor, context: str) -> tuple[tuple[float, float], ...] | None:
    """The route being flown (with where it was uploaded from) while ``context`` is the active top
    context, or None."""
    active, path = agent.active, executor.state.route_xy_m
    return path if active and active[0] == context and path else None


SHUTDOWN_REPORT_S = 30.0
"""Wall seconds a companion may take from the mission's end to its exit before it logs its stacks."""


def report_a_hung_shutdown(timeout_s: float) -> None:
    """Write every thread's stack to stderr (the companion's log) if the process is still here in
    ``timeout_s`` wall seconds; ``companion.cli.run`` cancels it once the event loop has closed.

    Armed where the mission loop ends, before the guard task is cancelled: under load a companion
    said its agent ended and never got to its last log line (three times in the sixteenth stop,
    once in CI in the nineteenth). The tasks' stacks (SIGUSR2, ``companion.cli.log_tasks``) then
    showed the guard still waiting for a position report, its cancellation lost to Python 3.11's
    ``asyncio.wait_for`` (see ``vehicle_link._Wake``).
    """
    faulthandler.dump_traceback_later(timeout_s, repeat=False, file=sys.stderr)


def freeze_start_up_objects() -> int:
    """Move every object alive now out of the cyclic garbage collector's reach; returns their count.

    A full collection traverses every tracked object, and after start-up a companion holds ~125,000
    (modules, numba kernels, MAVSDK and Zenoh bindings): 50 ms on an idle core, 90-130 ms of the
    event loop's time on a loaded one, once or twice a run. At speed-up 10 that stopped the speed
    guard for 1.7-2.1 s of sim time mid-mission in each of six companions (valley, 6 agents), a
    21 m flight unwatched and 10 s of a slower governor after it. Frozen, the same collection
    scans what the mission made since: 0.3 ms. The start-up objects live as long as the process.
    """
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def _flown_route_blocked(executor: Executor, planner: MappingPlanner, situation: Situation,
                         path: tuple[tuple[float, float], ...]) -> bool:
    """The route being flown must be planned again: the guard held the vehicle short of it, or the
    map now shows the part ahead blocked."""
    if executor.stopped_short:
        return True
    return not planner.route_ahead_clear(situation.log_odds, situation.own_xy_m, path)


class MissionStatus(StrEnum):
    """``AgentState.status``: the mission's progress word, as the launcher and ground station read it."""

    CONNECTING = "connecting"
    LAUNCHING = "launching"
    EXPLORING = "exploring"
    STARVED = "starved"
    DONE = "done"
    RETURNING = "returning"
    LANDED = "landed"
    LINK_LOST = "link_lost"
    OPERATOR = "operator"  # a ground station, a pilot or a failsafe has the vehicle (companion/operator.py)
    VEHICLE_LOST = "vehicle_lost"
    FAILED = "failed"


_CONTEXT_STATUS = {
    "Preflight": MissionStatus.LAUNCHING,
    "Launch": MissionStatus.LAUNCHING,
    "Explore": MissionStatus.EXPLORING,
    "AwaitFrontier": MissionStatus.STARVED,
    "LostLink": MissionStatus.LINK_LOST,
    "ReturnToBase": MissionStatus.RETURNING,
    "LowBattery": MissionStatus.RETURNING,
    "Land": MissionStatus.RETURNING,
    "Done": MissionStatus.LANDED,
}


@dataclass(frozen=True)
class Rates:
    """The loop's declared rates (sim time unless the name says wall)."""

    cycle_hz: float = 5.0                  # the cycles wake on every second sweep (the SITL's are 10 Hz)
    agent_hz: float = 2.0
    state_hz: float = 2.0
    tile_hz: float = 5.0
    guard_hz: float = 5.0                  # the speed governor's checks (Companion._guard)
    tile_min_interval_ms: int = 1_000
    wake_timeout_s: float = 0.2            # wall: latency bound when no sweep arrives
    vehicle_lost_after_s: float = 10.0     # wall: a link is a real-time thing
    max_ticks_per_cycle: int = 4


@dataclass(frozen=True)
class CompanionConfig:
    """Everything one companion needs; ``run(config)`` in ``cli`` builds a :class:`Companion` from it."""

    agent_id: int
    mavlink_url: str
    zenoh: ZenohSettings
    scenario: Scenario
    connect_timeout_s: float = 15.0
    rates: Rates = field(default_factory=Rates)


def next_wake_ms(now_ms: int, rate_hz: float) -> int:
    """The sim time from which the next report wakes a loop running at ``rate_hz`` (the guard's
    speed checks, the cycles): a period on, less a quarter.

    Reports are stamped at the physics step they leave on, so at the guard's own rate two of them
    are 192–208 ms apart at 120 Hz physics: a check due a full period on skipped every report that
    came a step early and checked at 2.5–5 Hz (valley, 2 agents, with 5 Hz reports: the longest
    gap between checks doubled to 1.2–1.4 s). At the SITL's 10 Hz every second report is checked.
    """
    period_ms = round(1000 / rate_hz)
    return now_ms + period_ms - period_ms // 4


def next_due_ms(due_ms: int, now_ms: int, rate_hz: float) -> int:
    """When a periodic step of the cycles is due next: a period after it was last due, so that the
    cycles' own period does not stretch it (2 Hz on 5 Hz cycles runs at 0, 600, 1000, 1600 ms...,
    not every 600 ms); a period from now when that is already past (a start, a stall)."""
    period_ms = round(1000 / rate_hz)
    due_ms += period_ms
    return due_ms if due_ms > now_ms else now_ms + period_ms


@dataclass
class CheckGaps:
    """Sim time between two consecutive speed checks (``Companion._guard``): how long the vehicle
    flew unwatched. Normally one check period (0.2 s sim); longer when the companion cannot keep
    up with its vehicle's clock (a loaded machine at a high speed-up).

    A check's reaction time is its gap plus the link's latest lag (``companion.link_lag``): a wall
    in a sweep just after the last check is acted on at this one, and the command reaches the
    vehicle that much later again. The longest of the last ten seconds is the reaction time the
    speed governor and the holds assume. Summing the two windows' longest instead was rejected:
    a stall of the loop makes a long gap and then a short lag (the queue drained at once), which
    the sum counts twice (docs/results.md, thirty-fourth stop).
    """

    window_ms: int = 10_000
    longest_ms: int = 0
    over_1s: int = 0
    _reactions: deque[tuple[int, int]] = field(default_factory=deque)  # (sim ms, gap + lag ms)

    def record(self, gap_ms: int, now_ms: int, lag_ms: int = 0) -> None:
        self.longest_ms = max(self.longest_ms, gap_ms)
        self.over_1s += gap_ms > 1_000
        self._reactions.append((now_ms, gap_ms + lag_ms))
        while self._reactions and self._reactions[0][0] < now_ms - self.window_ms:
            self._reactions.popleft()

    @property
    def reaction_s(self) -> float:
        return max((reaction for _, reaction in self._reactions), default=0) / 1000.0


@dataclass
class TeammateDoneNews:
    """The teammates whose latest state says done; news when one is new since the last look
    (``MappingPlanner.replan_reason``'s ``teammate_done``)."""

    done: frozenset[int] = frozenset()

    def heard(self, states: Mapping[int, StateMessage]) -> bool:
        done = frozenset(member for member, state in states.items() if state.status == MissionStatus.DONE)
        news, self.done = bool(done - self.done), done
        return news


@dataclass
class Odometry:
    """Distance flown and the first take-off, from consecutive in-air positions (world frame)."""

    distance_m: float = 0.0
    takeoff_time_ms: int | None = None
    _last_xy_m: tuple[float, float] | None = None

    def update(self, xy_m: tuple[float, float], in_air: bool, now_ms: int) -> None:
        if in_air and self.takeoff_time_ms is None:
            self.takeoff_time_ms = now_ms
        if in_air and self._last_xy_m is not None:
            self.distance_m += math.dist(self._last_xy_m, xy_m)
        self._last_xy_m = xy_m if in_air else None


class Companion:
    """One UAV's mapping agent on a live vehicle link. ``__init__`` configures; :meth:`run` flies."""

    def __init__(self, config: CompanionConfig) -> None:
        self.config = config
        scenario = config.scenario
        self.spec = scenario.grid_spec()
        self.geo: GeoFrame = scenario.area.origin
        self.link = VehicleLink(config.mavlink_url, config.connect_timeout_s)
        self.grid = OccupancyGrid(self.spec)
        team_config = TeamLinkConfig(scenario.team, config.agent_id, self.spec, config.zenoh)
        self.team = TeamLink(team_config, self.grid)
        self.planner = MappingPlanner(self.spec, config.agent_id, mapping_params(scenario))
        self.trace = Trace(sink=log_sink(logging.getLogger("skyscout.companion.cxbr")))
        self.odometry = Odometry()
        self.guard_gaps = CheckGaps()
        self.team_start = TeamStart(frozenset(agent.id for agent in scenario.agents) - {config.agent_id})
        self.launch_spacing = LaunchSpacing()
        self.landing_spacing = LandingSpacing()
        self.explore_mark: tuple[float, int] | None = None  # (process CPU s, sim ms) on first exploring
        self.first_ms: int | None = None
        self.last_ms: int | None = None
        self.sweeps_used = 0
        self.sweeps_skipped = 0
        self.team_done = False
        self.done_news = TeammateDoneNews()
        self.status = MissionStatus.CONNECTING
        self.agent: Agent | None = None
        self.executor: Executor | None = None
        self.operator: OperatorControl | None = None
        self._stop = asyncio.Event()
        self._base_xy_m = (0.0, 0.0)
        self._cruise_alt_m = 0.0
        self._alt_tolerance_m = 3.0
        self._base_radius_m = 0.0  # the mission's base_radius_m, from _prepare on
        self._lost_since_s: float | None = None
        self._vehicle_lost = False
        self._team_lost_since_s: float | None = None  # sim time the team link went down
        self._claim_renew_ms: int | None = None
        self._last_chain: tuple[str, ...] = ()  # the state names it after the mission ended
        self._sensor = SensorModel(max_range_m=scenario.sensor_range_m)
        load_sweep_kernel()  # before the loop: compiling at the first sweep would stall it

    @property
    def sim_elapsed_s(self) -> float:
        """Sim seconds the loop ran (from its first cycle to its last)."""
        return 0.0 if self.first_ms is None else (self.last_ms - self.first_ms) / 1000.0

    def stop(self) -> None:
        """Ask the loop to end after the current cycle (signal handlers call this)."""
        self._stop.set()

    # --- life cycle ------------------------------------------------------------------------

    async def run(self) -> AgentState:
        """Connect, fly the mission until it ends or :meth:`stop`; returns the agent's final state."""
        # the decision's kernels now, not at the first decision as the team leaves, and while the
        # link waits for the autopilot: `skyscout run` starts the SITL once every companion waits,
        # so their clock then runs with this work (0.1 s of CPU from numba's cache) done. Off the
        # event loop (on a cold cache the compile takes seconds, and on the loop it held the
        # position reports back until the link read as lost), in a daemon thread (a vehicle that
        # never answers must fail at its connect timeout, not after a compile)
        kernels = in_daemon_thread(load_decision_kernels, self.planner.params, name="decision-kernels")
        log.info("agent %d: waiting for the autopilot on %s (up to %g s)", self.config.agent_id,
                 self.config.mavlink_url, self.config.connect_timeout_s)  # `skyscout run` waits for this line
        await self.link.open()
        try:
            home = await self._wait_for_home()
            self._prepare(home)
            await self._set_climb_speed()
            await kernels
            self.team.open()
            frozen = freeze_start_up_objects()
            log.debug("%d start-up objects frozen out of the garbage collector", frozen)
            try:
                return await self._loop()
            finally:
                self.team.close()
        finally:
            await self.link.close()

    async def _wait_for_home(self) -> Pose:
        deadline = time.monotonic() + self.config.connect_timeout_s
        while self.link.status.pose is None:
            if time.monotonic() > deadline:
                raise CompanionError(f"{self.config.mavlink_url}: the autopilot sends no GLOBAL_POSITION_INT")
            await asyncio.sleep(0.05)
        return self.link.status.pose

    async def _set_climb_speed(self) -> None:
        """The scenario's climb speed on the autopilot, if it gives one; refused, the autopilot's own.

        The climb to cruise is flown as a mission (``executor.CLEARANCE_ALT_M``): at PX4's 3 m/s
        it took 19.5 s of valley's 57 m above home, at 6 m/s 10.7 s (the JSBSim F450 alone) — time
        every UAV of the team loses before it maps anything. A refusal costs that time, not safety.
        """
        climb_m_s = self.config.scenario.climb_speed_m_s
        if climb_m_s is None:
            return
        try:
            await self.link.set_climb_speed(climb_m_s)
        except VehicleCommandError as err:
            log.warning("the autopilot keeps its own climb speed: %s", err)
            return
        log.info("agent %d: missions climb at %g m/s", self.config.agent_id, climb_m_s)

    def _prepare(self, home: Pose) -> None:
        """Base, cruise altitude above home, the agent and the executor, from the first position."""
        scenario = self.config.scenario
        self._base_xy_m = self._xy(home)
        # the coverage sweep starts at the block edge nearer home (maps.coverage.sweep_order)
        self.planner.params = replace(self.planner.params, home_xy_m=self._base_xy_m)
        cruise_amsl_m = self.geo.alt0_m + scenario.cruise_altitude_m(self.config.agent_id)
        self._cruise_alt_m = cruise_amsl_m - home.alt_amsl_m
        spec = load_live_mission({"cruise_alt_m": self._cruise_alt_m, "speed_m_s": scenario.speed_m_s})
        self._alt_tolerance_m = float(spec.parameters["alt_tolerance_m"])
        if self._cruise_alt_m < 2 * self._alt_tolerance_m:
            raise CompanionError(
                f"cruise altitude {scenario.cruise_altitude_m(self.config.agent_id):g} m above the origin is "
                f"{self._cruise_alt_m:.1f} m above home (home at {home.alt_amsl_m:.1f} m AMSL): "
                "too low to fly")
        self._base_radius_m = float(spec.parameters["base_radius_m"])
        flight = Flight(self.geo, self._cruise_alt_m, scenario.speed_m_s, scenario.cell_size_m,
                        self._base_xy_m, min(2.0, self._base_radius_m / 2))
        self.executor = Executor(self.link, self.planner, flight, self._announce, self.config.agent_id)
        self.agent = Agent(f"uav{self.config.agent_id}", spec.build(), self._now_s, trace=self.trace)
        self.agent.update_facts(EXTRA_FACTS)
        self.operator = OperatorControl(self.config.agent_id, self.link, self.team, self.agent, self.planner)
        log.info("agent %d: base (%.1f, %.1f) m, cruise %.1f m above home, grid %d x %d cells of %g m",
                 self.config.agent_id, *self._base_xy_m, self._cruise_alt_m, self.spec.rows, self.spec.cols,
                 self.spec.resolution_m)

    async def _loop(self) -> AgentState:
        guard = asyncio.create_task(self._guard())
        try:
            return await self._cycles()
        finally:
            report_a_hung_shutdown(SHUTDOWN_REPORT_S)  # from here on, shutting down takes seconds
            guard.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await guard

    async def _guard(self) -> None:
        """The speed governor on every ``1 / guard_hz`` sim s of position reports, beside the cycles.

        Apart from the loop because a decision runs in a worker thread for tens to hundreds of
        milliseconds of wall time (``Executor.replan``): at speed-up 10 a 0.3 s decision on a loaded
        machine is 3 s of flight, and a UAV flew its blocked route into a cliff during one (valley,
        4 agents). So the guard integrates the sweeps that came since the last check (the cycles
        wait for the decision, which plans on a copy of the map), governs the speed on that map
        with the newest position, and holds the vehicle when the route it flies is blocked within
        its stopping distance (``Executor.stop_short_of_a_blocked_route``). Both assume the
        reaction time measured (``CheckGaps``): a gap between the guard's checks plus how far the
        vehicle ran ahead of the poses in hand (``companion.link_lag``; the guard sends the
        TIMESYNC requests).
        """
        rates, next_ms, last_ms = self.config.rates, 0, None
        while True:
            with contextlib.suppress(TimeoutError):
                await self.link.next_pose(rates.wake_timeout_s, not_before_ms=next_ms)
            now_ms = self.link.now_ms
            watching = not (self._vehicle_lost or self.operator.in_control)
            if now_ms is None or not self.link.status.in_air or not watching:
                last_ms = None
                continue
            if last_ms is not None and now_ms < last_ms:
                next_ms = 0  # the autopilot rebooted
            if now_ms < next_ms:
                continue
            self.link.probe_lag()
            if last_ms is not None:
                self._record_gap(now_ms - last_ms, now_ms)
            last_ms, next_ms = now_ms, next_wake_ms(now_ms, rates.guard_hz)
            self._integrate(self.link.drain_sweeps())
            self.executor.reaction_s = self.guard_gaps.reaction_s
            situation = self._situation(now_ms)
            await self.executor.govern_speed(situation)
            await self.executor.stop_short_of_a_blocked_route(situation)

    async def _cycles(self) -> AgentState:
        rates, agent = self.config.rates, self.agent
        agent.setup()
        agent.start()
        next_cycle_ms = next_tick_ms = next_state_ms = next_tiles_ms = 0
        while not self._stop.is_set():
            self._integrate(await self.link.next_sweeps(rates.wake_timeout_s, next_cycle_ms))
            now_ms = self.link.now_ms
            if self.last_ms is not None and now_ms < self.last_ms:
                log.warning("the autopilot's clock went back (%d -> %d ms): rebooted?", self.last_ms, now_ms)
                next_tick_ms = next_state_ms = next_tiles_ms = 0
            next_cycle_ms = next_wake_ms(now_ms, rates.cycle_hz)
            self.first_ms = now_ms if self.first_ms is None else self.first_ms
            self.last_ms = now_ms
            lost_changed = self._watch_vehicle_link()
            if lost_changed:
                # at once: the tick below may command the lost vehicle and wait out MAVSDK's
                # timeouts before the state goes out (a clean clone's CI read no vehicle_lost in 5 s)
                self._publish_state(now_ms)
            self.team.poll(now_ms)
            if now_ms >= next_tiles_ms:
                try:
                    self.team.publish_tiles(now_ms, rates.tile_min_interval_ms)
                except zenoh.ZError as error:
                    log.warning("tiles not published: %s", error)
                next_tiles_ms = next_due_ms(next_tiles_ms, now_ms, rates.tile_hz)
            if now_ms >= next_tick_ms or lost_changed:
                await self._think(now_ms)
                next_tick_ms = next_due_ms(next_tick_ms, now_ms, rates.agent_hz)
            if now_ms >= next_state_ms or lost_changed or agent.state in (AgentState.DONE, AgentState.FAILED):
                self._publish_state(now_ms)
                next_state_ms = next_due_ms(next_state_ms, now_ms, rates.state_hz)
            if agent.state in (AgentState.DONE, AgentState.FAILED):
                break
        return agent.state

    # --- the cycle's parts -----------------------------------------------------------------

    def _integrate(self, sweeps: list[tuple[Sweep, Pose]]) -> None:
        for sweep, pose in sweeps:
            if abs(pose.relative_alt_m - self._cruise_alt_m) > self._alt_tolerance_m:
                self.sweeps_skipped += 1
                continue
            bounds = integrate_sweep(self.grid, self._sensor, self._xy(pose), sweep.distances_m,
                                     sweep.angle_offset_deg)
            if not bounds.empty:
                self.team.mark_changed(bounds)
            self.sweeps_used += 1

    def _record_gap(self, gap_ms: int, now_ms: int) -> None:
        self.guard_gaps.record(gap_ms, now_ms, self.link.lag.latest_ms)
        if gap_ms > LONG_GAP_MS:
            log.warning("t=%.1f %.1f s sim since the last speed check: the companion fell behind its vehicle",
                        now_ms / 1000, gap_ms / 1000)

    def _team_link_facts(self) -> dict:
        """``link_ok`` and ``link_lost_s`` (sim seconds down) for the LostLink context.

        Sim time, because the mission's timeout is a flight decision (how long to hold without the
        team) and the autopilot's clock keeps running while Zenoh is down.
        """
        now_s = self._now_s()
        if self.team.connected:
            if self._team_lost_since_s is not None:
                log.warning("team link back after %.1f s sim", now_s - self._team_lost_since_s)
            self._team_lost_since_s = None
            return {"link_ok": True, "link_lost_s": 0.0}
        if self._team_lost_since_s is None:
            self._team_lost_since_s = now_s
            log.warning("team link lost: no Zenoh router or peer reachable")
        return {"link_ok": False, "link_lost_s": now_s - self._team_lost_since_s}

    def _watch_vehicle_link(self) -> bool:
        """Track a lost vehicle link (wall time); True when the link was just lost, came back, or
        has now been lost long enough to fail the mission."""
        if self.link.link_ok:
            back = self._lost_since_s is not None
            if back:
                log.warning("vehicle link back after %.1f s", time.monotonic() - self._lost_since_s)
            self._lost_since_s = None
            self._vehicle_lost = False
            return back
        now_s = time.monotonic()
        if self._lost_since_s is None:
            self._lost_since_s = now_s
            self.status = MissionStatus.VEHICLE_LOST
            log.warning("vehicle link lost (%s): no position for a while; the autopilot's failsafe flies "
                        "the vehicle", self.config.mavlink_url)
            return True
        lost = self.link.silent_s >= self.config.rates.vehicle_lost_after_s
        changed, self._vehicle_lost = lost != self._vehicle_lost, lost
        if changed:
            log.error("vehicle link lost for %.0f s: the mission fails",
                      self.config.rates.vehicle_lost_after_s)
        return changed

    async def _think(self, now_ms: int) -> None:
        """Planner checks, facts, ticks and commands at one instant."""
        agent, situation = self.agent, self._situation(now_ms)
        await self.operator.tend(now_ms)
        if self.operator.in_control:
            self.status = self._status()
            return
        await self._planner_checks(situation)
        situation = self._situation(self.link.now_ms)  # a decision took sim time: the vehicle moved on
        if self._home_route_blocked(situation):
            self._note(now_ms, "re-plan home (blocked)")
            await self.executor.return_home(situation)
        stop_reason = self._reposition_to_stop(situation)
        if stop_reason is not None:
            self._note(now_ms, f"reposition stopped ({stop_reason}): holding")
            await self.executor.execute((HoldPosition(),), situation)
        for _ in range(self.config.rates.max_ticks_per_cycle):
            situation = self._situation(self.link.now_ms)
            agent.update_facts(self._facts(situation))
            commands = agent.tick()
            self._last_chain = agent.active or self._last_chain
            if not commands:
                break
            await self.executor.execute(commands, situation)
        await self.executor.tend(situation)
        self.status = self._status()
        if self.explore_mark is None and self.status is MissionStatus.EXPLORING:
            self.explore_mark = (time.process_time(), now_ms)

    @property
    def steady_cpu_ms_per_sim_s(self) -> float | None:
        """Process CPU [ms] per sim second since the first decision (start-up and JIT excluded)."""
        if self.explore_mark is None or self.last_ms is None or self.last_ms <= self.explore_mark[1]:
            return None
        cpu_s, mark_ms = self.explore_mark
        return 1e6 * (time.process_time() - cpu_s) / (self.last_ms - mark_ms)

    async def _planner_checks(self, situation: Situation) -> None:
        active, planner = self.agent.active, self.planner
        if self._vehicle_lost or not active:
            return
        teammate_done = self.done_news.heard(self.team.states)
        if len(self.done_news.done) != planner.params.teammates_done:  # what a trip costs the team
            planner.params = replace(planner.params, teammates_done=len(self.done_news.done))
        if "Transit" in active and planner.plan is not None:
            reason = planner.replan_reason(situation.log_odds, situation.own_xy_m, situation.claims,
                                           situation.now_ms, teammate_done)
            if reason is not None:
                await self.executor.replan(situation, reason)
                self._note(situation.now_ms, f"re-plan ({reason.value})")
            elif self._claim_renew_ms is not None and situation.now_ms >= self._claim_renew_ms:
                self.executor.renew_claim(situation.now_ms)
        elif active[0] == "AwaitFrontier" and planner.due_in_wait(situation.now_ms):
            decision = await asyncio.to_thread(planner.decide, situation.map_snapshot(), situation.own_xy_m,
                                               situation.claims, situation.now_ms)
            self._note(situation.now_ms, f"{decision.status.value}: {decision.reason}")
        if planner.own_done and not self.team_done and self._teammates_done():
            self.team_done = True
            self._note(situation.now_ms, "team done: every alive teammate reports done")

    def _home_route_blocked(self, situation: Situation) -> bool:
        """Flying home on a route the map now says is blocked (terrain seen late, out of the unknown)."""
        path = _route_flown_in(self.agent, self.executor, "ReturnToBase")
        if path is None:
            return False
        return _flown_route_blocked(self.executor, self.planner, situation, path)

    def _reposition_to_stop(self, situation: Situation) -> str | None:
        """Why a starvation route being flown must stop now ("blocked", "done"), or None.

        A reposition route runs through unknown cells like any other, so it is judged on the map
        as the Transit route is; and once the agent's own map is done it leads nowhere. Flown on
        unchecked, one took a UAV into a mountain 75 s after it was planned (valley, 6 agents).
        """
        path = _route_flown_in(self.agent, self.executor, "AwaitFrontier")
        if path is None:
            return None
        if _flown_route_blocked(self.executor, self.planner, situation, path):
            return "blocked"
        return "done" if self.planner.own_done else None

    def _teammates_done(self) -> bool:
        states = self.team.states
        return all(member in states and states[member].status == MissionStatus.DONE
                   for member in self.team.members)

    def _facts(self, situation: Situation) -> dict:
        status, pose = self.link.status, self.link.status.pose
        plan, done = self.planner.plan, self.executor.state
        battery = status.battery_remaining if math.isfinite(status.battery_remaining) else 1.0
        goal_reached = plan is not None and done.flown_plan_id == plan.plan_id and (
            self.link.mission_finished
            or math.dist(situation.own_xy_m, plan.goal_xy_m) <= self.config.scenario.cell_size_m)
        to_base_m = math.dist(situation.own_xy_m, self._base_xy_m)
        return {
            "armed": status.armed,
            "in_air": status.in_air,
            "altitude_m": pose.relative_alt_m,
            "battery": float(battery),
            "distance_to_base_m": to_base_m,
            "vehicle_lost": self._vehicle_lost,
            **self._team_link_facts(),
            "team_done": self.team_done,
            "team_ready": self.team_start.ready(self.team.members, status.in_air, situation.now_ms),
            "launch_clear": self._launch_clear(situation.now_ms),
            "land_clear": self._land_clear(situation, to_base_m),
            "frontier_available": self.planner.frontier_available,
            "goal_selected": plan is not None,
            "goal_reached": bool(goal_reached),
            "scan_done": done.scan_done,
            PLAN_ID: plan.plan_id if plan is not None else 0,
            REPOSITION_ID: self.planner.reposition_id,
        }

    def _launch_clear(self, now_ms: int) -> bool:
        """No teammate climbing near this UAV's column, nor this UAV below its layer near one
        (``companion.launch_spacing``)."""
        scenario, status, pose = self.config.scenario, self.link.status, self.link.status.pose

        def climber(agent_id: int, xy_m: tuple[float, float], alt_m: float, in_air: bool) -> Climber:
            return Climber(xy_m, alt_m, scenario.cruise_altitude_m(agent_id), in_air)

        own = climber(self.config.agent_id, self._xy(pose), pose.alt_amsl_m - self.geo.alt0_m, status.in_air)
        teammates = [climber(member, (state.x_m, state.y_m), state.alt_m, state.in_air)
                     for member, state in self._teammate_states()]
        ready = status.in_air and pose.relative_alt_m >= self._cruise_alt_m - self._alt_tolerance_m
        return self.launch_spacing.clear(own, teammates, now_ms, ready)

    def _land_clear(self, situation: Situation, to_base_m: float) -> bool:
        """No teammate below this UAV flying through its column while it is over its base
        (``companion.landing_spacing``)."""
        status, pose = self.link.status, self.link.status.pose
        own = Mover(situation.own_xy_m, pose.alt_amsl_m - self.geo.alt0_m, status.in_air,
                    math.hypot(*pose.velocity_ned_m_s[:2]))
        teammates = [Mover((state.x_m, state.y_m), state.alt_m, state.in_air,
                           math.hypot(*state.vel_ned_m_s[:2])) for _, state in self._teammate_states()]
        ready = status.in_air and to_base_m <= self._base_radius_m
        return self.landing_spacing.clear(own, teammates, situation.now_ms, ready)

    def _teammate_states(self) -> list[tuple[int, StateMessage]]:
        """The latest state of each teammate of the scenario that is a member of the team now."""
        known = {spec.id for spec in self.config.scenario.agents}
        return [(member, state) for member, state in self.team.states.items()
                if member in self.team.members and member in known and member != self.config.agent_id]

    def _status(self) -> MissionStatus:
        agent = self.agent
        if agent.state is AgentState.FAILED:
            return MissionStatus.FAILED
        if self._lost_since_s is not None:
            return MissionStatus.VEHICLE_LOST
        if self.operator is not None and self.operator.in_control:
            return MissionStatus.OPERATOR
        if self.team_done:
            return MissionStatus.DONE
        active = agent.active
        if not active:
            return MissionStatus.LANDED if agent.state is AgentState.DONE else MissionStatus.LAUNCHING
        if active[0] == "AwaitFrontier" and self.planner.own_done:
            return MissionStatus.DONE
        return _CONTEXT_STATUS.get(active[0], MissionStatus.EXPLORING)

    def _publish_state(self, now_ms: int) -> None:
        status, pose = self.link.status, self.link.status.pose
        xy_m = self._xy(pose)
        self.odometry.update(xy_m, status.in_air, now_ms)
        active = self.agent.active or self._last_chain
        plan = self.planner.plan
        battery = status.battery_remaining if math.isfinite(status.battery_remaining) else 1.0
        path = self.executor.state.path_xy_m[:MAX_PATH_POINTS]
        message = StateMessage(
            sender=self.config.agent_id, sim_time_ms=now_ms, lat_deg=pose.lat_deg, lon_deg=pose.lon_deg,
            alt_m=pose.alt_amsl_m - self.geo.alt0_m, x_m=xy_m[0], y_m=xy_m[1],
            vel_ned_m_s=pose.velocity_ned_m_s, mode=status.flight_mode,
            context=active[0] if active else self.agent.mission.contexts.default,
            fuel_frac=battery, battery_frac=battery, health_frac=1.0,
            subcontext=active[1] if len(active) > 1 else None, armed=status.armed, in_air=status.in_air,
            goal_xy_m=plan.goal_xy_m if plan is not None else None, path_xy_m=path,
            distance_m=self.odometry.distance_m, status=self.status.value,
            takeoff_time_ms=self.odometry.takeoff_time_ms,
        )
        try:
            self.team.publish_state(message)
        except (ProtocolError, zenoh.ZError) as error:
            log.warning("state not published: %s", error)

    # --- helpers ---------------------------------------------------------------------------

    def _announce(self, intent: Intent) -> None:
        try:
            self.team.publish_intent(intent)
        except (ProtocolError, zenoh.ZError) as error:
            log.warning("intent not published: %s", error)
            return
        if intent.goal_xy_m is None:
            self._claim_renew_ms = None
        else:
            self._claim_renew_ms = (intent.sim_time_ms + intent.lease_expiry_ms) // 2

    def _situation(self, now_ms: int) -> Situation:
        claims = [allocation.as_claim() for allocation in self.team.allocations.values()]
        return Situation(now_ms, self._xy(self.link.status.pose), self.team.merged.log_odds, claims)

    def _xy(self, pose: Pose) -> tuple[float, float]:
        return world_xy_of(self.geo, pose)

    def _now_s(self) -> float:
        now_ms = self.link.now_ms
        return (now_ms or 0) / 1000.0

    def _note(self, now_ms: int, text: str) -> None:
        """Put a planner decision in the CxBR trace beside the agent's own events."""
        self.trace.record(TraceEvent(now_ms / 1000.0, self.agent.name, EventKind.FACT_INFERRED,
                                     {"fact": "decision", "value": text}))
