"""Occupancy grids: the cell states and the geometry every map of the project shares.

A grid is laid out like the world's height map: row 0 at the top (north), column 0 at the
left (west); cell ``(row, col)`` covers world-frame ``x`` in ``[ox + col·res, ox + (col+1)·res)``
and ``y`` in ``[oy + row·res, oy + (row+1)·res)`` (x east, y south, see ``maps.geo``).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class CellState(IntEnum):
    """What a cell is believed to be (thesis 2.4.9.1: open / unknown / occupied)."""

    UNKNOWN = 0
    FREE = 1
    OCCUPIED = 2


@dataclass(frozen=True)
class GridSpec:
    """``rows × cols`` cells of ``resolution_m`` metres, the top-left corner at ``origin_xy_m``."""

    rows: int
    cols: int
    resolution_m: float
    origin_xy_m: tuple[float, float] = (0.0, 0.0)
