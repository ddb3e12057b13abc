"""The trace: the thesis' debug facility, as structured events and readable log lines.

Every context switch, fired rule, inferred fact, emitted command, control request and the
mission's end is one :class:`TraceEvent` stamped with the agent's clock (sim time). Events go
to a bounded in-memory buffer (the ground station drains it) and to an optional sink, e.g.
:func:`log_sink` for Python logging. Events are only made when something happens, so a quiet
tick costs nothing. The rejected alternative, formatted strings only, would make the ground
station parse log lines back into data.
"""

from __future__ import annotations

import enum
import logging
import threading
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any


class EventKind(enum.Enum):
    """What happened."""

    SWITCH = "switch"  # a context became active (detail: level, from, to, sentinel, condition)
    RULE_FIRED = "rule"  # the inference engine fired a rule (detail: rule)
    FACT_INFERRED = "fact"  # a conclusion appeared, changed or was withdrawn (detail: fact, value)
    COMMAND = "command"  # a context emitted a command (detail: context, command, fields)
    CONTROL = "control"  # start, stop, suspend, resume (detail: request, state)
    MISSION_END = "end"  # the objective rule decided (detail: outcome)


@dataclass(frozen=True)
class TraceEvent:
    """One event: sim time [s], the agent's name, the kind, and kind-specific detail."""

    time_s: float
    agent: str
    kind: EventKind
    detail: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "detail", MappingProxyType(dict(self.detail)))

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready dict: ``{"time_s", "agent", "kind", **detail}``."""
        return {"time_s": self.time_s, "agent": self.agent, "kind": self.kind.value, **self.detail}

    def log_line(self) -> str:
        """``t=12.300 uav1 switch Launch -> Explore [level 0, sentinel at_cruise]`` and similar."""
        d = self.detail
        if self.kind is EventKind.SWITCH:
            text = f"{d['from'] or '-'} -> {d['to']} [level {d['level']}, sentinel {d['sentinel']}]"
        elif self.kind is EventKind.RULE_FIRED:
            text = d["rule"]
        elif self.kind is EventKind.FACT_INFERRED:
            text = f"{d['fact']} = {d['value']!r}" if "value" in d else f"{d['fact']} withdrawn"
        elif self.kind is EventKind.COMMAND:
            text = f"{d['context']}: {d['command']}"
        elif self.kind is EventKind.CONTROL:
            text = f"{d['request']} -> {d['state']}"
        else:
            text = d["outcome"]
        return f"t={self.time_s:.3f} {self.agent} {self.kind.value} {text}"


Sink = Callable[[TraceEvent], None]


class Trace:
    """A bounded buffer of events plus an optional sink called for each event.

    The agent's thread records and another thread (a ground-station link) may drain, hence the lock.
    """

    def __init__(self, capacity: int = 10_000, sink: Sink | None = None) -> None:
        self._events: deque[TraceEvent] = deque(maxlen=capacity)
        self._sink = sink
        self._lock = threading.Lock()

    def record(self, event: TraceEvent) -> None:
        with self._lock:
            self._events.append(event)
        if self._sink is not None:
            self._sink(event)

    def events(self) -> tuple[TraceEvent, ...]:
        """Every buffered event, oldest first."""
        with self._lock:
            return tuple(self._events)

    def drain(self) -> tuple[TraceEvent, ...]:
        """Every buffered event, oldest first, emptying the buffer."""
        with self._lock:
            events = tuple(self._events)
            self._events.clear()
        return events


def log_sink(logger: logging.Logger, level: int = logging.INFO) -> Sink:
    """A sink that writes each event's log line to ``logger``."""

    def write(event: TraceEvent) -> None:
        logger.log(level, event.log_line())

    return write
