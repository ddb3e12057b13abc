"""Merging beliefs: the thesis' odds product, and the per-source evidence store a team member keeps.

Thesis eq. 2.1–2.3 merge n maps by multiplying the cells' odds: ``odds = Π odds_i``,
``p = odds / (1 + odds)``. In log-odds that product is a sum, which is what ``EvidenceStore``
keeps: the merged belief of a cell is the agent's own log-odds plus the sum of every
teammate's latest log-odds for it, clamped.

Why it never double-counts: a teammate's evidence is *replaced*, never added to — each
(source, tile) slot holds only the newest tile received, ordered by ``(sim time, version)``
and, for the freak case of two different tiles under one key, by their bytes. Receiving a
tile twice changes nothing, receiving an older one after a newer one is ignored, a receiver
that restarts and hears every tile again ends where it was, and a sender that restarts
(versions from 1 again, but later sim time) replaces its old evidence. The final state
depends only on the set of tiles received, not their order: the store is commutative and
idempotent. Merging everyone's *merged* maps instead (rejected) would feed an agent's own
evidence back to it through its teammates and count it again at every exchange.

Teammates' evidence is summed in int32 quantization steps, so adding a new tile and
removing the one it replaces is exact (no float drift, order-independent to the bit); only
that tile of the merged map is recomputed.
"""

from __future__ import annotations

from enum import Enum

import numba
import numpy as np

from maps.grid import DEFAULT_CLAMP, CellBounds, LogOddsClamp, OccupancyGrid
from maps.tiles import LOG_ODDS_STEP, Tile, TileLayout


def odds_product_merge(p_a, p_b):
    """Thesis eq. 2.1–2.3: the merged occupancy probability of two independent beliefs, p in (0, 1).

    Scalars or broadcastable arrays; e.g. 0.9 and 0.3 merge to ≈ 0.794 (thesis 2.4.7).
    """
    p_a = np.asarray(p_a, dtype=np.float64)
    p_b = np.asarray(p_b, dtype=np.float64)
    for name, p in (("p_a", p_a), ("p_b", p_b)):
        if not np.all((p > 0.0) & (p < 1.0)):
            raise ValueError(f"{name} must lie in the open interval (0, 1)")
    odds = (p_a / (1.0 - p_a)) * (p_b / (1.0 - p_b))
    merged = odds / (1.0 + odds)
    return float(merged) if merged.ndim == 0 else merged


class Receipt(Enum):
    """What ``EvidenceStore.receive`` did with a tile."""

    APPLIED = "applied"
    DUPLICATE = "duplicate"
    STALE = "stale"
    OWN_SOURCE = "own source"


class TileRejected(ValueError):
    """A well-formed tile that does not fit this store's grid (tile size or position)."""


class EvidenceStore:
    """One agent's view: its own grid plus every teammate's latest tiles, and their merged belief.

    ``own`` is the agent's live grid (the sensor model writes it); after each update call
    ``refresh_own(bounds)``. ``merged`` is kept current incrementally; treat it as read-only.
    Tiles from ``own_id`` are ignored: the live grid already holds that evidence. ``own_id``
    None makes an observer (a ground station): no source is its own, so it merges every tile
    over an ``own`` grid nobody writes.
    """

    def __init__(self, own: OccupancyGrid, own_id: int | None, layout: TileLayout | None = None,
                 clamp: LogOddsClamp = DEFAULT_CLAMP) -> None:
        self.own = own
        self.own_id = own_id
        self.layout = layout or TileLayout(own.spec)
        if self.layout.spec != own.spec:
            raise ValueError("tile layout and own grid have different specs")
        self.clamp = clamp
        n = self.layout.tile_cells
        self._others_q = np.zeros((self.layout.tiles_y * n, self.layout.tiles_x * n), dtype=np.int32)
        self._latest: dict[tuple[int, int, int], Tile] = {}
        self.merged = own.copy()
        self.refresh_own(own.spec.all_cells)

    @property
    def sources(self) -> frozenset[int]:
        """Teammates whose evidence is held."""
        return frozenset(key[0] for key in self._latest)

    def latest(self, source_id: int, tile_x: int, tile_y: int) -> Tile | None:
        return self._latest.get((source_id, tile_x, tile_y))

    def refresh_own(self, bounds: CellBounds) -> None:
        """Recompute the merged belief where the own grid changed."""
        inside = self.own.spec.clip(bounds)
        if inside.empty:
            return
        _merge_window(self.own.log_odds, self._others_q, self.merged.log_odds, np.float32(LOG_ODDS_STEP),
                      np.float32(self.clamp.min_l), np.float32(self.clamp.max_l),
                      inside.row0, inside.row1, inside.col0, inside.col1)

    def receive(self, tile: Tile) -> Receipt:
        """Take a teammate's tile: replace its older evidence there, or ignore a duplicate / stale one."""
        if tile.tile_cells != self.layout.tile_cells:
            raise TileRejected(f"tile from source {tile.source_id} has {tile.tile_cells} cells a side, "
                               f"this grid uses {self.layout.tile_cells}")
        if not self.layout.contains(tile.tile_x, tile.tile_y):
            raise TileRejected(f"tile ({tile.tile_x}, {tile.tile_y}) from source {tile.source_id} lies "
                               f"outside the {self.layout.tiles_x}×{self.layout.tiles_y} tiles of this grid")
        if self.own_id is not None and tile.source_id == self.own_id:
            return Receipt.OWN_SOURCE
        key = (tile.source_id, tile.tile_x, tile.tile_y)
        held = self._latest.get(key)
        if held is not None:
            if _newness(held) == _newness(tile):
                return Receipt.DUPLICATE
            if _newness(held) > _newness(tile):
                return Receipt.STALE
        self._replace(key, held, tile)
        return Receipt.APPLIED

    def _replace(self, key: tuple[int, int, int], held: Tile | None, tile: Tile) -> None:
        n = self.layout.tile_cells
        row0, col0 = tile.tile_y * n, tile.tile_x * n
        window = (slice(row0, row0 + n), slice(col0, col0 + n))
        if held is not None:
            self._others_q[window] -= held.log_odds_q
        self._others_q[window] += tile.log_odds_q
        self._latest[key] = tile
        self.refresh_own(self.layout.bounds(tile.tile_x, tile.tile_y))


@numba.njit(cache=True, nogil=True)
def _merge_window(own, others_q, merged, step, min_l, max_l, row0, row1, col0, col1):  # pragma: no cover
    """``merged = clamp(own + others_q · step)`` on one window, in float32 as the arrays are.

    One compiled pass: the NumPy expression's four temporaries and ``np.clip`` cost 11 µs a call
    for a sweep's 27 × 27 cells, this 6 µs, and the companion refreshes after every sweep and
    every tile.
    """
    for i in range(row0, row1):
        for j in range(col0, col1):
            total = own[i, j] + np.float32(others_q[i, j]) * step
            merged[i, j] = min(max(total, min_l), max_l)


def _newness(tile: Tile) -> tuple[int, int, bytes]:
    """A total order on tiles of one key: sim time, version, then content (so arrival order never matters)."""
    return (*tile.order_key, tile.log_odds_q.tobytes())

