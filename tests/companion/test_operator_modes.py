"""Which autopilot modes hand the vehicle to the operator: the rule on its own, with stand-ins for
the link and the agent (the end-to-end path is in test_companion_mission.py)."""

import asyncio
from types import SimpleNamespace

import pytest

from companion.cxbr.agent import AgentState
from companion.operator import OperatorControl


class StandInAgent:
    def __init__(self, active):
        self.active = active
        self.state = AgentState.RUNNING

    def suspend(self):
        self.state = AgentState.SUSPENDED


def control(mode: str, active: tuple[str, ...]) -> OperatorControl:
    link = SimpleNamespace(status=SimpleNamespace(flight_mode=mode, in_air=True))
    team = SimpleNamespace(take_messages=list)
    return OperatorControl(0, link, team, StandInAgent(active), planner=None)


@pytest.mark.parametrize(("mode", "active", "yields"), [
    ("RETURN_TO_LAUNCH", ("Explore", "Transit"), True),   # a ground station's RTL, or a failsafe
    ("RETURN_TO_LAUNCH", ("ReturnToBase",), False),        # the mission's own fallback home
    ("RETURN_TO_LAUNCH", ("LowBattery",), False),
    ("LAND", ("AwaitFrontier",), True),
    ("LAND", ("Land",), False),
    ("MISSION", ("Explore", "Transit"), False),
    ("HOLD", ("AwaitFrontier",), False),                   # the mission holds there itself
])
def test_only_modes_the_mission_did_not_command_suspend_it(mode, active, yields):
    operator = control(mode, active)
    asyncio.run(operator.tend(0))
    assert operator.in_control is yields
    assert (operator.agent.state is AgentState.SUSPENDED) is yields
