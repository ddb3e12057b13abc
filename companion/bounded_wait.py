"""A hold that gives way after a while: the waits of the launch and landing spacing rules (pure, sim ms)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class BoundedWait:
    """Holds while asked to, but never longer than ``max_wait_ms`` in one stretch.

    A spacing rule holds a UAV on its teammates' latest states; a stale state, or a teammate
    hovering a little off its layer, must not keep it waiting for ever.
    """

    max_wait_ms: int
    _since_ms: int | None = None

    def passes(self, hold: bool, now_ms: int) -> bool:
        """May the UAV go at ``now_ms``? ``hold``: the rule would hold it now (a stretch ends when not)."""
        if not hold:
            self._since_ms = None
            return True
        if self._since_ms is None:
            self._since_ms = now_ms
        return now_ms - self._since_ms >= self.max_wait_ms
