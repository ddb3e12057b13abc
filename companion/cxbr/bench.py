"""Benchmark: one agent tick with 10 contexts and 50 facts (target: median <= 0.2 ms).

Two variants of the same mission, so the cost of CLIPS in the tick path is measured, not guessed:

* ``tick_ms``: Python sentinels only (safe expressions), the fast path;
* ``tick_clips_ms``: the same plus a CLIPS rule base of 5 rules that read facts changing every tick
  (each tick mirrors them into CLIPS and runs it), with a sentinel on an inferred fact.

Each tick first receives 5 changed input facts (as telemetry would), and every 10th tick a
sentinel fires and the agent switches, so switching is in the figure too. Times are wall time
per ``tick()`` (``time.perf_counter``), medians and 90th percentiles over ``--ticks`` ticks.
Prints one JSON object: ``{"tick_ms", "tick_p90_ms", "tick_clips_ms", "tick_clips_p90_ms", ...}``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Sequence

from companion.cxbr.agent import Agent
from companion.cxbr.context import Context, ContextSet, Step, View
from companion.cxbr.mission import Mission, Objective
from companion.cxbr.sentinel import Sentinel

MAJOR_CONTEXTS = 8  # one of them (M3) has 2 sub-contexts: 10 contexts in all
FACTS = 50
CHANGED_PER_TICK = 5
RULES = "\n".join(
    f"(defrule r{i} (f{i} ?v) (test (> ?v 0.5)) => (assert (high{i} TRUE)))" for i in range(CHANGED_PER_TICK)
)


class Worker(Context):
    """A context that reads two facts and returns no command (the work a context does is not timed)."""

    def step(self, view: View) -> Step:
        view.facts["f10"]
        view.facts["f11"]
        return Step()


def build_mission(with_rules: bool) -> Mission:
    facts = {f"f{i}": 0.0 for i in range(FACTS - 1)} | {"phase": 0}  # 50 input facts
    majors = []
    for index in range(MAJOR_CONTEXTS):
        sentinels = [
            Sentinel.expression(f"to{index}", f"phase == {index} and f20 < 2.0", known_facts=facts),
            Sentinel.expression(
                f"alt{index}", f"f21 > 100 and f22 > 100 and phase == {index}", known_facts=facts
            ),
        ]
        sub = None
        if index == 3:
            sub = ContextSet.of(
                [Worker("S0"), Worker("S1", [Sentinel.expression("s1", "f12 > 0.5", known_facts=facts)])],
                {"S0": ["S1"], "S1": ["S0"]},
            )
        majors.append(Worker(f"M{index}", sentinels, sub))
    if with_rules:
        majors[7] = Worker("M7", [Sentinel.inferred("hot", "high0"), *majors[7].sentinels])
    transitions = {
        f"M{i}": [f"M{(i + k) % MAJOR_CONTEXTS}" for k in (1, 2, 3)] for i in range(MAJOR_CONTEXTS)
    }
    return Mission(
        "bench",
        ContextSet.of(majors, transitions),
        Objective(done=Sentinel.expression("never", "phase > 1000", known_facts=facts)),
        facts=facts,
        rules=RULES if with_rules else "",
    )


def count_contexts(level: ContextSet) -> int:
    """Contexts at ``level`` and every level below it."""
    return sum(1 + (count_contexts(c.sub_contexts) if c.sub_contexts else 0) for c in level.contexts.values())


def time_ticks(with_rules: bool, ticks: int) -> list[float]:
    """Per-tick wall times [ms]."""
    now = [0.0]
    agent = Agent("bench", build_mission(with_rules), lambda: now[0])
    agent.start()
    agent.tick()
    durations = []
    for tick in range(ticks):
        now[0] += 0.1
        value = (tick % 7) / 7.0
        agent.update_facts({f"f{i}": value + i for i in range(CHANGED_PER_TICK - 1)} | {"f12": value})
        if tick % 10 == 0:
            agent.update_facts({"phase": (tick // 10) % MAJOR_CONTEXTS})
        start = time.perf_counter()
        agent.tick()
        durations.append((time.perf_counter() - start) * 1e3)
    return durations


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="skyscout bench cxbr", description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=5000, help="ticks to time per variant (default 5000)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    python_ms = time_ticks(False, args.ticks)
    clips_ms = time_ticks(True, args.ticks)
    measured = build_mission(with_rules=False)
    result = {
        "tick_ms": round(statistics.median(python_ms), 4),
        "tick_p90_ms": round(statistics.quantiles(python_ms, n=10)[-1], 4),
        "tick_clips_ms": round(statistics.median(clips_ms), 4),
        "tick_clips_p90_ms": round(statistics.quantiles(clips_ms, n=10)[-1], 4),
        "contexts": count_contexts(measured.contexts),
        "facts": len(measured.facts),
        "changed_facts_per_tick": CHANGED_PER_TICK,
        "ticks": args.ticks,
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
