"""The agent's fact base: named scalar facts, as the companion observes or the engine infers them.

A fact is ``name -> value`` with a value that is a bool, a number, a string or a tuple of those
(an inferred fact with several fields or several instances). This flat form is what the companion
naturally produces from telemetry (``battery=0.31``, ``in_air=True``) and what sentinel predicates
read fastest: a dict look-up. The inference engine mirrors the facts its rules mention as ordered
CLIPS facts ``(name value)`` (``clips_engine.py``). The rejected alternative, CLIPS templates as
the only store, would make every Python sentinel a call into CLIPS.

Three kinds of fact share the one namespace: *input* facts (set by whoever feeds the agent),
*inferred* facts (replaced as a whole after each inference run) and *reserved* facts the agent
itself keeps (:data:`RESERVED_FACTS`). A name belongs to one kind only.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from types import MappingProxyType

from companion.cxbr.errors import FactError

Scalar = bool | int | float | str
Value = Scalar | tuple["Value", ...]
Facts = Mapping[str, Value]
"""The read-only view sentinels and contexts receive."""

FACT_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

NOW_S = "now_s"
ACTIVE_CONTEXT = "active_context"
ACTIVE_SUB_CONTEXT = "active_sub_context"
CONTEXT_STATUS = "context_status"
SUB_CONTEXT_STATUS = "sub_context_status"
CONTEXT_ELAPSED_S = "context_elapsed_s"
SUB_CONTEXT_ELAPSED_S = "sub_context_elapsed_s"
RESERVED_FACTS: Mapping[str, Value] = MappingProxyType(
    {
        NOW_S: 0.0,  # agent clock at the current tick [s]
        ACTIVE_CONTEXT: "",  # name of the active major context
        ACTIVE_SUB_CONTEXT: "",  # name of the active sub-context, "" when none
        CONTEXT_STATUS: "running",  # Status value the major context's last step returned
        SUB_CONTEXT_STATUS: "running",  # Status value the sub-context's last step returned
        CONTEXT_ELAPSED_S: 0.0,  # time since the major context was entered [s]
        SUB_CONTEXT_ELAPSED_S: 0.0,  # time since the sub-context was entered [s]
    }
)
"""Facts the agent keeps itself, so that sentinels can read the agent's own situation."""


def check_fact_name(name: str) -> str:
    """Return ``name`` if it is a valid fact name (an identifier usable in CLIPS and expressions)."""
    if not isinstance(name, str) or not FACT_NAME.match(name):
        raise FactError(f"fact name {name!r} is not an identifier ([A-Za-z_][A-Za-z0-9_]*)")
    return name


def check_value(name: str, value: object) -> Value:
    """Return ``value`` if a fact can hold it: bool, int, float, str or a tuple of those."""
    if isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, tuple):
        for item in value:
            check_value(name, item)
        return value
    raise FactError(f"fact {name!r}: value {value!r} is not a bool, number, string or tuple")


class FactBase:
    """The mutable store behind an agent; only the agent's own thread touches it.

    ``changed`` collects the names written since the inference engine last read them, so that the
    engine mirrors only what moved.
    """

    def __init__(self, initial: Mapping[str, Value] | None = None) -> None:
        self._values: dict[str, Value] = dict(RESERVED_FACTS)
        self._inferred: set[str] = set()
        self.view: Facts = MappingProxyType(self._values)
        self.changed: set[str] = set(self._values)
        if initial:
            self.update(initial)

    def update(self, facts: Mapping[str, Value]) -> None:
        """Set input facts; reserved and inferred names are refused (they have one owner each)."""
        for name, value in facts.items():
            check_fact_name(name)
            if name in RESERVED_FACTS:
                raise FactError(f"fact {name!r} is reserved for the agent")
            if name in self._inferred:
                raise FactError(f"fact {name!r} is inferred by the engine; it cannot also be an input")
            self._set(name, check_value(name, value))

    def retract(self, names: Iterable[str]) -> None:
        """Remove input facts (a missing name is ignored: retracting is idempotent)."""
        for name in names:
            if name in RESERVED_FACTS or name in self._inferred:
                raise FactError(f"fact {name!r} is not an input fact")
            if self._values.pop(name, None) is not None:
                self.changed.add(name)

    def take_changed(self) -> tuple[str, ...]:
        """The names written since the last call (what the engine must mirror); empties ``changed``."""
        changed = tuple(self.changed)
        self.changed.clear()
        return changed

    def set_reserved(self, name: str, value: Value) -> None:
        """Write one of :data:`RESERVED_FACTS` (the agent's own bookkeeping)."""
        self._set(name, value)

    def replace_inferred(self, inferred: Mapping[str, Value]) -> None:
        """Swap the engine's previous conclusions for ``inferred`` (truth maintenance by replacement)."""
        for name in self._inferred - inferred.keys():
            del self._values[name]
            self.changed.add(name)
        for name, value in inferred.items():
            if name in RESERVED_FACTS:
                raise FactError(f"the engine inferred the reserved fact {name!r}")
            self._set(name, value)
        self._inferred = set(inferred)

    def _set(self, name: str, value: Value) -> None:
        old = self._values.get(name, _ABSENT)
        if type(old) is not type(value) or old != value:
            self._values[name] = value
            self.changed.add(name)


_ABSENT = object()
