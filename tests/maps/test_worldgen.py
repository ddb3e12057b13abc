"""Seeded world generation: determinism, the bundled files, the valley's sizing and its passes."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from maps import worldgen
from maps.world import TerrainType, bundled_world, load_world

SENSOR_RANGE_M = 60.0
CRUISE_M_S = 10.0
PASS_CLEARANCE_PX = 4  # a 40 m wide pass at 5 m cells: a disk of radius 20 m fits


@pytest.fixture(scope="module")
def valley():
    return load_world(bundled_world("valley"))


def test_generation_is_deterministic_per_seed():
    for generate in (worldgen.generate_valley, worldgen.generate_small):
        assert np.array_equal(generate().grey, generate().grey)
    for kind in ("rooms", "hills"):
        first = worldgen.generate_random_world(7, kind)
        assert np.array_equal(first.grey, worldgen.generate_random_world(7, kind).grey)
        assert not np.array_equal(first.grey, worldgen.generate_random_world(8, kind).grey)
    assert not np.array_equal(worldgen.generate_valley(1).grey, worldgen.generate_valley(2).grey)


def test_bundled_files_are_what_the_generator_writes(tmp_path):
    assert worldgen.main(["--out", str(tmp_path)]) == 0
    for name in ("valley", "small"):
        bundled, fresh = bundled_world(name), tmp_path / name
        assert (bundled / "world.yaml").read_text() == (fresh / "world.yaml").read_text()
        for image in ("heightmap.png", "preview.png"):
            ours = cv2.imread(str(bundled / image), cv2.IMREAD_UNCHANGED)
            assert np.array_equal(ours, cv2.imread(str(fresh / image), cv2.IMREAD_UNCHANGED))
        assert np.array_equal(load_world(fresh).mappable, load_world(bundled).mappable)


def test_valley_has_the_thesis_ingredients(valley):
    assert (valley.rows, valley.cols, valley.cell_size_m) == (500, 500, 5.0)
    assert set(np.unique(valley.terrain).tolist()) == {
        TerrainType.MOUNTAIN,
        TerrainType.HILL,
        TerrainType.LAND,
        TerrainType.ROAD,
        TerrainType.WATER,
        TerrainType.BUILDING,
        TerrainType.SAM_SITE,
    }
    buildings = (valley.terrain == TerrainType.BUILDING).astype(np.uint8)
    assert cv2.connectedComponents(buildings, connectivity=8)[0] - 1 == 3
    assert len(valley.enemies) == 3 and all(valley.reachable_free[e.row, e.col] for e in valley.enemies)
    col, row = valley.base_px
    assert valley.rows - 1 - row <= 10 and abs(col - valley.cols / 2) <= 10  # middle of the south edge
    assert valley.flight_altitude_m == 120.0


def test_valley_heights_most_below_flight_altitude_mountains_and_buildings_above(valley):
    low = np.isin(valley.terrain, [TerrainType.LAND, TerrainType.HILL, TerrainType.WATER, TerrainType.ROAD])
    assert low.mean() > 0.75
    assert not valley.ground_truth_occupied[low].any()
    tall = np.isin(valley.terrain, [TerrainType.MOUNTAIN, TerrainType.BUILDING])
    assert np.array_equal(valley.ground_truth_occupied, tall)


def test_valley_lets_six_agents_pay_off(valley):
    """Area term for N = 6 at least twice the transit term (issue 2's sizing rule)."""
    area_m2, farthest_m = valley.mappable_area_m2, valley.longest_free_path_m
    area_term_s = area_m2 / (6 * 2 * SENSOR_RANGE_M * CRUISE_M_S)
    transit_term_s = (farthest_m - SENSOR_RANGE_M) / CRUISE_M_S
    assert area_term_s >= 2.0 * transit_term_s
    assert 4.0e6 < area_m2 < 6.25e6 and 2000.0 < farthest_m < 3500.0


def reachable_through_wide_passes(free: np.ndarray, base_px: tuple[int, int]) -> np.ndarray:
    """The free cells swept by a 40 m disk whose centre travels from the base (outside = obstacle)."""
    offsets = np.arange(-PASS_CLEARANCE_PX, PASS_CLEARANCE_PX + 1)
    disk = (offsets[:, None] ** 2 + offsets[None, :] ** 2 <= PASS_CLEARANCE_PX**2).astype(np.uint8)
    centres = cv2.erode(free.astype(np.uint8), disk, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    _, labels = cv2.connectedComponents(centres, connectivity=8)
    col, row = base_px
    assert centres[row, col], "the base has 20 m of clearance"
    swept = cv2.dilate((labels == labels[row, col]).astype(np.uint8), disk) > 0
    return swept & free


@pytest.mark.parametrize("name", ["valley", "small"])
def test_all_free_space_is_reached_through_passes_at_least_40_m_wide(name):
    """Every free cell reachable from the base is swept by a 40 m disk travelling from the base."""
    world = load_world(bundled_world(name))
    free = ~world.ground_truth_occupied
    swept = reachable_through_wide_passes(free, world.base_px)
    assert np.array_equal(swept, world.reachable_free)
    assert not (free & ~world.reachable_free).any()  # no free pockets cut off from the base


def test_small_is_small_with_a_ridge_and_buildings():
    world = load_world(bundled_world("small"))
    assert (world.width_m, world.height_m) == (600.0, 600.0)
    mountains = cv2.connectedComponents((world.terrain == TerrainType.MOUNTAIN).astype(np.uint8))[0] - 1
    buildings = cv2.connectedComponents((world.terrain == TerrainType.BUILDING).astype(np.uint8))[0] - 1
    assert mountains >= 1 and buildings == 2
    assert world.rows - 1 - world.base_px[1] <= 10
    one_agent_area_term_s = world.mappable_area_m2 / (2 * SENSOR_RANGE_M * CRUISE_M_S)
    assert one_agent_area_term_s < 400.0


@pytest.mark.parametrize("kind", ["rooms", "hills"])
def test_random_worlds_are_valid_and_mostly_reachable(kind):
    for seed in (1, 2):
        world = worldgen.generate_random_world(seed, kind).to_world()
        assert world.mappable.mean() > 0.6
        assert world.ground_truth_occupied.any()
        assert not (~world.ground_truth_occupied & ~world.reachable_free).any()


def test_random_world_kind_is_checked():
    with pytest.raises(ValueError, match="kind must be 'rooms' or 'hills', got 'caves'"):
        worldgen.generate_random_world(1, "caves")


def test_preview_marks_the_base(valley):
    image = worldgen.render_preview(valley)
    assert image.dtype == np.uint8 and image.shape == (500, 500, 3)
    col, row = valley.base_px
    assert tuple(image[row, col].tolist()) == (255, 0, 255)


def test_random_hills_never_wall_the_base_into_a_pocket():
    """Seed 857647463 once gave a base boxed in by peaks (2 % of the world free, nothing to map)."""
    for seed in [857647463, *range(40)]:
        world = worldgen.generate_random_world(seed, "hills", 80)
        free_share = float((world.grey < worldgen.GREY_MOUNTAIN_MIN).mean())
        assert free_share >= 0.4, (seed, free_share)
