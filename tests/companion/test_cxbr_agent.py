"""The agent's reasoning cycle: switching, transition tables, sub-contexts, control, objective."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from companion.cxbr.agent import Agent, AgentState
from companion.cxbr.commands import Command
from companion.cxbr.context import Context, ContextSet, Status, Step, View
from companion.cxbr.errors import ControlError, CxbrError, MissingFact, MissionError
from companion.cxbr.facts import FactError
from companion.cxbr.mission import Mission, Objective, Outcome
from companion.cxbr.sentinel import Sentinel
from companion.cxbr.trace import EventKind


@dataclass(frozen=True)
class Say(Command):
    word: str


class Speaker(Context):
    """Says ``enter:<name>`` on entry, ``<name>`` every step and ``exit:<name>`` on exit."""

    def __init__(self, name, sentinels=(), sub_contexts=None, status=Status.RUNNING):
        super().__init__(name, sentinels, sub_contexts)
        self.status = status
        self.enters = 0

    def on_enter(self, view: View):
        self.enters += 1
        return (Say(f"enter:{self.name}"),)

    def step(self, view: View) -> Step:
        return Step(self.status, (Say(self.name),))

    def on_exit(self, view: View):
        return (Say(f"exit:{self.name}"),)


def when(fact: str) -> list[Sentinel]:
    return [Sentinel(f"{fact}_set", lambda facts: facts[fact])]


class Clock:
    def __init__(self) -> None:
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


def build(transitions=None, sub=None, facts=None, objective=None) -> tuple[Agent, Clock]:
    contexts = [
        Speaker("A"),
        Speaker("B", when("go_b"), sub_contexts=sub),
        Speaker("C", when("go_c")),
    ]
    mission = Mission(
        "test",
        ContextSet.of(contexts, transitions if transitions is not None else {"A": ["B", "C"], "B": ["C"]}),
        objective or Objective(done=Sentinel("finished", lambda f: f["finished"])),
        facts=facts or {"go_b": False, "go_c": False, "finished": False, "go_y": False},
    )
    clock = Clock()
    agent = Agent("t1", mission, clock)
    agent.setup()
    agent.start()
    return agent, clock


def words(commands) -> list[str]:
    return [c.word for c in commands]


def test_first_tick_enters_the_default_context_and_steps_it():
    agent, _ = build()
    assert agent.active == ()
    assert words(agent.tick()) == ["enter:A", "A"]
    assert agent.active == ("A",)
    assert agent.facts["active_context"] == "A"


def test_a_firing_sentinel_switches_exits_enters_and_steps_in_one_tick():
    agent, clock = build()
    agent.tick()
    clock.now_s = 1.0
    agent.update_facts({"go_b": True})
    assert words(agent.tick()) == ["exit:A", "enter:B", "B"]
    switch = [e for e in agent.trace.events() if e.kind is EventKind.SWITCH][-1]
    assert switch.detail == {"level": 0, "from": "A", "to": "B", "sentinel": "go_b_set", "condition": ""}
    assert switch.time_s == 1.0


def test_transition_order_decides_when_several_sentinels_fire():
    agent, _ = build(transitions={"A": ["C", "B"]})
    agent.tick()
    agent.update_facts({"go_b": True, "go_c": True})
    agent.tick()
    assert agent.active == ("C",)


def test_only_listed_transitions_are_considered():
    agent, _ = build(transitions={"A": ["B"]})
    agent.tick()
    agent.update_facts({"go_c": True})  # C's sentinel fires, but A -> C is not in the table
    assert words(agent.tick()) == ["A"]
    agent.update_facts({"go_b": True})
    agent.tick()
    assert agent.active == ("B",)
    agent.tick()  # B has no outgoing transitions at all: it stays whatever fires
    assert agent.active == ("B",)


def test_the_transition_table_is_checked_when_built():
    with pytest.raises(MissionError, match="unknown context 'D'"):
        ContextSet.of([Speaker("A")], {"A": ["D"]})
    with pytest.raises(MissionError, match="cannot switch to itself"):
        ContextSet.of([Speaker("A")], {"A": ["A"]})
    with pytest.raises(MissionError, match="default context 'Z'"):
        ContextSet.of([Speaker("A")], {}, default="Z")


def test_a_major_context_activates_its_default_sub_context_and_sub_sentinels_switch_one_level_down():
    sub = ContextSet.of([Speaker("X"), Speaker("Y", when("go_y"))], {"X": ["Y"]})
    agent, _ = build(sub=sub)
    agent.tick()
    agent.update_facts({"go_b": True})
    assert words(agent.tick()) == ["exit:A", "enter:B", "enter:X", "B", "X"]
    assert agent.active == ("B", "X")
    assert agent.facts["active_sub_context"] == "X"
    agent.update_facts({"go_y": True})
    assert words(agent.tick()) == ["exit:X", "enter:Y", "B", "Y"]
    agent.update_facts({"go_c": True})  # the major switch exits the whole chain, deepest first
    assert words(agent.tick()) == ["exit:Y", "exit:B", "enter:C", "C"]
    assert agent.facts["active_sub_context"] == ""


def test_at_most_one_switch_per_tick():
    agent, _ = build(transitions={"A": ["B"], "B": ["C"]})
    agent.update_facts({"go_b": True, "go_c": True})
    agent.tick()  # enters A
    agent.tick()
    assert agent.active == ("B",)
    agent.tick()
    assert agent.active == ("C",)


def test_reserved_facts_report_status_and_elapsed_time():
    agent, clock = build()
    agent.tick()
    clock.now_s = 2.5
    agent.tick()
    assert agent.facts["context_elapsed_s"] == 2.5
    assert agent.facts["context_status"] == "running"
    assert agent.facts["now_s"] == 2.5
    with pytest.raises(FactError, match="reserved"):
        agent.update_facts({"now_s": 1.0})
    with pytest.raises(CxbrError, match="not an input fact"):  # one hierarchy for a loop to catch
        agent.retract_facts(["context_status"])


def test_suspend_freezes_reasoning_and_resume_continues_in_the_same_context():
    agent, _ = build()
    agent.tick()
    agent.suspend()
    agent.update_facts({"go_b": True})
    assert agent.tick() == ()
    assert agent.active == ("A",)
    agent.resume()
    agent.tick()
    assert agent.active == ("B",)


def test_step_runs_exactly_one_tick_of_a_suspended_agent():
    agent, _ = build()
    agent.tick()
    agent.suspend()
    agent.update_facts({"go_b": True})
    assert words(agent.step()) == ["exit:A", "enter:B", "B"]
    assert agent.state is AgentState.SUSPENDED
    assert agent.tick() == ()


def test_stop_exits_the_chain_and_refuses_further_control():
    agent, _ = build()
    agent.tick()
    assert words(agent.stop()) == ["exit:A"]
    assert agent.state is AgentState.STOPPED
    assert agent.tick() == ()
    with pytest.raises(ControlError, match="cannot resume an agent that is stopped"):
        agent.resume()


def test_objective_ends_the_mission_done_or_failed_first():
    agent, _ = build()
    agent.tick()
    agent.update_facts({"finished": True})
    assert words(agent.tick()) == ["exit:A"]
    assert agent.state is AgentState.DONE and agent.outcome is Outcome.DONE
    failing = Objective(done=Sentinel("d", lambda f: True), failed=Sentinel("f", lambda f: f["finished"]))
    agent, _ = build(objective=failing, facts={"go_b": False, "go_c": False, "finished": True})
    agent.tick()
    assert agent.state is AgentState.FAILED
    ends = [e.detail["outcome"] for e in agent.trace.events() if e.kind is EventKind.MISSION_END]
    assert ends == ["failed"]


def test_a_sentinel_on_a_missing_fact_names_the_fact_and_the_sentinel():
    agent, _ = build(facts={"go_c": False, "finished": False})
    agent.tick()
    with pytest.raises(MissingFact, match=r"'go_b'.*sentinel 'go_b_set' of B"):
        agent.tick()


def test_an_objective_on_a_missing_fact_is_a_missing_fact_too():
    agent, _ = build(facts={"go_b": False, "go_c": False})
    with pytest.raises(MissingFact, match=r"'finished'.*sentinel 'finished'"):
        agent.tick()


def test_same_facts_and_clock_give_the_same_commands_and_trace():
    def run():
        sub = ContextSet.of([Speaker("X"), Speaker("Y", when("go_y"))], {"X": ["Y"]})
        agent, clock = build(sub=sub)
        out = []
        for step, facts in enumerate(
            [{}, {"go_b": True}, {"go_y": True}, {"go_c": True}, {"finished": True}]
        ):
            clock.now_s = step * 0.5
            agent.update_facts(facts)
            out.append(words(agent.tick()))
        return out, [e.as_dict() for e in agent.trace.events()]

    assert run() == run()


def test_commands_are_traced_with_the_context_that_produced_them():
    agent, _ = build()
    agent.tick()
    commands = [e for e in agent.trace.events() if e.kind is EventKind.COMMAND]
    assert [(e.detail["context"], e.detail["command"]) for e in commands] == [
        ("A", "Say(word='enter:A')"),
        ("A", "Say(word='A')"),
    ]
    assert commands[0].detail["fields"] == {"word": "enter:A"}
    assert commands[0].log_line() == "t=0.000 t1 command A: Say(word='enter:A')"
