"""The inference engine interface: what the agent and its contexts need from an expert system.

Contexts never see the engine: the agent feeds it facts each tick (forward chaining: the engine's
conclusions become facts that sentinels read) and hands contexts a goal-query function
(backward chaining: ``view.ask("(safe_path ?goal)")``). Two implementations share this contract:
``ClipsEngine`` (real CLIPS via clipspy, forward; goals by ``backward.py``) and ``NoEngine`` for
missions without rules, which keeps the tick free of any CLIPS call.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from typing import Protocol

from companion.cxbr.backward import Answer, BackwardChainer
from companion.cxbr.errors import RuleSyntaxError
from companion.cxbr.facts import Facts, Value
from companion.cxbr.rules import RuleBase, parse_rules

__all__ = ["Answer", "Inference", "InferenceEngine", "NoEngine"]


@dataclass(frozen=True)
class Inference:
    """The result of one forward-chaining run.

    ``fired`` are rule names in firing order; ``conclusions`` are *all* facts the rules currently
    conclude, as fact-base entries: ``(name)`` becomes ``True``, ``(name v)`` becomes ``v``,
    ``(name a b)`` becomes ``(a, b)``, and several facts of one name a sorted tuple of those.
    """

    fired: tuple[str, ...] = ()
    conclusions: Mapping[str, Value] = field(default_factory=dict)


class InferenceEngine(Protocol):
    """Forward and backward chaining over one rule base in the CLIPS subset of ``rules.py``."""

    @property
    def rules(self) -> RuleBase: ...

    def load(self, text: str) -> None:
        """Add the ``defrule`` constructs in ``text`` to the rule base."""

    def infer(self, facts: Facts, changed: Collection[str]) -> Inference:
        """Forward-chain: take the facts (``changed`` names moved since the last call) and run the rules."""

    def ask(self, goal: str, facts: Facts) -> Answer:
        """Backward-chain: prove the pattern ``goal`` (e.g. ``"(danger ?x ?y)"``) from facts and rules."""


class NoEngine:
    """The engine of a mission without rules: concludes nothing, proves only facts it is given."""

    def __init__(self) -> None:
        self._rules = RuleBase(())
        self._chainer = BackwardChainer(self._rules)

    @property
    def rules(self) -> RuleBase:
        return self._rules

    def load(self, text: str) -> None:
        if parse_rules(text).rules:
            raise RuleSyntaxError("this agent has no inference engine; use ClipsEngine for rules")

    def infer(self, facts: Facts, changed: Collection[str]) -> Inference:
        return Inference()

    def ask(self, goal: str, facts: Facts) -> Answer:
        return self._chainer.ask(goal, facts)
