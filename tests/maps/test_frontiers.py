"""Frontier cells, pieces, reachable goals and expected gain on hand-built grids."""

from __future__ import annotations

import numpy as np
import pytest

from maps.frontiers import detect_frontiers, expected_gain, frontier_mask
from maps.grid import CellState, GridSpec
from maps.search import cost_to_all

U, F, W = CellState.UNKNOWN, CellState.FREE, CellState.OCCUPIED  # W: wall


def open_field(states: np.ndarray, spec: GridSpec, start_rc: tuple[int, int]):
    cost = np.where(states == W, np.inf, np.where(states == U, 2.0, 1.0))
    return cost_to_all(cost, spec, start_rc)


def test_frontier_cells_are_free_cells_touching_unknown():
    states = np.array([[F, F, F, U], [F, W, F, U], [F, F, F, F]], dtype=np.uint8)
    expected = np.array([[0, 0, 1, 0], [0, 0, 1, 0], [0, 0, 1, 1]], dtype=bool)
    assert np.array_equal(frontier_mask(states), expected)


def test_two_separate_frontiers_are_two_regions_with_reachable_goals():
    states = np.full((20, 40), F, dtype=np.uint8)
    states[:, :3] = U
    states[:, 37:] = U
    spec = GridSpec(20, 40, 1.0)
    frontiers = detect_frontiers(states, spec, open_field(states, spec, (10, 20)), sensor_range_m=5.0)
    assert len(frontiers) == 2 and {f.region for f in frontiers} == {1, 2}
    for frontier in frontiers:
        assert frontier_mask(states)[frontier.goal_rc]
        assert frontier.size_cells == 20
        dr, dc = abs(frontier.goal_rc[0] - 10), abs(frontier.goal_rc[1] - 20)
        assert frontier.path_cost_m == pytest.approx(max(dr, dc) + (np.sqrt(2) - 1) * min(dr, dc))
        assert frontier.gain_cells > 0


def test_long_frontiers_are_cut_into_sensor_wide_pieces():
    states = np.full((60, 20), F, dtype=np.uint8)
    states[:, :2] = U
    spec = GridSpec(60, 20, 1.0)
    field = open_field(states, spec, (30, 10))
    whole = detect_frontiers(states, spec, field, sensor_range_m=10.0, piece_width_m=None)
    pieces = detect_frontiers(states, spec, field, sensor_range_m=10.0, piece_width_m=10.0)
    assert len(whole) == 1 and len(pieces) == 6
    assert sum(p.size_cells for p in pieces) == whole[0].size_cells == 60
    assert len({p.goal_rc for p in pieces}) == 6


def test_a_frontier_inside_a_closed_pocket_is_not_a_candidate():
    states = np.full((30, 30), F, dtype=np.uint8)
    states[10:20, 10:20] = W
    states[12:18, 12:18] = F
    states[14:16, 14:16] = U  # seen free cells around an unknown core, behind walls
    states[:, 28:] = U
    spec = GridSpec(30, 30, 1.0)
    frontiers = detect_frontiers(states, spec, open_field(states, spec, (2, 2)), sensor_range_m=5.0)
    assert len(frontiers) == 1
    assert frontiers[0].goal_rc[1] == 27


def test_gain_with_line_of_sight_stops_at_walls():
    states = np.full((41, 41), U, dtype=np.uint8)
    states[20, 20] = F
    spec = GridSpec(41, 41, 1.0)
    open_gain, _ = expected_gain(states, [(20, 20)], spec, sensor_range_m=10.0)
    disk_gain, _ = expected_gain(states, [(20, 20)], spec, 10.0, line_of_sight=False)
    assert disk_gain[0] == pytest.approx(np.pi * 100, rel=0.05)
    assert open_gain[0] == pytest.approx(disk_gain[0], rel=0.1)
    states[:, 22] = W
    walled, _ = expected_gain(states, [(20, 20)], spec, sensor_range_m=10.0)
    assert walled[0] < 0.65 * open_gain[0]


def test_weights_discount_gain():
    states = np.full((21, 21), U, dtype=np.uint8)
    spec = GridSpec(21, 21, 1.0)
    weight = np.ones((21, 21))
    weight[:, 10:] = 0.0
    gain, weighted = expected_gain(states, [(10, 10)], spec, 8.0, weight, line_of_sight=False)
    assert weighted[0] == pytest.approx(np.sum(np.hypot(*np.mgrid[-8:9, -8:0]) <= 8.0))
    assert gain[0] > weighted[0]


@pytest.mark.parametrize("line_of_sight", [True, False])
def test_the_gain_of_a_goal_does_not_depend_on_the_other_goals_asked_with_it(line_of_sight):
    """Each call works on the window its goals' sensor disks cover: one goal alone, near an edge
    or a corner, gets the gain it gets in a batch spanning the whole grid."""
    spec = GridSpec(70, 90, 5.0)
    rng = np.random.default_rng(5)
    states = rng.choice([CellState.FREE, CellState.UNKNOWN, CellState.OCCUPIED], size=spec.shape,
                        p=[0.5, 0.4, 0.1]).astype(np.uint8)
    weight = rng.random(spec.shape)
    goals = np.array([(0, 0), (69, 89), (3, 45), (35, 2), (35, 45), (66, 50)])
    together = expected_gain(states, goals, spec, 30.0, weight, line_of_sight)
    for i, goal in enumerate(goals):
        alone = expected_gain(states, goal[None, :], spec, 30.0, weight, line_of_sight)
        assert alone[0][0] == together[0][i] and alone[1][0] == pytest.approx(together[1][i])
    assert together[0].min() > 0
    assert [len(a) for a in expected_gain(states, np.empty((0, 2)), spec, 30.0)] == [0, 0]


@pytest.mark.parametrize("seed", range(6))
def test_a_local_search_finds_exactly_the_near_pieces_of_the_whole_grid(seed):
    rng = np.random.default_rng(seed)
    spec = GridSpec(90, 110, 5.0)
    states = rng.choice([CellState.FREE, CellState.UNKNOWN, CellState.OCCUPIED], size=spec.shape,
                        p=[0.6, 0.3, 0.1]).astype(np.uint8)
    states[:, 40:44] = CellState.FREE  # frontier regions that run through many bins
    start = (int(rng.integers(0, spec.rows)), int(rng.integers(0, spec.cols)))
    states[start] = CellState.FREE
    cost = np.where(states == CellState.OCCUPIED, np.inf, 1.0)
    field = cost_to_all(cost, spec, start, 120.0)
    weight = rng.random(spec.shape)
    near = detect_frontiers(states, spec, field, 30.0, 30.0, weight, max_cost_m=120.0)
    every = detect_frontiers(states, spec, field, 30.0, 30.0, weight)
    assert near == [f for f in every if f.path_cost_m <= 120.0]
    assert near, "the test grid has near frontiers"


@pytest.mark.parametrize("line_of_sight", [True, False])
def test_distinct_gains_count_each_cell_once_however_many_goals_see_it(line_of_sight):
    """The coverage goal's check asks what the last frontiers see together: side-by-side pieces see
    much the same cells, and their summed gains would call the map short of the goal for long."""
    states = np.full((41, 61), U, dtype=np.uint8)
    spec = GridSpec(41, 61, 1.0)
    goals = np.array([(20, 20), (20, 24), (20, 45)])
    each, _ = expected_gain(states, goals, spec, 8.0, line_of_sight=line_of_sight)
    distinct, _ = expected_gain(states, goals, spec, 8.0, line_of_sight=line_of_sight, distinct=True)
    assert distinct[0] == each[0] and distinct[2] == each[2], "the first to see a cell counts it"
    assert 0 < distinct[1] < 0.6 * each[1], "the second goal sees mostly the first one's cells"
    alone = expected_gain(states, goals[:2], spec, 8.0, line_of_sight=line_of_sight)[0]
    disk = np.hypot(*np.mgrid[-8:9, -8:9]) <= 8.0
    union = np.zeros(spec.shape, dtype=bool)
    for r, c in goals[:2]:
        union[r - 8:r + 9, c - 8:c + 9] |= disk
    if not line_of_sight:
        assert distinct[:2].sum() == np.count_nonzero(union)
    assert distinct[:2].sum() < alone.sum()
