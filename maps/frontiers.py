"""Frontiers: free cells next to unknown ones, grouped into pieces a UAV can go and look at.

Frontier cells (thesis 2.4.9.1, Yamauchi 1998) are FREE cells with an UNKNOWN 8-neighbour. They are
grouped into regions by 8-connected components (``cv2.connectedComponentsWithStats``), and a long
region is cut into pieces about ``piece_width_m`` wide (square bins over the grid), so that several
UAVs can share one long frontier instead of starving behind the first one that claims it. Each
piece gets a goal — its reachable cell nearest its centroid, reachable meaning a finite cost in the
vehicle's Dijkstra field — the path cost to that goal, and an expected information gain (thesis
2.4.8): the weighted count of unknown cells a sweep from the goal would see, by casting rays to the
sensor range that stop at occupied cells (or, cheaper, every cell of the disk).

The thesis treats every frontier cell as a candidate waypoint and runs A* to each; grouping and one
Dijkstra (``maps.search.cost_to_all``) replace that. The rejected alternative, one goal per whole
region at its centroid, sends every UAV to the same place and often to a cell that is not free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numba
import numpy as np

from maps.grid import CellState, GridSpec
from maps.search import CostField

_EIGHT_NEIGHBOURS = np.ones((3, 3), dtype=np.uint8)


@dataclass(frozen=True)
class Frontier:
    """One frontier piece: ``size_cells`` frontier cells of region ``region`` around ``centroid_rc``.

    ``goal_rc`` is where to fly (a reachable frontier cell), ``goal_xy_m`` its world centre,
    ``path_cost_m`` the Dijkstra cost to it, ``distance_m`` the straight distance from the vehicle,
    ``gain_cells`` the expected number of unknown cells seen there and ``unclaimed_gain_cells`` the
    same count weighted by what teammates' claims leave of each cell (see ``expected_gain``).
    """

    region: int
    size_cells: int
    centroid_rc: tuple[float, float]
    goal_rc: tuple[int, int]
    goal_xy_m: tuple[float, float]
    path_cost_m: float
    distance_m: float
    gain_cells: float
    unclaimed_gain_cells: float


class FrontierPiece(NamedTuple):
    """A piece of a frontier region before gains are counted: ``size_cells`` cells around ``centroid_rc``."""

    region: int
    size_cells: int
    centroid_rc: tuple[float, float]
    goal_rc: tuple[int, int]


def frontier_mask(states: np.ndarray) -> np.ndarray:
    """Bool ``(rows, cols)``: FREE cells with at least one UNKNOWN 8-neighbour."""
    unknown = (states == CellState.UNKNOWN).astype(np.uint8)
    near_unknown = cv2.dilate(unknown, _EIGHT_NEIGHBOURS) > 0
    return near_unknown & (states == CellState.FREE)


@numba.njit(cache=True, nogil=True)
def _ray_gain(occupied, unknown, weight, goals, radius_cells, rays, distinct):
    rows, cols = occupied.shape
    stamp = np.full((rows, cols), -1, dtype=np.int64)
    gains = np.zeros(goals.shape[0])
    weighted = np.zeros(goals.shape[0])
    for g in range(goals.shape[0]):
        key = 0 if distinct else g  # one stamp for all goals: a cell counts for the first that sees it
        r0 = goals[g, 0] + 0.5
        c0 = goals[g, 1] + 0.5
        for k in range(rays):
            angle = 2.0 * math.pi * k / rays
            dr = math.sin(angle) * 0.5
            dc = math.cos(angle) * 0.5
            for s in range(1, int(2.0 * radius_cells) + 1):
                r = math.floor(r0 + s * dr)
                c = math.floor(c0 + s * dc)
                if r < 0 or r >= rows or c < 0 or c >= cols or occupied[r, c]:
                    break
                if stamp[r, c] != key and unknown[r, c]:
                    stamp[r, c] = key
                    gains[g] += 1.0
                    weighted[g] += weight[r, c]
    return gains, weighted


@numba.njit(cache=True, nogil=True)
def _disk_gain(unknown, weight, goals, radius_cells, distinct):
    rows, cols = weight.shape
    reach = int(radius_cells)
    counted = np.zeros((rows, cols), dtype=np.bool_)
    gains = np.zeros(goals.shape[0])
    weighted = np.zeros(goals.shape[0])
    for g in range(goals.shape[0]):
        for r in range(max(0, goals[g, 0] - reach), min(rows, goals[g, 0] + reach + 1)):
            for c in range(max(0, goals[g, 1] - reach), min(cols, goals[g, 1] + reach + 1)):
                inside = (r - goals[g, 0]) ** 2 + (c - goals[g, 1]) ** 2 <= radius_cells * radius_cells
                if inside and unknown[r, c] and not counted[r, c]:
                    counted[r, c] = distinct  # a cell counts for the first goal that sees it
                    gains[g] += 1.0
                    weighted[g] += weight[r, c]
    return gains, weighted


def expected_gain(
    states: np.ndarray,
    goals_rc: np.ndarray,
    spec: GridSpec,
    sensor_range_m: float,
    weight: np.ndarray | None = None,
    line_of_sight: bool = True,
    distinct: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Expected information gain of a sweep at each goal: ``(unknown cells seen, weighted sum)``.

    Both float64 ``(n,)``. ``weight`` (float ``(rows, cols)``, default all ones) says what each
    unknown cell is worth to this agent. With ``line_of_sight`` a cell counts only if a ray from the
    goal reaches it before an occupied cell; without, the whole disk of ``sensor_range_m`` counts.
    With ``distinct`` a cell counts only for the first goal that sees it, so the gains add up to
    the unknown cells the goals see together.
    """
    goals = np.asarray(goals_rc, dtype=np.int64).reshape(-1, 2)
    radius_cells = sensor_range_m / spec.resolution_m
    if len(goals) == 0:
        return np.zeros(0), np.zeros(0)
    # Only cells within the radius of a goal count: the kernels run on that window of the grid, so
    # the gain of a few goals (a lane decision asks for one to sixteen) costs no whole-grid arrays.
    reach = math.ceil(radius_cells) + 1
    r0, c0 = np.maximum(goals.min(axis=0) - reach, 0)
    r1, c1 = np.minimum(goals.max(axis=0) + reach + 1, states.shape)
    states = states[r0:r1, c0:c1]
    goals = np.ascontiguousarray(goals - (r0, c0))
    unknown = np.ascontiguousarray(states == CellState.UNKNOWN)
    weight = np.ones(states.shape) if weight is None else np.ascontiguousarray(weight[r0:r1, c0:c1],
                                                                               dtype=np.float64)
    if not line_of_sight:
        return _disk_gain(unknown, weight, goals, radius_cells, distinct)
    rays = max(16, math.ceil(2.0 * math.pi * radius_cells))
    occupied = np.ascontiguousarray(states == CellState.OCCUPIED)
    return _ray_gain(occupied, unknown, weight, goals, radius_cells, rays, distinct)


def _bin_cells(piece_width_m: float, spec: GridSpec) -> int:
    return max(1, round(piece_width_m / spec.resolution_m))


def reach_window(field: CostField, spec: GridSpec, max_cost_m: float,
                 piece_width_m: float) -> tuple[slice, slice] | None:
    """The rows and columns of the whole piece bins that hold every cell within ``max_cost_m`` of the
    field's start (None when no cell is): a piece whose goal is that near lies wholly inside."""
    rows, cols = np.nonzero(field.cost_m <= max_cost_m)
    if len(rows) == 0:
        return None
    size = _bin_cells(piece_width_m, spec)
    return (slice(int(rows.min()) // size * size, min((int(rows.max()) // size + 1) * size, spec.rows)),
            slice(int(cols.min()) // size * size, min((int(cols.max()) // size + 1) * size, spec.cols)))


def frontier_pieces(
    states: np.ndarray,
    spec: GridSpec,
    field: CostField,
    piece_width_m: float | None,
    window: tuple[slice, slice] | None = None,
) -> list[FrontierPiece]:
    """Group frontier cells into pieces and pick each piece's goal (its reachable cell nearest the centroid).

    One ``FrontierPiece`` per piece that has a reachable cell, in piece order. ``piece_width_m``
    [m] is the side of the square bins regions are cut by; ``None`` keeps regions whole.
    ``window`` (rows, cols of whole bins, ``reach_window``): only the pieces in it, each exactly as
    the whole grid has it — regions are still the whole grid's components, and a piece lies in one
    bin — for the cost of the cells in it (a local search asks for a few pieces of a long frontier).
    """
    mask = frontier_mask(states)
    count, labels, _, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if count <= 1:
        return []
    if window is None:
        rows_idx, cols_idx = np.nonzero(mask)
    else:
        rows_idx, cols_idx = np.nonzero(mask[window])
        rows_idx, cols_idx = rows_idx + window[0].start, cols_idx + window[1].start
    region = labels[rows_idx, cols_idx].astype(np.int64)
    if piece_width_m is None:
        key = region
    else:
        bin_cells = _bin_cells(piece_width_m, spec)
        bins_per_row = spec.cols // bin_cells + 1
        bin_index = (rows_idx // bin_cells) * bins_per_row + cols_idx // bin_cells
        key = region * (bins_per_row * (spec.rows // bin_cells + 1)) + bin_index
    _, piece, sizes = np.unique(key, return_inverse=True, return_counts=True)
    centroid_r = np.bincount(piece, weights=rows_idx) / sizes
    centroid_c = np.bincount(piece, weights=cols_idx) / sizes
    to_centroid = np.hypot(rows_idx - centroid_r[piece], cols_idx - centroid_c[piece])
    to_centroid[~np.isfinite(field.cost_m[rows_idx, cols_idx])] = np.inf
    order = np.lexsort((to_centroid, piece))
    first = np.ones(len(order), dtype=bool)
    first[1:] = piece[order][1:] != piece[order][:-1]
    pieces = []
    for cell in order[first]:
        if not np.isfinite(to_centroid[cell]):
            continue
        p = piece[cell]
        pieces.append(
            FrontierPiece(
                int(region[cell]),
                int(sizes[p]),
                (float(centroid_r[p]), float(centroid_c[p])),
                (int(rows_idx[cell]), int(cols_idx[cell])),
            )
        )
    return pieces


def detect_frontiers(
    states: np.ndarray,
    spec: GridSpec,
    field: CostField,
    sensor_range_m: float,
    piece_width_m: float | None = None,
    weight: np.ndarray | None = None,
    line_of_sight: bool = True,
    max_cost_m: float = math.inf,
    window: tuple[slice, slice] | None = None,
) -> list[Frontier]:
    """Every reachable frontier piece with its goal, cost, distance and expected gain.

    ``field`` is the Dijkstra field from the vehicle (``maps.search.cost_to_all``); its start is the
    vehicle's cell. ``weight`` (from ``maps.allocation.gain_weight``) discounts cells teammates will
    see; it sets ``unclaimed_gain_cells`` while ``gain_cells`` counts every unknown cell seen.
    Pieces whose goal costs more than ``max_cost_m`` to reach are left out before their gains are
    counted (the ray casts are most of the cost), and with ``piece_width_m`` the pieces are made
    only within the bins such a goal can lie in (``window``: ``reach_window``, found when not given).
    """
    if window is None and math.isfinite(max_cost_m) and piece_width_m is not None:
        window = reach_window(field, spec, max_cost_m, piece_width_m)
        if window is None:
            return []
    pieces = [piece for piece in frontier_pieces(states, spec, field, piece_width_m, window)
              if field.cost_m[piece.goal_rc] <= max_cost_m]
    if not pieces:
        return []
    goals = np.array([piece.goal_rc for piece in pieces], dtype=np.int64)
    gains, unclaimed = expected_gain(states, goals, spec, sensor_range_m, weight, line_of_sight)
    start_r, start_c = field.start_rc
    frontiers = []
    for piece, gain, unclaimed_gain in zip(pieces, gains, unclaimed, strict=True):
        goal = piece.goal_rc
        frontiers.append(
            Frontier(
                region=piece.region,
                size_cells=piece.size_cells,
                centroid_rc=piece.centroid_rc,
                goal_rc=goal,
                goal_xy_m=tuple(float(v) for v in spec.xy_of_cell(*goal)),
                path_cost_m=float(field.cost_m[goal]),
                distance_m=math.hypot(goal[0] - start_r, goal[1] - start_c) * spec.resolution_m,
                gain_cells=float(gain),
                unclaimed_gain_cells=float(unclaimed_gain),
            )
        )
    return frontiers
