"""The team decision (thesis 4.3) on hand-built maps: go, starve, done, and the selection options."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from maps.allocation import Allocation, AllocationMode
from maps.costs import InflationParams
from maps.frontiers import frontier_mask
from maps.grid import CellState, GridSpec
from maps.paths import cell_of_xy, polyline_clear
from maps.team_mapping import (
    MappingParams,
    Selection,
    Status,
    Strategy,
    decide,
    explore_params,
    load_decision_kernels,
)

SPEC = GridSpec(60, 60, 1.0)
PARAMS = MappingParams(strategy=Strategy.FRONTIER, sensor_range_m=8.0)


def two_sided_map() -> np.ndarray:
    """Free middle, unknown strips on the west (near) and east (far); a wall in between."""
    states = np.full((60, 60), CellState.FREE, dtype=np.uint8)
    states[:, :4] = CellState.UNKNOWN
    states[:, 50:] = CellState.UNKNOWN
    states[20:40, 25:27] = CellState.OCCUPIED
    return states


def test_goes_to_a_frontier_along_collision_free_waypoints():
    states = two_sided_map()
    decision = decide(states, None, SPEC, (20.5, 30.5), 0, [], PARAMS, now_ms=5000)
    assert decision.status is Status.GO
    goal_rc = cell_of_xy(decision.goal_xy_m, SPEC)
    assert states[goal_rc] == CellState.FREE
    assert decision.waypoints_xy_m[-1] == decision.goal_xy_m
    walls = states == CellState.OCCUPIED
    assert polyline_clear(walls, SPEC, [(20.5, 30.5), *decision.waypoints_xy_m])
    claim = decision.allocation
    assert claim.agent_id == 0 and claim.goal_xy_m == decision.goal_xy_m
    assert claim.lease_expiry_ms == 5000 + PARAMS.lease_ms and claim.radius_m == 8.0
    assert claim.path_cost_m == pytest.approx(decision.frontier.path_cost_m)


def test_greedy_and_lowest_cost_pick_the_near_side():
    states = two_sided_map()
    for selection in (Selection.GREEDY, Selection.LOWEST_COST):
        params = MappingParams(strategy=Strategy.FRONTIER, sensor_range_m=8.0, selection=selection)
        decision = decide(states, None, SPEC, (12.5, 30.5), 0, [], params, 0)
        assert decision.goal_xy_m[0] < 10, selection


def test_utility_trades_gain_against_cost():
    states = two_sided_map()
    states[:, 50:] = CellState.FREE
    states[:, 58:] = CellState.UNKNOWN  # far side: a whole strip of unknown
    states[:, :4] = CellState.FREE
    states[28:31, 0] = CellState.UNKNOWN  # near side: a tiny hole
    cheap = MappingParams(strategy=Strategy.FRONTIER, sensor_range_m=8.0, utility_lambda_m2_per_m=0.1)
    costly = MappingParams(strategy=Strategy.FRONTIER, sensor_range_m=8.0, utility_lambda_m2_per_m=50.0)
    assert decide(states, None, SPEC, (12.5, 30.5), 0, [], cheap, 0).goal_xy_m[0] > 50
    assert decide(states, None, SPEC, (12.5, 30.5), 0, [], costly, 0).goal_xy_m[0] < 5


def test_a_teammates_claim_sends_the_next_agent_elsewhere():
    states = two_sided_map()
    first = decide(states, None, SPEC, (20.5, 30.5), 0, [], PARAMS, 0)
    second = decide(states, None, SPEC, (20.5, 30.5), 1, [first.allocation], PARAMS, 0)
    assert second.status is Status.GO
    assert math.dist(first.goal_xy_m, second.goal_xy_m) >= PARAMS.sensor_range_m


def test_simultaneous_picks_of_one_area_leave_exactly_one_agent_there():
    states = two_sided_map()
    a = decide(states, None, SPEC, (20.5, 30.5), 0, [], PARAMS, 0)
    b = decide(states, None, SPEC, (21.5, 30.5), 1, [], PARAMS, 0)
    assert math.dist(a.goal_xy_m, b.goal_xy_m) < PARAMS.sensor_range_m, "both picked the same area"
    claims = [a.allocation, b.allocation]
    a2 = decide(states, None, SPEC, (20.5, 30.5), 0, claims, PARAMS, 100)
    b2 = decide(states, None, SPEC, (21.5, 30.5), 1, claims, PARAMS, 100)
    stayed = [math.dist(d.goal_xy_m, a.goal_xy_m) < PARAMS.sensor_range_m for d in (a2, b2)]
    assert stayed.count(True) == 1


def test_expired_claims_are_ignored():
    states = two_sided_map()
    alone = decide(states, None, SPEC, (20.5, 30.5), 1, [], PARAMS, 10_000)
    stale = Allocation(0, alone.goal_xy_m, 8.0, lease_expiry_ms=9_999, path_cost_m=1.0)
    assert decide(states, None, SPEC, (20.5, 30.5), 1, [stale], PARAMS, 10_000).goal_xy_m == alone.goal_xy_m


def test_starved_when_teammates_hold_every_frontier():
    states = np.full((30, 30), CellState.FREE, dtype=np.uint8)
    states[12:18, 0:2] = CellState.UNKNOWN
    spec = GridSpec(30, 30, 1.0)
    claim = Allocation(3, (1.5, 15.0), 10.0, lease_expiry_ms=1000, path_cost_m=2.0)
    for allocation in (AllocationMode.OURS, AllocationMode.THESIS):
        params = MappingParams(strategy=Strategy.FRONTIER, sensor_range_m=8.0, allocation=allocation)
        decision = decide(states, None, spec, (20.5, 15.5), 0, [claim], params, 0)
        assert decision.status is Status.STARVED, allocation
        assert "[3]" in decision.reason and decision.allocation is None


def test_done_when_no_reachable_frontier_remains():
    states = np.full((30, 30), CellState.FREE, dtype=np.uint8)
    states[:, 15:17] = CellState.OCCUPIED
    states[5:10, 25:30] = CellState.UNKNOWN  # beyond a wall: not reachable
    decision = decide(states, None, GridSpec(30, 30, 1.0), (5.5, 5.5), 0, [], PARAMS, 0)
    assert decision.status is Status.DONE and decision.waypoints_xy_m == ()


def test_a_trip_worth_it_alone_is_not_worth_keeping_done_teammates_waiting():
    """The team's done waits for every UAV: with teammates done, a trip costs their time too."""
    states = np.full((60, 60), CellState.FREE, dtype=np.uint8)
    states[50:53, 50:53] = CellState.UNKNOWN  # a pocket of 9 cells, ~60 m of path away
    params = MappingParams(strategy=Strategy.FRONTIER, sensor_range_m=8.0, min_gain_m2_per_m=0.1)
    alone = decide(states, None, SPEC, (5.5, 5.5), 0, [], params, 0)
    assert alone.status is Status.GO and alone.frontier.gain_cells >= 9
    gain_per_m = alone.frontier.gain_cells / alone.frontier.path_cost_m
    assert 0.1 < gain_per_m < 0.2, "the test needs a trip worth it alone, not with one teammate waiting"
    waited_for = decide(states, None, SPEC, (5.5, 5.5), 0, [], replace(params, teammates_done=1), 0)
    assert waited_for.status is Status.DONE and waited_for.waypoints_xy_m == ()
    near = decide(states, None, SPEC, (45.5, 45.5), 0, [], replace(params, teammates_done=5), 0)
    assert near.status is Status.GO, "a pocket close by is worth it whoever waits"
    with pytest.raises(ValueError, match="teammates_done"):
        replace(params, teammates_done=-1)


def test_a_map_with_nothing_known_free_is_never_done():
    """A companion's first decision once at altitude came before its first sweep there: it said done,
    and a team whose members all said so would have agreed on an empty map."""
    states = np.full((30, 30), CellState.UNKNOWN, dtype=np.uint8)
    decision = decide(states, None, GridSpec(30, 30, 1.0), (5.5, 5.5), 0, [], PARAMS, 0)
    assert decision.status is Status.STARVED and "nothing mapped" in decision.reason, decision.reason


def test_thesis_configuration_decides_from_the_probability_map():
    states = two_sided_map()
    probability = np.where(states == CellState.OCCUPIED, 0.9, np.where(states == CellState.FREE, 0.1, 0.5))
    params = MappingParams.thesis(sensor_range_m=8.0)
    decision = decide(states, probability, SPEC, (12.5, 30.5), 0, [], params, 0)
    assert decision.status is Status.GO and decision.goal_xy_m[0] < 10
    with pytest.raises(ValueError, match="probability"):
        decide(states, None, SPEC, (12.5, 30.5), 0, [], params, 0)


def test_a_vehicle_inside_a_safety_margin_gets_out():
    states = two_sided_map()
    decision = decide(states, None, SPEC, (24.5, 30.5), 0, [], PARAMS, 0)  # next to the wall
    assert decision.status is Status.GO and decision.waypoints_xy_m


def test_decisions_are_deterministic():
    states = two_sided_map()
    runs = {decide(states, None, SPEC, (20.5, 30.5), 2, [], PARAMS, 0) for _ in range(3)}
    assert len(runs) == 1


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    cells=arrays(np.uint8, (24, 24), elements=st.sampled_from([int(state) for state in CellState])),
    start=st.tuples(st.integers(0, 23), st.integers(0, 23)),
)
def test_any_go_decision_targets_a_reachable_frontier_along_a_clear_route(cells, start):
    spec = GridSpec(24, 24, 1.0)
    cells[start] = CellState.FREE
    own_xy_m = (start[1] + 0.5, start[0] + 0.5)
    inflation = InflationParams(safety_radius_m=0.5)
    params = MappingParams(strategy=Strategy.FRONTIER, sensor_range_m=6.0, inflation=inflation,
                           min_gain_cells=1.0)
    decision = decide(cells, None, spec, own_xy_m, 0, [], params, 0)
    assert decision.status is not Status.STARVED, "nobody else claims anything"
    if decision.status is Status.DONE:
        return
    goal_rc = cell_of_xy(decision.goal_xy_m, spec)
    assert frontier_mask(cells)[goal_rc]
    assert polyline_clear(cells == CellState.OCCUPIED, spec, [own_xy_m, *decision.waypoints_xy_m])


def test_bad_mapping_parameters_name_the_field():
    with pytest.raises(ValueError, match=r"gain_discount = 1\.5"):
        MappingParams(gain_discount=1.5)
    with pytest.raises(ValueError, match="lease_ms"):
        MappingParams(lease_ms=0)


@pytest.mark.parametrize("team_size", [1, 6])
def test_the_warm_up_takes_both_branches_of_the_decision(team_size):
    """load_decision_kernels: its two made-up maps go through the lanes' and the frontiers' kernels."""
    lanes, frontiers = load_decision_kernels(explore_params(Strategy.COVERAGE, 60.0, team_size))
    assert lanes.status is Status.GO and lanes.reason.startswith("coverage: lane "), lanes.reason
    assert frontiers.status is Status.GO and "pick of" in frontiers.reason, frontiers.reason
