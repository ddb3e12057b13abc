"""Cost maps for safe paths: the thesis' smoothed-probability costs and our obstacle-inflation costs.

A cost map is a float64 ``(rows, cols)`` array of per-cell cost factors (dimensionless, ≥ 1 where
finite); ``np.inf`` marks a forbidden cell. Moving between neighbouring cells costs the step length
in metres times the mean factor of the two cells (``maps.search``), so a map of ones gives plain
path length in metres.

Two models:

- **Thesis** (sections 2.4.6, 4.1.2, 4.1.3): the occupancy probability is smoothed with the 1-2-1
  kernel of eq. 2.4 (eq. 2.5/2.6 at the borders) over rows and columns, ``convolve`` times, and the
  cell cost is ``1 + sensitivity × p``. As written nothing is forbidden: with sensitivity 1 a path
  cuts through the edge of an obstacle (Figure 4.2), with 100 it goes around (4.3), and smoothing
  pushes it away from walls (4.4). Kept to compare against, by default with known occupied cells
  forbidden (``forbid_occupied``).
- **Inflation** (our default): the distance from each cell to the nearest occupied cell
  (``cv2.distanceTransform``) forbids every cell closer than the safety radius (vehicle + margin)
  and adds a cost that decays exponentially beyond it, so paths keep clear of walls by a distance
  in metres rather than by an iteration count whose reach depends on cell size. Unknown cells are
  traversable at a settable factor or forbidden.

The rejected alternative, treating every non-free cell as a wall and planning on a binary grid,
gives paths that graze obstacles and cannot trade a short risky route for a longer safe one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numba
import numpy as np

from maps.grid import CellState, GridSpec

_OCCUPIED = np.uint8(CellState.OCCUPIED)
_UNKNOWN = np.uint8(CellState.UNKNOWN)


@dataclass(frozen=True)
class InflationParams:
    """Our default cost model.

    ``safety_radius_m``: cells whose centre is closer than this to an occupied cell's centre are
    forbidden (vehicle radius + margin). ``falloff_gain`` and ``falloff_m``: beyond the radius a cell
    costs ``1 + falloff_gain · exp(-(d - safety_radius_m) / falloff_m)``. ``unknown_cost``: the
    factor of an unknown cell, or ``None`` to forbid unknown cells.
    """

    safety_radius_m: float = 2.0
    falloff_gain: float = 4.0
    falloff_m: float = 3.0
    unknown_cost: float | None = 1.5

    def __post_init__(self) -> None:
        for name, value, ok in (("safety_radius_m", self.safety_radius_m, self.safety_radius_m >= 0),
                                ("falloff_gain", self.falloff_gain, self.falloff_gain >= 0),
                                ("falloff_m", self.falloff_m, self.falloff_m > 0)):
            if not ok:
                raise ValueError(f"InflationParams: {name} = {value!r} is out of range")
        if self.unknown_cost is not None and self.unknown_cost < 1.0:
            raise ValueError(f"unknown_cost must be >= 1 (a cost factor), got {self.unknown_cost}")


@dataclass(frozen=True)
class ThesisCostParams:
    """The thesis' model: ``sensitivity`` scales p (4.1.2), ``convolve`` counts smoothing passes (4.1.3).

    ``forbid_occupied``: our safety net on top of the thesis — known occupied cells are forbidden,
    since soft costs alone let a path cross a wall whenever the detour costs more (with sensitivity
    100 and a 2-cell wall, a detour of about 120 m). Off, the model is the thesis' as written.
    """

    sensitivity: float = 100.0
    convolve: int = 3
    forbid_occupied: bool = True

    def __post_init__(self) -> None:
        if not self.sensitivity >= 0:
            raise ValueError(f"ThesisCostParams: sensitivity must be >= 0, got {self.sensitivity!r}")
        if not (isinstance(self.convolve, int | np.integer) and self.convolve >= 0):
            raise ValueError(f"ThesisCostParams: convolve must be an int >= 0, got {self.convolve!r}")


def smooth_probability(probability: np.ndarray, passes: int) -> np.ndarray:
    """Apply eq. 2.4–2.6 along rows, then columns, ``passes`` times; float64 ``(rows, cols)`` out.

    Interior cells get ¼·left + ½·self + ¼·right; the first and last cell of each line get
    ⅔·self + ⅓·neighbour, as the thesis writes it. Lines shorter than two cells are left as they are.
    """
    smoothed = np.array(probability, dtype=np.float64, copy=True)
    for _ in range(passes):
        for axis in (1, 0):
            smoothed = _smooth_along(smoothed, axis)
    return smoothed


def _smooth_along(values: np.ndarray, axis: int) -> np.ndarray:
    line = np.moveaxis(values, axis, -1)
    if line.shape[-1] < 2:
        return values
    out = np.empty_like(line)
    out[..., 1:-1] = 0.25 * line[..., :-2] + 0.5 * line[..., 1:-1] + 0.25 * line[..., 2:]
    out[..., 0] = (2.0 / 3.0) * line[..., 0] + (1.0 / 3.0) * line[..., 1]
    out[..., -1] = (1.0 / 3.0) * line[..., -2] + (2.0 / 3.0) * line[..., -1]
    return np.moveaxis(out, -1, axis)


def thesis_cost(
    probability: np.ndarray, params: ThesisCostParams, states: np.ndarray | None = None
) -> np.ndarray:
    """Cost factors ``1 + sensitivity · smoothed p`` (float64), thesis 4.1.

    With ``params.forbid_occupied`` and ``states`` given, OCCUPIED cells are forbidden (``inf``).
    """
    smoothed = smooth_probability(probability, params.convolve)
    cost = 1.0 + params.sensitivity * np.clip(smoothed, 0.0, 1.0)
    if params.forbid_occupied and states is not None:
        cost[states == CellState.OCCUPIED] = np.inf
    return cost


def obstacle_distance_m(states: np.ndarray, spec: GridSpec) -> np.ndarray:
    """Euclidean distance [m] from each cell centre to the nearest occupied cell centre (float32).

    With no occupied cell at all, every distance is ``inf``.
    """
    not_occupied = states != CellState.OCCUPIED
    if not_occupied.all():
        return np.full(states.shape, np.inf, dtype=np.float32)
    # the mask's bytes as the 8-bit image (1 = not occupied) and the metres in place: no whole-grid
    # temporaries beside the transform, which a decision runs on the whole grid
    distance = cv2.distanceTransform(not_occupied.view(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    distance *= np.float32(spec.resolution_m)
    return distance


def inflation_cost(states: np.ndarray, spec: GridSpec, params: InflationParams) -> np.ndarray:
    """Cost factors from obstacle distance (float64; ``inf`` = forbidden), our default model."""
    distance_m = np.ascontiguousarray(obstacle_distance_m(states, spec))
    unknown_cost = math.nan if params.unknown_cost is None else float(params.unknown_cost)
    return _inflate(distance_m, np.ascontiguousarray(states), float(params.safety_radius_m),
                    float(params.falloff_gain), float(params.falloff_m), unknown_cost)


@numba.njit(cache=True, nogil=True)
def _inflate(distance_m, states, safety_m, gain, falloff_m, unknown_cost):
    """``inflation_cost`` cell by cell in one pass (``unknown_cost`` NaN: unknown cells forbidden);
    the NumPy expression of it made seven whole-grid temporaries, 6 ms a 500 × 500 grid."""
    rows, cols = states.shape
    cost = np.empty((rows, cols), dtype=np.float64)
    exactly_one = 40.0 + math.log1p(gain)  # beyond this decay 1 + gain·e^-decay rounds to 1.0: no exp
    for r in range(rows):
        for c in range(cols):
            d = float(distance_m[r, c])
            state = states[r, c]
            if d < safety_m or state == _OCCUPIED:
                cost[r, c] = math.inf
                continue
            decay = (d - safety_m) / falloff_m
            value = 1.0 if decay > exactly_one else 1.0 + gain * math.exp(-decay)
            if state == _UNKNOWN:
                value = math.inf if math.isnan(unknown_cost) else max(value, unknown_cost)
            cost[r, c] = value
    return cost


def release_start(
    cost: np.ndarray, states: np.ndarray, start_rc: tuple[int, int], escape_cost: float,
    reach_cells: float,
) -> np.ndarray:
    """A copy of ``cost`` in which a vehicle standing in a forbidden margin can leave it.

    A new wall seen close by can put the vehicle inside the safety radius. The connected patch of
    forbidden but not occupied cells around it then gets the finite ``escape_cost`` factor, so the
    search finds the shortest way out; every other forbidden cell stays forbidden. Two limits keep
    the patch a way *out*:

    - the cells that touch an occupied cell (its 8 neighbours) stay forbidden, but for the
      vehicle's own: a route may start beside a wall, never run along it (a lane 2.5 m from a hill
      top, released, was flown on into the hill);
    - only cells within ``reach_cells`` of the vehicle are released (``escape_reach_cells``: the
      safety radius and a cell; no default, since an unlimited release is the hole): the way out
      of a margin is never longer than the margin is deep, and a route judged on the whole
      released margin ran 3–5 m along a mountain's wall for 60 m, into it (valley, 4 agents).

    Where no such patch borders a cell outside the margins, the limits are dropped one by one
    (first the touching cells, then the reach), so a vehicle boxed in may still leave.
    """
    row, col = start_rc
    if np.isfinite(cost[row, col]) or states[row, col] == CellState.OCCUPIED:
        return cost
    occupied = (states == CellState.OCCUPIED).astype(np.uint8)
    touching = cv2.dilate(occupied, np.ones((3, 3), np.uint8)).astype(bool)
    margin = (~np.isfinite(cost)) & (states != CellState.OCCUPIED)
    start = _cell_mask(cost.shape, start_rc)
    rows, cols = np.ogrid[:cost.shape[0], :cost.shape[1]]
    near = (rows - row) ** 2 + (cols - col) ** 2 <= reach_cells**2
    candidates = (margin & ~touching & near | start, margin & near, margin & ~touching | start, margin)
    for mask in candidates:
        patch = _patch_of(mask, start_rc)
        if _leads_out(cost, patch):
            break
    released = cost.copy()
    released[patch] = escape_cost
    return released


def escape_reach_cells(params: InflationParams, resolution_m: float) -> float:
    """How far from the vehicle ``release_start`` releases a margin [cells]: its depth and a cell."""
    return params.safety_radius_m / resolution_m + 1.0


def _cell_mask(shape: tuple[int, int], cell_rc: tuple[int, int]) -> np.ndarray:
    mask = np.zeros(shape, dtype=bool)
    mask[cell_rc] = True
    return mask


def _patch_of(mask: np.ndarray, cell_rc: tuple[int, int]) -> np.ndarray:
    """The 8-connected component of ``mask`` holding ``cell_rc`` (bool ``(rows, cols)``)."""
    _, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    return labels == labels[cell_rc]


def _leads_out(cost: np.ndarray, patch: np.ndarray) -> bool:
    """Some cell beside ``patch`` is outside every margin: a route can leave through the patch."""
    around = cv2.dilate(patch.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~patch
    return bool(np.isfinite(cost[around]).any())
