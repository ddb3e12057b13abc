import cv2
import numpy as np
import pytest
import yaml

from maps.export import (
    AllocationMark,
    MapFormatError,
    Track,
    VehicleMark,
    load_ros_map,
    render_map,
    write_png,
    write_ros_map,
)
from maps.grid import CellState, GridSpec, OccupancyGrid


def _grid(origin=(0.0, 0.0)):
    grid = OccupancyGrid(GridSpec(rows=30, cols=40, resolution_m=5.0, origin_xy_m=origin))
    grid.log_odds[5:25, 5:35] = -1.0
    grid.log_odds[0, :] = 2.0                      # a wall along the north edge
    grid.log_odds[10:12, 20] = 3.0
    return grid


def test_ros_map_has_map_server_pixels_and_keys(tmp_path):
    grid = _grid()
    pgm = write_ros_map(grid, tmp_path / "map.yaml")
    data = pgm.read_bytes()
    header = b"P5\n# skyscout occupancy map\n40 30\n255\n"
    assert data.startswith(header) and len(data) == len(header) + 30 * 40
    pixels = np.frombuffer(data[len(header):], dtype=np.uint8).reshape(30, 40)
    assert pixels[0, 0] == 0 and pixels[6, 6] == 254 and pixels[27, 2] == 205
    description = yaml.safe_load((tmp_path / "map.yaml").read_text())
    assert description == {"image": "map.pgm", "mode": "trinary", "resolution": 5.0,
                           "origin": [0.0, -150.0, 0.0], "negate": 0, "occupied_thresh": 0.65,
                           "free_thresh": 0.196}


def test_ros_map_round_trips_states_and_geometry(tmp_path):
    grid = _grid(origin=(100.0, 50.0))
    write_ros_map(grid, tmp_path / "out.yaml")
    assert yaml.safe_load((tmp_path / "out.yaml").read_text())["origin"] == [100.0, -200.0, 0.0]
    loaded = load_ros_map(tmp_path / "out.yaml")
    assert np.array_equal(loaded.states, grid.classify())
    assert loaded.spec == grid.spec
    assert set(np.unique(loaded.states)) == {CellState.UNKNOWN, CellState.FREE, CellState.OCCUPIED}


def test_bad_map_files_are_named(tmp_path):
    (tmp_path / "a.yaml").write_text("image: missing.pgm\nresolution: 1\norigin: [0, 0, 0]\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    with pytest.raises(MapFormatError, match=r"a\.yaml: key image: cannot read"):
        load_ros_map(tmp_path / "a.yaml")
    (tmp_path / "b.yaml").write_text("image: x.pgm\norigin: [0, 0, 0]\n")
    with pytest.raises(MapFormatError, match=r"b\.yaml: missing key resolution"):
        load_ros_map(tmp_path / "b.yaml")
    with pytest.raises(MapFormatError, match=r"c\.yaml: cannot read"):
        load_ros_map(tmp_path / "c.yaml")
    (tmp_path / "d.yaml").write_text("image: x.pgm\nresolution: 1\norigin: [0, 0, 0]\nnegate: yes\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    with pytest.raises(MapFormatError, match=r"d\.yaml: key negate must be 0 or 1"):
        load_ros_map(tmp_path / "d.yaml")


def test_render_colours_cells_and_draws_overlays(tmp_path):
    grid = _grid()
    plain = render_map(grid, max_side_px=400)
    assert plain.shape == (300, 400, 3) and plain.dtype == np.uint8
    assert tuple(plain[2, 2]) == (25, 25, 25) and tuple(plain[100, 100]) == (238, 238, 238)
    assert tuple(plain[295, 5]) == (150, 150, 150)
    overlays = render_map(
        grid, max_side_px=400,
        tracks=[Track(0, np.array([[30.0, 100.0], [170.0, 100.0]]))],
        vehicles=[VehicleMark(1, (150.0, 60.0), heading_deg=90.0)],
        allocations=[AllocationMark(2, (80.0, 60.0), radius_m=20.0)],
    )
    assert tuple(overlays[200, 100]) == (40, 40, 220)                  # agent 0's track, world (50, 100)
    assert tuple(overlays[120, 305]) == (200, 120, 0)                  # agent 1, nose pointing east
    assert tuple(overlays[120, 160 + 40]) == (30, 160, 30)             # agent 2's claim circle, east point
    changed = np.any(overlays != plain, axis=2)
    assert changed[:, :30].sum() == 0                                  # nothing drawn far from the marks
    write_png(tmp_path / "map.png", overlays)
    assert np.array_equal(cv2.imread(str(tmp_path / "map.png")), overlays)
