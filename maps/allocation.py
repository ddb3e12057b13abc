"""Allocation: how teammates' claimed goals shape what is left for this UAV.

Each UAV announces the goal it flies to, with a radius (what its sweep there will see) and a lease
expiry in sim ms; a claim whose lease has passed is ignored, so a UAV that fails or goes silent
frees its area by itself. Two ways to use the claims:

- **Thesis** (4.2.2.1, sensor based): remove every frontier whose goal lies within
  ``estimation_factor × radius`` of a teammate's goal. A factor above 1 overestimates the sensor
  and scatters the team; below 1 it packs the team closer.
- **Ours** (default): keep every frontier but discount its gain by the unknown cells a teammate's
  sweep will already see (``gain_weight``), so a piece just outside a claim is still worth what
  it adds. Two standing claims on the same area — picked at the same time before either heard of
  the other — are resolved deterministically (``winning_claims``): the lower announced path cost
  keeps it, ties go to the lower agent id; both UAVs apply the same rule, so exactly one yields.

The rejected alternative, a central auctioneer, needs a leader and a round trip per decision; these
rules need only the claims every UAV already broadcasts.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from enum import Enum

import cv2
import numpy as np

from maps.frontiers import Frontier
from maps.grid import GridSpec


class AllocationMode(Enum):
    """Which claim filter to use."""

    THESIS = "thesis"
    OURS = "ours"


@dataclass(frozen=True)
class Allocation:
    """A UAV's claim: it flies to ``goal_xy_m`` (world x, y [m]) and will see ``radius_m`` around it.

    ``lease_expiry_ms`` is in sim ms; ``path_cost_m`` is the path cost it announced, used to break
    conflicts.
    """

    agent_id: int
    goal_xy_m: tuple[float, float]
    radius_m: float
    lease_expiry_ms: int
    path_cost_m: float

    def active(self, now_ms: int) -> bool:
        return now_ms < self.lease_expiry_ms

    def beats(self, other: Allocation) -> bool:
        """True when this claim keeps a contested area against ``other`` (lower cost, then lower id)."""
        return (self.path_cost_m, self.agent_id) < (other.path_cost_m, other.agent_id)

    def overlaps(self, other: Allocation) -> bool:
        """True when the two goals are closer than the larger of the two radii (the same area)."""
        gap_m = math.dist(self.goal_xy_m, other.goal_xy_m)
        return gap_m < max(self.radius_m, other.radius_m)


def split_allocations(
    allocations: Iterable[Allocation], own_id: int, now_ms: int
) -> tuple[Allocation | None, list[Allocation]]:
    """The active claims, as ``(own claim or None, teammates' claims sorted by agent id)``."""
    own = None
    teammates = []
    for allocation in allocations:
        if not allocation.active(now_ms):
            continue
        if allocation.agent_id == own_id:
            own = allocation
        else:
            teammates.append(allocation)
    return own, sorted(teammates, key=lambda a: a.agent_id)


def winning_claims(own: Allocation | None, teammates: list[Allocation]) -> list[Allocation]:
    """The teammates' claims this UAV must respect: all but those its own standing claim beats."""
    if own is None:
        return list(teammates)
    return [claim for claim in teammates if not (own.overlaps(claim) and own.beats(claim))]


_SUBCELL_BITS = 4  # cv2.circle in fixed point: goals and radii placed to 1/16 of a cell


def claim_disks(claims: Iterable[Allocation], spec: GridSpec) -> np.ndarray:
    """Bool ``(rows, cols)``: cells whose centre lies within a claim's radius of its goal.

    Drawn with OpenCV (one filled circle per claim, no per-cell Python); cv2 puts pixel centres
    on integer coordinates, hence the half-cell shift.
    """
    canvas = np.zeros(spec.shape, dtype=np.uint8)
    unit_m = spec.resolution_m / (1 << _SUBCELL_BITS)
    half_cell = 1 << (_SUBCELL_BITS - 1)
    for claim in claims:
        centre = (
            round((claim.goal_xy_m[0] - spec.origin_xy_m[0]) / unit_m - half_cell),
            round((claim.goal_xy_m[1] - spec.origin_xy_m[1]) / unit_m - half_cell),
        )
        cv2.circle(canvas, centre, round(claim.radius_m / unit_m), 1, thickness=-1, shift=_SUBCELL_BITS)
    return canvas > 0


def gain_weight(claims: Iterable[Allocation], spec: GridSpec, discount: float) -> np.ndarray:
    """Float64 ``(rows, cols)``: what a cell is worth to this UAV, ``1 - discount`` inside claims, else 1."""
    weight = np.ones(spec.shape)
    weight[claim_disks(claims, spec)] = 1.0 - discount
    return weight


def thesis_filter(
    frontiers: list[Frontier], claims: Iterable[Allocation], estimation_factor: float
) -> list[Frontier]:
    """Thesis 4.3 step 3: drop frontiers whose goal is within ``estimation_factor × radius`` of a claim."""
    claims = list(claims)
    return [
        frontier
        for frontier in frontiers
        if all(
            math.dist(frontier.goal_xy_m, claim.goal_xy_m) >= estimation_factor * claim.radius_m
            for claim in claims
        )
    ]
