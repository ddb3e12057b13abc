"""The run summary: DESIGN.md's keys in order, efficiency derived, a round trip through JSON."""

from __future__ import annotations

import json

import pytest

from groundstation.summary import SUMMARY_KEYS, Summary, SummaryError, read_summary, summary_from_dict

DESIGN_KEYS = ["world", "agents", "complete", "mapping_time_s", "coverage", "accuracy", "collisions",
               "distance_m", "team_bytes", "bound_s", "efficiency", "wall_s", "realtime_factor"]


def make_summary(**changes) -> Summary:
    values = dict(world="small", agents=3, complete=True, mapping_time_s=400.04, coverage=0.99512,
                  accuracy=0.98765, collisions=0, distance_m=(1200.04, 980.0, 1010.44), team_bytes=123_456,
                  bound_s=97.2, wall_s=55.5, realtime_factor=9.876)
    values.update(changes)
    return Summary(**values)


def test_keys_are_designs_in_order_and_efficiency_is_bound_over_time():
    data = json.loads(make_summary().to_json())
    assert list(data) == DESIGN_KEYS == list(SUMMARY_KEYS)
    assert data["efficiency"] == round(97.2 / 400.04, 3)
    assert data["distance_m"] == [1200.0, 980.0, 1010.4]
    assert data["coverage"] == 0.9951 and data["mapping_time_s"] == 400.0


def test_no_flight_means_zero_efficiency_not_a_division_error():
    assert make_summary(mapping_time_s=0.0).efficiency == 0.0


def test_an_unfinished_map_scores_no_efficiency():
    """A run stopped at its sim-time limit would otherwise score far above 1."""
    unfinished = make_summary(complete=False, mapping_time_s=40.0)
    assert unfinished.efficiency == 0.0
    assert json.loads(unfinished.to_json())["efficiency"] == 0.0


def test_round_trip_through_the_file(tmp_path):
    summary = make_summary()
    path = summary.write(tmp_path / "summary.json")
    back = read_summary(path)
    assert back.as_dict() == summary.as_dict()


@pytest.mark.parametrize(("change", "message"), [
    ({"coverage": "high"}, "coverage"),
    ({"agents": 2.5}, "agents"),
    ({"complete": 1}, "complete"),
    ({"distance_m": [1.0, "x"]}, "distance_m"),
    ({"surprise": 1}, "unknown keys"),
])
def test_a_bad_summary_names_the_key(change, message):
    data = {**make_summary().as_dict(), **change}
    with pytest.raises(SummaryError, match=message):
        summary_from_dict(data)


def test_a_missing_key_is_named():
    data = make_summary().as_dict()
    del data["team_bytes"]
    with pytest.raises(SummaryError, match="team_bytes"):
        summary_from_dict(data)


def test_a_summary_read_back_from_its_json_says_the_same_even_where_rounding_bites():
    """bound 97.16 s over 278.9 s is 0.3484 (0.348), but the file's 97.2 / 278.9 is 0.3485 (0.349)."""
    summary = Summary(world="small", agents=3, complete=True, mapping_time_s=278.9, coverage=0.99912,
                      accuracy=0.99691, collisions=0, distance_m=(1.0, 2.0, 3.0), team_bytes=10,
                      bound_s=97.16, wall_s=20.04, realtime_factor=15.0)
    assert summary_from_dict(json.loads(summary.to_json())).as_dict() == summary.as_dict()
