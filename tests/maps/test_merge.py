import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from maps.grid import CellBounds, GridSpec, LogOddsClamp, OccupancyGrid
from maps.merge import EvidenceStore, Receipt, TileRejected, odds_product_merge
from maps.tiles import LOG_ODDS_STEP, Tile, TileLayout, decode_tile, encode_tile

SPEC = GridSpec(rows=40, cols=40, resolution_m=5.0)
LAYOUT = TileLayout(SPEC, 16)          # 3 × 3 tiles, the last ones partial
WIDE = LogOddsClamp(-20.0, 20.0)       # wide enough that sums are not clipped in these tests


def _tile(source, tx, ty, version, sim_ms, value):
    q = np.full((16, 16), value, dtype=np.int8)
    return Tile(source, tx, ty, version, sim_ms, q)


def _store(own_id=0, clamp=WIDE):
    return EvidenceStore(OccupancyGrid(SPEC), own_id, LAYOUT, clamp)


def test_thesis_example_0_9_and_0_3_merge_to_about_0_794():
    assert odds_product_merge(0.9, 0.3) == pytest.approx(0.794, abs=5e-4)
    assert odds_product_merge(0.5, 0.3) == pytest.approx(0.3)
    assert np.allclose(odds_product_merge(np.array([0.9, 0.2]), 0.3), [0.7941, 0.0968], atol=1e-4)
    with pytest.raises(ValueError, match="open interval"):
        odds_product_merge(1.0, 0.3)


def test_store_sum_of_log_odds_is_the_odds_product():
    store = _store()
    p_own, p_other = 0.9, 0.3
    store.own.log_odds[:] = np.log(p_own / (1 - p_own))
    store.refresh_own(CellBounds(0, 40, 0, 40))
    q = round(np.log(p_other / (1 - p_other)) / LOG_ODDS_STEP)
    assert store.receive(_tile(1, 0, 0, 1, 10, q)) is Receipt.APPLIED
    p_merged = store.merged.probability()[5, 5]
    assert p_merged == pytest.approx(odds_product_merge(p_own, p_other), abs=5e-3)
    assert store.merged.probability()[20, 20] == pytest.approx(p_own)


def test_duplicate_stale_and_own_tiles_change_nothing():
    store = _store(own_id=2)
    assert store.receive(_tile(1, 1, 1, 2, 200, -20)) is Receipt.APPLIED
    before = store.merged.log_odds.copy()
    assert store.receive(decode_tile(encode_tile(_tile(1, 1, 1, 2, 200, -20)))) is Receipt.DUPLICATE
    assert store.receive(_tile(1, 1, 1, 1, 100, -10)) is Receipt.STALE
    assert store.receive(_tile(2, 1, 1, 9, 900, 50)) is Receipt.OWN_SOURCE
    assert np.array_equal(store.merged.log_odds, before)
    assert store.merged.log_odds[20, 20] == pytest.approx(-20 * LOG_ODDS_STEP)
    assert store.sources == {1}


def test_an_observer_store_merges_every_source_including_id_zero():
    store = EvidenceStore(OccupancyGrid(SPEC), None, LAYOUT, WIDE)
    for source_id in (0, 1, 2):
        assert store.receive(_tile(source_id, 1, 1, 1, 100, -10)) is Receipt.APPLIED
    assert store.sources == {0, 1, 2}
    assert store.merged.log_odds[20, 20] == pytest.approx(-30 * LOG_ODDS_STEP)


def test_newer_tile_replaces_rather_than_adds():
    store = _store()
    store.receive(_tile(1, 0, 0, 1, 100, -13))
    store.receive(_tile(1, 0, 0, 2, 200, -26))
    assert store.merged.log_odds[0, 0] == pytest.approx(-26 * LOG_ODDS_STEP)
    assert store.latest(1, 0, 0).version == 2


def test_a_restarted_sender_with_later_sim_time_replaces_its_old_evidence():
    store = _store()
    store.receive(_tile(1, 0, 0, 40, 10_000, -60))
    assert store.receive(_tile(1, 0, 0, 1, 20_000, -13)) is Receipt.APPLIED
    assert store.merged.log_odds[3, 3] == pytest.approx(-13 * LOG_ODDS_STEP)


def test_a_restarted_receiver_hearing_everything_again_ends_where_it_was():
    tiles = [_tile(1, 0, 0, 1, 100, -13), _tile(1, 0, 0, 2, 200, -26), _tile(3, 0, 0, 1, 150, 27)]
    first = _store()
    for tile in tiles + tiles:
        first.receive(tile)
    restarted = _store()
    for tile in reversed(tiles):
        restarted.receive(tile)
    assert np.array_equal(first.merged.log_odds, restarted.merged.log_odds)
    assert first.merged.log_odds[0, 0] == pytest.approx(1 * LOG_ODDS_STEP)


def test_merged_is_clamped_and_own_updates_refresh_only_their_window():
    store = _store(clamp=LogOddsClamp(-2.0, 3.5))
    store.receive(_tile(1, 0, 0, 1, 1, -127))
    assert store.merged.log_odds[0, 0] == pytest.approx(-2.0)
    store.own.log_odds[30:, 30:] = 1.0
    store.refresh_own(CellBounds(30, 35, 30, 35))
    assert store.merged.log_odds[32, 32] == 1.0 and store.merged.log_odds[37, 37] == 0.0


def test_tiles_that_do_not_fit_the_grid_are_rejected():
    store = _store()
    with pytest.raises(TileRejected, match="outside"):
        store.receive(_tile(1, 3, 0, 1, 1, 5))
    with pytest.raises(TileRejected, match="cells a side"):
        store.receive(Tile(1, 0, 0, 1, 1, np.zeros((32, 32), dtype=np.int8)))


_tiles = st.builds(
    _tile,
    source=st.integers(1, 3), tx=st.integers(0, 2), ty=st.integers(0, 2),
    version=st.integers(1, 4), sim_ms=st.sampled_from([0, 100, 200]), value=st.integers(-127, 127),
)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(_tiles, max_size=25), st.randoms(use_true_random=False))
def test_merge_is_commutative_and_idempotent(tiles, rnd):
    in_order = _store()
    for tile in tiles:
        in_order.receive(tile)
    shuffled_twice = _store()
    replay = tiles + tiles
    rnd.shuffle(replay)
    for tile in replay:
        shuffled_twice.receive(tile)
    assert np.array_equal(in_order.merged.log_odds, shuffled_twice.merged.log_odds)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(st.lists(_tiles, max_size=25))
def test_merged_equals_sum_of_each_sources_newest_tile(tiles):
    store = _store()
    for tile in tiles:
        store.receive(tile)
    expected = np.zeros((48, 48), dtype=np.float64)
    newest: dict = {}
    for tile in tiles:
        key = (tile.source_id, tile.tile_x, tile.tile_y)
        rank = (tile.sim_time_ms, tile.version, tile.log_odds_q.tobytes())
        if key not in newest or rank > newest[key][0]:
            newest[key] = (rank, tile)
    for _, tile in newest.values():
        r0, c0 = tile.tile_y * 16, tile.tile_x * 16
        expected[r0:r0 + 16, c0:c0 + 16] += tile.log_odds()
    assert np.allclose(store.merged.log_odds, expected[:40, :40], atol=1e-5)
