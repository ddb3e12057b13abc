"""Battery model: rotor thrust -> electrical power -> current -> charge drawn, voltage from a 4S curve.

Power comes from momentum theory, ``P = Σ T^1.5 / sqrt(2 ρ A)`` per rotor, divided by the
rotor's figure of merit and the motor/ESC efficiency, plus a constant avionics draw. It needs
only the four thrusts, so it holds in hover, climb and cruise alike and is testable without
JSBSim. The rejected alternative, JSBSim's own brushless-motor current, assumes a fixed
14.63 V supply and knows nothing of the pack; it would tie the battery to one engine model.

The voltage is the open-circuit voltage of a 4S lithium-polymer pack as a function of the
charge left (piecewise linear through typical cell figures) minus the sag across the pack's
internal resistance. The default capacity is deliberately large — a 3.3-hour pack, far beyond
a stock F450's 3-5 Ah — so that one UAV can map a whole 2.5 km world (about 1.85 h at 10 m/s on
valley) with room for the return; its mass is not modelled. 30 Ah (2.5 h) was too small: two of
three single-UAV valley runs reached the return reserve at 6,530-6,650 s with 90 % mapped.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from functools import cached_property

AIR_DENSITY_KG_M3 = 1.225
CELLS = 4
# Open-circuit cell voltage against the fraction of charge left (typical LiPo discharge curve).
CELL_OCV_CURVE = (
    (0.0, 3.27),
    (0.05, 3.50),
    (0.10, 3.60),
    (0.20, 3.69),
    (0.40, 3.77),
    (0.60, 3.84),
    (0.80, 3.98),
    (0.90, 4.07),
    (1.0, 4.20),
)
_CURVE_X = tuple(point[0] for point in CELL_OCV_CURVE)


@dataclass(frozen=True)
class BatteryParams:
    """Pack and rotor figures."""

    capacity_mah: float = 40000.0
    internal_resistance_ohm: float = 0.015
    rotor_diameter_m: float = 0.239  # DJI 9450 propeller, 9.4 in
    figure_of_merit: float = 0.6
    drive_efficiency: float = 0.8  # motor and ESC
    avionics_power_w: float = 3.0

    @cached_property
    def ideal_power_per_thrust_w_n15(self) -> float:
        """Momentum theory's ``1 / sqrt(2 ρ A)`` [W per N^1.5], worked out once: it is on the physics path."""
        disc_area_m2 = math.pi * (self.rotor_diameter_m / 2.0) ** 2
        return 1.0 / math.sqrt(2.0 * AIR_DENSITY_KG_M3 * disc_area_m2)


@dataclass(frozen=True)
class BatteryState:
    """The pack at one instant."""

    remaining: float  # fraction of capacity left, 0..1
    voltage_v: float
    current_a: float
    consumed_mah: float
    capacity_mah: float


def full(params: BatteryParams) -> BatteryState:
    """A freshly charged pack at rest."""
    return BatteryState(1.0, pack_voltage_v(params, 1.0, 0.0), 0.0, 0.0, params.capacity_mah)


def rotor_power_w(params: BatteryParams, thrusts_n: tuple[float, ...]) -> float:
    """Electrical power [W] the rotors draw to give ``thrusts_n`` [N] each, plus the avionics."""
    thrust_sum_n15 = 0.0
    for thrust in thrusts_n:
        if thrust > 0.0:
            thrust_sum_n15 += thrust**1.5
    ideal_w = thrust_sum_n15 * params.ideal_power_per_thrust_w_n15
    return ideal_w / (params.figure_of_merit * params.drive_efficiency) + params.avionics_power_w


def pack_voltage_v(params: BatteryParams, remaining: float, current_a: float) -> float:
    """Terminal voltage [V] of the pack at ``remaining`` charge while ``current_a`` [A] flows."""
    remaining = min(max(remaining, 0.0), 1.0)
    index = min(max(bisect_right(_CURVE_X, remaining) - 1, 0), len(CELL_OCV_CURVE) - 2)
    (x0, v0), (x1, v1) = CELL_OCV_CURVE[index], CELL_OCV_CURVE[index + 1]
    cell_v = v0 + (v1 - v0) * (remaining - x0) / (x1 - x0)
    return CELLS * cell_v - current_a * params.internal_resistance_ohm


def drain(params: BatteryParams, battery: BatteryState, power_w: float, dt_s: float) -> BatteryState:
    """The pack after delivering ``power_w`` [W] for ``dt_s`` [s].

    The current is the power over the open-circuit voltage (the sag term is second order
    for this pack); an empty pack stays at zero charge and keeps its last voltage curve point.
    """
    open_circuit_v = pack_voltage_v(params, battery.remaining, 0.0)
    current_a = power_w / open_circuit_v
    consumed_mah = battery.consumed_mah + current_a * dt_s / 3.6
    remaining = max(1.0 - consumed_mah / params.capacity_mah, 0.0)
    voltage_v = pack_voltage_v(params, remaining, current_a)
    return BatteryState(remaining, voltage_v, current_a, consumed_mah, params.capacity_mah)
