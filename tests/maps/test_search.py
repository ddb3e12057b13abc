"""A* and Dijkstra on cost maps: hand-built grids, the thesis' Figures 4.2–4.4, A* against Dijkstra."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from maps.costs import InflationParams, ThesisCostParams, inflation_cost, obstacle_distance_m, thesis_cost
from maps.grid import CellState, GridSpec
from maps.search import NoPathError, astar, cost_to_all, path_cost_m


def free_grid(rows: int, cols: int) -> np.ndarray:
    return np.full((rows, cols), CellState.FREE, dtype=np.uint8)


def assert_connected(path: np.ndarray) -> None:
    steps = np.abs(np.diff(path, axis=0))
    assert np.all(steps.max(axis=1) == 1), "every step moves to an 8-neighbour"


def test_open_grid_path_is_octile_length():
    spec = GridSpec(20, 30, 2.0)
    cost = np.ones((20, 30))
    path = astar(cost, spec, (1, 1), (11, 26))
    assert_connected(path)
    assert tuple(path[0]) == (1, 1) and tuple(path[-1]) == (11, 26)
    assert path_cost_m(cost, spec, path) == pytest.approx(2.0 * (15 + 10 * math.sqrt(2)))


def test_corridor_path_stays_inside_it():
    states = np.full((9, 40), CellState.OCCUPIED, dtype=np.uint8)
    states[3:6, 1:39] = CellState.FREE
    cost = np.where(states == CellState.FREE, 1.0, np.inf)
    path = astar(cost, GridSpec(9, 40, 1.0), (4, 1), (4, 38))
    assert np.all(states[path[:, 0], path[:, 1]] == CellState.FREE)
    assert len(path) == 38


def test_room_with_one_door_is_left_through_the_door():
    states = free_grid(30, 30)
    states[5:25, 5] = states[5:25, 24] = CellState.OCCUPIED
    states[5, 5:25] = states[24, 5:25] = CellState.OCCUPIED
    states[24, 14:17] = CellState.FREE  # the door
    spec = GridSpec(30, 30, 1.0)
    cost = np.where(states == CellState.OCCUPIED, np.inf, 1.0)
    path = astar(cost, spec, (10, 10), (2, 10))
    assert any(tuple(cell) in {(24, 14), (24, 15), (24, 16)} for cell in path)
    assert np.all(states[path[:, 0], path[:, 1]] != CellState.OCCUPIED)


def test_no_diagonal_squeeze_between_touching_walls():
    cost = np.ones((2, 2))
    cost[0, 1] = cost[1, 0] = np.inf
    with pytest.raises(NoPathError, match="cut off"):
        astar(cost, GridSpec(2, 2, 1.0), (0, 0), (1, 1))


def test_unreachable_pocket_raises_and_is_infinite_in_dijkstra():
    states = free_grid(20, 20)
    states[8:15, 8] = states[8:15, 14] = CellState.OCCUPIED
    states[8, 8:15] = states[14, 8:15] = CellState.OCCUPIED
    cost = inflation_cost(states, GridSpec(20, 20, 1.0), InflationParams(safety_radius_m=0.5))
    spec = GridSpec(20, 20, 1.0)
    with pytest.raises(NoPathError) as caught:
        astar(cost, spec, (1, 1), (11, 11))
    assert caught.value.goal_rc == (11, 11)
    field = cost_to_all(cost, spec, (1, 1))
    assert not field.reachable((11, 11)) and field.reachable((18, 18))
    with pytest.raises(NoPathError, match="not reachable"):
        field.path_to((11, 11))


def test_forbidden_goal_and_outside_cells_are_typed_errors():
    cost = np.ones((5, 5))
    cost[4, 4] = np.inf
    spec = GridSpec(5, 5, 1.0)
    with pytest.raises(NoPathError, match="forbidden"):
        astar(cost, spec, (0, 0), (4, 4))
    with pytest.raises(NoPathError, match="outside"):
        astar(cost, spec, (0, 0), (5, 0))
    with pytest.raises(ValueError, match="positive"):
        astar(np.zeros((3, 3)), spec, (0, 0), (2, 2))


def test_dijkstra_field_matches_its_paths():
    rng = np.random.default_rng(3)
    cost = rng.uniform(1.0, 5.0, (25, 25))
    spec = GridSpec(25, 25, 1.5)
    field = cost_to_all(cost, spec, (12, 12))
    for goal in [(0, 0), (24, 3), (7, 19)]:
        path = field.path_to(goal)
        assert tuple(path[0]) == (12, 12) and tuple(path[-1]) == goal
        assert path_cost_m(cost, spec, path) == pytest.approx(field.cost_m[goal])


def relaxed_costs(cost: np.ndarray, spec: GridSpec, start_rc: tuple[int, int]) -> np.ndarray:
    """Least path costs by relaxing every step until nothing changes (Bellman–Ford): slow, plainly right."""
    rows, cols = cost.shape
    best = np.full(cost.shape, np.inf)
    best[start_rc] = 0.0
    factor = np.where(np.isfinite(cost), cost, 1.0)  # the start is entered even when forbidden
    changed = True
    while changed:
        changed = False
        for r in range(rows):
            for c in range(cols):
                if not math.isfinite(best[r, c]):
                    continue
                for dr in (-1, 0, 1):
                    for dc in (-1, 0, 1):
                        nr, nc = r + dr, c + dc
                        if (dr, dc) == (0, 0) or not (0 <= nr < rows and 0 <= nc < cols):
                            continue
                        if not np.isfinite(cost[nr, nc]):
                            continue
                        if dr and dc and not (np.isfinite(cost[r, nc]) and np.isfinite(cost[nr, c])):
                            continue
                        step_m = spec.resolution_m * (math.sqrt(2.0) if dr and dc else 1.0)
                        candidate = best[r, c] + step_m * 0.5 * (factor[r, c] + factor[nr, nc])
                        if candidate < best[nr, nc] - 1e-12:
                            best[nr, nc] = candidate
                            changed = True
    return best


@pytest.mark.parametrize("low, high", [(1.0, 5.0), (0.2, 0.3), (0.2, 60.0), (1.0, 1.0)])
def test_dijkstra_costs_are_exact_for_any_spread_of_factors(low, high):
    """The bucket queue's width follows the cheapest step: factors under 1 and a dear escape margin too."""
    rng = np.random.default_rng(int(high))
    spec = GridSpec(18, 21, 2.5)
    cost = rng.uniform(low, high, spec.shape)
    cost[rng.random(spec.shape) < 0.2] = np.inf
    cost[9, 10] = np.inf  # a forbidden start (a vehicle inside a margin) is still left
    field = cost_to_all(cost, spec, (9, 10))
    expected = relaxed_costs(cost, spec, (9, 10))
    assert np.array_equal(np.isfinite(field.cost_m), np.isfinite(expected))
    reached = np.isfinite(expected)
    assert np.allclose(field.cost_m[reached], expected[reached], rtol=1e-12)
    for goal in map(tuple, np.argwhere(reached)[::37]):
        assert path_cost_m(cost, spec, field.path_to(goal)) == pytest.approx(expected[goal], rel=1e-12)


def test_a_cost_map_of_absurd_factor_spread_is_rejected():
    cost = np.ones((4, 4))
    cost[0, 0] = 1e-9
    with pytest.raises(ValueError, match="spread"):
        cost_to_all(cost, GridSpec(4, 4, 1.0), (1, 1))


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    walls=arrays(np.bool_, (14, 14), elements=st.booleans()),
    factors=arrays(np.float64, (14, 14), elements=st.floats(1.0, 9.0)),
    goal=st.tuples(st.integers(0, 13), st.integers(0, 13)),
)
def test_astar_is_optimal_against_dijkstra(walls, factors, goal):
    walls[0, 0] = False
    cost = np.where(walls, np.inf, factors)
    spec = GridSpec(14, 14, 1.0)
    field = cost_to_all(cost, spec, (0, 0))
    if not field.reachable(goal) or walls[goal]:
        with pytest.raises(NoPathError):
            astar(cost, spec, (0, 0), goal)
        return
    path = astar(cost, spec, (0, 0), goal)
    assert_connected(path)
    assert not walls[path[:, 0], path[:, 1]].any(), "a path never crosses a forbidden cell"
    assert path_cost_m(cost, spec, path) == pytest.approx(field.cost_m[goal], rel=1e-9)


# The thesis' Figures 4.1–4.4: a thin, long obstacle between start and goal, on a probability map.
def figure_world() -> tuple[np.ndarray, np.ndarray, GridSpec]:
    states = free_grid(40, 40)
    states[6:34, 18:21] = CellState.OCCUPIED
    probability = np.where(states == CellState.OCCUPIED, 0.95, 0.05)
    return states, probability, GridSpec(40, 40, 1.0)


def thesis_path(sensitivity: float, convolve: int) -> np.ndarray:
    _states, probability, spec = figure_world()
    params = ThesisCostParams(sensitivity=sensitivity, convolve=convolve, forbid_occupied=False)
    return astar(thesis_cost(probability, params), spec, (21, 2), (18, 37))


def test_figure_4_2_without_sensitivity_the_path_cuts_the_obstacle():
    states, _, _ = figure_world()
    path = thesis_path(sensitivity=1.0, convolve=0)
    assert np.any(states[path[:, 0], path[:, 1]] == CellState.OCCUPIED)


def test_figure_4_3_sensitivity_100_is_collision_free_but_hugs_the_edge():
    states, _, spec = figure_world()
    path = thesis_path(sensitivity=100.0, convolve=0)
    assert not np.any(states[path[:, 0], path[:, 1]] == CellState.OCCUPIED)
    clearance_m = obstacle_distance_m(states, spec)[path[:, 0], path[:, 1]]
    assert clearance_m.min() == pytest.approx(1.0)


def test_figure_4_4_convolving_3_keeps_the_path_farther_from_walls():
    states, _, spec = figure_world()
    distance = obstacle_distance_m(states, spec)
    hugging = thesis_path(100.0, 0)
    safe = thesis_path(100.0, 3)
    assert not np.any(states[safe[:, 0], safe[:, 1]] == CellState.OCCUPIED)
    near_hugging = np.sum(distance[hugging[:, 0], hugging[:, 1]] <= 1.5)
    near_safe = np.sum(distance[safe[:, 0], safe[:, 1]] <= 1.5)
    assert distance[safe[:, 0], safe[:, 1]].min() > distance[hugging[:, 0], hugging[:, 1]].min()
    assert near_safe < near_hugging


def test_inflation_keeps_the_safety_radius():
    states, _, spec = figure_world()
    cost = inflation_cost(states, spec, InflationParams(safety_radius_m=3.0))
    path = astar(cost, spec, (21, 2), (18, 37))
    assert obstacle_distance_m(states, spec)[path[:, 0], path[:, 1]].min() >= 3.0


def test_a_bounded_search_settles_the_cells_within_its_bound_exactly_and_leaves_the_rest_unreached():
    spec = GridSpec(60, 80, 5.0)
    rng = np.random.default_rng(11)
    cost = 1.0 + rng.random(spec.shape)
    cost[20:40, 30] = np.inf  # a wall to go round
    full = cost_to_all(cost, spec, (30, 10))
    bounded = cost_to_all(cost, spec, (30, 10), max_cost_m=150.0)
    inside = full.cost_m <= 150.0
    assert bounded.bounded and not full.bounded
    assert np.array_equal(np.isfinite(bounded.cost_m), inside)
    assert np.allclose(bounded.cost_m[inside], full.cost_m[inside])
    far = tuple(int(v) for v in np.argwhere(inside)[-1])
    assert path_cost_m(cost, spec, bounded.path_to(far)) == pytest.approx(full.cost_m[far])


def test_a_bounded_search_reached_further_settles_what_a_search_to_that_bound_would():
    spec = GridSpec(60, 80, 5.0)
    rng = np.random.default_rng(12)
    cost = 1.0 + rng.random(spec.shape)
    cost[10:50, 40] = np.inf
    full = cost_to_all(cost, spec, (30, 10))
    growing = cost_to_all(cost, spec, (30, 10), max_cost_m=60.0)
    for bound_m in (60.0, 200.0, 350.0):
        growing.reach(bound_m)
        inside = full.cost_m <= bound_m
        assert growing.max_cost_m == bound_m
        assert np.array_equal(np.isfinite(growing.cost_m), inside)
        assert np.allclose(growing.cost_m[inside], full.cost_m[inside])
    growing.reach(100.0)  # a lower bound keeps what is settled
    growing.reach(math.inf)
    assert not growing.bounded
    assert np.array_equal(growing.cost_m, full.cost_m)
    far = tuple(int(v) for v in np.argwhere(np.isfinite(full.cost_m))[-1])
    assert np.array_equal(growing.path_to(far), full.path_to(far))
