"""A small, safe expression language for sentinel rules written in mission files.

``in_air and battery < low_battery`` reads like Python and is parsed by Python's own parser
(``ast.parse`` in ``eval`` mode builds a syntax tree and runs nothing); the tree is then checked
against a short whitelist and compiled into nested closures, so evaluating a sentinel is a few
dict look-ups and comparisons (the tick budget is 0.2 ms). Allowed: ``and``, ``or``, ``not``,
comparisons (chained too), ``+ - * /``, unary minus, numbers, strings, ``True``/``False`` and
names. A name is a mission parameter (replaced by its value when compiled) or a fact (looked up
at evaluation). No calls, attributes, subscripts or comprehensions, and never ``eval``.
The rejected alternatives: ``eval`` with restricted globals (not safe: attribute walks escape
it) and a hand-written parser (more code, worse error messages than Python's).
"""

from __future__ import annotations

import ast
import operator
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass

from companion.cxbr.errors import ExpressionError, MissingFact
from companion.cxbr.facts import Facts, Value

Evaluator = Callable[[Facts], Value]

_COMPARE: dict[type[ast.cmpop], Callable[[object, object], bool]] = {
    ast.Lt: operator.lt,
    ast.LtE: operator.le,
    ast.Gt: operator.gt,
    ast.GtE: operator.ge,
    ast.Eq: operator.eq,
    ast.NotEq: operator.ne,
}
_ARITHMETIC: dict[type[ast.operator], Callable[[object, object], object]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
}


@dataclass(frozen=True)
class Expression:
    """A compiled expression: its source text, the facts it reads and the evaluator."""

    text: str
    facts: frozenset[str]
    evaluate: Evaluator

    def __call__(self, facts: Facts) -> Value:
        return self.evaluate(facts)


def compile_expression(
    text: str,
    parameters: Mapping[str, Value] | None = None,
    known_facts: Collection[str] | None = None,
) -> Expression:
    """Compile ``text``; names not in ``parameters`` are facts and, if given, must be ``known_facts``.

    Raises :class:`ExpressionError` naming the column of the offending part.
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(text, exc.offset or 0, f"syntax error ({exc.msg})") from None
    compiler = _Compiler(text, dict(parameters or {}), known_facts)
    evaluate = compiler.compile(tree.body)
    return Expression(text, frozenset(compiler.facts), evaluate)


class _Compiler:
    def __init__(self, text: str, parameters: dict[str, Value], known: Collection[str] | None) -> None:
        self.text = text
        self.parameters = parameters
        self.known = known
        self.facts: set[str] = set()

    def fail(self, node: ast.AST, reason: str) -> ExpressionError:
        return ExpressionError(self.text, getattr(node, "col_offset", 0) + 1, reason)

    def compile(self, node: ast.AST) -> Evaluator:
        if isinstance(node, ast.Constant):
            if not isinstance(node.value, bool | int | float | str):
                raise self.fail(node, f"constant {node.value!r} is not allowed")
            value = node.value
            return lambda _facts: value
        if isinstance(node, ast.Name):
            return self.name(node)
        if isinstance(node, ast.BoolOp):
            return self.bool_op(node)
        if isinstance(node, ast.UnaryOp):
            return self.unary(node)
        if isinstance(node, ast.Compare):
            return self.compare(node)
        if isinstance(node, ast.BinOp) and type(node.op) in _ARITHMETIC:
            left, right, op = self.compile(node.left), self.compile(node.right), _ARITHMETIC[type(node.op)]
            return lambda facts: op(left(facts), right(facts))
        raise self.fail(node, f"{type(node).__name__} is not allowed")

    def name(self, node: ast.Name) -> Evaluator:
        name = node.id
        if name in self.parameters:
            value = self.parameters[name]
            return lambda _facts: value
        if self.known is not None and name not in self.known:
            raise self.fail(node, f"unknown fact or parameter {name!r}")
        self.facts.add(name)
        text = self.text

        def lookup(facts: Facts) -> Value:
            try:
                return facts[name]
            except KeyError:
                raise MissingFact(name, f"expression {text!r}") from None

        return lookup

    def bool_op(self, node: ast.BoolOp) -> Evaluator:
        parts = [self.compile(value) for value in node.values]
        combine = _both if isinstance(node.op, ast.And) else _either
        evaluate = parts[0]
        for part in parts[1:]:
            evaluate = combine(evaluate, part)
        return evaluate

    def unary(self, node: ast.UnaryOp) -> Evaluator:
        operand = self.compile(node.operand)
        if isinstance(node.op, ast.Not):
            return lambda facts: not operand(facts)
        if isinstance(node.op, ast.USub):
            return lambda facts: -operand(facts)
        raise self.fail(node, f"operator {type(node.op).__name__} is not allowed")

    def compare(self, node: ast.Compare) -> Evaluator:
        ops = []
        for op in node.ops:
            if type(op) not in _COMPARE:
                raise self.fail(node, f"comparison {type(op).__name__} is not allowed")
            ops.append(_COMPARE[type(op)])
        operands = [self.compile(node.left), *(self.compile(c) for c in node.comparators)]
        if len(ops) == 1:
            left, right, op = operands[0], operands[1], ops[0]
            return lambda facts: op(left(facts), right(facts))
        steps = tuple(zip(ops, operands[:-1], operands[1:], strict=True))
        return lambda facts: all(op(a(facts), b(facts)) for op, a, b in steps)


def _both(left: Evaluator, right: Evaluator) -> Evaluator:
    return lambda facts: bool(left(facts)) and bool(right(facts))


def _either(left: Evaluator, right: Evaluator) -> Evaluator:
    return lambda facts: bool(left(facts)) or bool(right(facts))
