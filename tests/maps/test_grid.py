import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from maps.grid import (
    CellBounds,
    CellState,
    GridSpec,
    LogOddsClamp,
    OccupancyGrid,
    classify,
    log_odds_from_probability,
    probability_from_log_odds,
)

SPEC = GridSpec(rows=4, cols=6, resolution_m=5.0, origin_xy_m=(100.0, -20.0))


def test_a_new_grid_is_the_prior_everywhere():
    grid = OccupancyGrid(SPEC)
    assert grid.log_odds.dtype == np.float32 and grid.log_odds.shape == (4, 6)
    assert np.all(grid.probability() == 0.5)
    assert np.all(grid.classify() == CellState.UNKNOWN)


def test_thesis_rule_open_below_prior_occupied_above_unknown_equal():
    states = classify(np.array([-0.01, 0.0, 0.01], dtype=np.float32))
    assert list(states) == [CellState.FREE, CellState.UNKNOWN, CellState.OCCUPIED]
    assert states.dtype == np.uint8


def test_thresholds_leave_a_dead_band():
    log_odds = log_odds_from_probability(np.array([0.1, 0.3, 0.5, 0.7, 0.9]))
    states = classify(log_odds, free_below=0.2, occupied_above=0.8)
    assert list(states) == [CellState.FREE] + [CellState.UNKNOWN] * 3 + [CellState.OCCUPIED]


def _numpy_classify(log_odds, free_l, occupied_l):
    """The rule as NumPy states it: what the numba kernel must give cell for cell."""
    log_odds = np.asarray(log_odds)
    states = np.full(log_odds.shape, CellState.UNKNOWN, dtype=np.uint8)
    states[log_odds < free_l] = CellState.FREE
    states[log_odds > occupied_l] = CellState.OCCUPIED
    return states


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("thresholds", [(0.5, 0.5), (0.196, 0.65)])
def test_classify_matches_the_numpy_rule_on_any_array(dtype, thresholds):
    rng = np.random.default_rng(7)
    log_odds = rng.normal(0.0, 2.0, (40, 50)).astype(dtype)
    log_odds[::7, ::5] = 0.0
    log_odds[3, :4] = [np.nan, np.inf, -np.inf, float(log_odds_from_probability(thresholds[0]))]
    free_l, occupied_l = (float(log_odds_from_probability(p)) for p in thresholds)
    for array in (log_odds, log_odds[5:22, 9:26], log_odds[::3, ::2], log_odds[0], log_odds[4, 4]):
        states = classify(array, *thresholds)
        assert states.shape == np.shape(array) and states.dtype == np.uint8
        assert np.array_equal(states, _numpy_classify(array, free_l, occupied_l))


def test_classify_takes_integer_arrays_and_lists():
    assert list(classify([-1, 0, 2])) == [CellState.FREE, CellState.UNKNOWN, CellState.OCCUPIED]
    assert classify(np.zeros((0, 3), dtype=np.int16)).shape == (0, 3)


def test_crossed_thresholds_and_bad_clamps_are_refused():
    with pytest.raises(ValueError, match="free_below"):
        classify(np.zeros(3), free_below=0.7, occupied_above=0.6)
    with pytest.raises(ValueError, match="clamp"):
        LogOddsClamp(0.5, 2.0)


def test_cell_of_and_xy_of_follow_the_world_frame():
    grid = OccupancyGrid(SPEC)
    row, col = grid.cell_of(np.array([100.0, 104.99, 129.0, 99.0]), np.array([-20.0, -15.01, -1.0, -20.0]))
    assert list(row) == [0, 0, 3, 0] and list(col) == [0, 0, 5, -1]
    assert list(grid.contains(row, col)) == [True, True, True, False]
    x, y = grid.xy_of(3, 5)
    assert (x, y) == (127.5, -2.5)


@settings(deadline=None, derandomize=True)
@given(st.integers(0, 3), st.integers(0, 5))
def test_cell_centres_map_back_to_their_cell(row, col):
    grid = OccupancyGrid(SPEC)
    assert tuple(int(v) for v in grid.cell_of(*grid.xy_of(row, col))) == (row, col)


def test_copy_is_independent():
    grid = OccupancyGrid(SPEC)
    twin = grid.copy()
    twin.log_odds[0, 0] = 1.0
    assert grid.log_odds[0, 0] == 0.0


def test_probability_and_log_odds_are_inverse():
    p = np.array([0.1, 0.5, 0.794])
    assert np.allclose(probability_from_log_odds(log_odds_from_probability(p)), p, atol=1e-6)


def test_wrong_shaped_log_odds_are_refused():
    with pytest.raises(ValueError, match="shape"):
        OccupancyGrid(SPEC, np.zeros((6, 4)))


def test_spec_clip_keeps_the_part_inside_and_empties_what_lies_outside():
    assert SPEC.clip(CellBounds(-3, 2, 4, 9)) == CellBounds(0, 2, 4, 6)
    assert SPEC.clip(SPEC.all_cells) == SPEC.all_cells == CellBounds(0, 4, 0, 6)
    assert SPEC.clip(CellBounds(5, 9, 0, 6)).empty
    assert SPEC.shape == (4, 6)


def test_points_on_a_cell_edge_belong_to_the_cell_east_and_south_of_it():
    row, col = SPEC.cell_of_xy(np.array([100.0, 104.999, 105.0]), np.array([-20.0, -15.001, -15.0]))
    assert row.tolist() == [0, 0, 1] and col.tolist() == [0, 0, 1]
    inside = SPEC.contains(np.array([-1, 0, 3, 4]), np.array([0, 5, 5, 0]))
    assert inside.tolist() == [False, True, True, False]
