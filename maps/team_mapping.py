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
from maps.costs import InflationParams, ThesisCostParams, inflation_cost, release_start, thesis_cost
from maps.frontiers import Frontier, detect_frontiers, expected_gain
from maps.grid import GridSpec
from maps.paths import blocked_cells, cell_centres_xy_m, cell_of_xy, line_of_sight, simplify_path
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
    ``min_gain_cells``: a frontier whose sweep would see fewer unknown cells is not worth a flight.
    ``gain_discount``: share of a cell's worth removed when a teammate's claim covers it (ours).
    ``estimation_factor``: the thesis' over/under-estimation of the claim radius (thesis filter).
    ``piece_width_m``: frontier piece width, ``None`` = the sensor range; ``whole_regions`` keeps
    regions unsplit as the thesis does. ``escape_cost``: cost factor to leave a safety margin the
    vehicle is already in. ``path_tolerance``: the share of extra path cost a waypoint shortcut may
    add (``maps.paths.simplify_path``). ``lease_ms``: how long an announced claim holds [sim ms].

    Coverage (``strategy``, ``maps.coverage``): ``team_size`` splits the lanes (``None``: the highest
    agent id heard + 1), lanes ``lane_spacing_factor × 2 × sensor_range_m`` apart, a segment pending
    while more than ``lane_min_unknown_share`` of its rectangle is unknown; a run goes on along the
    lane up to ``lane_run_m``; a segment behind the heading costs ``lane_backtrack_m`` more, one per lane
    away from the agent's ``lane_change_m`` more (finish a lane before the next); helping
    in a teammate's block keeps ``steal_clearance_m`` from its claims; the frontier clean-up after
    the lanes needs ``cleanup_min_gain_cells`` of gain.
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
    lane_backtrack_m: float = 200.0
    lane_change_m: float = 150.0
    steal_clearance_m: float = 250.0
    cleanup_min_gain_cells: float = 3.0

    def __post_init__(self) -> None:
        for name, value, ok in (("sensor_range_m", self.sensor_range_m, self.sensor_range_m > 0),
                                ("lease_ms", self.lease_ms, self.lease_ms > 0),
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


def explore_params(strategy: Strategy, sensor_range_m: float, team_size: int | None = None) -> MappingParams:
    """The tuned parameters of a strategy (what ``skyscout bench maps --explore`` measured)."""
    if strategy is Strategy.FRONTIER:
        return MappingParams(sensor_range_m=sensor_range_m)
    return MappingParams(strategy=Strategy.COVERAGE, sensor_range_m=sensor_range_m, team_size=team_size,
                         lane_spacing_factor=0.95, cleanup_min_gain_cells=30.0)


@dataclass(frozen=True)
class Decision:
    """The outcome of one ``decide`` call.

    With ``status`` GO: ``goal_xy_m``, ``waypoints_xy_m`` (world x, y [m], after the start, ending
    at the goal), ``allocation`` to announce and the chosen ``frontier``. With STARVED or DONE those
    are empty and ``reason`` says why.
    """

    status: Status
    reason: str
    goal_xy_m: tuple[float, float] | None = None
    waypoints_xy_m: tuple[tuple[float, float], ...] = ()
    allocation: Allocation | None = None
    frontier: Frontier | None = None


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
) -> Decision:
    """One pass of the team algorithm for the UAV ``own_id`` at world ``own_xy_m`` [m], sim time ``now_ms``.

    ``states``: uint8 ``CellState`` ``(rows, cols)``; ``probability``: float occupancy probability,
    needed only by the thesis cost model. ``allocations``: the claims heard (own included; expired
    ones are ignored). Raises ``paths.OutsideGridError`` if the UAV is off the grid.
    """
    start_rc = cell_of_xy(own_xy_m, spec)
    cost = release_start(cost_map(states, probability, spec, params), states, start_rc, params.escape_cost)
    cost_field = cost_to_all(cost, spec, start_rc)
    own, teammates = alloc.split_allocations(allocations, own_id, now_ms)
    if params.strategy is Strategy.COVERAGE:
        lane_decision = _coverage_decision(states, spec, cost, cost_field, own_id, own, teammates, params,
                                           now_ms)
        if lane_decision is not None:
            return lane_decision
        params = replace(params, min_gain_cells=params.cleanup_min_gain_cells)
    claims = alloc.winning_claims(own, teammates)
    weight = None
    if params.allocation is AllocationMode.OURS and claims:
        weight = alloc.gain_weight(claims, spec, params.gain_discount)
    piece_width_m = None if params.whole_regions else (params.piece_width_m or params.sensor_range_m)
    frontiers = detect_frontiers(
        states, spec, cost_field, params.sensor_range_m, piece_width_m, weight, params.line_of_sight_gain
    )
    useful = [f for f in frontiers if f.gain_cells >= params.min_gain_cells]
    if not useful:
        return Decision(Status.DONE, f"no reachable frontier left ({len(frontiers)} without useful gain)")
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


_GAIN_RANGE_SHARE = 0.8  # a segment's gain is counted within 0.8 r: the sweep's edge cells are not sure


def _team_size(own_id: int, teammates: list[Allocation], params: MappingParams) -> int:
    heard = max([own_id, *(claim.agent_id for claim in teammates)]) + 1
    return max(params.team_size or 1, heard)


def _coverage_decision(
    states: np.ndarray,
    spec: GridSpec,
    cost: np.ndarray,
    field: CostField,
    own_id: int,
    own: Allocation | None,
    teammates: list[Allocation],
    params: MappingParams,
    now_ms: int,
) -> Decision | None:
    """The next lane run for ``own``'s agent (``maps.coverage``), or None when no pending segment is left.

    The standing claim ``own`` gives the heading: a segment behind it costs ``lane_backtrack_m``
    more, so that a segment left pending by a shadow is not flown back to at once.
    """
    layout = coverage.lane_layout(spec, params.sensor_range_m, params.lane_spacing_factor)
    unknown = coverage.unknown_per_segment(states, layout)
    along, across = np.diff(layout.segment_edges), np.diff(layout.lane_edges)
    min_unknown = params.lane_min_unknown_share * float(np.median(across) * np.median(along))
    pending = unknown > min_unknown
    if not pending.any():
        return None
    blocks = coverage.lane_blocks(layout.lanes, _team_size(own_id, teammates, params))
    block = blocks[min(own_id, len(blocks) - 1)]
    min_move_cells = 0.5 * float(min(along.min(), across.min()))
    heading_rc = None
    if own is not None:
        own_r, own_c = (int(v) for v in spec.cell_of_xy(*own.goal_xy_m))
        heading_rc = (own_r - field.start_rc[0], own_c - field.start_rc[1])
        if math.hypot(*heading_rc) < 2 * min_move_cells:
            heading_rc = None  # at the run's end: no heading to keep
    own_lanes = np.zeros(layout.lanes, dtype=bool)
    own_lanes[block.start:block.stop] = True
    for helping in (False, True):
        lanes_mask = ~own_lanes if helping else own_lanes
        chosen = _nearest_segment(states, pending & lanes_mask[:, None], layout, field, min_move_cells,
                                  teammates if helping else [], params, spec, min_unknown, heading_rc)
        if chosen is not None:
            break
    else:
        return None
    (lane, segment), goal_rc = chosen
    run_rc = _lane_run(pending, layout, lane, segment, goal_rc, field.cost_m, states, spec, params)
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
    role = "helping in lane" if not own_lanes[lane] else "lane"
    return Decision(Status.GO, f"coverage: {role} {lane} segment {segment}, run of {len(run_rc)}",
                    goal_xy_m=waypoints[-1], waypoints_xy_m=waypoints, allocation=claim)


def _nearest_segment(states: np.ndarray, pending: np.ndarray, layout: coverage.LaneLayout, field: CostField,
                     min_move_cells: float, avoid: list[Allocation], params: MappingParams, spec: GridSpec,
                     min_gain_cells: float, heading_rc: tuple[int, int] | None = None,
                     ) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """The pending segment with the cheapest reachable goal, at least ``min_move_cells`` away.

    A goal must see at least ``min_gain_cells`` unknown cells (line of sight), so that unknown cells
    no sweep can reach (inside obstacles, behind walls) do not hold an agent at their segment.
    """
    start_r, start_c = field.start_rc
    clearance_m = params.steal_clearance_m
    across_cell = start_c if layout.vertical else start_r
    here_lane = int(np.searchsorted(layout.lane_edges, across_cell, side="right")) - 1
    ranked = []
    for lane, segment in np.argwhere(pending):
        goal = coverage.segment_goal(field.cost_m, layout, int(lane), int(segment))
        if goal is None or math.hypot(goal[0] - start_r, goal[1] - start_c) < min_move_cells:
            continue
        if avoid:
            goal_xy = spec.xy_of_cell(*goal)
            if any(math.dist(goal_xy, claim.goal_xy_m) < clearance_m for claim in avoid):
                continue
        behind = heading_rc is not None and (
            (goal[0] - start_r) * heading_rc[0] + (goal[1] - start_c) * heading_rc[1] < 0)
        penalty_m = params.lane_backtrack_m * behind + params.lane_change_m * abs(int(lane) - here_lane)
        ranked.append((float(field.cost_m[goal]) + penalty_m, int(lane), int(segment), goal))
    if not ranked:
        return None
    ranked.sort()
    goals = np.array([entry[3] for entry in ranked], dtype=np.int64)
    gains, _ = expected_gain(states, goals, spec, _GAIN_RANGE_SHARE * params.sensor_range_m)
    for (_, lane, segment, goal), gain in zip(ranked, gains, strict=True):
        if gain >= min_gain_cells:
            return (lane, segment), goal
    return None


def _lane_run(pending: np.ndarray, layout: coverage.LaneLayout, lane: int, segment: int,
              goal_rc: tuple[int, int], cost_m: np.ndarray, states: np.ndarray, spec: GridSpec,
              params: MappingParams) -> list[tuple[int, int]]:
    """Cells to fly on from the chosen segment along its lane, while segments stay pending and clear.

    The direction with more consecutive pending segments wins; the run stops at ``lane_run_m``.
    """
    segment_m = float(np.mean(np.diff(layout.segment_edges))) * spec.resolution_m
    most = max(0, int(params.lane_run_m / segment_m))
    blocked = blocked_cells(cost_m, states)
    best: list[tuple[int, int]] = []
    for step in (1, -1):
        run, here, k = [], goal_rc, segment + step
        while 0 <= k < layout.segments and pending[lane, k] and len(run) < most:
            nxt = layout.centre_rc(lane, k)
            if not np.isfinite(cost_m[nxt]) or not line_of_sight(blocked, here, nxt):
                break
            run.append(nxt)
            here, k = nxt, k + step
        if len(run) > len(best):
            best = run
    return best
