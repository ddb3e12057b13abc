"""Coverage lanes: sweep the known mission area in boustrophedon lanes, split among the team.

The mission area is known (the grid's bounds); only the obstacles in it are not. Chasing
frontiers flies ~3.6× the distance an ideal sweep needs (long transits, overlap, a tail of small
leftovers), so the default strategy lays lanes across the area ``spacing_factor × 2r`` apart (the
swath of a 360° sensor of range r, with overlap), cuts each lane into segments, and calls a
segment *pending* while its rectangle of the area still holds unknown cells. The lanes are split
into contiguous blocks, one per agent (agent id order), so no two agents work the same area; an
agent flies the nearest pending segment of its block (by the Dijkstra cost through unknown
cells, so it re-routes around obstacles as they appear) and on along the lane as far as the
segments stay pending and the line stays clear — a run, so it does not stop at every segment.
An agent whose block is done helps in the others' blocks, away from the teammates' claims; what
lanes could not see (pockets behind obstacles) is left to the frontier clean-up of
``maps.team_mapping``.

Everything here is a pure function of the map, so the decision stays stateless: a segment is
done when the map says so, whoever saw it. Rejected: a lane plan kept by each agent (an index of
the next lane) — it would disagree with the merged map after a restart, and needs a protocol to
hand lanes over.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import cv2
import numpy as np

from maps.grid import CellState, GridSpec
from maps.paths import line_of_sight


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


def lane_blocks(lanes: int, team_size: int) -> list[range]:
    """Contiguous blocks of lane indices, one per agent (agent id order), sizes differing by at most one."""
    if team_size < 1:
        raise ValueError(f"lane_blocks: team_size must be positive, got {team_size!r}")
    edges = np.round(np.linspace(0, lanes, team_size + 1)).astype(int)
    return [range(int(a), int(b)) for a, b in itertools.pairwise(edges)]


def segment_goal(cost_m: np.ndarray, layout: LaneLayout, lane: int, segment: int,
                 states: np.ndarray | None = None) -> tuple[int, int] | None:
    """Where to fly for a segment: its centre cell, or else its cheapest reachable cell; None if none.

    Cheapest, not nearest the centre: when an obstacle covers the centre, the UAV looks from the
    side it comes from; the goal nearest the centre could lie behind the obstacle and send it all
    the way round for a shadow the next lane sees anyway. With ``states``, a segment whose rectangle
    holds known walls is looked at from a known free cell: its unknown cells are then mostly the
    inside of an obstacle, and a goal among them is a cell inside a hill, reached through an
    unmapped stretch of its flank and seeing nothing but unknown cells around it (the twentieth
    stop: valley, 4 agents, a 2 km ride back for such a goal at the end of the sweep).
    """
    rows, cols = layout.rectangle(lane, segment)
    free = states[rows, cols] == CellState.FREE if _holds_walls(states, rows, cols) else None
    centre = layout.centre_rc(lane, segment)
    if np.isfinite(cost_m[centre]) and (free is None or free[centre[0] - rows.start, centre[1] - cols.start]):
        return centre
    patch = cost_m[rows, cols] if free is None else np.where(free, cost_m[rows, cols], np.inf)
    if not np.isfinite(patch).any():
        return None
    row, col = np.unravel_index(int(np.argmin(patch)), patch.shape)
    return int(row + rows.start), int(col + cols.start)


def _holds_walls(states: np.ndarray | None, rows: slice, cols: slice) -> bool:
    """A segment's rectangle holds known walls (never, without ``states``)."""
    return states is not None and bool((states[rows, cols] == CellState.OCCUPIED).any())


def run_cell(blocked: np.ndarray, layout: LaneLayout, lane: int, segment: int, from_rc: tuple[int, int],
             states: np.ndarray | None = None) -> tuple[int, int] | None:
    """Where a lane run from ``from_rc`` passes a segment: its centre, or else the cell nearest it
    on the line across the lane; None when no cell of that line is clear. Clear: not ``blocked``
    and in sight from ``from_rc`` across cells that are not.

    A wall's margin that covers a lane's centre ended the run there: the route then stopped at the
    segment before, and the UAV braked for its goal and waited for the next decision (valley, 6
    agents at 10×: 5–31 decisions per UAV with no run, one looked at 1.3 s below cruise, down to
    3.7 m/s, for a wall beside lane 6). Nearest the centre, not cheapest: the run stays on its
    lane, passing the wall at the margin's edge. With ``states``, a blocked centre in a rectangle
    with known walls is passed by a known free cell, as ``segment_goal`` looks from one.
    """
    centre = layout.centre_rc(lane, segment)
    if not blocked[centre]:
        return centre if line_of_sight(blocked, from_rc, centre) else None
    rows, cols = layout.rectangle(lane, segment)
    walls = _holds_walls(states, rows, cols)
    across = range(cols.start, cols.stop) if layout.vertical else range(rows.start, rows.stop)
    middle = centre[1] if layout.vertical else centre[0]
    for position in sorted(across, key=lambda p: (abs(p - middle), p)):
        cell = (centre[0], position) if layout.vertical else (position, centre[1])
        if (not blocked[cell] and (not walls or states[cell] == CellState.FREE)
                and line_of_sight(blocked, from_rc, cell)):
            return cell
    return None


@dataclass(frozen=True)
class SweepOrder:
    """A block's segments in boustrophedon order: lanes from the block edge nearer home, serpentine.

    ``segments``: ``(lane, segment)`` in the order to fly them; ``step_of_lane``: +1 where a lane is
    flown towards higher segment indices, -1 the other way, its keys in the order the lanes are flown
    (``team_mapping`` compares lanes by their place in it).
    """

    segments: tuple[tuple[int, int], ...]
    step_of_lane: dict[int, int]


def sweep_order(layout: LaneLayout, block: range, home_rc: tuple[int, int]) -> SweepOrder:
    """The order to sweep ``block``'s lanes in, from the home cell ``home_rc``.

    The first lane is the block's edge lane nearer home, flown from its end nearer home; each
    next lane turns back (a boustrophedon), so the sweep never crosses the block empty. Rejected:
    the nearest pending segment each time — it skipped segments left pending by a shadow and flew
    back across the block for them, ~20 % of a valley run.
    """
    home_across, home_along = (home_rc[1], home_rc[0]) if layout.vertical else home_rc
    lanes = list(block)
    if abs(home_across - layout.lane_edges[block.stop]) < abs(home_across - layout.lane_edges[block.start]):
        lanes.reverse()
    nearer_end = abs(home_along - layout.segment_edges[-1]) < abs(home_along - layout.segment_edges[0])
    first_step = -1 if nearer_end else 1
    segments: list[tuple[int, int]] = []
    step_of_lane: dict[int, int] = {}
    for index, lane in enumerate(lanes):
        step = first_step if index % 2 == 0 else -first_step
        step_of_lane[lane] = step
        indices = range(layout.segments) if step == 1 else range(layout.segments - 1, -1, -1)
        segments.extend((lane, segment) for segment in indices)
    return SweepOrder(tuple(segments), step_of_lane)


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
