"""The shared beam caster: exact distances on a grid with an offset origin, and what the border means."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from maps.grid import GridSpec
from maps.raycast import BeamCaster

SPEC = GridSpec(rows=20, cols=20, resolution_m=2.0, origin_xy_m=(100.0, 50.0))


def _wall_east_of_centre() -> np.ndarray:
    values = np.zeros(SPEC.shape)
    values[:, 15] = 1.0  # cells whose west edge is at x = 130 m
    return values


def test_distances_are_exact_entry_distances_in_world_metres():
    caster = BeamCaster(SPEC, sectors=4, range_m=25.0)
    ranges = caster.cast(caster.padded(_wall_east_of_centre(), -np.inf), 111.0, 70.0, 0.5)
    north, east, south, west = ranges
    assert east == pytest.approx(19.0)
    assert np.isinf(north) and np.isinf(south) and np.isinf(west)


def test_the_border_either_lets_beams_run_on_or_stops_them_at_the_edge():
    caster = BeamCaster(SPEC, sectors=4, range_m=25.0)
    empty = np.zeros(SPEC.shape)
    assert np.isinf(caster.cast(caster.padded(empty, -np.inf), 111.0, 70.0, 0.5)).all()
    north, east, south, west = caster.cast(caster.padded(empty, np.inf), 111.0, 70.0, 0.5)
    assert (north, south, west) == pytest.approx((20.0, 20.0, 11.0))
    assert np.isinf(east)  # the east edge (x = 140 m) lies beyond the 25 m reach


def test_a_beam_starting_in_a_stopping_cell_reads_zero_and_bad_input_is_refused():
    caster = BeamCaster(SPEC, sectors=8, range_m=10.0)
    assert (caster.cast(caster.padded(np.ones(SPEC.shape), -np.inf), 105.0, 55.0, 0.5) == 0.0).all()
    with pytest.raises(ValueError, match="shape"):
        caster.padded(np.zeros((3, 3)), -np.inf)
    with pytest.raises(ValueError, match="sectors"):
        BeamCaster(SPEC, sectors=0, range_m=10.0)


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.large_base_example])
@given(walls=arrays(np.bool_, SPEC.shape, elements=st.integers(0, 9).map(lambda v: v == 0)),
       x=st.floats(100.0, 140.0, exclude_max=True), y=st.floats(50.0, 90.0, exclude_max=True))
def test_a_beam_runs_through_free_cells_and_stops_entering_the_first_wall(walls, x, y):
    """Against a fine march along each beam: free cells up to the distance read, a wall just past it."""
    caster = BeamCaster(SPEC, sectors=24, range_m=30.0)
    ranges = caster.cast(caster.padded(walls.astype(float), -np.inf), x, y, 0.5)
    bearings = np.radians(np.arange(24) * 15.0)
    east, south = np.sin(bearings), -np.cos(bearings)
    east[np.abs(east) < 1e-12] = south[np.abs(south) < 1e-12] = 0.0  # along a cell line exactly

    def wall_at(distance_m: float, beam: int) -> bool:
        px, py = x + distance_m * east[beam], y + distance_m * south[beam]
        row, col = SPEC.cell_of_xy(px, py)
        return bool(SPEC.contains(row, col) and walls[row, col])

    for beam, reading in enumerate(ranges):
        end = 30.0 if np.isinf(reading) else reading
        assert not any(wall_at(d, beam) for d in np.arange(1e-6, end - 1e-6, 0.1))
        if np.isfinite(reading):
            assert reading <= 30.0 and wall_at(reading + 1e-6, beam)
