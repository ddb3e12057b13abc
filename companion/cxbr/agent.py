"""The CxBR agent: one mission, the active context chain, a fact base, an inference engine, a clock.

``tick()`` is the whole reasoning cycle, in a fixed order so that the same facts and clock always
give the same commands and trace:

1. read the clock into ``now_s``; forward-chain the engine on the facts that changed;
2. check the mission's objective (failed, then done): if decided, exit every context and end;
3. evaluate sentinels level by level from the major context down, along each level's transition
   table; the first level that switches exits its chain below, enters the new context and that
   context's default sub-contexts, and the levels below are not evaluated again this tick
   (at most one switch per tick, so a tick always terminates and every switch is traced);
4. step every context in the chain, major first, and collect their commands;
5. publish the chain, the elapsed times and the step statuses as reserved facts; return commands.

Rejected: switching until no sentinel fires within one tick (a pair of sentinels that both hold
would loop, and the contexts in between would never step); one switch per tick costs one tick
of latency per level of a cascade, a period (0.1-0.5 s) the situations it follows outlast.

The agent never sends anything and never blocks; run it from any loop, or on its own thread
with :class:`~companion.cxbr.runner.AgentRunner`. Control follows the thesis' Java framework
(3.2.2): start, stop, suspend, resume, and stepping is just calling ``tick()``.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Iterable, Mapping

from companion.cxbr.backward import Answer
from companion.cxbr.clips_engine import ClipsEngine
from companion.cxbr.commands import Command
from companion.cxbr.context import Context, ContextSet, Status, View
from companion.cxbr.engine import InferenceEngine, NoEngine
from companion.cxbr.errors import ControlError
from companion.cxbr.facts import (
    ACTIVE_CONTEXT,
    ACTIVE_SUB_CONTEXT,
    CONTEXT_ELAPSED_S,
    CONTEXT_STATUS,
    NOW_S,
    SUB_CONTEXT_ELAPSED_S,
    SUB_CONTEXT_STATUS,
    FactBase,
    Facts,
    Value,
)
from companion.cxbr.mission import Mission, Outcome
from companion.cxbr.sentinel import Sentinel
from companion.cxbr.trace import EventKind, Trace, TraceEvent

Clock = Callable[[], float]
"""Returns the current (sim) time [s]."""

Emitted = tuple[str, Command]
"""A command and the name of the context that produced it."""


class AgentState(enum.Enum):
    """Where an agent is in its life: CREATED → RUNNING ⇄ SUSPENDED → STOPPED, or DONE/FAILED."""

    CREATED = "created"
    RUNNING = "running"
    SUSPENDED = "suspended"
    STOPPED = "stopped"
    DONE = "done"
    FAILED = "failed"


FINAL_STATES = frozenset({AgentState.STOPPED, AgentState.DONE, AgentState.FAILED})
"""States an agent never leaves."""


class Agent:
    """A CxBR agent; only configures in ``__init__`` (py_trees contract), connects in ``setup``."""

    def __init__(
        self,
        name: str,
        mission: Mission,
        clock: Clock,
        engine: InferenceEngine | None = None,
        trace: Trace | None = None,
    ) -> None:
        self.name = name
        self.mission = mission
        self.trace = trace or Trace()
        self._clock = clock
        self._engine = engine or (ClipsEngine() if mission.rules else NoEngine())
        if mission.rules:
            self._engine.load(mission.rules)
        self._uses_engine = bool(self._engine.rules.rules)
        self._facts = FactBase(mission.facts)
        self._chain: list[Context] = []
        self._entered_s: list[float] = []
        self._state = AgentState.CREATED
        self._outcome: Outcome | None = None
        self._now_s = 0.0
        self._conclusions: Mapping[str, Value] = {}

    # --- control ---------------------------------------------------------------------------

    @property
    def state(self) -> AgentState:
        return self._state

    @property
    def outcome(self) -> Outcome | None:
        """How the mission ended, once the objective decided."""
        return self._outcome

    @property
    def active(self) -> tuple[str, ...]:
        """Names of the active context chain, major context first (empty before the first tick)."""
        return tuple(context.name for context in self._chain)

    @property
    def facts(self) -> Facts:
        """A read-only view of the fact base."""
        return self._facts.view

    def setup(self) -> None:
        """Call every context's ``setup`` once, before ``start``."""
        for context in _all_contexts(self.mission.contexts):
            context.setup()

    def start(self) -> None:
        """Begin reasoning: the next tick enters the mission's default contexts."""
        self._control("start", {AgentState.CREATED}, AgentState.RUNNING)

    def suspend(self) -> None:
        """Pause reasoning: ticks do nothing, the active contexts stay active."""
        self._control("suspend", {AgentState.RUNNING}, AgentState.SUSPENDED)

    def resume(self) -> None:
        """Continue reasoning where it was suspended."""
        self._control("resume", {AgentState.SUSPENDED}, AgentState.RUNNING)

    def stop(self) -> tuple[Command, ...]:
        """End reasoning for good; exits the active contexts and returns their exit commands."""
        self._control(
            "stop", {AgentState.CREATED, AgentState.RUNNING, AgentState.SUSPENDED}, AgentState.STOPPED
        )
        emitted: list[Emitted] = []
        self._exit_from(0, self._view(self._clock()), emitted)
        return self._trace_commands(emitted)

    def step(self) -> tuple[Command, ...]:
        """Step-by-step: run exactly one tick of a suspended agent, which then stays suspended."""
        self._control("step", {AgentState.SUSPENDED}, AgentState.RUNNING)
        try:
            return self.tick()
        finally:
            if self._state is AgentState.RUNNING:
                self._state = AgentState.SUSPENDED

    def _control(self, request: str, allowed: set[AgentState], target: AgentState) -> None:
        if self._state not in allowed:
            raise ControlError(request, self._state.value)
        self._now_s = self._clock()
        self._state = target
        self._record(EventKind.CONTROL, request=request, state=target.value)

    # --- inputs ----------------------------------------------------------------------------

    def update_facts(self, facts: Mapping[str, Value]) -> None:
        """Set input facts (the agent's inputs: telemetry, team state, operator requests)."""
        self._facts.update(facts)

    def retract_facts(self, names: Iterable[str]) -> None:
        """Remove input facts."""
        self._facts.retract(names)

    def ask(self, goal: str) -> Answer:
        """A backward-chaining goal query on the current facts, e.g. ``ask("(danger ?x ?y)")``."""
        return self._engine.ask(goal, self._facts.view)

    # --- the reasoning cycle ---------------------------------------------------------------

    def tick(self) -> tuple[Command, ...]:
        """One reasoning cycle (see the module docstring); returns the commands produced."""
        if self._state is not AgentState.RUNNING:
            return ()
        now_s = self._clock()
        self._now_s = now_s
        self._facts.set_reserved(NOW_S, now_s)
        if self._uses_engine:
            self._infer()
        view = self._view(now_s)
        emitted: list[Emitted] = []
        outcome = self.mission.objective.outcome(self._facts.view)
        if outcome is not None:
            self._finish(outcome, view, emitted)
        else:
            if not self._chain:
                top = self.mission.contexts
                self._enter(top.contexts[top.default], "", None, view, emitted)
            else:
                self._switch(view, emitted)
            self._step(view, emitted)
        return self._trace_commands(emitted)

    def _infer(self) -> None:
        result = self._engine.infer(self._facts.view, self._facts.take_changed())
        for rule in result.fired:
            self._record(EventKind.RULE_FIRED, rule=rule)
        before = self._conclusions
        self._conclusions = result.conclusions
        # an engine hands back the same mapping while nothing changed: the common tick costs no compare
        if result.conclusions is not before and result.conclusions != before:
            for name, value in result.conclusions.items():
                if before.get(name, _ABSENT) != value:
                    self._record(EventKind.FACT_INFERRED, fact=name, value=value)
            for name in before.keys() - result.conclusions.keys():
                self._record(EventKind.FACT_INFERRED, fact=name)
            self._facts.replace_inferred(result.conclusions)

    def _switch(self, view: View, emitted: list[Emitted]) -> None:
        facts = self._facts.view
        level_set = self.mission.contexts
        for level, active in enumerate(self._chain):
            found = level_set.next_context(active.name, facts)
            if found is not None:
                target, sentinel = found
                self._exit_from(level, view, emitted)
                self._enter(target, active.name, sentinel, view, emitted)
                return
            if active.sub_contexts is None:
                return
            level_set = active.sub_contexts

    def _enter(
        self,
        context: Context,
        origin: str,
        cause: Sentinel | None,
        view: View,
        emitted: list[Emitted],
    ) -> None:
        """Make ``context`` active at the next level, then its default sub-contexts, all the way down.

        ``origin`` is the context switched away from ("" on entry) and ``cause`` the sentinel that
        fired (None when ``context`` is entered as its level's default).
        """
        while True:
            self._chain.append(context)
            self._entered_s.append(view.now_s)
            self._record(
                EventKind.SWITCH,
                level=len(self._chain) - 1,
                **{"from": origin, "to": context.name},
                sentinel=cause.name if cause is not None else "default",
                condition=cause.source if cause is not None else "",
            )
            emitted.extend((context.name, command) for command in context.on_enter(view))
            if context.sub_contexts is None:
                break
            context, origin, cause = context.sub_contexts.contexts[context.sub_contexts.default], "", None
        self._publish_chain()

    def _exit_from(self, level: int, view: View, emitted: list[Emitted]) -> None:
        """Exit the chain from its deepest context up to ``level``."""
        while len(self._chain) > level:
            context = self._chain.pop()
            self._entered_s.pop()
            emitted.extend((context.name, command) for command in context.on_exit(view))
        self._publish_chain()

    def _step(self, view: View, emitted: list[Emitted]) -> None:
        statuses = []
        for context in self._chain:
            result = context.step(view)
            statuses.append(result.status)
            emitted.extend((context.name, command) for command in result.commands)
        facts, now_s = self._facts, view.now_s
        facts.set_reserved(CONTEXT_STATUS, statuses[0].value)
        facts.set_reserved(
            SUB_CONTEXT_STATUS, statuses[1].value if len(statuses) > 1 else Status.RUNNING.value
        )
        facts.set_reserved(CONTEXT_ELAPSED_S, now_s - self._entered_s[0])
        facts.set_reserved(
            SUB_CONTEXT_ELAPSED_S, now_s - self._entered_s[1] if len(self._entered_s) > 1 else 0.0
        )

    def _finish(self, outcome: Outcome, view: View, emitted: list[Emitted]) -> None:
        self._exit_from(0, view, emitted)
        self._outcome = outcome
        self._state = AgentState.DONE if outcome is Outcome.DONE else AgentState.FAILED
        self._record(EventKind.MISSION_END, outcome=outcome.value)

    # --- helpers ---------------------------------------------------------------------------

    def _view(self, now_s: float) -> View:
        return View(self._facts.view, now_s, self.mission.parameters, self.ask)

    def _publish_chain(self) -> None:
        chain = self._chain
        self._facts.set_reserved(ACTIVE_CONTEXT, chain[0].name if chain else "")
        self._facts.set_reserved(ACTIVE_SUB_CONTEXT, chain[1].name if len(chain) > 1 else "")

    def _trace_commands(self, emitted: list[Emitted]) -> tuple[Command, ...]:
        """Trace each emitted command with the context that produced it; return the commands."""
        for context, command in emitted:
            self._record(
                EventKind.COMMAND, context=context, command=command.describe(), fields=command.as_dict()
            )
        return tuple(command for _, command in emitted)

    def _record(self, kind: EventKind, **detail: object) -> None:
        self.trace.record(TraceEvent(self._now_s, self.name, kind, detail))


def _all_contexts(level: ContextSet) -> Iterable[Context]:
    for context in level.contexts.values():
        yield context
        if context.sub_contexts is not None:
            yield from _all_contexts(context.sub_contexts)


_ABSENT = object()
