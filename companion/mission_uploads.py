"""How long a mission upload takes in sim time, and what the vehicle flies meanwhile (pure).

A route is uploaded as a new mission (MISSION_COUNT, one MISSION_REQUEST_INT and MISSION_ITEM_INT
per item, MISSION_ACK), and the vehicle flies on along the old one until the autopilot has it all.
PX4 then starts the new mission at its first item, as the SITL does: a first waypoint the vehicle
passed during the upload is flown back to. Against the SITL on UDP an upload takes 0.3 s sim on
average and 0.8 s at the longest (valley, 6 agents at 12x on a loaded machine, 175-331 uploads per
UAV: the vehicle was past the first waypoint once in 1,456), less than the lanes' 30 m between
waypoints at 10 m/s. A telemetry radio is slower: a dozen items and their requests at 57,600 baud,
with a radio's round trips, take about a second, and a companion driving a real PX4 over one
would have its UAV turn back for a waypoint 10 m behind.

So the executor measures each upload (``UploadTimes``) and the planner starts a route on a
straight stretch past what the vehicle flies in the longest recent one
(``MappingPlanner.route_ahead``'s ``lead_m``).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

RECENT_UPLOADS = 5
"""How many of the last uploads the expected one is taken from: their longest, so one quick upload
on a quiet moment does not shorten the lead of the next on a busy one."""


@dataclass
class UploadTimes:
    """The sim time each mission upload took, and how often the vehicle passed the first waypoint."""

    count: int = 0
    total_ms: int = 0
    longest_ms: int = 0
    passed_first: int = 0
    _recent_ms: deque[int] = field(default_factory=lambda: deque(maxlen=RECENT_UPLOADS))

    def add(self, took_ms: int, passed_first: bool) -> None:
        took_ms = max(int(took_ms), 0)
        self.count += 1
        self.total_ms += took_ms
        self.longest_ms = max(self.longest_ms, took_ms)
        self.passed_first += bool(passed_first)
        self._recent_ms.append(took_ms)

    @property
    def expected_s(self) -> float:
        """The sim time the next upload is taken to need: the longest of the recent ones (0 before any)."""
        return max(self._recent_ms, default=0) / 1000

    def summary(self) -> str:
        """For the companion's closing log line."""
        if not self.count:
            return "no mission uploads"
        return (f"{self.count} mission uploads ({self.total_ms / self.count / 1000:.1f} s sim on average, "
                f"longest {self.longest_ms / 1000:.1f} s; the vehicle past the first waypoint after "
                f"{self.passed_first})")


def passed_first_waypoint(start_xy_m: tuple[float, float], first_xy_m: tuple[float, float],
                          now_xy_m: tuple[float, float], acceptance_m: float) -> bool:
    """The vehicle, which was at ``start_xy_m`` when the upload began, has flown past the route's first
    waypoint without reaching it (beyond it along the leg, outside the acceptance radius)."""
    leg = (first_xy_m[0] - start_xy_m[0], first_xy_m[1] - start_xy_m[1])
    length_m = math.hypot(*leg)
    if length_m == 0 or math.dist(now_xy_m, first_xy_m) <= acceptance_m:
        return False
    along_m = ((now_xy_m[0] - start_xy_m[0]) * leg[0] + (now_xy_m[1] - start_xy_m[1]) * leg[1]) / length_m
    return along_m > length_m
