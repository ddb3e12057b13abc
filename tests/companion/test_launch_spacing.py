"""Launch spacing: a UAV leaves its take-off column once it and the teammates near it are at their layers."""

from __future__ import annotations

from companion.launch_spacing import Climber, LaunchSpacing

LAYER_M = 60.0


def climbing(alt_m: float, xy_m=(5.0, 0.0), layer_m=LAYER_M - 1.5, in_air=True) -> Climber:
    return Climber(xy_m, alt_m, layer_m, in_air)


OWN_AT_LAYER = Climber((0.0, 0.0), LAYER_M, LAYER_M, True)


def test_a_teammate_still_climbing_beside_the_column_holds_the_uav():
    spacing = LaunchSpacing()
    assert not spacing.clear(OWN_AT_LAYER, [climbing(50.0)], now_ms=0, ready=True)
    assert spacing.clear(OWN_AT_LAYER, [climbing(LAYER_M - 1.6)], now_ms=500, ready=True), "at its layer"


def test_the_uav_itself_below_its_layer_waits_while_a_teammate_is_near():
    spacing = LaunchSpacing()
    low = Climber((0.0, 0.0), LAYER_M - 2.0, LAYER_M, True)  # at the mission's "at altitude", 2 m short
    assert not spacing.clear(low, [climbing(LAYER_M - 1.5)], now_ms=0, ready=True)
    assert spacing.clear(low, [], now_ms=0, ready=True), "alone, nobody to meet"


def test_teammates_far_away_or_on_the_ground_do_not_hold_it():
    spacing = LaunchSpacing()
    assert spacing.clear(OWN_AT_LAYER, [climbing(20.0, xy_m=(100.0, 0.0))], now_ms=0, ready=True)
    assert spacing.clear(OWN_AT_LAYER, [climbing(0.0, in_air=False)], now_ms=0, ready=True)


def test_the_wait_is_bounded_and_counted_from_when_the_uav_is_ready():
    spacing = LaunchSpacing(max_wait_ms=15_000)
    stuck = [climbing(50.0)]
    assert spacing.clear(OWN_AT_LAYER, stuck, now_ms=0, ready=False), "not ready: the altitude gate holds it"
    assert not spacing.clear(OWN_AT_LAYER, stuck, now_ms=10_000, ready=True)
    assert not spacing.clear(OWN_AT_LAYER, stuck, now_ms=24_000, ready=True)
    assert spacing.clear(OWN_AT_LAYER, stuck, now_ms=25_000, ready=True), "15 s on, it goes"
