"""Shortest paths on a cost map: A* between two cells and one Dijkstra from the vehicle to every cell.

8-connected moves; a step between neighbouring cells costs its length in metres (resolution, or
resolution·√2 diagonally) times the mean cost factor of the two cells (``maps.costs``), so costs
are symmetric and a map of ones gives path length in metres. A diagonal step is allowed only when
both cells it passes between are traversable, so no path squeezes between two touching walls.
The start cell is always entered, even when forbidden (callers release it, ``costs.release_start``).

A* uses the octile distance times the smallest cost factor on the map, which never overestimates
(each step costs at least its length times that factor), so its paths are optimal.

Both are numba kernels over an indexed binary min-heap on arrays (a position table gives
decrease-key, so the heap holds at most one entry per cell and needs no lazy deletion; the lazy
variant's 8-entries-per-cell arrays cost more to allocate than the search). Measured on a 400 × 400
grid (docs/planning.md) this meets the targets on a shared 2-core machine; scikit-image's
``graph.MCP_Geometric`` was the rejected alternative: it is not a project dependency, has no
early exit for a single goal, and its per-call set-up was slower than the numba kernel here.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from maps.grid import GridSpec

_DR = np.array([-1, 1, 0, 0, -1, -1, 1, 1], dtype=np.int64)
_DC = np.array([0, 0, -1, 1, -1, 1, -1, 1], dtype=np.int64)
# The heuristic is scaled by 1 + 1e-7: among the many cells of equal f on open ground, the one
# nearer the goal is taken first, so A* runs down one optimal path instead of widening over all of
# them; a path found so is at most 1e-7 (relative) dearer than the optimum.
_TIE_BREAK = 1.0 + 1e-7


class NoPathError(Exception):
    """No traversable path joins ``start_rc`` to ``goal_rc`` on the cost map given."""

    def __init__(self, start_rc: tuple[int, int], goal_rc: tuple[int, int], reason: str) -> None:
        super().__init__(f"no path from {start_rc} to {goal_rc}: {reason}")
        self.start_rc = start_rc
        self.goal_rc = goal_rc
        self.reason = reason


class CostField:
    """Dijkstra's result: ``cost_m[r, c]`` the least path cost from ``start_rc`` (``inf`` if not reached).

    ``parent[r, c]`` is the flat index of the previous cell on that path (-1 at the start; only
    settled cells' entries are final). Arrays are ``(rows, cols)``, float64 and int64. The search
    settles cells up to ``max_cost_m`` of path cost; beyond it ``inf`` means "not searched", not
    "unreachable", and :meth:`reach` carries the same search on to a higher bound. A decision
    asks for as much of the grid as its candidates need (the next lane step is near, a help trip
    may cross the area) without searching any cell twice: the rejected alternative, a fixed local
    bound and a whole-grid search when that could not tell, settled half of a 500 × 500 grid for
    most valley decisions and searched twice for a fifth of them.
    """

    def __init__(self, cost: np.ndarray, spec: GridSpec, start_rc: tuple[int, int],
                 max_cost_m: float = math.inf) -> None:
        cost, _ = _prepare(cost)
        _check_inside(cost.shape, start_rc, start_rc, start_rc)
        n = cost.size
        self.start_rc = start_rc
        self.cost_m = np.full(cost.shape, np.inf)
        self.parent = np.full(cost.shape, -1, dtype=np.int64)
        self.max_cost_m = -math.inf
        self._cost = cost
        self._resolution_m = float(spec.resolution_m)
        self._dist = np.full(n, np.inf)  # tentative costs; ``cost_m`` holds the settled ones
        self._closed = np.zeros(n, dtype=np.bool_)
        self._keys = np.empty(n, dtype=np.float64)
        self._items = np.empty(n, dtype=np.int32)  # int32 halves the heap's cache footprint
        self._pos = np.full(n, -1, dtype=np.int32)
        start = start_rc[0] * cost.shape[1] + start_rc[1]
        self._dist[start] = 0.0
        self._size = np.array([_heap_set(self._keys, self._items, self._pos, 0, 0.0, start)], dtype=np.int64)
        self.reach(max_cost_m)

    @property
    def bounded(self) -> bool:
        return math.isfinite(self.max_cost_m)

    def reach(self, max_cost_m: float) -> None:
        """Settle every cell whose path cost is at most ``max_cost_m`` (``inf``: the whole grid)."""
        if max_cost_m <= self.max_cost_m:
            return
        _expand(self._cost, self._resolution_m, float(max_cost_m), self._dist, self._closed, self._keys,
                self._items, self._pos, self._size, self.cost_m.ravel(), self.parent.ravel())
        self.max_cost_m = max_cost_m

    def reachable(self, cell_rc: tuple[int, int]) -> bool:
        return bool(np.isfinite(self.cost_m[cell_rc]))

    def path_to(self, goal_rc: tuple[int, int]) -> np.ndarray:
        """The cells from the start to ``goal_rc``, ``(n, 2)`` int64 rows of ``(row, col)``.

        Raises ``NoPathError`` when the goal is unreachable (or beyond the search's bound).
        """
        _check_inside(self.cost_m.shape, goal_rc, self.start_rc, goal_rc)
        if not self.reachable(goal_rc):
            raise NoPathError(self.start_rc, goal_rc, "goal not reachable from the start")
        cols = self.cost_m.shape[1]
        return _walk_back(self.parent.ravel(), goal_rc[0] * cols + goal_rc[1], cols)


@numba.njit(cache=True, nogil=True, inline="always")
def _swap(keys, items, pos, i, j):
    """Exchange heap slots ``i`` and ``j``, keeping the position table in step."""
    keys[i], keys[j] = keys[j], keys[i]
    items[i], items[j] = items[j], items[i]
    pos[items[i]] = i
    pos[items[j]] = j


@numba.njit(cache=True, nogil=True)
def _sift_up(keys, items, pos, i):
    while i > 0:
        up = (i - 1) >> 1
        if keys[up] <= keys[i]:
            break
        _swap(keys, items, pos, up, i)
        i = up


@numba.njit(cache=True, nogil=True)
def _heap_set(keys, items, pos, size, key, item):
    """Insert ``item`` with ``key`` or lower its key if it is queued; returns the new size."""
    i = pos[item]
    if i < 0:
        i = size
        size += 1
        items[i] = item
        pos[item] = i
    keys[i] = key
    _sift_up(keys, items, pos, i)
    return size


@numba.njit(cache=True, nogil=True)
def _heap_pop(keys, items, pos, size):
    """Remove the item with the least key; returns ``(item, new size)``."""
    item = items[0]
    pos[item] = -1
    size -= 1
    if size == 0:
        return item, size
    keys[0] = keys[size]
    items[0] = items[size]
    pos[items[0]] = 0
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        child = left
        if left + 1 < size and keys[left + 1] < keys[left]:
            child = left + 1
        if keys[i] <= keys[child]:
            break
        _swap(keys, items, pos, i, child)
        i = child
    return item, size


@numba.njit(cache=True, nogil=True, inline="always")
def _relax(cost, flat_cost, rows, cols, resolution_m, diagonal_m, cell, dist, closed, parent, keys, items,
           pos, size, goal_r, goal_c, heuristic_factor):
    """Offer ``cell``'s 8 neighbours a path through it; returns the heap's new size.

    ``goal_r`` < 0: Dijkstra (key = path cost), else A* towards (``goal_r``, ``goal_c``).
    ``flat_cost``, ``rows`` and ``cols`` are ``cost``'s, passed in by the caller: taken here, once
    per settled cell, they made a whole-grid Dijkstra 65 ms instead of 39.
    """
    r = cell // cols
    c = cell % cols
    here = flat_cost[cell]
    if not math.isfinite(here):
        here = 1.0
    for k in range(8):
        nr = r + _DR[k]
        nc = c + _DC[k]
        if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
            continue
        nxt = nr * cols + nc
        there = flat_cost[nxt]
        if closed[nxt] or not math.isfinite(there):
            continue
        if k < 4:
            step_m = resolution_m
        else:
            if not (math.isfinite(cost[r, nc]) and math.isfinite(cost[nr, c])):
                continue
            step_m = diagonal_m
        candidate = dist[cell] + step_m * 0.5 * (here + there)
        if candidate < dist[nxt]:
            dist[nxt] = candidate
            parent[nxt] = cell
            key = candidate
            if goal_r >= 0:
                dr = abs(nr - goal_r)
                dc = abs(nc - goal_c)
                key += heuristic_factor * (max(dr, dc) + (math.sqrt(2.0) - 1.0) * min(dr, dc))
            size = _heap_set(keys, items, pos, size, key, nxt)
    return size


@numba.njit(cache=True, nogil=True)
def _search(cost, start, goal, resolution_m, heuristic_factor, dist, parent):
    """A* from ``start`` to ``goal`` (flat indices) over ``cost``; fills ``dist``/``parent``.

    Returns True when the goal was reached.
    """
    n = cost.size
    rows, cols = cost.shape
    flat_cost = cost.ravel()
    closed = np.zeros(n, dtype=np.bool_)
    keys = np.empty(n, dtype=np.float64)
    items = np.empty(n, dtype=np.int32)
    pos = np.full(n, -1, dtype=np.int32)
    diagonal_m = resolution_m * math.sqrt(2.0)
    dist[start] = 0.0
    size = _heap_set(keys, items, pos, 0, 0.0, start)
    while size > 0:
        cell, size = _heap_pop(keys, items, pos, size)
        closed[cell] = True
        if cell == goal:
            return True
        size = _relax(cost, flat_cost, rows, cols, resolution_m, diagonal_m, cell, dist, closed, parent, keys,
                      items, pos, size, goal // cols, goal % cols, heuristic_factor)
    return False


@numba.njit(cache=True, nogil=True)
def _expand(cost, resolution_m, max_cost, dist, closed, keys, items, pos, size_box, settled, parent):
    """Dijkstra on from where it stopped (the heap in ``keys``/``items``/``pos``, its size in
    ``size_box[0]``), settling every cell of path cost up to ``max_cost`` into ``settled``."""
    diagonal_m = resolution_m * math.sqrt(2.0)
    rows, cols = cost.shape
    flat_cost = cost.ravel()
    size = size_box[0]
    while size > 0 and keys[0] <= max_cost:
        cell, size = _heap_pop(keys, items, pos, size)
        closed[cell] = True
        settled[cell] = dist[cell]
        size = _relax(cost, flat_cost, rows, cols, resolution_m, diagonal_m, cell, dist, closed, parent, keys,
                      items, pos, size, -1, -1, 0.0)
    size_box[0] = size


@numba.njit(cache=True, nogil=True)
def _walk_back(parent, goal, cols):
    length = 1
    cell = goal
    while parent[cell] >= 0:
        cell = parent[cell]
        length += 1
    path = np.empty((length, 2), dtype=np.int64)
    cell = goal
    for i in range(length - 1, -1, -1):
        path[i, 0] = cell // cols
        path[i, 1] = cell % cols
        cell = parent[cell]
    return path


def _check_inside(shape, cell_rc, start_rc, goal_rc) -> None:
    row, col = cell_rc
    if not (0 <= row < shape[0] and 0 <= col < shape[1]):
        raise NoPathError(start_rc, goal_rc, f"cell {cell_rc} is outside the {shape[0]} × {shape[1]} grid")


def _prepare(cost: np.ndarray) -> tuple[np.ndarray, float]:
    """A contiguous float64 copy-or-view of ``cost`` and its smallest finite factor (``inf`` if none)."""
    cost = np.ascontiguousarray(cost, dtype=np.float64)
    min_factor = float(np.min(cost, initial=np.inf, where=np.isfinite(cost)))
    if min_factor <= 0:
        raise ValueError(f"cost factors must be positive, found {min_factor}")
    return cost, min_factor


def cost_to_all(cost: np.ndarray, spec: GridSpec, start_rc: tuple[int, int],
                max_cost_m: float = math.inf) -> CostField:
    """Dijkstra from ``start_rc``: the least path cost [m·factor] to every cell, and the tree of paths.

    With ``max_cost_m``, only cells up to that cost are settled (the rest read ``inf``) until the
    field is asked to ``reach`` further: a local question costs a fraction of the whole grid's search.
    """
    return CostField(cost, spec, start_rc, max_cost_m)


def astar(
    cost: np.ndarray, spec: GridSpec, start_rc: tuple[int, int], goal_rc: tuple[int, int]
) -> np.ndarray:
    """An optimal path from ``start_rc`` to ``goal_rc``: ``(n, 2)`` int64 ``(row, col)`` cells, ends included.

    Raises ``NoPathError`` when the goal is outside the grid, forbidden or cut off.
    """
    cost, min_factor = _prepare(cost)
    _check_inside(cost.shape, start_rc, start_rc, goal_rc)
    _check_inside(cost.shape, goal_rc, start_rc, goal_rc)
    if not np.isfinite(cost[goal_rc]):
        raise NoPathError(start_rc, goal_rc, "goal cell is forbidden")
    start_factor = cost[start_rc] if np.isfinite(cost[start_rc]) else 1.0  # a forbidden start counts as 1
    heuristic_factor = float(spec.resolution_m * min(min_factor, start_factor)) * _TIE_BREAK
    n = cost.size
    dist = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    cols = cost.shape[1]
    start = start_rc[0] * cols + start_rc[1]
    goal = goal_rc[0] * cols + goal_rc[1]
    if not _search(cost, start, goal, float(spec.resolution_m), heuristic_factor, dist, parent):
        raise NoPathError(start_rc, goal_rc, "goal cut off from the start")
    return _walk_back(parent, goal, cols)


def path_cost_m(cost: np.ndarray, spec: GridSpec, path_rc: np.ndarray) -> float:
    """The cost of a cell path under the step rule above (for tests and reports)."""
    path_rc = np.asarray(path_rc)
    if len(path_rc) < 2:
        return 0.0
    factors = np.asarray(cost, dtype=np.float64)[path_rc[:, 0], path_rc[:, 1]]
    factors = np.where(np.isfinite(factors), factors, 1.0)
    steps = np.abs(np.diff(path_rc, axis=0)).sum(axis=1)
    lengths_m = np.where(steps == 2, math.sqrt(2.0), 1.0) * spec.resolution_m
    return float(np.sum(lengths_m * 0.5 * (factors[:-1] + factors[1:])))
