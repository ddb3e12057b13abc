"""When a UAV may leave its take-off column: the fact ``launch_clear`` (our policy, pure).

The team cruises in altitude layers 1.5 m apart (``Scenario.cruise_altitude_m``) and the SITL's
collision rule is 1 m in 3-D, so two crossing routes pass each other vertically, but only once
both vehicles are at their layers. The vehicles take off from bases 5 m apart, and a climb passes
up through the layers below its own: a UAV that left its base at its layer over a teammate's base
while that teammate was still climbing met it there (valley, 6 agents: one companion started 6 s
late, and its neighbour flew over its base as it climbed through the neighbour's layer).

So a UAV with a teammate in the air within ``clearance_m`` leaves (enters Explore or
AwaitFrontier) only when both have reached their layers within ``tolerance_m``. A teammate on the
ground does not hold it: its climb begins after the UAV has left (30 m takes 3 s at 10 m/s, a
climb to cruise 20 s). ``max_wait_ms`` bounds the wait, so that a vehicle hovering a little off
its layer (or a teammate's stale state) cannot hold the mission.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.bounded_wait import BoundedWait


@dataclass(frozen=True)
class Climber:
    """A vehicle near the bases: where it is, its altitude and its layer (both above the origin)."""

    xy_m: tuple[float, float]
    alt_m: float
    layer_m: float
    in_air: bool

    @property
    def at_layer(self) -> bool:
        return self.alt_m >= self.layer_m - LAYER_TOLERANCE_M


LAYER_TOLERANCE_M = 0.5
"""How close below its layer a vehicle counts as at it: under half the layers' 1.5 m spacing."""


@dataclass
class LaunchSpacing:
    """``launch_clear`` for one UAV, with the wait's bound (sim ms)."""

    clearance_m: float = 30.0
    max_wait_ms: int = 15_000

    def __post_init__(self) -> None:
        self._wait = BoundedWait(self.max_wait_ms)

    def clear(self, own: Climber, teammates: list[Climber], now_ms: int, ready: bool) -> bool:
        """May the UAV leave its column now (see the module docstring)?

        ``ready``: the UAV would leave but for this (in the air, at the mission's cruise altitude);
        the wait is counted from then.
        """
        near = [mate for mate in teammates
                if mate.in_air and math.dist(mate.xy_m, own.xy_m) < self.clearance_m]
        at_layers = own.at_layer and all(mate.at_layer for mate in near)
        return self._wait.passes(ready and bool(near) and not at_layers, now_ms)
