"""``maps.exploration``: the headless team simulator on a small hand-built world."""

from __future__ import annotations

import numpy as np
import pytest

from maps.exploration import ExploreConfig, explore
from maps.team_mapping import Strategy, explore_params
from maps.world import World

LAND, BUILDING = 160, 20  # grey levels (maps.world.GREY_RANGES)
RANGE_M = 60.0


def hand_built_world() -> World:
    """60 × 60 cells of 5 m: two blocks, a long wall and an L that makes a pocket; base at the bottom."""
    grey = np.full((60, 60), LAND, dtype=np.uint8)
    grey[10:20, 10:22] = BUILDING
    grey[30:34, 5:40] = BUILDING
    grey[40:55, 45:48] = BUILDING
    grey[40:43, 45:58] = BUILDING
    grey[8:14, 40:50] = BUILDING
    return World.from_arrays(grey, cell_size_m=5.0, base_px=(30, 57), flight_altitude_m=120.0, name="hand")


WORLD = hand_built_world()
CONFIG = ExploreConfig(sweep_period_ms=200, max_time_s=1_500.0)


def run(agents: int):
    params = explore_params(Strategy.COVERAGE, RANGE_M, agents)
    return explore(WORLD, params, ExploreConfig(**{**CONFIG.__dict__, "agents": agents}))


@pytest.fixture(scope="module")
def solo():
    return run(1)


def test_the_world_has_the_obstacles_drawn():
    assert WORLD.ground_truth_occupied[12, 12] and not WORLD.ground_truth_occupied[57, 30]


def test_one_agent_maps_the_world_completely_and_without_collisions(solo):
    assert solo.complete and solo.coverage >= 0.99 and solo.collisions == 0
    assert solo.mapping_time_s > solo.bound_s > 0 and solo.efficiency == pytest.approx(
        solo.bound_s / solo.mapping_time_s)
    assert solo.figures()["distance_per_agent_m"][0] == pytest.approx(sum(solo.distance_m), rel=1e-3)


def test_three_agents_are_clearly_faster_and_runs_are_deterministic(solo):
    trio = run(3)
    assert trio.complete and trio.coverage >= 0.99
    assert trio.mapping_time_s < 0.6 * solo.mapping_time_s
    again = run(3)
    assert (again.mapping_time_s, again.distance_m) == (trio.mapping_time_s, trio.distance_m)
    assert np.array_equal(again.states, trio.states)


def test_the_frontier_strategy_also_completes_the_map():
    result = explore(WORLD, explore_params(Strategy.FRONTIER, RANGE_M), ExploreConfig(
        **{**CONFIG.__dict__, "agents": 2}))
    assert result.complete and result.coverage >= 0.99
