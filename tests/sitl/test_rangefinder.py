"""The range sweep against hand-built worlds with known answers, and against brute-force marching."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from maps.world import World
from sitl.rangefinder import Rangefinder, RangefinderConfig

LAND = 160
MOUNTAIN = 240  # 140 m at 1 m per level
CELL_M = 5.0


def corridor_world() -> World:
    """Walls along columns 2 and 12 (x in [10, 15) and [60, 65)), open north and south."""
    grey = np.full((40, 20), LAND, np.uint8)
    grey[:, 2] = MOUNTAIN
    grey[:, 12] = MOUNTAIN
    return World.from_arrays(grey, cell_size_m=CELL_M, base_px=(7, 20), flight_altitude_m=120.0)


def expected_between_walls(bearings_deg: np.ndarray, east_m: float, west_m: float, range_m: float):
    east = np.sin(np.radians(bearings_deg))
    distance = np.full(bearings_deg.shape, np.inf)
    towards_east, towards_west = east > 1e-9, east < -1e-9
    distance[towards_east] = east_m / east[towards_east]
    distance[towards_west] = west_m / -east[towards_west]
    distance[distance > range_m] = np.inf
    return distance


@pytest.mark.parametrize("x_m", [37.5, 40.0, 16.0, 58.75])
def test_between_two_walls_matches_the_analytic_distances(x_m):
    sensor = Rangefinder(corridor_world())
    distance = sensor.sweep(x_m, 100.0, 120.0)
    expected = expected_between_walls(sensor.bearings_deg, east_m=60.0 - x_m, west_m=x_m - 15.0, range_m=60.0)
    assert distance.dtype == np.float64 and distance.shape == (72,)
    assert np.array_equal(np.isinf(distance), np.isinf(expected))
    finite = np.isfinite(expected)
    assert np.allclose(distance[finite], np.maximum(expected[finite], 0.2), atol=1e-9)


def test_sectors_are_north_aligned_clockwise():
    grey = np.full((30, 30), LAND, np.uint8)
    grey[0:5, :] = MOUNTAIN  # a wall 50 m north of the vehicle at (75, 75)
    world = World.from_arrays(grey, cell_size_m=CELL_M, base_px=(15, 15), flight_altitude_m=120.0)
    sensor = Rangefinder(world, RangefinderConfig(range_m=60.0, sectors=8))
    distance = sensor.sweep(75.0, 75.0, 120.0)
    assert sensor.bearings_deg.tolist() == [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0]
    assert distance[0] == pytest.approx(50.0)  # k = 0 is north
    assert np.isinf(distance[1:]).all()  # at 45° the wall is 70.7 m away, beyond range
    east = Rangefinder(world, RangefinderConfig(sectors=72)).sweep(75.0, 75.0, 120.0)
    assert east[0] == pytest.approx(50.0) and np.isinf(east[18])  # sector 18 of 72 points east


def test_beams_pass_over_terrain_lower_than_the_vehicle():
    sensor = Rangefinder(corridor_world())
    assert np.isinf(sensor.sweep(37.5, 100.0, 141.0)).all()
    assert np.isfinite(sensor.sweep(37.5, 100.0, 140.0)).sum() > 0  # a top of 140 m reaches 140 m


def test_buildings_are_hit_and_sam_sites_are_not():
    grey = np.full((20, 20), LAND, np.uint8)
    grey[10, 14] = 20  # building, top 56 + 150 m
    grey[10, 5] = 5  # SAM site, ground height only
    world = World.from_arrays(grey, cell_size_m=CELL_M, base_px=(10, 10), flight_altitude_m=120.0)
    distance = Rangefinder(world).sweep(52.5, 52.5, 120.0)
    assert distance[18] == pytest.approx(17.5)  # east, to x = 70
    assert np.isinf(distance[54])  # west


def test_inside_an_obstacle_every_beam_reads_the_minimum():
    sensor = Rangefinder(corridor_world(), RangefinderConfig(min_distance_m=0.5))
    assert np.all(sensor.sweep(62.0, 100.0, 120.0) == 0.5)
    near = sensor.sweep(59.9, 100.0, 120.0)
    assert near[18] == 0.5  # 0.1 m from the wall


def test_beams_leaving_the_world_see_nothing_and_a_vehicle_outside_still_sees_in():
    sensor = Rangefinder(corridor_world())
    assert np.isinf(sensor.sweep(37.5, 1.0, 120.0)[0])  # north, past the image edge
    outside = sensor.sweep(-20.0, 100.0, 120.0)  # 20 m west of the image, 30 m from the west wall
    assert outside[18] == pytest.approx(30.0)


def test_noise_is_seeded_clipped_and_of_the_asked_spread():
    config = RangefinderConfig(noise_std_m=0.5)
    world = corridor_world()
    first = [Rangefinder(world, config, seed=11).sweep(37.5, 100.0, 120.0) for _ in range(2)]
    assert np.array_equal(first[0], first[1])
    other = Rangefinder(world, config, seed=12).sweep(37.5, 100.0, 120.0)
    assert not np.array_equal(first[0], other)
    sensor = Rangefinder(world, config, seed=3)
    errors = np.concatenate([sensor.sweep(37.5, 100.0, 120.0)[18:19] - 22.5 for _ in range(2000)])
    assert abs(errors.std() - 0.5) < 0.05 and abs(errors.mean()) < 0.05
    assert np.isinf(sensor.sweep(37.5, 100.0, 120.0)[0])  # noise never invents a hit
    close = Rangefinder(world, RangefinderConfig(noise_std_m=5.0, min_distance_m=0.0), seed=1)
    readings = np.concatenate([close.sweep(15.5, 100.0, 120.0) for _ in range(50)])
    assert readings.min() >= 0.0 and readings[np.isfinite(readings)].max() <= 60.0


@pytest.mark.parametrize(
    "bad",
    [
        {"range_m": 0.0},
        {"range_m": math.nan},
        {"sectors": 0},
        {"noise_std_m": -1.0},
        {"min_distance_m": 60.0},
    ],
)
def test_bad_config_is_refused(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        RangefinderConfig(**bad)


def marched_distance(world: World, x_m: float, y_m: float, alt_m: float, bearing_deg: float, step_m: float):
    """Brute force: sample the beam every ``step_m`` and return the first sample inside a tall cell."""
    t = np.arange(0.0, 60.0, step_m)
    xs = x_m + t * math.sin(math.radians(bearing_deg))
    ys = y_m - t * math.cos(math.radians(bearing_deg))
    cols, rows = world.pixel_of_xy(xs, ys)
    inside = (cols >= 0) & (cols < world.cols) & (rows >= 0) & (rows < world.rows)
    tall = np.zeros(t.shape, bool)
    tall[inside] = world.top_height_m[rows[inside], cols[inside]] >= alt_m
    return float(t[np.argmax(tall)]) if tall.any() else math.inf


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**16),
    x_m=st.floats(1.0, 99.0),
    y_m=st.floats(1.0, 99.0),
)
def test_exact_traversal_agrees_with_fine_marching(seed, x_m, y_m):
    # A beam running exactly along a cell boundary may belong to either side: not tested.
    assume(all(1e-6 < v % CELL_M < CELL_M - 1e-6 for v in (x_m, y_m)))
    rng = np.random.default_rng(seed)
    grey = np.where(rng.uniform(size=(20, 20)) < 0.15, MOUNTAIN, LAND).astype(np.uint8)
    col, row = int(x_m // CELL_M), int(y_m // CELL_M)
    grey[row, col] = LAND
    world = World.from_arrays(grey, cell_size_m=CELL_M, base_px=(col, row), flight_altitude_m=120.0)
    sensor = Rangefinder(world, RangefinderConfig(sectors=36, min_distance_m=0.0))
    distance = sensor.sweep(x_m, y_m, 120.0)
    step_m = 0.01
    for k, bearing in enumerate(sensor.bearings_deg):
        marched = marched_distance(world, x_m, y_m, 120.0, bearing, step_m)
        if math.isinf(distance[k]):
            assert math.isinf(marched)
            continue
        # Just past the reported distance the beam is inside a tall cell ...
        past = distance[k] + 1e-6
        col, row = world.pixel_of_xy(
            x_m + past * math.sin(math.radians(bearing)), y_m - past * math.cos(math.radians(bearing))
        )
        assert world.top_height_m[row, col] >= 120.0
        # ... marching finds nothing earlier, and finds this hit within one step unless the beam
        # only clips a corner of the tall cell (a sliver shorter than the step, jumped over).
        assert marched >= distance[k] - 1e-9
        if marched - distance[k] > step_m + 1e-9:
            beyond = distance[k] + step_m
            assert world.pixel_of_xy(
                x_m + beyond * math.sin(math.radians(bearing)), y_m - beyond * math.cos(math.radians(bearing))
            ) != (col, row)
