import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from maps.grid import CellState, GridSpec, LogOddsClamp, OccupancyGrid
from maps.sensor_model import SensorModel, integrate_sweep

MODEL = SensorModel(l_occ=0.85, l_free=-0.4, clamp=LogOddsClamp(-2.0, 3.5), max_range_m=60.0)
SPEC = GridSpec(rows=60, cols=60, resolution_m=5.0)
SENSOR = (151.3, 148.2)                    # inside cell (29, 30), off the cell borders
NOTHING = np.full(72, np.inf)


def _cast(truth: np.ndarray, spec: GridSpec, xy, sectors=72, max_range_m=60.0) -> np.ndarray:
    """Central-ray ranges [m] from ``xy`` into a boolean truth grid (inf when nothing within range)."""
    bearing = np.radians(np.arange(sectors) * 360.0 / sectors)[:, None]
    steps = np.arange(0.05, max_range_m, 0.05)[None, :]
    x = xy[0] + steps * np.sin(bearing)
    y = xy[1] - steps * np.cos(bearing)
    col = np.floor((x - spec.origin_xy_m[0]) / spec.resolution_m).astype(int)
    row = np.floor((y - spec.origin_xy_m[1]) / spec.resolution_m).astype(int)
    inside = (row >= 0) & (row < spec.rows) & (col >= 0) & (col < spec.cols)
    blocked = np.zeros(row.shape, dtype=bool)
    blocked[inside] = truth[row[inside], col[inside]]
    first = np.where(blocked.any(axis=1), blocked.argmax(axis=1), -1)
    return np.where(first >= 0, steps[0, np.maximum(first, 0)], np.inf)


def test_a_hit_marks_its_cell_and_clears_the_beam_up_to_it():
    grid = OccupancyGrid(SPEC)
    ranges = NOTHING.copy()
    ranges[[71, 0, 1]] = 20.0               # sector 0 looks north (-y): a wall ahead
    ranges[18] = 30.0                       # sector 18 looks east (+x): a post
    integrate_sweep(grid, MODEL, SENSOR, ranges)
    states = grid.classify()
    row, col = grid.cell_of(SENSOR[0], SENSOR[1] - 20.0)
    assert states[row, col] == CellState.OCCUPIED
    assert all(states[r, col] == CellState.FREE for r in range(row + 1, 30))
    assert states[row - 1, col] == CellState.UNKNOWN            # beyond the hit: not seen
    row, col = grid.cell_of(SENSOR[0] + 30.0, SENSOR[1])
    assert states[row, col] == CellState.OCCUPIED and states[row, col + 1] == CellState.UNKNOWN
    assert np.isclose(grid.log_odds[row, col], MODEL.l_occ)


def test_max_range_readings_clear_the_whole_disc_without_holes_and_mark_nothing():
    for res in (5.0, 2.5, 1.0):
        spec = GridSpec(int(300 / res), int(300 / res), res)
        grid = OccupancyGrid(spec)
        integrate_sweep(grid, MODEL, SENSOR, NOTHING)
        rows, cols = np.indices(grid.log_odds.shape)
        x, y = grid.xy_of(rows, cols)
        d = np.hypot(x - SENSOR[0], y - SENSOR[1])
        states = grid.classify()
        assert np.all(states[d <= 60.0] == CellState.FREE), res
        assert np.all(states[d > 60.0] == CellState.UNKNOWN), res
        assert np.allclose(grid.log_odds[d <= 60.0], MODEL.l_free)        # one update per cell per sweep


def test_readings_at_max_range_count_as_nothing_hit_and_nan_as_no_reading():
    grid = OccupancyGrid(SPEC)
    integrate_sweep(grid, MODEL, SENSOR, np.full(72, 60.0))
    assert not (grid.classify() == CellState.OCCUPIED).any()
    untouched = OccupancyGrid(SPEC)
    bounds = integrate_sweep(untouched, MODEL, SENSOR, np.full(72, np.nan))
    assert not bounds.empty and not untouched.log_odds.any()


def test_a_walled_room_is_mapped_from_a_few_sweeps():
    truth = np.zeros((SPEC.rows, SPEC.cols), dtype=bool)
    truth[18, 18:43] = truth[42, 18:43] = truth[18:43, 18] = truth[18:43, 42] = True
    truth[28:33, 28:33] = True                                          # a pillar
    grid = OccupancyGrid(SPEC)
    for xy in ((113.0, 113.0), (187.0, 112.0), (112.0, 188.0), (188.0, 187.0), (120.0, 150.0)):
        integrate_sweep(grid, MODEL, xy, _cast(truth, SPEC, xy))
    states = grid.classify()
    room = np.zeros_like(truth)
    room[18:43, 18:43] = True
    known = room & (states != CellState.UNKNOWN)
    assert known.sum() >= 0.9 * room.sum()
    correct = (states == CellState.OCCUPIED) == truth
    assert correct[known].mean() >= 0.95
    assert not (states[~room] == CellState.FREE).any()                 # nothing seen through the walls


def test_clamp_lets_a_wrongly_occupied_cell_be_relearned():
    grid = OccupancyGrid(SPEC)
    ranges = NOTHING.copy()
    ranges[18] = 30.0
    for _ in range(20):
        integrate_sweep(grid, MODEL, SENSOR, ranges)
    row, col = grid.cell_of(SENSOR[0] + 30.0, SENSOR[1])
    assert grid.log_odds[row, col] == pytest.approx(MODEL.clamp.max_l)
    sweeps = 0
    while grid.classify()[row, col] != CellState.FREE:
        integrate_sweep(grid, MODEL, SENSOR, NOTHING)
        sweeps += 1
    assert sweeps == math.floor(MODEL.clamp.max_l / -MODEL.l_free) + 1
    assert grid.log_odds.min() >= MODEL.clamp.min_l


def test_angle_offset_turns_the_sectors():
    grid = OccupancyGrid(SPEC)
    ranges = NOTHING.copy()
    ranges[0] = 20.0
    integrate_sweep(grid, MODEL, SENSOR, ranges, angle_offset_deg=90.0)  # sector 0 now looks east
    row, col = grid.cell_of(SENSOR[0] + 20.0, SENSOR[1])
    assert grid.classify()[row, col] == CellState.OCCUPIED


def test_sensor_at_or_beyond_the_edge_updates_only_what_is_inside():
    grid = OccupancyGrid(SPEC)
    bounds = integrate_sweep(grid, MODEL, (-30.0, 2.0), NOTHING)
    assert (bounds.row0, bounds.col0, bounds.col1) == (0, 0, -6 + 13 + 1)   # the window reaches 13 cells
    assert (grid.classify()[0, :6] == CellState.FREE).all()
    far = integrate_sweep(grid, MODEL, (-500.0, -500.0), NOTHING)
    assert far.empty


def test_bad_inputs_are_refused():
    grid = OccupancyGrid(SPEC)
    with pytest.raises(ValueError, match="negative"):
        integrate_sweep(grid, MODEL, SENSOR, np.array([-1.0, 5.0]))
    with pytest.raises(ValueError, match="1-D"):
        integrate_sweep(grid, MODEL, SENSOR, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="finite"):
        integrate_sweep(grid, MODEL, (math.nan, 1.0), NOTHING)
    with pytest.raises(ValueError, match="l_occ"):
        SensorModel(l_occ=-1.0)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.floats(-40, 340), st.floats(-40, 340),
       st.lists(st.one_of(st.floats(0.5, 80), st.just(math.inf), st.just(math.nan)), min_size=8, max_size=72))
def test_each_cell_changes_at_most_once_and_only_inside_the_returned_bounds(x, y, ranges):
    grid = OccupancyGrid(SPEC)
    grid.log_odds[:] = 0.3
    before = grid.log_odds.copy()
    bounds = integrate_sweep(grid, MODEL, (x, y), np.array(ranges))
    delta = grid.log_odds - before
    outside = np.ones(delta.shape, dtype=bool)
    outside[bounds.slices] = False
    assert not delta[outside].any()
    changed = delta[delta != 0]
    assert np.all(np.isclose(changed, MODEL.l_free) | np.isclose(changed, MODEL.l_occ))


def _model_in_numpy(log_odds: np.ndarray, model: SensorModel, spec: GridSpec, xy, ranges: np.ndarray) -> None:
    """The module docstring's model stated over the whole grid in NumPy (the kernel's reference)."""
    res, n = spec.resolution_m, ranges.size
    x, y = spec.xy_of_cell(*np.indices((spec.rows, spec.cols)))
    dx, dy = x - xy[0], y - xy[1]
    distance = np.hypot(dx, dy)
    sector = np.floor(np.arctan2(dx, -dy) * (n / (2 * np.pi)) + 0.5).astype(int) % n
    r = ranges[sector]
    hit = r < model.max_range_m  # NaN compares False
    occupied = hit & (distance >= r) & (distance < r + res)
    k = np.flatnonzero(ranges < model.max_range_m)
    bearing = k * (2 * np.pi / n)
    reach = ranges[k] + 0.25 * res
    rows = np.floor((xy[1] - spec.origin_xy_m[1] - reach * np.cos(bearing)) / res).astype(int)
    cols = np.floor((xy[0] - spec.origin_xy_m[0] + reach * np.sin(bearing)) / res).astype(int)
    inside = (rows >= 0) & (rows < spec.rows) & (cols >= 0) & (cols < spec.cols)
    occupied[rows[inside], cols[inside]] = True
    seen_clear = ~np.isnan(r) & (distance < model.max_range_m + 1e-9)
    free = ~occupied & np.where(hit, distance < r - res / 2, seen_clear)
    log_odds[free] += np.float32(model.l_free)
    log_odds[occupied] += np.float32(model.l_occ)
    np.clip(log_odds, model.clamp.min_l, model.clamp.max_l, out=log_odds)


def test_the_compiled_sweep_is_the_model_cell_for_cell():
    """200 random sweeps (hits, misses, gaps) over one grid: the same log-odds as the NumPy statement."""
    rng = np.random.default_rng(7)
    grid = OccupancyGrid(SPEC)
    reference = grid.log_odds.copy()
    for _ in range(200):
        xy = tuple(rng.uniform(-20.0, 320.0, 2))
        ranges = rng.uniform(0.5, 80.0, 72)
        ranges[ranges > 60.0] = np.inf
        ranges[rng.random(72) < 0.05] = np.nan
        integrate_sweep(grid, MODEL, xy, ranges)
        _model_in_numpy(reference, MODEL, SPEC, xy, ranges)
    assert (grid.log_odds != 0).sum() > 2000
    np.testing.assert_array_equal(grid.log_odds, reference)


def test_the_kernel_can_be_loaded_before_the_first_sweep():
    from maps.sensor_model import _apply_sweep, load_sweep_kernel

    load_sweep_kernel()
    assert _apply_sweep.signatures  # compiled (or loaded from the cache): the first sweep waits for nothing
