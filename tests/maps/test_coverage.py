"""Coverage lanes (``maps.coverage``) and the coverage strategy of ``decide``, on hand-built grids."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from maps import team_mapping
from maps.allocation import Allocation
from maps.coverage import (
    lane_blocks,
    lane_layout,
    run_cell,
    segment_cells,
    segment_goal,
    segment_of_cell,
    sweep_order,
    unknown_per_segment,
)
from maps.grid import CellState, GridSpec
from maps.paths import blocked_cells, line_of_sight, polyline_clear
from maps.search import cost_to_all
from maps.team_mapping import MappingParams, Status, Strategy, cost_map, decide

SPEC = GridSpec(120, 100, 5.0)  # 600 m × 500 m
RANGE_M = 60.0
PARAMS = MappingParams(strategy=Strategy.COVERAGE, sensor_range_m=RANGE_M, team_size=2)


def test_lanes_are_at_most_the_spacing_apart_and_every_lane_point_is_inside_the_area():
    layout = lane_layout(SPEC, RANGE_M, 0.9)
    assert layout.vertical, "lanes run along the longer side"
    gaps_m = np.diff(layout.lane_edges) * SPEC.resolution_m
    assert gaps_m.max() <= 0.9 * 2 * RANGE_M and layout.lane_edges[[0, -1]].tolist() == [0, SPEC.cols]
    points = [layout.centre_rc(lane, seg) for lane in range(layout.lanes) for seg in range(layout.segments)]
    rows, cols = np.array(points).T
    assert SPEC.contains(rows, cols).all()


@pytest.mark.parametrize(("lanes", "team"), [(5, 2), (24, 6), (3, 3), (2, 4)])
def test_lanes_are_split_into_contiguous_blocks_without_overlap(lanes, team):
    blocks = lane_blocks(lanes, team)
    assert len(blocks) == team
    flat = [lane for block in blocks for lane in block]
    assert flat == list(range(lanes)), "every lane in exactly one block, in order"
    sizes = [len(block) for block in blocks]
    assert max(sizes) - min(sizes) <= 1


def test_unknown_counts_per_segment_add_up_to_the_unknown_cells():
    states = np.full(SPEC.shape, CellState.FREE, dtype=np.uint8)
    rng = np.random.default_rng(3)
    states[rng.random(SPEC.shape) < 0.3] = CellState.UNKNOWN
    layout = lane_layout(SPEC, RANGE_M)
    counts = unknown_per_segment(states, layout)
    assert counts.shape == (layout.lanes, layout.segments)
    assert counts.sum() == np.count_nonzero(states == CellState.UNKNOWN)
    rows, cols = layout.rectangle(1, 2)
    assert counts[1, 2] == np.count_nonzero(states[rows, cols] == CellState.UNKNOWN)


def test_a_segment_goal_inside_an_obstacle_moves_to_its_cheapest_reachable_cell():
    layout = lane_layout(SPEC, RANGE_M)
    rows_index = np.arange(SPEC.rows, dtype=np.float64)[:, None]
    cost = np.broadcast_to(SPEC.rows - rows_index, SPEC.shape).copy()  # the UAV comes from the south
    centre = layout.centre_rc(0, 3)
    cost[centre[0] - 2:centre[0] + 3, centre[1] - 2:centre[1] + 3] = np.inf
    goal = segment_goal(cost, layout, 0, 3)
    rows, cols = layout.rectangle(0, 3)
    assert np.isfinite(cost[goal]) and goal[0] == rows.stop - 1, "looks from the side it comes from"
    cost[rows, cols] = np.inf
    assert segment_goal(cost, layout, 0, 3) is None


def test_a_segment_with_known_walls_is_looked_at_from_a_known_free_cell_however_cheap_the_unknown():
    layout = lane_layout(SPEC, RANGE_M)
    cost = np.ones(SPEC.shape)  # unknown cells are passable: a hill's inside through a gap in its flank
    rows, cols = layout.rectangle(0, 3)
    states = np.full(SPEC.shape, CellState.UNKNOWN, dtype=np.uint8)
    assert segment_goal(cost, layout, 0, 3, states) == layout.centre_rc(0, 3), "no wall: the centre"
    states[rows.start + 1, cols] = CellState.OCCUPIED  # the hill's flank
    assert segment_goal(cost, layout, 0, 3, states) is None, "nothing known free: no goal to look from"
    states[rows.start, cols.start] = CellState.FREE
    cost[rows.start, cols.start] = 50.0  # dearer than every unknown cell around it
    assert segment_goal(cost, layout, 0, 3, states) == (rows.start, cols.start)
    states[layout.centre_rc(0, 3)] = CellState.FREE
    assert segment_goal(cost, layout, 0, 3, states) == layout.centre_rc(0, 3)


def test_the_sweep_order_starts_at_the_block_edge_nearer_home_and_turns_back_each_lane():
    layout = lane_layout(SPEC, RANGE_M)
    block = range(0, 3)
    home_rc = (SPEC.rows - 1, SPEC.cols - 1)  # south-east corner
    order = sweep_order(layout, block, home_rc)
    assert [lane for lane, _ in order.segments[::layout.segments]] == [2, 1, 0]
    assert order.segments[0] == (2, layout.segments - 1), "first lane flown from its southern end"
    assert [order.step_of_lane[lane] for lane in (2, 1, 0)] == [-1, 1, -1]
    assert sorted(order.segments) == [(lane, seg) for lane in block for seg in range(layout.segments)]


def test_segment_cells_cover_exactly_the_marked_rectangles():
    layout = lane_layout(SPEC, RANGE_M)
    marked = np.zeros((layout.lanes, layout.segments), dtype=bool)
    marked[1, 2] = marked[3, 0] = True
    cells = segment_cells(layout, marked)
    expected = np.zeros(SPEC.shape, dtype=bool)
    for lane, seg in ((1, 2), (3, 0)):
        expected[layout.rectangle(lane, seg)] = True
    assert np.array_equal(cells, expected)


def _half_known_with_a_wall() -> np.ndarray:
    states = np.full(SPEC.shape, CellState.UNKNOWN, dtype=np.uint8)
    states[80:, :] = CellState.FREE
    states[60:100, 30:33] = CellState.OCCUPIED  # a wall across the first block's lanes
    return states


def test_lane_runs_never_cross_known_obstacles_and_agents_keep_to_their_blocks():
    states = _half_known_with_a_wall()
    blocked = blocked_cells(cost_map(states, None, SPEC, PARAMS), states)
    layout = lane_layout(SPEC, RANGE_M)
    blocks = lane_blocks(layout.lanes, 2)
    for agent, start_xy in ((0, (20.0, 580.0)), (1, (480.0, 580.0)), (0, (250.0, 450.0))):
        decision = decide(states, None, SPEC, start_xy, agent, [], PARAMS, 0)
        assert decision.status is Status.GO and decision.reason.startswith("coverage: lane")
        assert polyline_clear(blocked, SPEC, [start_xy, *decision.waypoints_xy_m])
        col = int(decision.goal_xy_m[0] // SPEC.resolution_m)
        lane = int(np.searchsorted(layout.lane_edges, col, side="right")) - 1
        assert lane in blocks[agent], f"agent {agent} left its block for lane {lane}"


def test_an_agent_whose_block_is_done_helps_away_from_the_teammates_claim():
    states = _half_known_with_a_wall()
    states[:, :50] = CellState.FREE  # agent 0's block is mapped
    sweeping = _claim_at((400.0, 100.0), agent=1)  # agent 1 is still sweeping its block
    decision = decide(states, None, SPEC, (100.0, 300.0), 0, [sweeping], PARAMS, 0)
    assert decision.status is Status.GO and decision.reason.startswith("coverage: helping")
    assert decision.goal_xy_m[0] >= 250.0
    assert math.dist(decision.goal_xy_m, sweeping.goal_xy_m) >= PARAMS.steal_clearance_m


def test_no_help_for_a_block_its_owner_has_left_or_one_it_would_finish_first():
    """A helper flown across valley for what its owner had left behind came 170 s too late."""
    states = _half_known_with_a_wall()
    states[:, :50] = CellState.FREE
    left = _claim_at((100.0, 500.0), agent=1)  # agent 1 works outside its block
    decision = decide(states, None, SPEC, (100.0, 300.0), 0, [left], PARAMS, 0)
    assert not decision.reason.startswith("coverage: helping")
    states[:, :] = CellState.FREE
    states[0:6, 90:100] = CellState.UNKNOWN  # one segment left, 570 m of flight away
    sweeping = _claim_at((450.0, 150.0), agent=1)
    decision = decide(states, None, SPEC, (20.0, 580.0), 0, [sweeping], PARAMS, 0)
    assert not decision.reason.startswith("coverage: helping")


def test_the_clean_up_reaches_a_pocket_the_lanes_left():
    states = np.full(SPEC.shape, CellState.FREE, dtype=np.uint8)
    states[20:80, 40] = CellState.UNKNOWN  # a thin strip: under a segment's share, worth a frontier
    params = MappingParams(strategy=Strategy.COVERAGE, sensor_range_m=RANGE_M, cleanup_min_gain_cells=10.0)
    decision = decide(states, None, SPEC, (20.0, 580.0), 0, [], params, 0)
    assert decision.status is Status.GO and decision.frontier is not None
    row, col = int(decision.goal_xy_m[1] // 5.0), int(decision.goal_xy_m[0] // 5.0)
    assert 19 <= row <= 80 and 39 <= col <= 41
    states[20:80, 40] = CellState.FREE
    assert decide(states, None, SPEC, (20.0, 580.0), 0, [], params, 0).status is Status.DONE


def test_the_map_is_done_once_what_is_left_is_within_the_coverage_goal():
    """The last pockets cost a flight across the area each; the mission says how much it needs."""
    states = np.full(SPEC.shape, CellState.FREE, dtype=np.uint8)
    states[20:80, 40] = CellState.UNKNOWN  # 60 unknown cells of 12,000, seen from 6 frontier pieces
    params = MappingParams(strategy=Strategy.COVERAGE, sensor_range_m=RANGE_M, cleanup_min_gain_cells=10.0)
    assert decide(states, None, SPEC, (20.0, 580.0), 0, [], params, 0).status is Status.GO
    # the pieces' gains add up to about 150 cells, but they see the same 60 (0.50 % of the known
    # 11,940): each counts once
    assert decide(states, None, SPEC, (20.0, 580.0), 0, [], replace(params, coverage_goal=0.996), 0).status \
        is Status.GO
    goal = replace(params, coverage_goal=0.994)
    decision = decide(states, None, SPEC, (20.0, 580.0), 0, [], goal, 0)
    assert decision.status is Status.DONE and "60 cells: within the coverage goal" in decision.reason
    with pytest.raises(ValueError, match="coverage_goal"):
        replace(params, coverage_goal=0.0)


def test_a_lane_step_is_flown_only_while_the_map_is_short_of_the_coverage_goal():
    """Once the map is good enough, a UAV does not fly for the last shadow, near it or far from it.

    Valley, 4 agents, full stack: one said DONE at 1,501 s, and its teammates' steps of under 300 m,
    then unchecked, went on to 1,747 s for 0.2 % of the area.
    """
    layout = lane_layout(SPEC, RANGE_M)
    states = np.full(SPEC.shape, CellState.FREE, dtype=np.uint8)
    rows, cols = layout.rectangle(0, 0)
    states[rows, cols] = CellState.UNKNOWN  # one pending segment left, at the block's far (north) end
    params = replace(PARAMS, team_size=1, coverage_goal=0.95)
    for start_xy in ((20.0, 580.0), (20.0, 60.0)):
        done = decide(states, None, SPEC, start_xy, 0, [], params, 0)
        assert done.status is Status.DONE and "coverage goal" in done.reason
        short = decide(states, None, SPEC, start_xy, 0, [], replace(params, coverage_goal=0.999), 0)
        assert short.status is Status.GO and short.target == (0, 0), "short of the goal, the step is flown"


def _claim_at(xy_m: tuple[float, float], agent: int = 0) -> Allocation:
    return Allocation(agent_id=agent, goal_xy_m=xy_m, radius_m=RANGE_M, lease_expiry_ms=60_000,
                      path_cost_m=100.0)


def test_a_shadow_the_sweep_has_passed_is_left_for_the_clean_up_not_flown_back_to():
    layout = lane_layout(SPEC, RANGE_M)
    home_rc = (SPEC.rows - 1, 0)
    params = replace(PARAMS, home_xy_m=spec_xy(home_rc))
    order = sweep_order(layout, range(0, 3), home_rc)  # lane 0 first, flown north
    assert order.step_of_lane[0] == -1
    states = np.full(SPEC.shape, CellState.UNKNOWN, dtype=np.uint8)
    states[60:, :] = CellState.FREE  # the southern half is mapped...
    rows, cols = layout.rectangle(0, layout.segments - 3)
    states[rows, cols] = CellState.UNKNOWN  # ...but for a shadow three segments behind the UAV
    uav_xy = spec_xy(layout.centre_rc(0, layout.segments // 2 + 1))
    claim = _claim_at(spec_xy(layout.centre_rc(0, 10)))
    decision = decide(states, None, SPEC, uav_xy, 0, [claim], params, 0)
    assert decision.status is Status.GO and decision.reason.startswith("coverage: lane 0")
    assert decision.goal_xy_m[1] < uav_xy[1], "the sweep goes on north"
    fresh = decide(states, None, SPEC, uav_xy, 0, [], params, 0)
    assert fresh.goal_xy_m[1] > uav_xy[1], "without a standing claim nothing counts as passed"


def test_a_clean_up_in_a_passed_lane_does_not_move_the_sweep_back_into_it():
    layout = lane_layout(SPEC, RANGE_M)
    home_rc = (SPEC.rows - 1, 0)
    params = replace(PARAMS, team_size=1, home_xy_m=spec_xy(home_rc))
    order = sweep_order(layout, range(layout.lanes), home_rc)
    assert (order.step_of_lane[0], order.step_of_lane[1]) == (-1, 1), "lane 0 flown north, lane 1 south"
    states = np.full(SPEC.shape, CellState.UNKNOWN, dtype=np.uint8)
    states[:, layout.lane_edges[0]:layout.lane_edges[1]] = CellState.FREE  # lane 0 swept...
    rows, cols = layout.rectangle(0, 2)
    states[rows, cols] = CellState.UNKNOWN  # ...but for a shadow near its far end, 250 m away
    states[:60, layout.lane_edges[1]:layout.lane_edges[2]] = CellState.FREE  # lane 1 half flown south
    uav_xy = spec_xy((60, layout.centre_rc(1, 0)[1]))
    pocket_claim = _claim_at(spec_xy((60, layout.centre_rc(0, 0)[1])))  # a clean-up beside it, in lane 0
    by_claim = decide(states, None, SPEC, uav_xy, 0, [pocket_claim], params, 0)
    assert by_claim.target == (0, 2), "the claim alone puts the sweep back in lane 0"
    here = segment_of_cell(layout, SPEC.cell_of_xy(*uav_xy))
    by_front = decide(states, None, SPEC, uav_xy, 0, [pocket_claim], params, 0, front=(1, here - 1))
    assert by_front.status is Status.GO and by_front.target[0] == 1 and by_front.target[1] >= here, \
        "the sweep goes on south in lane 1, where its last lane step was"


def test_a_clean_up_back_in_the_block_after_a_help_trip_resumes_the_sweep_there():
    """A help trip's lane is no front: a helper comes back for the shadows its own block still holds."""
    layout = lane_layout(SPEC, RANGE_M)
    home_rc = (SPEC.rows - 1, 0)
    params = replace(PARAMS, team_size=2, home_xy_m=spec_xy(home_rc))
    assert list(lane_blocks(layout.lanes, 2)[0]) == [0, 1]
    states = np.full(SPEC.shape, CellState.FREE, dtype=np.uint8)
    rows, cols = layout.rectangle(0, 5)
    states[rows, cols] = CellState.UNKNOWN  # a shadow ahead of the UAV in its own block's lane 0
    uav_xy = spec_xy((60, layout.centre_rc(0, 0)[1]))
    clean_up_claim = _claim_at(uav_xy)  # back in lane 0
    helped = (4, 10)  # the last lane step was a help trip in the teammate's block
    decision = decide(states, None, SPEC, uav_xy, 0, [clean_up_claim], params, 0, front=helped)
    assert decision.status is Status.GO and decision.target == (0, 5)


def spec_xy(rc: tuple[int, int]) -> tuple[float, float]:
    return SPEC.xy_of_cell(*rc)


@pytest.mark.parametrize("start_xy", [(20.0, 580.0), (250.0, 450.0), (480.0, 300.0), (60.0, 20.0)])
def test_the_growing_search_decides_as_the_whole_grid_search_would(start_xy, monkeypatch):
    states = _half_known_with_a_wall()
    states[:30, 60:] = CellState.FREE  # a mapped corner far from some starts
    quick = [decide(states, None, SPEC, start_xy, agent, [], PARAMS, 0) for agent in (0, 1)]

    def whole_grid(cost, spec, start_rc, max_cost_m=math.inf):
        return cost_to_all(cost, spec, start_rc)

    monkeypatch.setattr(team_mapping, "cost_to_all", whole_grid)
    for agent, decision in zip((0, 1), quick, strict=True):
        whole = decide(states, None, SPEC, start_xy, agent, [], PARAMS, 0)
        assert (decision.reason, decision.waypoints_xy_m) == (whole.reason, whole.waypoints_xy_m)


def test_a_pocket_in_a_lane_behind_the_front_is_cleaned_up_on_the_way_one_in_the_front_lane_is_not():
    layout = lane_layout(SPEC, RANGE_M)
    home_rc = (SPEC.rows - 1, 0)
    params = replace(PARAMS, home_xy_m=spec_xy(home_rc))
    states = np.full(SPEC.shape, CellState.UNKNOWN, dtype=np.uint8)
    lane0, lane1 = layout.rectangle(0, 0)[1], layout.rectangle(1, 0)[1]
    states[:, lane0] = CellState.FREE  # lane 0 (first in the order) swept...
    states[60:, lane1] = CellState.FREE  # ...lane 1 half-way north
    pocket = (slice(70, 76), slice(lane0.start + 2, lane0.start + 8))
    states[pocket] = CellState.UNKNOWN  # a shadow left in lane 0
    uav_xy = spec_xy(layout.centre_rc(1, 11))
    claim = _claim_at(spec_xy(layout.centre_rc(1, 5)))
    decision = decide(states, None, SPEC, uav_xy, 0, [claim], params, 0)
    assert decision.reason.startswith("coverage: clean-up of a passed pocket"), decision.reason
    states[pocket] = CellState.FREE
    states[70:76, lane1.start + 2:lane1.start + 8] = CellState.UNKNOWN  # a shadow in the front lane
    decision = decide(states, None, SPEC, uav_xy, 0, [claim], params, 0)
    assert decision.reason.startswith("coverage: lane 1"), decision.reason


def test_no_help_where_the_agents_already_there_would_sweep_the_rest_during_the_ride():
    """Valley, 4 agents: three helpers rode up to 2.4 km to the last block and came when it was done."""
    params = replace(PARAMS, team_size=3)
    states = np.full(SPEC.shape, CellState.FREE, dtype=np.uint8)
    states[:100, 60:] = CellState.UNKNOWN  # about 1 km of lane left in agent 2's block, 500 m away
    owner = _claim_at((350.0, 20.0), agent=2)  # at the start of its first lane
    elsewhere = _claim_at((250.0, 300.0), agent=1)
    decision = decide(states, None, SPEC, (20.0, 580.0), 0, [owner, elsewhere], params, 0)
    assert decision.reason.startswith("coverage: helping"), decision.reason
    helping = _claim_at((460.0, 30.0), agent=1)  # agent 1 helps there already: two sweep while 0 rides
    decision = decide(states, None, SPEC, (20.0, 580.0), 0, [owner, helping], params, 0)
    assert not decision.reason.startswith("coverage: helping"), decision.reason


def test_no_help_for_the_end_of_the_lane_the_owner_is_sweeping_towards():
    """Valley, 4 agents, full stack: a helper rode 2.6 km for the end of its owner's last lane, counting
    as the owner's work the segments left behind the ridges of lanes it had passed."""
    params = replace(PARAMS, team_size=3)
    states = np.full(SPEC.shape, CellState.FREE, dtype=np.uint8)
    states[:100, 60:80] = CellState.UNKNOWN  # 500 m left behind in the block's first lane (lane 3)
    states[:60, 80:] = CellState.UNKNOWN  # and 300 m of its last lane (lane 4), flown towards y = 0
    owner = _claim_at((450.0, 290.0), agent=2)
    elsewhere = _claim_at((250.0, 300.0), agent=1)
    decision = decide(states, None, SPEC, (20.0, 20.0), 0, [owner, elsewhere], params, 0)
    assert not decision.reason.startswith("coverage: helping"), decision.reason
    states[:, 80:] = CellState.UNKNOWN  # the owner has just begun its last lane: 600 m of it ahead
    decision = decide(states, None, SPEC, (20.0, 20.0), 0, [owner, elsewhere], params, 0)
    assert decision.reason.startswith("coverage: helping"), decision.reason


def test_a_helpers_run_ends_clear_of_the_teammates_claims():
    states = np.full(SPEC.shape, CellState.UNKNOWN, dtype=np.uint8)
    states[:, :50] = CellState.FREE  # agent 0's block is mapped
    teammate = _claim_at((400.0, 300.0), agent=1)
    decision = decide(states, None, SPEC, (100.0, 300.0), 0, [teammate], PARAMS, 0)
    assert decision.status is Status.GO and decision.reason.startswith("coverage: helping"), decision.reason
    assert math.dist(decision.goal_xy_m, teammate.goal_xy_m) >= PARAMS.steal_clearance_m


def test_a_shunned_segment_is_skipped_and_no_run_goes_through_it():
    states = _half_known_with_a_wall()
    start_xy = (20.0, 580.0)
    first = decide(states, None, SPEC, start_xy, 0, [], PARAMS, 0)
    assert first.target is not None and first.reason.startswith("coverage: lane")
    lane, segment = first.target
    second = decide(states, None, SPEC, start_xy, 0, [], PARAMS, 0, shunned=frozenset({first.target}))
    assert second.status is Status.GO and second.target not in (None, first.target)
    layout = lane_layout(SPEC, RANGE_M, PARAMS.lane_spacing_factor)
    shunned_centre = SPEC.xy_of_cell(*layout.centre_rc(lane, segment))
    assert all(math.dist(point, shunned_centre) > 1.0 for point in second.waypoints_xy_m)


def test_a_segment_the_own_sweep_left_comes_before_a_longer_help_trip():
    """Valley, 2 agents: a UAV rode 2.3 km to help and its teammate came back 1.8 km for what it had left."""
    layout = lane_layout(SPEC, RANGE_M)
    params = replace(PARAMS, home_xy_m=spec_xy((SPEC.rows - 1, 0)))  # agent 0 sweeps lanes 0 then 1
    states = np.full(SPEC.shape, CellState.FREE, dtype=np.uint8)
    states[:, layout.lane_edges[3]:] = CellState.UNKNOWN  # lanes 3 and 4 of agent 1's block are left
    rows, cols = layout.rectangle(0, 19)
    states[rows, cols] = CellState.UNKNOWN  # a segment agent 0's sweep left in its passed lane 0
    owner = _claim_at(spec_xy(layout.centre_rc(3, 17)), agent=1)
    in_lane_1 = spec_xy(layout.centre_rc(1, 12))
    decision = decide(states, None, SPEC, in_lane_1, 0, [owner, _claim_at(in_lane_1)], params, 0,
                      front=(1, 12))
    assert decision.reason.startswith("coverage: leftover in lane 0 segment 19"), decision.reason
    assert decision.target is None, "a clean-up: the sweep's front stays where it is"
    near_the_help = spec_xy(layout.centre_rc(2, 2))  # the help trip is now the shorter one
    decision = decide(states, None, SPEC, near_the_help, 0, [owner, _claim_at(near_the_help)], params, 0,
                      front=(1, 12))
    assert decision.reason.startswith("coverage: helping"), decision.reason


def test_a_help_trip_next_to_the_block_does_not_restart_the_own_sweep():
    """Valley, 4 agents: a helper in the neighbour's edge lane swept its own first lane again, 2 km."""
    layout = lane_layout(SPEC, RANGE_M)
    params = replace(PARAMS, home_xy_m=spec_xy((SPEC.rows - 1, 0)))  # agent 1 sweeps lanes 2, 3, 4
    states = np.full(SPEC.shape, CellState.FREE, dtype=np.uint8)
    states[:, : layout.lane_edges[1]] = CellState.UNKNOWN  # agent 0's lane 0 is still to sweep
    rows, cols = layout.rectangle(2, 2)
    states[rows, cols] = CellState.UNKNOWN  # one segment left in agent 1's first lane
    owner = _claim_at(spec_xy(layout.centre_rc(0, 17)), agent=0)
    helper_xy = spec_xy(layout.centre_rc(1, 12))  # agent 1 helping in lane 1, next to its block
    decision = decide(states, None, SPEC, helper_xy, 1, [owner, _claim_at(helper_xy, agent=1)], params, 0,
                      front=(1, 12))
    assert decision.status is Status.GO and not decision.reason.startswith("coverage: lane "), decision.reason


def test_what_a_sweep_left_in_a_block_its_owner_has_left_goes_to_the_nearest_teammate():
    """Valley, 4 agents: a UAV rode 2.4 km back for its block's pocket, 850 m from a teammate done."""
    layout = lane_layout(SPEC, RANGE_M)
    params = replace(PARAMS, team_size=3, home_xy_m=spec_xy((SPEC.rows - 1, 0)))
    assert [list(block) for block in lane_blocks(layout.lanes, 3)] == [[0, 1], [2], [3, 4]]
    states = np.full(SPEC.shape, CellState.FREE, dtype=np.uint8)
    states[:, layout.lane_edges[3]:] = CellState.UNKNOWN  # agent 2 still sweeps lanes 3 and 4
    rows, cols = layout.rectangle(1, 10)
    states[rows, cols] = CellState.UNKNOWN  # what agent 0's sweep left in its lane 1
    sweeping = _claim_at(spec_xy(layout.centre_rc(3, 17)), agent=2)
    in_lane_2 = spec_xy(layout.centre_rc(2, 12))  # agent 1, its own block done
    decision = decide(states, None, SPEC, in_lane_2, 1, [sweeping, _claim_at(in_lane_2, agent=1)], params, 0)
    assert decision.reason.startswith("coverage: leftover in lane 1 segment 10"), decision.reason
    assert decision.target is None, "a clean-up: the sweep's front stays where it is"
    back_in_its_block = _claim_at(spec_xy(layout.centre_rc(0, 12)), agent=0)  # 100 m from the leftover
    decision = decide(states, None, SPEC, in_lane_2, 1, [sweeping, back_in_its_block,
                                                        _claim_at(in_lane_2, agent=1)], params, 0)
    assert decision.reason.startswith("coverage: helping in lane 4"), decision.reason


def test_a_lane_run_passes_a_wall_that_covers_the_lanes_centre():
    """Valley at 10x: a run ended where a wall's margin covered the lane's centre, and the UAV braked
    for the route's end at the segment before, 1-4 s below cruise each time."""
    layout = lane_layout(SPEC, RANGE_M, PARAMS.lane_spacing_factor)
    params = replace(PARAMS, home_xy_m=spec_xy((SPEC.rows - 1, 0)))  # lane 0 first, flown north
    states = np.full(SPEC.shape, CellState.UNKNOWN, dtype=np.uint8)
    states[100:, :] = CellState.FREE
    wall_rc = layout.centre_rc(0, 14)
    row, col = wall_rc
    states[row - 1:row + 2, col - 4:col + 5] = CellState.OCCUPIED  # a building on the lane's centre line
    line = states[row, :layout.lane_edges[1]]  # the line across the lane at the wall is seen free
    line[line != CellState.OCCUPIED] = CellState.FREE
    blocked = blocked_cells(cost_map(states, None, SPEC, params), states)
    assert blocked[wall_rc]
    start_xy = spec_xy((109, col))
    decision = decide(states, None, SPEC, start_xy, 0, [], params, 0)
    assert decision.status is Status.GO and decision.reason.startswith("coverage: lane 0"), decision.reason
    assert polyline_clear(blocked, SPEC, [start_xy, *decision.waypoints_xy_m])
    north_end_row = min(SPEC.cell_of_xy(*point)[0] for point in decision.waypoints_xy_m)
    assert north_end_row < row - 6, "the run goes on past the wall's segment"
    before = layout.centre_rc(0, 15)
    passing = run_cell(blocked, layout, 0, 14, before, states)
    assert passing is not None and passing[0] == row and not blocked[passing]
    assert states[passing] == CellState.FREE  # beside a known wall: through a cell seen free
    assert line_of_sight(blocked, before, passing)
    assert run_cell(blocked, layout, 0, 15, (row + 12, col), states) == layout.centre_rc(0, 15)  # clear
    states[row, :layout.lane_edges[1]] = CellState.OCCUPIED  # the wall across the whole lane
    across = blocked_cells(cost_map(states, None, SPEC, params), states)
    assert run_cell(across, layout, 0, 14, before, states) is None
