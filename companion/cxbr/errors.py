"""Typed errors of the CxBR framework, each carrying the context a reader needs to fix the cause.

One small hierarchy under :class:`CxbrError` so that a companion loop can catch the framework's
errors narrowly (STYLE.md, habit 10) without catching programming errors such as ``TypeError``.
"""

from __future__ import annotations


class CxbrError(Exception):
    """Base of every error the CxBR framework raises on purpose."""


class ExpressionError(CxbrError):
    """A sentinel expression does not parse or uses something the safe language does not allow."""

    def __init__(self, text: str, column: int, reason: str) -> None:
        super().__init__(f"{reason} in expression {text!r} at column {column}")
        self.text = text
        self.column = column
        self.reason = reason


class FactError(CxbrError, ValueError):
    """A fact name or value the fact base cannot hold, or a write to a fact another owner keeps."""


class MissingFact(CxbrError):
    """A sentinel or rule needs a fact that the fact base does not hold."""

    def __init__(self, fact: str, needed_by: str = "") -> None:
        where = f" (needed by {needed_by})" if needed_by else ""
        super().__init__(f"fact {fact!r} is not in the fact base{where}")
        self.fact = fact
        self.needed_by = needed_by


class RuleSyntaxError(CxbrError):
    """A rule is not valid in the CLIPS subset the engine accepts (see ``rules.py``).

    ``position`` is the character offset in the parsed text (of the bad token, or of the bad
    rule's opening parenthesis), None when the error is not about one place in a text.
    """

    def __init__(self, reason: str, rule: str = "", position: int | None = None) -> None:
        parts = [reason]
        if rule:
            parts.append(f"in rule {rule!r}")
        if position is not None:
            parts.append(f"at character {position}")
        super().__init__(" ".join(parts))
        self.reason = reason
        self.rule = rule
        self.position = position


class InferenceError(CxbrError):
    """The inference engine could not take the agent's facts in (CLIPS refused to mirror them)."""


class MissionError(CxbrError):
    """A mission built in code is inconsistent: unknown context, bad transition, missing default."""


class ControlError(CxbrError):
    """An agent control request (start, stop, suspend, resume, step) does not fit the agent's state."""

    def __init__(self, request: str, state: str) -> None:
        super().__init__(f"cannot {request} an agent that is {state}")
        self.request = request
        self.state = state


class MissionFileError(CxbrError):
    """A declarative mission file is wrong; the message names the file, the line and the element."""

    def __init__(self, path: str, line: int, element: str, reason: str) -> None:
        super().__init__(f"{path}:{line}: {element}: {reason}")
        self.path = path
        self.line = line
        self.element = element
        self.reason = reason
