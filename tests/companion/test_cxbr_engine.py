"""The inference engine: forward chaining in CLIPS, backward chaining over the same rules."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.cxbr.agent import Agent
from companion.cxbr.clips_engine import ClipsEngine
from companion.cxbr.context import Context, ContextSet
from companion.cxbr.errors import RuleSyntaxError
from companion.cxbr.mission import Mission, Objective
from companion.cxbr.rules import parse_rules
from companion.cxbr.sentinel import Sentinel
from companion.cxbr.trace import EventKind

THREATS = """
(defrule threat "a SAM site nobody has suppressed is a threat"
    (sam ?x ?y) (not (suppressed ?x ?y))
    =>
    (assert (threat ?x ?y)))
(defrule avoid (threat ?x ?y) => (assert (avoid ?x ?y)))
(defrule low-battery (battery ?b) (in_air TRUE) (test (< ?b 0.25)) => (assert (battery_low TRUE)))
"""


def test_forward_chaining_derives_chained_conclusions_and_names_the_fired_rules():
    engine = ClipsEngine(THREATS)
    facts = {"sam": (3, 4), "battery": 0.2, "in_air": True}
    result = engine.infer(facts, facts.keys())
    assert result.conclusions == {"threat": (3, 4), "avoid": (3, 4), "battery_low": True}
    assert sorted(result.fired) == ["avoid", "low-battery", "threat"]
    assert result.fired.index("threat") < result.fired.index("avoid")


def test_conclusions_are_withdrawn_when_their_support_changes():
    engine = ClipsEngine(THREATS)
    facts = {"sam": (3, 4), "battery": 0.2, "in_air": True}
    engine.infer(facts, facts.keys())
    facts["battery"] = 0.9
    assert engine.infer(facts, ["battery"]).conclusions == {"threat": (3, 4), "avoid": (3, 4)}
    facts["suppressed"] = (3, 4)
    assert engine.infer(facts, ["suppressed"]).conclusions == {}


def test_backward_chaining_proves_goals_through_rules_with_bindings():
    engine = ClipsEngine(THREATS)
    facts = {"sam": (3, 4), "battery": 0.9, "in_air": True}
    answer = engine.ask("(avoid ?x ?y)", facts)
    assert answer.solutions == ({"x": 3, "y": 4},)
    assert answer.rules == ("avoid", "threat")
    assert engine.ask("(avoid 3 ?y)", facts).solutions == ({"y": 4},)
    assert not engine.ask("(avoid 5 ?y)", facts)
    assert not engine.ask("(battery_low TRUE)", facts)
    assert engine.ask("(battery_low TRUE)", {**facts, "battery": 0.1})
    assert not engine.ask("(avoid ?x ?y)", {**facts, "suppressed": (3, 4)})  # negation as failure


def test_backward_chaining_terminates_on_recursive_rules():
    rules = """
    (defrule direct (road ?a ?b) => (assert (reach ?a ?b)))
    (defrule onward (reach ?a ?b) (reach ?b ?c) => (assert (reach ?a ?c)))
    """
    engine = ClipsEngine(rules)
    answer = engine.ask("(reach base ?where)", {"road": ("base", "ridge")})
    assert answer.solutions == ({"where": "ridge"},)


# Both directions over one rule base must agree: for every fact combination the goals that
# backward chaining proves are exactly the conclusions CLIPS derives.
AGREEMENT_RULES = """
(defrule r1 (a ?x) (test (> ?x 2)) => (assert (b TRUE)))
(defrule r2 (b TRUE) (not (c TRUE)) => (assert (d TRUE)))
(defrule r3 (a ?x) (e ?x) => (assert (f ?x)))
"""


@settings(max_examples=40, deadline=None, derandomize=True)
@given(a=st.integers(0, 5), c=st.booleans(), e=st.integers(0, 5))
def test_forward_and_backward_chaining_agree(a, c, e):
    engine = ClipsEngine(AGREEMENT_RULES)
    facts = {"a": a, "c": c, "e": e}
    forward = engine.infer(facts, facts.keys()).conclusions
    assert bool(engine.ask("(b TRUE)", facts)) == ("b" in forward)
    assert bool(engine.ask("(d TRUE)", facts)) == ("d" in forward)
    proved_f = engine.ask("(f ?v)", facts).solutions
    assert [s["v"] for s in proved_f] == ([forward["f"]] if "f" in forward else [])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("(defrule r (a ?x&:(> ?x 1)) => (assert (b)))", "field constraint"),
        ("(defrule r (a ?x) => (printout t ?x))", "only assert"),
        ("(defrule r (a ?x) => (assert (b ?y)))", r"unbound variable \?y"),
        ("(defrule r (a ?x) (test (foo ?x)) => (assert (b)))", "test functions"),
        ("(deftemplate t (slot x))", "only defrule"),
        ("(defrule r (a ?x) => (assert (b))", "unbalanced"),
        ("(defrule r (a) (assert (b)))", "missing '=>'"),
    ],
)
def test_rules_outside_the_subset_are_refused_with_the_reason(text, message):
    with pytest.raises(RuleSyntaxError, match=message):
        parse_rules(text)


def test_rules_run_in_clips_with_their_left_side_under_logical_and_a_firing_marker():
    text = "(defrule r (declare (salience 5)) (a ?x) (test (< ?x 2)) => (assert (b ?x)))"
    rule = parse_rules(text).rules[0]
    lhs = "(logical (a ?x) (test (< ?x 2)))"
    assert rule.clips() == f"(defrule r (declare (salience 5)) {lhs} => (assert (b ?x)))"
    assert rule.clips("mark") == f"(defrule r (declare (salience 5)) {lhs} => (assert (b ?x) (mark r ?x)))"


def test_a_long_run_of_changing_facts_stays_right_and_leaks_no_facts():
    engine = ClipsEngine("(defrule hot (temp ?t) (test (> ?t 30)) => (assert (hot TRUE)))")
    memory = []
    for tick in range(2400):
        facts = {"temp": float(tick % 60)}
        result = engine.infer(facts, ["temp"])
        assert ("hot" in result.conclusions) == (tick % 60 > 30)
        assert result.fired == (("hot",) if tick % 60 > 30 else ())
        if tick % 600 == 599:
            memory.append(engine.memory_bytes())
    assert len(set(memory)) == 1, memory  # retracted facts are freed, not kept as garbage


class Idle(Context):
    pass


def test_the_agent_traces_fired_rules_and_inferred_facts_and_sentinels_read_conclusions():
    mission = Mission(
        "rules",
        ContextSet.of(
            [Idle("Fly"), Idle("GoHome", [Sentinel.inferred("battery", "battery_low")])], {"Fly": ["GoHome"]}
        ),
        Objective(done=Sentinel("never", lambda f: False)),
        facts={"battery": 0.9, "in_air": True},
        rules=THREATS,
    )
    now = [0.0]
    agent = Agent("uav", mission, lambda: now[0])
    agent.start()
    agent.tick()
    now[0] = 1.0
    agent.update_facts({"battery": 0.1})
    agent.tick()
    assert agent.active == ("GoHome",)
    events = [(e.kind, dict(e.detail)) for e in agent.trace.events() if e.time_s == 1.0]
    assert (EventKind.RULE_FIRED, {"rule": "low-battery"}) in events
    assert (EventKind.FACT_INFERRED, {"fact": "battery_low", "value": True}) in events
    assert agent.ask("(battery_low TRUE)")
    now[0] = 2.0
    agent.update_facts({"battery": 0.8})
    agent.tick()
    withdrawn = [
        e.detail for e in agent.trace.events() if e.kind is EventKind.FACT_INFERRED and e.time_s == 2.0
    ]
    assert withdrawn == [{"fact": "battery_low"}]
    assert "battery_low" not in agent.facts


def test_string_and_symbol_values_match_the_same_way_in_both_directions():
    engine = ClipsEngine('(defrule stop (light red) (sign "stop: all ways") => (assert (halt TRUE)))')
    facts = {"light": "red", "sign": "stop: all ways"}
    assert engine.infer(facts, facts.keys()).conclusions == {"halt": True}
    assert engine.ask("(halt TRUE)", facts)
    facts["light"] = "green"
    assert engine.infer(facts, ["light"]).conclusions == {}
    assert not engine.ask("(halt TRUE)", facts)


def test_rules_loaded_in_two_parts_work_as_one_rule_base():
    engine = ClipsEngine("(defrule hot (temp ?t) (test (> ?t 30)) => (assert (hot TRUE)))")
    engine.load("(defrule alarm (hot TRUE) => (assert (alarm TRUE)))")
    facts = {"temp": 35.0}
    assert engine.infer(facts, facts.keys()).conclusions == {"hot": True, "alarm": True}
    assert engine.ask("(alarm TRUE)", facts)
    with pytest.raises(RuleSyntaxError, match="already loaded"):
        engine.load("(defrule hot (temp ?t) => (assert (warm TRUE)))")


def test_a_test_that_fails_at_run_time_fires_in_neither_direction_and_the_engine_goes_on(capfd):
    engine = ClipsEngine(
        "(defrule r (a ?x) (test (< ?x 2)) => (assert (b TRUE)))\n"
        "(defrule d (c ?x) (test (< (/ 1 ?x) 5)) => (assert (e TRUE)))"
    )
    facts = {"a": "abc", "c": 0}  # a symbol compared, a division by zero
    assert engine.infer(facts, facts.keys()).conclusions == {}
    assert not engine.ask("(b TRUE)", facts) and not engine.ask("(e TRUE)", facts)
    printed = capfd.readouterr()
    assert "divide by zero" in printed.out + printed.err  # CLIPS reports it on its own output
    facts.update(a=1, c=1)
    assert engine.infer(facts, ["a", "c"]).conclusions == {"b": True, "e": True}
    assert engine.ask("(b TRUE)", facts) and engine.ask("(e TRUE)", facts)
