import struct
import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from maps.grid import CellBounds, GridSpec, OccupancyGrid
from maps.tiles import (
    HEADER,
    LOG_ODDS_STEP,
    Tile,
    TileDecodeError,
    TileLayout,
    TileStore,
    TileTraffic,
    decode_tile,
    dequantize,
    encode_tile,
    quantize,
)


def _tile(q=None, **overrides):
    fields = dict(source_id=3, tile_x=2, tile_y=5, version=7, sim_time_ms=123_456)
    fields.update(overrides)
    if q is None:
        q = np.zeros((32, 32), dtype=np.int8)
        q[4:9, 2:30] = -12
        q[10, :] = 27
    return Tile(log_odds_q=q, **fields)


def _reheader(data: bytes, **changes) -> bytes:
    """Rewrite header fields and fix the CRC, so that only the named fault remains."""
    names = ["magic", "version", "encoding", "cells", "source", "tx", "ty", "tile_version", "sim_ms",
             "body_len"]
    values = dict(zip(names, HEADER.unpack_from(data)[:-1], strict=True))
    values.update(changes)
    body = data[HEADER.size:]
    head = HEADER.pack(*values.values(), 0)[:-4]
    return head + struct.pack("<I", zlib.crc32(body, zlib.crc32(head))) + body


def test_round_trip_keeps_every_field():
    tile = _tile()
    back = decode_tile(encode_tile(tile))
    assert (back.source_id, back.tile_x, back.tile_y, back.version, back.sim_time_ms) == (3, 2, 5, 7, 123_456)
    assert np.array_equal(back.log_odds_q, tile.log_odds_q)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(st.binary(min_size=32 * 32, max_size=32 * 32), st.integers(0, 2**63 - 1))
def test_round_trip_of_any_body_including_incompressible(raw, sim_ms):
    q = np.frombuffer(raw, dtype=np.int8).reshape(32, 32).copy()
    q[q == -128] = -127
    back = decode_tile(encode_tile(_tile(q, sim_time_ms=sim_ms)))
    assert np.array_equal(back.log_odds_q, q) and back.sim_time_ms == sim_ms


def test_quantization_step_and_saturation():
    q = quantize(np.array([0.0, LOG_ODDS_STEP, -0.4, 100.0, -100.0]))
    assert list(q) == [0, 1, -13, 127, -127]
    assert np.allclose(dequantize(q)[:3], [0.0, LOG_ODDS_STEP, -0.40625])
    with pytest.raises(ValueError, match="NaN"):
        quantize(np.array([np.nan]))


@pytest.mark.parametrize(("data_of", "message"), [
    (lambda d: d[:10], "truncated header"),
    (lambda d: d[:-3], "truncated body"),
    (lambda d: d + b"\0", "trailing bytes"),
    (lambda d: b"XXXX" + d[4:], "bad magic"),
    (lambda d: _reheader(d, version=2), "future tile format version 2"),
    (lambda d: _reheader(d, version=0), "unknown tile format version 0"),
    (lambda d: _reheader(d, encoding=9), "unknown body encoding 9"),
    (lambda d: _reheader(d, cells=0), "tile size 0"),
    (lambda d: _reheader(d, cells=16), "wrong-sized body"),
    (lambda d: _reheader(d, body_len=1 << 30), "oversized body"),
    (lambda d: _reheader(d, sim_ms=-5), "sim time ms -5"),
    (lambda d: d[:-1] + bytes([d[-1] ^ 0x40]), "CRC mismatch"),
])
def test_malformed_tiles_are_rejected_with_a_named_fault(data_of, message):
    with pytest.raises(TileDecodeError, match=message):
        decode_tile(data_of(encode_tile(_tile())))


def test_a_corrupt_zlib_body_with_a_good_crc_is_rejected():
    data = encode_tile(_tile())
    body = b"\x78\x9c" + bytes(20)
    assert "corrupt zlib" in _error(_reheader(data[:HEADER.size] + body, body_len=len(body)))


def test_a_body_holding_minus_128_is_out_of_range():
    raw = bytes([0x80]) * (32 * 32)
    data = encode_tile(_tile())
    assert "-128" in _error(_reheader(data[:HEADER.size] + raw, encoding=0, body_len=len(raw)))


def _error(data: bytes) -> str:
    with pytest.raises(TileDecodeError) as info:
        decode_tile(data)
    return str(info.value)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.data())
def test_fuzzed_bytes_never_decode_to_a_wrong_tile(data):
    good = encode_tile(_tile())
    fuzzed = bytearray(good)
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(fuzzed) - 1))
        fuzzed[i] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(fuzzed)))
    fuzzed = bytes(fuzzed[:cut])
    if fuzzed == good:
        return
    with pytest.raises(TileDecodeError):
        decode_tile(fuzzed)


@settings(deadline=None, derandomize=True)
@given(st.binary(max_size=200))
def test_random_bytes_raise_only_tile_decode_errors(blob):
    with pytest.raises(TileDecodeError):
        decode_tile(blob)


def test_layout_covers_a_grid_with_partial_edge_tiles():
    layout = TileLayout(GridSpec(100, 70, 5.0), 32)
    assert (layout.tiles_x, layout.tiles_y) == (3, 4)
    assert layout.bounds(2, 3) == CellBounds(96, 100, 64, 70)
    assert layout.tiles_in(CellBounds(30, 34, -5, 40)) == [(0, 0), (1, 0), (0, 1), (1, 1)]
    assert layout.tiles_in(CellBounds(200, 210, 0, 5)) == []
    log_odds = np.ones((100, 70), dtype=np.float32)
    edge = layout.extract(log_odds, 2, 3)
    assert edge.shape == (32, 32) and edge[:4, :6].all() and not edge[4:, :].any() and not edge[:, 6:].any()


def test_store_publishes_only_changed_tiles_with_increasing_versions():
    grid = OccupancyGrid(GridSpec(64, 64, 5.0))
    store = TileStore(grid, source_id=1)
    grid.log_odds[3:5, 40:42] = -0.4
    store.mark_changed(CellBounds(3, 5, 40, 42))
    store.mark_changed(CellBounds(40, 41, 0, 1))          # marked, but nothing changed there
    first = store.publish(sim_time_ms=1000)
    assert [(p.tile.tile_x, p.tile.tile_y, p.tile.version) for p in first] == [(1, 0, 1)]
    assert decode_tile(first[0].payload).version == 1 and not store.dirty
    grid.log_odds[3, 40] = -0.401                          # below one quantization step: not news
    store.mark_changed(CellBounds(3, 4, 40, 41))
    assert store.publish(sim_time_ms=2000) == []
    grid.log_odds[3, 40] = -0.8
    store.mark_changed(CellBounds(3, 4, 40, 41))
    second = store.publish(sim_time_ms=3000)
    assert [p.tile.version for p in second] == [2] and store.version(1, 0) == 2
    assert [p.tile.version for p in store.published()] == [2]


def test_min_interval_holds_a_tile_back_and_sends_it_later_once():
    grid = OccupancyGrid(GridSpec(32, 32, 5.0))
    store = TileStore(grid, source_id=0)
    for t_ms, value in ((0, -0.4), (500, -0.8), (900, -1.2)):
        grid.log_odds[0, 0] = value
        store.mark_changed(CellBounds(0, 1, 0, 1))
        published = store.publish(t_ms, min_interval_ms=1000)
        assert len(published) == (1 if t_ms == 0 else 0)
    later = store.publish(1000, min_interval_ms=1000)
    assert len(later) == 1 and later[0].tile.log_odds()[0, 0] == pytest.approx(-1.1875)


def test_traffic_ratio_of_one_changed_tile_in_a_grid():
    grid = OccupancyGrid(GridSpec(128, 128, 5.0))
    store = TileStore(grid, source_id=0)
    traffic = TileTraffic()
    grid.log_odds[:20, :20] = -1.0
    store.mark_changed(CellBounds(0, 20, 0, 20))
    traffic.record_sweep(store.publish(0), store.whole_grid_bytes())
    traffic.record_sweep(store.publish(100), store.whole_grid_bytes())
    assert traffic.sweeps == 2 and traffic.messages == 1
    assert 0.0 < traffic.ratio < 1.0 / 16


def _ranges_to_walls(xy, width_m, height_m, max_range_m=60.0):
    """Ranges [m] of 72 north-clockwise sectors from ``xy`` to the walls of a ``width × height`` box."""
    bearing = np.radians(np.arange(72) * 5.0)
    dx, dy = np.sin(bearing), -np.cos(bearing)
    with np.errstate(divide="ignore"):
        to_x = np.where(dx > 0, (width_m - xy[0]) / dx, np.where(dx < 0, -xy[0] / dx, np.inf))
        to_y = np.where(dy > 0, (height_m - xy[1]) / dy, np.where(dy < 0, -xy[1] / dy, np.inf))
    r = np.minimum(to_x, to_y) - 1e-6
    return np.where(r < max_range_m, r, np.inf)


def test_a_lawnmower_run_publishes_a_small_fraction_of_resending_the_grid():
    from maps.sensor_model import SensorModel, integrate_sweep

    # A 128 × 128 grid has only 16 tiles, so a sweep touching 1-4 of them is a large share of
    # the grid: tiles go out at most once per second of sim time (a sweep is every 0.2 s).
    spec = GridSpec(128, 128, 5.0)
    grid = OccupancyGrid(spec)
    store = TileStore(grid, source_id=0)
    every_sweep, per_second = TileTraffic(), TileTraffic()
    eager = TileStore(OccupancyGrid(spec), source_id=0)
    model = SensorModel()
    t_ms = 0
    for lane, y in enumerate(np.arange(50.0, 640.0, 100.0)):
        xs = np.arange(5.0, 635.0, 2.0)
        for x in xs[::-1] if lane % 2 else xs:
            t_ms += 200                                           # 10 m/s, a sweep every 2 m
            ranges = _ranges_to_walls((x, y), 640.0, 640.0)
            store.mark_changed(integrate_sweep(grid, model, (x, y), ranges))
            per_second.record_sweep(store.publish(t_ms, min_interval_ms=1000), store.whole_grid_bytes())
            eager.mark_changed(integrate_sweep(eager.grid, model, (x, y), ranges))
            every_sweep.record_sweep(eager.publish(t_ms), eager.whole_grid_bytes())
    store.publish(t_ms + 1000, min_interval_ms=1000)
    assert (grid.classify() != 0).mean() > 0.95
    assert np.array_equal(quantize(grid.log_odds), quantize(eager.grid.log_odds))
    assert per_second.ratio < 0.05 < every_sweep.ratio
    assert store.whole_grid_bytes() == sum(len(encode_tile(p.tile)) for p in store.published())
