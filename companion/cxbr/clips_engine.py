"""The inference engine on real CLIPS (clipspy): forward chaining in CLIPS, goals in ``backward.py``.

Each agent owns one ``clips.Environment``. Four choices keep CLIPS cheap enough for the tick:

* rules are built with their left side under ``logical``, so CLIPS' truth maintenance withdraws
  a conclusion when its support changes; ``infer`` then mirrors only the facts that changed since
  the last call instead of resetting the environment and asserting every fact (~1 ms here);
* only facts some rule reads are mirrored, and nothing runs when none of them changed;
* each rule also asserts a marker fact naming the rule and its bindings, so one ``run()`` fires
  the rules and the markers newer than the last run tell the trace which fired, in order
  (rejected: stepping the agenda and reading each activation's name, a pretty-print per firing;
  a Python function called from the right side, which doubled the cost of ``run()``);
* no Python ``Fact`` wrapper is ever held: facts are asserted, retracted and read back inside
  ``eval`` calls that return plain values. A wrapper pins its fact in CLIPS' garbage list after
  the fact is retracted, and that list is scanned on every operation: with wrappers, a tick grew
  from 0.04 ms to over 1 ms within 5,000 ticks (measured); without, it stays flat.

clipspy's error router (which turns CLIPS messages into exception text) is installed only while
rules are built: installed, CLIPS calls into Python for every character it parses. CLIPS prints a
rule's run-time errors (say, ``<`` on a symbol, or a division by zero) to its standard output
either way; such a rule simply does not fire. CLIPS evaluates tests while it matches a new fact,
so an error there happens inside the assert: the facts are asserted, but the ``eval`` that
asserted them answers FALSE instead of their indices, which are then looked up by name.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping

import clips

from companion.cxbr.backward import Answer, BackwardChainer
from companion.cxbr.engine import Inference
from companion.cxbr.errors import InferenceError, RuleSyntaxError
from companion.cxbr.facts import Facts, Value
from companion.cxbr.rules import RuleBase, parse_rules, render_fact

_MARKER = "cxbr-fired"


class ClipsEngine:
    """An :class:`~companion.cxbr.engine.InferenceEngine` backed by one CLIPS environment."""

    def __init__(self, rules: str = "") -> None:
        self._env = clips.Environment()
        self._error_router = next(iter(self._env.routers()))
        self._error_router.delete()
        self._rules = RuleBase(())
        self._chainer = BackwardChainer(self._rules)
        self._mirrored: dict[str, int] = {}  # input fact name -> index of its CLIPS fact
        self._inputs: frozenset[str] = frozenset()
        self._last_marker = 0  # index of the newest marker fact already reported
        self._conclusions: Mapping[str, Value] = {}
        if rules:
            self.load(rules)

    @property
    def rules(self) -> RuleBase:
        return self._rules

    def load(self, text: str) -> None:
        """Parse and build the rules in ``text``; a bad rule raises :class:`RuleSyntaxError`."""
        added = parse_rules(text)
        rules = self._rules + added
        self._env.add_router(self._error_router)
        try:
            for rule in added.rules:
                try:
                    self._env.build(rule.clips(_MARKER))
                except clips.CLIPSError as exc:
                    raise RuleSyntaxError(f"CLIPS refused it: {exc}", rule.name) from None
        finally:
            self._error_router.delete()
        self._rules = rules
        self._chainer = BackwardChainer(rules)
        self._inputs = rules.reads - rules.concludes
        if rules.rules:  # (re)define the read-back function over every concluded name
            self._env.build(_snapshot_function(sorted(rules.concludes)))

    def infer(self, facts: Facts, changed: Collection[str]) -> Inference:
        """Mirror the changed facts the rules read, run to quiescence, return the conclusions.

        The returned ``conclusions`` mapping is the same object until something changes.
        """
        moved = [name for name in changed if name in self._inputs]
        if not moved:
            return Inference((), self._conclusions)
        old = [str(self._mirrored.pop(name)) for name in moved if name in self._mirrored]
        new = [name for name in moved if name in facts]
        asserts = " ".join(f"(fact-index (assert {render_fact(name, facts[name])}))" for name in new)
        indices = self._env.eval(
            f"(progn {'(retract ' + ' '.join(old) + ')' if old else ''} (create$ {asserts}))"
        )
        if not _are_indices(indices, len(new)):  # a test failed at run time while CLIPS matched them
            indices = self._env.eval(
                "(create$ "
                + " ".join(f"(fact-index (nth$ 1 (find-fact ((?f {name})) TRUE)))" for name in new)
                + ")"
            )
            if not _are_indices(indices, len(new)):
                raise InferenceError(f"CLIPS did not take the facts {new} in (its error is on stdout)")
        self._mirrored.update(zip(new, indices, strict=True))
        self._env.run()
        fired, self._conclusions = self._read_back()
        return Inference(fired, self._conclusions)

    def memory_bytes(self) -> int:
        """Memory CLIPS holds for this environment (``mem-used``): flat while an agent runs."""
        return int(self._env.eval("(mem-used)"))

    def ask(self, goal: str, facts: Facts) -> Answer:
        """Backward-chain over the same rule base (CLIPS itself only chains forward)."""
        return self._chainer.ask(goal, facts)

    def _read_back(self) -> tuple[tuple[str, ...], dict[str, Value]]:
        """The rules fired since the last call and every current conclusion, in one ``eval``."""
        flat = list(self._env.eval(f"({_SNAPSHOT} {self._last_marker})"))
        fired: list[tuple[int, str]] = []
        found: dict[str, list[Value]] = {}
        position = 0
        while position < len(flat):
            index, relation, count = flat[position], str(flat[position + 1]), flat[position + 2]
            fields = tuple(_value(v) for v in flat[position + 3 : position + 3 + count])
            position += 3 + count
            if relation == _MARKER:
                fired.append((index, str(fields[0])))
            else:
                found.setdefault(relation, []).append(_fact_value(fields))
        if fired:
            fired.sort()
            self._last_marker = fired[-1][0]
        conclusions = {
            name: values[0] if len(values) == 1 else tuple(sorted(values, key=repr))
            for name, values in sorted(found.items())
        }
        return tuple(name for _, name in fired), conclusions


_SNAPSHOT = "cxbr-snapshot"


def _snapshot_function(concluded: list[str]) -> str:
    """A CLIPS function returning, flat, ``index relation n field...`` for every conclusion and new marker."""
    append = "(bind ?out (create$ ?out (fact-index ?f) (fact-relation ?f) (length$ ?f:implied) ?f:implied))"
    loops = [f"(do-for-all-facts ((?f {name})) TRUE {append})" for name in concluded]
    loops.append(f"(do-for-all-facts ((?f {_MARKER})) (> (fact-index ?f) ?since) {append})")
    return f"(deffunction {_SNAPSHOT} (?since) (bind ?out (create$)) {' '.join(loops)} ?out)"


def _are_indices(value: object, count: int) -> bool:
    """True when an ``eval`` answered ``count`` fact indices (and not FALSE, CLIPS' error value)."""
    return (
        isinstance(value, tuple | list)
        and len(value) == count
        and all(isinstance(index, int) and not isinstance(index, bool) for index in value)
    )


def _fact_value(fields: tuple[Value, ...]) -> Value:
    """``(name)`` is True, ``(name v)`` is v, ``(name a b)`` is (a, b)."""
    if not fields:
        return True
    return fields[0] if len(fields) == 1 else fields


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
