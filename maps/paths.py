"""From a cell path to a few waypoints in world metres that stay collision-free and safe.

A search path has one cell per step; an autopilot wants a handful of waypoints. The path is
shortened greedily (string pulling): from each kept cell, the farthest later cell is kept for which
the straight segment (a) crosses no blocked cell — a supercover walk of the segment between cell
centres, which visits every cell the segment touches and both cells at an exact corner, so no
segment clips the corner of a wall — and (b) costs no more than ``1 + tolerance`` times the path
it replaces, so shortcuts do not throw away the clearance the cost map bought (without (b), string
pulling turns a path that keeps away from walls into one that grazes them).

The rejected alternative, Bresenham lines, visits one cell per column and misses cells the segment
clips, so a simplified path could cut a wall's corner.
"""

from __future__ import annotations

import itertools
import math

import numba
import numpy as np

from maps.grid import CellState, GridSpec

_NO_COST = np.zeros((0, 0))  # ``_segment`` without cost factors: a clearance check only


@numba.njit(cache=True, nogil=True)
def _segment(blocked, cost, r0, c0, r1, c1):
    """Walk the segment's supercover: ``(clear, mean cost factor)`` over the cells after the first.

    ``cost`` may be an empty ``(0, 0)`` array when only ``clear`` is wanted (the mean is then 0).
    """
    with_cost = cost.size > 0
    nr = abs(r1 - r0)
    nc = abs(c1 - c0)
    sr = 1 if r1 > r0 else -1
    sc = 1 if c1 > c0 else -1
    r = r0
    c = c0
    ir = 0
    ic = 0
    total = 0.0
    count = 0
    while ir < nr or ic < nc:
        decision = (1 + 2 * ic) * nr - (1 + 2 * ir) * nc
        if decision == 0:
            if blocked[r + sr, c] or blocked[r, c + sc]:
                return False, 0.0
            if with_cost:
                total += 0.5 * (cost[r + sr, c] + cost[r, c + sc])
            count += 1
            r += sr
            c += sc
            ir += 1
            ic += 1
        elif decision < 0:
            c += sc
            ic += 1
        else:
            r += sr
            ir += 1
        if blocked[r, c]:
            return False, 0.0
        if with_cost:
            total += cost[r, c]
        count += 1
    if count == 0:
        return True, 0.0
    return True, total / count


@numba.njit(cache=True, nogil=True)
def _simplify(path, blocked, cost, resolution_m, tolerance):
    n = path.shape[0]
    cumulative = np.zeros(n)
    for i in range(1, n):
        a = cost[path[i - 1, 0], path[i - 1, 1]]
        b = cost[path[i, 0], path[i, 1]]
        diagonal = path[i, 0] != path[i - 1, 0] and path[i, 1] != path[i - 1, 1]
        step_m = resolution_m * (math.sqrt(2.0) if diagonal else 1.0)
        cumulative[i] = cumulative[i - 1] + step_m * 0.5 * (a + b)
    keep = np.zeros(n, dtype=np.bool_)
    keep[0] = True
    keep[n - 1] = True
    anchor = 0
    while anchor < n - 1:
        best = anchor + 1
        for j in range(anchor + 2, n):
            clear, mean_factor = _segment(
                blocked, cost, path[anchor, 0], path[anchor, 1], path[j, 0], path[j, 1]
            )
            if not clear:
                break
            length_m = resolution_m * math.hypot(path[j, 0] - path[anchor, 0], path[j, 1] - path[anchor, 1])
            start_factor = cost[path[anchor, 0], path[anchor, 1]]
            line_cost = length_m * 0.5 * (start_factor + mean_factor)
            if line_cost > (cumulative[j] - cumulative[anchor]) * (1.0 + tolerance) + 1e-9:
                break
            best = j
        keep[best] = True
        anchor = best
    return path[keep]


def blocked_cells(cost: np.ndarray, states: np.ndarray) -> np.ndarray:
    """Cells a segment may not cross: forbidden in the cost map or occupied (bool ``(rows, cols)``)."""
    return ~np.isfinite(cost) | (states == CellState.OCCUPIED)


def line_of_sight(blocked: np.ndarray, a_rc: tuple[int, int], b_rc: tuple[int, int]) -> bool:
    """True when the centre-to-centre segment ``a_rc`` → ``b_rc`` touches no blocked cell past ``a_rc``."""
    clear, _ = _segment(np.ascontiguousarray(blocked), _NO_COST, a_rc[0], a_rc[1], b_rc[0], b_rc[1])
    return bool(clear)


def simplify_path(
    path_rc: np.ndarray, cost: np.ndarray, states: np.ndarray, spec: GridSpec, tolerance: float = 0.05
) -> np.ndarray:
    """Keep the cells of ``path_rc`` (``(n, 2)`` int) that string pulling needs; first and last always kept.

    ``cost`` is the map the path was planned on (forbidden cells block shortcuts, factors bound
    their cost); ``tolerance`` is the extra cost share a shortcut may add.
    """
    path_rc = np.ascontiguousarray(path_rc, dtype=np.int64)
    if len(path_rc) <= 2:
        return path_rc.copy()
    # every segment between two path cells stays in the path's bounding box (a supercover walk is
    # monotone), so the blocked cells and factors are needed there only: a lane step's box is a
    # few hundred cells, where the whole grid's two arrays cost 2 ms of a valley decision
    low = path_rc.min(axis=0)
    high = path_rc.max(axis=0) + 1
    box = (slice(low[0], high[0]), slice(low[1], high[1]))
    window = cost[box]
    blocked = blocked_cells(window, states[box])
    factors = np.where(np.isfinite(window), window, 1.0).astype(np.float64)
    return _simplify(path_rc - low, blocked, factors, float(spec.resolution_m), float(tolerance)) + low


def cell_centres_xy_m(cells_rc: np.ndarray, spec: GridSpec) -> np.ndarray:
    """World-frame centres ``(n, 2)`` float64 ``(x east, y south)`` [m] of ``(row, col)`` cells."""
    cells_rc = np.asarray(cells_rc).reshape(-1, 2)
    return np.stack(spec.xy_of_cell(cells_rc[:, 0], cells_rc[:, 1]), axis=1)


class OutsideGridError(ValueError):
    """A world position that falls outside the grid."""


def cell_of_xy(xy_m: tuple[float, float], spec: GridSpec) -> tuple[int, int]:
    """The ``(row, col)`` cell containing world point ``(x, y)`` [m]; ``OutsideGridError`` if none does."""
    x_m, y_m = float(xy_m[0]), float(xy_m[1])
    if not (math.isfinite(x_m) and math.isfinite(y_m)):
        raise OutsideGridError(f"point {xy_m} m is not a finite position")
    # scalar arithmetic, not GridSpec.cell_of_xy's arrays: the companion converts every waypoint
    # of its route this way at each check (the same floor of the same quotient)
    ox, oy = spec.origin_xy_m
    row, col = math.floor((y_m - oy) / spec.resolution_m), math.floor((x_m - ox) / spec.resolution_m)
    if not (0 <= row < spec.rows and 0 <= col < spec.cols):
        raise OutsideGridError(
            f"point {xy_m} m is outside the {spec.rows} × {spec.cols} grid at {spec.origin_xy_m}"
        )
    return row, col


def polyline_clear(blocked: np.ndarray, spec: GridSpec, points_xy_m) -> bool:
    """True when no leg between consecutive world points ``(x, y)`` [m] crosses a blocked cell.

    The companion checks its remaining route with this when the map changes: a leg planned
    through unknown cells may meet a wall that was not known then. A point off the grid raises
    ``OutsideGridError``.
    """
    cells = [cell_of_xy(tuple(point), spec) for point in points_xy_m]
    return all(line_of_sight(blocked, a, b) for a, b in itertools.pairwise(cells))
