"""The team picture and the map renderer, on hand-built updates and grids (no network)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from companion.protocol import AgentState
from groundstation.app.map_render import HALF_BLOCK, GoalMark, MapView, UavMark, heading_glyph, render_map
from groundstation.app.picture import (
    EventKind,
    TeamPicture,
    Telemetry,
    coverage_of,
    grid_of_cells,
    split_context,
)
from maps.allocation import Allocation
from maps.grid import CellState, GridSpec

SPEC = GridSpec(40, 60, 5.0)


def report(
    agent: int,
    t_ms: int,
    x: float,
    y: float,
    context: str = "Explore",
    health: float = 1.0,
    battery: float = 0.9,
) -> AgentState:
    """A companion's state as the protocol carries it; ``distance_m`` is the companion's own count."""
    return AgentState(
        agent, t_ms, 0.0, 0.0, 30.0, x, y, (3.0, 4.0, 0.0), "AUTO_MISSION", context, 1.0, battery, health,
        distance_m=math.hypot(x, y),
    )


def kinds(picture: TeamPicture) -> list[EventKind]:
    return [e.kind for e in picture.events]


def test_reports_and_telemetry_join_by_system_id():
    picture = TeamPicture(SPEC)
    picture.apply_state(report(0, 1000, 10.0, 10.0, "Mapping.GoToFrontier"), now_s=1.0)
    picture.apply_state(report(0, 1500, 13.0, 14.0, "Mapping.GoToFrontier"), now_s=1.5)
    picture.apply_telemetry(
        Telemetry(1, 1.2, "QUADROTOR", "AUTO_MISSION", True, 31.0, 5.0, 90.0, 0.8, "3D_FIX", 10)
    )
    picture.apply_goals({0: Allocation(0, (100.0, 50.0), 30.0, 9000, 0.0)}, now_s=1.5)
    (row,) = picture.rows(now_s=2.0)
    assert (row.sysid, row.agent_id, row.vehicle_type, row.armed) == (1, 0, "QUADROTOR", True)
    assert (row.context, row.sub_context) == ("Mapping", "GoToFrontier")
    assert row.distance_m == pytest.approx(math.hypot(13.0, 14.0))  # the newest state's
    assert row.mavlink_age_s == pytest.approx(0.8) and row.zenoh_age_s == pytest.approx(0.5)
    assert row.gps == "3D_FIX 10" and row.goal.goal_xy_m == (100.0, 50.0)
    assert picture.sim_time_ms == 1500


def test_events_for_context_switches_allocations_releases_and_stale_states():
    picture = TeamPicture(SPEC)
    picture.apply_state(report(1, 1000, 0, 0, "Explore"), 0.0)
    picture.apply_state(report(1, 2000, 0, 0, "ReturnHome"), 0.1)
    picture.apply_state(report(1, 1500, 0, 0, "Stale"), 0.2)  # older than the held one: ignored
    def goal(x_m: float, lease_ms: int) -> dict[int, Allocation]:
        return {1: Allocation(1, (x_m, 5.0), 10.0, lease_ms, 0.0)}

    picture.apply_goals(goal(5.0, 5000), 0.3)
    picture.apply_goals(goal(11.0, 6000), 0.31)  # refined within its radius: quiet
    picture.apply_goals(goal(14.0, 6500), 0.32)  # still within 10 m of the one logged
    picture.apply_goals(goal(20.0, 7000), 0.33)  # drifted 15 m from the one logged: logged
    picture.apply_goals({}, 0.4)
    assert kinds(picture) == [
        EventKind.CONTEXT, EventKind.CONTEXT, EventKind.ALLOCATION, EventKind.ALLOCATION, EventKind.RELEASE
    ]
    assert "(20, 5)" in picture.events[3].text and picture.goals == {}
    assert "Explore → ReturnHome" in picture.events[1].text and picture.reports[1].context == "ReturnHome"


def test_warnings_for_damage_low_battery_lost_links_and_drops_fire_once():
    picture = TeamPicture(SPEC)
    picture.apply_state(report(0, 1000, 0, 0, health=1.0, battery=0.5), 0.0)
    picture.apply_state(report(0, 2000, 0, 0, health=0.6, battery=0.1), 0.5)
    picture.apply_state(report(0, 3000, 0, 0, health=0.6, battery=0.1), 1.0)
    picture.apply_traffic(1.0, {"map": {"rx_bytes": 0, "rx_msgs": 0}}, dropped=2)
    picture.apply_traffic(1.1, {"map": {"rx_bytes": 0, "rx_msgs": 0}}, dropped=2)
    picture.check_links(now_s=10.0)
    picture.check_links(now_s=11.0)
    warnings = [e.text for e in picture.events if e.kind is EventKind.WARNING]
    assert len(warnings) == 4, warnings
    assert any("damaged" in w for w in warnings) and any("low battery" in w for w in warnings)
    assert any("Zenoh link lost" in w for w in warnings) and any("dropped 2 malformed" in w for w in warnings)


def test_coverage_eta_and_traffic_rates():
    picture = TeamPicture(SPEC)
    cells = np.zeros((SPEC.rows, SPEC.cols), dtype=np.uint8)
    for step, t_ms in enumerate((10_000, 20_000)):
        cells[: 10 * (step + 1)] = CellState.FREE
        picture.apply_state(report(0, t_ms, 0, 0), now_s=step)
        picture.apply_cells(cells.copy())
        picture.apply_traffic(step, {"map": {"rx_bytes": 1000 * step, "rx_msgs": 10 * step}}, 0)
    progress = picture.progress(now_s=1.0)
    assert progress.coverage_frac == pytest.approx(0.5)
    assert progress.eta_s == pytest.approx(20.0)  # 25 % per 10 s, 50 % to go
    assert progress.traffic_bytes_s["map"] == pytest.approx(1000.0)
    with pytest.raises(ValueError, match="do not match"):
        picture.apply_cells(np.zeros((3, 3), dtype=np.uint8))


def test_snapshot_is_json_with_every_vehicle():
    import json

    picture = TeamPicture(SPEC)
    for agent in range(3):
        picture.apply_state(report(agent, 1000, 10.0 * agent, 0), 0.0)
    snapshot = json.loads(json.dumps(picture.snapshot(now_s=0.5)))
    assert [v["sysid"] for v in snapshot["vehicles"]] == [1, 2, 3]
    assert snapshot["map"]["rows"] == SPEC.rows and snapshot["coverage"] == 0.0


def test_split_context_and_coverage_and_grid_of_cells_keep_classes():
    assert split_context("Mapping/Sweep") == ("Mapping", "Sweep") and split_context("Idle") == ("Idle", "")
    cells = np.array([[0, 1], [2, 1]], dtype=np.uint8)
    assert coverage_of(cells) == 0.75
    assert np.array_equal(grid_of_cells(cells, GridSpec(2, 2, 1.0)).classify(), cells)


# ------------------------------------------------------------------------------------------ renderer


def test_half_blocks_carry_two_rows_and_zoom_keeps_obstacles():
    cells = np.zeros((4, 6), dtype=np.uint8)
    cells[0], cells[1] = CellState.OCCUPIED, CellState.FREE
    frame = render_map(cells, GridSpec(4, 6, 1.0), MapView(6, 2, zoom=1))
    assert frame.lines[0].plain == HALF_BLOCK * 6
    style = frame.lines[0].spans[0].style
    assert str(style.color.triplet.hex) == "#d04a2c" and str(style.bgcolor.triplet.hex) == "#a8c8a0"
    lone = np.zeros((8, 8), dtype=np.uint8)
    lone[5, 6] = CellState.OCCUPIED
    zoomed = render_map(lone, GridSpec(8, 8, 1.0), MapView(2, 1, zoom=4))
    lower = [span.style.bgcolor.triplet.hex for span in zoomed.lines[0].spans]
    assert lower == ["#3c3c3c", "#d04a2c"]  # the lone obstacle survives a 4× zoom-out, in the lower pixel


def test_uavs_goals_and_fit_zoom():
    spec = GridSpec(400, 400, 5.0)
    cells = np.zeros((400, 400), dtype=np.uint8)
    view = MapView(100, 50)
    assert view.fit_zoom(spec) == 4
    uav = UavMark("3", (1000.0, 1000.0), 90.0, 2)
    frame = render_map(cells, spec, view, [uav], [GoalMark((1500.0, 1000.0), 200.0, 2)])
    text = frame.plain()
    assert "→3" in text and "✚" in text and text.count("·") > 10
    assert len(frame.lines) == 50 and all(len(line.plain) == 100 for line in frame.lines)
    assert heading_glyph(0.0) == "↑" and heading_glyph(225.0) == "↙" and heading_glyph(None) == "◆"


def test_pan_off_the_map_shows_outside_and_render_is_fast():
    spec = GridSpec(400, 400, 5.0)
    cells = np.random.default_rng(1).integers(0, 3, (400, 400)).astype(np.uint8)
    far = render_map(cells, spec, MapView(10, 5, centre_xy_m=(-5000.0, -5000.0), zoom=1))
    assert {span.style.color.triplet.hex for line in far.lines for span in line.spans} == {"#000000"}
    uavs = [UavMark(str(i + 1), (200.0 * i, 300.0), 45.0 * i, i) for i in range(6)]
    start = time.perf_counter()
    for _ in range(10):
        render_map(cells, spec, MapView(120, 50), uavs)
    assert (time.perf_counter() - start) / 10 < 0.05  # generous: the machine is shared
