"""Shortest paths on a cost map: A* between two cells and one Dijkstra from the vehicle to every cell.

8-connected moves; a step between neighbouring cells costs its length in metres (resolution, or
resolution·√2 diagonally) times the mean cost factor of the two cells (``maps.costs``), so costs
are symmetric and a map of ones gives path length in metres. A diagonal step is allowed only when
both cells it passes between are traversable, so no path squeezes between two touching walls.
The start cell is always entered, even when forbidden (callers release it, ``costs.release_start``).

A* uses the octile distance times the smallest cost factor on the map, which never overestimates
(each step costs at least its length times that factor), so its paths are optimal.

Both are numba kernels. A* runs over an indexed binary min-heap on arrays (a position table gives
decrease-key, so the heap holds at most one entry per cell and needs no lazy deletion; the lazy
variant's 8-entries-per-cell arrays cost more to allocate than the search). Dijkstra runs over a
bucket queue (Dial's): bucket ``k`` holds the queued cells of path cost in ``[k·w, (k+1)·w)``, with
``w`` just under the cheapest step on the map, so a cell's neighbours always land in later buckets
and every cell of the lowest bucket is final. Its costs are exact, the heap's to the bit, at O(1)
a cell instead of O(log n): a third less time for a whole-grid search of valley's 500 × 500 map
(docs/planning.md). Only ties between paths of equal cost may break the other way. Measured on a
400 × 400 grid (docs/planning.md) this meets the targets on a shared 2-core machine; scikit-image's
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
# the largest ratio of the dearest to the cheapest cost factor the Dijkstra's buckets are sized for
_MAX_FACTOR_SPREAD = 1e6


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
    settled cells' entries are meaningful). Arrays are ``(rows, cols)``, float64 and int64. The search
    settles cells up to ``max_cost_m`` of path cost; beyond it ``inf`` means "not searched", not
    "unreachable", and :meth:`reach` carries the same search on to a higher bound. A decision
    asks for as much of the grid as its candidates need (the next lane step is near, a help trip
    may cross the area) without searching any cell twice: the rejected alternative, a fixed local
    bound and a whole-grid search when that could not tell, settled half of a 500 × 500 grid for
    most valley decisions and searched twice for a fifth of them.
    """

    def __init__(self, cost: np.ndarray, spec: GridSpec, start_rc: tuple[int, int],
                 max_cost_m: float = math.inf) -> None:
        cost, min_factor, max_factor = _prepare(cost)
        _check_inside(cost.shape, start_rc, start_rc, start_rc)
        n = cost.size
        self.start_rc = start_rc
        self.cost_m = np.full(cost.shape, np.inf)
        self.parent = np.empty(cost.shape, dtype=np.int64)  # written as cells are reached
        self.max_cost_m = -math.inf
        self._cost = cost
        self._resolution_m = float(spec.resolution_m)
        self._bucket_width_m, buckets = _buckets(self._resolution_m, min_factor, max_factor)
        self._dist = np.full(n, np.inf)  # tentative costs; ``cost_m`` holds the settled ones
        self._closed = np.zeros(n, dtype=np.bool_)
        # the buckets as doubly linked lists of cells; int32 halves their cache footprint
        # (a cell's links and slot are written when it is queued, so they need no initial value)
        self._head = np.full(buckets, -1, dtype=np.int32)
        self._next = np.empty(n, dtype=np.int32)
        self._prev = np.empty(n, dtype=np.int32)
        self._slot = np.empty(n, dtype=np.int32)
        start = start_rc[0] * cost.shape[1] + start_rc[1]
        self._dist[start] = 0.0
        self._head[0], self._slot[start] = start, 0
        self._next[start] = self._prev[start] = -1
        self.parent.ravel()[start] = -1
        self._queue = np.array([1, 0], dtype=np.int64)  # queued cells, the lowest bucket that may hold one
        self.reach(max_cost_m)

    @property
    def bounded(self) -> bool:
        return math.isfinite(self.max_cost_m)

    def reach(self, max_cost_m: float) -> None:
        """Settle every cell whose path cost is at most ``max_cost_m`` (``inf``: the whole grid)."""
        if max_cost_m <= self.max_cost_m:
            return
        _expand(self._cost, self._resolution_m, self._bucket_width_m, float(max_cost_m), self._dist,
                self._closed, self._head, self._next, self._prev, self._slot, self._queue,
                self.cost_m.ravel(), self.parent.ravel())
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
    """Offer ``cell``'s 8 neighbours a path through it towards (``goal_r``, ``goal_c``) (A*); returns
    the heap's new size. ``flat_cost``, ``rows`` and ``cols`` are ``cost``'s, passed in by the
    caller: taken here, once per settled cell, they made a whole-grid search 65 ms instead of 39.
    ``_expand`` writes the same step rule out for the Dijkstra: the rule as a shared numba
    function, inlined or not, made that search 30–60 % slower.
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
            dr = abs(nr - goal_r)
            dc = abs(nc - goal_c)
            key = candidate + heuristic_factor * (max(dr, dc) + (math.sqrt(2.0) - 1.0) * min(dr, dc))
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


def _buckets(resolution_m: float, min_factor: float, max_factor: float) -> tuple[float, int]:
    """The bucket width [m] and the number of buckets of the Dijkstra queue on a cost map.

    The width is just under the cheapest step (a straight step at the smallest factor; the start
    cell counts as 1, as ``_relax`` has it), so a step always leads to a later bucket. The queued
    cells span at most the dearest step and a bucket, so that many buckets, reused in a ring, hold
    them all.
    """
    low, high = min(min_factor, 1.0), max(max_factor, 1.0)
    if high / low > _MAX_FACTOR_SPREAD:
        raise ValueError(f"cost factors from {low:g} to {high:g}: a spread over {_MAX_FACTOR_SPREAD:g} "
                         "is not a cost map")
    width_m = resolution_m * low * (1.0 - 1e-9)  # rounding must not bring a step back to its own bucket
    return width_m, math.ceil(math.sqrt(2.0) * resolution_m * high / width_m) + 2


@numba.njit(cache=True, nogil=True, inline="always")
def _unlink(head, nxt, prev, slot, cell):
    before = prev[cell]
    after = nxt[cell]
    if before >= 0:
        nxt[before] = after
    else:
        head[slot[cell]] = after
    if after >= 0:
        prev[after] = before


@numba.njit(cache=True, nogil=True)
def _expand(cost, resolution_m, width_m, max_cost, dist, closed, head, nxt, prev, slot, queue, settled,
            parent):
    """Dijkstra on from where it stopped, settling every cell of path cost up to ``max_cost`` into
    ``settled`` (the step rule of ``_relax``). The queue is the ring of buckets ``head``, each a
    list linked by ``nxt``/``prev`` (``slot``: a queued cell's bucket), its size and lowest bucket
    in ``queue``; a cell is queued while its ``dist`` is finite and it is not ``closed``."""
    diagonal_m = resolution_m * math.sqrt(2.0)
    rows, cols = cost.shape
    flat_cost = cost.ravel()
    buckets = head.size
    size, lowest = queue[0], queue[1]
    while size > 0 and lowest * width_m <= max_cost:
        here_slot = lowest % buckets
        cell = head[here_slot]
        while cell >= 0:  # the bucket's cells are final: each step leads to a later bucket
            after = nxt[cell]
            cell_m = dist[cell]
            if cell_m <= max_cost:
                _unlink(head, nxt, prev, slot, cell)
                size -= 1
                closed[cell] = True
                settled[cell] = cell_m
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
                    nxt_cell = nr * cols + nc
                    there = flat_cost[nxt_cell]
                    if closed[nxt_cell] or not math.isfinite(there):
                        continue
                    if k < 4:
                        step_m = resolution_m
                    else:
                        if not (math.isfinite(cost[r, nc]) and math.isfinite(cost[nr, c])):
                            continue
                        step_m = diagonal_m
                    candidate = cell_m + step_m * 0.5 * (here + there)
                    if candidate < dist[nxt_cell]:
                        if math.isfinite(dist[nxt_cell]):
                            _unlink(head, nxt, prev, slot, nxt_cell)
                        else:
                            size += 1
                        dist[nxt_cell] = candidate
                        parent[nxt_cell] = cell
                        to_slot = max(int(candidate / width_m), lowest + 1) % buckets
                        first = head[to_slot]
                        nxt[nxt_cell] = first
                        prev[nxt_cell] = -1
                        if first >= 0:
                            prev[first] = nxt_cell
                        head[to_slot] = nxt_cell
                        slot[nxt_cell] = to_slot
            cell = after
        if head[here_slot] >= 0:  # cells beyond ``max_cost`` wait in it for the next ``reach``
            break
        lowest += 1
    queue[0], queue[1] = size, lowest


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


def _prepare(cost: np.ndarray) -> tuple[np.ndarray, float, float]:
    """A contiguous float64 copy-or-view of ``cost`` and its smallest and largest finite factors
    (``inf`` and ``-inf`` if none)."""
    cost = np.ascontiguousarray(cost, dtype=np.float64)
    min_factor, max_factor = _finite_range(cost.ravel())
    if min_factor <= 0:
        raise ValueError(f"cost factors must be positive, found {min_factor}")
    return cost, min_factor, max_factor


@numba.njit(cache=True, nogil=True)
def _finite_range(values):
    """The least and the greatest finite value in one pass (NumPy's masked min and max take three)."""
    low, high = math.inf, -math.inf
    for value in values:
        if math.isfinite(value):
            low = min(low, value)
            high = max(high, value)
    return low, high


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
    cost, min_factor, _ = _prepare(cost)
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
