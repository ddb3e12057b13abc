"""The companion's planner triggers and the live mission binding, on hand-built log-odds maps."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from companion.cxbr.agent import Agent
from companion.executor import where_it_goes
from companion.mapping_behaviours import (
    EXTRA_FACTS,
    PLAN_ID,
    MissionParameterError,
    load_live_mission,
    splice_parameters,
)
from companion.mapping_planner import MappingPlanner, ReplanReason
from companion.missions.mapping import MISSION_FILE, FlyToGoal
from maps.allocation import Allocation
from maps.grid import GridSpec
from maps.paths import cell_of_xy
from maps.team_mapping import MappingParams, Status

SPEC = GridSpec(60, 60, 1.0)
FREE_L, OCC_L = -2.0, 3.0
START_XY = (20.5, 30.5)


def corridor_map() -> np.ndarray:
    """Log-odds: free everywhere west of column 50, unknown east of it."""
    log_odds = np.full((60, 60), FREE_L, dtype=np.float32)
    log_odds[:, 50:] = 0.0
    return log_odds


def planner() -> MappingPlanner:
    return MappingPlanner(SPEC, own_id=1, params=MappingParams(sensor_range_m=8.0), replan_period_ms=5_000)


def test_a_held_goal_is_kept_until_it_is_seen_and_the_plan_is_old_enough():
    p, log_odds = planner(), corridor_map()
    decision = p.select(log_odds, START_XY, [], now_ms=1_000)
    assert decision.status is Status.GO and p.plan.plan_id == 1
    assert p.replan_reason(log_odds, START_XY, [], now_ms=2_000) is None
    seen = log_odds.copy()
    seen[:, 50:] = FREE_L  # the unknown strip was swept: the goal is no longer a frontier cell
    seen[:, 58:] = 0.0
    assert p.replan_reason(seen, START_XY, [], now_ms=2_000) is None  # held seen_hold_ms: same heading
    assert p.replan_reason(seen, START_XY, [], now_ms=3_000) is ReplanReason.SEEN


def test_a_wall_across_the_route_and_a_stronger_teammate_claim_trigger_re_plans():
    p, log_odds = planner(), corridor_map()
    p.select(log_odds, START_XY, [], now_ms=0)
    walled = log_odds.copy()
    walled[:, 35:38] = OCC_L
    walled[0:2, 35:38] = FREE_L  # a gap far north: reachable, but not along the held route
    assert p.replan_reason(walled, START_XY, [], now_ms=1_000) is ReplanReason.BLOCKED
    goal = p.plan.goal_xy_m
    cheaper = Allocation(0, goal, 8.0, lease_expiry_ms=60_000, path_cost_m=1.0)
    assert p.replan_reason(log_odds, START_XY, [cheaper], now_ms=1_000) is ReplanReason.TAKEN
    assert p.replan_reason(walled, START_XY, [cheaper], now_ms=1_000) is ReplanReason.BLOCKED, \
        "blocked before taken: a taken re-plan keeps the held route"
    dearer = Allocation(2, goal, 8.0, lease_expiry_ms=60_000, path_cost_m=1e6)
    assert p.replan_reason(log_odds, START_XY, [dearer], now_ms=1_000) is None
    assert p.replan_reason(log_odds, START_XY, [], now_ms=5_000) is ReplanReason.STALE


def test_a_teammate_done_triggers_a_re_plan_after_a_blocked_route_and_a_taken_goal():
    p, log_odds = planner(), corridor_map()
    p.select(log_odds, START_XY, [], now_ms=0)
    news = {"now_ms": 1_000, "teammate_done": True}
    assert p.replan_reason(log_odds, START_XY, [], **news) is ReplanReason.TEAMMATE_DONE
    assert p.replan_reason(log_odds, START_XY, [], now_ms=1_000) is None
    walled = log_odds.copy()
    walled[:, 35:38] = OCC_L
    assert p.replan_reason(walled, START_XY, [], **news) is ReplanReason.BLOCKED
    cheaper = Allocation(0, p.plan.goal_xy_m, 8.0, lease_expiry_ms=60_000, path_cost_m=1.0)
    assert p.replan_reason(log_odds, START_XY, [cheaper], **news) is ReplanReason.TAKEN


def test_a_teammate_done_is_news_once_and_again_after_it_went_back_to_work():
    from types import SimpleNamespace

    from companion.runtime import TeammateDoneNews

    news = TeammateDoneNews()
    exploring, done = SimpleNamespace(status="exploring"), SimpleNamespace(status="done")
    assert not news.heard({0: exploring, 2: exploring})
    assert news.heard({0: done, 2: exploring})
    assert not news.heard({0: done, 2: exploring}), "heard once"
    assert news.heard({0: done, 2: done}), "a second teammate done is news too"
    assert not news.heard({0: exploring, 2: done})
    assert news.heard({0: done, 2: done}), "done again after new work"


def test_an_unknown_goal_is_not_seen_a_lane_end_is_still_worth_the_flight():
    p, log_odds = planner(), corridor_map()
    p.select(log_odds, START_XY, [], now_ms=0)
    lane_end = (55.5, 30.5)  # a coverage run's end, deep in the unknown strip
    decision = replace(p.plan.decision, goal_xy_m=lane_end, waypoints_xy_m=(lane_end,))
    p.plan = replace(p.plan, decision=decision)
    assert p.replan_reason(log_odds, START_XY, [], now_ms=3_000) is None, "the goal cell is unknown"


def test_a_stale_re_plan_to_the_same_goal_keeps_the_route_and_the_plan_id():
    p, log_odds = planner(), corridor_map()
    p.select(log_odds, START_XY, [], now_ms=0)
    first = p.plan
    p.select(log_odds, START_XY, [], now_ms=5_000, keep_route=True)
    assert p.plan.plan_id == first.plan_id and p.plan.waypoints_xy_m == first.waypoints_xy_m
    assert p.plan.allocation.lease_expiry_ms > first.allocation.lease_expiry_ms
    p.select(log_odds, (30.5, 10.5), [], now_ms=6_000)
    assert p.plan.plan_id == first.plan_id + 1


def test_starved_offers_an_unclaimed_route_and_done_means_no_frontier():
    p, log_odds = planner(), corridor_map()
    claims = [Allocation(0, (55.0, y + 0.5), 40.0, 60_000, 0.0) for y in range(0, 60, 10)]
    decision = p.decide(log_odds, START_XY, claims, now_ms=0)
    assert decision.status is Status.STARVED and p.starved and not p.frontier_available
    assert p.reposition is not None and p.reposition_id == 1
    assert p.reposition.waypoints_xy_m[-1][0] > 40  # toward the unexplored east
    done = p.decide(np.full((60, 60), FREE_L, dtype=np.float32), START_XY, [], now_ms=0)
    assert done.status is Status.DONE and p.own_done


def test_a_route_home_avoids_walls():
    p = planner()
    log_odds = np.full((60, 60), FREE_L, dtype=np.float32)
    log_odds[10:50, 30:32] = OCC_L
    route = p.route_to(log_odds, (15.5, 30.5), (45.5, 30.5))
    assert route[-1] == (45.5, 30.5)
    rows = [cell_of_xy(point, SPEC)[0] for point in route[:-1]]
    assert any(row < 10 or row >= 50 for row in rows), route


def test_parameters_are_spliced_in_place_and_an_unknown_one_is_refused():
    text = MISSION_FILE.read_text()
    spliced = splice_parameters(text, {"cruise_alt_m": 42.5, "speed_m_s": 7.0})
    assert spliced.count("\n") == text.count("\n")
    assert "cruise_alt_m: 42.5" in spliced and "speed_m_s: 7.0" in spliced
    with pytest.raises(MissionParameterError, match="cruise_altitude"):
        splice_parameters(text, {"cruise_altitude": 1.0})


def test_transit_flies_each_new_plan_while_it_stays_active():
    spec = load_live_mission({"cruise_alt_m": 20.0, "speed_m_s": 8.0})
    clock = [0.0]
    agent = Agent("uav0", spec.build(), lambda: clock[0])
    agent.update_facts(EXTRA_FACTS)
    agent.setup()
    agent.start()
    flying = {"armed": True, "in_air": True, "altitude_m": 20.0, "frontier_available": True,
              "goal_selected": True, PLAN_ID: 1}
    agent.update_facts(flying)
    for _ in range(4):  # Launch -> Explore (SelectFrontier) -> Transit
        clock[0] += 0.5
        agent.tick()
    assert agent.active == ("Explore", "Transit")
    clock[0] += 0.5
    assert agent.tick() == ()
    agent.update_facts({PLAN_ID: 2})
    clock[0] += 0.5
    assert agent.tick() == (FlyToGoal(20.0, 8.0),)


def test_a_vehicle_just_outside_the_area_plans_from_the_nearest_cell_inside():
    p, log_odds = planner(), corridor_map()
    outside = (-3.0, 30.5)
    assert p.clamp(outside) == (0.5, 30.5) and p.clamp(START_XY) == START_XY
    assert p.select(log_odds, outside, [], now_ms=0).status is Status.GO
    assert p.route_to(log_odds, (20.5, 61.0), (45.5, 30.5))[-1] == (45.5, 30.5)


def test_a_route_home_is_judged_on_what_lies_ahead_of_the_vehicle():
    """ReturnToBase re-plans when terrain seen late blocks the rest of its route (it used to fly on)."""
    p = planner()
    route = ((10.5, 30.5), (40.5, 30.5), (40.5, 10.5))
    free = np.full((60, 60), FREE_L, dtype=np.float32)
    assert p.route_ahead_clear(free, (10.5, 30.5), route)
    wall_ahead = free.copy()
    wall_ahead[5:25, 40] = OCC_L  # across the last leg
    assert not p.route_ahead_clear(wall_ahead, (12.0, 30.5), route)
    wall_behind = free.copy()
    wall_behind[25:36, 15] = OCC_L  # across the first leg, already flown
    assert p.route_ahead_clear(wall_behind, (40.5, 28.0), route)



def test_a_vehicle_a_cell_off_its_lane_is_still_on_it_farther_off_it_is_judged_from_where_it_is():
    """Lanes run along margins: judged from the vehicle, one that drifted a cell into the margin read
    as blocked, and a third of the decisions of a 4-agent valley run were such re-plans."""
    p = planner()
    log_odds = np.full((60, 60), FREE_L, dtype=np.float32)
    log_odds[20, :] = OCC_L  # a long wall; its margin is row 21, the lane runs along row 22
    lane = ((10.5, 22.5), (50.5, 22.5))
    assert p.route_ahead_clear(log_odds, (10.5, 22.5), lane)
    drifted = (30.5, 21.5)  # a cell into the margin
    assert p.route_ahead(log_odds, drifted, lane) == ((50.5, 22.5),)
    assert not p._route_clear(log_odds, [drifted, (50.5, 22.5)]), "from the vehicle itself: blocked"
    log_odds[25, 35:45] = OCC_L  # a short wall between the lane and a vehicle far off it
    assert p.route_ahead_clear(log_odds, (40.5, 23.5), lane)
    assert not p.route_ahead_clear(log_odds, (40.5, 28.5), lane), "6 m off: the way back counts"


def test_a_vehicle_inside_a_margin_may_leave_it_but_not_fly_on_beside_or_into_the_obstacle():
    """A hill top seen beside a lane put the UAV in its margin; its held route was judged clear and flown."""
    p = planner()
    log_odds = np.full((60, 60), FREE_L, dtype=np.float32)
    log_odds[29:34, 30:35] = OCC_L  # the hill top, just north of the vehicle
    beside = (31.5, 28.5)  # in the cell row touching it
    assert not p.route_ahead_clear(log_odds, beside, ((45.5, 28.5),)), "along the hill's edge"
    assert not p.route_ahead_clear(log_odds, beside, ((31.5, 45.5),)), "through the hill"
    assert p.route_ahead_clear(log_odds, beside, ((31.5, 20.5), (45.5, 20.5))), "away from it first"


def test_a_route_from_inside_a_margin_must_leave_it_not_run_along_the_wall_in_it():
    """Judged on the whole released margin, a route ran 3-5 m along a mountain wall for 60 m (valley)."""
    from maps.costs import InflationParams

    p = MappingPlanner(SPEC, own_id=1, params=MappingParams(sensor_range_m=8.0,
                                                            inflation=InflationParams(safety_radius_m=4.0)))
    log_odds = np.full((60, 60), FREE_L, dtype=np.float32)
    log_odds[20, :] = OCC_L  # a long wall; its margin is rows 21-23, row 21 touching it
    in_margin = (10.5, 22.5)  # 2 m from the wall, clear of the touching row
    assert not p.route_ahead_clear(log_odds, in_margin, ((40.5, 22.5),)), "along the wall, in its margin"
    assert p.route_ahead_clear(log_odds, in_margin, ((10.5, 27.5), (40.5, 27.5))), "out first, then along"

def test_the_scenario_picks_the_strategy_and_coverage_lanes_are_split_by_team_size():
    from companion.mapping_planner import mapping_params
    from companion.scenario import parse_scenario
    from maps.team_mapping import Strategy

    base = {"area": {"origin": {"lat": 28.6, "lon": -81.2}, "bounds_m": {"x_min": 0, "y_min": 0, "x_max": 600,
                                                                           "y_max": 600}},
            "cell_size_m": 5, "flight_altitude_m": 120, "agents": 3}
    frontier = mapping_params(parse_scenario(base))
    assert frontier.strategy is Strategy.FRONTIER and frontier.min_gain_cells == 3.0
    coverage = mapping_params(parse_scenario({**base, "planner": {"strategy": "coverage"}}))
    assert coverage.strategy is Strategy.COVERAGE and coverage.team_size == 3
    assert coverage.lane_spacing_factor == 0.95 and coverage.cleanup_min_gain_cells == 30.0


def test_the_planner_gives_up_a_segment_it_keeps_going_back_to(monkeypatch):
    """Valley: a helper flew between the two ends of a lane behind a mountain for 4,700 s."""
    import companion.mapping_planner as planner_module
    from maps.team_mapping import Decision

    asked, fronts = [], []

    def fake_decide(states, probability, spec, own_xy_m, own_id, allocations, params, now_ms, shunned, front):
        asked.append(shunned)
        fronts.append(front)
        target = ((0, 0), (0, 33))[len(asked) % 2]
        claim = Allocation(own_id, (30.5, 30.5), 8.0, now_ms + 60_000, 10.0)
        return Decision(Status.GO, "coverage", (30.5, 30.5), ((30.5, 30.5),), claim, target=target)

    monkeypatch.setattr(planner_module, "decide", fake_decide)
    p = planner()
    for step in range(6):
        p.select(corridor_map(), START_XY, [], now_ms=step * 10_000)
    assert asked[:5] == [frozenset()] * 5 and asked[5] == frozenset({(0, 33)})
    assert fronts[:3] == [None, (0, 33), (0, 0)], "the last lane step is handed back as the sweep's front"


def test_a_starvation_route_is_stopped_when_blocked_or_once_the_own_map_is_done():
    """A reposition flown on unchecked took a UAV into a mountain 75 s after it was planned (valley)."""
    from types import SimpleNamespace

    from companion.runtime import Companion

    p = planner()
    route = ((40.5, 30.5),)
    free = np.full((60, 60), FREE_L, dtype=np.float32)
    walled = free.copy()
    walled[20:40, 30] = OCC_L  # across the route
    companion = SimpleNamespace(agent=SimpleNamespace(active=("AwaitFrontier",)), planner=p,
                                executor=SimpleNamespace(state=SimpleNamespace(route_xy_m=route),
                                                         stopped_short=False))

    def stop_reason(log_odds):
        return Companion._reposition_to_stop(companion, SimpleNamespace(log_odds=log_odds, own_xy_m=START_XY))

    assert stop_reason(free) is None
    assert stop_reason(walled) == "blocked"
    companion.executor.stopped_short = True
    assert stop_reason(free) == "blocked", "the guard held the vehicle on it"
    companion.executor.stopped_short = False
    p.decide(free, START_XY, [], now_ms=0)  # the whole map is known: no frontier left
    assert p.own_done and stop_reason(free) == "done"
    companion.agent.active = ("Explore", "Transit")
    assert stop_reason(walled) is None, "Transit's own checks judge its route"


def test_the_clearance_is_the_distance_to_the_nearest_known_wall_within_reach():
    p = planner()
    log_odds = np.full((60, 60), FREE_L, dtype=np.float32)
    assert p.clearance_m(log_odds, START_XY) == float("inf")
    log_odds[30, 26] = OCC_L  # its centre is 6 m east of the vehicle
    log_odds[30, 10] = OCC_L
    assert p.clearance_m(log_odds, START_XY) == pytest.approx(6.0)
    assert p.clearance_m(log_odds, START_XY, reach_m=5.0) == float("inf")


def test_with_a_heading_only_the_walls_ahead_count():
    p = planner()
    log_odds = np.full((60, 60), FREE_L, dtype=np.float32)
    log_odds[30, 26] = OCC_L  # 6 m east
    log_odds[20, 20] = OCC_L  # 10 m north (world y grows southward)
    east, north, west = (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0)
    assert p.clearance_m(log_odds, START_XY, heading_xy=east) == pytest.approx(6.0)
    assert p.clearance_m(log_odds, START_XY, heading_xy=north) == pytest.approx(10.0)
    assert p.clearance_m(log_odds, START_XY, heading_xy=west) == float("inf")


def test_the_log_says_where_a_decision_goes_how_far_and_what_it_should_see():
    decision = planner().select(corridor_map(), START_XY, [], now_ms=0)
    assert decision.status is Status.GO and decision.frontier is not None
    text = where_it_goes(decision, START_XY)
    route = [START_XY, *decision.waypoints_xy_m]
    length_m = sum(float(np.hypot(b[0] - a[0], b[1] - a[1])) for a, b in itertools.pairwise(route))
    assert f"goal ({decision.goal_xy_m[0]:.0f}, {decision.goal_xy_m[1]:.0f}) m" in text
    assert f"{length_m:.0f} m away" in text and length_m > 20
    assert f"gain {decision.frontier.gain_cells:.0f} cells" in text
    assert where_it_goes(replace(decision, status=Status.DONE, goal_xy_m=None), START_XY) == ""
