"""How fast the vehicle may fly, from how close the nearest known wall is (our policy, pure).

A route is planned through unknown cells, so the wall that ends it is often seen only on the
way: at the far end of a canyon, round a hill's shoulder. The companion then needs a reaction
time (an agent tick at 2 Hz, a command's round trip) and the vehicle a braking distance
before it turns away. At the scenario's 10 m/s that is about 6 m + 11 m, more than the 10 m
safety margin, and valley lost a UAV exactly there: flown at 10 m/s into the dead end of
a canyon 25–35 m wide. So the speed is limited to the one from which the vehicle stops within
the distance to the nearest known occupied cell (less ``buffer_m``, the half cell between a
wall cell's centre and its face, and the vehicle):

    v · reaction_s + v² / (2 · braking_m_s2) = clearance − buffer_m

The distance is to the nearest known wall ahead: within 60° of the velocity (all round while
the vehicle hovers). A flight 20 m or more short of any wall ahead is at cruise speed; an
approach to a canyon's end wall slows to 7 m/s at 12.5 m and 5 m/s at 10 m. Counting the walls
beside the flight too was rejected: the lanes run along the margins, and 6 agents on valley then
took 1314 s (one run, with a 1 s reaction and 4 m/s² braking) against 1187 ± 5 s without a
governor, their UAVs 140–500 s each below cruise.

PX4's collision prevention works the same way in position mode (MPC_ACC_HOR, CP_DIST), but not
in missions, and it sees only the sweep in hand; this governor sees the whole map and commands
the autopilot with DO_CHANGE_SPEED, which any PX4 obeys in a mission. The rejected alternative,
a speed per leg set from the leg's clearance at upload, reacts to nothing seen on the way, and
would slow for its whole length a lane that passes one wall at one point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class SpeedLimits:
    """The governor's numbers (sim time; a real vehicle's braking is its MPC_ACC_HOR or less)."""

    cruise_m_s: float
    reaction_s: float = 0.6     # an agent tick (0.5 s) and a command's round trip
    braking_m_s2: float = 4.5   # below the SITL's MPC_ACC_HOR_MAX (5): some tilt is left to steer
    buffer_m: float = 2.5       # a wall cell's face is half a cell from its centre
    min_m_s: float = 2.0        # slow enough to stop in a metre; slower only wastes time
    step_m_s: float = 1.0       # commands go out in whole steps, so a wobbling distance sends none

    def __post_init__(self) -> None:
        for name in ("cruise_m_s", "reaction_s", "braking_m_s2", "min_m_s", "step_m_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"SpeedLimits: {name} must be > 0, got {value!r}")
        if not (math.isfinite(self.buffer_m) and self.buffer_m >= 0):
            raise ValueError(f"SpeedLimits: buffer_m must be >= 0, got {self.buffer_m!r}")


def stopping_distance_m(speed_m_s: float, reaction_s: float, braking_m_s2: float) -> float:
    """How far a vehicle at ``speed_m_s`` flies while it reacts for ``reaction_s`` and then brakes."""
    return speed_m_s * reaction_s + speed_m_s * speed_m_s / (2.0 * braking_m_s2)


def stopping_speed_m_s(distance_m: float, reaction_s: float, braking_m_s2: float) -> float:
    """The largest speed that reacts for ``reaction_s`` and then stops within ``distance_m`` (0 if none)."""
    if distance_m <= 0:
        return 0.0
    if math.isinf(distance_m):
        return math.inf
    a, t = braking_m_s2, reaction_s
    return -a * t + math.sqrt(a * a * t * t + 2.0 * a * distance_m)


class SpeedGovernor:
    """The speed commanded now, and when to command another (see the module docstring).

    Slowing down happens at once; speeding up only once the wall is ``hysteresis_m`` farther than
    the new speed needs, so a clearance that hovers at a step's edge (it moves in cell steps)
    does not send a command each tick.
    """

    def __init__(self, limits: SpeedLimits, hysteresis_m: float = 2.5) -> None:
        self.limits = limits
        self.hysteresis_m = hysteresis_m
        self.speed_m_s = limits.cruise_m_s

    def allowed_m_s(self, clearance_m: float, reaction_s: float = 0.0) -> float:
        """The speed allowed at ``clearance_m`` [m] from the nearest known wall, in whole steps.

        ``reaction_s``: the companion's own latency as measured (a check's gap plus the link's lag,
        ``runtime.CheckGaps``), when it is longer than the limits' reaction time: a companion that
        falls behind its vehicle (a loaded machine at a high speed-up) must fly slower near walls,
        not into them.
        """
        limits = self.limits
        reaction_s = max(limits.reaction_s, reaction_s)
        safe = stopping_speed_m_s(clearance_m - limits.buffer_m, reaction_s, limits.braking_m_s2)
        if safe >= limits.cruise_m_s:
            return limits.cruise_m_s
        return max(math.floor(safe / limits.step_m_s) * limits.step_m_s, limits.min_m_s)

    def stopping_distance_m(self, speed_m_s: float, reaction_s: float = 0.0) -> float:
        """How far ahead [m] a vehicle at ``speed_m_s`` must know of a wall to stop short of it
        (``buffer_m`` included), when the companion reacts within ``reaction_s`` (or the limits')."""
        limits = self.limits
        reaction_s = max(limits.reaction_s, reaction_s)
        return stopping_distance_m(speed_m_s, reaction_s, limits.braking_m_s2) + limits.buffer_m

    def update(self, clearance_m: float, reaction_s: float = 0.0) -> float | None:
        """The new speed to command at ``clearance_m``, or None to keep the one commanded."""
        slower = self.allowed_m_s(clearance_m, reaction_s)
        faster = self.allowed_m_s(clearance_m - self.hysteresis_m, reaction_s)
        if slower < self.speed_m_s:
            self.speed_m_s = slower
        elif faster > self.speed_m_s:
            self.speed_m_s = faster
        else:
            return None
        return self.speed_m_s
