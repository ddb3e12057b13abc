"""Collision rules of the world: obstacles, hard touchdowns, vehicles too close (pure).

A vehicle crashes when it is inside a cell whose top (terrain or building) is above its
altitude, when it touches down faster than a landing gear takes, or when it comes within a
rotor span of another vehicle. The world process applies the verdicts (freeze the physics,
tell the autopilot, send a CRITICAL STATUSTEXT); this module only decides, on positions in
the world NED frame, so it is tested without physics or sockets. Crashed vehicles are out of
the game: they neither crash again nor take others down with them (the rejected alternative,
wrecks as obstacles, would need wreck geometry and punish a teammate for an accident).

Ground contact itself is physical (JSBSim is fed the ground height), so a vehicle resting on
the ground sits at the top of its cell; ``OBSTACLE_MARGIN_M`` keeps it from counting as inside.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from sitl.state import VehicleState

OBSTACLE_MARGIN_M = 0.5  # how far below a cell's top a vehicle must be to count as inside it
HARD_TOUCHDOWN_M_S = 3.0  # vertical speed at ground contact that breaks the vehicle
VEHICLE_SEPARATION_M = 1.0  # closer than this (3-D) and two quadrotors' rotors meet


class CollisionKind(Enum):
    OBSTACLE = "obstacle"
    HARD_TOUCHDOWN = "hard touchdown"
    VEHICLE = "vehicle"


@dataclass(frozen=True)
class Collision:
    """One vehicle's crash: which (index into the states given), why, and a text for STATUSTEXT."""

    vehicle: int
    kind: CollisionKind
    text: str


def check_collisions(
    states: Sequence[VehicleState],
    previous: Sequence[VehicleState],
    active: Sequence[bool],
    tops_m: Sequence[float],
) -> list[Collision]:
    """Crashes of this step; ``previous`` are the states one step earlier (touchdown speed).

    ``tops_m[i]`` is the world's terrain-or-building top [m above origin] of the cell vehicle i
    is in now (``World.heights_at_xy``); states are world NED.
    """
    crashes: list[Collision] = []
    crashed: set[int] = set()
    for i, (state, before) in enumerate(zip(states, previous, strict=True)):
        if not active[i]:
            continue
        alt_m = -state.position_ned_m[2]
        top_m = tops_m[i]
        if top_m - alt_m > OBSTACLE_MARGIN_M:
            crashes.append(Collision(i, CollisionKind.OBSTACLE, f"crashed into obstacle (top {top_m:.0f} m)"))
            crashed.add(i)
            continue
        if not state.on_ground or before.on_ground:
            continue  # no touchdown this step
        sink_m_s = max(before.velocity_ned_m_s[2], state.velocity_ned_m_s[2])
        if sink_m_s > HARD_TOUCHDOWN_M_S:
            crashes.append(
                Collision(i, CollisionKind.HARD_TOUCHDOWN, f"hard touchdown at {sink_m_s:.1f} m/s")
            )
            crashed.add(i)
    flying = [(i, *states[i].position_ned_m) for i in range(len(states)) if active[i]]
    separation_m, separation2_m2 = VEHICLE_SEPARATION_M, VEHICLE_SEPARATION_M**2
    for n, (i, a_north_m, a_east_m, a_down_m) in enumerate(flying):
        for j, b_north_m, b_east_m, b_down_m in flying[n + 1 :]:
            dn = a_north_m - b_north_m
            if dn >= separation_m or dn <= -separation_m:  # the usual case: apart along north alone
                continue
            de, dd = a_east_m - b_east_m, a_down_m - b_down_m
            if dn * dn + de * de + dd * dd < separation2_m2:
                for k, other in ((i, j), (j, i)):
                    if k not in crashed:
                        crashes.append(
                            Collision(k, CollisionKind.VEHICLE, f"collided with vehicle {other + 1}")
                        )
                        crashed.add(k)
    return crashes
