"""What the launcher watches while a mission runs: the SITL on its ground-station port, the team on Zenoh.

``SitlWatch`` listens where the SITL sends ground-station telemetry (one UDP port for every
vehicle, DESIGN.md) and keeps two things only: the sim clock (SYSTEM_TIME) for the time limit and
the real-time factor, and the vehicles the SITL reported crashed (its CRITICAL "Crash detected"
STATUSTEXT) for the collision count. The companions never see this port, so no ground truth
reaches them. A datagram is parsed by pymavlink only when its MAVLink 2 header names one of
those two messages: with six vehicles at 10× that is 1,500 datagrams a second, and decoding them
all would cost the launcher a noticeable share of a core. Without a ground station behind it the
watch asks the vehicles to stop the other streams (``quiet_streams``), as a ground station asks
only for what it shows. Rejected: reading the SITL's log for crash lines (a log format is not an
interface) and a new SITL "truth file" option (another package's command line, and no live
clock).

The SITL sends to one ground-station port, and the watch holds it. When the ground station runs
too, the watch relays (``relay_to``): every datagram from a vehicle's address goes on to the
ground station from a relay socket of that address's own, and what the ground station sends to
that relay socket goes back to the vehicle from the watched port, so to the ground station each
vehicle has its own address, as with a direct link, and to the vehicle the ground station is
where it sends.

``TeamWatch`` is a read-only observer ``TeamLink``: it merges every agent's tiles into the team
map the referee scores, records each agent's track from its states, and notes each agent's first
take-off and first ``done`` in sim time, which define ``mapping_time_s``.
"""

from __future__ import annotations

import bisect
import contextlib
import math
import selectors
import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from companion.protocol import AgentState
from companion.scenario import Scenario
from companion.team import TeamLink, TeamLinkConfig
from companion.zenoh_config import ZenohSettings
from sitl.mavlink_convert import MAVLINK2_MARKER, packet_size

MSG_ID_SYSTEM_TIME = 2
MSG_ID_STATUSTEXT = 253
CRASH_TEXT = "Crash detected"
DONE_STATUS = "done"
RECEIVE_TIMEOUT_S = 0.2
TRACK_MIN_STEP_M = 1.0  # closer points add nothing to a picture at cell scale
# What a watch without a ground station behind it asks each vehicle to stop sending: every stream but
# the clock (SYSTEM_TIME); STATUSTEXT and HEARTBEAT are not streams. By the SITL's default rates that is
# 24.5 of its 62 messages per vehicle and sim second (with the companion's own requests), each a
# syscall in its world process.
UNWATCHED_STREAMS = (
    mavlink.MAVLINK_MSG_ID_SYS_STATUS, mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, mavlink.MAVLINK_MSG_ID_ATTITUDE,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, mavlink.MAVLINK_MSG_ID_VFR_HUD,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS, mavlink.MAVLINK_MSG_ID_HOME_POSITION,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
)
WATCH_SYSTEM_ID = 254  # a ground-station system id, beside the ground station's own 255
MAX_SAMPLES_PER_POLL = 20_000  # bounds one poll, so progress and child checks keep their pace


@dataclass(frozen=True)
class Crash:
    """A vehicle's crash report; ``sim_time_ms`` is the SITL clock last heard (SYSTEM_TIME, 1 Hz sim)."""

    text: str
    sim_time_ms: int


@dataclass
class ClockSample:
    sim_s: float
    wall_s: float


def mavlink2_packets(data: bytes) -> Iterator[tuple[int, bytes]]:
    """``(message id, packet bytes)`` of each MAVLink 2 packet of a datagram, by its header alone.

    A SITL datagram packs a step's packets; reading the headers picks out the few worth parsing
    without parsing the rest. Framing stops at the first byte that starts no MAVLink 2 packet.
    """
    i, size = 0, len(data)
    while i + 10 <= size and data[i] == MAVLINK2_MARKER:
        end = i + packet_size(data, i)
        if end > size:
            return
        yield data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16, data[i:end]
        i = end


class SitlWatch:
    """A thread reading the SITL's ground-station port (and relaying it); see the module docstring.

    ``open()`` binds ``127.0.0.1:0`` (``port`` then tells the SITL where to send), so the port
    is ours before the SITL starts and nothing it says is lost. ``relay_to`` may be set later,
    once the ground station's port is known.
    """

    def __init__(self, host: str = "127.0.0.1", relay_to: tuple[str, int] | None = None):
        self._host = host
        self.relay_to = relay_to
        self._sock: socket.socket | None = None
        self._relays: dict[tuple[str, int], socket.socket] = {}  # vehicle address -> its relay socket
        self._selector = selectors.DefaultSelector()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._first: ClockSample | None = None
        self._last: ClockSample | None = None
        self._crashes: dict[int, Crash] = {}
        self._texts: list[tuple[int, str]] = []
        self._vehicles: dict[tuple[str, int], int] = {}  # vehicle address -> its system id
        self._quiet = False
        self._quieted: set[tuple[str, int]] = set()
        self._packer = mavlink.MAVLink(None, srcSystem=WATCH_SYSTEM_ID,
                                       srcComponent=mavlink.MAV_COMP_ID_MISSIONPLANNER)

    def open(self) -> SitlWatch:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self._sock.bind((self._host, 0))
        self._selector.register(self._sock, selectors.EVENT_READ, None)
        self._thread = threading.Thread(target=self._receive_loop, name="sitl-watch", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._selector.close()
        for sock in [*self._relays.values(), self._sock]:
            if sock is not None:
                sock.close()

    def __enter__(self) -> SitlWatch:
        return self.open()

    def __exit__(self, *_exc) -> None:
        self.close()

    @property
    def port(self) -> int:
        return self._sock.getsockname()[1]

    @property
    def sim_s(self) -> float | None:
        """The SITL's latest sim time [s], None before its first SYSTEM_TIME."""
        with self._lock:
            return None if self._last is None else self._last.sim_s

    @property
    def last_heard_wall_s(self) -> float | None:
        with self._lock:
            return None if self._last is None else self._last.wall_s

    @property
    def realtime_factor(self) -> float:
        """Sim seconds per wall second between the first and the latest clock sample."""
        with self._lock:
            first, last = self._first, self._last
        if first is None or last is None or last.wall_s <= first.wall_s:
            return 0.0
        return (last.sim_s - first.sim_s) / (last.wall_s - first.wall_s)

    @property
    def crashes(self) -> dict[int, Crash]:
        """System id -> its crash, one entry per crashed vehicle."""
        with self._lock:
            return dict(self._crashes)

    def take_texts(self) -> list[tuple[int, str]]:
        """STATUSTEXTs (system id, text) received since the last call."""
        with self._lock:
            texts, self._texts = self._texts, []
        return texts

    def quiet_streams(self) -> None:
        """Ask every vehicle (those heard and those still to be heard) to stop its unwatched streams.

        For a run without a ground station: the watch reads only the clock and the STATUSTEXTs,
        and a real ground station asks for the streams it shows (MAV_CMD_SET_MESSAGE_INTERVAL,
        interval -1 = off), as MAVProxy and QGroundControl do. Not with a relay: the ground
        station behind it wants them.
        """
        with self._lock:
            self._quiet = True

    def _receive_loop(self) -> None:
        parser = mavlink.MAVLink(None)
        while not self._stop.is_set():
            try:
                ready = self._selector.select(RECEIVE_TIMEOUT_S)
            except (OSError, ValueError):
                return
            for key, _ in ready:
                try:
                    data, address = key.fileobj.recvfrom(2048)
                except OSError:
                    continue
                if key.data is not None:  # the ground station, through a vehicle's relay socket
                    self._sock.sendto(data, key.data)
                    continue
                self._relay(data, address)
                self._note_vehicle(data, address)
                self._inspect(parser, data)

    def _note_vehicle(self, data: bytes, address: tuple[str, int]) -> None:
        if address not in self._vehicles and len(data) >= 10 and data[0] == MAVLINK2_MARKER:
            self._vehicles[address] = data[5]
        with self._lock:
            quiet = self._quiet
        if quiet and address in self._vehicles and address not in self._quieted:
            self._quieted.add(address)
            sysid = self._vehicles[address]
            for msg_id in UNWATCHED_STREAMS:
                command = self._packer.command_long_encode(sysid, mavlink.MAV_COMP_ID_AUTOPILOT1,
                                                           mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                           msg_id, -1, 0, 0, 0, 0, 0)
                with contextlib.suppress(OSError):
                    self._sock.sendto(command.pack(self._packer), address)

    def _relay(self, data: bytes, vehicle: tuple[str, int]) -> None:
        if self.relay_to is None:
            return
        relay = self._relays.get(vehicle)
        if relay is None:
            relay = self._relays[vehicle] = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            relay.bind((self._host, 0))
            self._selector.register(relay, selectors.EVENT_READ, vehicle)
        with contextlib.suppress(OSError):  # the ground station is not listening (yet, or any more)
            relay.sendto(data, self.relay_to)

    def _inspect(self, parser, data: bytes) -> None:
        """Parse only the clock and the status texts of a datagram (it packs several packets)."""
        for msg_id, packet in mavlink2_packets(data):
            if msg_id in (MSG_ID_SYSTEM_TIME, MSG_ID_STATUSTEXT):
                with contextlib.suppress(mavlink.MAVError):
                    for message in parser.parse_buffer(packet) or ():
                        self._handle(message)

    def _handle(self, message) -> None:
        sysid = message.get_srcSystem()
        if message.get_msgId() == MSG_ID_SYSTEM_TIME:
            sample = ClockSample(message.time_boot_ms / 1000.0, time.monotonic())
            with self._lock:
                if self._last is None or sample.sim_s >= self._last.sim_s:
                    self._first = self._first or sample
                    self._last = sample
            return
        text = message.text
        with self._lock:
            self._texts.append((sysid, text))
            if message.severity <= mavlink.MAV_SEVERITY_CRITICAL and text.startswith(CRASH_TEXT):
                sim_s = self._last.sim_s if self._last is not None else 0.0
                self._crashes.setdefault(sysid, Crash(text, round(sim_s * 1000)))


@dataclass(frozen=True)
class TimedPoint:
    """One state of a flying agent, for a run's ``tracks.csv``: when, where, how fast, doing what."""

    sim_time_ms: int
    x_m: float
    y_m: float
    speed_m_s: float
    context: str


@dataclass
class AgentRecord:
    """What the launcher keeps of one agent: its latest state, track and milestones (sim ms).

    ``track_xy_m`` thins the track for the picture; ``timeline`` keeps every state in the air
    (2 Hz sim), where a review of a run finds what the companions' decision logs only sample:
    a UAV that flew 10 m/s for 10 s and ended where it started.
    """

    agent_id: int
    latest: AgentState | None = None
    track_xy_m: list[tuple[float, float]] = field(default_factory=list)
    timeline: list[TimedPoint] = field(default_factory=list)
    odometer: list[tuple[int, float]] = field(default_factory=list)  # (sim ms, distance_m) of each state
    takeoff_ms: int | None = None
    done_ms: int | None = None
    lost_ms: int | None = None  # its vehicle crashed then: a later "done" says nothing about the map
    retired_ms: int | None = None  # its companion ended the mission before done (landed on its reserve)

    def add(self, state: AgentState) -> None:
        if self.latest is not None and state.sim_time_ms <= self.latest.sim_time_ms:
            return
        self.latest = state
        self.odometer.append((state.sim_time_ms, state.distance_m))
        if state.takeoff_time_ms is not None and self.takeoff_ms is None:
            self.takeoff_ms = state.takeoff_time_ms
        if state.status == DONE_STATUS and self.done_ms is None and self.lost_ms is None:
            self.done_ms = state.sim_time_ms
        if state.in_air or state.takeoff_time_ms is not None:
            point = (state.x_m, state.y_m)
            self.timeline.append(TimedPoint(state.sim_time_ms, state.x_m, state.y_m,
                                            math.hypot(*state.vel_ned_m_s[:2]),
                                            state.subcontext or state.context))
            if not self.track_xy_m or _distance_m(self.track_xy_m[-1], point) >= TRACK_MIN_STEP_M:
                self.track_xy_m.append(point)

    def distance_at_m(self, sim_ms: int) -> float:
        """The distance its latest state at or before ``sim_ms`` reported flown (0 before the first)."""
        index = bisect.bisect_right(self.odometer, sim_ms, key=lambda entry: entry[0])
        return self.odometer[index - 1][1] if index else 0.0


def _out(record: AgentRecord) -> bool:
    return record.lost_ms is not None or record.retired_ms is not None


class _RecordedStates(dict):
    """``TeamLink.states`` that also hands every state the link takes to its agent's record.

    The link keeps only each agent's latest state, and a drain applies many samples at once, so
    reading ``states`` after it would leave out the states in between, each a point of a track.
    Polling one sample at a time to see them all (the design before) cost a poll per sample and
    a look at every agent after each, tiles included.
    """

    def __init__(self, records: dict[int, AgentRecord]):
        super().__init__()
        self._records = records

    def __setitem__(self, agent_id: int, state: AgentState) -> None:
        super().__setitem__(agent_id, state)
        record = self._records.get(agent_id)
        if record is not None:
            record.add(state)


class TeamWatch:
    """An observer on the team's Zenoh keys: merged map, tracks, take-off and done times."""

    def __init__(self, scenario: Scenario, zenoh: ZenohSettings):
        self.scenario = scenario
        self.link = TeamLink(TeamLinkConfig(scenario.team, None, scenario.grid_spec(), zenoh))
        self.agents = {spec.id: AgentRecord(spec.id) for spec in scenario.agents}
        self.link.states = _RecordedStates(self.agents)

    def open(self) -> TeamWatch:
        self.link.open()
        return self

    def close(self) -> None:
        self.link.close()

    def __enter__(self) -> TeamWatch:
        return self.open()

    def __exit__(self, *_exc) -> None:
        self.close()

    def poll(self, timeout_s: float, now_ms: int = 0) -> int:
        """Apply what is waiting or, when nothing is, what arrives within ``timeout_s``; returns how many.

        Nothing waiting: a plain sleep, then one drain. Samples queue up in Zenoh's channels
        meanwhile, so the launcher wakes once per ``timeout_s``, not once per sample (a blocking
        ``TeamLink.poll`` looks at the channels every ``CHANNEL_WAIT_S``, and returned to the
        launcher's loop after almost every sample: a few percent of a core in wake-ups alone).
        Nothing it watches needs the latency: milestones are in sim time, taken from the states.
        """
        applied = self._drain(now_ms)
        if applied == 0 and timeout_s > 0.0:
            time.sleep(timeout_s)
            applied = self._drain(now_ms)
        return applied

    def _drain(self, now_ms: int) -> int:
        report = self.link.poll(now_ms, 0.0, max_items=MAX_SAMPLES_PER_POLL)
        return report.handled + report.dropped

    def lose(self, agent_id: int, crash_ms: int) -> None:
        """Agent ``agent_id``'s vehicle crashed at ``crash_ms``: a ``done`` only counts from before."""
        record = self.agents.get(agent_id)
        if record is None or record.lost_ms is not None:
            return
        record.lost_ms = crash_ms
        if record.done_ms is not None and record.done_ms > crash_ms:
            record.done_ms = None

    def retire(self, agent_id: int, sim_ms: int) -> None:
        """Agent ``agent_id``'s companion ended its mission at ``sim_ms`` before ``done``: it is out."""
        record = self.agents.get(agent_id)
        if record is not None and record.retired_ms is None and record.done_ms is None:
            record.retired_ms = sim_ms

    @property
    def team_done(self) -> bool:
        """Every agent of the scenario has said ``done`` (the team's agreed end of mapping), or was lost
        or retired on the way — but not all of them."""
        records = self.agents.values()
        return (all(r.done_ms is not None or _out(r) for r in records)
                and any(r.done_ms is not None for r in records))

    @property
    def nobody_mapping(self) -> bool:
        """Every agent was lost or retired: nothing is left to map with."""
        return all(_out(r) for r in self.agents.values())

    def finished(self, agent_id: int) -> bool:
        """The agent said ``done``, its vehicle crashed or it retired: its companion may end without harm."""
        record = self.agents[agent_id]
        return record.done_ms is not None or _out(record)

    @property
    def first_takeoff_ms(self) -> int | None:
        times = [r.takeoff_ms for r in self.agents.values() if r.takeoff_ms is not None]
        return min(times) if times else None

    @property
    def done_ms(self) -> int | None:
        """Sim time of the last agent's first ``done``, once the team is done."""
        if not self.team_done:
            return None
        return max(r.done_ms for r in self.agents.values() if r.done_ms is not None)

    @property
    def latest_sim_ms(self) -> int | None:
        times = [r.latest.sim_time_ms for r in self.agents.values() if r.latest is not None]
        return max(times) if times else None

    def distances_m(self, until_ms: int | None = None) -> tuple[float, ...]:
        """Distance flown per agent in id order, up to ``until_ms`` if given (0 for one never heard from).

        A summary counts up to the end of the mapping: by the time the last tiles have arrived the
        UAVs are on their way home, 15 s of sim time at 10× (150 m each) that the mapping did not fly.
        """
        records = [r for _, r in sorted(self.agents.items())]
        if until_ms is None:
            return tuple(r.latest.distance_m if r.latest else 0.0 for r in records)
        return tuple(r.distance_at_m(until_ms) for r in records)

    def team_bytes(self) -> int:
        """Bytes of every team message the observer received (each publication once)."""
        return sum(row["rx_bytes"] for row in self.link.traffic().values())

    def contexts(self) -> str:
        """``0:Explore/Transit 1:AwaitFrontier`` — each agent's active context, for progress lines."""
        parts = []
        for agent_id, record in sorted(self.agents.items()):
            state = record.latest
            if state is None:
                parts.append(f"{agent_id}:-")
                continue
            sub = f"/{state.subcontext}" if state.subcontext else ""
            parts.append(f"{agent_id}:{state.context}{sub}")
        return " ".join(parts)


def _distance_m(a: tuple[float, float], b: tuple[float, float]) -> float:
    return math.dist(a, b)
