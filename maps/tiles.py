"""Map tiles: fixed square tiles over a grid, the dirty tracking that decides what to publish, the wire codec.

A teammate's map travels as tiles of its *own* evidence (``tile_cells × tile_cells``, default
32 × 32 cells), each under its own key, each with a version, so that a receiver can keep
evidence per source and never double-count (see ``maps.merge``). Publishing whole grids was
rejected: a 400 × 400 grid is 160 kB raw per update, while a sweep changes a few tiles.

Body: log-odds quantized to int8 in steps of ``LOG_ODDS_STEP`` (1/32, range ±3.97, wider than
any clamp the sensor model uses; -128 is never produced and is rejected), compressed with
zlib. PNG via OpenCV was measured as the alternative (it is deflate too, behind a PNG filter
and chunk framing): on 32 × 32 tiles it was as fast but 115-150 bytes larger per tile (mean
191 against 68 bytes over a mapped 400 × 400 grid), so zlib won; ``docs/mapping.md`` has the
figures.
A raw body is written when compression would not make it shorter (noise-like tiles).

Byte layout (little-endian), header ``HEADER.size`` = 34 bytes, then the body:

====== ====== ===================================================================
offset type   field
====== ====== ===================================================================
0      4s     magic ``b"SKYT"``
4      u8     format version (``FORMAT_VERSION``; newer ones are rejected)
5      u8     body encoding (``BodyEncoding``)
6      u16    tile size in cells per side (1 .. ``MAX_TILE_CELLS``)
8      u16    source id (the publishing agent)
10     u16    tile x (column of tiles)
12     u16    tile y (row of tiles)
14     u32    tile version (per source and tile, increasing from 1)
18     i64    sim time of the content [ms], ≥ 0
26     u32    body length [bytes]
30     u32    CRC-32 of bytes 0..29 and the body
34     …      body: ``tile size²`` int8 in row-major order, raw or zlib-compressed
====== ====== ===================================================================
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterable
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from maps.grid import CellBounds, GridSpec, OccupancyGrid

MAGIC = b"SKYT"
FORMAT_VERSION = 1
DEFAULT_TILE_CELLS = 32
MAX_TILE_CELLS = 256
LOG_ODDS_STEP = 1.0 / 32.0
QUANT_LIMIT = 127
HEADER = struct.Struct("<4sBBHHHHIqII")
_CRC_OFFSET = HEADER.size - 4
_U16_MAX = 0xFFFF
_U32_MAX = 0xFFFFFFFF
_ZLIB_LEVEL = 6


class BodyEncoding(IntEnum):
    """How the int8 body is stored."""

    RAW = 0
    ZLIB = 1


class TileDecodeError(ValueError):
    """Bytes that are not a valid tile; the message names what is wrong."""


def _max_body_bytes(tile_cells: int) -> int:
    # zlib's worst case for incompressible input: 5 bytes per 16 kB block + 6 bytes of framing.
    n = tile_cells * tile_cells
    return n + 5 * (n // 16384 + 1) + 6


def quantize(log_odds: np.ndarray) -> np.ndarray:
    """Float log-odds -> int8 steps of ``LOG_ODDS_STEP``, saturating at ±127; NaN is refused."""
    log_odds = np.asarray(log_odds, dtype=np.float32)
    if np.isnan(log_odds).any():
        raise ValueError("log-odds contain NaN; refusing to quantize")
    steps = np.rint(log_odds * (1.0 / LOG_ODDS_STEP))
    return np.clip(steps, -QUANT_LIMIT, QUANT_LIMIT).astype(np.int8)


def dequantize(log_odds_q: np.ndarray) -> np.ndarray:
    """int8 steps -> float32 log-odds."""
    return log_odds_q.astype(np.float32) * np.float32(LOG_ODDS_STEP)


@dataclass(frozen=True, eq=False)
class Tile:
    """One tile of one source's evidence: quantized log-odds (``tile_cells`` square, int8, row-major).

    ``version`` increases by one per publication of this tile by this source; ``sim_time_ms`` is
    when its content was taken. Cells beyond the grid's edge are 0 (the prior).
    """

    source_id: int
    tile_x: int
    tile_y: int
    version: int
    sim_time_ms: int
    log_odds_q: np.ndarray

    def __post_init__(self) -> None:
        fields = (("source id", self.source_id, _U16_MAX), ("tile x", self.tile_x, _U16_MAX),
                  ("tile y", self.tile_y, _U16_MAX), ("tile version", self.version, _U32_MAX),
                  ("sim time ms", self.sim_time_ms, 2**63 - 1))
        for name, value, limit in fields:
            if not isinstance(value, int | np.integer) or not 0 <= value <= limit:
                raise ValueError(f"{name} {value!r} is out of range 0..{limit}")
        q = self.log_odds_q
        if not isinstance(q, np.ndarray) or q.dtype != np.int8:
            raise ValueError(f"tile body must be an int8 array, got {getattr(q, 'dtype', type(q))}")
        if q.ndim != 2 or q.shape[0] != q.shape[1] or not 1 <= q.shape[0] <= MAX_TILE_CELLS:
            raise ValueError(f"tile body must be square with 1..{MAX_TILE_CELLS} cells a side, got {q.shape}")
        if (q == -128).any():
            raise ValueError("tile body holds -128, outside the quantized range ±127")
        q = q.copy()
        q.flags.writeable = False
        object.__setattr__(self, "log_odds_q", q)

    @property
    def tile_cells(self) -> int:
        return self.log_odds_q.shape[0]

    @property
    def order_key(self) -> tuple[int, int]:
        """Newer content has a larger key: sim time first (survives a sender restart), then version."""
        return self.sim_time_ms, self.version

    def log_odds(self) -> np.ndarray:
        return dequantize(self.log_odds_q)


def encode_tile(tile: Tile) -> bytes:
    """A tile -> its wire bytes (zlib body, or raw when that is not shorter)."""
    raw = tile.log_odds_q.tobytes()
    packed = zlib.compress(raw, _ZLIB_LEVEL)
    encoding, body = (BodyEncoding.ZLIB, packed) if len(packed) < len(raw) else (BodyEncoding.RAW, raw)
    head = HEADER.pack(MAGIC, FORMAT_VERSION, encoding, tile.tile_cells, tile.source_id, tile.tile_x,
                       tile.tile_y, tile.version, tile.sim_time_ms, len(body), 0)
    crc = zlib.crc32(body, zlib.crc32(head[:_CRC_OFFSET]))
    return head[:_CRC_OFFSET] + struct.pack("<I", crc) + body


def decode_tile(data: bytes) -> Tile:
    """Wire bytes -> a ``Tile``; anything malformed raises ``TileDecodeError`` naming the fault."""
    if not isinstance(data, bytes | bytearray | memoryview):
        raise TileDecodeError(f"tile payload must be bytes, got {type(data).__name__}")
    data = bytes(data)
    if len(data) < HEADER.size:
        raise TileDecodeError(f"truncated header: {len(data)} bytes, a tile header has {HEADER.size}")
    (magic, version, encoding, cells, source_id, tile_x, tile_y, tile_version, sim_time_ms, body_len,
     crc) = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise TileDecodeError(f"bad magic {magic!r}, expected {MAGIC!r}")
    if version > FORMAT_VERSION:
        raise TileDecodeError(f"future tile format version {version}; this decoder reads {FORMAT_VERSION}")
    if version != FORMAT_VERSION:
        raise TileDecodeError(f"unknown tile format version {version}")
    if encoding not in BodyEncoding.__members__.values():
        raise TileDecodeError(f"unknown body encoding {encoding}")
    if not 1 <= cells <= MAX_TILE_CELLS:
        raise TileDecodeError(f"tile size {cells} cells is out of range 1..{MAX_TILE_CELLS}")
    if body_len > _max_body_bytes(cells):
        raise TileDecodeError(f"oversized body: {body_len} bytes declared for a {cells}×{cells} tile")
    if len(data) < HEADER.size + body_len:
        raise TileDecodeError(f"truncated body: {len(data) - HEADER.size} of {body_len} bytes")
    if len(data) > HEADER.size + body_len:
        raise TileDecodeError(f"{len(data) - HEADER.size - body_len} trailing bytes after the body")
    body = data[HEADER.size:]
    if zlib.crc32(body, zlib.crc32(data[:_CRC_OFFSET])) != crc:
        raise TileDecodeError("CRC mismatch: header or body corrupted")
    raw = _unpack_body(BodyEncoding(encoding), body, cells * cells)
    try:
        return Tile(source_id, tile_x, tile_y, tile_version, sim_time_ms,
                    np.frombuffer(raw, dtype=np.int8).reshape(cells, cells))
    except ValueError as exc:
        raise TileDecodeError(f"invalid tile field: {exc}") from exc


def _unpack_body(encoding: BodyEncoding, body: bytes, n_cells: int) -> bytes:
    if encoding is BodyEncoding.RAW:
        raw = body
    else:
        inflater = zlib.decompressobj()
        try:
            raw = inflater.decompress(body, n_cells + 1)
        except zlib.error as exc:
            raise TileDecodeError(f"corrupt zlib body: {exc}") from exc
        if not inflater.eof:
            raise TileDecodeError(f"wrong-sized body: the zlib stream holds more than {n_cells} cells "
                                  "or is cut short")
    if len(raw) != n_cells:
        raise TileDecodeError(f"wrong-sized body: {len(raw)} cells, expected {n_cells}")
    return raw


@dataclass(frozen=True)
class TileLayout:
    """Square tiles of ``tile_cells`` over a ``GridSpec``; the last row/column of tiles may stick out."""

    spec: GridSpec
    tile_cells: int = DEFAULT_TILE_CELLS

    def __post_init__(self) -> None:
        if not 1 <= self.tile_cells <= MAX_TILE_CELLS:
            raise ValueError(f"tile size {self.tile_cells} is out of range 1..{MAX_TILE_CELLS}")

    @property
    def tiles_x(self) -> int:
        return -(-self.spec.cols // self.tile_cells)

    @property
    def tiles_y(self) -> int:
        return -(-self.spec.rows // self.tile_cells)

    def contains(self, tile_x: int, tile_y: int) -> bool:
        return 0 <= tile_x < self.tiles_x and 0 <= tile_y < self.tiles_y

    def bounds(self, tile_x: int, tile_y: int) -> CellBounds:
        """The tile's cells inside the grid."""
        n = self.tile_cells
        return CellBounds(tile_y * n, min((tile_y + 1) * n, self.spec.rows),
                          tile_x * n, min((tile_x + 1) * n, self.spec.cols))

    def tiles_in(self, bounds: CellBounds) -> list[tuple[int, int]]:
        """(tile x, tile y) of every tile overlapping ``bounds``, clipped to the grid."""
        inside = self.spec.clip(bounds)
        if inside.empty:
            return []
        n = self.tile_cells
        tile_rows = range(inside.row0 // n, (inside.row1 - 1) // n + 1)
        tile_cols = range(inside.col0 // n, (inside.col1 - 1) // n + 1)
        return [(tx, ty) for ty in tile_rows for tx in tile_cols]

    def extract(self, log_odds: np.ndarray, tile_x: int, tile_y: int) -> np.ndarray:
        """The tile's cells of a (rows, cols) array, padded with 0 to ``tile_cells`` square."""
        b = self.bounds(tile_x, tile_y)
        out = np.zeros((self.tile_cells, self.tile_cells), dtype=log_odds.dtype)
        out[: b.row1 - b.row0, : b.col1 - b.col0] = log_odds[b.slices]
        return out


@dataclass(frozen=True)
class Publication:
    """A tile to put on the wire and its encoded bytes."""

    tile: Tile
    payload: bytes


class TileStore:
    """Dirty tracking of one agent's own grid: which tiles to publish, with a version per tile.

    ``mark_changed`` is cheap (a set insert per touched tile); ``publish`` quantizes the dirty
    tiles and emits only those whose quantized content differs from what was last published,
    so a sweep over cells already at the clamp costs no traffic. ``min_interval_ms`` holds a
    tile back until that much sim time has passed since its last publication: successive
    sweeps over the same tile then go out as one message. Mutable by nature.
    """

    def __init__(self, grid: OccupancyGrid, source_id: int, layout: TileLayout | None = None) -> None:
        self.grid = grid
        self.source_id = source_id
        self.layout = layout or TileLayout(grid.spec)
        if self.layout.spec != grid.spec:
            raise ValueError("tile layout and grid have different specs")
        self._dirty: set[tuple[int, int]] = set()
        self._published: dict[tuple[int, int], Publication] = {}
        zero = np.zeros((self.layout.tile_cells,) * 2, dtype=np.int8)
        self._empty_tile_bytes = len(encode_tile(Tile(source_id, 0, 0, 0, 0, zero)))

    @property
    def dirty(self) -> frozenset[tuple[int, int]]:
        return frozenset(self._dirty)

    def version(self, tile_x: int, tile_y: int) -> int:
        """Last published version of a tile, 0 if never published."""
        publication = self._published.get((tile_x, tile_y))
        return publication.tile.version if publication else 0

    def mark_changed(self, bounds: CellBounds) -> None:
        self._dirty.update(self.layout.tiles_in(bounds))

    def publish(self, sim_time_ms: int, min_interval_ms: int = 0) -> list[Publication]:
        """The dirty tiles whose quantized content changed, as new versions; clears what it handled."""
        out: list[Publication] = []
        for key in sorted(self._dirty):
            previous = self._published.get(key)
            if previous is not None and sim_time_ms - previous.tile.sim_time_ms < min_interval_ms:
                continue
            self._dirty.discard(key)
            q = quantize(self.layout.extract(self.grid.log_odds, *key))
            if previous is not None and np.array_equal(previous.tile.log_odds_q, q):
                continue
            if previous is None and not q.any():
                continue
            tile = Tile(self.source_id, key[0], key[1], self.version(*key) + 1, sim_time_ms, q)
            publication = Publication(tile, encode_tile(tile))
            self._published[key] = publication
            out.append(publication)
        return out

    def published(self) -> list[Publication]:
        """The latest publication of every tile published so far (to bring a late joiner up to date)."""
        return [self._published[key] for key in sorted(self._published)]

    def whole_grid_bytes(self) -> int:
        """What sending every tile of the grid would cost now, at the last published sizes."""
        n_tiles = self.layout.tiles_x * self.layout.tiles_y
        sent = sum(len(p.payload) for p in self._published.values())
        return sent + (n_tiles - len(self._published)) * self._empty_tile_bytes


@dataclass
class TileTraffic:
    """Running totals: bytes of changed tiles published per sweep vs re-sending the whole grid per sweep.

    A mutable accumulator (one per run); ``ratio`` is the figure the benchmark reports as
    ``tile_traffic_ratio``.
    """

    sweeps: int = 0
    published_bytes: int = 0
    whole_grid_bytes: int = 0
    messages: int = 0

    def record_sweep(self, publications: Iterable[Publication], whole_grid_bytes: int) -> None:
        payloads = [len(p.payload) for p in publications]
        self.sweeps += 1
        self.messages += len(payloads)
        self.published_bytes += sum(payloads)
        self.whole_grid_bytes += whole_grid_bytes

    @property
    def ratio(self) -> float:
        return self.published_bytes / self.whole_grid_bytes if self.whole_grid_bytes else 0.0
