"""World format v1: a ``world.yaml`` beside an 8-bit grey height map, loaded into a frozen ``World``.

The thesis' terrain editor (section 3.3) draws a world as one grey image whose value bands
are terrain types (Table 3.4) and units (Table 3.5). We keep that image as the single source
of truth and derive everything else once, at load: terrain codes, ground and top heights, SAM
sites, the ground-truth occupancy at flight altitude and the mappable cells. A bad world fails
here, naming the file, the key and the value, so that no later stage meets a half-valid world.

Decisions:
- Heights are metres above the origin altitude: ``(grey - 100) * height_per_level_m`` for
  grey >= 100; buildings and SAM sites stand on basic land (grey 156); grey 41-99 is unused
  and reads as water level (0 m).
- Free space is connected as ``maps.search`` plans: 8 moves with sqrt(2) diagonals, a diagonal
  only between two free orthogonal neighbours (no squeezing between obstacles that touch at a
  corner). The set of free cells reachable that way is exactly the 4-connected component of the
  base, so ``reachable_free`` is computed with 4-connectivity, and path lengths with the
  planner's Dijkstra. Rejected: plain 8-connectivity, which would call a cell mappable that no
  planned path can reach. Mappable obstacles are those 8-touching reachable free cells (a sensor
  sees a diagonal neighbour).
- The world is a frozen dataclass whose arrays are made read-only; derived masks are cached
  properties. Rejected: a mutable class with setters (nothing may change a world after load).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from enum import Enum, IntEnum
from functools import cached_property
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from maps.geo import GeoFrame
from maps.grid import GridSpec
from maps.search import cost_to_all

WORLDS_DIR = Path(__file__).resolve().parent / "worlds"
WORLD_FILE = "world.yaml"
SHOWN_VALUE_CHARS = 60  # an error shows at most this much of a bad value
FORMAT_KEYS = frozenset(
    {
        "heightmap",
        "raw_size",
        "cell_size_m",
        "height_per_level_m",
        "origin",
        "base",
        "flight_altitude_m",
        "building_height_m",
        "enemies",
    }
)
DEFAULT_BUILDING_HEIGHT_M = 150.0
WATER_LEVEL_GREY = 100
BASIC_LAND_GREY = 156


class WorldError(ValueError):
    """A world that cannot be loaded; the message names the file, the key and the bad value."""


class TerrainType(IntEnum):
    """What a grey value stands for (thesis Tables 3.4 and 3.5)."""

    MOUNTAIN = 0
    HILL = 1
    LAND = 2
    ROAD = 3
    WATER = 4
    BUILDING = 5
    SAM_SITE = 6
    UNUSED = 7


# (first grey, last grey, terrain), inclusive, covering 0..255 exactly once.
GREY_RANGES: tuple[tuple[int, int, TerrainType], ...] = (
    (0, 10, TerrainType.SAM_SITE),
    (11, 40, TerrainType.BUILDING),
    (41, 99, TerrainType.UNUSED),
    (100, 145, TerrainType.WATER),
    (146, 155, TerrainType.ROAD),
    (156, 180, TerrainType.LAND),
    (181, 220, TerrainType.HILL),
    (221, 255, TerrainType.MOUNTAIN),
)


def _terrain_lut() -> np.ndarray:
    lut = np.empty(256, dtype=np.uint8)
    for first, last, terrain in GREY_RANGES:
        lut[first : last + 1] = terrain
    return lut


TERRAIN_OF_GREY = _terrain_lut()
TERRAIN_OF_GREY.flags.writeable = False


class EnemyKind(Enum):
    """Enemy units a world can hold; the name is how ``world.yaml`` spells it."""

    SAM_SITE = "sam_site"


@dataclass(frozen=True)
class Enemy:
    """One enemy unit at pixel ``(col, row)``; ``x_m, y_m`` is its centre in the world frame."""

    kind: EnemyKind
    col: int
    row: int
    x_m: float
    y_m: float
    from_heightmap: bool  # True when drawn as grey 0-10, False when listed in world.yaml


@dataclass(frozen=True, eq=False)
class World:
    """A loaded world: the grey image and everything derived from it (arrays read-only).

    Array shapes are ``(rows, cols)`` with row 0 at the top (north) as the image is drawn;
    pixel ``(col, row)`` covers world-frame ``[col·cell, (col+1)·cell) × [row·cell, (row+1)·cell)``.
    Build one with ``load_world`` or ``World.from_arrays``.
    """

    name: str
    path: Path
    cell_size_m: float
    height_per_level_m: float
    origin: GeoFrame
    base_px: tuple[int, int]
    flight_altitude_m: float
    building_height_m: float
    grey: np.ndarray
    terrain: np.ndarray
    ground_height_m: np.ndarray
    top_height_m: np.ndarray
    enemies: tuple[Enemy, ...] = field(default=())

    @classmethod
    def from_arrays(
        cls,
        grey: np.ndarray,
        *,
        cell_size_m: float,
        base_px: tuple[int, int],
        flight_altitude_m: float,
        height_per_level_m: float = 1.0,
        building_height_m: float = DEFAULT_BUILDING_HEIGHT_M,
        origin: GeoFrame | None = None,
        listed_enemies: tuple[tuple[int, int], ...] = (),
        name: str = "arrays",
        path: Path | None = None,
    ) -> World:
        """A world from a grey image (uint8, ``(rows, cols)``) and its parameters, validated.

        ``listed_enemies`` are SAM sites given as ``(col, row)`` besides those drawn in grey 0-10.
        Raises ``WorldError`` as ``load_world`` does (the file is ``path`` or ``<arrays>``).
        """
        source = str(path / WORLD_FILE) if path is not None else "<arrays>"
        grey = np.asarray(grey)
        if grey.dtype != np.uint8 or grey.ndim != 2 or 0 in grey.shape:
            raise WorldError(
                f"{source}: key 'heightmap': expected a non-empty 8-bit grey image, "
                f"got dtype {grey.dtype} shape {grey.shape}"
            )
        for key, value in (
            ("cell_size_m", cell_size_m),
            ("height_per_level_m", height_per_level_m),
            ("building_height_m", building_height_m),
        ):
            _require_positive(source, key, value)
        _require_finite(source, "flight_altitude_m", flight_altitude_m)
        rows, cols = grey.shape
        base = _pixel(source, "base", base_px, rows, cols)
        enemies_px = tuple(_pixel(source, "enemies", px, rows, cols) for px in listed_enemies)

        grey = _read_only(grey.copy())
        terrain = _read_only(TERRAIN_OF_GREY[grey])
        ground, top = _heights(grey, terrain, float(height_per_level_m), float(building_height_m))
        col, row = base
        if top[row, col] >= flight_altitude_m:
            raise WorldError(
                f"{source}: key 'base': {list(base)} lies inside an obstacle "
                f"(top {float(top[row, col]):.1f} m >= flight_altitude_m {float(flight_altitude_m):g})"
            )
        spec = GridSpec(rows, cols, float(cell_size_m))
        listed = tuple(_enemy_at(spec, c, r, from_heightmap=False) for c, r in enemies_px)
        return cls(
            name=name,
            path=path if path is not None else Path("<arrays>"),
            cell_size_m=float(cell_size_m),
            height_per_level_m=float(height_per_level_m),
            origin=origin if origin is not None else GeoFrame(0.0, 0.0, 0.0),
            base_px=base,
            flight_altitude_m=float(flight_altitude_m),
            building_height_m=float(building_height_m),
            grey=grey,
            terrain=terrain,
            ground_height_m=ground,
            top_height_m=top,
            enemies=_sam_sites_of(terrain, spec) + listed,
        )

    @property
    def rows(self) -> int:
        return int(self.grey.shape[0])

    @property
    def cols(self) -> int:
        return int(self.grey.shape[1])

    @property
    def width_m(self) -> float:
        return self.cols * self.cell_size_m

    @property
    def height_m(self) -> float:
        return self.rows * self.cell_size_m

    @cached_property
    def grid_spec(self) -> GridSpec:
        """The world's pixel grid as an occupancy-grid geometry (origin at the top-left corner)."""
        return GridSpec(rows=self.rows, cols=self.cols, resolution_m=self.cell_size_m)

    @property
    def base_xy_m(self) -> tuple[float, float]:
        """Centre of the base pixel in the world frame (x east, y south) [m]."""
        return self.xy_of_pixel(*self.base_px)

    def pixel_of_xy(self, x_m, y_m):
        """World-frame position(s) [m] -> ``(col, row)`` of the pixel(s) holding them.

        Scalars give ints, arrays give int arrays; positions outside the image give indices
        outside ``[0, cols) × [0, rows)`` (callers that need a valid pixel clamp or mask).
        """
        row, col = self.grid_spec.cell_of_xy(x_m, y_m)
        if col.ndim == 0:
            return int(col), int(row)
        return col, row

    def xy_of_pixel(self, col, row):
        """Pixel(s) ``(col, row)`` -> world-frame centre(s) ``(x, y)`` [m]; scalars or arrays."""
        x, y = self.grid_spec.xy_of_cell(row, col)
        if x.ndim == 0:
            return float(x), float(y)
        return x, y

    def top_height_at_xy(self, x_m: float, y_m: float) -> float:
        """Height of terrain or building top under ``(x, y)`` [m above origin alt].

        Outside the image the nearest edge pixel's height is used: the terrain goes on, and
        the geofence, not a cliff, keeps vehicles inside.
        """
        return self.heights_at_xy(x_m, y_m)[1]

    def ground_height_at_xy(self, x_m: float, y_m: float) -> float:
        """Height of the ground under ``(x, y)`` [m above origin alt] (buildings excluded)."""
        return self.heights_at_xy(x_m, y_m)[0]

    def heights_at_xy(self, x_m: float, y_m: float) -> tuple[float, float]:
        """``(ground, top)`` heights under one point [m above origin alt], edge pixels outside.

        Plain Python on flat lists (about 0.5 µs), not numpy (about 10 µs for one point): the
        SITL asks for every vehicle on every physics step. The cell is ``floor(x / cell)`` as in
        ``GridSpec.cell_of_xy``, so both paths pick the same pixel.
        """
        ground, top, rows, cols = self._scalar_heights
        cell_m = self.cell_size_m
        col = math.floor(x_m / cell_m)
        row = math.floor(y_m / cell_m)
        col = 0 if col < 0 else (cols - 1 if col >= cols else col)
        row = 0 if row < 0 else (rows - 1 if row >= rows else row)
        index = row * cols + col
        return ground[index], top[index]

    @cached_property
    def _scalar_heights(self) -> tuple[list[float], list[float], int, int]:
        """Ground and top heights as flat row-major lists, with rows and cols, for ``heights_at_xy``."""
        return self.ground_height_m.ravel().tolist(), self.top_height_m.ravel().tolist(), self.rows, self.cols

    def occupied_at(self, alt_m: float) -> np.ndarray:
        """Cells whose terrain or building top reaches ``alt_m`` [m above origin alt]; bool (rows, cols)."""
        return self.top_height_m >= alt_m

    @cached_property
    def ground_truth_occupied(self) -> np.ndarray:
        """Occupancy at flight altitude, the truth a map is scored against; bool (rows, cols)."""
        return _read_only(self.occupied_at(self.flight_altitude_m))

    @cached_property
    def reachable_free(self) -> np.ndarray:
        """Free cells a planned path can reach from the base (4-connected, see above); bool (rows, cols)."""
        col, row = self.base_px
        return _read_only(reachable_free_cells(self.ground_truth_occupied, (row, col)))

    @cached_property
    def mappable(self) -> np.ndarray:
        """Reachable free cells plus the occupied cells 8-touching them; bool (rows, cols)."""
        return _read_only(mappable_cells(self.ground_truth_occupied, self.reachable_free))

    @property
    def mappable_area_m2(self) -> float:
        return float(np.count_nonzero(self.mappable)) * self.cell_size_m**2

    @cached_property
    def free_path_distance_m(self) -> np.ndarray:
        """Shortest free-space path length from the base centre to each mappable cell centre [m].

        ``maps.search``'s Dijkstra through free cells (sqrt(2) diagonals, no corner cutting); an
        occupied mappable cell is one step beyond its nearest free neighbour; other cells are
        ``inf``. float64 (rows, cols).
        """
        col, row = self.base_px
        free_cost = np.where(self.reachable_free, 1.0, np.inf)
        unit_cells = GridSpec(self.rows, self.cols, 1.0)  # path lengths in cells, scaled below
        cells = cost_to_all(free_cost, unit_cells, (row, col)).cost_m
        beyond = np.full_like(cells, np.inf)
        padded = np.pad(cells, 1, constant_values=np.inf)
        for d_row in (-1, 0, 1):
            for d_col in (-1, 0, 1):
                if d_row or d_col:
                    shifted = padded[1 + d_row : 1 + d_row + self.rows, 1 + d_col : 1 + d_col + self.cols]
                    np.minimum(beyond, shifted + math.hypot(d_row, d_col), out=beyond)
        distance = np.where(self.reachable_free, cells, np.where(self.mappable, beyond, np.inf))
        return _read_only(distance * self.cell_size_m)

    @property
    def longest_free_path_m(self) -> float:
        """D of the coverage bound: the longest free-space path from the base to a mappable cell [m]."""
        return float(np.max(self.free_path_distance_m[self.mappable]))


def reachable_free_cells(occupied: np.ndarray, start_rc: tuple[int, int]) -> np.ndarray:
    """Free cells ``maps.search`` can plan a path to from ``start_rc``: its 4-connected free component.

    ``occupied``: bool (rows, cols). 8 moves without squeezing between corner-touching obstacles
    reach exactly the 4-connected component (module docstring). bool (rows, cols).
    """
    _, labels = cv2.connectedComponents((~np.asarray(occupied, dtype=bool)).astype(np.uint8), connectivity=4)
    return labels == labels[start_rc]


def mappable_cells(occupied: np.ndarray, reachable_free: np.ndarray) -> np.ndarray:
    """``reachable_free`` plus the occupied cells 8-touching it (a sensor sees a diagonal neighbour)."""
    touching = cv2.dilate(np.asarray(reachable_free, dtype=np.uint8), np.ones((3, 3), np.uint8)) > 0
    return reachable_free | (touching & occupied)


def bundled_world(name: str) -> Path:
    """The folder of the bundled world ``name`` (``maps/worlds/<name>``)."""
    path = WORLDS_DIR / name
    if not (path / WORLD_FILE).is_file():
        known = sorted(p.name for p in WORLDS_DIR.iterdir() if (p / WORLD_FILE).is_file())
        raise WorldError(f"{path}: no bundled world {name!r} (bundled: {', '.join(known)})")
    return path


def load_world(path: str | Path) -> World:
    """Load a world folder (or its ``world.yaml``) into a validated ``World``; raises ``WorldError``."""
    path = Path(path)
    folder = path.parent if path.name == WORLD_FILE or path.suffix in (".yaml", ".yml") else path
    yaml_path = path if folder is not path else path / WORLD_FILE
    source = str(yaml_path)
    try:
        spec = yaml.safe_load(yaml_path.read_text())
    except OSError as exc:
        raise WorldError(f"{source}: cannot read the world file ({exc.strerror})") from exc
    except (yaml.YAMLError, ValueError) as exc:  # ValueError: an integer of more than 4,300 digits
        raise WorldError(f"{source}: not valid YAML ({exc})") from exc
    if not isinstance(spec, dict):
        raise WorldError(f"{source}: expected a mapping of keys, got {type(spec).__name__}")
    unknown = sorted(set(spec) - FORMAT_KEYS)
    if unknown:
        keys = ", ".join(sorted(FORMAT_KEYS))
        raise WorldError(f"{source}: unknown key {unknown[0]!r} (format v1 keys: {keys})")

    grey = _read_heightmap(source, folder, spec)
    origin = spec.get("origin")
    if not isinstance(origin, dict) or set(origin) != {"lat", "lon", "alt_m"}:
        raise WorldError(f"{source}: key 'origin': expected {{lat, lon, alt_m}}, got {origin!r}")
    lat, lon, alt = (_number(source, f"origin.{k}", origin[k]) for k in ("lat", "lon", "alt_m"))
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise WorldError(f"{source}: key 'origin': lat/lon out of range, got {origin!r}")
    enemies = spec.get("enemies") or []
    if not isinstance(enemies, list):
        raise WorldError(f"{source}: key 'enemies': expected a list, got {enemies!r}")
    listed = tuple(_listed_enemy(source, item) for item in enemies)
    return World.from_arrays(
        grey,
        cell_size_m=_required_number(source, spec, "cell_size_m"),
        height_per_level_m=_required_number(source, spec, "height_per_level_m"),
        base_px=_required(source, spec, "base"),
        flight_altitude_m=_required_number(source, spec, "flight_altitude_m"),
        building_height_m=_number(
            source, "building_height_m", spec.get("building_height_m", DEFAULT_BUILDING_HEIGHT_M)
        ),
        origin=GeoFrame(lat, lon, alt),
        listed_enemies=listed,
        name=folder.resolve().name,
        path=folder,
    )


def _read_heightmap(source: str, folder: Path, spec: dict[str, Any]) -> np.ndarray:
    name = _required(source, spec, "heightmap")
    if not isinstance(name, str) or not name:
        raise WorldError(f"{source}: key 'heightmap': expected a file name, got {name!r}")
    image_path = folder / name
    raw_size = spec.get("raw_size")
    if raw_size is not None:
        if not (
            isinstance(raw_size, list)
            and len(raw_size) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in raw_size)
        ):
            raise WorldError(
                f"{source}: key 'raw_size': expected [width, height] positive ints, got {raw_size!r}"
            )
        try:
            data = image_path.read_bytes()
        except OSError as exc:
            raise WorldError(f"{source}: key 'heightmap': cannot read {name!r} ({exc.strerror})") from exc
        width, height = raw_size
        if len(data) != width * height:
            raise WorldError(
                f"{source}: key 'raw_size': {raw_size} needs {width * height} bytes, {name!r} has {len(data)}"
            )
        return np.frombuffer(data, dtype=np.uint8).reshape(height, width).copy()
    image = cv2.imread(str(image_path), cv2.IMREAD_UNCHANGED) if image_path.is_file() else None
    if image is None:
        raise WorldError(f"{source}: key 'heightmap': cannot read {name!r} as an image")
    if image.dtype != np.uint8 or image.ndim != 2:
        raise WorldError(
            f"{source}: key 'heightmap': {name!r} must be 8-bit single-channel grey, "
            f"got dtype {image.dtype} with {1 if image.ndim == 2 else image.shape[2]} channels"
        )
    return image


def _required(source: str, spec: dict[str, Any], key: str) -> Any:
    if key not in spec:
        raise WorldError(f"{source}: key {key!r} is missing")
    return spec[key]


def _required_number(source: str, spec: dict[str, Any], key: str) -> float:
    return _number(source, key, _required(source, spec, key))


def _number(source: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise WorldError(f"{source}: key {key!r}: expected a number, got {shown_value(value)}")
    _require_finite(source, key, value)
    return float(value)


def _require_finite(source: str, key: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float | np.number) or not _finite(value):
        raise WorldError(f"{source}: key {key!r}: expected a finite number, got {shown_value(value)}")


def _finite(value: int | float | np.number) -> bool:
    """``math.isfinite``, false for an integer beyond a float's range instead of an OverflowError."""
    return math.isfinite(float_or_inf(value))


def float_or_inf(value: int | float | np.number) -> float:
    """``float(value)``, or ``inf`` for an integer beyond a float's range (``float`` raises
    OverflowError there), so that a finiteness check names the bad value (the world's and the
    scenario's)."""
    return float(value) if abs(value) <= sys.float_info.max else math.inf


def shown_value(value: Any) -> str:
    """``repr(value)``, cut short for an error message (the world's and the scenario's): a
    400-digit number is named, not printed."""
    shown = repr(value)
    if len(shown) <= SHOWN_VALUE_CHARS:
        return shown
    return f"{shown[:SHOWN_VALUE_CHARS]}... ({len(shown)} characters)"


def _require_positive(source: str, key: str, value: Any) -> None:
    _require_finite(source, key, value)
    if value <= 0:
        raise WorldError(f"{source}: key {key!r}: expected a positive number, got {shown_value(value)}")


def _pixel(source: str, key: str, value: Any, rows: int, cols: int) -> tuple[int, int]:
    if not (
        isinstance(value, list | tuple)
        and len(value) == 2
        and all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in value)
    ):
        raise WorldError(f"{source}: key {key!r}: expected a pixel [col, row] of two ints, "
                         f"got {shown_value(value)}")
    col, row = int(value[0]), int(value[1])
    if not (0 <= col < cols and 0 <= row < rows):
        raise WorldError(f"{source}: key {key!r}: pixel {shown_value([col, row])} lies outside the "
                         f"{cols}×{rows} image")
    return col, row


def _listed_enemy(source: str, item: Any) -> tuple[int, int]:
    kinds = [kind.value for kind in EnemyKind]
    if not isinstance(item, dict) or set(item) != {"kind", "pixel"} or item["kind"] not in kinds:
        raise WorldError(
            f"{source}: key 'enemies': expected {{kind: one of {kinds}, pixel: [col, row]}}, got {item!r}"
        )
    return item["pixel"]


def _heights(
    grey: np.ndarray, terrain: np.ndarray, height_per_level_m: float, building_height_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Ground and top heights [m above origin alt], float32 (rows, cols), read-only."""
    levels = grey.astype(np.float32) - WATER_LEVEL_GREY
    on_land = (terrain == TerrainType.BUILDING) | (terrain == TerrainType.SAM_SITE)
    levels = np.where(on_land, BASIC_LAND_GREY - WATER_LEVEL_GREY, np.maximum(levels, 0.0))
    ground = (levels * np.float32(height_per_level_m)).astype(np.float32)
    top = np.where(terrain == TerrainType.BUILDING, ground + np.float32(building_height_m), ground)
    return _read_only(ground), _read_only(top.astype(np.float32))


def _enemy_at(spec: GridSpec, col: int, row: int, from_heightmap: bool) -> Enemy:
    x_m, y_m = spec.xy_of_cell(row, col)
    return Enemy(EnemyKind.SAM_SITE, col, row, float(x_m), float(y_m), from_heightmap=from_heightmap)


def _sam_sites_of(terrain: np.ndarray, spec: GridSpec) -> tuple[Enemy, ...]:
    """One SAM site per 8-connected blob of grey 0-10, at the blob's pixel nearest its centroid."""
    mask = (terrain == TerrainType.SAM_SITE).astype(np.uint8)
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    sites = []
    for label in range(1, count):
        left, top, width, height = stats[label, :4]  # the blob's bounding box: search there only
        rows, cols = np.nonzero(labels[top : top + height, left : left + width] == label)
        rows, cols = rows + top, cols + left
        cx, cy = centroids[label]
        nearest = int(np.argmin((cols - cx) ** 2 + (rows - cy) ** 2))
        sites.append(_enemy_at(spec, int(cols[nearest]), int(rows[nearest]), from_heightmap=True))
    return tuple(sites)


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array
