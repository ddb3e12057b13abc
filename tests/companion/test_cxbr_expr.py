"""The safe sentinel expression language: what it computes and what it refuses."""

from __future__ import annotations

import pytest

from companion.cxbr.errors import ExpressionError, MissingFact
from companion.cxbr.expr import compile_expression

FACTS = {"in_air": True, "battery": 0.3, "altitude_m": 118.0, "light": "red", "count": 3}


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("in_air and battery < 0.5", True),
        ("not in_air or battery < 0.1", False),
        ("altitude_m >= cruise_alt_m - 3", True),
        ("0.2 < battery <= 0.3", True),
        ("0.2 < battery < 0.3", False),
        ("light == 'red' and count * 2 == 6", True),
        ("light != 'red'", False),
        ("-count + 4 == 1", True),
        ("count / 2 > 1", True),
    ],
)
def test_expressions_evaluate_over_facts_and_parameters(text, expected):
    expression = compile_expression(text, {"cruise_alt_m": 120.0})
    assert bool(expression(FACTS)) is expected


def test_parameters_are_constants_and_the_rest_are_the_facts_read():
    expression = compile_expression("in_air and altitude_m > cruise_alt_m", {"cruise_alt_m": 100.0})
    assert expression.facts == {"in_air", "altitude_m"}


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("__import__('os').system('true')", "Call is not allowed"),
        ("battery.real > 0", "Attribute is not allowed"),
        ("[x for x in range(3)]", "ListComp is not allowed"),
        ("facts['battery'] > 0", "Subscript is not allowed"),
        ("battery in (1, 2)", "comparison In is not allowed"),
        ("lambda: 1", "Lambda is not allowed"),
        ("battery <", "syntax error"),
    ],
)
def test_anything_beyond_the_whitelist_is_refused(text, reason):
    with pytest.raises(ExpressionError, match=reason):
        compile_expression(text)


def test_unknown_names_are_refused_at_compile_time_with_their_column():
    with pytest.raises(ExpressionError) as caught:
        compile_expression("in_air and batery < 0.2", known_facts={"in_air", "battery"})
    assert caught.value.column == 12
    assert "unknown fact or parameter 'batery'" in str(caught.value)


def test_a_fact_missing_at_evaluation_is_a_typed_error():
    expression = compile_expression("link_ok")
    with pytest.raises(MissingFact, match="'link_ok'"):
        expression({})
