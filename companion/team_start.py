"""When a UAV may take off: the fact ``team_ready`` (our policy, pure).

The team's mapping time runs from its first take-off, and the companions come up one by one: on
the shared 2-core machine the six of a valley run took off over 4–7 s of sim time (9 s for four),
and the first ones then hovered at their layers until the last climbed past them
(``companion.launch_spacing``). So a UAV on the ground takes off only once every teammate of
the scenario is on the team link (its liveliness token is there: its companion has connected to
its vehicle and is about to run its mission), and the team climbs together. ``max_wait_ms``
bounds the wait (a ``BoundedWait``, as in the spacing rules), so that a teammate that never comes
up (a vehicle left in its box) does not keep the others on the ground. A UAV already in the air
(a companion restarted in flight) never waits.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from companion.bounded_wait import BoundedWait


@dataclass
class TeamStart:
    """``team_ready`` for one UAV: ``teammates`` are the scenario's other agent ids; bound in sim ms."""

    teammates: frozenset[int]
    max_wait_ms: int = 60_000

    def __post_init__(self) -> None:
        self._wait = BoundedWait(self.max_wait_ms)

    def ready(self, members: Iterable[int], in_air: bool, now_ms: int) -> bool:
        """May the UAV take off now? ``members``: the agent ids on the team link now."""
        return self._wait.passes(not in_air and not self.teammates <= set(members), now_ms)
