"""The mapping mission bound for a live vehicle: ``missions/mapping.yaml`` as is, two behaviours refined.

The mission file keeps the situation logic (contexts, transitions, sentinels, thresholds) and
``missions/mapping.py`` the commands each context issues on entry. A live flight needs two
behaviours to act again *while* they stay active, so this module registers refined versions
under the same behaviour names:

* ``transit`` re-issues ``FlyToGoal`` whenever the planner replaced the plan (fact ``plan_id``),
  so a re-plan (goal seen, route blocked, goal taken, plan stale, a teammate done) is flown
  without leaving and re-entering the context — which would cost two agent ticks and a needless
  claim release;
* ``hold`` issues ``Reposition`` whenever the planner offers a new starvation route (fact
  ``reposition_id``): the AwaitFrontier policy of ``mapping_planner``.

Both facts are extra inputs the companion feeds beside the file's declared ones. The file's
parameters that depend on the scenario and the vehicle (cruise altitude above home, speed) are
spliced into the file's text at load, value by value at their YAML positions, so that errors
still name the file's lines; the rejected alternative, a second copy of the mission file, would
drift from the one the CxBR tests check.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from companion.cxbr.commands import Command
from companion.cxbr.context import RUNNING as KEEP_RUNNING
from companion.cxbr.context import ContextSet, Step, View
from companion.cxbr.facts import Value
from companion.cxbr.loader import MissionSpec, Registry, parse_mission
from companion.cxbr.sentinel import Sentinel
from companion.missions.mapping import MISSION_FILE, REGISTRY, FlyToGoal, Holding, HoldPosition, Transiting

PLAN_ID = "plan_id"
REPOSITION_ID = "reposition_id"
EXTRA_FACTS: Mapping[str, Value] = {PLAN_ID: 0, REPOSITION_ID: 0}
"""Inputs beyond the file's ``facts:``: which plan and which starvation route the planner holds."""


@dataclass(frozen=True)
class Reposition(Command):
    """Starved: fly the planner's route toward the best frontier, unclaimed (thesis 4.3.1, our policy)."""

    alt_m: float
    speed_m_s: float


class ReplanningTransit(Transiting):
    """Transit that flies each new plan the planner makes while the context stays active."""

    def __init__(self, name: str, sentinels: Sequence[Sentinel], sub_contexts: ContextSet | None,
                 alt_m: float, speed_m_s: float) -> None:
        super().__init__(name, sentinels, sub_contexts, alt_m, speed_m_s)
        self._flown = 0

    def on_enter(self, view: View) -> Sequence[Command]:
        self._flown = int(view.facts.get(PLAN_ID, 0))
        return super().on_enter(view)

    def step(self, view: View) -> Step:
        plan_id = int(view.facts.get(PLAN_ID, 0))
        if plan_id == self._flown:
            return KEEP_RUNNING
        self._flown = plan_id
        return Step(commands=(FlyToGoal(self.alt_m, self.speed_m_s),))


class RepositioningHold(Holding):
    """Hold, and fly each new starvation route the planner offers while holding."""

    def __init__(self, name: str, sentinels: Sequence[Sentinel], sub_contexts: ContextSet | None,
                 alt_m: float = 0.0, speed_m_s: float = 0.0) -> None:
        super().__init__(name, sentinels, sub_contexts)
        self.alt_m = alt_m
        self.speed_m_s = speed_m_s
        self._offered = 0

    def on_enter(self, view: View) -> Sequence[Command]:
        self._offered = int(view.facts.get(REPOSITION_ID, 0))
        self.alt_m = float(view.parameters.get("cruise_alt_m", self.alt_m))
        self.speed_m_s = float(view.parameters.get("speed_m_s", self.speed_m_s))
        return (HoldPosition(),)

    def step(self, view: View) -> Step:
        offered = int(view.facts.get(REPOSITION_ID, 0))
        if offered == self._offered:
            return KEEP_RUNNING
        self._offered = offered
        return Step(commands=(Reposition(self.alt_m, self.speed_m_s),))


LIVE_REGISTRY = Registry({
    **{name: REGISTRY[name] for name in REGISTRY.names()},
    "transit": ReplanningTransit,
    "hold": RepositioningHold,
})


class MissionParameterError(ValueError):
    """An override names a parameter the mission file does not declare."""


def load_live_mission(overrides: Mapping[str, float], path: Path = MISSION_FILE) -> MissionSpec:
    """The mapping mission with ``overrides`` replacing parameter values (same lines, same checks)."""
    text = path.read_text(encoding="utf-8")
    return parse_mission(splice_parameters(text, overrides, str(path)), LIVE_REGISTRY, str(path))


def splice_parameters(text: str, overrides: Mapping[str, float], where: str = "<mission>") -> str:
    """``text`` with the scalar values of ``parameters.<name>`` replaced, each in place."""
    root = yaml.compose(text, Loader=yaml.SafeLoader)
    parameters = next((value for key, value in root.value if key.value == "parameters"), None)
    nodes = {key.value: value for key, value in parameters.value} if parameters is not None else {}
    unknown = sorted(set(overrides) - set(nodes))
    if unknown:
        raise MissionParameterError(f"{where}: no parameter {unknown[0]!r} to override (has {sorted(nodes)})")
    spans = sorted(((nodes[name].start_mark.index, nodes[name].end_mark.index, repr(float(value)))
                    for name, value in overrides.items()), reverse=True)
    for start, end, value in spans:
        text = text[:start] + value + text[end:]
    return text
