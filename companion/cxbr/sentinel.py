"""Sentinel rules: small, named predicates over facts that say when a context applies.

The thesis (2.3.3.4) calls the activation rules of a context its *sentinel rules*, evaluated
repeatedly. Here a sentinel is a name plus a predicate ``Facts -> bool``. It may be written three
ways, all evaluated the same way by the agent:

* in Python: ``Sentinel("low_battery", lambda f: f["battery"] < 0.25)``;
* as a safe expression, for mission files: ``Sentinel.expression("low_battery", "battery < 0.25")``;
* as a rule: ``Sentinel.inferred("low_battery", "battery_low")`` fires while the inference engine
  concludes the fact ``battery_low`` (the rule itself lives in the engine's rule base).

The rejected alternative, every sentinel a CLIPS rule, costs a call into CLIPS per evaluation;
Python predicates are the fast path and rules the expressive one (measured in ``bench.py``).
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass

from companion.cxbr.errors import MissingFact
from companion.cxbr.expr import compile_expression
from companion.cxbr.facts import Facts, Value

Predicate = Callable[[Facts], object]


@dataclass(frozen=True)
class Sentinel:
    """A named activation rule; ``source`` is its condition as text (the expression, or the inferred fact).

    The trace shows ``source`` as a switch's ``condition``, so a log says why, not only which rule.
    """

    name: str
    predicate: Predicate
    source: str = ""

    def fires(self, facts: Facts) -> bool:
        """True when the predicate holds for ``facts``; a fact it needs and lacks is :class:`MissingFact`."""
        try:
            return bool(self.predicate(facts))
        except KeyError as exc:  # a Python predicate indexed a fact the base does not hold
            raise MissingFact(str(exc.args[0]), f"sentinel {self.name!r}") from None

    @classmethod
    def expression(
        cls,
        name: str,
        text: str,
        parameters: Mapping[str, Value] | None = None,
        known_facts: Collection[str] | None = None,
    ) -> Sentinel:
        """A sentinel from the safe expression language of ``expr.py``."""
        compiled = compile_expression(text, parameters, known_facts)
        return cls(name, compiled.evaluate, text)

    @classmethod
    def inferred(cls, name: str, fact: str) -> Sentinel:
        """A sentinel that fires while the inference engine concludes ``fact`` (and it is not FALSE)."""

        def concluded(facts: Facts) -> bool:
            return facts.get(fact, False) is not False

        return cls(name, concluded, f"inferred {fact}")
