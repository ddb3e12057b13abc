"""Landing spacing: a UAV over its base descends once no teammate below it flies through its column."""

from __future__ import annotations

from companion.landing_spacing import LandingSpacing, Mover

OWN = Mover((0.0, 0.0), 60.0, True, 0.2)


def flying(alt_m: float = 58.5, xy_m=(20.0, 0.0), speed_m_s: float = 10.0, in_air: bool = True) -> Mover:
    return Mover(xy_m, alt_m, in_air, speed_m_s)


def test_a_teammate_flying_home_below_near_the_column_holds_the_landing():
    spacing = LandingSpacing()
    assert not spacing.clear(OWN, [flying()], now_ms=0, ready=True)
    assert spacing.clear(OWN, [flying(speed_m_s=0.3)], now_ms=500, ready=True), "it hovers over its base now"


def test_teammates_above_far_away_or_on_the_ground_do_not_hold_it():
    spacing = LandingSpacing()
    assert spacing.clear(OWN, [flying(alt_m=61.5)], now_ms=0, ready=True)
    assert spacing.clear(OWN, [flying(xy_m=(200.0, 0.0))], now_ms=0, ready=True)
    assert spacing.clear(OWN, [flying(alt_m=0.0, speed_m_s=0.0, in_air=False)], now_ms=0, ready=True)


def test_the_wait_is_bounded_and_counted_from_when_the_uav_is_over_its_base():
    spacing = LandingSpacing(max_wait_ms=30_000)
    passing = [flying()]
    assert spacing.clear(OWN, passing, now_ms=0, ready=False), "not over the base: nothing to hold"
    assert not spacing.clear(OWN, passing, now_ms=10_000, ready=True)
    assert not spacing.clear(OWN, passing, now_ms=39_000, ready=True)
    assert spacing.clear(OWN, passing, now_ms=40_000, ready=True), "30 s on, it lands"
