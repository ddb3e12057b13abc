"""The battery model: drain with thrust, a 4S voltage curve, the default pack's endurance."""

from sitl import energy
from sitl.control import GRAVITY_M_S2
from sitl.energy import BatteryParams

PARAMS = BatteryParams()
F450_MASS_KG = 1.4
HOVER_THRUSTS_N = (F450_MASS_KG * GRAVITY_M_S2 / 4,) * 4


def drain_for(thrusts_n, duration_s, dt_s=1.0):
    battery = energy.full(PARAMS)
    power_w = energy.rotor_power_w(PARAMS, thrusts_n)
    for _ in range(round(duration_s / dt_s)):
        battery = energy.drain(PARAMS, battery, power_w, dt_s)
    return battery


def test_more_thrust_drains_faster():
    hover = drain_for(HOVER_THRUSTS_N, 600.0)
    climb = drain_for(tuple(1.5 * t for t in HOVER_THRUSTS_N), 600.0)
    assert climb.consumed_mah > 1.5 * hover.consumed_mah  # power grows as thrust^1.5
    assert climb.remaining < hover.remaining < 1.0
    assert climb.current_a > hover.current_a > 0.0


def test_hover_power_is_that_of_a_real_f450():
    assert 120.0 < energy.rotor_power_w(PARAMS, HOVER_THRUSTS_N) < 220.0


def test_voltage_follows_a_4s_curve_and_sags_under_load():
    assert abs(energy.full(PARAMS).voltage_v - 16.8) < 1e-9
    assert abs(energy.pack_voltage_v(PARAMS, 0.0, 0.0) - 13.08) < 1e-9
    half = energy.pack_voltage_v(PARAMS, 0.5, 0.0)
    assert 14.8 < half < 15.6
    assert energy.pack_voltage_v(PARAMS, 0.5, 20.0) < half


def test_default_pack_hovers_about_three_and_a_third_hours_before_the_last_tenth():
    battery = energy.full(PARAMS)
    power_w = energy.rotor_power_w(PARAMS, HOVER_THRUSTS_N)
    seconds = 0
    while battery.remaining > 0.1:
        battery = energy.drain(PARAMS, battery, power_w, 10.0)
        seconds += 10
    assert 3.1 * 3600 < seconds < 3.6 * 3600
    assert battery.capacity_mah == PARAMS.capacity_mah


def test_an_empty_pack_stays_empty():
    battery = energy.drain(PARAMS, energy.full(PARAMS), 1e6, 3600.0)
    assert battery.remaining == 0.0
