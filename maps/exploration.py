"""Headless team exploration: N UAVs on a world's ground truth, driven by ``team_mapping.decide``.

The full stack (SITL, companions, Zenoh) takes an hour of machine time for one valley run; this
simulator answers "how good is the planner" in seconds. Each UAV flies its waypoints at
``speed_m_s``, sweeps every ``sweep_period_ms`` (the SITL rangefinder's exact beams,
``maps.bench.TruthSweep``, into the 72-sector log-odds model) and re-decides on the companion's
triggers (``companion.mapping_planner``): goal reached, route blocked, goal taken by a teammate,
goal seen (no unknown cell left around it, after ``seen_hold_ms``), plan stale
(``replan_period_ms``); STARVED agents fly the unclaimed pick without claiming it and DONE agents
hold, both looking again every ``await_period_ms``. Triggers are checked every ``check_period_ms``,
coarser than the companion's agent tick, to stay cheap.

The team map is one log-odds grid every sweep goes into (the perfect merge); decisions see a
snapshot of it refreshed every ``share_period_ms`` (0: always the latest), which models the team
link's delay. Mapping time runs from the first move to the moment every agent's latest decision
is DONE; coverage and accuracy are the referee's (``sitl.referee.score_map``). Rejected: importing
the companion's planner — ``maps`` is the core the companion builds on, not the other way round.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from maps.allocation import Allocation
from maps.bench import TruthSweep, advance_along
from maps.costs import escape_reach_cells, release_start
from maps.grid import CellState, OccupancyGrid, classify
from maps.paths import OutsideGridError, blocked_cells, cell_of_xy, polyline_clear
from maps.sensor_model import SensorModel, integrate_sweep
from maps.target_memory import TargetMemory
from maps.team_mapping import Decision, MappingParams, Status, cost_map, decide
from maps.world import World
from sitl.referee import coverage_bound, score_map


@dataclass(frozen=True)
class ExploreConfig:
    """The simulated team: size, speed [m/s], cadences [sim ms], the time limit [s]."""

    agents: int = 1
    speed_m_s: float = 10.0
    sweep_period_ms: int = 100
    check_period_ms: int = 1_000
    replan_period_ms: int = 5_000
    seen_hold_ms: int = 2_000
    await_period_ms: int = 2_000
    share_period_ms: int = 0
    start_spacing_m: float = 10.0
    max_time_s: float = 20_000.0

    def __post_init__(self) -> None:
        if self.agents < 1 or self.speed_m_s <= 0 or self.sweep_period_ms <= 0 or self.check_period_ms <= 0:
            raise ValueError(f"ExploreConfig: agents, speed and periods must be positive: {self!r}")


@dataclass
class _Agent:
    """One simulated UAV's mutable state (private to the loop)."""

    agent_id: int
    xy_m: tuple[float, float]
    route: list[tuple[float, float]] = field(default_factory=list)
    goal_xy_m: tuple[float, float] | None = None
    claim: Allocation | None = None
    last: Decision | None = None
    decided_ms: int = -(10**9)
    distance_m: float = 0.0
    targets: TargetMemory = field(default_factory=TargetMemory)


@dataclass(frozen=True)
class ExploreResult:
    """What a run measured; times in s, distances in m, coverage and accuracy in [0, 1]."""

    agents: int
    complete: bool
    mapping_time_s: float
    bound_s: float
    efficiency: float
    coverage: float
    accuracy: float
    distance_m: tuple[float, ...]
    decisions: int
    collisions: int
    states: np.ndarray = field(repr=False, compare=False)

    def figures(self) -> dict:
        """The JSON-ready figures (``skyscout bench maps --explore``)."""
        return {
            "agents": self.agents,
            "complete": self.complete,
            "mapping_time_s": round(self.mapping_time_s, 1),
            "bound_s": round(self.bound_s, 1),
            "efficiency": round(self.efficiency, 3),
            "coverage": round(self.coverage, 4),
            "accuracy": round(self.accuracy, 4),
            "distance_per_agent_m": [round(d, 1) for d in self.distance_m],
            "distance_total_m": round(sum(self.distance_m), 1),
            "decisions": self.decisions,
            "collisions": self.collisions,
        }


def _replan_due(agent: _Agent, states: np.ndarray, blocked: np.ndarray, world: World,
                claims: dict[int, Allocation], now_ms: int, config: ExploreConfig,
                escape_reach: float) -> bool:
    """The companion's triggers (``MappingPlanner.replan_reason`` and the wait period)."""
    if agent.last is None or agent.last.status is not Status.GO:
        return now_ms - agent.decided_ms >= config.await_period_ms
    if not agent.route:
        return True
    own = agent.claim
    if own is not None and any(other.agent_id != agent.agent_id and other.active(now_ms)
                               and own.overlaps(other) and not own.beats(other) for other in claims.values()):
        return True
    if not polyline_clear(blocked, world.grid_spec, [agent.xy_m, *agent.route]):
        start_rc = cell_of_xy(agent.xy_m, world.grid_spec)
        if not blocked[start_rc] or states[start_rc] == CellState.OCCUPIED:
            return True
        # inside a margin: the route may leave it, not run on beside or into the obstacle
        released = release_start(np.where(blocked, np.inf, 1.0), states, start_rc, 1.0, escape_reach)
        if not polyline_clear(blocked_cells(released, states), world.grid_spec, [agent.xy_m, *agent.route]):
            return True
    age_ms = now_ms - agent.decided_ms
    goal_rc = cell_of_xy(agent.goal_xy_m, world.grid_spec)
    around = states[max(goal_rc[0] - 1, 0):goal_rc[0] + 2, max(goal_rc[1] - 1, 0):goal_rc[1] + 2]
    if age_ms >= config.seen_hold_ms and not (around == CellState.UNKNOWN).any():
        return True
    return age_ms >= config.replan_period_ms


def _decide(agent: _Agent, states: np.ndarray, world: World, claims: dict[int, Allocation],
            params: MappingParams, now_ms: int) -> Decision:
    """Run ``decide`` for ``agent`` and apply it as the companion does (claim, route, reposition)."""
    spec = world.grid_spec
    held = [claim for claim in claims.values() if claim.agent_id != agent.agent_id]
    if agent.claim is not None:
        held.append(agent.claim)
    shunned = agent.targets.shunned(now_ms)
    decision = decide(states, None, spec, agent.xy_m, agent.agent_id, held, params, now_ms, shunned,
                      agent.targets.front)
    agent.last, agent.decided_ms = decision, now_ms
    if decision.status is Status.GO:
        agent.targets.chose(decision.target, now_ms)
        agent.route, agent.goal_xy_m, agent.claim = list(decision.waypoints_xy_m), decision.goal_xy_m, \
            decision.allocation
        claims[agent.agent_id] = decision.allocation
        return decision
    agent.claim = None
    claims.pop(agent.agent_id, None)
    agent.route, agent.goal_xy_m = [], None
    if decision.status is Status.STARVED:
        unclaimed = decide(states, None, spec, agent.xy_m, agent.agent_id, [], params, now_ms, shunned,
                           agent.targets.front)
        if unclaimed.status is Status.GO:
            agent.route = list(unclaimed.waypoints_xy_m)
    return decision


def explore(world: World, params: MappingParams, config: ExploreConfig,
            model: SensorModel | None = None) -> ExploreResult:
    """Map ``world`` with ``config.agents`` UAVs planning with ``params``; deterministic."""
    model = model or SensorModel(max_range_m=params.sensor_range_m)
    if params.home_xy_m is None:
        params = replace(params, home_xy_m=world.base_xy_m)  # what a companion learns from its autopilot
    spec = world.grid_spec
    truth = TruthSweep(np.asarray(world.ground_truth_occupied), spec, model.max_range_m)
    occupied = np.asarray(world.ground_truth_occupied)
    grid = OccupancyGrid(spec)
    base_x, base_y = world.base_xy_m
    offset = (config.agents - 1) / 2
    agents = [_Agent(i, (base_x + (i - offset) * config.start_spacing_m, base_y))
              for i in range(config.agents)]
    claims: dict[int, Allocation] = {}
    step_m = config.speed_m_s * config.sweep_period_ms / 1000.0
    ticks_per_check = max(1, round(config.check_period_ms / config.sweep_period_ms))
    states = classify(grid.log_odds)
    shared_ms = 0
    decisions = collisions = 0
    started_ms: int | None = None
    finished_ms: int | None = None
    limit_ms = round(config.max_time_s * 1000)
    now_ms = 0
    escape_reach = escape_reach_cells(params.inflation, spec.resolution_m)
    while now_ms <= limit_ms:
        for agent in agents:
            agent.xy_m = _clamped(agent.xy_m, world)
            integrate_sweep(grid, model, agent.xy_m, truth.ranges_m(agent.xy_m))
        tick = now_ms // config.sweep_period_ms
        if tick % ticks_per_check == 0:
            if now_ms - shared_ms >= config.share_period_ms or now_ms == 0:
                states, shared_ms = classify(grid.log_odds), now_ms
            blocked = blocked_cells(cost_map(states, None, spec, params), states)
            for agent in agents:
                if _replan_due(agent, states, blocked, world, claims, now_ms, config, escape_reach):
                    done = sum(other is not agent and other.last is not None
                               and other.last.status is Status.DONE for other in agents)
                    _decide(agent, states, world, claims, replace(params, teammates_done=done), now_ms)
                    decisions += 1
            if all(agent.last is not None and agent.last.status is Status.DONE for agent in agents):
                finished_ms = now_ms
                break
        for agent in agents:
            if agent.route:
                started_ms = now_ms if started_ms is None else started_ms
                before = agent.xy_m
                agent.xy_m, agent.route = advance_along(agent.xy_m, agent.route, step_m)
                agent.distance_m += math.dist(before, agent.xy_m)
                row, col = _cell(agent.xy_m, world)
                collisions += bool(occupied[row, col])
        now_ms += config.sweep_period_ms
    final = classify(grid.log_odds)
    score = score_map(world, final)
    bound_s = coverage_bound(world, config.agents, model.max_range_m, config.speed_m_s).bound_s
    end_ms = finished_ms if finished_ms is not None else now_ms
    mapping_time_s = (end_ms - (started_ms or 0)) / 1000.0
    return ExploreResult(
        agents=config.agents,
        complete=finished_ms is not None,
        mapping_time_s=mapping_time_s,
        bound_s=bound_s,
        efficiency=bound_s / mapping_time_s if mapping_time_s > 0 else 0.0,
        coverage=score.coverage,
        accuracy=score.accuracy,
        distance_m=tuple(agent.distance_m for agent in agents),
        decisions=decisions,
        collisions=collisions,
        states=final,
    )


def _clamped(xy_m: tuple[float, float], world: World) -> tuple[float, float]:
    """``xy_m`` kept half a cell inside the grid (a planner start must be on it)."""
    spec, half = world.grid_spec, world.grid_spec.resolution_m / 2
    x0, y0 = spec.origin_xy_m
    return (min(max(xy_m[0], x0 + half), x0 + spec.cols * spec.resolution_m - half),
            min(max(xy_m[1], y0 + half), y0 + spec.rows * spec.resolution_m - half))


def _cell(xy_m: tuple[float, float], world: World) -> tuple[int, int]:
    try:
        return cell_of_xy(xy_m, world.grid_spec)
    except OutsideGridError:
        return cell_of_xy(_clamped(xy_m, world), world.grid_spec)
