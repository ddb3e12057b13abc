"""An agent on its own thread: ticks at its period in clock time; start, suspend, step, resume, stop."""

from __future__ import annotations

import json
import queue
import threading
import time

import pytest

from companion.cxbr import bench
from companion.cxbr.agent import Agent, AgentState
from companion.cxbr.runner import AgentRunner, ManualClock, MonotonicClock
from companion.missions.mapping import Arm, HoldPosition, SelectFrontier, Takeoff, load_mapping_mission

CRUISE = {"armed": True, "in_air": True, "altitude_m": 120.0}
WAIT_S = 5.0


class Outbox:
    """Collects command batches from the runner's thread."""

    def __init__(self) -> None:
        self.batches: queue.Queue = queue.Queue()

    def __call__(self, commands) -> None:
        self.batches.put((threading.current_thread().name, commands))

    def next(self):
        return self.batches.get(timeout=WAIT_S)

    def empty_after(self, clock: ManualClock, dt_s: float) -> bool:
        clock.advance(dt_s)
        try:
            self.batches.get(timeout=0.3)
        except queue.Empty:
            return True
        return False


class CountingAgent(Agent):
    """The mapping agent, counting its ticks (the mission emits nothing on most of them)."""

    ticks = 0

    def tick(self):
        self.ticks += 1
        return super().tick()


def make(clock) -> tuple[AgentRunner, Outbox]:
    outbox = Outbox()
    agent = CountingAgent("uav7", load_mapping_mission().build(), clock.now_s)
    agent.update_facts({"team_ready": True})
    return AgentRunner(agent, clock, period_s=0.5, on_commands=outbox), outbox


def launch(runner: AgentRunner, outbox: Outbox, clock: ManualClock):
    """Start the runner and return its take-off batch: its first tick enters Preflight, the next leaves it."""
    runner.start()
    clock.advance(0.5)
    return outbox.next()


def test_runner_ticks_on_its_own_thread_and_takes_inputs_through_its_queue():
    clock = ManualClock()
    runner, outbox = make(clock)
    thread, commands = launch(runner, outbox, clock)
    try:
        assert thread == "cxbr-uav7" and commands == (Arm(), Takeoff(alt_m=120.0))
        runner.post_facts(CRUISE)
        clock.advance(0.5)
        assert outbox.next()[1] == (SelectFrontier(),)
        assert runner.agent.active == ("Explore", "SelectFrontier")
    finally:
        runner.stop()
    assert runner.agent.state is AgentState.STOPPED
    assert not runner.alive


def test_suspend_step_resume_from_another_thread():
    clock = ManualClock()
    runner, outbox = make(clock)
    launch(runner, outbox, clock)
    try:
        runner.suspend()
        runner.post_facts(CRUISE)
        assert outbox.empty_after(clock, 2.0)  # suspended: no tick acts on the new facts
        runner.step()
        assert outbox.next()[1] == (SelectFrontier(),)
        assert runner.agent.state is AgentState.SUSPENDED
        runner.post_facts({"frontier_available": False})
        runner.resume()
        clock.advance(0.5)
        assert HoldPosition() in outbox.next()[1]
    finally:
        runner.stop()
    assert runner.refused == []


def test_a_request_that_does_not_fit_is_refused_without_killing_the_agent():
    clock = ManualClock()
    runner, outbox = make(clock)
    launch(runner, outbox, clock)
    try:
        runner.resume()  # not suspended
        runner.post_facts(CRUISE)
        clock.advance(0.5)
        assert outbox.next()[1] == (SelectFrontier(),)
    finally:
        runner.stop()
    assert runner.refused == ["cannot resume an agent that is running"]


def test_an_error_on_the_agents_thread_is_raised_to_whoever_joins():
    clock = ManualClock()
    runner, outbox = make(clock)
    launch(runner, outbox, clock)
    runner.post_facts({"active_context": "Done"})  # reserved: the fact base refuses it
    clock.advance(0.5)
    with pytest.raises(ValueError, match="reserved"):
        runner.join(WAIT_S)


def test_the_wall_clock_runner_keeps_its_period():
    clock = MonotonicClock()
    runner, outbox = make(clock)
    runner.start()
    outbox.next()
    started_s = time.monotonic()
    threading.Event().wait(1.2)
    runner.stop()
    elapsed_s = time.monotonic() - started_s
    assert 2 <= runner.agent.ticks <= 2 + elapsed_s / 0.5  # one per 0.5 s (late under load), not busy


def test_bench_prints_json_with_tick_ms(capsys):
    assert bench.main(["--ticks", "200"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["contexts"] == 10 and result["facts"] == 50
    assert 0 < result["tick_ms"] < 5.0 and 0 < result["tick_clips_ms"] < 20.0
