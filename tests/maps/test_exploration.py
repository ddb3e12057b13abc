"""Headless exploration: a ray-cast sweep on a known grid, driven by ``decide``, maps the reachable area.

The world is a building of 4 × 4 rooms joined by doors, with one closed room no UAV can enter. The
belief is one shared grid (a perfect merge); UAVs fly their waypoints at a fixed speed and sweep
every tick. Two sensors: an ideal ray caster writing cell states directly, and the project's
72-sector log-odds sensor model (``maps.sensor_model``) followed by ``classify``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from maps.bench import TruthSweep, advance_along
from maps.grid import CellState, GridSpec, OccupancyGrid, classify
from maps.paths import polyline_clear
from maps.sensor_model import SensorModel, integrate_sweep
from maps.team_mapping import MappingParams, Status, decide
from maps.world import mappable_cells, reachable_free_cells

SIZE = 160
RANGE_M = 20.0
SPEED_CELLS_PER_TICK = 4.0
TICK_MS = 1000
REPLAN_EVERY_TICKS = 6
BASE_XY_M = (12.5, 12.5)
PROBABILITY_OF_STATE = np.array([0.5, 0.1, 0.9], dtype=np.float32)  # indexed by CellState


def building() -> np.ndarray:
    """Bool ``(SIZE, SIZE)`` ground truth: True = occupied."""
    world = np.zeros((SIZE, SIZE), dtype=bool)
    world[[0, -1], :] = True
    world[:, [0, -1]] = True
    step = SIZE // 4
    for k in range(1, 4):
        world[k * step - 1 : k * step + 1, :] = True
        world[:, k * step - 1 : k * step + 1] = True
    for i in range(4):
        for k in range(1, 4):
            door = i * step + step // 2
            world[k * step - 1 : k * step + 1, door - 4 : door + 4] = False
            world[door - 4 : door + 4, k * step - 1 : k * step + 1] = False
    world[70:90, 110:130] = True  # a pillar block
    world[112:128, 22:30] = True
    pocket = np.zeros_like(world)
    pocket[100:116, 100:116] = True
    world |= pocket & ~np.pad(np.ones((12, 12), bool), ((102, SIZE - 114), (102, SIZE - 114)))
    return world


def reachable_cells(world: np.ndarray) -> np.ndarray:
    """What the team can map: free cells a planned path reaches from the base, and the walls they touch."""
    base_rc = (int(BASE_XY_M[1]), int(BASE_XY_M[0]))
    return mappable_cells(world, reachable_free_cells(world, base_rc))


def sweep(belief: np.ndarray, world: np.ndarray, xy_m: tuple[float, float]) -> None:
    """Mark what a 360° range sweep from ``xy_m`` sees: free along each ray, occupied at its hit."""
    angles = np.linspace(0.0, 2 * math.pi, 240, endpoint=False)
    steps = np.arange(0.0, RANGE_M, 0.25)
    cols = np.floor(xy_m[0] + np.outer(np.cos(angles), steps)).astype(int)
    rows = np.floor(xy_m[1] + np.outer(np.sin(angles), steps)).astype(int)
    np.clip(rows, 0, SIZE - 1, out=rows)
    np.clip(cols, 0, SIZE - 1, out=cols)
    hit = world[rows, cols]
    first_hit = np.where(hit.any(axis=1), hit.argmax(axis=1), steps.size)
    seen = np.arange(steps.size)[None, :] < first_hit[:, None]
    belief[rows[seen], cols[seen]] = CellState.FREE
    has_hit = first_hit < steps.size
    ray = np.nonzero(has_hit)[0]
    belief[rows[ray, first_hit[ray]], cols[ray, first_hit[ray]]] = CellState.OCCUPIED


class LogOddsSensor:
    """The project's sensor model on one shared log-odds grid; ``sweep`` refreshes the states."""

    def __init__(self) -> None:
        self.grid = OccupancyGrid(GridSpec(SIZE, SIZE, 1.0))
        self.model = SensorModel(max_range_m=RANGE_M)
        self.truth = TruthSweep(building(), self.grid.spec, RANGE_M)

    def sweep(self, belief: np.ndarray, world: np.ndarray, xy_m: tuple[float, float]) -> None:
        ranges_m = self.truth.ranges_m(xy_m)
        integrate_sweep(self.grid, self.model, xy_m, ranges_m)
        belief[:] = classify(self.grid.log_odds)


def explore(
    agents: int, params: MappingParams, max_ticks: int = 1500, sense=sweep
) -> tuple[int, float, np.ndarray]:
    """Run the team until every UAV says DONE; returns ``(ticks, coverage, belief)``."""
    world = building()
    spec = GridSpec(SIZE, SIZE, 1.0)
    belief = np.zeros((SIZE, SIZE), dtype=np.uint8)
    positions = [(BASE_XY_M[0] + 3 * i, BASE_XY_M[1]) for i in range(agents)]
    plans: list[list[tuple[float, float]]] = [[] for _ in range(agents)]
    claims = {}
    done = [False] * agents
    for xy in positions:
        sense(belief, world, xy)
    for tick in range(max_ticks):
        now_ms = tick * TICK_MS
        for i in range(agents):
            positions[i], plans[i] = advance_along(positions[i], plans[i], SPEED_CELLS_PER_TICK)
            sense(belief, world, positions[i])
            assert not world[int(positions[i][1]), int(positions[i][0])], f"agent {i} flew into a wall"
        blocked = belief == CellState.OCCUPIED
        for i in range(agents):
            route_clear = polyline_clear(blocked, spec, [positions[i], *plans[i]])
            if plans[i] and route_clear and tick % REPLAN_EVERY_TICKS:
                continue
            probability = PROBABILITY_OF_STATE[belief]
            heard = list(claims.values())
            decision = decide(belief, probability, spec, positions[i], i, heard, params, now_ms)
            done[i] = decision.status is Status.DONE
            if decision.status is Status.GO:
                plans[i] = list(decision.waypoints_xy_m)
                claims[i] = decision.allocation
            else:
                claims.pop(i, None)
        if all(done):
            reach = reachable_cells(world)
            coverage = float(np.mean(belief[reach] != CellState.UNKNOWN))
            return tick, coverage, belief
    raise AssertionError(f"{agents} agents did not finish in {max_ticks} ticks")


PARAMS = MappingParams(sensor_range_m=RANGE_M)


@pytest.fixture(scope="module")
def solo():
    return explore(1, PARAMS)


def test_one_agent_maps_the_reachable_area(solo):
    ticks, coverage, belief = solo
    assert coverage >= 0.99, f"coverage {coverage:.4f} after {ticks} ticks"
    assert np.all(belief[104:112, 104:112] == CellState.UNKNOWN), "the closed room cannot have been seen"


def test_three_agents_are_at_least_twice_as_fast(solo):
    solo_ticks, _, _ = solo
    team_ticks, coverage, _ = explore(3, PARAMS)
    assert coverage >= 0.99
    assert solo_ticks >= 2.0 * team_ticks, f"1 agent {solo_ticks} ticks, 3 agents {team_ticks}"


def test_thesis_configuration_also_maps_the_area():
    ticks, coverage, _ = explore(3, MappingParams.thesis(sensor_range_m=RANGE_M))
    assert coverage >= 0.99, f"thesis coverage {coverage:.4f} after {ticks} ticks"


def test_the_team_maps_the_area_through_the_log_odds_sensor_model():
    ticks, coverage, belief = explore(3, PARAMS, sense=LogOddsSensor().sweep)
    assert coverage >= 0.99, f"coverage {coverage:.4f} after {ticks} ticks"
    assert np.all(belief[104:112, 104:112] == CellState.UNKNOWN)
