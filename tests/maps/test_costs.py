"""Cost maps: the thesis' smoothing (eq. 2.4–2.6) and our obstacle inflation."""

from __future__ import annotations

import numpy as np
import pytest

from maps.costs import (
    InflationParams,
    ThesisCostParams,
    inflation_cost,
    obstacle_distance_m,
    release_start,
    smooth_probability,
    thesis_cost,
)
from maps.grid import CellState, GridSpec


def test_smoothing_follows_equations_2_4_to_2_6_on_one_row():
    row = np.array([[0.0, 0.0, 1.0, 0.0]])
    once = smooth_probability(row, 1)
    # along the row: 2/3·0 + 1/3·0, ¼·0 + ½·0 + ¼·1, ¼·0 + ½·1 + ¼·0, 1/3·1 + 2/3·0; columns of one cell stay
    assert once == pytest.approx(np.array([[0.0, 0.25, 0.5, 1.0 / 3.0]]))


def test_smoothing_acts_on_rows_and_columns_and_keeps_a_uniform_map():
    grid = np.zeros((5, 5))
    grid[2, 2] = 1.0
    smoothed = smooth_probability(grid, 1)
    assert smoothed[2, 2] == pytest.approx(0.25)
    assert smoothed[1, 2] == pytest.approx(0.125) and smoothed[2, 1] == pytest.approx(0.125)
    assert smoothed[1, 1] == pytest.approx(0.0625)
    assert smooth_probability(np.full((4, 6), 0.3), 3) == pytest.approx(np.full((4, 6), 0.3))


def test_more_convolving_spreads_an_obstacle_farther():
    grid = np.zeros((1, 21))
    grid[0, 10] = 1.0
    reach = [np.count_nonzero(smooth_probability(grid, passes) > 1e-9) for passes in (0, 1, 3)]
    assert reach == [1, 3, 7]


def test_thesis_cost_scales_probability_by_sensitivity():
    probability = np.array([[0.0, 1.0], [0.5, 0.5]])
    cost = thesis_cost(probability, ThesisCostParams(sensitivity=100.0, convolve=0))
    assert cost == pytest.approx(np.array([[1.0, 101.0], [51.0, 51.0]]))


def test_thesis_cost_forbids_known_occupied_cells_only_when_asked():
    probability = np.array([[0.1, 0.9]])
    states = np.array([[CellState.FREE, CellState.OCCUPIED]], dtype=np.uint8)
    guarded = thesis_cost(probability, ThesisCostParams(convolve=0), states)
    as_written = thesis_cost(probability, ThesisCostParams(convolve=0, forbid_occupied=False), states)
    assert np.isinf(guarded[0, 1]) and np.isfinite(as_written[0, 1])


def test_obstacle_distance_is_euclidean_in_metres():
    states = np.full((9, 9), CellState.FREE, dtype=np.uint8)
    states[4, 4] = CellState.OCCUPIED
    distance = obstacle_distance_m(states, GridSpec(9, 9, 2.0))
    assert distance[4, 4] == 0.0
    assert distance[4, 7] == pytest.approx(6.0, abs=1e-3)
    assert distance[7, 8] == pytest.approx(2.0 * np.hypot(3, 4), abs=1e-3)


def test_inflation_forbids_the_safety_radius_and_decays_beyond():
    states = np.full((1, 12), CellState.FREE, dtype=np.uint8)
    states[0, 0] = CellState.OCCUPIED
    params = InflationParams(safety_radius_m=2.5, falloff_gain=4.0, falloff_m=2.0)
    cost = inflation_cost(states, GridSpec(1, 12, 1.0), params)
    assert np.all(np.isinf(cost[0, :3]))
    finite = cost[0, 3:]
    assert np.all(np.diff(finite) < 0) and finite[-1] > 1.0
    assert finite[0] == pytest.approx(1.0 + 4.0 * np.exp(-0.25))


def test_unknown_cells_cost_their_factor_or_are_forbidden():
    states = np.array([[CellState.FREE, CellState.UNKNOWN]], dtype=np.uint8)
    spec = GridSpec(1, 2, 1.0)
    assert inflation_cost(states, spec, InflationParams(unknown_cost=3.0))[0, 1] == 3.0
    assert np.isinf(inflation_cost(states, spec, InflationParams(unknown_cost=None))[0, 1])
    with pytest.raises(ValueError, match="unknown_cost"):
        InflationParams(unknown_cost=0.5)


def test_release_start_opens_only_the_margin_around_the_vehicle():
    states = np.full((7, 15), CellState.FREE, dtype=np.uint8)
    states[:, 3] = CellState.OCCUPIED
    states[:, 11] = CellState.OCCUPIED
    cost = inflation_cost(states, GridSpec(7, 15, 1.0), InflationParams(safety_radius_m=2.5))
    released = release_start(cost, states, (3, 4), escape_cost=50.0, reach_cells=np.inf)
    assert released[3, 4] == 50.0, "the vehicle's own cell"
    assert released[3, 5] == 50.0 and released[0, 5] == 50.0, "the margin clear of the wall"
    assert np.isinf(released[0, 4]), "the cells along the wall stay forbidden: no route runs beside it"
    assert np.isinf(released[3, 3]), "the wall itself stays forbidden"
    assert np.isinf(released[3, 2]), "the margin behind the wall stays forbidden"
    assert np.isinf(released[3, 10]), "another wall's margin stays forbidden"
    assert release_start(cost, states, (3, 7), 50.0, np.inf) is cost


def test_release_start_opens_the_margin_only_as_far_as_the_way_out():
    states = np.full((9, 30), CellState.FREE, dtype=np.uint8)
    states[0, :] = CellState.OCCUPIED  # a long wall; safety radius 3.5: rows 1-3 are its margin
    cost = inflation_cost(states, GridSpec(9, 30, 1.0), InflationParams(safety_radius_m=3.5))
    released = release_start(cost, states, (2, 5), escape_cost=50.0, reach_cells=4.5)
    assert released[3, 5] == 50.0 and released[2, 8] == 50.0, "the way out, and a little to each side"
    assert np.isinf(released[2, 15]), "no run along the wall inside its margin"
    assert released[2, 15] != release_start(cost, states, (2, 5), 50.0, np.inf)[2, 15], "unlimited"


def test_a_vehicle_boxed_in_beside_a_wall_may_leave_along_it():
    states = np.full((7, 15), CellState.FREE, dtype=np.uint8)
    states[:, 3] = CellState.OCCUPIED
    states[:, 5] = CellState.OCCUPIED  # a one-cell gap: only the cells along the walls lead out
    cost = inflation_cost(states, GridSpec(7, 15, 1.0), InflationParams(safety_radius_m=1.5))
    released = release_start(cost, states, (3, 4), escape_cost=50.0, reach_cells=np.inf)
    assert released[0, 4] == 50.0 and np.isinf(released[3, 3])
    assert release_start(cost, states, (3, 4), 50.0, reach_cells=2.0)[0, 4] == 50.0, "the reach, dropped"


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: InflationParams(safety_radius_m=-1.0), "safety_radius_m"),
        (lambda: InflationParams(falloff_m=0.0), "falloff_m"),
        (lambda: ThesisCostParams(sensitivity=-2.0), "sensitivity"),
        (lambda: ThesisCostParams(convolve=1.5), "convolve"),
    ],
)
def test_bad_cost_parameters_name_the_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()
