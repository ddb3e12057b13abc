"""Running an agent on its own thread at a declared period, in the clock's time.

Thesis 3.2.2: each agent reasons on its own thread, and it can be started, stopped, suspended
and resumed from outside. :class:`AgentRunner` owns its agent; other threads reach it only
through three doors — :meth:`post_facts` (inputs, queued), control requests (queued, handled
between ticks) and the ``on_commands`` callback (outputs, called on the runner's thread) — so
nothing else is shared. Time comes from a :class:`RunnerClock`: a monotonic wall clock here, a
manual clock in tests, the autopilot's sim time in the companion. The rejected alternative, an
asyncio task, would tie the framework to one event loop; an async companion can instead call
``Agent.tick()`` from its own task, since the agent never blocks.
"""

from __future__ import annotations

import enum
import queue
import threading
import time
from collections.abc import Callable, Mapping
from typing import Protocol

from companion.cxbr.agent import FINAL_STATES, Agent
from companion.cxbr.commands import Command
from companion.cxbr.errors import ControlError
from companion.cxbr.facts import Value


class Request(enum.Enum):
    """A control request queued for the runner's thread."""

    SUSPEND = "suspend"
    RESUME = "resume"
    STEP = "step"
    STOP = "stop"


class RunnerClock(Protocol):
    """The time a runner ticks in: read it, and wait for it (waking early when ``wake`` is set)."""

    def now_s(self) -> float: ...

    def wait_until(self, time_s: float, wake: threading.Event) -> None: ...


class MonotonicClock:
    """Wall time since construction [s], from ``time.monotonic`` (for live runs)."""

    def __init__(self) -> None:
        self._start = time.monotonic()

    def now_s(self) -> float:
        return time.monotonic() - self._start

    def wait_until(self, time_s: float, wake: threading.Event) -> None:
        wake.wait(max(0.0, time_s - self.now_s()))


class ManualClock:
    """A clock that only moves when told (tests, step-locked simulation)."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._now_s = start_s
        self._moved = threading.Condition()

    def now_s(self) -> float:
        return self._now_s

    def advance(self, dt_s: float) -> None:
        """Move time forward by ``dt_s`` and wake every waiter."""
        with self._moved:
            self._now_s += dt_s
            self._moved.notify_all()

    def wait_until(self, time_s: float, wake: threading.Event) -> None:
        with self._moved:
            while self._now_s < time_s and not wake.is_set():
                self._moved.wait(0.05)  # bounded, so that a wake request is seen promptly


class AgentRunner:
    """Ticks one agent every ``period_s`` of clock time on a thread of its own."""

    def __init__(
        self,
        agent: Agent,
        clock: RunnerClock,
        period_s: float,
        on_commands: Callable[[tuple[Command, ...]], None],
    ) -> None:
        if period_s <= 0:
            raise ValueError(f"period_s must be positive, got {period_s}")
        self.agent = agent
        self.period_s = period_s
        self._clock = clock
        self._on_commands = on_commands
        self._inputs: queue.SimpleQueue[Mapping[str, Value]] = queue.SimpleQueue()
        self._requests: queue.SimpleQueue[Request] = queue.SimpleQueue()
        self._wake = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"cxbr-{agent.name}", daemon=True)
        self.error: BaseException | None = None
        self.refused: list[str] = []  # control requests refused by the agent, with the reason

    # --- the three doors -------------------------------------------------------------------

    def post_facts(self, facts: Mapping[str, Value]) -> None:
        """Queue input facts; the runner applies them, in order, before its next tick."""
        self._inputs.put(dict(facts))

    def start(self) -> None:
        """Start the agent and its thread."""
        self.agent.setup()
        self.agent.start()
        self._thread.start()

    def suspend(self) -> None:
        self._request(Request.SUSPEND)

    def resume(self) -> None:
        self._request(Request.RESUME)

    def step(self) -> None:
        """Run one tick of the suspended agent (step-by-step debugging)."""
        self._request(Request.STEP)

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop the agent, wait for the thread, and re-raise any error the agent's thread hit."""
        self._request(Request.STOP)
        self.join(timeout_s)

    def join(self, timeout_s: float | None = None) -> None:
        """Wait for the thread to end (the mission ended or ``stop``); re-raises the thread's error."""
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            raise TimeoutError(f"agent {self.agent.name!r} did not stop within {timeout_s} s")
        if self.error is not None:
            raise self.error

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    # --- the thread ------------------------------------------------------------------------

    def _request(self, request: Request) -> None:
        self._requests.put(request)
        self._wake.set()

    def _run(self) -> None:
        try:
            next_s = self._clock.now_s()
            while self.agent.state not in FINAL_STATES:
                self._handle_requests()
                if self.agent.state in FINAL_STATES:
                    break
                self._apply_inputs()
                self._emit(self.agent.tick())
                next_s = max(next_s + self.period_s, self._clock.now_s())
                self._clock.wait_until(next_s, self._wake)
                self._wake.clear()
        except BaseException as exc:  # the thread must hand its failure to whoever joins it
            self.error = exc

    def _handle_requests(self) -> None:
        while not self._requests.empty():
            request = self._requests.get()
            try:
                self._handle(request)
            except ControlError as exc:  # a request that does not fit the state: refuse, keep running
                self.refused.append(str(exc))

    def _handle(self, request: Request) -> None:
        if request is Request.STOP:
            self._emit(self.agent.stop())
        elif request is Request.SUSPEND:
            self.agent.suspend()
        elif request is Request.RESUME:
            self.agent.resume()
        elif request is Request.STEP:
            self._apply_inputs()
            self._emit(self.agent.step())

    def _apply_inputs(self) -> None:
        """Hand the agent every posted fact batch, in the order posted."""
        while not self._inputs.empty():
            self.agent.update_facts(self._inputs.get())

    def _emit(self, commands: tuple[Command, ...]) -> None:
        if commands:
            self._on_commands(commands)
