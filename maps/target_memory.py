"""Lane segments an agent keeps going back and forth between: given up for a while.

``team_mapping.decide`` is memoryless but for the standing claim, and a coverage helper judges a
segment reachable by its detour over the straight line from where the UAV stands. Behind a
mountain two pending segments at the two ends of a lane were each in turn acceptable from where
the other one's route had led it (valley, 2 agents, a teammate lost): the survivor flew between
them for 4,700 s at 80 % mapped and never swept the rest of the block. A normal sweep moves on
along its order and does not come back to a segment it left, so a segment chosen again after the
agent left it for another or for a clean-up, ``returns_to_shun`` times, is *shunned*: ``decide`` skips it for
``shun_ms``, and what is left of it falls to the clean-up.

The memory also keeps the segment chosen last (``front``): ``decide`` resumes the sweep from its
lane when a clean-up's claim lies in a lane the sweep had passed.

Pure bookkeeping on sim time; one memory per agent (the companion's planner, the headless
simulator's agent).
"""

from __future__ import annotations

from dataclasses import dataclass, field

Target = tuple[int, int]  # (lane, segment)


@dataclass
class TargetMemory:
    """Which coverage targets were left, how often they were chosen again, which are shunned till when."""

    returns_to_shun: int = 2
    shun_ms: int = 600_000
    _held: Target | None = None
    _left_held: bool = False  # a clean-up was chosen since the held segment
    _returns: dict[Target, tuple[int, int]] = field(default_factory=dict)  # -> (returns, first left [ms])
    _shunned_until_ms: dict[Target, int] = field(default_factory=dict)

    def chose(self, target: Target | None, now_ms: int) -> None:
        """A GO decision at ``now_ms`` aimed at ``target`` (``None``: not a lane segment, e.g. a clean-up).

        A clean-up leaves the held segment as another segment does: choosing it again afterwards is a
        return. Without that, a UAV alone on valley went between a lane's first segment and a pocket
        beside it for 8,000 s, each goal seen and neither's unknown cells in sight from it (a lane
        run of 600 m, checks every 0.8 s); a sweep that moves on chooses a new segment after a
        clean-up, and that is no return.
        """
        if target is None:
            self._left_held = self._held is not None
            return
        if target == self._held and not self._left_held:
            return
        self._left_held = False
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
        """The lane segment chosen last (a clean-up since does not change it): where the sweep stands."""
        return self._held

    def shunned(self, now_ms: int) -> frozenset[Target]:
        """The targets ``decide`` should skip at ``now_ms``."""
        return frozenset(target for target, until_ms in self._shunned_until_ms.items() if now_ms < until_ms)

    def _forget_old(self, now_ms: int) -> None:
        self._returns = {target: entry for target, entry in self._returns.items()
                         if now_ms - entry[1] < self.shun_ms}
        self._shunned_until_ms = {target: until for target, until in self._shunned_until_ms.items()
                                  if now_ms < until}


__all__ = ["Target", "TargetMemory"]
