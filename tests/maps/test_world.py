"""World format v1: grey bands, heights, ground truth, mappable cells, conversions and bad worlds."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from maps.world import (
    GREY_RANGES,
    TERRAIN_OF_GREY,
    EnemyKind,
    TerrainType,
    World,
    WorldError,
    bundled_world,
    load_world,
    mappable_cells,
    reachable_free_cells,
)

LAND = 160
MOUNTAIN = 240
BUILDING = 20
SAM = 5

YAML = """\
heightmap: heightmap.png
cell_size_m: 10
height_per_level_m: 2.0
origin: {lat: 28.6024, lon: -81.2001, alt_m: 30.0}
base: [1, 1]
flight_altitude_m: 200
building_height_m: 150
enemies: [{kind: sam_site, pixel: [3, 0]}]
"""


def world_of(grey, base=(0, 0), **kwargs) -> World:
    params = {"cell_size_m": 5.0, "flight_altitude_m": 120.0, "height_per_level_m": 1.0} | kwargs
    return World.from_arrays(np.asarray(grey, dtype=np.uint8), base_px=base, **params)


def write_world(folder: Path, yaml_text: str = YAML, grey: np.ndarray | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "world.yaml").write_text(yaml_text)
    grey = np.full((4, 5), LAND, np.uint8) if grey is None else grey
    cv2.imwrite(str(folder / "heightmap.png"), grey)
    return folder


@pytest.mark.parametrize(
    ("first", "last", "terrain"),
    [
        (221, 255, TerrainType.MOUNTAIN),
        (181, 220, TerrainType.HILL),
        (156, 180, TerrainType.LAND),
        (146, 155, TerrainType.ROAD),
        (100, 145, TerrainType.WATER),
        (41, 99, TerrainType.UNUSED),
        (11, 40, TerrainType.BUILDING),
        (0, 10, TerrainType.SAM_SITE),
    ],
)
def test_grey_bands_follow_thesis_tables_3_4_and_3_5(first, last, terrain):
    assert set(TERRAIN_OF_GREY[first : last + 1].tolist()) == {terrain}
    assert first == 0 or TERRAIN_OF_GREY[first - 1] != terrain
    assert last == 255 or TERRAIN_OF_GREY[last + 1] != terrain


def test_grey_ranges_cover_every_value_once():
    covered = sorted(v for first, last, _ in GREY_RANGES for v in range(first, last + 1))
    assert covered == list(range(256))


def test_heights_per_band():
    grey = [[100, 155, 60, BUILDING, SAM, 255]]
    world = world_of(grey, base=(0, 0), height_per_level_m=2.0, building_height_m=150.0)
    assert world.ground_height_m.tolist() == [[0.0, 110.0, 0.0, 112.0, 112.0, 310.0]]
    assert world.top_height_m.tolist() == [[0.0, 110.0, 0.0, 262.0, 112.0, 310.0]]
    assert world.ground_height_m.dtype == np.float32 and world.top_height_m.dtype == np.float32
    assert world.terrain[0].tolist() == [
        TerrainType.WATER,
        TerrainType.ROAD,
        TerrainType.UNUSED,
        TerrainType.BUILDING,
        TerrainType.SAM_SITE,
        TerrainType.MOUNTAIN,
    ]


def test_a_cell_reaching_flight_altitude_exactly_is_occupied():
    world = world_of([[100, 219, 220, 221]], flight_altitude_m=120.0)
    assert world.ground_truth_occupied.tolist() == [[False, False, True, True]]
    assert world.occupied_at(118.5).tolist() == [[False, True, True, True]]


def test_mappable_is_reachable_free_plus_touching_obstacles():
    grey = np.full((9, 9), LAND, np.uint8)
    grey[:, 4:7] = MOUNTAIN  # a thick wall, columns 4-6: column 5 is never seen
    grey[3, 8] = MOUNTAIN  # an obstacle beyond the wall, unreachable
    world = world_of(grey, base=(0, 4))
    expected = np.zeros((9, 9), bool)
    expected[:, :5] = True
    assert np.array_equal(world.mappable, expected)
    assert np.array_equal(world.reachable_free, expected & ~world.ground_truth_occupied)


def test_no_squeezing_between_obstacles_that_touch_at_a_corner():
    grey = np.full((3, 3), MOUNTAIN, np.uint8)
    grey[0, 0] = grey[1, 1] = grey[2, 2] = LAND
    world = world_of(grey, base=(0, 0))
    assert np.argwhere(world.reachable_free).tolist() == [[0, 0]]
    assert np.argwhere(world.mappable).tolist() == [[0, 0], [0, 1], [1, 0]]  # (1, 1) is free, unreachable
    assert np.isinf(world.free_path_distance_m[1, 1])


def test_free_path_distances_agree_with_reachability_on_random_worlds():
    rng = np.random.default_rng(5)
    for _ in range(5):
        grey = np.where(rng.uniform(size=(30, 30)) < 0.3, MOUNTAIN, LAND).astype(np.uint8)
        grey[0, 0] = LAND
        world = world_of(grey, base=(0, 0))
        assert np.array_equal(np.isfinite(world.free_path_distance_m), world.mappable)


def test_free_path_distance_goes_around_a_wall():
    grey = np.full((5, 7), LAND, np.uint8)
    grey[0:4, 3] = MOUNTAIN  # a wall with a gap at the bottom row
    world = world_of(grey, base=(0, 0))
    distance_cells = world.free_path_distance_m / world.cell_size_m
    assert distance_cells[0, 2] == pytest.approx(2.0)
    assert distance_cells[3, 3] == pytest.approx(3 * math.sqrt(2))  # occupied: one diagonal beyond (2, 2)
    # No corner cutting past the wall's end (3, 3): (0,0) -> (3,2) is 2 diagonals + 1 straight,
    # then (4,2), (4,3), (4,4) straight, then to (0,6) 2 diagonals + 2 straight.
    assert distance_cells[0, 6] == pytest.approx(4 * math.sqrt(2) + 6.0)
    assert world.longest_free_path_m == pytest.approx(float(np.max(distance_cells)) * 5.0)


def test_pixel_and_xy_conversions_are_vectorized_and_consistent():
    world = world_of(np.full((4, 6), LAND, np.uint8), base=(2, 3))
    assert world.base_xy_m == (12.5, 17.5)
    assert world.pixel_of_xy(12.5, 17.5) == (2, 3)
    assert world.pixel_of_xy(4.999, 5.0) == (0, 1)
    cols, rows = world.pixel_of_xy(np.array([0.0, 29.9, -0.1]), np.array([0.0, 19.9, 3.0]))
    assert cols.tolist() == [0, 5, -1] and rows.tolist() == [0, 3, 0]
    xs, ys = world.xy_of_pixel(np.array([0, 5]), np.array([3, 0]))
    assert xs.tolist() == [2.5, 27.5] and ys.tolist() == [17.5, 2.5]
    assert (world.rows, world.cols, world.width_m, world.height_m) == (4, 6, 30.0, 20.0)


def test_height_lookups_by_position_clamp_outside_the_image():
    grey = np.full((2, 3), LAND, np.uint8)
    grey[0, 2] = BUILDING
    world = world_of(grey, building_height_m=100.0)
    assert world.top_height_at_xy(12.0, 1.0) == pytest.approx(156.0)
    assert world.ground_height_at_xy(12.0, 1.0) == pytest.approx(56.0)
    assert world.top_height_at_xy(1000.0, -50.0) == pytest.approx(156.0)
    assert world.top_height_at_xy(0.0, 9.0) == pytest.approx(60.0)


def test_sam_sites_come_from_grey_blobs_and_from_the_list():
    grey = np.full((8, 8), LAND, np.uint8)
    grey[1:4, 1:4] = SAM
    grey[6, 6] = 0
    world = World.from_arrays(
        grey, cell_size_m=5.0, base_px=(0, 7), flight_altitude_m=120.0, listed_enemies=((7, 0),)
    )
    drawn = [(e.col, e.row) for e in world.enemies if e.from_heightmap]
    assert sorted(drawn) == [(2, 2), (6, 6)]
    listed = [e for e in world.enemies if not e.from_heightmap]
    assert [(e.col, e.row, e.x_m, e.y_m) for e in listed] == [(7, 0, 37.5, 2.5)]
    assert {e.kind for e in world.enemies} == {EnemyKind.SAM_SITE}
    assert not world.ground_truth_occupied[2, 2]  # a SAM site is not an obstacle


def test_world_arrays_are_read_only():
    world = world_of(np.full((3, 3), LAND, np.uint8))
    for array in (world.grey, world.terrain, world.ground_height_m, world.top_height_m, world.mappable):
        with pytest.raises(ValueError, match="read-only"):
            array[0, 0] = 0


def test_load_png_world(tmp_path):
    grey = np.full((4, 5), LAND, np.uint8)
    grey[0, 4] = MOUNTAIN
    world = load_world(write_world(tmp_path / "tiny", grey=grey))
    assert world.name == "tiny"
    assert (world.cell_size_m, world.height_per_level_m, world.building_height_m) == (10.0, 2.0, 150.0)
    assert world.origin.lat0_deg == 28.6024 and world.origin.alt0_m == 30.0
    assert world.base_px == (1, 1) and world.base_xy_m == (15.0, 15.0)
    assert np.array_equal(world.grey, grey)
    assert world.ground_truth_occupied[0, 4] and world.ground_truth_occupied.sum() == 1
    assert [(e.col, e.row) for e in world.enemies] == [(3, 0)]
    assert load_world(tmp_path / "tiny" / "world.yaml").base_px == (1, 1)


def test_load_thesis_raw_world(tmp_path):
    grey = np.arange(20, dtype=np.uint8).reshape(4, 5) + 150
    folder = tmp_path / "raw"
    folder.mkdir()
    (folder / "map.raw").write_bytes(grey.tobytes())
    text = YAML.replace("heightmap.png", "map.raw").replace("enemies:", "raw_size: [5, 4]\nenemies:")
    (folder / "world.yaml").write_text(text)
    assert np.array_equal(load_world(folder).grey, grey)


def test_building_height_defaults_when_omitted(tmp_path):
    text = YAML.replace("building_height_m: 150\n", "")
    assert load_world(write_world(tmp_path / "w", text)).building_height_m == 150.0


@pytest.mark.parametrize(
    ("edit", "key", "value"),
    [
        (lambda t: t.replace("cell_size_m: 10\n", ""), "cell_size_m", "missing"),
        (lambda t: t.replace("cell_size_m: 10", "cell_size_m: ten"), "cell_size_m", "'ten'"),
        (lambda t: t.replace("cell_size_m: 10", "cell_size_m: -10"), "cell_size_m", "-10"),
        (lambda t: t.replace("level_m: 2.0", "level_m: .nan"), "height_per_level_m", "nan"),
        (lambda t: t.replace("altitude_m: 200", "altitude_m: .inf"), "flight_altitude_m", "inf"),
        (lambda t: t.replace("heightmap.png", "nothing.png"), "heightmap", "nothing.png"),
        (lambda t: t.replace("base: [1, 1]", "base: [5, 1]"), "base", "[5, 1]"),
        (lambda t: t.replace("base: [1, 1]", "base: [1, -1]"), "base", "[1, -1]"),
        (lambda t: t.replace("base: [1, 1]", "base: [0, 0]"), "base", "[0, 0]"),  # inside the mountain
        (lambda t: t.replace("base: [1, 1]", "base: here"), "base", "'here'"),
        (lambda t: t.replace("alt_m: 30.0", "alt_m: null"), "origin.alt_m", "None"),
        (lambda t: t.replace("lon: -81.2001, ", ""), "origin", "'lat'"),
        (lambda t: t.replace("[3, 0]", "[3, 9]"), "enemies", "[3, 9]"),
        (lambda t: t.replace("sam_site", "tank"), "enemies", "'tank'"),
        (lambda t: t + "colour: red\n", "colour", "colour"),
        (lambda t: t.replace("enemies:", "raw_size: [5, -4]\nenemies:"), "raw_size", "[5, -4]"),
        # an integer no float holds is named, not an OverflowError, and not printed whole
        (lambda t: t.replace("cell_size_m: 10", "cell_size_m: " + "9" * 400), "cell_size_m",
         "(400 characters)"),
        (lambda t: t.replace("base: [1, 1]", "base: [" + "9" * 400 + ", 1]"), "base", "characters)"),
    ],
)
def test_bad_world_fails_naming_file_key_and_value(tmp_path, edit, key, value):
    grey = np.full((4, 5), LAND, np.uint8)
    grey[0, 0] = MOUNTAIN
    folder = write_world(tmp_path / "bad", edit(YAML), grey=grey)
    with pytest.raises(WorldError) as caught:
        load_world(folder)
    message = str(caught.value)
    assert str(folder / "world.yaml") in message
    assert key in message and value in message
    assert isinstance(caught.value, ValueError)


def test_unreadable_image_and_colour_image_fail(tmp_path):
    folder = write_world(tmp_path / "garbage")
    (folder / "heightmap.png").write_bytes(b"not a png at all")
    with pytest.raises(WorldError, match=r"world\.yaml: key 'heightmap': cannot read 'heightmap.png'"):
        load_world(folder)
    cv2.imwrite(str(folder / "heightmap.png"), np.full((4, 5, 3), LAND, np.uint8))
    with pytest.raises(WorldError, match="single-channel grey, got dtype uint8 with 3 channels"):
        load_world(folder)


def test_raw_size_must_match_the_file(tmp_path):
    folder = tmp_path / "raw"
    folder.mkdir()
    (folder / "map.raw").write_bytes(bytes(19))
    text = YAML.replace("heightmap.png", "map.raw").replace("enemies:", "raw_size: [5, 4]\nenemies:")
    (folder / "world.yaml").write_text(text)
    with pytest.raises(WorldError, match=r"key 'raw_size': \[5, 4\] needs 20 bytes, 'map.raw' has 19"):
        load_world(folder)


def test_missing_world_file_and_bad_yaml_fail(tmp_path):
    with pytest.raises(WorldError, match="cannot read the world file"):
        load_world(tmp_path / "nowhere")
    folder = write_world(tmp_path / "yaml", "base: [1, 1\n")
    with pytest.raises(WorldError, match="not valid YAML"):
        load_world(folder)
    folder = write_world(tmp_path / "digits", YAML.replace("cell_size_m: 10", "cell_size_m: " + "9" * 5000))
    with pytest.raises(WorldError, match="not valid YAML"):  # more digits than Python reads from text
        load_world(folder)


def test_from_arrays_rejects_a_bad_image():
    with pytest.raises(WorldError, match="<arrays>: key 'heightmap'"):
        World.from_arrays(np.zeros((3, 3), np.float32), cell_size_m=5, base_px=(0, 0), flight_altitude_m=9)


def test_bundled_worlds_load():
    for name in ("valley", "small"):
        world = load_world(bundled_world(name))
        assert world.name == name
        assert not world.ground_truth_occupied[world.base_px[1], world.base_px[0]]
    with pytest.raises(WorldError, match="no bundled world 'atlantis'"):
        bundled_world("atlantis")


def test_a_free_cell_joined_only_at_a_corner_is_neither_reachable_nor_mappable():
    occupied = np.array([[0, 1, 1],
                         [1, 0, 1],
                         [1, 1, 1],
                         [1, 1, 1]], dtype=bool)   # (1, 1) touches (0, 0) only diagonally
    reachable = reachable_free_cells(occupied, (0, 0))
    assert reachable.tolist() == [[True, False, False], [False, False, False],
                                  [False, False, False], [False, False, False]]
    mappable = mappable_cells(occupied, reachable)
    assert mappable.tolist() == [[True, True, False], [True, False, False],
                                 [False, False, False], [False, False, False]]
