"""Which telemetry message is due when, per link: declared default rates, settable intervals.

Each link of a vehicle (companion, ground station) has its own schedule, as each PX4 MAVLink
instance has its own stream set, and SET_MESSAGE_INTERVAL changes only the link it came on.
Rates are in *sim* time (a message at 10 Hz goes out ten times per sim second, whatever the
speed-up) because every timestamp is sim time and a client sampling the stream sees the sim
rate it asked for. Heartbeats are the exception: MAVSDK drops a system after 3 s of *wall*
time without one, so they run on a wall-time timer of their own.

The schedule answers "what is due now" with a single comparison when nothing is (the usual
case on a physics step); the rejected alternative, one timer object per stream polled every
step, costs a dozen calls per vehicle per step for nothing.

Each stream is due on its own grid of sim time (whole multiples of its period), not a period
after its last message: a stream whose rate a client set in flight would otherwise keep the
phase of that moment, and its messages would leave on physics steps of their own. The link
sends one datagram per step that queued something, so every step with a message wakes the
receiver once. On the grid, the 2 Hz and 1 Hz streams leave with the 10 Hz ones: a companion
link carried 17.5 datagrams a sim second before (the streams MAVSDK re-rates at connect went
alone), 10.8 after (heartbeats, on their wall-time timer, still go alone). A stream whose rate
changes still sends its next message at once.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from enum import IntEnum


class Stream(IntEnum):
    """Messages the SITL sends, by MAVLink message id (SET_MESSAGE_INTERVAL speaks ids)."""

    HEARTBEAT = 0
    SYS_STATUS = 1
    SYSTEM_TIME = 2
    GPS_RAW_INT = 24
    ATTITUDE = 30
    ATTITUDE_QUATERNION = 31
    LOCAL_POSITION_NED = 32
    GLOBAL_POSITION_INT = 33
    MISSION_CURRENT = 42
    VFR_HUD = 74
    BATTERY_STATUS = 147
    AUTOPILOT_VERSION = 148
    HOME_POSITION = 242
    EXTENDED_SYS_STATE = 245
    OBSTACLE_DISTANCE = 330


HEARTBEAT_WALL_PERIOD_S = 0.5  # 2 Hz wall: twice PX4's 1 Hz, margin against a stalled step
GRID_TOLERANCE_S = 1e-6  # a physics step's time (steps × dt) may land a rounding error short of a grid point

# Default rates [Hz sim]; 0 = only on request. OBSTACLE_DISTANCE follows SIM_RANGE_HZ.
COMPANION_RATES_HZ: Mapping[Stream, float] = {
    Stream.SYS_STATUS: 2.0,
    Stream.SYSTEM_TIME: 1.0,
    Stream.GPS_RAW_INT: 2.0,
    Stream.ATTITUDE: 10.0,
    Stream.ATTITUDE_QUATERNION: 10.0,
    Stream.LOCAL_POSITION_NED: 10.0,
    Stream.GLOBAL_POSITION_INT: 10.0,
    Stream.MISSION_CURRENT: 1.0,
    Stream.VFR_HUD: 4.0,
    Stream.BATTERY_STATUS: 1.0,
    Stream.AUTOPILOT_VERSION: 0.0,
    Stream.HOME_POSITION: 0.5,
    Stream.EXTENDED_SYS_STATE: 2.0,
    Stream.OBSTACLE_DISTANCE: 10.0,
}
GCS_RATES_HZ: Mapping[Stream, float] = {
    **COMPANION_RATES_HZ,
    Stream.ATTITUDE: 4.0,
    Stream.ATTITUDE_QUATERNION: 0.0,
    Stream.LOCAL_POSITION_NED: 4.0,
    Stream.GLOBAL_POSITION_INT: 4.0,
    Stream.OBSTACLE_DISTANCE: 0.0,
}


class TelemetrySchedule:
    """Per-stream periods [s sim] and next due times for one link."""

    def __init__(self, default_rates_hz: Mapping[Stream, float], start_s: float = 0.0) -> None:
        self._default_period_s = {s: _period_s(hz) for s, hz in default_rates_hz.items()}
        self._period_s = dict(self._default_period_s)
        self._next_s = {s: start_s for s in self._period_s}
        self._next_any_s = start_s

    def period_s(self, stream: Stream) -> float:
        """Current period [s sim]; math.inf when the stream is off."""
        return self._period_s[stream]

    def set_rate_hz(self, stream: Stream, rate_hz: float, now_s: float) -> None:
        """Change a stream's rate (0 = off); the next message goes out at once if on."""
        self._period_s[stream] = _period_s(rate_hz)
        self._next_s[stream] = now_s
        self._next_any_s = min(self._next_any_s, now_s)

    def set_interval_us(self, msg_id: int, interval_us: float, now_s: float) -> bool:
        """SET_MESSAGE_INTERVAL semantics: -1 off, 0 default, > 0 period [us]. False: not a stream."""
        if msg_id not in Stream._value2member_map_:
            return False
        stream = Stream(msg_id)
        if stream not in self._period_s or not math.isfinite(interval_us) or interval_us < -1:
            return False
        if interval_us == 0:
            period_s = self._default_period_s[stream]
        elif interval_us < 0:
            period_s = math.inf
        else:
            period_s = interval_us * 1e-6
        self.set_rate_hz(stream, 0.0 if math.isinf(period_s) else 1.0 / period_s, now_s)
        return True

    def due(self, now_s: float) -> list[Stream] | tuple[()]:
        """Streams whose message is due at ``now_s`` (advancing each to its next grid point)."""
        now_s += GRID_TOLERANCE_S
        if now_s < self._next_any_s:
            return ()
        due: list[Stream] = []
        next_any_s = math.inf
        for stream, next_s in self._next_s.items():
            period_s = self._period_s[stream]
            if now_s >= next_s and period_s != math.inf:
                due.append(stream)
                next_s = _next_grid_point_s(now_s, period_s)
                self._next_s[stream] = next_s
            if period_s != math.inf:
                next_any_s = min(next_any_s, next_s)
        self._next_any_s = next_any_s
        return due


class WallTimer:
    """Due every ``period_s`` of wall time (heartbeats); the caller passes the wall time in."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self._next_wall_s = -math.inf

    def due(self, wall_s: float) -> bool:
        if wall_s < self._next_wall_s:
            return False
        self._next_wall_s = wall_s + self.period_s
        return True


def _next_grid_point_s(now_s: float, period_s: float) -> float:
    """The first whole multiple of ``period_s`` after ``now_s`` (sim time zero is on every grid)."""
    return (math.floor(now_s / period_s) + 1) * period_s


def _period_s(rate_hz: float) -> float:
    return 1.0 / rate_hz if rate_hz > 0 else math.inf
