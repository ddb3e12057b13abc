"""The mapping mission file: its contexts switch as expected on facts alone (no vehicle, no team)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.cxbr.agent import Agent, AgentState
from companion.cxbr.mission import Outcome
from companion.cxbr.trace import EventKind
from companion.missions import mapping
from companion.missions.mapping import (
    Arm,
    FlyToGoal,
    HoldPosition,
    Land,
    ReleaseFrontier,
    ReturnToBase,
    ScanArea,
    SelectFrontier,
    Takeoff,
)

SPEC = mapping.load_mapping_mission()
CRUISE = {"armed": True, "in_air": True, "altitude_m": 120.0}


class Flight:
    """One agent on the mapping mission, fed facts tick by tick at 1 s."""

    def __init__(self) -> None:
        self.now_s = 0.0
        self.agent = Agent("uav1", SPEC.build(), lambda: self.now_s)
        self.agent.setup()
        self.agent.start()
        assert self.tick() == () and self.active == ("Preflight",)
        self.launch = self.tick(team_ready=True)

    def tick(self, **facts):
        self.agent.update_facts(facts)
        self.now_s += 1.0
        return self.agent.tick()

    @property
    def active(self):
        return self.agent.active

    def explore(self):
        self.tick(**CRUISE)
        assert self.active == ("Explore", "SelectFrontier")


def test_launch_arms_and_takes_off_to_cruise_altitude():
    flight = Flight()
    assert flight.active == ("Launch",)
    assert flight.launch == (Arm(), Takeoff(alt_m=120.0))
    assert flight.tick(armed=True, in_air=True, altitude_m=60.0) == ()  # still climbing
    assert flight.active == ("Launch",)


def test_the_take_off_waits_on_the_ground_for_the_team():
    """companion/team_start.py: the team takes off together, not as its companions come up."""
    agent = Agent("uav1", SPEC.build(), lambda: 0.0)
    agent.setup()
    agent.start()
    assert agent.tick() == ()
    assert agent.active == ("Preflight",)
    agent.update_facts({"team_ready": True})
    assert agent.tick() == (Arm(), Takeoff(alt_m=120.0))
    assert agent.active == ("Launch",)


def test_a_companion_started_in_the_air_does_not_wait_for_the_team():
    agent = Agent("uav1", SPEC.build(), lambda: 0.0)
    agent.setup()
    agent.start()
    agent.update_facts({"armed": True, "in_air": True, "altitude_m": 40.0})
    agent.tick()
    assert agent.tick() == (Arm(), Takeoff(alt_m=120.0))
    assert agent.active == ("Launch",)


def test_a_teammate_climbing_beside_the_column_holds_the_launch():
    """companion/launch_spacing.py: leave the take-off column only with the teammates near at their layers."""
    flight = Flight()
    flight.tick(launch_clear=False, **CRUISE)
    assert flight.active == ("Launch",)
    flight.tick(frontier_available=False)
    assert flight.active == ("Launch",), "nor to wait elsewhere"
    flight.tick(launch_clear=True, frontier_available=True)
    assert flight.active == ("Explore", "SelectFrontier")


def test_explore_cycles_select_transit_scan():
    flight = Flight()
    assert flight.tick(**CRUISE) == (SelectFrontier(),)
    assert flight.active == ("Explore", "SelectFrontier")
    assert flight.tick(goal_selected=True) == (FlyToGoal(alt_m=120.0, speed_m_s=8.0),)
    assert flight.active == ("Explore", "Transit")
    assert flight.tick(goal_reached=True) == (ScanArea(yaw_rate_deg_s=45.0, duration_s=8.0),)
    assert flight.active == ("Explore", "Scan")
    assert flight.tick(scan_done=True) == (SelectFrontier(),)
    assert flight.active == ("Explore", "SelectFrontier")
    flight.tick(goal_selected=True, goal_reached=False, scan_done=False)
    assert flight.active == ("Explore", "Transit")


def test_a_lost_claim_during_transit_selects_again():
    flight = Flight()
    flight.explore()
    flight.tick(goal_selected=True)
    flight.tick(goal_selected=False)
    assert flight.active == ("Explore", "SelectFrontier")


def test_no_free_frontier_waits_and_a_new_one_resumes_exploring():
    flight = Flight()
    flight.explore()
    assert flight.tick(frontier_available=False) == (ReleaseFrontier(), HoldPosition())
    assert flight.active == ("AwaitFrontier",)
    flight.tick(frontier_available=True)
    assert flight.active == ("Explore", "SelectFrontier")


def test_starved_at_launch_waits_instead_of_exploring():
    flight = Flight()
    flight.tick(frontier_available=False, **CRUISE)
    assert flight.active == ("AwaitFrontier",)


@pytest.mark.parametrize(
    ("facts", "context"),
    [
        ({"battery": 0.19}, "LowBattery"),  # below the floor anywhere
        ({"battery": 0.30, "distance_to_base_m": 2000.0}, "LowBattery"),  # the CLIPS reserve rule
        ({"link_ok": False}, "LostLink"),
        ({"team_done": True}, "ReturnToBase"),
    ],
)
def test_emergencies_and_the_end_of_the_map_preempt_exploring(facts, context):
    flight = Flight()
    flight.explore()
    flight.tick(**facts)
    assert flight.active == (context,)


def test_battery_reserve_grows_with_distance_from_base():
    flight = Flight()
    flight.explore()
    flight.tick(battery=0.30, distance_to_base_m=1000.0)  # reserve 0.25: fine
    assert flight.active[0] == "Explore"
    flight.tick(distance_to_base_m=1600.0)  # reserve 0.31: go home
    assert flight.active == ("LowBattery",)


def test_low_battery_outranks_a_lost_link():
    flight = Flight()
    flight.explore()
    flight.tick(battery=0.1, link_ok=False)
    assert flight.active == ("LowBattery",)


def test_link_back_resumes_and_a_long_outage_goes_home():
    flight = Flight()
    flight.explore()
    flight.tick(link_ok=False, link_lost_s=1.0)
    flight.tick(link_ok=True, link_lost_s=0.0)
    assert flight.active == ("Explore", "SelectFrontier")
    flight.tick(link_ok=False, link_lost_s=1.0)
    flight.tick(link_lost_s=29.0)
    assert flight.active == ("LostLink",)
    assert flight.tick(link_lost_s=30.0) == (ReturnToBase(alt_m=120.0, speed_m_s=8.0),)
    assert flight.active == ("ReturnToBase",)


def test_home_land_done_is_the_objective_when_the_team_is_done():
    flight = Flight()
    flight.explore()
    flight.tick(team_done=True, distance_to_base_m=800.0)
    assert flight.tick(distance_to_base_m=4.0) == ()  # 4 m out it may be over a teammate's home (5 m apart)
    assert flight.tick(distance_to_base_m=1.5, land_clear=False) == ()  # a teammate flies through below
    assert flight.active == ("ReturnToBase",)
    assert flight.tick(land_clear=True) == (Land(),)
    flight.tick(in_air=False, armed=False)
    assert flight.active == ("Done",)
    flight.tick()
    assert flight.agent.state is AgentState.DONE and flight.agent.outcome is Outcome.DONE


def test_landing_before_the_map_is_done_fails_the_mission():
    flight = Flight()
    flight.explore()
    flight.tick(battery=0.1, distance_to_base_m=300.0)
    flight.tick(distance_to_base_m=2.0)
    flight.tick(in_air=False, armed=False)
    flight.tick()
    assert flight.agent.outcome is Outcome.FAILED


def test_losing_the_vehicle_fails_at_once():
    flight = Flight()
    flight.explore()
    flight.tick(vehicle_lost=True)
    assert flight.agent.state is AgentState.FAILED


def test_every_declared_command_is_emitted_along_one_mission():
    flight = Flight()
    emitted = {type(c) for c in flight.launch}
    for facts in [
        CRUISE,
        {"goal_selected": True},
        {"goal_reached": True},
        {"frontier_available": False},
        {"team_done": True},
        {"distance_to_base_m": 0.0},
    ]:
        emitted.update(type(c) for c in flight.tick(**facts))
    assert emitted == set(mapping.COMMANDS)


FACT_CHANGES = st.fixed_dictionaries(
    {},
    optional={
        "armed": st.booleans(),
        "in_air": st.booleans(),
        "altitude_m": st.sampled_from([0.0, 60.0, 118.0, 120.0]),
        "battery": st.sampled_from([1.0, 0.5, 0.3, 0.1]),
        "distance_to_base_m": st.sampled_from([0.0, 3.0, 800.0, 2000.0]),
        "link_ok": st.booleans(),
        "link_lost_s": st.sampled_from([0.0, 10.0, 40.0]),
        "team_done": st.booleans(),
        "frontier_available": st.booleans(),
        "goal_selected": st.booleans(),
        "goal_reached": st.booleans(),
        "scan_done": st.booleans(),
    },
)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(FACT_CHANGES, min_size=1, max_size=25))
def test_whatever_the_facts_every_switch_follows_the_transition_tables(changes):
    flight = Flight()
    for facts in changes:
        flight.tick(**facts)
    mission = flight.agent.mission
    levels = {0: mission.contexts, 1: mission.contexts.contexts["Explore"].sub_contexts}
    for event in flight.agent.trace.events():
        if event.kind is EventKind.SWITCH and event.detail["from"]:
            table = levels[event.detail["level"]].transitions
            assert event.detail["to"] in table[event.detail["from"]]
