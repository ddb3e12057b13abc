"""The map view as a pure function: cell classes + marks + a view window -> lines of styled text.

Each character is one Unicode upper half block ``▀``: its foreground colour is the upper
pixel, its background the lower one, so a terminal line shows two map pixels vertically and
a character cell (about twice as tall as wide) stays square. At zoom ``z`` a pixel covers
``z × z`` cells, reduced by the maximum class (OCCUPIED > FREE > UNKNOWN: an obstacle is
never hidden by zooming out). Braille (2 × 4 dots per character) was rejected: its dots carry
one colour per character, so the three classes could not be told apart inside one glyph.

The work is array work: reduce with a reshape-max, look the (upper, lower) pair up as a
style index, draw goals, tracks and UAV glyphs into the index and character arrays, then cut
each line into runs of one style. No per-cell Python loop; a 400 × 400 map into a
120 × 50 window renders in a few milliseconds. Rows are north-up (row 0 at the top), as the
world's height map is drawn.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from rich.style import Style
from rich.text import Span, Text

from maps.grid import CellState, GridSpec

OUTSIDE = 3  # pixel class beyond the grid's edge
HALF_BLOCK = "▀"
CLASS_COLOURS = {
    CellState.UNKNOWN: "#3c3c3c",
    CellState.FREE: "#a8c8a0",
    CellState.OCCUPIED: "#d04a2c",
    OUTSIDE: "#000000",
}
UAV_COLOURS = ("#00e5ff", "#ff4df0", "#ffe600", "#5c7cff", "#ffffff", "#ff9900", "#00ff7f", "#ff5f5f")
HEADING_GLYPHS = "↑↗→↘↓↙←↖"
GOAL_GLYPH = "✚"
RING_GLYPH = "·"
TRACK_GLYPH = "•"
PATH_GLYPH = "∘"
MAX_ZOOM = 64


@dataclass(frozen=True)
class MapView:
    """Which part of the map to show: ``centre_xy_m`` (None: the map's centre), ``zoom`` cells per pixel
    (None: fit the whole map), and the window in characters. ``monochrome`` draws the classes as
    shapes (``█``/``▀``/``▄`` occupied, ``░`` free, blank unknown) for text without colour."""

    width_chars: int
    height_chars: int
    centre_xy_m: tuple[float, float] | None = None
    zoom: int | None = None
    monochrome: bool = False

    def fit_zoom(self, spec: GridSpec) -> int:
        """The smallest zoom at which the whole grid fits the window."""
        cols_per_char = spec.cols / max(self.width_chars, 1)
        rows_per_char = spec.rows / max(2 * self.height_chars, 1)
        return max(1, math.ceil(max(cols_per_char, rows_per_char)))

    def effective_zoom(self, spec: GridSpec) -> int:
        return min(MAX_ZOOM, max(1, self.zoom if self.zoom is not None else self.fit_zoom(spec)))


@dataclass(frozen=True)
class UavMark:
    """A UAV on the map: its label (the system id), world xy [m], heading [deg from north, clockwise]."""

    label: str
    xy_m: tuple[float, float]
    heading_deg: float | None
    colour_index: int


@dataclass(frozen=True)
class GoalMark:
    """An allocated goal [m, world xy] with the radius its agent claims [m]."""

    xy_m: tuple[float, float]
    radius_m: float
    colour_index: int


@dataclass(frozen=True)
class TrackMark:
    """A polyline in world xy [m], flown (``•``) or planned (``∘``), drawn as dots one pixel apart."""

    points_xy_m: tuple[tuple[float, float], ...]
    colour_index: int
    planned: bool = False


@dataclass(frozen=True)
class MapFrame:
    """A rendered map: one ``Text`` per terminal line, and the window it shows (for panning)."""

    lines: tuple[Text, ...]
    zoom: int
    top_left_cell: tuple[int, int]  # (row, col) of the upper-left pixel's first cell

    def plain(self) -> str:
        return "\n".join(line.plain for line in self.lines)


def heading_glyph(heading_deg: float | None) -> str:
    if heading_deg is None or not math.isfinite(heading_deg):
        return "◆"
    return HEADING_GLYPHS[int(((heading_deg % 360.0) + 22.5) // 45.0) % 8]


def _styles() -> list[Style]:
    """Styles 0..15: (upper class, lower class) of the half block; then per UAV colour, over each class."""
    colours = [CLASS_COLOURS[c] for c in (CellState.UNKNOWN, CellState.FREE, CellState.OCCUPIED, OUTSIDE)]
    styles = [Style(color=colours[upper], bgcolor=colours[lower]) for upper in range(4) for lower in range(4)]
    for uav in UAV_COLOURS:
        styles += [Style(color=uav, bgcolor=colours[under], bold=True) for under in range(4)]
    return styles


STYLES = _styles()
_OVERLAY_BASE = 16


def _overlay_style(colour_index: int, under_class: int) -> int:
    return _OVERLAY_BASE + 4 * (colour_index % len(UAV_COLOURS)) + under_class


def render_map(
    cells: np.ndarray,
    spec: GridSpec,
    view: MapView,
    uavs: Sequence[UavMark] = (),
    goals: Sequence[GoalMark] = (),
    tracks: Sequence[TrackMark] = (),
) -> MapFrame:
    """Render ``cells`` (uint8 CellState, ``spec``'s shape) into ``view``; pure and side-effect free."""
    zoom = view.effective_zoom(spec)
    width, height = max(1, view.width_chars), max(1, view.height_chars)
    pixel_rows, res = 2 * height, spec.resolution_m
    if view.centre_xy_m is None:
        centre_row, centre_col = spec.rows / 2.0, spec.cols / 2.0
    else:  # fractional cells, not GridSpec.cell_of_xy's whole ones, so a pan moves the window evenly
        centre_col = (view.centre_xy_m[0] - spec.origin_xy_m[0]) / res
        centre_row = (view.centre_xy_m[1] - spec.origin_xy_m[1]) / res
    row0 = round(centre_row - pixel_rows * zoom / 2.0)
    col0 = round(centre_col - width * zoom / 2.0)
    pixels = _reduce(cells, row0, col0, pixel_rows, width, zoom)
    style = pixels[0::2] * 4 + pixels[1::2]  # (height, width) style indices
    chars = _MONOCHROME[style] if view.monochrome else np.full((height, width), HALF_BLOCK, dtype="<U1")

    def to_char(xy_m: tuple[float, float]) -> tuple[int, int]:
        """(line, column) of the character showing the cell at ``xy_m``."""
        row, col = (int(v) for v in spec.cell_of_xy(*xy_m))
        return (row - row0) // (2 * zoom), (col - col0) // zoom

    def put(line: int, column: int, glyph: str, colour_index: int) -> None:
        if 0 <= line < height and 0 <= column < width:
            under = int(pixels[2 * line + 1, column])
            chars[line, column] = glyph
            style[line, column] = _overlay_style(colour_index, under)

    for track in tracks:
        for xy in _densify(track.points_xy_m, zoom * res):
            put(*to_char(xy), PATH_GLYPH if track.planned else TRACK_GLYPH, track.colour_index)
    for goal in goals:
        line, column = to_char(goal.xy_m)
        radius_cols = goal.radius_m / res / zoom
        if radius_cols >= 1.5:
            angles = np.linspace(0.0, 2.0 * math.pi, max(12, int(8 * radius_cols)), endpoint=False)
            ring_cols = np.rint(column + radius_cols * np.cos(angles)).astype(int)
            ring_lines = np.rint(line + radius_cols / 2.0 * np.sin(angles)).astype(int)
            for ring_line, ring_col in set(zip(ring_lines.tolist(), ring_cols.tolist(), strict=True)):
                put(ring_line, ring_col, RING_GLYPH, goal.colour_index)
        put(line, column, GOAL_GLYPH, goal.colour_index)
    for uav in uavs:
        line, column = to_char(uav.xy_m)
        put(line, column, heading_glyph(uav.heading_deg), uav.colour_index)
        for offset, glyph in enumerate(uav.label[:3], start=1):
            put(line, column + offset, glyph, uav.colour_index)
    lines = tuple(_line_text(chars[i], style[i]) for i in range(height))
    return MapFrame(lines, zoom, (row0, col0))


def _densify(points_xy_m: Sequence[tuple[float, float]], step_m: float) -> list[tuple[float, float]]:
    """The polyline's vertices plus points every ``step_m`` along its segments."""
    points = np.asarray(points_xy_m, dtype=np.float64).reshape(-1, 2)
    if len(points) < 2:
        return [tuple(p) for p in points]
    dense = [points[:1]]
    for a, b in itertools.pairwise(points):
        count = max(1, int(np.hypot(*(b - a)) / step_m))
        dense.append(a + (b - a) * (np.arange(1, count + 1)[:, None] / count))
    return [tuple(p) for p in np.concatenate(dense)]


def _monochrome_glyphs() -> np.ndarray:
    """By style index 0..15 (upper class × 4 + lower class): a glyph that shows the pair without colour."""
    glyphs = []
    for upper in range(4):
        for lower in range(4):
            top, bottom = upper == CellState.OCCUPIED, lower == CellState.OCCUPIED
            if top or bottom:
                glyphs.append("█" if top and bottom else "▀" if top else "▄")
            else:
                glyphs.append("░" if CellState.FREE in (upper, lower) else " ")
    return np.array(glyphs, dtype="<U1")


_MONOCHROME = _monochrome_glyphs()


# classes <-> reduction priority: the max over a block picks OCCUPIED > FREE > UNKNOWN > OUTSIDE
_PRIORITY_OF_CLASS = np.array([1, 2, 3, 0], dtype=np.uint8)  # by class UNKNOWN, FREE, OCCUPIED, OUTSIDE
_CLASS_OF_PRIORITY = np.array(
    [OUTSIDE, CellState.UNKNOWN, CellState.FREE, CellState.OCCUPIED], dtype=np.uint8
)


def _reduce(
    cells: np.ndarray, row0: int, col0: int, pixel_rows: int, pixel_cols: int, zoom: int
) -> np.ndarray:
    """The (pixel_rows, pixel_cols) classes of the window from cell (row0, col0); OUTSIDE off the grid."""
    window = np.zeros((pixel_rows * zoom, pixel_cols * zoom), dtype=np.uint8)  # priority 0: outside
    rows, cols = cells.shape
    r0, r1 = max(row0, 0), min(row0 + pixel_rows * zoom, rows)
    c0, c1 = max(col0, 0), min(col0 + pixel_cols * zoom, cols)
    if r1 > r0 and c1 > c0:
        window[r0 - row0 : r1 - row0, c0 - col0 : c1 - col0] = _PRIORITY_OF_CLASS[cells[r0:r1, c0:c1]]
    if zoom > 1:
        # two one-axis reductions over contiguous memory are several times faster than one over (1, 3)
        window = window.reshape(pixel_rows, zoom, pixel_cols * zoom).max(axis=1)
        window = window.reshape(pixel_rows, pixel_cols, zoom).max(axis=2)
    return _CLASS_OF_PRIORITY[window]


def _line_text(chars: np.ndarray, style: np.ndarray) -> Text:
    starts = np.flatnonzero(np.diff(style, prepend=-1))
    ends = np.append(starts[1:], len(style))
    spans = [Span(int(s), int(e), STYLES[style[s]]) for s, e in zip(starts, ends, strict=True)]
    return Text("".join(chars.tolist()), spans=spans, no_wrap=True, overflow="crop")
