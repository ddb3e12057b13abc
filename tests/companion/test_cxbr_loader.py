"""Declarative missions: a YAML file loads into working contexts; errors name file, line, element."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass

import pytest

from companion.cxbr.agent import Agent
from companion.cxbr.commands import Command
from companion.cxbr.context import Context, View
from companion.cxbr.errors import MissionFileError
from companion.cxbr.loader import Registry, load_mission
from companion.cxbr.trace import EventKind


@dataclass(frozen=True)
class Beep(Command):
    pitch_hz: float


class Beeper(Context):
    def __init__(self, name, sentinels=(), sub_contexts=None, pitch_hz: float = 440.0):
        super().__init__(name, sentinels, sub_contexts)
        self.pitch_hz = pitch_hz

    def on_enter(self, view: View):
        return (Beep(self.pitch_hz),)


REGISTRY = Registry({"beeper": Beeper, "quiet": Context})

GOOD = """\
mission: patrol
parameters:
  low: 0.25
  high_hz: 880.0
facts:
  battery: 1.0
  alarm: false
rules: |
  (defrule alarm-rule (alarm TRUE) => (assert (panic TRUE)))
objective:
  done: "active_context == 'Home'"
default: Patrol
transitions:
  Patrol: [Home, Panic]
contexts:
  Patrol:
    behaviour: beeper
    sub_contexts:
      transitions: {Left: [Right]}
      contexts:
        Left: {behaviour: quiet}
        Right:
          behaviour: beeper
          params: {pitch_hz: $high_hz}
          sentinels: {far: "battery < 0.9"}
  Home:
    behaviour: quiet
    sentinels:
      tired: battery < low
  Panic:
    behaviour: beeper
    sentinels:
      alarmed: {inferred: panic}
"""


def write(tmp_path, text: str):
    path = tmp_path / "mission.yaml"
    path.write_text(textwrap.dedent(text))
    return path


def test_a_mission_file_loads_and_runs_without_code_changes(tmp_path):
    spec = load_mission(write(tmp_path, GOOD), REGISTRY)
    now = [0.0]
    agent = Agent("p1", spec.build(), lambda: now[0])
    agent.start()
    assert agent.tick() == (Beep(440.0),)
    assert agent.active == ("Patrol", "Left")
    agent.update_facts({"battery": 0.5})
    assert agent.tick() == (Beep(880.0),)  # the sub-context's parameter came from $high_hz
    assert agent.active == ("Patrol", "Right")
    switch = [e for e in agent.trace.events() if e.kind is EventKind.SWITCH][-1]
    assert (switch.detail["sentinel"], switch.detail["condition"]) == ("far", "battery < 0.9")
    agent.update_facts({"battery": 0.1})
    agent.tick()
    agent.tick()
    assert agent.state.value == "done"


def test_a_rule_sentinel_in_the_file_fires_on_the_engines_conclusion(tmp_path):
    agent = Agent("p2", load_mission(write(tmp_path, GOOD), REGISTRY).build(), lambda: 0.0)
    agent.start()
    agent.tick()
    agent.update_facts({"alarm": True})
    agent.tick()
    assert agent.active == ("Panic",)


def test_a_binding_refines_a_registry_by_building_a_new_one(tmp_path):
    class LowBeeper(Beeper):
        pass

    refined = Registry({**REGISTRY, "beeper": LowBeeper})
    assert refined.names() == ["beeper", "quiet"] and REGISTRY["beeper"] is Beeper
    mission = load_mission(write(tmp_path, GOOD), refined).build()
    assert type(mission.contexts.contexts["Patrol"]) is LowBeeper


def test_each_build_gives_fresh_context_instances(tmp_path):
    spec = load_mission(write(tmp_path, GOOD), REGISTRY)
    first, second = spec.build(), spec.build()
    assert first.contexts.contexts["Patrol"] is not second.contexts.contexts["Patrol"]


@pytest.mark.parametrize(
    ("old", "new", "line", "element", "reason"),
    [
        ("tired: battery < low", "tired: batery < low", 29, "contexts.Home.sentinels.tired", "unknown fact"),
        (
            "behaviour: quiet\n    sentinels:",
            "behaviour: silent\n    sentinels:",
            27,
            "contexts.Home.behaviour",
            "unknown behaviour 'silent'",
        ),
        (
            "Patrol: [Home, Panic]",
            "Patrol: [Home, Pnic]",
            14,
            "transitions.Patrol[1]",
            "unknown context 'Pnic'",
        ),
        ("default: Patrol", "default: Patrl", 12, "default", "unknown context 'Patrl'"),
        (
            "params: {pitch_hz: $high_hz}",
            "params: {pitch: 1.0}",
            24,
            "contexts.Patrol.sub_contexts.contexts.Right.params",
            "unexpected keyword argument 'pitch'",
        ),
        (
            "params: {pitch_hz: $high_hz}",
            "params: {pitch_hz: $hi}",
            24,
            "contexts.Patrol.sub_contexts.contexts.Right.params.pitch_hz",
            "unknown parameter 'hi'",
        ),
        (
            "alarmed: {inferred: panic}",
            "alarmed: {inferred: calm}",
            33,
            "contexts.Panic.sentinels.alarmed.inferred",
            "no rule in 'rules' concludes 'calm'",
        ),
        (
            "(defrule alarm-rule (alarm TRUE) => (assert (panic TRUE)))",
            "(defrule alarm-rule (alarm TRUE) (panic TRUE))",
            9,
            "rules.alarm-rule",
            "missing '=>'",
        ),
        ("  done: \"active_context == 'Home'\"", "  finished: yes", 11, "objective.finished", "unknown key"),
        (
            "  Home:\n    behaviour: quiet",
            "  Home:\n    behavior: quiet",
            27,
            "contexts.Home.behavior",
            "unknown key",
        ),
        ("  low: 0.25", "  low: [0.25, {a: 1}]", 3, "parameters.low", "not a bool, number, string or tuple"),
        (
            "tired: battery < low",
            "tired: battery(1)",
            29,
            "contexts.Home.sentinels.tired",
            "Call is not allowed",
        ),
    ],
)
def test_errors_name_the_file_the_line_and_the_bad_element(tmp_path, old, new, line, element, reason):
    assert old in GOOD
    path = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(MissionFileError) as caught:
        load_mission(path, REGISTRY)
    error = caught.value
    assert (error.path, error.line, error.element) == (str(path), line, element)
    assert reason in error.reason
    assert str(error).startswith(f"{path}:{line}: {element}: ")


def test_broken_yaml_and_missing_sections_are_reported_with_their_line(tmp_path):
    with pytest.raises(MissionFileError, match=r"mission.yaml:2: file: not valid YAML"):
        load_mission(write(tmp_path, "mission: x\n  bad: [\n"), REGISTRY)
    with pytest.raises(MissionFileError, match=r"mission.yaml:1: objective: missing"):
        load_mission(write(tmp_path, "mission: x\ndefault: A\ncontexts: {A: {behaviour: quiet}}\n"), REGISTRY)
    with pytest.raises(MissionFileError, match=r"nowhere.yaml:0: file: cannot read it"):
        load_mission(tmp_path / "nowhere.yaml", REGISTRY)


def test_a_bad_rule_after_good_ones_is_reported_at_its_own_line(tmp_path):
    rules = (
        "rules: |\n"
        "  (defrule alarm-rule (alarm TRUE) => (assert (panic TRUE)))\n"
        "  (defrule calm-rule (alarm FALSE)\n"
        "      (assert (calm TRUE)))\n"
    )
    text = GOOD.replace("rules: |\n  (defrule alarm-rule (alarm TRUE) => (assert (panic TRUE)))\n", rules, 1)
    assert text != GOOD
    with pytest.raises(MissionFileError) as caught:
        load_mission(write(tmp_path, text), REGISTRY)
    assert (caught.value.line, caught.value.element) == (10, "rules.calm-rule")
    assert "missing '=>'" in caught.value.reason
