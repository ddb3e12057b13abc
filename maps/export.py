"""Export of a map: ROS map_server files (PGM + YAML) and a PNG picture with tracks, vehicles and goals.

ROS map_server (``nav2_map_server`` / ROS 1 ``map_server``) is the format other robotics tools
read without a converter, so it is the map a run leaves behind (DESIGN "Command line"):
trinary pixels free 254, occupied 0, unknown 205, ``negate: 0``; with the standard
``occupied_thresh: 0.65`` / ``free_thresh: 0.196`` those pixels read back as exactly the three
classes (occupancy = (255 - pixel) / 255: 0.004 free, 1.0 occupied, 0.196 unknown, which is not
below ``free_thresh``). Image row 0 is north; ``origin`` is the ENU position (x east, y north)
of the lower-left pixel's corner in the local frame whose (0, 0) is the world's top-left
corner: ``[ox, -(oy + rows·res), 0]``. The PGM is binary (P5), written here byte for byte;
it is read back with OpenCV. Writing an ``OccupancyGrid`` as probabilities (map_server's
``scale`` mode) was rejected: the classes are what a reader wants and what scoring compares.

The PNG is a picture for people (README, ground station): classes as colours, upscaled with
nearest-neighbour so cells stay square, optional overlays in world coordinates.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml

from maps.grid import THESIS_THRESHOLDS, CellState, GridSpec, OccupancyGrid, Thresholds

PIXEL_FREE = 254
PIXEL_OCCUPIED = 0
PIXEL_UNKNOWN = 205
ROS_OCCUPIED_THRESH = 0.65
ROS_FREE_THRESH = 0.196

_PIXEL_OF_STATE = np.array([PIXEL_UNKNOWN, PIXEL_FREE, PIXEL_OCCUPIED], dtype=np.uint8)   # by CellState
_BGR_OF_STATE = np.array([(150, 150, 150), (238, 238, 238), (25, 25, 25)], dtype=np.uint8)
_PALETTE_BGR = ((40, 40, 220), (200, 120, 0), (30, 160, 30), (0, 160, 230), (160, 40, 160), (140, 140, 0))


class MapFormatError(ValueError):
    """A ROS map file that cannot be read; the message names the file and what is wrong."""


@dataclass(frozen=True)
class RosMap:
    """A map read back from map_server files: cell states (row 0 north) and the grid they lie on."""

    states: np.ndarray          # uint8 (rows, cols) of CellState
    spec: GridSpec


@dataclass(frozen=True)
class Track:
    """A polyline in world xy [m] (n, 2) belonging to an agent: flown track, or planned path."""

    agent_id: int
    points_xy_m: np.ndarray
    planned: bool = False


@dataclass(frozen=True)
class VehicleMark:
    """An agent's position [m, world xy] and heading [deg from north, clockwise]."""

    agent_id: int
    xy_m: tuple[float, float]
    heading_deg: float


@dataclass(frozen=True)
class AllocationMark:
    """An agent's allocated goal [m, world xy] and the radius it claims [m]."""

    agent_id: int
    goal_xy_m: tuple[float, float]
    radius_m: float


def write_ros_map(grid: OccupancyGrid, yaml_path: Path, thresholds: Thresholds = THESIS_THRESHOLDS) -> Path:
    """Write ``yaml_path`` and the PGM beside it (same stem); returns the PGM's path.

    ``thresholds`` classify the grid's cells (default: the thesis' rule, maps.grid).
    """
    yaml_path = Path(yaml_path)
    pgm_path = yaml_path.with_suffix(".pgm")
    states = grid.classify(thresholds.free_below, thresholds.occupied_above)
    pixels = _PIXEL_OF_STATE[states]
    rows, cols = pixels.shape
    header = f"P5\n# skyscout occupancy map\n{cols} {rows}\n255\n".encode("ascii")
    pgm_path.write_bytes(header + pixels.tobytes())
    spec = grid.spec
    ox, oy = spec.origin_xy_m
    description = {
        "image": pgm_path.name,
        "mode": "trinary",
        "resolution": float(spec.resolution_m),
        "origin": [float(ox), float(-(oy + rows * spec.resolution_m)), 0.0],
        "negate": 0,
        "occupied_thresh": ROS_OCCUPIED_THRESH,
        "free_thresh": ROS_FREE_THRESH,
    }
    yaml_path.write_text(yaml.safe_dump(description, sort_keys=False))
    return pgm_path


def load_ros_map(yaml_path: Path) -> RosMap:
    """Read a map_server YAML and its image (any map_server map, not only ours) into cell states."""
    yaml_path = Path(yaml_path)
    try:
        description = yaml.safe_load(yaml_path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise MapFormatError(f"{yaml_path}: cannot read map description ({exc})") from exc
    if not isinstance(description, dict):
        raise MapFormatError(f"{yaml_path}: not a YAML mapping")
    image_name = _key(description, "image", str, yaml_path)
    resolution_m = float(_key(description, "resolution", int | float, yaml_path))
    origin = _key(description, "origin", list, yaml_path)
    occupied_thresh = float(_key(description, "occupied_thresh", int | float, yaml_path))
    free_thresh = float(_key(description, "free_thresh", int | float, yaml_path))
    negate = description.get("negate", 0)
    if isinstance(negate, bool) or negate not in (0, 1):
        raise MapFormatError(f"{yaml_path}: key negate must be 0 or 1, got {negate!r}")
    if resolution_m <= 0:
        raise MapFormatError(f"{yaml_path}: key resolution must be positive, got {resolution_m}")
    if len(origin) < 2 or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in origin):
        raise MapFormatError(f"{yaml_path}: key origin must be [x, y, yaw], got {origin!r}")
    image_path = yaml_path.parent / image_name
    pixels = cv2.imread(str(image_path), cv2.IMREAD_GRAYSCALE)
    if pixels is None:
        raise MapFormatError(f"{yaml_path}: key image: cannot read {image_path}")
    occupancy = (pixels.astype(np.float32) if negate else 255.0 - pixels.astype(np.float32)) / 255.0
    states = np.full(pixels.shape, CellState.UNKNOWN, dtype=np.uint8)
    states[occupancy > occupied_thresh] = CellState.OCCUPIED
    states[occupancy < free_thresh] = CellState.FREE
    rows, cols = pixels.shape
    top_left = (float(origin[0]), -(float(origin[1]) + rows * resolution_m))
    return RosMap(states, GridSpec(rows, cols, resolution_m, top_left))


def _key(description: dict, key: str, kind, path: Path):
    if key not in description:
        raise MapFormatError(f"{path}: missing key {key}")
    value = description[key]
    if isinstance(value, bool) or not isinstance(value, kind):
        raise MapFormatError(f"{path}: key {key} has the wrong type ({value!r})")
    return value


def render_map(grid: OccupancyGrid, *, thresholds: Thresholds = THESIS_THRESHOLDS, max_side_px: int = 800,
               tracks: Sequence[Track] = (), vehicles: Sequence[VehicleMark] = (),
               allocations: Sequence[AllocationMark] = ()) -> np.ndarray:
    """A BGR uint8 picture of the grid's classes, cells upscaled to fit ``max_side_px``, with overlays."""
    spec = grid.spec
    scale = max(1, max_side_px // max(spec.rows, spec.cols))
    states = grid.classify(thresholds.free_below, thresholds.occupied_above)
    image = cv2.resize(_BGR_OF_STATE[states], (spec.cols * scale, spec.rows * scale),
                       interpolation=cv2.INTER_NEAREST)
    px_per_m = scale / spec.resolution_m

    def to_px(xy_m) -> np.ndarray:
        xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        return np.rint((xy - np.asarray(spec.origin_xy_m)) * px_per_m).astype(np.int32)

    line_px = max(1, scale // 2)
    for allocation in allocations:
        centre = tuple(int(v) for v in to_px(allocation.goal_xy_m)[0])
        colour = _colour(allocation.agent_id)
        cv2.circle(image, centre, max(2, round(allocation.radius_m * px_per_m)), colour, line_px, cv2.LINE_AA)
        cv2.drawMarker(image, centre, colour, cv2.MARKER_CROSS, 4 * line_px + 6, line_px)
    for track in tracks:
        points = to_px(track.points_xy_m)
        if len(points) >= 2:
            cv2.polylines(image, [points], False, _colour(track.agent_id),
                          1 if track.planned else line_px + 1, cv2.LINE_AA)
    for vehicle in vehicles:
        _draw_vehicle(image, to_px(vehicle.xy_m)[0], vehicle, line_px)
    return image


def _draw_vehicle(image: np.ndarray, centre_px: np.ndarray, vehicle: VehicleMark, line_px: int) -> None:
    size = 6 + 3 * line_px
    heading = np.radians(vehicle.heading_deg)
    forward = np.array([np.sin(heading), -np.cos(heading)])
    left = np.array([-forward[1], forward[0]])
    triangle = np.array([centre_px + size * forward, centre_px - 0.6 * size * forward + 0.6 * size * left,
                         centre_px - 0.6 * size * forward - 0.6 * size * left])
    cv2.fillPoly(image, [np.rint(triangle).astype(np.int32)], _colour(vehicle.agent_id), cv2.LINE_AA)
    label_at = (int(centre_px[0]) + size, int(centre_px[1]) - size)
    for colour, thickness in (((0, 0, 0), 3), ((255, 255, 255), 1)):     # white label, black outline
        cv2.putText(image, str(vehicle.agent_id), label_at, cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, thickness,
                    cv2.LINE_AA)


def _colour(agent_id: int) -> tuple[int, int, int]:
    return _PALETTE_BGR[agent_id % len(_PALETTE_BGR)]


def write_png(path: Path, image: np.ndarray) -> None:
    """Write a rendered picture; raises OSError naming the path when OpenCV cannot."""
    if not cv2.imwrite(str(path), image):
        raise OSError(f"could not write PNG {path}")
