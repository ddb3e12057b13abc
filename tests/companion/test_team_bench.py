"""`skyscout bench team` runs end to end (router + two processes) and prints the figures it promises."""

from __future__ import annotations

import json

from companion import team_bench
from groundstation import cli


def test_bench_prints_one_json_object_with_round_trip_and_lossless_tile_throughput(capsys):
    assert cli.bench_main(["team", "--roundtrips", "20", "--tiles", "600"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {"roundtrip_ms", "tiles_per_s", "tiles_lost"} <= result.keys()
    assert 0.0 < result["roundtrip_ms"] < 100.0
    assert result["tiles_lost"] == 0 and result["receiver_drops"] == 0 and result["tiles_per_s"] > 0
    assert 1024 < result["tile_message_bytes"] < 1100  # 1 KiB raw body + the codec's header
    after_wait = result["put_after_wait_ms"]
    assert set(after_wait) == {"alone", "busy_thread_5ms", "busy_thread_0.5ms"}
    assert all(0 < ms < 1000 for ms in after_wait.values())


def test_bench_refuses_a_tile_size_that_is_not_a_square():
    assert team_bench.main(["--tile-bytes", "1000"]) == 2
