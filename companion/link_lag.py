"""How far the autopilot's clock runs ahead of the pose the companion acts on (TIMESYNC probes, pure).

The companion sees its vehicle through the position reports in hand: at 10 Hz the newest is up
to 0.1 s sim old, and on a loaded machine at a high speed-up reports wait in MAVSDK's and the
event loop's queues for seconds of sim time. A command sent then reaches a vehicle that has
flown on for that long. The guard's reaction time (the speed governor, the hold short of a
blocked route) counted only its own checks' gaps, and two UAVs hit a building and a ridge that
way (valley, 6 agents at 12x, a run whose decisions took twice their usual CPU): a hold sent
24 m short of the building at 10 m/s, the stopping distance for the 1.0 s of gaps measured, took
effect about a second late.

MAVLink's TIMESYNC measures the lag. A request (``tc1`` = 0, ``ts1`` = the companion's view of
the autopilot's clock [ns]) is answered at once with the autopilot's own clock in ``tc1`` and
``ts1`` echoed; PX4 and the SITL both count nanoseconds since boot, the clock of
GLOBAL_POSITION_INT's ``time_boot_ms``. So ``tc1 − ts1`` is how far the vehicle was ahead of the
companion's view when a command sent with the request arrived. MAVSDK runs a TIMESYNC exchange
of its own; its answers carry its ``ts1`` and are told from ours by it. A lost answer is a lost
measurement, not a lost link (that is ``VehicleLink.link_ok``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

NS_PER_MS = 1_000_000


@dataclass
class LagProbes:
    """TIMESYNC requests every ``period_ms`` of the companion's view, and the lag their answers show
    (``latest_ms``: the guard adds it to each gap between its checks, ``runtime.CheckGaps``)."""

    period_ms: int = 1_000
    answer_window_ms: int = 10_000  # a request unanswered this long is taken as lost
    answered: int = 0
    latest_ms: int = 0  # the lag of the latest answer
    longest_ms: int = 0
    _sent: dict[int, int] = field(default_factory=dict)  # ts1 [ns] -> view ms it was sent at
    _next_ms: int = 0
    _seq: int = 0

    def request(self, view_ms: int) -> int | None:
        """The ``ts1`` [ns] of a request to send now, or None when none is due."""
        if view_ms < self._next_ms - self.period_ms:
            self._next_ms = 0  # the autopilot rebooted: its clock restarted
        if view_ms < self._next_ms:
            return None
        self._next_ms = view_ms + self.period_ms
        for ts1, sent_ms in list(self._sent.items()):
            if sent_ms < view_ms - self.answer_window_ms or sent_ms > view_ms:
                del self._sent[ts1]  # unanswered (lost), or from before a reboot
        self._seq = (self._seq + 1) % NS_PER_MS  # the view is whole ms: the ns below tell requests apart
        ts1 = view_ms * NS_PER_MS + self._seq
        self._sent[ts1] = view_ms
        return ts1

    def answer(self, tc1_ns: int, ts1_ns: int) -> int | None:
        """The lag [ms] an answer shows, or None when it answers no request of ours (or is a request)."""
        if tc1_ns == 0:
            return None
        sent_ms = self._sent.pop(ts1_ns, None)
        if sent_ms is None:
            return None
        lag_ms = max(tc1_ns // NS_PER_MS - sent_ms, 0)
        self.answered += 1
        self.latest_ms = lag_ms
        self.longest_ms = max(self.longest_ms, lag_ms)
        return lag_ms
