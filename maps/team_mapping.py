"""The team mapping algorithm of thesis 4.3 as one pure decision: map + claims in, where to go out.

Each call runs the loop body of 4.3 once — list the frontiers, filter them by teammates' claims,
select one, plan the path — and returns a ``Decision`` the caller (the companion's mapping
context) acts on: fly the waypoints and announce the claim, or handle starvation (4.3.1) or the
end of the map. It keeps no state between calls: the caller passes its own standing claim back in
with the teammates' ones, and re-decides when it reaches the goal or the map changes enough.
Rejected: a planner object that remembers its own claim — after a restart, or when its claim's
lease lapses unheard, it would disagree with what the team actually holds; the claims heard are
the one truth both sides of a conflict decide on.

Our defaults differ from the thesis' in each step, every thesis choice stays one parameter away
(``MappingParams.thesis()``):

| step | thesis | ours (default) |
|---|---|---|
| costs | smoothed probability × sensitivity | obstacle distance: forbidden margin + decaying cost |
| frontiers | every frontier point | regions cut into sensor-wide pieces, goal reachable |
| selection | greedy (nearest) or lowest cost (A* per frontier) | utility = gain − λ·cost from one Dijkstra |
| allocation | drop frontiers near claims | discount gain near claims; conflicts by cost, id |
| path | A* cells | Dijkstra tree, simplified to collision-free waypoints |

DONE means no reachable frontier with a useful gain is left for anyone (claims do not matter);
STARVED means there are some, but teammates hold them all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import Enum

import numpy as np

from maps import allocation as alloc
from maps import coverage
from maps.allocation import Allocation, AllocationMode
from maps.costs import (
    InflationParams,
    ThesisCostParams,
    escape_reach_cells,
    inflation_cost,
    release_start,
    thesis_cost,
)
from maps.frontiers import Frontier, detect_frontiers, expected_gain, frontier_mask, reach_window
from maps.grid import CellState, GridSpec
from maps.paths import blocked_cells, cell_centres_xy_m, cell_of_xy, simplify_path
from maps.search import CostField, cost_to_all


class Strategy(Enum):
    """What an agent goes for: coverage lanes then frontiers (``maps.coverage``), or frontiers only."""

    COVERAGE = "coverage"
    FRONTIER = "frontier"


class Selection(Enum):
    """How to pick among the candidate frontiers (thesis 4.2.1 and Burgard et al. 2005)."""

    GREEDY = "greedy"
    LOWEST_COST = "lowest_cost"
    UTILITY = "utility"


class CostModel(Enum):
    """Which cost map to plan on (``maps.costs``)."""

    THESIS = "thesis"
    INFLATION = "inflation"


class Status(Enum):
    """What the decision says to do."""

    GO = "go"
    STARVED = "starved"
    DONE = "done"


@dataclass(frozen=True)
class MappingParams:
    """Everything the decision can be tuned with; units in the names.

    ``utility_lambda_m2_per_m``: map area [m²] one metre of path cost is worth (utility selection).
    ``min_gain_cells``: a frontier whose sweep would see fewer unknown cells is not worth a flight;
    nor is one whose gain [m²] is under ``min_gain_m2_per_m`` times its path cost [m] (0: any way),
    times ``1 + teammates_done``: a teammate that said done waits for the team's done, so a trip
    flown then costs its time too (see ``decide``).
    ``gain_discount``: share of a cell's worth removed when a teammate's claim covers it (ours).
    ``estimation_factor``: the thesis' over/under-estimation of the claim radius (thesis filter).
    ``piece_width_m``: frontier piece width, ``None`` = the sensor range; ``whole_regions`` keeps
    regions unsplit as the thesis does. ``escape_cost``: cost factor to leave a safety margin the
    vehicle is already in. ``path_tolerance``: the share of extra path cost a waypoint shortcut may
    add (``maps.paths.simplify_path``). ``lease_ms``: how long an announced claim holds [sim ms].

    Coverage (``strategy``, ``maps.coverage``): ``team_size`` splits the lanes (``None``: the highest
    agent id heard + 1), lanes ``lane_spacing_factor × 2 × sensor_range_m`` apart, a segment pending
    while more than ``lane_min_unknown_share`` of its rectangle is unknown; each block is swept in
    boustrophedon order from ``home_xy_m`` (where the team took off; ``None``: the grid's centre); a
    run goes on along the lane up to ``lane_run_m``; a segment needing a detour of more than
    ``lane_detour_m`` over the straight line is left for the clean-up; a pocket the sweep has passed
    is cleaned up on the way when within ``local_cleanup_m`` of path cost (the lane decision's
    search settles only as far as its candidates need, ``CostField.reach``);
    helping in a teammate's block keeps ``steal_clearance_m`` from its claims; clean-ups need
    ``cleanup_min_gain_cells`` of gain.

    ``coverage_goal``: the share of the area the mission must know. Once the useful frontiers'
    sweeps would see at most ``1 − coverage_goal`` of the known cells (counted once, however many
    pieces see them), the map is DONE: the last pockets cost a flight across the area each (6
    agents on valley: 99 % known at 1109 s, done at 1269 s). 1.0: every useful frontier is flown.
    Every lane step, help trip, leftover or pocket is flown only while the map is short of that
    goal: without the check, a UAV alone on valley flew 490 s back for segments left behind ridges
    after it had mapped 99 %, and with 4 agents in the full stack one said DONE at 1,501 s while
    its teammates' near steps went on to 1,747 s for 0.2 % of the area.
    """

    selection: Selection = Selection.UTILITY
    allocation: AllocationMode = AllocationMode.OURS
    cost_model: CostModel = CostModel.INFLATION
    inflation: InflationParams = field(default_factory=InflationParams)
    thesis_costs: ThesisCostParams = field(default_factory=ThesisCostParams)
    sensor_range_m: float = 30.0
    piece_width_m: float | None = None
    whole_regions: bool = False
    line_of_sight_gain: bool = True
    min_gain_cells: float = 3.0
    min_gain_m2_per_m: float = 0.0
    utility_lambda_m2_per_m: float = 2.0
    gain_discount: float = 1.0
    estimation_factor: float = 1.0
    lease_ms: int = 60_000
    escape_cost: float = 50.0
    path_tolerance: float = 0.05
    strategy: Strategy = Strategy.FRONTIER
    team_size: int | None = None
    lane_spacing_factor: float = 0.9
    lane_min_unknown_share: float = 0.1
    lane_run_m: float = 300.0
    steal_clearance_m: float = 250.0
    lane_detour_m: float = 250.0
    local_cleanup_m: float = 150.0
    cleanup_min_gain_cells: float = 3.0
    home_xy_m: tuple[float, float] | None = None
    coverage_goal: float = 1.0
    teammates_done: int = 0

    def __post_init__(self) -> None:
        for name, value, ok in (("sensor_range_m", self.sensor_range_m, self.sensor_range_m > 0),
                                ("coverage_goal", self.coverage_goal, 0.0 < self.coverage_goal <= 1.0),
                                ("lease_ms", self.lease_ms, self.lease_ms > 0),
                                ("teammates_done", self.teammates_done, self.teammates_done >= 0),
                                ("gain_discount", self.gain_discount, 0.0 <= self.gain_discount <= 1.0)):
            if not ok:
                raise ValueError(f"MappingParams: {name} = {value!r} is out of range")

    @classmethod
    def thesis(cls, **overrides) -> MappingParams:
        """The thesis' configuration (chapter 5 experiments): greedy, sensor-based allocation, 4.1 costs."""
        settings = {
            "selection": Selection.GREEDY,
            "allocation": AllocationMode.THESIS,
            "cost_model": CostModel.THESIS,
            "whole_regions": True,
            "line_of_sight_gain": False,
            "strategy": Strategy.FRONTIER,
        }
        settings.update(overrides)
        return cls(**settings)


MISSION_COVERAGE_GOAL = 0.995  # a mapping mission's default coverage goal (the issue asks for 0.99)
MISSION_SAFETY_RADIUS_M = 10.0  # a mapping mission's default clearance from walls (planner.safety_radius_m)


def explore_params(strategy: Strategy, sensor_range_m: float, team_size: int | None = None) -> MappingParams:
    """The tuned parameters of a strategy (what ``skyscout bench maps --explore`` measured).

    The coverage strategy ends at the companion's default coverage goal, so that the headless
    team stops when a scenario's would (at 1.0 it flew 4 % longer with 6 agents on valley). Both
    keep the companion's default clearance from walls: with the 2 m of ``InflationParams()`` the
    headless team flew where a companion's 10 m forbid, and met none of the full stack's end game
    (the twentieth stop, valley with 4 agents: 1617 s headless at 2 m, 1745 s at 10 m with the same
    long trips back for leftovers as the full stack's 1672–1739 s).
    """
    inflation = InflationParams(safety_radius_m=MISSION_SAFETY_RADIUS_M)
    if strategy is Strategy.FRONTIER:
        return MappingParams(sensor_range_m=sensor_range_m, inflation=inflation)
    return MappingParams(strategy=Strategy.COVERAGE, sensor_range_m=sensor_range_m, team_size=team_size,
                         lane_spacing_factor=0.95, cleanup_min_gain_cells=30.0, min_gain_m2_per_m=2.0,
                         coverage_goal=MISSION_COVERAGE_GOAL, inflation=inflation)


@dataclass(frozen=True)
class Decision:
    """The outcome of one ``decide`` call.

    With ``status`` GO: ``goal_xy_m``, ``waypoints_xy_m`` (world x, y [m], after the start, ending
    at the goal), ``allocation`` to announce, the chosen ``frontier`` or, for a coverage lane step,
    its ``target`` (lane, segment). With STARVED or DONE those are empty and ``reason`` says why.
    """

    status: Status
    reason: str
    goal_xy_m: tuple[float, float] | None = None
    waypoints_xy_m: tuple[tuple[float, float], ...] = ()
    allocation: Allocation | None = None
    frontier: Frontier | None = None
    target: tuple[int, int] | None = None


def cost_map(
    states: np.ndarray, probability: np.ndarray | None, spec: GridSpec, params: MappingParams
) -> np.ndarray:
    """The cost map ``params`` asks for (float64 ``(rows, cols)``, ``inf`` forbidden)."""
    if params.cost_model is CostModel.INFLATION:
        return inflation_cost(states, spec, params.inflation)
    if probability is None:
        raise ValueError("the thesis cost model needs the occupancy probability array")
    return thesis_cost(probability, params.thesis_costs, states)


def _select(candidates: list[Frontier], params: MappingParams, resolution_m: float) -> Frontier:
    cell_area_m2 = resolution_m * resolution_m
    if params.selection is Selection.GREEDY:
        return min(candidates, key=lambda f: (f.distance_m, f.goal_rc))
    if params.selection is Selection.LOWEST_COST:
        return min(candidates, key=lambda f: (f.path_cost_m, f.goal_rc))
    return max(
        candidates,
        key=lambda f: (
            f.unclaimed_gain_cells * cell_area_m2 - params.utility_lambda_m2_per_m * f.path_cost_m,
            tuple(-v for v in f.goal_rc),
        ),
    )


def decide(
    states: np.ndarray,
    probability: np.ndarray | None,
    spec: GridSpec,
    own_xy_m: tuple[float, float],
    own_id: int,
    allocations: list[Allocation],
    params: MappingParams,
    now_ms: int,
    shunned: frozenset[tuple[int, int]] = frozenset(),
    front: tuple[int, int] | None = None,
) -> Decision:
    """One pass of the team algorithm for the UAV ``own_id`` at world ``own_xy_m`` [m], sim time ``now_ms``.

    ``states``: uint8 ``CellState`` ``(rows, cols)``; ``probability``: float occupancy probability,
    needed only by the thesis cost model. ``allocations``: the claims heard (own included; expired
    ones are ignored). ``shunned``: coverage targets (lane, segment) not to choose now;
    ``front``: the coverage target this agent chose last, where its sweep stands (both
    ``maps.target_memory``; without ``front`` the standing claim stands for it). Raises
    ``paths.OutsideGridError`` if the UAV is off the grid.
    """
    start_rc = cell_of_xy(own_xy_m, spec)
    map_cost = cost_map(states, probability, spec, params)
    cost = release_start(map_cost, states, start_rc, params.escape_cost,
                         escape_reach_cells(params.inflation, spec.resolution_m))
    own, teammates = alloc.split_allocations(allocations, own_id, now_ms)
    if params.strategy is Strategy.COVERAGE:
        blocked = blocked_cells(map_cost, states)
        lanes = _lanes(states, spec, own_id, teammates, params, shunned)
        # the next lane step is near: the search settles only what the candidates need (CostField.reach)
        cost_field = cost_to_all(cost, spec, start_rc, params.local_cleanup_m)
        lane_decision = _coverage_decision(states, spec, cost, blocked, cost_field, lanes, own_id, own,
                                           teammates, params, now_ms, front)
        if lane_decision is not None and not _frontier_within_goal(states, params):
            return lane_decision
        params = replace(params, min_gain_cells=params.cleanup_min_gain_cells)
        cost_field.reach(math.inf)
    else:
        lane_decision = None
        cost_field = cost_to_all(cost, spec, start_rc)
    claims = alloc.winning_claims(own, teammates)
    weight = None
    if params.allocation is AllocationMode.OURS and claims:
        weight = alloc.gain_weight(claims, spec, params.gain_discount)
    piece_width_m = None if params.whole_regions else (params.piece_width_m or params.sensor_range_m)
    frontiers = detect_frontiers(
        states, spec, cost_field, params.sensor_range_m, piece_width_m, weight, params.line_of_sight_gain
    )
    cell_area_m2 = spec.resolution_m * spec.resolution_m
    # A trip's worth is counted in team time: the team's done waits for every UAV, so once
    # teammates have said done, each metre flown keeps them waiting too. Judged per UAV alone, a
    # pocket nearby was worth the trip to the one UAV still counting it and to none of the others,
    # whose maps had met the coverage goal: the team waited 20-40 s for 100-200 cells (valley, 6
    # agents at 12x; one UAV of four flew 973 m for 86 cells while three waited).
    min_gain_m2_per_m = params.min_gain_m2_per_m * (1 + params.teammates_done)
    useful = [f for f in frontiers if f.gain_cells >= params.min_gain_cells
              and f.gain_cells * cell_area_m2 >= min_gain_m2_per_m * f.path_cost_m]
    if not useful and lane_decision is None:
        if not (states == CellState.FREE).any():
            # a frontier borders known free space: without any, no frontier means no map, not done
            # (a companion's first decision can come before its first sweep at the flight level)
            return Decision(Status.STARVED, "nothing mapped free yet: waiting for the sensor")
        return Decision(Status.DONE, f"no reachable frontier left ({len(frontiers)} without useful gain)")
    if (left_cells := _left_cells(states, spec, useful, params)) is not None:
        return Decision(Status.DONE, f"{len(useful)} frontiers left, {left_cells:.0f} cells: within the "
                                     f"coverage goal {params.coverage_goal:g}")
    if lane_decision is not None:
        return lane_decision
    if params.allocation is AllocationMode.THESIS:
        candidates = alloc.thesis_filter(useful, teammates, params.estimation_factor)
    else:
        candidates = [f for f in useful if f.unclaimed_gain_cells >= params.min_gain_cells]
    if not candidates:
        holders = sorted({claim.agent_id for claim in teammates})
        reason = f"all {len(useful)} reachable frontiers are claimed by agents {holders}"
        return Decision(Status.STARVED, reason)
    chosen = _select(candidates, params, spec.resolution_m)
    path_rc = simplify_path(cost_field.path_to(chosen.goal_rc), cost, states, spec, params.path_tolerance)
    waypoints = cell_centres_xy_m(path_rc[1:] if len(path_rc) > 1 else path_rc, spec)
    claim = Allocation(
        agent_id=own_id,
        goal_xy_m=chosen.goal_xy_m,
        radius_m=params.sensor_range_m,
        lease_expiry_ms=now_ms + params.lease_ms,
        path_cost_m=chosen.path_cost_m,
    )
    return Decision(
        Status.GO,
        f"{params.selection.value} pick of {len(candidates)} frontiers",
        goal_xy_m=chosen.goal_xy_m,
        waypoints_xy_m=tuple((float(x), float(y)) for x, y in waypoints),
        allocation=claim,
        frontier=chosen,
    )


def load_decision_kernels(params: MappingParams) -> tuple[Decision, Decision]:
    """Compile the decision's kernels now (or load them from numba's cache), not at the first decision.

    A companion's first decision comes as its UAV reaches cruise altitude with the team waiting
    to leave: it took 390 ms of wall time where the next ones took 20–70 ms (valley, 6 agents,
    1.6 s of sim time at 4.7×). Two decisions on a small made-up map take both branches: the
    coverage lanes on a mostly unknown one, the frontiers (their gains, the coverage goal, the
    path) on a mostly known one; they are returned so that a test can tell they still do.
    """
    spec = GridSpec(80, 80, 5.0)
    params = replace(params, team_size=1, home_xy_m=spec.xy_of_cell(40, 5))
    start_xy_m = spec.xy_of_cell(40, 10)
    unknown = np.full(spec.shape, CellState.UNKNOWN, dtype=np.uint8)
    unknown[30:50, 0:20] = CellState.FREE
    known = np.full(spec.shape, CellState.FREE, dtype=np.uint8)
    known[0:4, 60:80] = CellState.UNKNOWN
    unknown[38:42, 25:55] = known[38:42, 25:55] = CellState.OCCUPIED
    return (decide(unknown, None, spec, start_xy_m, 0, [], params, 0),
            decide(known, None, spec, start_xy_m, 0, [], replace(params, strategy=Strategy.FRONTIER), 0))


def _left_cells(states: np.ndarray, spec: GridSpec, useful: list[Frontier], params: MappingParams,
                ) -> float | None:
    """The unknown cells the ``useful`` frontiers' sweeps would see together, if within the coverage goal.

    Their gains' sum first: pieces side by side see much the same cells, and the sum is never
    less than the union, which a second ray cast counts only when the sum is over the goal
    (headless valley, 6 agents, 99.5 % known: 2,375 cells summed, 849 seen together, 1,050 allowed).
    None when the map is short of the goal.
    """
    allowed = (1.0 - params.coverage_goal) * np.count_nonzero(states != CellState.UNKNOWN)
    left_cells = sum(f.gain_cells for f in useful)
    if left_cells > allowed:
        goals = np.array([f.goal_rc for f in useful], dtype=np.int64)
        gains, _ = expected_gain(states, goals, spec, params.sensor_range_m,
                                 line_of_sight=params.line_of_sight_gain, distinct=True)
        left_cells = float(gains.sum())
    return left_cells if left_cells <= allowed else None


def _frontier_within_goal(states: np.ndarray, params: MappingParams) -> bool:
    """The cheap test before the goal's whole-grid one: frontier cells no more than the goal leaves unknown.

    Every frontier cell borders unknown cells its sweep would see, so a long frontier is a map short
    of its goal: mid-sweep valley's runs to thousands of cells, and to 70–210 when it is done.
    Without this test the goal check (then for trips over 300 m only) searched the whole grid for
    every stale re-plan of a long transit (headless valley, 6 agents: 17.1 → 20.5 ms of CPU per
    decision, 17.2 with it, the same decisions; in the full stack the 6-agent factor fell from
    11.6–11.9× to 10.1–11.6×).
    """
    known = np.count_nonzero(states != CellState.UNKNOWN)
    return np.count_nonzero(frontier_mask(states)) <= (1.0 - params.coverage_goal) * known


_GAIN_RANGE_SHARE = 0.8  # a segment's gain is counted within 0.8 r: the sweep's edge cells are not sure
_GAIN_BATCH = 16  # segment goals whose gains are counted at once (most decisions need the first few)


def _team_size(own_id: int, teammates: list[Allocation], params: MappingParams) -> int:
    heard = max([own_id, *(claim.agent_id for claim in teammates)]) + 1
    return max(params.team_size or 1, heard)


@dataclass(frozen=True)
class _Lanes:
    """What one coverage decision knows about the lanes: layout, pending segments, the bars, the order.

    Built once per decision (``_lanes``): the map and the claims do not change between the bounded
    and the whole-grid attempt.
    """

    layout: coverage.LaneLayout
    pending: np.ndarray
    min_gain_cells: float
    min_move_cells: float
    gain_radius_m: float
    max_detour_m: float
    cost_per_m: float
    blocks: list[range]
    home_rc: tuple[int, int]
    order: coverage.SweepOrder


def _lanes(states: np.ndarray, spec: GridSpec, own_id: int, teammates: list[Allocation],
           params: MappingParams, shunned: frozenset[tuple[int, int]]) -> _Lanes:
    """The lane layout, its pending segments, the team's blocks and the own block's sweep order.

    A ``shunned`` segment is not pending: it is no lane step now, and no lane run goes through it.
    """
    layout = coverage.lane_layout(spec, params.sensor_range_m, params.lane_spacing_factor)
    unknown = coverage.unknown_per_segment(states, layout)
    along, across = np.diff(layout.segment_edges), np.diff(layout.lane_edges)
    min_unknown = params.lane_min_unknown_share * float(np.median(across) * np.median(along))
    pending = unknown > min_unknown
    for lane, segment in shunned:
        if 0 <= lane < pending.shape[0] and 0 <= segment < pending.shape[1]:
            pending[lane, segment] = False
    blocks = coverage.lane_blocks(layout.lanes, _team_size(own_id, teammates, params))
    home_xy_m = params.home_xy_m or spec.xy_of_cell(spec.rows // 2, spec.cols // 2)
    home_rc = tuple(int(v) for v in spec.cell_of_xy(*home_xy_m))
    order = coverage.sweep_order(layout, blocks[min(own_id, len(blocks) - 1)], home_rc)
    # a segment is worth a flight by the clean-up's bar: what a clean-up would leave, a lane leaves too
    return _Lanes(layout, pending, max(min_unknown, params.cleanup_min_gain_cells),
                  0.5 * float(min(along.min(), across.min())), _GAIN_RANGE_SHARE * params.sensor_range_m,
                  params.lane_detour_m, _straight_cost_per_m(params), blocks, home_rc, order)


def _coverage_decision(
    states: np.ndarray,
    spec: GridSpec,
    cost: np.ndarray,
    blocked: np.ndarray,
    field: CostField,
    lanes: _Lanes,
    own_id: int,
    own: Allocation | None,
    teammates: list[Allocation],
    params: MappingParams,
    now_ms: int,
    front: tuple[int, int] | None,
) -> Decision | None:
    """The next step of the coverage sweep (``maps.coverage``), or None when no lane work is left.

    In order: a pocket the own sweep has passed, if one is within ``local_cleanup_m``; else the own
    block's next pending segment in its boustrophedon order; else, when the own block is done, the
    last pending segment of the teammate's block with the most left (its owner works towards it),
    unless a segment the own sweep left behind (``_nearest_leftover``) is nearer than that.
    """
    order = lanes.order
    ahead = _first_pending(states, lanes, _not_passed(order, own, front, field.start_rc, lanes.layout, spec),
                           field, spec)
    claims = alloc.winning_claims(own, teammates)
    pocket = _nearby_pocket(states, spec, field, lanes, _swept_lanes(order, ahead), claims, params)
    if pocket is not None:
        return _go(pocket.goal_rc, [], field, cost, states, spec, own_id, params, now_ms,
                   f"coverage: clean-up of a passed pocket ({pocket.unclaimed_gain_cells:.0f} cells)",
                   frontier=pocket)
    if ahead is not None:
        (lane, segment), goal_rc = ahead
        run = _lane_run(lanes, lane, segment, order.step_of_lane[lane], goal_rc, blocked, states, spec,
                        params)
        return _go(goal_rc, run, field, cost, states, spec, own_id, params, now_ms,
                   f"coverage: lane {lane} segment {segment}, run of {len(run)}", target=(lane, segment))
    helped = _tail_of_busiest_block(states, spec, field, lanes, own_id, teammates, params)
    if helped is None:
        return None
    (lane, segment), goal_rc, step = helped
    leftover = _nearest_leftover(states, lanes, field, spec, float(field.cost_m[goal_rc]), own_id, teammates,
                                 params.steal_clearance_m)
    if leftover is not None:
        (lane, segment), goal_rc, step = leftover
        run = _lane_run(lanes, lane, segment, step, goal_rc, blocked, states, spec, params)
        return _go(goal_rc, run, field, cost, states, spec, own_id, params, now_ms,
                   f"coverage: leftover in lane {lane} segment {segment}, run of {len(run)}")
    run = _lane_run(lanes, lane, segment, step, goal_rc, blocked, states, spec, params, teammates)
    return _go(goal_rc, run, field, cost, states, spec, own_id, params, now_ms,
               f"coverage: helping in lane {lane} segment {segment}, run of {len(run)}",
               target=(lane, segment))


def _cost_limit_m(lanes: _Lanes, spec: GridSpec, start_rc: tuple[int, int], lane: int, segment: int) -> float:
    """The most a path to any cell of the segment may cost and still be flown (``_first_pending``)."""
    rows, cols = lanes.layout.rectangle(lane, segment)
    nearest_r = min(max(start_rc[0], rows.start), rows.stop - 1)
    nearest_c = min(max(start_rc[1], cols.start), cols.stop - 1)
    far_cells = math.hypot(rows.stop - rows.start, cols.stop - cols.start)  # the goal may lie across it
    straight_cells = math.hypot(nearest_r - start_rc[0], nearest_c - start_rc[1]) + far_cells
    return straight_cells * spec.resolution_m * lanes.cost_per_m + lanes.max_detour_m


def _straight_cost_per_m(params: MappingParams) -> float:
    """What a metre of straight flight costs at most away from obstacles (through unknown cells)."""
    if params.cost_model is CostModel.INFLATION and params.inflation.unknown_cost is not None:
        return max(1.0, params.inflation.unknown_cost)
    return 1.0


def _go(goal_rc: tuple[int, int], run_rc: list[tuple[int, int]], field: CostField, cost: np.ndarray,
        states: np.ndarray, spec: GridSpec, own_id: int, params: MappingParams, now_ms: int, reason: str,
        frontier: Frontier | None = None, target: tuple[int, int] | None = None) -> Decision:
    """A GO decision: the simplified path to ``goal_rc``, then on through ``run_rc``; the claim at its end."""
    path_rc = simplify_path(field.path_to(goal_rc), cost, states, spec, params.path_tolerance)
    cells = [tuple(int(v) for v in rc) for rc in (path_rc[1:] if len(path_rc) > 1 else path_rc)]
    cells += [rc for rc in run_rc if rc != cells[-1]]
    waypoints = tuple((float(x), float(y)) for x, y in cell_centres_xy_m(np.array(cells), spec))
    claim = Allocation(
        agent_id=own_id,
        goal_xy_m=waypoints[-1],
        radius_m=params.sensor_range_m,
        lease_expiry_ms=now_ms + params.lease_ms,
        path_cost_m=float(field.cost_m[goal_rc]),
    )
    return Decision(Status.GO, reason, goal_xy_m=waypoints[-1], waypoints_xy_m=waypoints, allocation=claim,
                    frontier=frontier, target=target)


def _first_pending(states: np.ndarray, lanes: _Lanes, segments: tuple[tuple[int, int], ...] | list,
                   field: CostField, spec: GridSpec, avoid: list[Allocation] = (), clearance_m: float = 0.0,
                   look_from_free: bool = False,
                   ) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """The first of ``segments`` that is pending, reachable, at least a half segment away and worth a look.

    Reachable: without a detour of more than ``lanes.max_detour_m`` over the straight line, costed
    as unknown (a segment behind a ridge is left to the clean-up, not reached by flying round the
    ridge). Worth a look: its goal sees at least ``lanes.min_gain_cells`` unknown cells (line of
    sight), so that unknown cells no sweep can reach (inside obstacles, behind walls) do not hold an
    agent there. A goal within ``clearance_m`` of a claim in ``avoid`` is skipped. With
    ``look_from_free`` a segment with known walls is looked at from a known free cell
    (``coverage.segment_goal``): a help trip's goals, which lie where the sweep is not. Gains are
    counted ``_GAIN_BATCH`` candidates at a time, and the search (``field``) is carried further only
    when the next candidate lies beyond it, so the order is followed only as far as needed.
    """
    batch = []
    for lane, segment in segments:
        if not lanes.pending[lane, segment]:
            continue
        limit_m = _cost_limit_m(lanes, spec, field.start_rc, lane, segment)
        if len(batch) == _GAIN_BATCH or limit_m > field.max_cost_m:  # the nearer ones first
            if (chosen := _first_worth_a_look(states, lanes, spec, batch)) is not None:
                return chosen
            batch = []
            field.reach(limit_m)
        goal = _acceptable_goal(lanes, lane, segment, field, spec, avoid, clearance_m,
                                states if look_from_free else None)
        if goal is not None:
            batch.append(((lane, segment), goal))
    return _first_worth_a_look(states, lanes, spec, batch)


def _acceptable_goal(lanes: _Lanes, lane: int, segment: int, field: CostField, spec: GridSpec,
                     avoid: list[Allocation], clearance_m: float, states: np.ndarray | None = None,
                     ) -> tuple[int, int] | None:
    """The segment's goal if it is reachable without too long a detour, far enough and clear of
    ``avoid`` (see ``_first_pending``); None otherwise. ``field`` must reach the segment's cost limit."""
    goal = coverage.segment_goal(field.cost_m, lanes.layout, lane, segment, states)
    if goal is None:
        return None
    start_r, start_c = field.start_rc
    straight_cells = math.hypot(goal[0] - start_r, goal[1] - start_c)
    detour_limit_m = straight_cells * spec.resolution_m * lanes.cost_per_m + lanes.max_detour_m
    if straight_cells < lanes.min_move_cells or field.cost_m[goal] > detour_limit_m:
        return None
    if _near_a_claim(goal, avoid, clearance_m, spec):
        return None
    return goal


def _near_a_claim(goal_rc: tuple[int, int], claims: list[Allocation], clearance_m: float,
                  spec: GridSpec) -> bool:
    """A claim's goal lies within ``clearance_m`` of ``goal_rc``: that goal is left to the claim's holder."""
    goal_xy_m = spec.xy_of_cell(*goal_rc)
    return any(math.dist(goal_xy_m, claim.goal_xy_m) < clearance_m for claim in claims)


def _first_worth_a_look(states: np.ndarray, lanes: _Lanes, spec: GridSpec,
                        batch: list[tuple[tuple[int, int], tuple[int, int]]],
                        ) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """The first candidate of ``batch`` whose goal sees at least ``lanes.min_gain_cells`` unknown cells."""
    if not batch:
        return None
    goals = np.array([goal for _, goal in batch], dtype=np.int64)
    gains, _ = expected_gain(states, goals, spec, lanes.gain_radius_m)
    return next((candidate for candidate, gain in zip(batch, gains, strict=True)
                 if gain >= lanes.min_gain_cells), None)


def _not_passed(order: coverage.SweepOrder, own: Allocation | None, front: tuple[int, int] | None,
                start_rc: tuple[int, int], layout: coverage.LaneLayout, spec: GridSpec,
                ) -> tuple[tuple[int, int], ...]:
    """The part of ``order`` the sweep has not passed yet, by the standing claim ``own`` and the ``front``.

    The claim's lane is the lane being swept: the lanes before it in the order and its segments
    more than one behind the UAV are passed (the one just behind is not: a UAV that came to the
    lane from the side has not flown it). A shadow left there is not flown back to at once (it
    went round a whole hill for one); it is a pocket for the clean-up once the next lane has
    looked at it. The lane of the last lane step (``front``) stands instead when it is later in
    the order: a passed pocket lies in a passed lane, and its claim alone moved the sweep back
    there (6 agents on valley: from a pocket 600 m round the south-east ridge for the lane left
    150 s before).
    A claim in the lane next to the block (a clean-up beside its edge) stands for that edge lane; a
    claim further out is a help trip, made when the whole block had been passed. A front outside
    the block is a help trip too, and so is a claim next to the block made on one: the neighbour's
    edge lane standing for the own first lane reopened the whole block (valley, 4 agents, full
    stack: a helper in lane 15 swept lane 16 again, 2 km, for one leftover segment). Without a claim
    (the first decision, a restart) only the front counts, and without either nothing is passed.
    """
    helping = front is not None and front[0] not in order.step_of_lane
    lane = None if front is None or helping else front[0]
    if own is not None:
        own_r, own_c = (int(v) for v in spec.cell_of_xy(*own.goal_xy_m))
        claimed_lane = coverage.lane_of_cell(layout, (own_r, own_c))
        claimed = _sweep_lane(order, claimed_lane)
        if claimed is None or (helping and claimed_lane not in order.step_of_lane):
            return ()
        lanes_in_order = list(order.step_of_lane)
        if lane is None or lanes_in_order.index(claimed) >= lanes_in_order.index(lane):
            lane = claimed
    elif front is None:
        return order.segments
    elif lane is None:
        return ()
    first = next(index for index, (each, _) in enumerate(order.segments) if each == lane)
    here = coverage.segment_of_cell(layout, start_rc)
    step = order.step_of_lane[lane]
    return tuple((each, segment) for each, segment in order.segments[first:]
                 if each != lane or (segment - here) * step >= -1)


def _sweep_lane(order: coverage.SweepOrder, lane: int) -> int | None:
    """The block lane ``lane`` stands for: itself, the edge lane for the lane next to the block, else None."""
    nearest = min(order.step_of_lane, key=lambda each: abs(each - lane))
    return nearest if abs(nearest - lane) <= 1 else None


def _swept_lanes(order: coverage.SweepOrder, ahead: tuple[tuple[int, int], tuple[int, int]] | None,
                 ) -> tuple[tuple[int, int], ...]:
    """The segments of the lanes wholly behind the sweep's front (all of them when the block is done).

    The front's own lane is not swept yet: what its pass left unknown beside an obstacle, the next
    lane's pass mostly sees.
    """
    if ahead is None:
        return order.segments
    front_lane = ahead[0][0]
    first = next(index for index, (lane, _) in enumerate(order.segments) if lane == front_lane)
    return order.segments[:first]


def _nearby_pocket(states: np.ndarray, spec: GridSpec, field: CostField, lanes: _Lanes,
                   swept: tuple[tuple[int, int], ...], claims: list[Allocation], params: MappingParams,
                   ) -> Frontier | None:
    """The cheapest frontier within ``local_cleanup_m`` that looks into the ``swept`` segments.

    Only their unknown cells count towards its gain, so the frontier along the next lane (which
    the sweep will see anyway) is not chased; a pocket left behind now would cost a flight back
    across the block at the end.
    """
    if not swept or params.local_cleanup_m <= 0:
        return None
    window = reach_window(field, spec, params.local_cleanup_m, params.sensor_range_m)
    if window is None:
        return None
    marked = np.zeros(lanes.pending.shape, dtype=bool)
    marked[tuple(np.array(swept).T)] = True
    # a sweep from a goal in the window sees no farther than the sensor range beyond it
    seen = _grown(window, math.ceil(params.sensor_range_m / spec.resolution_m) + 1, spec)
    weight = np.zeros(spec.shape)
    weight[seen] = coverage.segment_cells(lanes.layout, marked, seen)
    if claims:
        weight[seen] *= alloc.gain_weight(claims, spec, params.gain_discount)[seen]
    frontiers = detect_frontiers(states, spec, field, params.sensor_range_m, params.sensor_range_m, weight,
                                 params.line_of_sight_gain, max_cost_m=params.local_cleanup_m, window=window)
    near = [f for f in frontiers if f.unclaimed_gain_cells >= params.cleanup_min_gain_cells]
    return min(near, key=lambda f: (f.path_cost_m, f.goal_rc)) if near else None


def _grown(window: tuple[slice, slice], cells: int, spec: GridSpec) -> tuple[slice, slice]:
    rows, cols = window
    return (slice(max(rows.start - cells, 0), min(rows.stop + cells, spec.rows)),
            slice(max(cols.start - cells, 0), min(cols.stop + cells, spec.cols)))


def _tail_of_busiest_block(states: np.ndarray, spec: GridSpec, field: CostField, lanes: _Lanes, own_id: int,
                           teammates: list[Allocation], params: MappingParams,
                           ) -> tuple[tuple[int, int], tuple[int, int], int] | None:
    """Help where most is left: the last pending segment of that block, flown against its owner's order.

    The owner sweeps its block from the front, a helper from the back, so they meet instead of
    crossing; goals within ``steal_clearance_m`` of a teammate's claim are left to its holder.
    Only where the helper gets there before the owner would: the owner is still sweeping the block
    (it claims a goal there, ``_workers_in_block``) and the pending segments the owner sweeps
    before it reaches the helper's goal (``_pending_before``) are longer than the ride times the
    agents already working there (the owner and the helpers claiming goals in it), which sweep that
    much each while the helper rides; help pays only for what is left when it arrives. A helper
    flown across the area flip-flopped between the two outer blocks (valley, 4 agents) and came
    when their owners had finished. A segment with known walls is looked at from a known free
    cell: a goal in its unknown cells would lie inside the obstacle, reached through a gap in its
    flank. Returns the segment, its goal and the run's step.
    """
    left_per_block = [int(lanes.pending[block.start:block.stop].sum()) for block in lanes.blocks]
    ranked = sorted(((left, index) for index, left in enumerate(left_per_block) if index != own_id),
                    reverse=True)
    segment_m = lanes.layout.segment_length_m(spec.resolution_m)
    for left, index in ranked:
        if left == 0:
            break
        workers = _workers_in_block(lanes, index, teammates, spec)
        if index not in workers:
            continue
        order = coverage.sweep_order(lanes.layout, lanes.blocks[index], lanes.home_rc)
        chosen = _first_pending(states, lanes, order.segments[::-1], field, spec, teammates,
                                params.steal_clearance_m, look_from_free=True)
        if chosen is None:
            continue
        owner = next(claim for claim in teammates if claim.agent_id == index)
        ahead = _pending_before(order, lanes, owner, chosen[0], spec)
        if field.cost_m[chosen[1]] * len(workers) < ahead * segment_m:
            (lane, segment), goal_rc = chosen
            return (lane, segment), goal_rc, -order.step_of_lane[lane]
    return None


def _pending_before(order: coverage.SweepOrder, lanes: _Lanes, owner: Allocation, target: tuple[int, int],
                    spec: GridSpec) -> int:
    """The pending segments a block's owner sweeps before it reaches ``target``: those of the block's
    order from the lane of its claim on, up to ``target``. It is 0 for a target in a lane the owner
    has passed: what it left there it cleans up itself, or whoever is nearest once it has left the
    block (``_nearest_leftover``).

    Not the block's pending segments: those behind ridges, which no lane reaches, stay pending to
    the end, and counted as the owner's work they sent a helper 2.6 km across the area for the end
    of the owner's last lane, which the owner reached 190 s before it could (valley, 4 agents,
    full stack, the twenty-first stop).
    """
    goal_rc = tuple(int(v) for v in spec.cell_of_xy(*owner.goal_xy_m))
    lane = coverage.lane_of_cell(lanes.layout, goal_rc)  # in the block: the owner is among its workers
    first = next(index for index, (each, _) in enumerate(order.segments) if each == lane)
    last = order.segments.index(target)
    return int(sum(lanes.pending[each] for each in order.segments[first:last + 1]))


def _nearest_leftover(states: np.ndarray, lanes: _Lanes, field: CostField, spec: GridSpec, max_cost_m: float,
                      own_id: int, teammates: list[Allocation], clearance_m: float,
                      ) -> tuple[tuple[int, int], tuple[int, int], int] | None:
    """The pending segment a sweep left cheapest to reach by any path, if it costs at most ``max_cost_m``.

    What a sweep left behind a ridge (a detour over ``lanes.max_detour_m``) or passed: in the own
    block, or in a block whose owner has left it (``_workers_in_block``), whoever is nearest goes;
    a goal within ``clearance_m`` of a teammate's claim is left to it. Asked before a help trip of
    ``max_cost_m``, within which ``field`` is settled. Without it, on valley with 2 agents in the
    full stack, a UAV left 700 m of its last lane behind a ridge for a 2.3 km help trip that came
    when the work was done, and its teammate flew 1.8 km back for the lane at the end (3,151–3,342 s
    of a 3,351 s run). With the own block's only, a UAV rode 2.4 km back for a pocket its own sweep
    had left, 850 m from a teammate done with its block (the twentieth stop, valley, 4 agents).
    Worth a look as in ``_first_pending``. It is a clean-up, not a lane step: as the sweep's front
    it would reopen the lanes after its own in the order, whose first pending segment may lie across
    the block (valley, 4 agents, full stack: a UAV at a lane's north end flew 2.2 km to the south
    end of the lane before for one). Returns the segment, its goal and its lane's step.
    """
    start_r, start_c = field.start_rc
    own_block = min(own_id, len(lanes.blocks) - 1)
    orders = [lanes.order]
    for index, block in enumerate(lanes.blocks):
        if index != own_block and index not in _workers_in_block(lanes, index, teammates, spec):
            orders.append(coverage.sweep_order(lanes.layout, block, lanes.home_rc))
    step_of_lane = {lane: step for order in orders for lane, step in order.step_of_lane.items()}
    candidates = []
    for lane, segment in (target for order in orders for target in order.segments):
        if not lanes.pending[lane, segment]:
            continue
        goal = coverage.segment_goal(field.cost_m, lanes.layout, lane, segment, states)
        if (goal is None or field.cost_m[goal] > max_cost_m
                or math.hypot(goal[0] - start_r, goal[1] - start_c) < lanes.min_move_cells
                or _near_a_claim(goal, teammates, clearance_m, spec)):
            continue
        candidates.append((float(field.cost_m[goal]), (lane, segment), goal))
    candidates.sort()
    for first in range(0, len(candidates), _GAIN_BATCH):
        batch = [(target, goal) for _, target, goal in candidates[first:first + _GAIN_BATCH]]
        if (chosen := _first_worth_a_look(states, lanes, spec, batch)) is not None:
            (lane, segment), goal = chosen
            return (lane, segment), goal, step_of_lane[lane]
    return None


def _workers_in_block(lanes: _Lanes, block_index: int, teammates: list[Allocation], spec: GridSpec,
                      ) -> set[int]:
    """The teammates claiming a goal in the block: its owner, if still sweeping it, and its helpers.

    A block whose owner has left it keeps only what its lanes could not reach (pending segments
    behind ridges); a helper flown across the area for those came when nothing was left for a lane
    (valley, 4 agents: 170 s for one segment), and the clean-up's frontiers judge them better.
    """
    block = lanes.blocks[block_index]
    workers = set()
    for claim in teammates:
        goal_rc = tuple(int(v) for v in spec.cell_of_xy(*claim.goal_xy_m))
        if block.start <= coverage.lane_of_cell(lanes.layout, goal_rc) < block.stop:
            workers.add(claim.agent_id)
    return workers


def _lane_run(lanes: _Lanes, lane: int, segment: int, step: int, goal_rc: tuple[int, int],
              blocked: np.ndarray, states: np.ndarray, spec: GridSpec, params: MappingParams,
              avoid: list[Allocation] = ()) -> list[tuple[int, int]]:
    """Cells to fly on from the chosen segment along its lane (direction ``step``), while pending and clear.

    The run stops at ``lane_run_m``, so the next goal is already in the route and the UAV does not
    stop at each segment. Clear is judged on ``blocked``, the map's own forbidden cells: a margin
    released for the UAV to leave it (``costs.release_start``) is no place for a run, and the
    companion's route check, which does not release it, would call the route blocked at once. A
    helper's run (``avoid``: the teammates' claims) stops ``steal_clearance_m`` short of them: its
    claim sits at the run's end, and one inside a teammate's would be re-planned as taken at once.
    """
    layout = lanes.layout
    segment_m = layout.segment_length_m(spec.resolution_m)
    most = max(0, int(params.lane_run_m / segment_m))
    run, here, k = [], goal_rc, segment + step
    while 0 <= k < layout.segments and lanes.pending[lane, k] and len(run) < most:
        nxt = coverage.run_cell(blocked, layout, lane, k, here, states)
        if nxt is None:
            break
        if avoid and any(math.dist(spec.xy_of_cell(*nxt), claim.goal_xy_m) < params.steal_clearance_m
                         for claim in avoid):
            break
        run.append(nxt)
        here, k = nxt, k + step
    return run
