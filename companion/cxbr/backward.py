"""Backward chaining (goal queries) over the rule base that CLIPS forward-chains.

CLIPS has no backward chaining, and the usual CLIPS idiom (goal facts plus rules written to
match them) would make every rule author write each rule twice. Instead the rules of
``rules.py`` are resolved goal-first, Prolog style: to prove a pattern, match it against the
facts, then try each rule that concludes a fact of that name — bind what the goal already fixes,
prove the rule's conditions left to right (tests once their variables are bound, ``not`` as
negation as failure), and unify the goal with the conclusion. A goal already being proven higher
up is not retried (no infinite loop on recursive rules) and depth is bounded.

Names that some rule concludes are derived only: their values in the fact base (which are CLIPS'
forward conclusions) are ignored here, so an answer always comes from the input facts and the
rules, and the two directions can be checked against each other.
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

from companion.cxbr.facts import Facts, Value
from companion.cxbr.rules import (
    Condition,
    Negation,
    Pattern,
    RuleBase,
    SExpr,
    Term,
    Test,
    Var,
    Wildcard,
    parse_goal,
)

Bindings = Mapping[str, Value]
Env = dict[str, Value]
MAX_DEPTH = 32


@dataclass(frozen=True)
class Answer:
    """The result of a goal query: every set of variable bindings that proves the goal.

    ``rules`` lists the rules the proofs used, in the order first used. Truthy when proved.
    """

    goal: str
    solutions: tuple[Bindings, ...]
    rules: tuple[str, ...] = ()

    def __bool__(self) -> bool:
        return bool(self.solutions)


class BackwardChainer:
    """Goal queries over a parsed :class:`RuleBase` and the agent's input facts."""

    def __init__(self, rules: RuleBase) -> None:
        self._rules = rules
        self._derived = rules.concludes
        self._concluding: dict[str, list[tuple[Pattern, tuple[Condition, ...], str]]] = {}
        for rule in rules.rules:
            for conclusion in rule.conclusions:
                self._concluding.setdefault(conclusion.name, []).append(
                    (conclusion, rule.conditions, rule.name)
                )

    def ask(self, goal: str, facts: Facts) -> Answer:
        """Prove ``goal`` (one pattern, e.g. ``"(danger ?x ?y)"``); solutions bind its variables."""
        pattern = parse_goal(goal)
        base = self._base_facts(facts)
        solutions: list[Bindings] = []
        used: list[str] = []
        for env, proof in self._prove(pattern, {}, base, 0, ()):
            binding = {name: env[name] for name in _pattern_vars(pattern)}
            if binding not in solutions:
                solutions.append(binding)
            used.extend(rule for rule in proof if rule not in used)
        return Answer(goal, tuple(solutions), tuple(used))

    def _base_facts(self, facts: Facts) -> dict[str, list[tuple[Value, ...]]]:
        base: dict[str, list[tuple[Value, ...]]] = {}
        for name, value in facts.items():
            if name not in self._derived:
                base[name] = [value if isinstance(value, tuple) else (value,)]
        return base

    def _prove(
        self, goal: Pattern, env: Env, base: dict[str, list[tuple[Value, ...]]], depth: int, stack: tuple
    ) -> Iterator[tuple[Env, tuple[str, ...]]]:
        for fields in base.get(goal.name, ()):
            matched = _unify(goal.terms, fields, env)
            if matched is not None:
                yield matched, ()
        key = (goal.name, tuple(_resolve(t, env) for t in goal.terms))
        if depth >= MAX_DEPTH or key in stack:
            return
        for conclusion, conditions, rule in self._concluding.get(goal.name, ()):
            if len(conclusion.terms) != len(goal.terms):
                continue
            seed = _seed(conclusion.terms, goal.terms, env)
            if seed is None:
                continue
            for rule_env, proof in self._solve(conditions, seed, base, depth + 1, (*stack, key)):
                fields = tuple(_resolve(t, rule_env) for t in conclusion.terms)
                matched = _unify(goal.terms, fields, env)
                if matched is not None:
                    yield matched, (rule, *proof)

    def _solve(
        self,
        conditions: tuple[Condition, ...],
        env: Env,
        base: dict[str, list[tuple[Value, ...]]],
        depth: int,
        stack: tuple,
    ) -> Iterator[tuple[Env, tuple[str, ...]]]:
        if not conditions:
            yield env, ()
            return
        first, rest = conditions[0], conditions[1:]
        if isinstance(first, Pattern):
            for matched, proof in self._prove(first, env, base, depth, stack):
                for solved, more in self._solve(rest, matched, base, depth, stack):
                    yield solved, proof + more
        elif isinstance(first, Negation):
            if next(self._prove(first.pattern, env, base, depth, stack), None) is None:
                yield from self._solve(rest, env, base, depth, stack)
        elif isinstance(first, Test) and _holds(first, env):
            yield from self._solve(rest, env, base, depth, stack)


def _pattern_vars(pattern: Pattern) -> list[str]:
    names: list[str] = []
    for term in pattern.terms:
        if isinstance(term, Var) and term.name not in names:
            names.append(term.name)
    return names


def _resolve(term: Term, env: Env) -> Term:
    if isinstance(term, Var) and term.name in env:
        return env[term.name]
    return term


def _same(a: Value, b: Value) -> bool:
    """CLIPS equality: booleans only equal booleans, numbers compare by value, strings by text."""
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    return a == b


def _unify(terms: tuple[Term, ...], fields: tuple[Value, ...], env: Env) -> Env | None:
    """Match pattern terms against ground fields, extending ``env``; None when they do not match."""
    if len(terms) != len(fields):
        return None
    out = env
    for term, value in zip(terms, fields, strict=True):
        if isinstance(term, Wildcard):
            continue
        if isinstance(term, Var):
            if term.name in out:
                if not _same(out[term.name], value):
                    return None
            else:
                out = {**out, term.name: value}
        elif not _same(term, value):
            return None
    return out


def _seed(conclusion: tuple[Term, ...], goal: tuple[Term, ...], env: Env) -> Env | None:
    """Rule bindings the goal already fixes (push constants down); None when they clash."""
    seed: Env = {}
    for mine, theirs in zip(conclusion, goal, strict=True):
        value = _resolve(theirs, env)
        if isinstance(value, Var | Wildcard):
            continue
        if isinstance(mine, Var):
            if mine.name in seed and not _same(seed[mine.name], value):
                return None
            seed[mine.name] = value
        elif not _same(mine, value):
            return None
    return seed


_FUNCTIONS: dict[str, Callable[..., Value]] = {
    "<": operator.lt,
    ">": operator.gt,
    "<=": operator.le,
    ">=": operator.ge,
    "=": operator.eq,
    "<>": operator.ne,
    "eq": lambda a, b: _same(a, b),
    "neq": lambda a, b: not _same(a, b),
    "+": operator.add,
    "-": operator.sub,
    "*": operator.mul,
    "/": operator.truediv,
}


def _holds(test: Test, env: Env) -> bool:
    """CLIPS' test semantics: anything but FALSE holds, and a test whose functions fail on their
    values (a comparison of a symbol, a division by zero) does not hold, so its rule does not fire."""
    try:
        return _evaluate(test.expr, env) is not False
    except (TypeError, ZeroDivisionError):
        return False


def _evaluate(expr: SExpr, env: Env) -> Value:
    if isinstance(expr, Var):
        return env[expr.name]
    if not isinstance(expr, tuple):
        return expr
    head, *args = expr
    if head == "and":
        return all(_evaluate(a, env) is not False for a in args)
    if head == "or":
        return any(_evaluate(a, env) is not False for a in args)
    if head == "not":
        return _evaluate(args[0], env) is False
    return _FUNCTIONS[head](*(_evaluate(a, env) for a in args))
