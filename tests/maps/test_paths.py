"""Waypoints from cell paths: supercover line of sight, string pulling that keeps clearance."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from maps.costs import InflationParams, inflation_cost, obstacle_distance_m
from maps.grid import CellState, GridSpec
from maps.paths import (
    OutsideGridError,
    _simplify,
    cell_centres_xy_m,
    cell_of_xy,
    line_of_sight,
    polyline_clear,
    simplify_path,
)
from maps.search import NoPathError, astar


def test_line_of_sight_sees_along_free_rows_and_not_through_walls():
    blocked = np.zeros((10, 10), dtype=bool)
    blocked[5, :8] = True
    assert line_of_sight(blocked, (2, 0), (2, 9))
    assert not line_of_sight(blocked, (2, 2), (8, 2))
    assert line_of_sight(blocked, (2, 9), (8, 9))


def test_line_of_sight_does_not_clip_a_corner():
    blocked = np.zeros((3, 3), dtype=bool)
    blocked[0, 1] = True
    # the segment from (0,0) to (2,2) passes exactly through corners; a corner touching a wall blocks it
    assert not line_of_sight(blocked, (0, 0), (2, 2))
    blocked[:] = False
    assert line_of_sight(blocked, (0, 0), (2, 2))
    blocked[1, 0] = True
    # (0,0) to (1,2) runs through cells (0,0), (0,1), (1,1), (1,2) and not (1,0)
    assert line_of_sight(blocked, (0, 0), (1, 2))


def test_open_grid_path_becomes_one_segment():
    spec = GridSpec(30, 30, 1.0)
    states = np.full((30, 30), CellState.FREE, dtype=np.uint8)
    cost = np.ones((30, 30))
    path = astar(cost, spec, (2, 3), (25, 17))
    simple = simplify_path(path, cost, states, spec)
    assert [tuple(c) for c in simple] == [(2, 3), (25, 17)]


def test_simplified_path_around_a_wall_keeps_clearance_and_stays_short():
    spec = GridSpec(40, 40, 1.0)
    states = np.full((40, 40), CellState.FREE, dtype=np.uint8)
    states[5:35, 18:21] = CellState.OCCUPIED
    cost = inflation_cost(states, spec, InflationParams(safety_radius_m=2.0))
    path = astar(cost, spec, (20, 2), (20, 37))
    simple = simplify_path(path, cost, states, spec)
    assert 3 <= len(simple) <= 8 < len(path)
    blocked = ~np.isfinite(cost)
    assert all(line_of_sight(blocked, tuple(a), tuple(b)) for a, b in itertools.pairwise(simple))
    assert obstacle_distance_m(states, spec)[simple[:, 0], simple[:, 1]].min() >= 2.0


@settings(max_examples=30, deadline=None, derandomize=True)
@given(walls=arrays(np.bool_, (16, 16), elements=st.booleans()))
def test_simplified_paths_never_cross_a_wall(walls):
    walls[0, 0] = walls[15, 15] = False
    spec = GridSpec(16, 16, 1.0)
    states = np.where(walls, CellState.OCCUPIED, CellState.FREE).astype(np.uint8)
    cost = np.where(walls, np.inf, 1.0)
    try:
        path = astar(cost, spec, (0, 0), (15, 15))
    except Exception:
        return
    simple = simplify_path(path, cost, states, spec)
    assert tuple(simple[0]) == (0, 0) and tuple(simple[-1]) == (15, 15)
    assert all(line_of_sight(walls, tuple(a), tuple(b)) for a, b in itertools.pairwise(simple))


CELLS_24 = st.tuples(st.integers(0, 23), st.integers(0, 23))


@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.large_base_example])
@given(walls=arrays(np.bool_, (24, 24), elements=st.integers(0, 9).map(lambda v: v < 3)),
       start=CELLS_24, goal=CELLS_24)
def test_a_path_is_simplified_as_on_the_whole_grid(walls, start, goal):
    """``simplify_path`` looks only inside the path's bounding box; the whole grid's kernel agrees."""
    walls[start] = walls[goal] = False
    spec = GridSpec(24, 24, 1.0)
    states = np.where(walls, CellState.OCCUPIED, CellState.FREE).astype(np.uint8)
    cost = inflation_cost(states, spec, InflationParams(safety_radius_m=0.5, falloff_gain=2.0, falloff_m=2.0))
    cost[start] = cost[goal] = 1.0
    try:
        path = astar(cost, spec, start, goal)
    except NoPathError:
        return
    whole = _simplify(path, ~np.isfinite(cost) | walls, np.where(np.isfinite(cost), cost, 1.0), 1.0, 0.05)
    np.testing.assert_array_equal(simplify_path(path, cost, states, spec), whole)


def test_cells_and_world_points_round_trip():
    spec = GridSpec(10, 20, 2.5, origin_xy_m=(100.0, -50.0))
    centres = cell_centres_xy_m(np.array([[0, 0], [9, 19]]), spec)
    assert centres == pytest.approx(np.array([[101.25, -48.75], [148.75, -26.25]]))
    assert cell_of_xy(tuple(centres[1]), spec) == (9, 19)
    with pytest.raises(OutsideGridError, match="outside"):
        cell_of_xy((99.0, 0.0), spec)
    with pytest.raises(OutsideGridError, match="not a finite position"):
        cell_of_xy((float("nan"), 0.0), spec)


def test_polyline_clear_spots_a_wall_across_the_route():
    spec = GridSpec(10, 10, 1.0)
    blocked = np.zeros((10, 10), dtype=bool)
    route = [(0.5, 0.5), (8.5, 0.5), (8.5, 8.5)]
    assert polyline_clear(blocked, spec, route)
    blocked[4, 6:] = True
    assert not polyline_clear(blocked, spec, route)
