"""Mission uploads take sim time: measured, and a route's waypoints the vehicle flies past meanwhile
left out where the route runs straight on (``companion.mission_uploads``, ``route_ahead``'s lead), as
are first waypoints close by that the moving vehicle would turn sharply for (``_smoothed_start``)."""

from __future__ import annotations

import numpy as np
import pytest

from companion.mapping_planner import MappingPlanner
from companion.mission_uploads import UploadTimes, passed_first_waypoint
from maps.grid import GridSpec
from maps.team_mapping import MappingParams

FREE_L = -2.0
LANE = ((10.5, 22.5), (20.5, 22.5), (30.5, 22.5), (40.5, 22.5), (50.5, 22.5))
EAST = (10.0, 0.0)


def planner() -> MappingPlanner:
    return MappingPlanner(GridSpec(60, 60, 1.0), own_id=1, params=MappingParams(sensor_range_m=8.0),
                          replan_period_ms=5_000)


def free_map() -> np.ndarray:
    return np.full((60, 60), FREE_L, dtype=np.float32)


def test_the_expected_upload_is_the_longest_recent_one():
    uploads = UploadTimes()
    assert uploads.expected_s == 0.0 and uploads.summary() == "no mission uploads"
    for took_ms in (3_000, 500, 400, 300, 200):
        uploads.add(took_ms, passed_first=False)
    assert uploads.expected_s == 3.0
    uploads.add(100, passed_first=True)
    assert uploads.expected_s == 0.5, "the 3 s upload is six uploads back"
    assert uploads.count == 6 and uploads.longest_ms == 3_000 and uploads.passed_first == 1
    assert "6 mission uploads" in uploads.summary() and "longest 3.0 s" in uploads.summary()


@pytest.mark.parametrize("now_xy, passed", [
    ((35.0, 0.0), True),    # beyond the first waypoint at (30, 0), outside its 2 m radius
    ((31.0, 0.0), False),   # beyond it but within the acceptance radius: reached
    ((20.0, 0.0), False),   # short of it
    ((30.0, 10.0), False),  # off to the side: 10 m from it, not beyond it along the leg
])
def test_a_first_waypoint_is_passed_only_beyond_it_along_the_leg_and_outside_its_radius(now_xy, passed):
    assert passed_first_waypoint((0.0, 0.0), (30.0, 0.0), now_xy, acceptance_m=2.0) is passed


def test_waypoints_within_the_lead_are_left_out_on_a_straight_lane_flown_along():
    p = planner()
    assert p.route_ahead(free_map(), (12.0, 22.5), LANE, lead_m=15.0, heading_xy=EAST) == LANE[2:]
    assert p.route_ahead(free_map(), (12.0, 22.5), LANE, lead_m=0.0, heading_xy=EAST) == LANE[1:]
    assert p.route_ahead(free_map(), (12.0, 22.5), LANE, lead_m=500.0, heading_xy=EAST) == LANE[-1:], \
        "the goal is always kept"


def test_nothing_is_left_out_at_a_bend_against_the_heading_or_without_one():
    p = planner()
    bend = ((10.5, 22.5), (20.5, 22.5), (20.5, 40.5))
    assert p.route_ahead(free_map(), (12.0, 22.5), bend, lead_m=15.0, heading_xy=EAST) == bend[1:]
    assert p.route_ahead(free_map(), (12.0, 22.5), LANE, lead_m=15.0, heading_xy=(0.0, 10.0)) == LANE[1:]
    assert p.route_ahead(free_map(), (12.0, 22.5), LANE, lead_m=15.0) == LANE[1:]
    assert p.route_ahead(free_map(), (12.0, 30.5), LANE, lead_m=15.0, heading_xy=EAST) == LANE[1:], \
        "8 m off the route: its leg back to the route is flown as judged"


SIDESTEP = ((10.5, 22.5), (8.5, 30.5), (40.5, 30.5))
"""A route planned at (10.5, 22.5) beside a wall: a step away from it, back and to the side, then on."""


def test_waypoints_behind_the_vehicle_are_left_out_when_the_leg_past_them_is_clear():
    p = planner()
    flown_past = (16.0, 22.5)  # the vehicle flew on east while the route was decided and uploaded
    assert p.route_ahead(free_map(), flown_past, SIDESTEP, heading_xy=EAST) == SIDESTEP[-1:]
    assert p.route_ahead(free_map(), flown_past, SIDESTEP) == SIDESTEP, "hovering: flown as planned"
    assert p.route_ahead(free_map(), flown_past, SIDESTEP, heading_xy=(-10.0, 0.0)) == SIDESTEP, \
        "flying west, the route's start and its side step lie ahead"


def test_a_waypoint_behind_is_kept_when_the_leg_past_it_is_blocked():
    log_odds = free_map()
    log_odds[25:28, 27:30] = 2.0  # a rock on the straight line from (16, 22.5) to (40.5, 30.5)
    route = planner().route_ahead(log_odds, (16.0, 22.5), SIDESTEP, heading_xy=EAST)
    assert route == SIDESTEP[1:], "the start is left out, the side step round the rock is flown"


def test_a_waypoint_behind_but_far_is_kept():
    far_back = ((10.5, 22.5), (10.5, 45.5), (55.5, 45.5))
    route = planner().route_ahead(free_map(), (12.0, 10.0), far_back, heading_xy=(0.0, -10.0))
    assert route[-2:] == far_back[1:], "35 m behind: a detour, not a step the vehicle flew past"


def test_a_side_step_close_by_is_left_out_and_a_lane_corner_ahead_is_kept():
    p = planner()
    side_step = ((10.5, 22.5), (16.5, 12.5), (50.5, 12.5))  # 10 m to the side, then on east
    assert p.route_ahead(free_map(), (16.0, 22.5), side_step, heading_xy=EAST) == side_step[-1:]
    corner = ((10.5, 22.5), (30.5, 22.5), (30.5, 50.5))  # on east to the lane's end, then south
    assert p.route_ahead(free_map(), (16.0, 22.5), corner, heading_xy=EAST) == corner[1:]
