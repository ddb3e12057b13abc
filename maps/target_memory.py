"""Lane segments an agent keeps going back and forth between: given up for a while.

``team_mapping.decide`` is memoryless but for the standing claim, and a coverage helper judges a
segment reachable by its detour over the straight line from where the UAV stands. Behind a
mountain two pending segments at the two ends of a lane were each in turn acceptable from where
the other one's route had led it (valley, 2 agents, a teammate lost): the survivor flew between
them for 4,700 s at 80 % mapped and never swept the rest of the block. A normal sweep moves on
along its order and does not come back to a segment it left, so a segment chosen again after the
agent left it for another or for a clean-up, ``returns_to_shun`` times, is *shunned*: ``decide`` skips it for
``shun_ms``, and what is left of it falls to the clean-up. So is a held segment whose path has grown
by more than ``pursuit_slack_m`` over the shortest it had while held: each re-plan found the way
pushed back (past valley's west ridge a UAV 80 m from a segment held it while its path, through a
gap in the ridge's walls, grew to 1.7 km and the UAV flew 850 m along the ridge; 4 agents).

The memory also keeps where the sweep stands (``front``): the lane chosen last and, of the segments
chosen in it since the agent came to it, the one farthest from where it came. ``decide`` resumes
the sweep from that lane when a clean-up's claim lies in a lane the sweep had passed, and counts
the lane's segments behind that one as passed.

Pure bookkeeping on sim time; one memory per agent (the companion's planner, the headless
simulator's agent).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

Target = tuple[int, int]  # (lane, segment)


@dataclass
class TargetMemory:
    """Which coverage targets were left, how often they were chosen again, which are shunned till when."""

    returns_to_shun: int = 2
    shun_ms: int = 600_000
    pursuit_slack_m: float = 250.0
    _held: Target | None = None
    _held_cost_m: float = math.inf  # the shortest path cost the held segment had while held
    _lane_entry: Target | None = None  # the first segment chosen in the front's lane
    _front: Target | None = None
    _left_held: bool = False  # a clean-up was chosen since the held segment
    _returns: dict[Target, tuple[int, int]] = field(default_factory=dict)  # -> (returns, first left [ms])
    _shunned_until_ms: dict[Target, int] = field(default_factory=dict)

    def chose(self, target: Target | None, now_ms: int, path_cost_m: float = 0.0) -> None:
        """A GO decision at ``now_ms`` aimed at ``target`` (``None``: not a lane segment, e.g. a clean-up)
        along a path costing ``path_cost_m``.

        A clean-up leaves the held segment as another segment does: choosing it again afterwards is a
        return. Without that, a UAV alone on valley went between a lane's first segment and a pocket
        beside it for 8,000 s, each goal seen and neither's unknown cells in sight from it (a lane
        run of 600 m, checks every 0.8 s); a sweep that moves on chooses a new segment after a
        clean-up, and that is no return.
        """
        if target is None:
            self._left_held = self._held is not None
            return
        self._advance_front(target)
        if target == self._held and not self._left_held:
            if path_cost_m > self._held_cost_m + self.pursuit_slack_m:
                self._shunned_until_ms[target] = now_ms + self.shun_ms
            self._held_cost_m = min(self._held_cost_m, path_cost_m)
            return
        self._left_held = False
        self._held_cost_m = path_cost_m
        self._forget_old(now_ms)
        if self._held is not None and self._held not in self._returns:
            self._returns[self._held] = (0, now_ms)
        if target in self._returns:
            returns, first_ms = self._returns[target]
            if returns + 1 >= self.returns_to_shun:
                self._shunned_until_ms[target] = now_ms + self.shun_ms
                del self._returns[target]
            else:
                self._returns[target] = (returns + 1, first_ms)
        self._held = target

    @property
    def front(self) -> Target | None:
        """Where the sweep stands: the lane chosen last (a clean-up since does not change it) and the
        segment chosen in it farthest from where the agent came to it.

        Farthest, not last: past a ridge each re-plan chose the segment just behind the last one,
        and the UAV walked back along the ridge's far side (valley, 4 agents: 700 m, and 1 km back,
        for cells the next lane sees).
        """
        return self._front

    def _advance_front(self, target: Target) -> None:
        if self._front is None or target[0] != self._front[0]:
            self._lane_entry = self._front = target
        elif abs(target[1] - self._lane_entry[1]) > abs(self._front[1] - self._lane_entry[1]):
            self._front = target

    def shunned(self, now_ms: int) -> frozenset[Target]:
        """The targets ``decide`` should skip at ``now_ms``."""
        return frozenset(target for target, until_ms in self._shunned_until_ms.items() if now_ms < until_ms)

    def _forget_old(self, now_ms: int) -> None:
        self._returns = {target: entry for target, entry in self._returns.items()
                         if now_ms - entry[1] < self.shun_ms}
        self._shunned_until_ms = {target: until for target, until in self._shunned_until_ms.items()
                                  if now_ms < until}


__all__ = ["Target", "TargetMemory"]
