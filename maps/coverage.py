"""Coverage lanes: sweep the known mission area in boustrophedon lanes, split among the team.

The mission area is known (the grid's bounds); only the obstacles in it are not. Chasing
frontiers flies ~3.6× the distance an ideal sweep needs (long transits, overlap, a tail of small
leftovers), so the default strategy lays lanes across the area ``spacing_factor × 2r`` apart (the
swath of a 360° sensor of range r, with overlap), cuts each lane into segments, and calls a
segment *pending* while its rectangle of the area still holds unknown cells. One serpentine through
all the lanes is cut into contiguous *blocks*, one stretch per agent (agent id order), balanced by
ride from home plus length and cut inside a lane where that balances best, so no two agents work
the same area; an agent flies the next pending segment of its block in its order (reached by the
Dijkstra cost through unknown cells, so it re-routes around obstacles as they appear) and on
along the lane as far as the segments stay pending and the line stays clear — a run, so it does
not stop at every segment.
An agent whose block is done helps in the others' blocks, away from the teammates' claims; what
lanes could not see (pockets behind obstacles) is left to the frontier clean-up of
``maps.team_mapping``.

Everything here is a pure function of the map, so the decision stays stateless: a segment is
done when the map says so, whoever saw it. Rejected: a lane plan kept by each agent (an index of
the next lane) — it would disagree with the merged map after a restart, and needs a protocol to
hand lanes over.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass

import cv2
import numpy as np

from maps.grid import CellState, GridSpec


@dataclass(frozen=True)
class LaneLayout:
    """Lanes along the grid's columns (``vertical``: lanes run north–south, one per column band) or rows.

    ``lane_edges``: ``(lanes + 1,)`` cell edges of the lanes across them; ``segment_edges``:
    ``(segments + 1,)`` cell edges along them.
    """

    vertical: bool
    lane_edges: np.ndarray
    segment_edges: np.ndarray

    @property
    def lanes(self) -> int:
        return len(self.lane_edges) - 1

    @property
    def segments(self) -> int:
        return len(self.segment_edges) - 1

    def segment_length_m(self, resolution_m: float) -> float:
        """The mean length of a segment along the lanes [m]."""
        return float(np.mean(np.diff(self.segment_edges))) * resolution_m

    def centre_rc(self, lane: int, segment: int) -> tuple[int, int]:
        """The cell at the centre of a lane segment."""
        across = int((self.lane_edges[lane] + self.lane_edges[lane + 1]) // 2)
        along = int((self.segment_edges[segment] + self.segment_edges[segment + 1]) // 2)
        return (along, across) if self.vertical else (across, along)

    def rectangle(self, lane: int, segment: int) -> tuple[slice, slice]:
        """Row and column slices of the area a segment stands for."""
        across = slice(int(self.lane_edges[lane]), int(self.lane_edges[lane + 1]))
        along = slice(int(self.segment_edges[segment]), int(self.segment_edges[segment + 1]))
        return (along, across) if self.vertical else (across, along)


def lane_of_cell(layout: LaneLayout, rc: tuple[int, int]) -> int:
    """The lane a cell lies in."""
    across = rc[1] if layout.vertical else rc[0]
    return int(np.clip(np.searchsorted(layout.lane_edges, across, side="right") - 1, 0, layout.lanes - 1))


def segment_of_cell(layout: LaneLayout, rc: tuple[int, int]) -> int:
    """The segment index a cell lies at along the lanes."""
    along = rc[0] if layout.vertical else rc[1]
    index = np.searchsorted(layout.segment_edges, along, side="right") - 1
    return int(np.clip(index, 0, layout.segments - 1))


def lane_layout(spec: GridSpec, sensor_range_m: float, spacing_factor: float = 0.9,
                segment_m: float | None = None) -> LaneLayout:
    """Lanes along the longer side, at most ``spacing_factor · 2 · sensor_range_m`` apart, evenly spread.

    Segments are ``segment_m`` long (default half the sensor range).
    """
    if not (0 < spacing_factor <= 1 and sensor_range_m > 0):
        raise ValueError(f"lane_layout: spacing {spacing_factor!r} or range {sensor_range_m!r} out of range")
    vertical = spec.rows >= spec.cols
    across_cells, along_cells = (spec.cols, spec.rows) if vertical else (spec.rows, spec.cols)
    spacing_cells = spacing_factor * 2.0 * sensor_range_m / spec.resolution_m
    lanes = max(1, math.ceil(across_cells / spacing_cells))
    segment_cells = max(1.0, (segment_m or sensor_range_m / 2) / spec.resolution_m)
    segments = max(1, math.ceil(along_cells / segment_cells))
    return LaneLayout(
        vertical,
        np.round(np.linspace(0, across_cells, lanes + 1)).astype(np.int64),
        np.round(np.linspace(0, along_cells, segments + 1)).astype(np.int64),
    )


def unknown_per_segment(states: np.ndarray, layout: LaneLayout) -> np.ndarray:
    """Int ``(lanes, segments)``: UNKNOWN cells in each segment's rectangle (one integral image).

    OpenCV's integral image (int32; a grid has far fewer than 2**31 cells) is ten times faster
    than two NumPy cumsums over int64, and this runs in every coverage decision.
    """
    unknown = (states == CellState.UNKNOWN).view(np.uint8)
    if not layout.vertical:
        unknown = unknown.T
    integral = cv2.integral(np.ascontiguousarray(unknown), sdepth=cv2.CV_32S).astype(np.int64)
    along, across = layout.segment_edges, layout.lane_edges
    box = integral[np.ix_(along, across)]
    counts = box[1:, 1:] - box[:-1, 1:] - box[1:, :-1] + box[:-1, :-1]
    return counts.T


def segment_goal(cost_m: np.ndarray, layout: LaneLayout, lane: int, segment: int) -> tuple[int, int] | None:
    """Where to fly for a segment: its centre cell, or else its cheapest reachable cell; None if none.

    Cheapest, not nearest the centre: when an obstacle covers the centre, the UAV looks from the
    side it comes from; the goal nearest the centre could lie behind the obstacle and send it all
    the way round for a shadow the next lane sees anyway.
    """
    centre = layout.centre_rc(lane, segment)
    if np.isfinite(cost_m[centre]):
        return centre
    rows, cols = layout.rectangle(lane, segment)
    patch = cost_m[rows, cols]
    if not np.isfinite(patch).any():
        return None
    row, col = np.unravel_index(int(np.argmin(patch)), patch.shape)
    return int(row + rows.start), int(col + cols.start)


@dataclass(frozen=True)
class SweepOrder:
    """An agent's block: its stretch of the team's serpentine, in the order to fly it.

    ``segments``: ``(lane, segment)`` in the order to fly them; ``step_of_lane``: +1 where a lane is
    flown towards higher segment indices, -1 the other way, its keys in the order the lanes are flown
    (``team_mapping`` compares lanes by their place in it). A stretch may begin or end inside a lane,
    whose other part is a teammate's.
    """

    segments: tuple[tuple[int, int], ...]
    step_of_lane: dict[int, int]

    def holds(self, lane: int, segment: int) -> bool:
        return (lane, segment) in self._members

    def count(self, marked: np.ndarray) -> int:
        """How many of the block's segments ``marked`` (bool ``(lanes, segments)``) marks."""
        return int(marked[self._index].sum()) if self.segments else 0

    @functools.cached_property
    def _members(self) -> frozenset[tuple[int, int]]:
        return frozenset(self.segments)

    @functools.cached_property
    def _index(self) -> tuple[np.ndarray, np.ndarray]:
        return tuple(np.array(self.segments, dtype=np.int64).T)


_DIRECTION_TIE = 0.005
"""The share by which the other serpentine must be better to be chosen: the teammates' homes lie metres
apart, and every agent must pick the same serpentine from its own."""


def team_sweep_orders(layout: LaneLayout, team_size: int, home_rc: tuple[int, int]) -> list[SweepOrder]:
    """The team's sweep: one serpentine through every lane, cut into one stretch per agent (id order).

    Each stretch is flown from its end nearer home, and the cuts make the longest ride plus stretch as
    short as can be, wherever they fall, inside a lane too. Rejected: whole lanes per agent — on
    valley 22 lanes split 6 / 5 / 5 / 6 among 4 agents, and an outer block's 6 lanes and its 0.6 km
    ride (15.6 km) were the critical path where the balanced stretches take 14.3 km; with 6 agents
    the outer blocks' 4 lanes and ride were 10.8 km against about 10.
    Of the two serpentines (lane 0 flown one way or the other), the one whose longest stretch is
    shorter, by more than ``_DIRECTION_TIE``; a stretch is flown backwards only when that end is
    nearer by more than a segment. Both so that teammates, which compute every stretch from homes
    metres apart, agree. Computed once per layout, team and home (20 ms on valley).
    """
    if team_size < 1:
        raise ValueError(f"team_sweep_orders: team_size must be positive, got {team_size!r}")
    key = (layout.vertical, tuple(layout.lane_edges.tolist()), tuple(layout.segment_edges.tolist()))
    return list(_team_sweep_orders(key, team_size, (int(home_rc[0]), int(home_rc[1]))))


@functools.lru_cache(maxsize=8)
def _team_sweep_orders(layout_key: tuple, team_size: int, home_rc: tuple[int, int]) -> tuple[SweepOrder, ...]:
    vertical, lane_edges, segment_edges = layout_key
    layout = LaneLayout(vertical, np.array(lane_edges, dtype=np.int64),
                        np.array(segment_edges, dtype=np.int64))
    home = np.asarray(home_rc, dtype=np.float64)
    best = None
    for first_step in (1, -1):
        serpentine = _serpentine(layout, first_step)
        centres = np.array([layout.centre_rc(*target) for target in serpentine], dtype=np.float64)
        arc = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(centres, axis=0).T))))
        ride = np.hypot(*(centres - home).T)
        longest, cuts = _balanced_cuts(arc, ride, team_size)
        if best is None or longest < best[0] * (1 - _DIRECTION_TIE):
            best = longest, cuts, serpentine, ride, first_step
    _, cuts, serpentine, ride, first_step = best
    orders = []
    for first, stop in itertools.pairwise(cuts):
        backwards = stop > first and ride[stop - 1] < ride[first] - _nearer_by_cells(layout)
        stretch = serpentine[first:stop][::-1] if backwards else serpentine[first:stop]
        orders.append(_order_of(stretch, first_step, backwards))
    return tuple(orders)


def _nearer_by_cells(layout: LaneLayout) -> float:
    return float(np.mean(np.diff(layout.segment_edges)))


def _serpentine(layout: LaneLayout, first_step: int) -> list[tuple[int, int]]:
    """Every segment, lane 0 flown in direction ``first_step``, each next lane turned back."""
    segments = []
    for lane in range(layout.lanes):
        step = first_step if lane % 2 == 0 else -first_step
        indices = range(layout.segments) if step == 1 else range(layout.segments - 1, -1, -1)
        segments.extend((lane, segment) for segment in indices)
    return segments


def _balanced_cuts(arc: np.ndarray, ride: np.ndarray, pieces: int) -> tuple[float, list[int]]:
    """Cut the serpentine (``arc``: position of each segment along it, ``ride``: from home, in cells) into
    at most ``pieces`` stretches, the longest of ride-to-the-nearer-end + length as short as can be.

    Bisection on that longest cost, each try a greedy pass: a stretch's cost never falls as it grows
    (its ends' rides change by no more than the arc added), so the greedy pass takes the fewest
    stretches any cut could. Returns the longest cost and the cut indices, ``pieces + 1`` of them
    (empty stretches at the end when there are fewer segments than agents).
    """
    def greedy(limit: float) -> list[int] | None:
        cuts, first = [0], 0
        while first < len(arc):
            cost = np.minimum(ride[first], ride[first:]) + arc[first:] - arc[first]
            taken = int(np.searchsorted(cost, limit, side="right"))
            if taken == 0 or len(cuts) > pieces:
                return None
            first += taken
            cuts.append(first)
        return cuts

    low, high = 0.0, float(arc[-1] + ride.max())
    while high - low > 0.5:
        middle = 0.5 * (low + high)
        if greedy(middle) is None:
            low = middle
        else:
            high = middle
    cuts = greedy(high)
    return high, cuts + [len(arc)] * (pieces + 1 - len(cuts))


def _order_of(stretch: list[tuple[int, int]], first_step: int, flown_backwards: bool) -> SweepOrder:
    """The stretch as a sweep order: its lanes' steps are the serpentine's, turned round if flown back."""
    step_of_lane: dict[int, int] = {}
    for lane, _ in stretch:
        step = first_step if lane % 2 == 0 else -first_step
        step_of_lane.setdefault(lane, -step if flown_backwards else step)
    return SweepOrder(tuple(stretch), step_of_lane)


def segment_cells(layout: LaneLayout, marked: np.ndarray,
                  window: tuple[slice, slice] = (slice(None), slice(None))) -> np.ndarray:
    """Bool ``(rows, cols)`` of ``window`` (default: the grid): the cells of the segments ``marked``
    (bool ``(lanes, segments)``) stands for."""
    across_of_cell = np.repeat(np.arange(layout.lanes), np.diff(layout.lane_edges))
    along_of_cell = np.repeat(np.arange(layout.segments), np.diff(layout.segment_edges))
    rows, cols = window
    if layout.vertical:
        return marked[np.ix_(across_of_cell[cols], along_of_cell[rows])].T
    return marked[np.ix_(across_of_cell[rows], along_of_cell[cols])]
