"""``skyscout bench maps``: the mapping core's hot paths on a 400 × 400 grid, printed as one JSON object.

Keys (medians in ms unless said): ``sweep_update_ms`` (one 72-sector sweep into a log-odds grid),
``tile_codec_ms`` (encode + decode of one 32 × 32 tile), ``astar_ms`` (corner to corner on the
fully known world), ``dijkstra_ms`` (cost to every cell), ``frontiers_ms`` (frontier cells and
regions), ``decision_ms`` (a whole ``team_mapping.decide`` during exploration) and
``tile_traffic_ratio`` (bytes of changed tiles published over bytes of re-sending the whole grid
after every sweep, over a short headless exploration by ``--agents`` UAVs).

The world is a seeded rooms world from ``maps.worldgen`` (5 m cells). The exploration flies each
UAV along its waypoints ``--step-m`` metres per sweep, simulating the range sweep by casting beams on
the ground truth (``TruthSweep``); each UAV keeps its own evidence grid and tile store, and decides
on the sum of all UAVs' log-odds (a perfect merge). ``--figures DIR`` also renders the cost-map
pictures of docs/planning.md. ``--explore WORLD --agents N`` instead runs a headless team
exploration of a bundled world (``maps.exploration``) and prints its mapping time, bound,
efficiency, distances and coverage. The numbers depend on the machine: run it alone for figures worth quoting.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import math
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from maps import frontiers as frontier_mod
from maps.costs import InflationParams, ThesisCostParams, inflation_cost, thesis_cost
from maps.grid import CellState, GridSpec, OccupancyGrid, classify
from maps.raycast import BeamCaster
from maps.search import astar, cost_to_all
from maps.sensor_model import SensorModel, integrate_sweep
from maps.team_mapping import MappingParams, Status, Strategy, decide, explore_params
from maps.tiles import Tile, TileStore, TileTraffic, decode_tile, encode_tile, quantize
from maps.world import bundled_world, load_world
from maps.worldgen import generate_random_world

SECTORS = 72
GRID_CELLS = 400
SWEEP_PERIOD_MS = 1000  # sim time between one UAV's sweeps in the exploration
REPLAN_EVERY_SWEEPS = 5


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="skyscout bench maps", description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=7, help="world generator seed")
    parser.add_argument("--repeats", type=int, default=15, help="timed repetitions per figure")
    parser.add_argument("--agents", type=int, default=3, help="UAVs in the exploration run")
    parser.add_argument("--sweeps", type=int, default=120, help="sweeps per UAV in the exploration run")
    parser.add_argument("--step-m", "--speed", dest="step_m", type=float, default=15.0,
                        help="distance flown per sweep [m] (--speed: the older name)")
    parser.add_argument("--figures", type=Path, default=None, help="also write the docs' PNGs here")
    parser.add_argument("--explore", metavar="WORLD", default=None,
                        help="instead: a headless team exploration of a bundled world (maps.exploration)")
    parser.add_argument("--strategy", choices=[s.value for s in Strategy], default=Strategy.COVERAGE.value,
                        help="planner strategy of the --explore run")
    parser.add_argument("--sweep-ms", type=int, default=200,
                        help="sweep period of the --explore run [sim ms]")
    parser.add_argument("--max-time-s", type=float, default=12_000.0,
                        help="time limit of the --explore run [s]")
    parser.add_argument("--spread", action="store_true",
                        help="run --explore at each of SPREAD_CADENCES and report the spread of the figures")
    return parser


def median_ms(action: Callable[[], object], repeats: int,
              clock: Callable[[], float] = time.perf_counter) -> float:
    """Median time of ``action`` [ms] on ``clock`` (wall time by default) after one untimed warm-up call."""
    action()
    samples = []
    for _ in range(repeats):
        start = clock()
        action()
        samples.append((clock() - start) * 1000.0)
    return statistics.median(samples)


class TruthSweep:
    """A simulated ``SECTORS``-sector sweep against a boolean ground truth, edges of the grid as walls.

    Sector k looks along bearing ``k · 360/SECTORS`` degrees clockwise from north (−y), as
    ``maps.sensor_model`` reads it; the traversal is ``maps.raycast``'s, the one the SITL's
    rangefinder uses.
    """

    def __init__(self, occupied: np.ndarray, spec: GridSpec, max_range_m: float) -> None:
        self._caster = BeamCaster(spec, SECTORS, max_range_m)
        self._occupied = self._caster.padded(occupied, outside=np.inf)

    def ranges_m(self, xy_m: tuple[float, float]) -> np.ndarray:
        """Range [m] to the first occupied cell per sector, float64 ``(SECTORS,)``; ``inf``: none in range."""
        return self._caster.cast(self._occupied, xy_m[0], xy_m[1], 0.5)


def advance_along(
    xy_m: tuple[float, float], waypoints, distance_m: float
) -> tuple[tuple[float, float], list[tuple[float, float]]]:
    """Move ``distance_m`` along ``waypoints`` (world xy [m]); the new position and the waypoints left."""
    x, y = xy_m
    remaining = list(waypoints)
    while remaining and distance_m > 0:
        gap = math.dist((x, y), remaining[0])
        if gap <= distance_m:
            (x, y), distance_m = remaining.pop(0), distance_m - gap
        else:
            x += (remaining[0][0] - x) * distance_m / gap
            y += (remaining[0][1] - y) * distance_m / gap
            distance_m = 0.0
    return (x, y), remaining


@dataclass(frozen=True)
class Exploration:
    """What a bench exploration leaves: each decision's wall time [ms], the tile traffic, the final states."""

    decision_ms: list[float]
    traffic: TileTraffic
    states: np.ndarray


def explore(occupied: np.ndarray, spec: GridSpec, base_xy_m: tuple[float, float], args: argparse.Namespace,
            params: MappingParams) -> Exploration:
    """A short headless team exploration on the ``occupied`` ground truth (bool ``(rows, cols)``).

    Every UAV sweeps every ``SWEEP_PERIOD_MS`` of sim time and re-decides when its plan is empty
    or every ``REPLAN_EVERY_SWEEPS`` sweeps; decisions see the sum of all UAVs' log-odds.
    """
    model = SensorModel()
    truth = TruthSweep(occupied, spec, model.max_range_m)
    grids = [OccupancyGrid(spec) for _ in range(args.agents)]
    stores = [TileStore(grid, source_id=i) for i, grid in enumerate(grids)]
    traffic = TileTraffic()
    positions = [(base_xy_m[0] + 10.0 * i, base_xy_m[1]) for i in range(args.agents)]
    plans: list[list[tuple[float, float]]] = [[] for _ in range(args.agents)]
    claims = {}
    decision_ms = []
    for sweep in range(args.sweeps):
        now_ms = sweep * SWEEP_PERIOD_MS
        for i, grid in enumerate(grids):
            positions[i], plans[i] = advance_along(positions[i], plans[i], args.step_m)
            ranges = truth.ranges_m(positions[i])
            stores[i].mark_changed(integrate_sweep(grid, model, positions[i], ranges))
            traffic.record_sweep(stores[i].publish(now_ms), stores[i].whole_grid_bytes())
        merged = np.sum([grid.log_odds for grid in grids], axis=0)
        states = classify(merged)
        for i in range(args.agents):
            if plans[i] and sweep % REPLAN_EVERY_SWEEPS:
                continue
            start = time.perf_counter()
            decision = decide(states, None, spec, positions[i], i, list(claims.values()), params, now_ms)
            decision_ms.append((time.perf_counter() - start) * 1000.0)
            if decision.status is Status.GO:
                plans[i] = list(decision.waypoints_xy_m)
                claims[i] = decision.allocation
    return Exploration(decision_ms, traffic, states)


def run(args: argparse.Namespace) -> dict:
    """All figures as a dict (what ``main`` prints)."""
    world = generate_random_world(args.seed, "rooms", GRID_CELLS).to_world()
    occupied = np.asarray(world.ground_truth_occupied)
    spec = world.grid_spec
    base_xy_m = world.base_xy_m
    known = np.where(occupied, CellState.OCCUPIED, CellState.FREE).astype(np.uint8)
    params = MappingParams(sensor_range_m=SensorModel().max_range_m)
    cost = inflation_cost(known, spec, params.inflation)
    free_rc = np.argwhere(np.isfinite(cost))
    first_rc, last_rc = tuple(free_rc[0]), tuple(free_rc[-1])

    model = SensorModel()
    grid = OccupancyGrid(spec)
    ranges = TruthSweep(occupied, spec, model.max_range_m).ranges_m(base_xy_m)
    tile = Tile(0, 1, 2, 1, 1000, quantize(np.random.default_rng(args.seed).normal(0, 1, (32, 32))))

    decide(known, None, spec, base_xy_m, 0, [], params, 0)  # load the compiled kernels before timing
    exploration = explore(occupied, spec, base_xy_m, args, params)
    states = exploration.states
    base_rc = (world.base_px[1], world.base_px[0])
    field = cost_to_all(inflation_cost(states, spec, params.inflation), spec, base_rc)
    range_m = params.sensor_range_m

    def frontiers_and_regions():
        mask = frontier_mod.frontier_mask(states)
        return cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)

    figures = {
        "sweep_update_ms": median_ms(lambda: integrate_sweep(grid, model, base_xy_m, ranges), args.repeats),
        "tile_codec_ms": median_ms(lambda: decode_tile(encode_tile(tile)), args.repeats),
        "astar_ms": median_ms(lambda: astar(cost, spec, first_rc, last_rc), args.repeats),
        "dijkstra_ms": median_ms(lambda: cost_to_all(cost, spec, first_rc), args.repeats),
        "frontiers_ms": median_ms(frontiers_and_regions, args.repeats),
        "frontier_pieces_with_gain_ms": median_ms(
            lambda: frontier_mod.detect_frontiers(states, spec, field, range_m, range_m),
            args.repeats,
        ),
        "decision_ms": statistics.median(exploration.decision_ms),
        "decision_max_ms": max(exploration.decision_ms),
        "decisions": len(exploration.decision_ms),
        "tile_traffic_ratio": exploration.traffic.ratio,
        "tile_messages": exploration.traffic.messages,
        "explored_share": float(np.mean(states != CellState.UNKNOWN)),
        "grid": [spec.rows, spec.cols],
        "agents": args.agents,
        "sweeps": args.sweeps,
    }
    if args.figures is not None:
        write_figures(args.figures)
    return figures


def _render(states: np.ndarray, cost: np.ndarray, path_rc: np.ndarray, scale: int = 8) -> np.ndarray:
    """A BGR picture: cost shaded (darker = dearer), forbidden red, walls black, the path blue."""
    finite = np.isfinite(cost)
    shade = np.zeros(cost.shape)
    if finite.any():
        logs = np.log(cost[finite])
        shade[finite] = logs / max(logs.max(), 1e-9)
    image = np.repeat((255 * (1.0 - 0.8 * shade)).astype(np.uint8)[:, :, None], 3, axis=2)
    image[~finite] = (90, 90, 230)
    image[states == CellState.OCCUPIED] = (0, 0, 0)
    image[path_rc[:, 0], path_rc[:, 1]] = (220, 80, 0)
    return cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)


def write_figures(folder: Path) -> list[Path]:
    """The thesis' Figures 4.2–4.4 behaviours and our inflation cost on one obstacle, as PNGs."""
    folder.mkdir(parents=True, exist_ok=True)
    states = np.full((40, 40), CellState.FREE, dtype=np.uint8)
    states[6:34, 18:21] = CellState.OCCUPIED
    probability = np.where(states == CellState.OCCUPIED, 0.95, 0.05)
    spec = GridSpec(40, 40, 1.0)
    start, goal = (21, 2), (18, 37)
    def as_written(sensitivity: float, convolve: int) -> np.ndarray:
        return thesis_cost(probability, ThesisCostParams(sensitivity, convolve, forbid_occupied=False))

    cases = {
        "planning_thesis_s1_c0.png": as_written(1.0, 0),
        "planning_thesis_s100_c0.png": as_written(100.0, 0),
        "planning_thesis_s100_c3.png": as_written(100.0, 3),
        "planning_inflation.png": inflation_cost(states, spec, InflationParams(safety_radius_m=3.0)),
    }
    written = []
    for name, cost in cases.items():
        path = folder / name
        cv2.imwrite(str(path), _render(states, cost, astar(cost, spec, start, goal)))
        written.append(path)
    return written


SPREAD_CADENCES: tuple[dict[str, float], ...] = (
    {},  # --sweep-ms as given, triggers checked every 1 s, plans stale after 5 s (ExploreConfig's)
    {"sweep_share": 0.5},  # sweeps twice as often
    {"sweep_share": 0.5, "check_period_ms": 800, "replan_period_ms": 4_000},  # and the triggers sooner
)
"""The cadences ``--spread`` runs. A planner change moves one headless run by ±5–15 % in either
direction (a decision a second earlier sends a UAV round the other side of a ridge), so one run
cannot tell a better rule from a lucky one; the same team at three cadences can."""


def run_explore(args: argparse.Namespace) -> dict:
    """The ``--explore`` figures: mapping time, bound, efficiency, distances, coverage.

    With ``--spread``: one run per cadence of ``SPREAD_CADENCES`` (in parallel, one process each),
    their figures under ``runs`` and the mean, least and greatest mapping time and efficiency.
    """
    cadences = SPREAD_CADENCES if args.spread else ({},)
    jobs = [(args.explore, args.strategy, args.agents, args.max_time_s, _cadence(args.sweep_ms, cadence))
            for cadence in cadences]
    if len(jobs) == 1:
        return _explore_figures(*jobs[0])
    with concurrent.futures.ProcessPoolExecutor(max_workers=min(len(jobs), os.cpu_count() or 1)) as pool:
        runs = [future.result() for future in [pool.submit(_explore_figures, *job) for job in jobs]]
    spread = {key: {"mean": round(statistics.fmean(run[key] for run in runs), 3),
                    "min": min(run[key] for run in runs), "max": max(run[key] for run in runs)}
              for key in ("mapping_time_s", "efficiency")}
    return {"world": args.explore, "strategy": args.strategy, "agents": args.agents, **spread, "runs": runs}


def _cadence(sweep_ms: int, cadence: dict[str, float]) -> dict[str, int]:
    """``ExploreConfig`` periods [sim ms] of a ``SPREAD_CADENCES`` entry, sweeping every ``sweep_ms``."""
    periods = {key: int(value) for key, value in cadence.items() if key != "sweep_share"}
    periods["sweep_period_ms"] = max(1, round(sweep_ms * cadence.get("sweep_share", 1.0)))
    return periods


def _explore_figures(world_name: str, strategy: str, agents: int, max_time_s: float,
                     periods: dict[str, int]) -> dict:
    """One headless exploration's figures, with its cadence and CPU time.

    ``maps.exploration`` is imported here, not at the top: it imports this module's sweep.
    """
    from maps.exploration import ExploreConfig
    from maps.exploration import explore as explore_world

    world = load_world(bundled_world(world_name))
    params = explore_params(Strategy(strategy), SensorModel().max_range_m, agents)
    config = ExploreConfig(agents=agents, max_time_s=max_time_s, **periods)
    start = time.process_time()
    figures = explore_world(world, params, config).figures()
    figures.update(world=world_name, strategy=strategy, cadence_ms=periods,
                   cpu_s=round(time.process_time() - start, 1))
    return figures


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    print(json.dumps(run_explore(args) if args.explore else run(args)))
    return 0

