"""The referee's scores on hand-built maps, and the coverage bound on hand-built and bundled worlds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from maps.grid import CellState
from maps.world import World, bundled_world, load_world
from sitl.referee import coverage_bound, coverage_bound_s, score_map

LAND = 160
MOUNTAIN = 240


def walled_world() -> World:
    """4 × 6 cells: a wall in column 3, with column 4-5 behind it unreachable."""
    grey = np.full((4, 6), LAND, np.uint8)
    grey[:, 3] = MOUNTAIN
    return World.from_arrays(grey, cell_size_m=10.0, base_px=(0, 0), flight_altitude_m=120.0)


def truth_map(world: World) -> np.ndarray:
    return np.where(world.ground_truth_occupied, CellState.OCCUPIED, CellState.FREE).astype(np.uint8)


def test_a_perfect_map_scores_one():
    world = walled_world()
    score = score_map(world, truth_map(world))
    assert (score.coverage, score.accuracy) == (1.0, 1.0)
    assert score.mappable_cells == 16 and score.classified_cells == 16  # columns 0-3


def test_unknown_cells_cost_coverage_and_wrong_ones_accuracy():
    world = walled_world()
    states = truth_map(world)
    states[:, 0] = CellState.UNKNOWN  # 4 of 16 unknown
    states[0, 3] = CellState.FREE  # a wall cell called free
    states[1, 1] = CellState.OCCUPIED  # a free cell called occupied
    score = score_map(world, states)
    assert score.coverage == pytest.approx(12 / 16)
    assert score.accuracy == pytest.approx(10 / 12)
    assert (score.false_free_cells, score.false_occupied_cells, score.correct_cells) == (1, 1, 10)


def test_cells_outside_the_mappable_set_do_not_count():
    world = walled_world()
    states = truth_map(world)
    states[:, 4:] = CellState.OCCUPIED  # wrong (they are free) but nobody could see them
    assert score_map(world, states).accuracy == 1.0


def test_an_empty_map_covers_nothing_and_is_not_accurate():
    world = walled_world()
    score = score_map(world, np.zeros((4, 6), np.uint8))
    assert (score.coverage, score.accuracy, score.classified_cells) == (0.0, 0.0, 0)


def test_a_map_of_the_wrong_shape_or_values_is_refused():
    world = walled_world()
    with pytest.raises(ValueError, match=r"map shape \(4, 5\) differs"):
        score_map(world, np.zeros((4, 5), np.uint8))
    with pytest.raises(ValueError, match=r"values \[7\] are not CellState"):
        score_map(world, np.full((4, 6), 7, np.uint8))


def test_coverage_bound_terms_on_a_corridor():
    grey = np.full((1, 50), LAND, np.uint8)  # 500 m long, 10 m wide
    world = World.from_arrays(grey, cell_size_m=10.0, base_px=(0, 0), flight_altitude_m=120.0)
    bound = coverage_bound(world, agents=1, range_m=60.0, speed_m_s=10.0)
    assert bound.mappable_area_m2 == 5000.0 and bound.longest_free_path_m == pytest.approx(490.0)
    assert bound.area_term_s == pytest.approx(5000.0 / 1200.0)
    assert bound.transit_term_s == pytest.approx(43.0)
    assert coverage_bound_s(world, 1, 60.0, 10.0) == pytest.approx(43.0)  # transit-bound


def test_valley_bound_is_area_bound_up_to_six_agents():
    world = load_world(bundled_world("valley"))
    bounds = [coverage_bound(world, n, 60.0, 10.0) for n in (1, 2, 4, 6)]
    assert all(b.bound_s == b.area_term_s for b in bounds)
    assert bounds[0].bound_s / bounds[3].bound_s == pytest.approx(6.0)
    assert bounds[3].area_term_s >= 2.0 * bounds[3].transit_term_s


@pytest.mark.parametrize(
    ("agents", "range_m", "speed"), [(0, 60.0, 10.0), (1, 0.0, 10.0), (1, 60.0, math.nan)]
)
def test_coverage_bound_refuses_bad_inputs(agents, range_m, speed):
    with pytest.raises(ValueError, match="coverage_bound"):
        coverage_bound(walled_world(), agents, range_m, speed)
