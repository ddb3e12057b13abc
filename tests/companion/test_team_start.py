"""companion/team_start.py: the take-off waits for the team on the link, within a bound."""

from __future__ import annotations

from companion.team_start import TeamStart


def test_a_uav_takes_off_once_every_teammate_is_on_the_link():
    start = TeamStart(frozenset({1, 2}), max_wait_ms=60_000)
    assert not start.ready({1}, in_air=False, now_ms=1_000)
    assert start.ready({1, 2}, in_air=False, now_ms=2_000)


def test_a_teammate_that_never_comes_up_holds_the_team_no_longer_than_the_bound():
    start = TeamStart(frozenset({1}), max_wait_ms=60_000)
    assert not start.ready(set(), in_air=False, now_ms=5_000)
    assert not start.ready(set(), in_air=False, now_ms=64_999)
    assert start.ready(set(), in_air=False, now_ms=65_000), "counted from the first check"


def test_a_lone_uav_and_one_in_the_air_do_not_wait():
    assert TeamStart(frozenset()).ready(set(), in_air=False, now_ms=0)
    assert TeamStart(frozenset({1, 2})).ready(set(), in_air=True, now_ms=0)
