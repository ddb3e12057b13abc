"""The shared beam caster: exact distances on a grid with an offset origin, and what the border means."""

from __future__ import annotations

import numpy as np
import pytest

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
