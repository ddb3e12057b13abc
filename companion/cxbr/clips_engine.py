"""The inference engine on real CLIPS (clipspy): forward chaining in CLIPS, goals in ``backward.py``.

Each agent owns one ``clips.Environment``. Rules are built with their left side under
``logical``, so CLIPS' truth maintenance withdraws a conclusion when its support changes; that
lets ``infer`` mirror only the facts that changed since the last call (a retract and an assert
each, ~0.05 ms) instead of resetting the environment and asserting every fact (~1 ms here).
Only facts some rule reads are mirrored. Rules fire one at a time so that the trace can name
each firing. The rejected alternative, one ``reset``+``run`` per tick, is twenty times slower.
"""

from __future__ import annotations

from collections.abc import Collection

import clips

from companion.cxbr.backward import Answer, BackwardChainer
from companion.cxbr.engine import Inference
from companion.cxbr.errors import RuleSyntaxError
from companion.cxbr.facts import Facts, Value
from companion.cxbr.rules import RuleBase, parse_rules, render_fact


class ClipsEngine:
    """An :class:`~companion.cxbr.engine.InferenceEngine` backed by one CLIPS environment."""

    def __init__(self, rules: str = "") -> None:
        self._env = clips.Environment()
        self._rules = RuleBase(())
        self._chainer = BackwardChainer(self._rules)
        self._mirrored: dict[str, clips.Fact] = {}
        self._inputs: frozenset[str] = frozenset()
        self._conclusions: dict[str, Value] = {}
        if rules:
            self.load(rules)

    @property
    def rules(self) -> RuleBase:
        return self._rules

    def load(self, text: str) -> None:
        """Parse and build the rules in ``text``; a bad rule raises :class:`RuleSyntaxError`."""
        added = parse_rules(text)
        rules = self._rules + added
        for rule in added.rules:
            try:
                self._env.build(rule.clips)
            except clips.CLIPSError as exc:
                raise RuleSyntaxError(f"CLIPS refused it: {exc}", rule.name) from None
        self._rules = rules
        self._chainer = BackwardChainer(rules)
        self._inputs = rules.reads - rules.concludes

    def infer(self, facts: Facts, changed: Collection[str]) -> Inference:
        """Mirror the changed facts the rules read, run to quiescence, return the conclusions."""
        moved = False
        for name in changed:
            if name not in self._inputs:
                continue
            old = self._mirrored.pop(name, None)
            if old is not None:
                old.retract()
            if name in facts:
                self._mirrored[name] = self._env.assert_string(render_fact(name, facts[name]))
            moved = True
        fired: list[str] = []
        while (activation := next(iter(self._env.activations()), None)) is not None:
            fired.append(activation.name)
            self._env.run(1)
        if moved or fired:
            self._conclusions = self._collect()
        return Inference(tuple(fired), dict(self._conclusions))

    def ask(self, goal: str, facts: Facts) -> Answer:
        """Backward-chain over the same rule base (CLIPS itself only chains forward)."""
        return self._chainer.ask(goal, facts)

    def _collect(self) -> dict[str, Value]:
        found: dict[str, list[Value]] = {}
        concludes = self._rules.concludes
        for fact in self._env.facts():
            name = fact.template.name
            if name in concludes:
                fields = tuple(_value(v) for v in fact)
                found.setdefault(name, []).append(
                    True if not fields else fields[0] if len(fields) == 1 else fields
                )
        return {
            name: values[0] if len(values) == 1 else tuple(sorted(values, key=repr))
            for name, values in sorted(found.items())
        }


def _value(field: object) -> Value:
    if isinstance(field, clips.Symbol):
        if field == "TRUE":
            return True
        if field == "FALSE":
            return False
        return str(field)
    if isinstance(field, str):
        return str(field)
    if isinstance(field, int | float):
        return field
    raise RuleSyntaxError(f"a conclusion holds {field!r}, which is not a fact value")
