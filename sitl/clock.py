"""The SITL's one simulation clock: fixed steps of sim time, paced against wall time at S×.

Sim time advances only by whole physics steps (``now_s = steps × dt_s``, no float drift), so
every rate in the world process is a whole number of steps and a run without pacing is
deterministic. Pacing sleeps just enough to hold ``speedup`` × wall time; when the machine
cannot keep up, the clock runs flat out and *re-anchors* instead of trying to catch up with a
burst, and it measures the factor it really achieved so the world can report it. The
rejected alternative, a sim clock derived from wall time (``now = S × wall``), makes the
number of physics steps per second depend on machine load and every run different.

Wall time is injected (``wall_s`` and ``sleep`` callables), as STYLE.md asks; it is used for
pacing and for the things real clients time in wall seconds (heartbeats, protocol retries).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

MIN_SLEEP_S = 0.001  # shorter sleeps cost more than they hold; accumulate instead
MAX_LAG_S = 0.25  # behind by more than this (wall) -> give up catching up, re-anchor
FACTOR_WINDOW_S = 2.0  # wall seconds over which the real factor is measured
BEHIND_FRACTION = 0.8  # a window below this share of the speed-up counts as behind
BACK_FRACTION = 0.95  # ... and one at or above this share as back to speed (hysteresis)


@dataclass(frozen=True)
class PaceReport:
    """The speed the clock really held over the last window (``real_factor`` sim s per wall s)."""

    sim_s: float
    wall_s: float
    real_factor: float
    behind: bool  # True when the requested speed-up was not reached
    dropped_wall_s: float = 0.0  # lag given up in the window (re-anchored), never made up


class SimClock:
    """Sim time in fixed steps of ``dt_s``; ``speedup = math.inf`` runs flat out (lock-step)."""

    def __init__(
        self,
        dt_s: float,
        speedup: float,
        wall_s: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not dt_s > 0:
            raise ValueError(f"SimClock: dt_s must be > 0, got {dt_s!r}")
        if not speedup > 0:
            raise ValueError(f"SimClock: speedup must be > 0 (math.inf = flat out), got {speedup!r}")
        self.dt_s = dt_s
        self.speedup = speedup
        self.wall_s = wall_s
        self._sleep = sleep
        self._steps = 0
        self._anchor_wall_s = wall_s()
        self._anchor_sim_s = 0.0
        self._window_wall_s = self._anchor_wall_s
        self._window_sim_s = 0.0
        self._window_dropped_s = 0.0
        self.dropped_wall_s = 0.0  # all lag given up since start: wall time the run's factor lost for good

    @property
    def now_s(self) -> float:
        """Sim seconds since start."""
        return self._steps * self.dt_s

    @property
    def steps(self) -> int:
        return self._steps

    @property
    def paced(self) -> bool:
        return math.isfinite(self.speedup)

    def anchor(self) -> None:
        """Pace from now on: wall time spent before (building the world, a pause between runs) is
        not made up. Anchored at construction only, a world whose start took less than
        ``MAX_LAG_S`` caught up with its own construction in a burst faster than its speed-up."""
        self._anchor_wall_s = self._window_wall_s = self.wall_s()
        self._anchor_sim_s = self._window_sim_s = self.now_s

    def advance(self) -> None:
        """One physics step of sim time."""
        self._steps += 1

    def pace(self) -> None:
        """Sleep until wall time catches up with sim time at the requested speed-up."""
        if not self.paced:
            return
        target_wall_s = self._anchor_wall_s + (self.now_s - self._anchor_sim_s) / self.speedup
        ahead_s = target_wall_s - self.wall_s()
        if ahead_s >= MIN_SLEEP_S:
            self._sleep(ahead_s)
        elif ahead_s < -MAX_LAG_S:
            self._window_dropped_s -= ahead_s
            self.dropped_wall_s -= ahead_s
            self._anchor_wall_s = self.wall_s()
            self._anchor_sim_s = self.now_s

    def report(self) -> PaceReport | None:
        """Once per window of wall time: the factor really achieved in it (else None)."""
        wall_now_s = self.wall_s()
        elapsed_wall_s = wall_now_s - self._window_wall_s
        if elapsed_wall_s < FACTOR_WINDOW_S:
            return None
        elapsed_sim_s = self.now_s - self._window_sim_s
        factor = elapsed_sim_s / elapsed_wall_s
        behind = self.paced and factor < BEHIND_FRACTION * self.speedup
        dropped_s, self._window_dropped_s = self._window_dropped_s, 0.0
        self._window_wall_s, self._window_sim_s = wall_now_s, self.now_s
        return PaceReport(elapsed_sim_s, elapsed_wall_s, factor, behind, dropped_s)
