"""The rule language: a subset of CLIPS ``defrule``, parsed once for both chaining directions.

Rules are written in real CLIPS syntax and run in real CLIPS (``clips_engine.py``) for forward
chaining. CLIPS has no backward chaining, so the same text is also parsed here into a small
structure that ``backward.py`` resolves goal-first. The subset is what both directions can honour::

    (defrule name ["comment"] [(declare (salience N))]
        (fact-name term ...)          ; pattern: constants, ?var, ? (wildcard)
        (not (fact-name term ...))    ; negation as failure
        (test (< ?b 0.25))            ; < > <= >= = <> eq neq and or not + - * /
        =>
        (assert (fact-name term ...) ...))

Facts are ordered facts ``(name value ...)``; booleans are the symbols ``TRUE``/``FALSE``. A rule
outside the subset is refused with :class:`RuleSyntaxError` naming the rule, rather than run in
one direction and silently ignored in the other. The rejected alternative, a private rule syntax,
would lose the thesis' "CLIPS-like rules" and the ability to paste rules into a CLIPS shell.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass

from companion.cxbr.errors import RuleSyntaxError
from companion.cxbr.facts import Scalar, Value, check_fact_name

TEST_OPERATORS = frozenset(
    {"<", ">", "<=", ">=", "=", "<>", "eq", "neq", "and", "or", "not", "+", "-", "*", "/"}
)
_KEYWORDS = frozenset({"test", "not", "and", "or", "logical", "exists", "forall", "declare"})
_SYMBOL = re.compile(r"[A-Za-z_][A-Za-z0-9_\-]*\Z")
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\Z")
_TOKEN = re.compile(
    r'\s+|;[^\n]*|(?P<open>\()|(?P<close>\))|(?P<string>"(?:[^"\\]|\\.)*")|(?P<atom>[^\s()";]+)'
)


class Quoted(str):
    """A string constant written in double quotes (a plain ``str`` everywhere else)."""

    __slots__ = ()


@dataclass(frozen=True)
class Var:
    """A rule variable ``?name``."""

    name: str


@dataclass(frozen=True)
class Wildcard:
    """The single-field wildcard ``?``."""


Term = Var | Wildcard | Scalar
SExpr = Term | tuple["SExpr", ...]


@dataclass(frozen=True)
class Pattern:
    """An ordered-fact pattern ``(name term ...)``."""

    name: str
    terms: tuple[Term, ...]


@dataclass(frozen=True)
class Test:
    """A ``(test (op ...))`` condition; ``expr`` is the nested call as tuples ``(op, arg, ...)``."""

    expr: tuple[SExpr, ...]


@dataclass(frozen=True)
class Negation:
    """A ``(not (pattern))`` condition: holds when no fact matches."""

    pattern: Pattern


Condition = Pattern | Test | Negation


@dataclass(frozen=True)
class Rule:
    """One parsed rule; ``text`` is its source, ``clips`` the form given to CLIPS."""

    name: str
    salience: int
    conditions: tuple[Condition, ...]
    conclusions: tuple[Pattern, ...]
    text: str

    def clips(self, marker: str = "") -> str:
        """The rule for CLIPS, its whole left side under ``logical`` (truth maintenance).

        With ``logical`` CLIPS retracts a conclusion as soon as the facts that supported it change,
        so mirroring only the changed facts keeps the conclusions right without a reset. With
        ``marker``, the rule also asserts ``(marker rule-name ?var ...)`` with all its variables:
        one new fact per firing, which tells the trace what fired without a call into Python.
        """
        lhs = " ".join(_render_condition(c) for c in self.conditions)
        conclusions = [_render_pattern(p) for p in self.conclusions]
        if marker:
            bound = dict.fromkeys(
                v for c in self.conditions if isinstance(c, Pattern) for v in _variables(c.terms)
            )
            conclusions.append("(" + " ".join([marker, self.name, *(f"?{v}" for v in bound)]) + ")")
        salience = f" (declare (salience {self.salience}))" if self.salience else ""
        return f"(defrule {self.name}{salience} (logical {lhs}) => (assert {' '.join(conclusions)}))"


@dataclass(frozen=True)
class RuleBase:
    """A parsed rule base: the rules, the facts they read and the facts they conclude."""

    rules: tuple[Rule, ...]

    @property
    def reads(self) -> frozenset[str]:
        """Names of facts that appear in some rule's conditions."""
        names: set[str] = set()
        for rule in self.rules:
            for condition in rule.conditions:
                if isinstance(condition, Pattern):
                    names.add(condition.name)
                elif isinstance(condition, Negation):
                    names.add(condition.pattern.name)
        return frozenset(names)

    @property
    def concludes(self) -> frozenset[str]:
        """Names of facts some rule asserts."""
        return frozenset(p.name for rule in self.rules for p in rule.conclusions)

    def __add__(self, other: RuleBase) -> RuleBase:
        names = {rule.name for rule in self.rules}
        for rule in other.rules:
            if rule.name in names:
                raise RuleSyntaxError("a rule of this name is already loaded", rule.name)
        return RuleBase(self.rules + other.rules)


def parse_rules(text: str) -> RuleBase:
    """Parse every ``defrule`` in ``text``; raises :class:`RuleSyntaxError` on anything else.

    An error inside a rule carries the rule's position in ``text``, so a mission file can name its line.
    """
    base = RuleBase(())
    for form, start, end in _forms(text):
        try:
            base = base + RuleBase((_parse_rule(form, text[start:end], start),))
        except RuleSyntaxError as exc:
            if exc.position is not None:
                raise
            raise RuleSyntaxError(exc.reason, exc.rule, start) from None
    return base


def render_value(value: Value) -> str:
    """A fact value in CLIPS syntax: TRUE/FALSE, numbers, symbols when they can be, else strings."""
    if isinstance(value, bool):
        return "TRUE" if value else "FALSE"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, tuple):
        return " ".join(render_value(v) for v in value)
    if _SYMBOL.match(value) and value not in ("TRUE", "FALSE"):
        return value
    escaped = value.replace("\\", "\\\\").replace('"', '\\"')
    return f'"{escaped}"'


def render_fact(name: str, value: Value) -> str:
    """The ordered fact ``(name value)`` for an input fact."""
    return f"({name} {render_value(value)})"


# --- parsing ---------------------------------------------------------------------------------


def _tokens(text: str) -> Iterator[tuple[str, str, int]]:
    position = 0
    while position < len(text):
        match = _TOKEN.match(text, position)
        if match is None:
            raise RuleSyntaxError(f"unexpected character {text[position]!r}", position=position)
        kind = match.lastgroup
        if kind is not None:
            yield kind, match.group(kind), position
        position = match.end()


def _forms(text: str) -> Iterator[tuple[tuple[SExpr, ...], int, int]]:
    """Top-level parenthesised forms with their character span."""
    stack: list[list[SExpr]] = []
    start = 0
    for kind, token, position in _tokens(text):
        if kind == "open":
            if not stack:
                start = position
            stack.append([])
        elif kind == "close":
            if not stack:
                raise RuleSyntaxError("unbalanced ')'", position=position)
            done = tuple(stack.pop())
            if stack:
                stack[-1].append(done)
            else:
                yield done, start, position + 1
        elif not stack:
            raise RuleSyntaxError(f"{token!r} outside any construct", position=position)
        else:
            stack[-1].append(_atom(kind, token))
    if stack:
        raise RuleSyntaxError("unbalanced '(': the text ends inside a construct", position=start)


def _atom(kind: str, token: str) -> Term:
    if kind == "string":
        return Quoted(token[1:-1].replace('\\"', '"').replace("\\\\", "\\"))
    if token == "?":
        return Wildcard()
    if token.startswith("?"):
        return Var(token[1:])
    if token in ("TRUE", "FALSE"):
        return token == "TRUE"
    if _NUMBER.match(token):
        return float(token) if any(c in token for c in ".eE") else int(token)
    return token


def _parse_rule(form: tuple[SExpr, ...], text: str, position: int) -> Rule:
    if len(form) < 2 or form[0] != "defrule" or not isinstance(form[1], str):
        raise RuleSyntaxError(
            "expected (defrule NAME ...); only defrule constructs are accepted", position=position
        )
    name = form[1]
    body = list(form[2:])
    if body and isinstance(body[0], Quoted):
        body.pop(0)  # the rule's comment string
    salience = 0
    if body and isinstance(body[0], tuple) and body[0][:1] == ("declare",):
        salience = _salience(body.pop(0), name)
    if "=>" not in body:
        raise RuleSyntaxError("missing '=>'", name)
    arrow = body.index("=>")
    conditions = tuple(c for raw in body[:arrow] for c in _conditions(raw, name))
    conclusions = tuple(p for raw in body[arrow + 1 :] for p in _assertions(raw, name))
    if not conclusions:
        raise RuleSyntaxError("the right side asserts nothing", name)
    _check_bound(conditions, conclusions, name)
    return Rule(name, salience, conditions, conclusions, text)


def _salience(form: SExpr, rule: str) -> int:
    if (
        isinstance(form, tuple)
        and len(form) == 2
        and isinstance(form[1], tuple)
        and len(form[1]) == 2
        and form[1][0] == "salience"
        and isinstance(form[1][1], int)
    ):
        return form[1][1]
    raise RuleSyntaxError("only (declare (salience N)) is accepted", rule)


def _conditions(raw: SExpr, rule: str) -> Iterator[Condition]:
    if not isinstance(raw, tuple) or not raw:
        raise RuleSyntaxError(f"condition {raw!r} is not a parenthesised pattern", rule)
    head = raw[0]
    if head == "logical":
        for inner in raw[1:]:
            yield from _conditions(inner, rule)
    elif head == "test":
        if len(raw) != 2 or not isinstance(raw[1], tuple):
            raise RuleSyntaxError("(test ...) takes one call", rule)
        _check_call(raw[1], rule)
        yield Test(raw[1])
    elif head == "not":
        if len(raw) != 2:
            raise RuleSyntaxError("(not ...) takes one pattern", rule)
        yield Negation(_pattern(raw[1], rule))
    else:
        yield _pattern(raw, rule)


def _pattern(raw: SExpr, rule: str) -> Pattern:
    if not isinstance(raw, tuple) or not raw or not isinstance(raw[0], str) or raw[0] in _KEYWORDS:
        raise RuleSyntaxError(f"{_show(raw)} is not an ordered-fact pattern of the subset", rule)
    for term in raw[1:]:
        token = term.name if isinstance(term, Var) else term
        if (
            isinstance(token, str)
            and not isinstance(token, Quoted)
            and any(mark in token for mark in "&|~:$")
        ):
            raise RuleSyntaxError(f"field constraint {token!r} is outside the subset; use (test ...)", rule)
        if isinstance(term, tuple):
            raise RuleSyntaxError(f"nested list in pattern {_show(raw)}", rule)
    try:
        check_fact_name(raw[0])
    except ValueError as exc:
        raise RuleSyntaxError(str(exc), rule) from None
    return Pattern(raw[0], tuple(raw[1:]))  # type: ignore[arg-type]


def _check_call(call: tuple[SExpr, ...], rule: str) -> None:
    if not call or call[0] not in TEST_OPERATORS:
        raise RuleSyntaxError(f"{_show(call)}: test functions are {sorted(TEST_OPERATORS)}", rule)
    for arg in call[1:]:
        if isinstance(arg, tuple):
            _check_call(arg, rule)
        elif isinstance(arg, Wildcard):
            raise RuleSyntaxError("a wildcard cannot be tested", rule)


def _assertions(raw: SExpr, rule: str) -> Iterator[Pattern]:
    if not isinstance(raw, tuple) or not raw or raw[0] != "assert" or len(raw) < 2:
        raise RuleSyntaxError(f"action {_show(raw)} is outside the subset (only assert)", rule)
    for fact in raw[1:]:
        pattern = _pattern(fact, rule)
        if any(isinstance(t, Wildcard) for t in pattern.terms):
            raise RuleSyntaxError("an asserted fact cannot hold a wildcard", rule)
        yield pattern


def _variables(expr: SExpr) -> Iterator[str]:
    if isinstance(expr, Var):
        yield expr.name
    elif isinstance(expr, tuple):
        for item in expr:
            yield from _variables(item)


def _check_bound(conditions: tuple[Condition, ...], conclusions: tuple[Pattern, ...], rule: str) -> None:
    """Every variable a test or an assertion uses must be bound by an earlier positive pattern."""
    bound: set[str] = set()
    for condition in conditions:
        if isinstance(condition, Pattern):
            bound.update(_variables(condition.terms))
        elif isinstance(condition, Test):
            unbound = set(_variables(condition.expr)) - bound
            if unbound:
                raise RuleSyntaxError(f"test uses unbound variable ?{sorted(unbound)[0]}", rule)
    for pattern in conclusions:
        unbound = set(_variables(pattern.terms)) - bound
        if unbound:
            raise RuleSyntaxError(f"assert uses unbound variable ?{sorted(unbound)[0]}", rule)


# --- rendering -------------------------------------------------------------------------------


def _render_term(term: SExpr) -> str:
    if isinstance(term, Var):
        return f"?{term.name}"
    if isinstance(term, Wildcard):
        return "?"
    if isinstance(term, tuple):
        head, *args = term
        return "(" + " ".join([str(head), *(_render_term(a) for a in args)]) + ")"
    return render_value(term)


def _render_pattern(pattern: Pattern) -> str:
    return "(" + " ".join([pattern.name, *(_render_term(t) for t in pattern.terms)]) + ")"


def _render_condition(condition: Condition) -> str:
    if isinstance(condition, Pattern):
        return _render_pattern(condition)
    if isinstance(condition, Negation):
        return f"(not {_render_pattern(condition.pattern)})"
    return f"(test {_render_term(condition.expr)})"


def _show(raw: SExpr) -> str:
    return _render_term(raw) if isinstance(raw, tuple | Var | Wildcard) else repr(raw)


def parse_goal(text: str) -> Pattern:
    """Parse a goal query: one ordered-fact pattern such as ``(danger ?x ?y)``."""
    forms = list(_forms(text))
    if len(forms) != 1:
        raise RuleSyntaxError(f"a goal is one pattern, got {text!r}")
    return _pattern(forms[0][0], f"goal {text}")
