"""The mission context: the agent's objective, its major contexts and their transition table.

Thesis 2.3.3.3: a mission is mutually exclusive (one per agent), its objective is a simple
if-then rule, and it is set up with its major contexts and transition tables before it starts.
A :class:`Mission` holds context *instances*, which keep per-activation state, so build one per
agent (a function in code, ``MissionSpec.build()`` for a file); nothing is shared between agents.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from companion.cxbr.context import ContextSet
from companion.cxbr.errors import MissionError
from companion.cxbr.facts import RESERVED_FACTS, Value, check_fact_name, check_value
from companion.cxbr.sentinel import Sentinel


class Outcome(enum.Enum):
    """How a mission ended, as its objective rule decided."""

    DONE = "done"
    FAILED = "failed"


@dataclass(frozen=True)
class Objective:
    """The mission's end rule: ``done`` reached the objective, ``failed`` can no longer reach it.

    ``failed`` is checked first, so a vehicle lost at the moment it finishes counts as failed.
    """

    done: Sentinel
    failed: Sentinel | None = None

    def outcome(self, facts: Mapping[str, Value]) -> Outcome | None:
        """The outcome these facts decide, or None while the mission goes on."""
        if self.failed is not None and self.failed.fires(facts):
            return Outcome.FAILED
        if self.done.fires(facts):
            return Outcome.DONE
        return None


@dataclass(frozen=True)
class Mission:
    """One agent's mission context.

    ``facts`` are the input facts the mission reads, with their start values (the contract with
    whoever feeds the agent); ``parameters`` are constants its behaviours and sentinels use;
    ``rules`` is the inference engine's rule base in the CLIPS subset of ``rules.py``.
    """

    name: str
    contexts: ContextSet
    objective: Objective
    facts: Mapping[str, Value] = field(default_factory=dict)
    parameters: Mapping[str, Value] = field(default_factory=dict)
    rules: str = ""

    def __post_init__(self) -> None:
        for name, value in self.facts.items():
            check_fact_name(name)
            check_value(name, value)
            if name in RESERVED_FACTS:
                raise MissionError(f"mission {self.name!r}: fact {name!r} is reserved for the agent")
        object.__setattr__(self, "facts", MappingProxyType(dict(self.facts)))
        object.__setattr__(self, "parameters", MappingProxyType(dict(self.parameters)))
