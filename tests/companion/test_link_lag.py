"""TIMESYNC probes of how far the autopilot runs ahead of the companion's view (companion.link_lag)."""

from __future__ import annotations

import pytest

from companion.link_lag import NS_PER_MS, LagProbes
from companion.mavlink_convert import TelemetryError, timesync_from_fields


def test_a_request_goes_out_once_a_period_of_the_view_and_its_answer_gives_the_lag():
    probes = LagProbes(period_ms=1_000)
    ts1 = probes.request(5_000)
    assert ts1 is not None and ts1 // NS_PER_MS == 5_000, "ts1 is the view's clock in ns"
    assert probes.request(5_400) is None, "not due yet"
    assert probes.answer(tc1_ns=5_750 * NS_PER_MS + 3, ts1_ns=ts1) == 750
    assert probes.latest_ms == 750
    assert probes.answer(tc1_ns=5_750 * NS_PER_MS, ts1_ns=ts1) is None, "one answer per request"


def test_answers_to_others_and_requests_are_not_measurements():
    probes = LagProbes()
    ts1 = probes.request(1_000)
    assert probes.answer(tc1_ns=2_000 * NS_PER_MS, ts1_ns=123_456_789) is None, "MAVSDK's own exchange"
    assert probes.answer(tc1_ns=0, ts1_ns=ts1) is None, "a request from the far end, not an answer"
    assert probes.answered == 0 and probes.latest_ms == 0
    assert probes.answer(tc1_ns=1_200 * NS_PER_MS, ts1_ns=ts1) == 200, "our request is still awaited"


def test_requests_in_the_same_ms_are_told_apart():
    probes = LagProbes(period_ms=0)
    first, second = probes.request(1_000), probes.request(1_000)
    assert first != second, "the ns below the view's whole ms"
    assert probes.answer(1_900 * NS_PER_MS, second) == 900
    assert probes.answer(1_100 * NS_PER_MS, first) == 100


def test_the_latest_answer_is_the_lag_and_the_longest_is_kept_for_the_log():
    probes = LagProbes(period_ms=1_000)
    for view_ms, lag_ms in ((1_000, 100), (2_000, 2_400), (3_000, 100)):
        probes.answer((view_ms + lag_ms) * NS_PER_MS, probes.request(view_ms))
    assert (probes.latest_ms, probes.longest_ms, probes.answered) == (100, 2_400, 3)
    late = probes.request(4_000)
    assert probes.answer(4_000 * NS_PER_MS - 5, late) == 0, "a clock a hair behind the view is no lag"


def test_an_unanswered_request_is_dropped_and_a_reboot_restarts_the_period():
    probes = LagProbes(period_ms=1_000)
    lost = probes.request(1_000)
    probes.request(20_000)
    assert probes.answer(21_000 * NS_PER_MS, lost) is None, "too old: a lost answer is a lost measurement"
    assert probes.request(300) is not None, "the autopilot's clock restarted"


def test_timesync_fields_must_be_whole_numbers():
    assert timesync_from_fields({"tc1": 5, "ts1": 7}) == (5, 7)
    with pytest.raises(TelemetryError, match="TIMESYNC"):
        timesync_from_fields({"tc1": 5.0, "ts1": 7})
    with pytest.raises(TelemetryError, match="TIMESYNC"):
        timesync_from_fields({"tc1": 5})
