"""The companion's planner: when to run the team decision (thesis 4.3) and what it leaves standing.

``maps.team_mapping.decide`` is one pure pass of the team algorithm and costs tens of
milliseconds, so this module decides *when* to call it, and keeps its result between calls:

* on request (the SelectFrontier context, or the starvation wait every ``await_period_ms``);
* while a goal is held, each agent tick runs cheap checks and re-decides only when one fails —
  the remaining route is *blocked* (``maps.paths.polyline_clear`` on the merged map; checked
  first, because only this re-plan replaces the route of a goal kept), the goal was *taken* (a
  teammate's claim overlaps it and beats ours), the goal was *seen* (no unknown cell is left
  around it — an unknown lane end is still worth the flight; only once the plan is
  ``seen_hold_ms`` old, because the nearest frontier lies at the sensor's edge and is seen
  almost at once: re-deciding then, every tick, tripled the decisions for the same heading), or
  the plan is older than ``replan_period_ms``
  (a better frontier may have appeared), or a teammate has just said *done* (its map met the
  coverage goal, and ours is much the same: at the end of a 6-agent valley run the last UAVs said
  done 2–21 s after the first, most of them at their next stale re-plan). The rejected
  alternative, deciding every agent tick, costs 5–10 % of a core per agent at speed-up 10 for
  nothing.

Starvation (4.3.1): when every useful frontier is claimed by teammates, the planner reports
STARVED and offers a *reposition* route toward the best frontier as if nobody claimed it, without
claiming it. A starved agent that waits there is close to the area where teammates' sweeps split
frontiers into new unclaimed pieces, so it maps sooner than one holding where it starved (which
may be far from any work) or one returning (which takes it out of the team). Announcing the route
as a claim is rejected: it would take the area from the teammate that holds it.

Teammates' claims arrive with the path cost they announced, so a conflict between overlapping
claims is resolved the same way on every agent (lower cost, then lower id: ``maps.allocation``).

Pure: arrays and dataclasses in, dataclasses out; no I/O, no clock of its own (``now_ms`` is the
autopilot's, handed in).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np

from companion.scenario import Scenario
from maps.allocation import Allocation
from maps.costs import InflationParams, ThesisCostParams, escape_reach_cells, release_start
from maps.grid import CellState, GridSpec, classify
from maps.paths import (
    OutsideGridError,
    blocked_cells,
    cell_centres_xy_m,
    cell_of_xy,
    polyline_clear,
    simplify_path,
)
from maps.search import NoPathError, cost_to_all
from maps.target_memory import TargetMemory
from maps.team_mapping import (
    Decision,
    MappingParams,
    Status,
    cost_map,
    decide,
    explore_params,
)

Route = tuple[tuple[float, float], ...]
"""Waypoints in the world frame [m]."""

TRACKING_TOLERANCE_CELLS = 1.5
"""How far off its route [cells] a vehicle is still taken to be on it (``MappingPlanner.route_ahead``)."""

SHARP_TURN_REACH_M = 30.0
"""How far from the vehicle a route's first waypoint may be left out for a sharp turn
(``MappingPlanner.route_ahead``): what a vehicle at cruise flies while a re-plan is decided and
uploaded (about 1 s at 10 m/s) and brakes (17 m from 10 m/s at the SITL's MPC_ACC_HOR of 3 m/s²)."""

SHARP_TURN_COS = 0.5
"""A turn sharper than 60° (the cosine of the angle under this) is one a vehicle at cruise brakes for."""


class ReplanReason(Enum):
    """Why a held goal is given up and the decision run again."""

    SEEN = "seen"
    BLOCKED = "blocked"
    TAKEN = "taken"
    STALE = "stale"
    TEAMMATE_DONE = "teammate done"


@dataclass(frozen=True)
class Plan:
    """A goal being flown to: the decision that chose it, its id and when it was made (sim ms)."""

    plan_id: int
    decision: Decision
    made_ms: int
    start_xy_m: tuple[float, float] | None = None  # where the vehicle was when the route was planned

    @property
    def goal_xy_m(self) -> tuple[float, float]:
        return self.decision.goal_xy_m

    @property
    def route_xy_m(self) -> Route:
        """The route with its start (when known): what ``route_ahead`` judges."""
        start = () if self.start_xy_m is None else (self.start_xy_m,)
        return (*start, *self.waypoints_xy_m)

    @property
    def waypoints_xy_m(self) -> tuple[tuple[float, float], ...]:
        return self.decision.waypoints_xy_m

    @property
    def allocation(self) -> Allocation:
        return self.decision.allocation


def mapping_params(scenario: Scenario) -> MappingParams:
    """The decision's parameters from the scenario's planner options."""
    options = scenario.planner
    # the strategy's tuned settings (lane spacing, clean-up gain: what `bench maps --explore`
    # measured), then the scenario's own options over them; the lanes are split by team size
    tuned = explore_params(options.strategy, scenario.sensor_range_m, team_size=len(scenario.agents))
    return replace(
        tuned,
        selection=options.selection,
        allocation=options.allocation,
        inflation=InflationParams(safety_radius_m=options.safety_radius_m),
        thesis_costs=ThesisCostParams(sensitivity=options.sensitivity, convolve=options.convolve),
        sensor_range_m=scenario.sensor_range_m,
        utility_lambda_m2_per_m=options.utility_lambda,
        estimation_factor=options.vicinity_factor,
        lease_ms=round(options.lease_s * 1000),
        min_gain_cells=options.min_gain_cells,
        coverage_goal=options.coverage_goal,
    )


class MappingPlanner:
    """Holds one agent's plan and runs ``decide`` when it is needed (see the module docstring)."""

    def __init__(self, spec: GridSpec, own_id: int, params: MappingParams,
                 replan_period_ms: int = 5_000, await_period_ms: int = 2_000,
                 seen_hold_ms: int = 2_000) -> None:
        self.spec = spec
        self.own_id = own_id
        self.params = params
        self.replan_period_ms = replan_period_ms
        self.seen_hold_ms = seen_hold_ms
        self.await_period_ms = await_period_ms
        self.plan: Plan | None = None
        self.last: Decision | None = None
        self.last_ms: int | None = None
        self.reposition: Decision | None = None
        self.reposition_id = 0
        self.decisions = 0
        self.targets = TargetMemory()
        self._next_plan_id = 1
        self._blocked_plan_id: int | None = None

    # --- facts the contexts read -----------------------------------------------------------

    @property
    def frontier_available(self) -> bool:
        """False once the latest decision said STARVED or DONE (True before the first)."""
        return self.last is None or self.last.status is Status.GO

    @property
    def own_done(self) -> bool:
        """The latest decision found no reachable frontier with a useful gain: our map is complete."""
        return self.last is not None and self.last.status is Status.DONE

    @property
    def starved(self) -> bool:
        return self.last is not None and self.last.status is Status.STARVED

    # --- deciding --------------------------------------------------------------------------

    def select(self, log_odds: np.ndarray, own_xy_m: tuple[float, float], claims: list[Allocation],
               now_ms: int, fresh_ms: int = 0, keep_route: bool = False) -> Decision:
        """Choose (and hold) a frontier; a GO decision younger than ``fresh_ms`` is reused.

        With ``keep_route``, a decision for the goal already held keeps the plan's id and route, so
        that nothing is uploaded again; only the claim (and its lease) is renewed.
        """
        if (fresh_ms and self.last is not None and self.last.status is Status.GO and self.last_ms is not None
                and now_ms - self.last_ms <= fresh_ms and self.plan is None):
            decision = self.last
        else:
            decision = self.decide(log_odds, own_xy_m, claims, now_ms)
        held = self.plan
        same_goal = held is not None and decision.goal_xy_m == held.goal_xy_m
        if decision.status is Status.GO and keep_route and same_goal:
            kept = replace(decision, waypoints_xy_m=held.waypoints_xy_m)
            self.plan = Plan(held.plan_id, kept, now_ms, held.start_xy_m)
        elif decision.status is Status.GO:
            self.plan = Plan(self._next_plan_id, decision, now_ms, self.clamp(own_xy_m))
            self._next_plan_id += 1
        else:
            self.plan = None
        return decision

    def decide(self, log_odds: np.ndarray, own_xy_m: tuple[float, float], claims: list[Allocation],
               now_ms: int) -> Decision:
        """One pass of ``team_mapping.decide`` on the merged map, with our standing claim passed back.

        Lane segments this agent kept going back and forth between are skipped for a while
        (``maps.target_memory``).
        """
        states = classify(log_odds)
        allocations = self._allocations(claims)
        own_xy_m = self.clamp(own_xy_m)
        shunned = self.targets.shunned(now_ms)
        front = self.targets.front
        decision = decide(states, None, self.spec, own_xy_m, self.own_id, allocations, self.params, now_ms,
                          shunned, front)
        self.decisions += 1
        self.last, self.last_ms = decision, now_ms
        if decision.status is Status.GO:
            self.targets.chose(decision.target, now_ms)
        if decision.status is Status.STARVED:
            unclaimed = decide(states, None, self.spec, own_xy_m, self.own_id, [], self.params, now_ms,
                               shunned, front)
            self.decisions += 1
            if unclaimed.status is Status.GO and unclaimed.waypoints_xy_m:
                self.reposition = unclaimed
                self.reposition_id += 1
        return decision

    def due_in_wait(self, now_ms: int) -> bool:
        """While starved or done, is it time to look again?"""
        return self.last_ms is None or now_ms - self.last_ms >= self.await_period_ms

    def replan_reason(self, log_odds: np.ndarray, own_xy_m: tuple[float, float], claims: list[Allocation],
                      now_ms: int, teammate_done: bool = False) -> ReplanReason | None:
        """Why the held plan should be decided again now, or None to keep flying it.

        ``teammate_done``: a teammate said done since the last check (see the module docstring).
        """
        plan = self.plan
        if plan is None:
            return None
        # blocked first: a re-plan for any other reason keeps a held goal's route, so a taken
        # goal whose route had just become blocked flew on into the obstacle (valley, 6 agents)
        if plan.plan_id == self._blocked_plan_id or not self.route_ahead_clear(log_odds, own_xy_m,
                                                                                plan.route_xy_m):
            return ReplanReason.BLOCKED
        if self._taken(plan, claims, now_ms):
            return ReplanReason.TAKEN
        if teammate_done:
            return ReplanReason.TEAMMATE_DONE
        age_ms = now_ms - plan.made_ms
        goal_rc = cell_of_xy(plan.goal_xy_m, self.spec)
        if age_ms >= self.seen_hold_ms and _seen_around(log_odds, goal_rc):
            return ReplanReason.SEEN
        if age_ms >= self.replan_period_ms:
            return ReplanReason.STALE
        return None

    def route_ahead_clear(self, log_odds: np.ndarray, own_xy_m: tuple[float, float],
                          route_xy_m: Route, within_m: float = math.inf) -> bool:
        """The part of a route still ahead of the vehicle is clear (``route_ahead``)."""
        return self.route_ahead(log_odds, own_xy_m, route_xy_m, within_m) is not None

    def route_ahead(self, log_odds: np.ndarray, own_xy_m: tuple[float, float],
                    route_xy_m: Route, within_m: float = math.inf, lead_m: float = 0.0,
                    heading_xy: tuple[float, float] | None = None) -> Route | None:
        """The waypoints of ``route_xy_m`` still ahead of the vehicle, or None if that part is blocked.

        ``within_m``: judge only the first metres of it along the route (the vehicle's stopping
        distance: ``Executor.stop_short_of_a_blocked_route``, ``Executor._fly_to_goal``); a small
        window, cheap five times a sim second.

        ``lead_m``: what the vehicle flies before the route is flown (a mission upload,
        ``companion.mission_uploads``); waypoints within it are left out where the route runs
        straight on along the vehicle's ``heading_xy``, so the new mission does not start behind
        the vehicle. Only there: the vehicle flies through them anyway, and the leg to the first one
        kept is the route itself, judged as before; at a bend or off the route nothing is left out.
        With ``heading_xy``, a first waypoint close by that the vehicle would turn sharply for (a step
        away from a wall, planned where the vehicle was) is left out too (``_smoothed_start``).

        The vehicle is placed on the route: at the route's point nearest it. Within
        ``TRACKING_TOLERANCE_CELLS`` of the route, the part from that point on is judged, since
        holding the vehicle on a leg is its autopilot's job; farther off (a decision that took sim
        time, a detour), the leg from the vehicle back to the route's next waypoint is judged too.
        Judged from the vehicle itself, lanes planned along a margin's edge read as blocked
        whenever the vehicle drifted into the margin by a cell: a third of the decisions of a
        4-agent valley run were such re-plans, most of them for the same goal.
        """
        if not route_xy_m:
            return None
        here = self.clamp(own_xy_m)
        first_ahead, nearest = _nearest_on_polyline(route_xy_m, here)
        ahead = tuple(route_xy_m[first_ahead:]) or tuple(route_xy_m[-1:])
        on_route = math.dist(nearest, here) <= TRACKING_TOLERANCE_CELLS * self.spec.resolution_m
        start = nearest if on_route else here
        if not self._route_clear(log_odds, _polyline_head([start, *ahead], within_m)):
            return None
        if on_route and lead_m > 0 and heading_xy is not None:
            ahead = _beyond_lead(nearest, ahead, lead_m, heading_xy)
        if heading_xy is not None:
            ahead = self._smoothed_start(log_odds, here, ahead, heading_xy)
        return ahead

    def _smoothed_start(self, log_odds: np.ndarray, here: tuple[float, float], ahead: Route,
                        heading_xy: tuple[float, float]) -> Route:
        """``ahead`` without the leading waypoints within ``SHARP_TURN_REACH_M`` that the moving vehicle would
        turn sharply for (more than ``SHARP_TURN_COS``'s 60° off ``heading_xy``, and more than for the
        next one), as long as the leg from the vehicle to the next one is clear.

        A route planned beside a wall starts with a step away from it (the cost falls off with the
        distance from the wall), a few metres from where the vehicle was; by the time the mission is
        up, the vehicle has flown on, and the autopilot braked, turned across or back 10–20 m for the
        step and turned again: 5–8 s each time, at the same places in every run (valley, 6 agents,
        lane 7 at (852, 1,261) m, the twenty-eighth stop's tracks). The step is a matter of cost, not
        of safety: the leg that skips it is judged on the same forbidden cells as the route. A lane's
        corner lies ahead of the vehicle as it comes to it, so it is kept.
        """
        while len(ahead) > 1:
            first, after = ahead[0], ahead[1]
            towards_first = _cos(heading_xy, (first[0] - here[0], first[1] - here[1]))
            if towards_first >= SHARP_TURN_COS or math.dist(first, here) > SHARP_TURN_REACH_M:
                break
            if _cos(heading_xy, (after[0] - here[0], after[1] - here[1])) <= towards_first:
                break
            if not self._route_clear(log_odds, [here, after]):
                break
            ahead = ahead[1:]
        return ahead

    def mark_blocked(self) -> None:
        """The held plan's route cannot be flown from where the vehicle is: the next check re-plans it."""
        if self.plan is not None:
            self._blocked_plan_id = self.plan.plan_id

    def _route_clear(self, log_odds: np.ndarray, route: list[tuple[float, float]]) -> bool:
        """The route crosses no forbidden cell, judged on a window around it only.

        The cost map of the whole grid costs 44 ms on a 500 × 500 grid, every agent tick; the
        forbidden margin is local (the safety radius), so the route's bounding box widened by that
        radius gives the same answer for a few hundred cells. A vehicle standing in a margin may
        leave it: the route is judged with that margin released (``costs.release_start``, as the
        decision plans it), so occupied cells and every other margin still block it. Judging such a
        route clear outright flew a UAV on along its lane into a hill top seen beside it (valley).
        """
        spec, res = self.spec, self.spec.resolution_m
        margin_cells = math.ceil(self.params.inflation.safety_radius_m / res) + 2
        try:
            cells = [cell_of_xy(point, spec) for point in route]
        except OutsideGridError:
            return False
        rows, cols = [c[0] for c in cells], [c[1] for c in cells]
        r0, r1 = max(min(rows) - margin_cells, 0), min(max(rows) + margin_cells + 1, spec.rows)
        c0, c1 = max(min(cols) - margin_cells, 0), min(max(cols) + margin_cells + 1, spec.cols)
        origin_xy_m = (spec.origin_xy_m[0] + c0 * res, spec.origin_xy_m[1] + r0 * res)
        window = GridSpec(r1 - r0, c1 - c0, res, origin_xy_m)
        states = classify(log_odds[r0:r1, c0:c1])
        cost = cost_map(states, None, window, self.params)
        start_rc = cell_of_xy(route[0], window)
        if states[start_rc] != CellState.OCCUPIED:
            cost = release_start(cost, states, start_rc, self.params.escape_cost, self._escape_reach_cells)
        return polyline_clear(blocked_cells(cost, states), window, route)

    def clearance_m(self, log_odds: np.ndarray, xy_m: tuple[float, float], reach_m: float = 40.0,
                    heading_xy: tuple[float, float] | None = None, half_angle_deg: float = 60.0) -> float:
        """Distance [m] from ``xy_m`` to the nearest known occupied cell's centre; inf beyond ``reach_m``.

        With ``heading_xy`` (a world-frame direction, e.g. the velocity), only cells within
        ``half_angle_deg`` of it count: the wall the vehicle is flying at, not the one it passes.
        How close a wall is decides whether the vehicle can still turn away (10 m of braking at
        10 m/s): the flight log and the speed governor read it.
        """
        spec, res = self.spec, self.spec.resolution_m
        row, col = cell_of_xy(self.clamp(xy_m), spec)
        reach = math.ceil(reach_m / res)
        r0, c0 = max(row - reach, 0), max(col - reach, 0)
        window = classify(log_odds[r0:row + reach + 1, c0:col + reach + 1])
        rows, cols = np.nonzero(window == CellState.OCCUPIED)
        x0, y0 = spec.origin_xy_m
        dx = x0 + (cols + c0 + 0.5) * res - xy_m[0]
        dy = y0 + (rows + r0 + 0.5) * res - xy_m[1]
        distance = np.sqrt(dx * dx + dy * dy)
        if heading_xy is not None and math.hypot(*heading_xy) > 0:
            hx, hy = np.asarray(heading_xy, dtype=np.float64) / math.hypot(*heading_xy)
            distance = distance[dx * hx + dy * hy >= distance * math.cos(math.radians(half_angle_deg))]
        if distance.size == 0:
            return math.inf
        nearest_m = float(distance.min())
        return nearest_m if nearest_m <= reach_m else math.inf

    def renumber(self) -> None:
        """Give the held plan a new id, so that Transit flies it again (after an operator's pause)."""
        if self.plan is not None:
            self.plan = replace(self.plan, plan_id=self._next_plan_id)
            self._next_plan_id += 1

    def release(self) -> None:
        """Give up the held plan (the claim is withdrawn by the caller)."""
        self.plan = None

    def route_to(self, log_odds: np.ndarray, own_xy_m: tuple[float, float],
                 goal_xy_m: tuple[float, float]) -> tuple[tuple[float, float], ...]:
        """A safe route to ``goal_xy_m`` on the merged map (waypoints after the start, ending at the goal).

        Raises ``NoPathError`` when the goal cannot be reached on what is known.
        """
        states = classify(log_odds)
        start_rc = cell_of_xy(self.clamp(own_xy_m), self.spec)
        goal_rc = cell_of_xy(goal_xy_m, self.spec)
        cost = release_start(cost_map(states, None, self.spec, self.params), states, start_rc,
                             self.params.escape_cost, self._escape_reach_cells)
        cost[goal_rc] = cost[goal_rc] if np.isfinite(cost[goal_rc]) else self.params.escape_cost
        field = cost_to_all(cost, self.spec, start_rc)
        path_rc = field.path_to(goal_rc)
        simple = simplify_path(path_rc, cost, states, self.spec, self.params.path_tolerance)
        inner = cell_centres_xy_m(simple[1:-1], self.spec) if len(simple) > 2 else np.zeros((0, 2))
        return (*((float(x), float(y)) for x, y in inner), (float(goal_xy_m[0]), float(goal_xy_m[1])))

    def clamp(self, xy_m: tuple[float, float]) -> tuple[float, float]:
        """``xy_m`` moved onto the grid's nearest cell centre when it lies outside the grid.

        A vehicle at the area's edge may overshoot it by its acceptance radius; it plans from the
        nearest cell inside (the decision refuses a start off the grid).
        """
        spec, half = self.spec, self.spec.resolution_m / 2
        x0, y0 = spec.origin_xy_m
        x_max, y_max = x0 + spec.cols * spec.resolution_m, y0 + spec.rows * spec.resolution_m
        x_m, y_m = xy_m
        if x0 <= x_m < x_max and y0 <= y_m < y_max:
            return xy_m
        return min(max(x_m, x0 + half), x_max - half), min(max(y_m, y0 + half), y_max - half)

    # --- helpers ---------------------------------------------------------------------------

    @property
    def _escape_reach_cells(self) -> float:
        return escape_reach_cells(self.params.inflation, self.spec.resolution_m)

    def _allocations(self, claims: list[Allocation]) -> list[Allocation]:
        allocations = [claim for claim in claims if claim.agent_id != self.own_id]
        if self.plan is not None:
            allocations.append(self.plan.allocation)
        return allocations

    def _taken(self, plan: Plan, claims: list[Allocation], now_ms: int) -> bool:
        own = plan.allocation
        return any(claim.agent_id != self.own_id and claim.active(now_ms) and own.overlaps(claim)
                   and not own.beats(claim) for claim in claims)


def _nearest_on_polyline(points: Route, xy_m: tuple[float, float]) -> tuple[int, tuple[float, float]]:
    """The polyline's point nearest ``xy_m`` and the index of the first vertex not yet passed there
    (the nearest point's own, when it is a vertex)."""
    if len(points) == 1:
        return 0, points[0]
    best = (math.inf, 0, points[0])
    for i, (a, b) in enumerate(itertools.pairwise(points)):
        dx, dy = b[0] - a[0], b[1] - a[1]
        length2 = dx * dx + dy * dy
        along = ((xy_m[0] - a[0]) * dx + (xy_m[1] - a[1]) * dy) / length2 if length2 else 0.0
        t = min(max(along, 0.0), 1.0)
        point = (a[0] + t * dx, a[1] + t * dy)
        distance = math.dist(point, xy_m)
        if distance < best[0]:
            best = (distance, i if t == 0.0 else i + 1, point)
    return best[1], best[2]


STRAIGHT_COS = math.cos(math.radians(10.0))
"""A route runs straight on where it turns by less than this (10°): lane runs are straight lines."""


def _beyond_lead(start: tuple[float, float], ahead: Route, lead_m: float,
                 heading_xy: tuple[float, float]) -> Route:
    """``ahead`` without its leading waypoints within ``lead_m`` of ``start`` along it, as far as it
    runs straight on from ``start`` along ``heading_xy``; the last waypoint is always kept."""
    direction = heading_xy
    travelled_m, previous, first_kept = 0.0, start, 0
    for index, point in enumerate(ahead[:-1]):
        step = (point[0] - previous[0], point[1] - previous[1])
        step_m = math.hypot(*step)
        travelled_m += step_m
        if travelled_m >= lead_m or (step_m and _cos(direction, step) < STRAIGHT_COS):
            break
        nxt = ahead[index + 1]
        if _cos(step if step_m else direction, (nxt[0] - point[0], nxt[1] - point[1])) < STRAIGHT_COS:
            break
        first_kept, previous = index + 1, point
        if step_m:
            direction = step
    return ahead[first_kept:]


def _cos(a: tuple[float, float], b: tuple[float, float]) -> float:
    norm = math.hypot(*a) * math.hypot(*b)
    return (a[0] * b[0] + a[1] * b[1]) / norm if norm else 1.0


def _polyline_head(points: list[tuple[float, float]], length_m: float) -> list[tuple[float, float]]:
    """The first ``length_m`` of a polyline (all of it when it is shorter)."""
    head, left_m = points[:1], length_m
    for a, b in itertools.pairwise(points):
        step_m = math.dist(a, b)
        if step_m >= left_m:
            t = left_m / step_m if step_m else 0.0
            head.append((a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])))
            return head
        head.append(b)
        left_m -= step_m
    return head


def _seen_around(log_odds: np.ndarray, cell_rc: tuple[int, int]) -> bool:
    """No UNKNOWN cell is left in the 3 × 3 around the goal: a frontier goal was looked at.

    An unknown goal (a coverage lane's run end, not seen yet) is still worth flying to.
    """
    row, col = cell_rc
    around = classify(log_odds[max(row - 1, 0):row + 2, max(col - 1, 0):col + 2])
    return not bool((around == CellState.UNKNOWN).any())


__all__ = ["MappingPlanner", "NoPathError", "Plan", "ReplanReason", "Status", "mapping_params"]
