"""Major contexts and sub-contexts: one class, one lifecycle, one sentinel mechanism per level.

A context is the behaviour for one recognised situation (thesis 2.3.3). It follows py_trees'
behaviour contract, renamed to the CxBR vocabulary of the issue:

==============  ==================  ===========================================================
py_trees        here                what it may do
==============  ==================  ===========================================================
``__init__``    ``__init__``        configure only: name, sentinels, parameters; no I/O
``setup``       ``setup``           connect what the behaviour needs, once, before the agent starts
``initialise``  ``on_enter``        reset per-activation state; may return commands
``update``      ``step``            non-blocking; returns a :class:`Step` (status + commands)
``terminate``   ``on_exit``         clean up when the agent switches away; may return commands
==============  ==================  ===========================================================

A context that has sub-contexts holds them in a :class:`ContextSet` (contexts, transition table,
default) — the same structure the mission uses for its major contexts, so sub-contexts switch by
the same sentinel mechanism one level down, and a sub-context may have sub-contexts of its own.
The rejected alternative, a separate ``SubContext`` class, would duplicate the lifecycle and
make a reusable behaviour choose its level once and for all.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from companion.cxbr.backward import Answer
from companion.cxbr.commands import Command
from companion.cxbr.errors import MissingFact, MissionError
from companion.cxbr.facts import Facts, Value
from companion.cxbr.sentinel import Sentinel


class Status(enum.Enum):
    """What a context's step reports, as py_trees' ``Status``; the agent publishes it as a fact."""

    RUNNING = "running"
    SUCCESS = "success"
    FAILURE = "failure"


@dataclass(frozen=True)
class Step:
    """The result of one ``step``: the context's status and the commands it wants sent."""

    status: Status = Status.RUNNING
    commands: tuple[Command, ...] = ()


RUNNING = Step()
"""The step of a context that keeps going and asks for nothing this tick (the default ``step``)."""


@dataclass(frozen=True)
class View:
    """What a context sees during one tick: the facts, the time, the mission parameters, goal queries.

    ``ask`` is the inference engine's backward-chaining goal query (``"(danger ?x ?y)"`` -> Answer),
    handed over as a function so that contexts do not depend on the engine's implementation.
    """

    facts: Facts
    now_s: float
    parameters: Mapping[str, Value]
    ask: Callable[[str], Answer]


class Context:
    """Base of major and sub-contexts; subclass it and override the hooks you need.

    ``sentinels`` are the context's activation rules: the agent switches to this context when one
    of them fires and the transition table lists the switch from the active context.
    """

    def __init__(
        self,
        name: str | None = None,
        sentinels: Sequence[Sentinel] = (),
        sub_contexts: ContextSet | None = None,
    ) -> None:
        self.name = name or type(self).__name__
        self.sentinels = tuple(sentinels)
        self.sub_contexts = sub_contexts

    def setup(self) -> None:
        """Connect whatever the behaviour needs (called once by ``Agent.setup``); default: nothing."""

    def on_enter(self, view: View) -> Sequence[Command]:
        """Called when the context becomes active; returns commands to send on entry."""
        return ()

    def step(self, view: View) -> Step:
        """Called once per tick while active; must not block."""
        return RUNNING

    def on_exit(self, view: View) -> Sequence[Command]:
        """Called when the agent switches away from the context (or stops)."""
        return ()

    def applies(self, facts: Facts) -> Sentinel | None:
        """The first of this context's sentinels that fires for ``facts``, or None."""
        for sentinel in self.sentinels:
            try:
                if sentinel.fires(facts):
                    return sentinel
            except MissingFact as exc:
                raise MissingFact(exc.fact, f"{exc.needed_by} of {self.name}") from None
        return None

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


@dataclass(frozen=True)
class ContextSet:
    """One level of contexts: the contexts, the transition table and the default (initial) context.

    ``transitions`` maps a context name to the ordered names it may switch to; only those are
    considered while it is active (the thesis' "focus on likely next situations"), the first whose
    sentinel fires wins, and a context never switches to itself.
    """

    contexts: Mapping[str, Context]
    transitions: Mapping[str, tuple[str, ...]]
    default: str
    candidates: Mapping[str, tuple[Context, ...]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.default not in self.contexts:
            raise MissionError(f"default context {self.default!r} is not one of {sorted(self.contexts)}")
        for name, context in self.contexts.items():
            if context.name != name:
                raise MissionError(f"context {context.name!r} is listed under the name {name!r}")
        for source, targets in self.transitions.items():
            for name in (source, *targets):
                if name not in self.contexts:
                    raise MissionError(f"transition {source!r} -> {list(targets)}: unknown context {name!r}")
            if source in targets:
                raise MissionError(f"transition {source!r} -> {source!r}: a context cannot switch to itself")
        candidates = {
            name: tuple(self.contexts[t] for t in self.transitions.get(name, ())) for name in self.contexts
        }
        object.__setattr__(self, "candidates", candidates)

    @classmethod
    def of(
        cls,
        contexts: Sequence[Context],
        transitions: Mapping[str, Sequence[str]],
        default: str | None = None,
    ) -> ContextSet:
        """Build from a list of contexts (default: the first one)."""
        if not contexts:
            raise MissionError("a context set needs at least one context")
        by_name: dict[str, Context] = {}
        for context in contexts:
            if context.name in by_name:
                raise MissionError(f"two contexts are named {context.name!r}")
            by_name[context.name] = context
        table = {source: tuple(targets) for source, targets in transitions.items()}
        return cls(by_name, table, default or contexts[0].name)

    def next_context(self, active: str, facts: Facts) -> tuple[Context, Sentinel] | None:
        """The context to switch to from ``active`` and the sentinel that fired, or None to stay."""
        for candidate in self.candidates[active]:
            sentinel = candidate.applies(facts)
            if sentinel is not None:
                return candidate, sentinel
        return None
