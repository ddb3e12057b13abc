"""The referee: scores a team's map against the world's ground truth, and bounds the mapping time.

Only the launcher's scoring step uses this (companions never import it: they must not see
ground truth). A map is a uint8 array of ``maps.grid.CellState`` in the world's own pixel grid,
so scoring is two masks and three counts; putting a map into that grid (resampling, offsets) is
the caller's job. Rejected: scoring on the ROS map image, whose grey levels would make the
referee depend on the export format.

Scores are over the mappable cells only (``World.mappable``): a cell nobody could ever see is
not held against the team, and a cell outside that set classified anyway earns nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from maps.grid import CellState
from maps.world import World


@dataclass(frozen=True)
class Score:
    """How good a map is. ``coverage`` and ``accuracy`` are in [0, 1].

    ``coverage``: share of mappable cells the map classifies (not UNKNOWN). ``accuracy``: share
    of those classified correctly (FREE vs OCCUPIED against ground truth); 0 when nothing is
    classified, so that an empty map cannot score a perfect accuracy.
    """

    coverage: float
    accuracy: float
    mappable_cells: int
    classified_cells: int
    correct_cells: int
    false_free_cells: int  # obstacles the map calls free: the dangerous mistake
    false_occupied_cells: int


@dataclass(frozen=True)
class CoverageBound:
    """The two terms of the physical lower bound on mapping time [s] and the inputs [m]."""

    area_term_s: float  # A / (N · 2r · v): sweeping the mappable area with N sensor swaths
    transit_term_s: float  # (D - r) / v: reaching the farthest mappable cell
    mappable_area_m2: float
    longest_free_path_m: float

    @property
    def bound_s(self) -> float:
        return max(self.area_term_s, self.transit_term_s)


def score_map(world: World, states: np.ndarray) -> Score:
    """Score ``states`` (uint8 ``CellState`` values, shape ``(world.rows, world.cols)``)."""
    states = np.asarray(states)
    if states.shape != (world.rows, world.cols):
        raise ValueError(
            f"score_map: map shape {states.shape} differs from world {world.name!r} "
            f"({world.rows}, {world.cols})"
        )
    valid = np.isin(states, [int(state) for state in CellState])
    if not valid.all():
        bad = np.unique(states[~valid])[:5].tolist()
        raise ValueError(f"score_map: values {bad} are not CellState values {[int(s) for s in CellState]}")
    mappable = world.mappable
    truth_occupied = world.ground_truth_occupied
    said_free = (states == CellState.FREE) & mappable
    said_occupied = (states == CellState.OCCUPIED) & mappable
    false_free = int(np.count_nonzero(said_free & truth_occupied))
    false_occupied = int(np.count_nonzero(said_occupied & ~truth_occupied))
    classified = int(np.count_nonzero(said_free) + np.count_nonzero(said_occupied))
    correct = classified - false_free - false_occupied
    mappable_cells = int(np.count_nonzero(mappable))
    return Score(
        coverage=classified / mappable_cells,
        accuracy=correct / classified if classified else 0.0,
        mappable_cells=mappable_cells,
        classified_cells=classified,
        correct_cells=correct,
        false_free_cells=false_free,
        false_occupied_cells=false_occupied,
    )


def coverage_bound(world: World, agents: int, range_m: float, speed_m_s: float) -> CoverageBound:
    """Both terms of max(A ÷ (N·2r·v), (D − r) ÷ v) for ``agents`` UAVs (DESIGN.md ``bound_s``)."""
    if not (isinstance(agents, int) and agents >= 1):
        raise ValueError(f"coverage_bound: agents must be a positive int, got {agents!r}")
    if not (range_m > 0 and speed_m_s > 0):
        raise ValueError(
            f"coverage_bound: range_m and speed_m_s must be positive, got {range_m!r}, {speed_m_s!r}"
        )
    area_m2, farthest_m = world.mappable_area_m2, world.longest_free_path_m
    return CoverageBound(
        area_term_s=area_m2 / (agents * 2.0 * range_m * speed_m_s),
        transit_term_s=max(farthest_m - range_m, 0.0) / speed_m_s,
        mappable_area_m2=area_m2,
        longest_free_path_m=farthest_m,
    )


def coverage_bound_s(world: World, agents: int, range_m: float, speed_m_s: float) -> float:
    """The physical lower bound on the team's mapping time [s] (``coverage_bound(...).bound_s``)."""
    return coverage_bound(world, agents, range_m, speed_m_s).bound_s
