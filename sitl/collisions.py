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

import numpy as np

from sitl.state import VehicleState

OBSTACLE_MARGIN_M = 0.5  # how far below a cell's top a vehicle must be to count as inside it
HARD_TOUCHDOWN_M_S = 3.0  # vertical speed at ground contact that breaks the vehicle
VEHICLE_SEPARATION_M = 1.0  # closer than this (3-D) and two quadrotors' rotors meet


class HeightField:
    """Fast scalar lookups of a world's ground and top heights [m above origin] in the world frame.

    ``World.top_height_at_xy`` goes through numpy for one point (about 10 µs); the world
    process asks twice per vehicle per physics step, so this keeps the rows as Python lists
    (about 0.3 µs). Outside the image the nearest edge pixel answers, as in ``World``.
    """

    def __init__(self, ground_height_m: np.ndarray, top_height_m: np.ndarray, cell_size_m: float) -> None:
        self._ground = ground_height_m.ravel().tolist()
        self._top = top_height_m.ravel().tolist()
        self._rows, self._cols = top_height_m.shape
        self._inv_cell = 1.0 / cell_size_m

    def _index(self, x_m: float, y_m: float) -> int:
        # int() truncates towards zero, which differs from floor only below 0: clamped to 0 anyway
        col = int(x_m * self._inv_cell)
        row = int(y_m * self._inv_cell)
        col = 0 if col < 0 else (self._cols - 1 if col >= self._cols else col)
        row = 0 if row < 0 else (self._rows - 1 if row >= self._rows else row)
        return row * self._cols + col

    def ground_m(self, x_m: float, y_m: float) -> float:
        return self._ground[self._index(x_m, y_m)]

    def top_m(self, x_m: float, y_m: float) -> float:
        return self._top[self._index(x_m, y_m)]

    def heights_m(self, x_m: float, y_m: float) -> tuple[float, float]:
        """(ground, top) under one point, one lookup."""
        index = self._index(x_m, y_m)
        return self._ground[index], self._top[index]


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
    is in now (``HeightField.heights_m``); states are world NED.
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
        sink_m_s = max(before.velocity_ned_m_s[2], state.velocity_ned_m_s[2])
        if state.on_ground and not before.on_ground and sink_m_s > HARD_TOUCHDOWN_M_S:
            crashes.append(
                Collision(i, CollisionKind.HARD_TOUCHDOWN, f"hard touchdown at {sink_m_s:.1f} m/s")
            )
            crashed.add(i)
    flying = [(i, states[i].position_ned_m) for i in range(len(states)) if active[i]]
    for n, (i, a) in enumerate(flying):
        for j, b in flying[n + 1 :]:
            dn, de, dd = a[0] - b[0], a[1] - b[1], a[2] - b[2]
            if dn * dn + de * de + dd * dd < VEHICLE_SEPARATION_M**2:
                for k, other in ((i, j), (j, i)):
                    if k not in crashed:
                        crashes.append(
                            Collision(k, CollisionKind.VEHICLE, f"collided with vehicle {other + 1}")
                        )
                        crashed.add(k)
    return crashes
