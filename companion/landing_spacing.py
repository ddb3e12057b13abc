"""When a UAV over its base may descend: the fact ``land_clear`` (our policy, pure).

The team cruises in altitude layers 1.5 m apart and the SITL's collision rule is 1 m in 3-D, so
a UAV descending over its base is safe from the teammates above it and from those hovering or
descending over their own bases (5 m apart), but not from one that flies through its column at
a layer it descends through. When the team is done they all come home at once: in a clean-clone
CI run (a fresh 2-agent hills world) agent 0 began to land over its base 0.6 s before agent 1,
flying home at the layer 1.5 m below, crossed its column; both crashed after the team's done.

So a UAV over its base starts to descend only when no teammate in the air, not above it, moves
faster than a hover within ``clearance_m``: a descent through the team's layers (six agents: 7.5 m
at 1.5 m/s, 5 s) is 50 m of flight at the cruise speed. ``max_wait_ms`` bounds the wait, so that a
teammate's stale state cannot keep a UAV in the air. The sibling rule for the climb out of the
column is ``companion.launch_spacing``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.bounded_wait import BoundedWait

HOVER_M_S = 1.0
"""Below this ground speed a teammate is holding or descending over a base, not crossing."""


@dataclass(frozen=True)
class Mover:
    """A vehicle near a base: where it is, its altitude above the origin, its ground speed."""

    xy_m: tuple[float, float]
    alt_m: float
    in_air: bool
    ground_speed_m_s: float


@dataclass
class LandingSpacing:
    """``land_clear`` for one UAV, with the wait's bound (sim ms)."""

    clearance_m: float = 60.0
    max_wait_ms: int = 30_000

    def __post_init__(self) -> None:
        self._wait = BoundedWait(self.max_wait_ms)

    def clear(self, own: Mover, teammates: list[Mover], now_ms: int, ready: bool) -> bool:
        """May the UAV start its descent now (see the module docstring)?

        ``ready``: the UAV would land but for this (in the air over its base); the wait is
        counted from then.
        """
        crossing = [mate for mate in teammates
                    if mate.in_air and mate.alt_m < own.alt_m + 1.0 and mate.ground_speed_m_s > HOVER_M_S
                    and math.dist(mate.xy_m, own.xy_m) < self.clearance_m]
        return self._wait.passes(ready and bool(crossing), now_ms)
