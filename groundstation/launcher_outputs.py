"""Scoring the team's merged map and writing a run's files: map.pgm, map.yaml, map.png, summary.json,
tracks.csv.

The merged map lies on the scenario's grid; the referee scores on the world's pixel grid. With
the scenario's cell size equal to the world's and its area on whole cells (what the launcher
derives for a world and what the bundled scenarios use) the one is a window of the other, so
placing the map is an array copy, exact to the cell. Rejected: resampling other cell sizes, which
would score the resampling as much as the team.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from groundstation.launcher_watch import TimedPoint
from groundstation.summary import Summary
from maps.export import Track, VehicleMark, render_map, write_png, write_ros_map
from maps.grid import THESIS_THRESHOLDS, CellState, GridSpec, OccupancyGrid
from maps.world import World
from sitl.referee import Score, score_map


class GridMismatch(ValueError):
    """The scenario's grid cannot be placed on the world's pixel grid cell for cell."""


@dataclass(frozen=True)
class RunFiles:
    map_pgm: Path
    map_yaml: Path
    map_png: Path
    summary_json: Path
    tracks_csv: Path


def window_of(spec: GridSpec, world: World) -> tuple[int, int]:
    """The world pixel ``(row, col)`` of the grid's top-left cell; raises ``GridMismatch`` when off-grid."""
    cell = world.cell_size_m
    if not math.isclose(spec.resolution_m, cell, rel_tol=1e-9):
        raise GridMismatch(f"scenario cell size {spec.resolution_m:g} m differs from world {world.name!r} "
                           f"cell size {cell:g} m")
    col_f, row_f = spec.origin_xy_m[0] / cell, spec.origin_xy_m[1] / cell
    col, row = round(col_f), round(row_f)
    if not (math.isclose(col_f, col, abs_tol=1e-6) and math.isclose(row_f, row, abs_tol=1e-6)):
        raise GridMismatch(f"scenario area origin {spec.origin_xy_m} m is not on world {world.name!r}'s "
                           f"{cell:g} m cells")
    return row, col


def states_on_world(grid: OccupancyGrid, world: World) -> np.ndarray:
    """The grid's classes (``CellState``, thesis thresholds) on the world's pixel grid, UNKNOWN elsewhere."""
    row0, col0 = window_of(grid.spec, world)
    states = grid.classify(THESIS_THRESHOLDS.free_below, THESIS_THRESHOLDS.occupied_above)
    out = np.full((world.rows, world.cols), CellState.UNKNOWN, dtype=np.uint8)
    r_lo, c_lo = max(row0, 0), max(col0, 0)
    r_hi, c_hi = min(row0 + grid.spec.rows, world.rows), min(col0 + grid.spec.cols, world.cols)
    if r_lo < r_hi and c_lo < c_hi:
        out[r_lo:r_hi, c_lo:c_hi] = states[r_lo - row0:r_hi - row0, c_lo - col0:c_hi - col0]
    return out


def score_team_map(grid: OccupancyGrid, world: World) -> Score:
    return score_map(world, states_on_world(grid, world))


def write_run_files(out_dir: Path, grid: OccupancyGrid, tracks: dict[int, list[tuple[float, float]]],
                    summary: Summary, timelines: dict[int, list[TimedPoint]]) -> RunFiles:
    """The merged map (ROS map_server, and a picture with every UAV's track and position), the
    summary, and every UAV's states in the air (``tracks.csv``: agent, sim s, x, y, speed, context)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    map_yaml = out_dir / "map.yaml"
    map_pgm = write_ros_map(grid, map_yaml)
    flown = [Track(agent_id, np.asarray(points, dtype=np.float64))
             for agent_id, points in sorted(tracks.items()) if len(points) >= 2]
    vehicles = [VehicleMark(agent_id, points[-1], _heading_deg(points))
                for agent_id, points in sorted(tracks.items()) if points]
    map_png = out_dir / "map.png"
    write_png(map_png, render_map(grid, tracks=flown, vehicles=vehicles))
    summary_json = summary.write(out_dir / "summary.json")
    tracks_csv = out_dir / "tracks.csv"
    with tracks_csv.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(("agent", "sim_time_s", "x_m", "y_m", "speed_m_s", "context"))
        for agent_id, points in sorted(timelines.items()):
            writer.writerows((agent_id, f"{p.sim_time_ms / 1000:.3f}", f"{p.x_m:.1f}", f"{p.y_m:.1f}",
                              f"{p.speed_m_s:.1f}", p.context) for p in points)
    return RunFiles(map_pgm, map_yaml, map_png, summary_json, tracks_csv)


def _heading_deg(points: list[tuple[float, float]]) -> float:
    """Heading of the last leg [deg from north, clockwise]; world y points south."""
    if len(points) < 2:
        return 0.0
    (x0, y0), (x1, y1) = points[-2], points[-1]
    return math.degrees(math.atan2(x1 - x0, -(y1 - y0))) % 360.0
