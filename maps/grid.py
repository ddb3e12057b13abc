"""Occupancy grids: the cell states, the geometry every map of the project shares, log-odds beliefs.

A grid is laid out like the world's height map: row 0 at the top (north), column 0 at the
left (west); cell ``(row, col)`` covers world-frame ``x`` in ``[ox + col·res, ox + (col+1)·res)``
and ``y`` in ``[oy + row·res, oy + (row+1)·res)`` (x east, y south, see ``maps.geo``).

Beliefs are stored as float32 log-odds ``l = ln(p / (1 - p))``: a sensor update and a merge of
independent evidence are then additions (the log form of the thesis' odds product, eq. 2.2),
and the prior 0.5 is exactly 0. The rejected alternative, storing probabilities, needs a
multiplication and a renormalisation per update and loses precision near 0 and 1.

Values are kept inside a clamp ``[min, max]`` by whoever writes them (the sensor model, the
evidence store): a cell that was wrongly believed occupied can then be re-learned as free by a
few observations instead of having to overcome unbounded confidence.

Classification follows thesis 2.4.9.1: *open* is a probability below the prior, *unknown* equal
to it, *occupied* above it. ``THESIS_THRESHOLDS`` is that rule exactly (strict comparisons
against 0.5); callers that want a dead band pass their own thresholds.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from enum import IntEnum

import numba
import numpy as np


class CellState(IntEnum):
    """What a cell is believed to be (thesis 2.4.9.1: open / unknown / occupied)."""

    UNKNOWN = 0
    FREE = 1
    OCCUPIED = 2


# the states as the numba kernel reads them
_UNKNOWN = np.uint8(CellState.UNKNOWN)
_FREE = np.uint8(CellState.FREE)
_OCCUPIED = np.uint8(CellState.OCCUPIED)


@dataclass(frozen=True)
class CellBounds:
    """A half-open window of cells ``[row0, row1) × [col0, col1)``; empty when either span is empty."""

    row0: int
    row1: int
    col0: int
    col1: int

    @property
    def empty(self) -> bool:
        return self.row1 <= self.row0 or self.col1 <= self.col0

    @property
    def slices(self) -> tuple[slice, slice]:
        return slice(self.row0, self.row1), slice(self.col0, self.col1)


@dataclass(frozen=True)
class GridSpec:
    """``rows × cols`` cells of ``resolution_m`` metres, the top-left corner at ``origin_xy_m``.

    The one place that turns world metres into cells and back: every map, the world's pixel
    grid and the planner's paths use these conversions, so they cannot drift apart.
    """

    rows: int
    cols: int
    resolution_m: float
    origin_xy_m: tuple[float, float] = (0.0, 0.0)

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``, the shape of every array over this grid."""
        return self.rows, self.cols

    @property
    def all_cells(self) -> CellBounds:
        """The window of every cell."""
        return CellBounds(0, self.rows, 0, self.cols)

    def cell_of_xy(self, x_m, y_m) -> tuple[np.ndarray, np.ndarray]:
        """World xy [m] -> ``(row, col)`` int64 arrays of the cells holding them (may be outside the grid)."""
        ox, oy = self.origin_xy_m
        col = np.floor((np.asarray(x_m, dtype=np.float64) - ox) / self.resolution_m).astype(np.int64)
        row = np.floor((np.asarray(y_m, dtype=np.float64) - oy) / self.resolution_m).astype(np.int64)
        return row, col

    def xy_of_cell(self, row, col) -> tuple[np.ndarray, np.ndarray]:
        """``(row, col)`` -> world xy [m] of the cell centres, float64 arrays."""
        ox, oy = self.origin_xy_m
        x = ox + (np.asarray(col, dtype=np.float64) + 0.5) * self.resolution_m
        y = oy + (np.asarray(row, dtype=np.float64) + 0.5) * self.resolution_m
        return x, y

    def contains(self, row, col) -> np.ndarray:
        """Boolean mask: which ``(row, col)`` lie inside the grid."""
        row = np.asarray(row)
        col = np.asarray(col)
        return (row >= 0) & (row < self.rows) & (col >= 0) & (col < self.cols)

    def clip(self, bounds: CellBounds) -> CellBounds:
        """The part of ``bounds`` inside the grid (possibly empty)."""
        return CellBounds(max(bounds.row0, 0), min(bounds.row1, self.rows),
                          max(bounds.col0, 0), min(bounds.col1, self.cols))


@dataclass(frozen=True)
class LogOddsClamp:
    """The interval log-odds are kept in; ``min_l < 0 < max_l``."""

    min_l: float = -2.0
    max_l: float = 3.5

    def __post_init__(self) -> None:
        if not (np.isfinite(self.min_l) and np.isfinite(self.max_l) and self.min_l < 0.0 < self.max_l):
            raise ValueError(f"log-odds clamp needs finite min < 0 < max, got [{self.min_l}, {self.max_l}]")


DEFAULT_CLAMP = LogOddsClamp()


@dataclass(frozen=True)
class Thresholds:
    """Probability thresholds: ``p < free_below`` is FREE, ``p > occupied_above`` OCCUPIED, else UNKNOWN."""

    free_below: float = 0.5
    occupied_above: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 < self.free_below <= self.occupied_above < 1.0:
            raise ValueError(
                f"thresholds need 0 < free_below <= occupied_above < 1, got {self.free_below}, "
                f"{self.occupied_above}"
            )


THESIS_THRESHOLDS = Thresholds(0.5, 0.5)


def log_odds_from_probability(p):
    """``ln(p / (1 - p))``; scalars or arrays, ``p`` in (0, 1)."""
    p = np.asarray(p, dtype=np.float64)
    return np.log(p / (1.0 - p))


def probability_from_log_odds(log_odds):
    """``1 / (1 + e^-l)``; scalars or arrays, returned as float32 arrays (or a float for scalars)."""
    result = 1.0 / (1.0 + np.exp(-np.asarray(log_odds, dtype=np.float32)))
    return float(result) if result.ndim == 0 else result


def classify(log_odds: np.ndarray, free_below: float = 0.5, occupied_above: float = 0.5) -> np.ndarray:
    """Any log-odds array -> a same-shaped uint8 array of ``CellState`` values (thresholds as probabilities).

    Compared in log-odds, so no exponential per cell; the defaults are the thesis' rule. One
    numba pass: a decision classifies the whole grid, and the NumPy form (a fill and two masked
    writes) took 0.65 ms of a mapped 500 × 500 valley grid (4.2 ms of a noisy one) against
    0.05 ms, and 23 µs of one of the companion's 17 × 17 windows (its speed checks, five a sim
    second) against 4 µs.
    """
    free_l, occupied_l = _log_odds_thresholds(free_below, occupied_above)
    log_odds = np.asarray(log_odds)
    if log_odds.dtype != np.float32:
        log_odds = log_odds.astype(np.float64, copy=False)
    # the thresholds in the array's own precision: NumPy compares a float32 array with a Python
    # float in float32, so the kernel does too
    flat = np.ascontiguousarray(log_odds).reshape(-1)
    kind = flat.dtype.type
    return _classify_flat(flat, kind(free_l), kind(occupied_l)).reshape(log_odds.shape)


@functools.lru_cache(maxsize=16)
def _log_odds_thresholds(free_below: float, occupied_above: float) -> tuple[float, float]:
    thresholds = Thresholds(free_below, occupied_above)
    return (float(log_odds_from_probability(thresholds.free_below)),
            float(log_odds_from_probability(thresholds.occupied_above)))


@numba.njit(cache=True, nogil=True)
def _classify_flat(log_odds, free_l, occupied_l):
    states = np.empty(log_odds.size, dtype=np.uint8)
    for i in range(log_odds.size):
        value = log_odds[i]  # NaN compares false both ways: UNKNOWN, as in the NumPy form
        states[i] = _FREE if value < free_l else (_OCCUPIED if value > occupied_l else _UNKNOWN)
    return states


class OccupancyGrid:
    """Float32 log-odds over a ``GridSpec``, every cell starting at the prior 0.5 (log-odds 0).

    Mutable on purpose: the sensor update adds into ``log_odds`` in place, a window at a time.
    """

    def __init__(self, spec: GridSpec, log_odds: np.ndarray | None = None) -> None:
        if spec.rows <= 0 or spec.cols <= 0 or not spec.resolution_m > 0.0:
            raise ValueError(f"grid spec needs positive rows, cols and resolution, got {spec}")
        self.spec = spec
        if log_odds is None:
            self.log_odds = np.zeros(spec.shape, dtype=np.float32)
        else:
            if log_odds.shape != spec.shape:
                raise ValueError(f"log-odds shape {log_odds.shape} does not match {spec.rows}×{spec.cols}")
            self.log_odds = np.ascontiguousarray(log_odds, dtype=np.float32)

    def probability(self) -> np.ndarray:
        """Occupancy probability per cell, float32 (rows, cols)."""
        return probability_from_log_odds(self.log_odds)

    def classify(self, free_below: float = 0.5, occupied_above: float = 0.5) -> np.ndarray:
        """uint8 (rows, cols) of ``CellState``; the defaults are the thesis' rule (2.4.9.1)."""
        return classify(self.log_odds, free_below, occupied_above)

    def cell_of(self, x_m, y_m) -> tuple[np.ndarray, np.ndarray]:
        """World xy [m] -> (row, col) int arrays of the cells containing them (``GridSpec.cell_of_xy``)."""
        return self.spec.cell_of_xy(x_m, y_m)

    def xy_of(self, row, col) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) -> world xy [m] of the cell centres (``GridSpec.xy_of_cell``)."""
        return self.spec.xy_of_cell(row, col)

    def contains(self, row, col) -> np.ndarray:
        """Boolean mask: which (row, col) lie inside the grid."""
        return self.spec.contains(row, col)

    def copy(self) -> OccupancyGrid:
        return OccupancyGrid(self.spec, self.log_odds.copy())
