"""The team picture: everything the ground station knows, as plain data, fed by adapters.

The ground station is split MAVProxy-style into sources (the Zenoh team feed, the MAVLink
monitor, a replay), one model and several views. This module is the model: a
:class:`TeamPicture` that adapters push typed updates into (:meth:`apply_state`,
:meth:`apply_telemetry`, ...) and that views read through :meth:`rows`, :meth:`progress`,
:attr:`events` and :meth:`snapshot`. It does no I/O and imports neither zenoh nor pymavlink,
so it can be built and tested with hand-made updates, and the recorder's replay drives it
exactly as the live sources do. A companion's state is kept as the protocol's own
:class:`~companion.protocol.AgentState` (a pure frozen dataclass), not as a copy of its fields.
The rejected alternative, widgets that read TeamLink and pymavlink objects directly, ties every
view to live connections and makes them untestable without a running team.

Joining the two worlds: a UAV is its MAVLink system id; its companion's agent id is
``sysid - 1`` (DESIGN.md, "Processes"). Times: ``now_s`` is the ground station's monotonic
wall clock (link ages are about the links, not the simulation); ``sim_time_ms`` is the team's
sim clock, taken from the newest agent state or autopilot boot time seen.

Coverage is the share of the grid's cells the merged map classifies (free or occupied): the
ground station never sees ground truth, so it cannot know which cells are mappable; the
referee's ``coverage`` is the scored figure.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from companion.protocol import AgentState
from maps.allocation import Allocation
from maps.grid import CellState, GridSpec, OccupancyGrid

LINK_LOST_AFTER_S = 3.0  # a MAVLink or Zenoh source silent this long is reported lost
LOW_BATTERY_FRAC = 0.2
EVENT_HISTORY = 2000
TRACK_POINTS = 400  # flown-track points kept per UAV for the map
ETA_WINDOW_S = 120.0  # sim seconds of coverage history the ETA rate is fitted on
TRAFFIC_WINDOW_S = 5.0  # wall seconds over which team traffic rates are averaged


def agent_of_sysid(sysid: int) -> int:
    return sysid - 1


def sysid_of_agent(agent_id: int) -> int:
    return agent_id + 1


class EventKind(StrEnum):
    """What an event-log line is about; the log colours and filters by it."""

    CONTEXT = "context"
    ALLOCATION = "allocation"
    RELEASE = "release"
    FIPA = "fipa"
    STATUSTEXT = "statustext"
    WARNING = "warning"
    COMMAND = "command"
    MEMBERSHIP = "membership"


@dataclass(frozen=True)
class Event:
    """One line of the event log; ``sysid`` None for team-wide events."""

    wall_s: float
    sim_time_ms: int
    kind: EventKind
    sysid: int | None
    text: str


@dataclass(frozen=True)
class Telemetry:
    """What one autopilot told the ground station over MAVLink (the monitor converts units)."""

    sysid: int
    received_s: float
    vehicle_type: str = "?"
    mode: str = "?"
    armed: bool = False
    alt_m: float | None = None  # above home (GLOBAL_POSITION_INT.relative_alt)
    ground_speed_m_s: float | None = None
    heading_deg: float | None = None
    battery_frac: float | None = None
    gps_fix: str = "?"
    satellites: int | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    time_boot_ms: int | None = None


@dataclass(frozen=True)
class TeamRow:
    """One line of the team table; None where no source has said anything yet."""

    sysid: int
    agent_id: int
    vehicle_type: str
    mode: str
    armed: bool | None
    alt_m: float | None
    ground_speed_m_s: float | None
    battery_frac: float | None
    damage_frac: float | None
    gps: str
    mavlink_age_s: float | None
    zenoh_age_s: float | None
    context: str
    sub_context: str
    goal: Allocation | None
    distance_m: float
    heading_deg: float | None
    xy_m: tuple[float, float] | None
    status: str = ""
    path_xy_m: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class Progress:
    """Mission progress: coverage, sim time, a linear ETA (None before it can be fitted), traffic rates."""

    coverage_frac: float
    sim_time_s: float
    eta_s: float | None
    traffic_bytes_s: dict[str, float]
    traffic_msgs_s: dict[str, float]
    dropped: int


def _moved_m(held: Allocation, goal: Allocation) -> float:
    return math.dist(held.goal_xy_m, goal.goal_xy_m)


def split_context(context: str) -> tuple[str, str]:
    """``Major.Sub`` (or ``Major/Sub``) -> (major, sub); companions may publish either form."""
    for separator in (".", "/", ":"):
        if separator in context:
            major, _, sub = context.partition(separator)
            return major, sub
    return context, ""


def grid_of_cells(cells: np.ndarray, spec: GridSpec) -> OccupancyGrid:
    """An occupancy grid whose classes are exactly ``cells`` (for the map exporters, which take grids)."""
    log_odds = np.zeros(cells.shape, dtype=np.float32)
    log_odds[cells == CellState.FREE] = -1.0
    log_odds[cells == CellState.OCCUPIED] = 1.0
    return OccupancyGrid(spec, log_odds)


def coverage_of(states: np.ndarray) -> float:
    """Share of cells classified free or occupied; ``states`` a uint8 CellState array."""
    return float(np.count_nonzero(states != CellState.UNKNOWN)) / max(states.size, 1)


@dataclass
class _LinkWatch:
    lost: bool = False


@dataclass
class TeamPicture:
    """The ground station's model (see the module docstring); one thread writes and reads it."""

    spec: GridSpec
    telemetry: dict[int, Telemetry] = field(default_factory=dict)
    reports: dict[int, AgentState] = field(default_factory=dict)  # by agent id, the newest
    report_received_s: dict[int, float] = field(default_factory=dict)
    goals: dict[int, Allocation] = field(default_factory=dict)  # the team link's, by agent id
    members: set[int] = field(default_factory=set)
    tracks: dict[int, deque] = field(default_factory=dict)
    events: deque = field(default_factory=lambda: deque(maxlen=EVENT_HISTORY))
    sim_time_ms: int = 0
    dropped: int = 0
    _cells: np.ndarray | None = None
    _coverage_history: deque = field(default_factory=lambda: deque(maxlen=4096))
    _traffic_history: deque = field(default_factory=lambda: deque(maxlen=256))
    _mav_watch: dict[int, _LinkWatch] = field(default_factory=dict)
    _zenoh_watch: dict[int, _LinkWatch] = field(default_factory=dict)
    _low_battery: set[int] = field(default_factory=set)
    _damaged: dict[int, float] = field(default_factory=dict)
    _logged_goals: dict[int, Allocation] = field(default_factory=dict)  # the allocation last logged per agent

    # ------------------------------------------------------------------------------------ updates

    def log(self, now_s: float, kind: EventKind, text: str, sysid: int | None = None) -> None:
        self.events.append(Event(now_s, self.sim_time_ms, kind, sysid, text))

    def warn(self, now_s: float, text: str, sysid: int | None = None) -> None:
        self.log(now_s, EventKind.WARNING, text, sysid)

    def apply_state(self, report: AgentState, now_s: float) -> None:
        """A companion's state: context switches, its track, damage and battery warnings."""
        agent, sysid = report.sender, sysid_of_agent(report.sender)
        held = self.reports.get(agent)
        if held is not None and held.sim_time_ms > report.sim_time_ms:
            return
        self.sim_time_ms = max(self.sim_time_ms, report.sim_time_ms)
        if held is None or held.context != report.context:
            before = "—" if held is None else held.context
            self.log(now_s, EventKind.CONTEXT, f"UAV {sysid}: context {before} → {report.context}", sysid)
        self.tracks.setdefault(agent, deque(maxlen=TRACK_POINTS)).append((report.x_m, report.y_m))
        if report.health_frac < self._damaged.get(agent, 1.0):
            self.warn(now_s, f"UAV {sysid}: damaged, health {report.health_frac:.0%}", sysid)
        self._damaged[agent] = report.health_frac
        self._check_battery(sysid, report.battery_frac, now_s)
        self.reports[agent] = report
        self.report_received_s[agent] = now_s

    def apply_goals(self, goals: dict[int, Allocation], now_s: float) -> None:
        """The team's current allocations: log what was allocated, moved or released since last time.

        A goal still within the claimed radius of the one last logged is the same frontier refined
        (a live companion nudges it by a few metres every intent) and is not logged again: it
        flooded the log. ``goals`` always holds the newest ones.
        """
        for agent, goal in goals.items():
            logged = self._logged_goals.get(agent)
            if logged is None or logged.radius_m != goal.radius_m or _moved_m(logged, goal) > logged.radius_m:
                self._logged_goals[agent] = goal
                x, y = goal.goal_xy_m
                text = f"UAV {sysid_of_agent(agent)}: allocated ({x:.0f}, {y:.0f}) m, r {goal.radius_m:.0f} m"
                self.log(now_s, EventKind.ALLOCATION, text, sysid_of_agent(agent))
        for agent in self.goals.keys() - goals.keys():
            self._logged_goals.pop(agent, None)
            self.log(
                now_s,
                EventKind.RELEASE,
                f"UAV {sysid_of_agent(agent)}: released its goal",
                sysid_of_agent(agent),
            )
        self.goals = dict(goals)

    def apply_members(self, members: set[int], now_s: float) -> None:
        for agent in members - self.members:
            self.log(
                now_s,
                EventKind.MEMBERSHIP,
                f"UAV {sysid_of_agent(agent)}: joined the team",
                sysid_of_agent(agent),
            )
        for agent in self.members - members:
            sysid = sysid_of_agent(agent)
            self.warn(now_s, f"UAV {sysid}: left the team (liveliness lost)", sysid)
        self.members = set(members)

    def apply_message(
        self, now_s: float, performative: str, sender: int | None, receivers: tuple[int, ...], content: Any
    ) -> None:
        """A FIPA message seen on the team's ``msg`` keys; ``sender`` None is the ground station itself."""
        to = "all" if not receivers else ",".join(str(sysid_of_agent(r)) for r in receivers)
        source = "GCS" if sender is None else f"UAV {sysid_of_agent(sender)}"
        text = f"FIPA {performative} {source} → {to}: {str(content)[:80]}"
        self.log(now_s, EventKind.FIPA, text, None if sender is None else sysid_of_agent(sender))

    def apply_telemetry(self, telemetry: Telemetry) -> None:
        held = self.telemetry.get(telemetry.sysid)
        if held is not None and held.armed != telemetry.armed:
            word = "armed" if telemetry.armed else "disarmed"
            self.log(
                telemetry.received_s, EventKind.STATUSTEXT, f"UAV {telemetry.sysid}: {word}", telemetry.sysid
            )
        if held is not None and held.mode != telemetry.mode:
            self.log(
                telemetry.received_s,
                EventKind.STATUSTEXT,
                f"UAV {telemetry.sysid}: mode {held.mode} → {telemetry.mode}",
                telemetry.sysid,
            )
        if telemetry.time_boot_ms is not None and not self.reports:
            self.sim_time_ms = max(self.sim_time_ms, telemetry.time_boot_ms)
        if telemetry.battery_frac is not None:
            self._check_battery(telemetry.sysid, telemetry.battery_frac, telemetry.received_s)
        self.telemetry[telemetry.sysid] = telemetry

    def apply_statustext(self, now_s: float, sysid: int, severity: str, text: str) -> None:
        kind = (
            EventKind.WARNING
            if severity in ("EMERGENCY", "ALERT", "CRITICAL", "ERROR")
            else EventKind.STATUSTEXT
        )
        self.log(now_s, kind, f"UAV {sysid} [{severity.lower()}]: {text}", sysid)

    def apply_cells(self, cells: np.ndarray) -> None:
        """The merged map, classified (uint8 CellState, the spec's shape)."""
        if cells.shape != (self.spec.rows, self.spec.cols):
            raise ValueError(f"cells {cells.shape} do not match the map {self.spec.rows}×{self.spec.cols}")
        self._cells = cells
        self._coverage_history.append((self.sim_time_ms / 1000.0, coverage_of(cells)))

    def apply_traffic(self, now_s: float, traffic: dict[str, dict[str, int]], dropped: int) -> None:
        """Cumulative rx counters per key class (TeamLink.traffic()) and the drop total."""
        if dropped > self.dropped:
            self.warn(now_s, f"dropped {dropped - self.dropped} malformed team message(s) ({dropped} so far)")
        self.dropped = dropped
        self._traffic_history.append((now_s, {k: (v["rx_bytes"], v["rx_msgs"]) for k, v in traffic.items()}))

    def check_links(self, now_s: float) -> None:
        """Warn once when a MAVLink or Zenoh source goes silent, and once when it comes back."""
        for sysid, telemetry in self.telemetry.items():
            self._watch(self._mav_watch, sysid, now_s - telemetry.received_s, now_s, "MAVLink")
        for agent, received_s in self.report_received_s.items():
            self._watch(self._zenoh_watch, sysid_of_agent(agent), now_s - received_s, now_s, "Zenoh")

    def _watch(
        self, watches: dict[int, _LinkWatch], sysid: int, age_s: float, now_s: float, name: str
    ) -> None:
        watch = watches.setdefault(sysid, _LinkWatch())
        lost = age_s > LINK_LOST_AFTER_S
        if lost and not watch.lost:
            self.warn(now_s, f"UAV {sysid}: {name} link lost ({age_s:.1f} s silent)", sysid)
        elif watch.lost and not lost:
            self.log(now_s, EventKind.STATUSTEXT, f"UAV {sysid}: {name} link back", sysid)
        watch.lost = lost

    def _check_battery(self, sysid: int, battery_frac: float, now_s: float) -> None:
        if battery_frac < LOW_BATTERY_FRAC and sysid not in self._low_battery:
            self._low_battery.add(sysid)
            self.warn(now_s, f"UAV {sysid}: low battery {battery_frac:.0%}", sysid)
        elif battery_frac >= LOW_BATTERY_FRAC + 0.05:
            self._low_battery.discard(sysid)

    # -------------------------------------------------------------------------------------- reads

    @property
    def cells(self) -> np.ndarray:
        """The merged map's classes (all UNKNOWN before the first map update)."""
        if self._cells is None:
            self._cells = np.zeros((self.spec.rows, self.spec.cols), dtype=np.uint8)
        return self._cells

    def sysids(self) -> list[int]:
        """Every UAV any source has spoken for, by system id."""
        ids = (
            set(self.telemetry)
            | {sysid_of_agent(a) for a in self.reports}
            | {sysid_of_agent(a) for a in self.members}
        )
        return sorted(ids)

    def rows(self, now_s: float) -> list[TeamRow]:
        return [self.row(sysid, now_s) for sysid in self.sysids()]

    def row(self, sysid: int, now_s: float) -> TeamRow:
        agent = agent_of_sysid(sysid)
        t = self.telemetry.get(sysid)
        r = self.reports.get(agent)
        major, sub = split_context(r.context) if r else ("", "")
        if r is not None and r.subcontext:
            sub = r.subcontext
        speed = (
            t.ground_speed_m_s
            if t and t.ground_speed_m_s is not None
            else (math.hypot(r.vel_ned_m_s[0], r.vel_ned_m_s[1]) if r else None)
        )
        heading = (
            t.heading_deg
            if t and t.heading_deg is not None
            else (math.degrees(math.atan2(r.vel_ned_m_s[1], r.vel_ned_m_s[0])) % 360.0 if r else None)
        )
        gps = "?" if t is None else (t.gps_fix if t.satellites is None else f"{t.gps_fix} {t.satellites}")
        return TeamRow(
            sysid=sysid,
            agent_id=agent,
            vehicle_type=t.vehicle_type if t else "?",
            mode=t.mode if t else (r.mode if r else "?"),
            armed=t.armed if t else (r.armed if r else None),
            alt_m=t.alt_m if t and t.alt_m is not None else (r.alt_m if r else None),
            ground_speed_m_s=speed,
            battery_frac=t.battery_frac
            if t and t.battery_frac is not None
            else (r.battery_frac if r else None),
            damage_frac=None if r is None else 1.0 - r.health_frac,
            gps=gps,
            mavlink_age_s=None if t is None else max(0.0, now_s - t.received_s),
            zenoh_age_s=None
            if agent not in self.report_received_s
            else max(0.0, now_s - self.report_received_s[agent]),
            context=major,
            sub_context=sub,
            goal=self.goals.get(agent),
            distance_m=r.distance_m if r else 0.0,
            heading_deg=heading,
            xy_m=None if r is None else (r.x_m, r.y_m),
            status=r.status if r else "",
            path_xy_m=r.path_xy_m if r else (),
        )

    def progress(self, now_s: float) -> Progress:
        coverage = coverage_of(self.cells) if self._cells is not None else 0.0
        return Progress(
            coverage, self.sim_time_ms / 1000.0, self._eta_s(coverage), *self._rates(now_s), self.dropped
        )

    def _eta_s(self, coverage: float) -> float | None:
        """Sim seconds to full coverage at the rate of the last ``ETA_WINDOW_S``; None when not growing."""
        history = [(t, c) for t, c in self._coverage_history if t >= self.sim_time_ms / 1000.0 - ETA_WINDOW_S]
        if len(history) < 2 or coverage >= 1.0:
            return 0.0 if coverage >= 1.0 else None
        (t0, c0), (t1, c1) = history[0], history[-1]
        if t1 <= t0 or c1 <= c0:
            return None
        return (1.0 - c1) * (t1 - t0) / (c1 - c0)

    def _rates(self, now_s: float) -> tuple[dict[str, float], dict[str, float]]:
        window = [(t, counts) for t, counts in self._traffic_history if t >= now_s - TRAFFIC_WINDOW_S]
        if len(window) < 2 or window[-1][0] <= window[0][0]:
            return {}, {}
        (t0, first), (t1, last) = window[0], window[-1]
        span = t1 - t0
        byte_rates = {k: (last[k][0] - first.get(k, (0, 0))[0]) / span for k in last}
        msg_rates = {k: (last[k][1] - first.get(k, (0, 0))[1]) / span for k in last}
        return byte_rates, msg_rates

    def snapshot(self, now_s: float) -> dict[str, Any]:
        """The whole picture as JSON-able data (``skyscout gcs --once --json``)."""
        progress = self.progress(now_s)

        def number(value: float | None, digits: int = 2) -> float | None:
            return None if value is None else round(float(value), digits)

        vehicles = []
        for row in self.rows(now_s):
            vehicles.append(
                {
                    "sysid": row.sysid,
                    "agent_id": row.agent_id,
                    "type": row.vehicle_type,
                    "mode": row.mode,
                    "armed": row.armed,
                    "alt_m": number(row.alt_m),
                    "ground_speed_m_s": number(row.ground_speed_m_s),
                    "battery_frac": number(row.battery_frac, 3),
                    "damage_frac": number(row.damage_frac, 3),
                    "gps": row.gps,
                    "mavlink_age_s": number(row.mavlink_age_s),
                    "zenoh_age_s": number(row.zenoh_age_s),
                    "context": row.context,
                    "sub_context": row.sub_context,
                    "goal_xy_m": None if row.goal is None else [number(v) for v in row.goal.goal_xy_m],
                    "goal_radius_m": None if row.goal is None else number(row.goal.radius_m),
                    "distance_m": number(row.distance_m),
                    "xy_m": None if row.xy_m is None else [number(v) for v in row.xy_m],
                    "member": row.agent_id in self.members,
                    "status": row.status,
                    "path_points": len(row.path_xy_m),
                }
            )
        return {
            "sim_time_s": number(progress.sim_time_s, 3),
            "coverage": number(progress.coverage_frac, 4),
            "eta_s": number(progress.eta_s, 1),
            "map": {
                "rows": self.spec.rows,
                "cols": self.spec.cols,
                "resolution_m": self.spec.resolution_m,
                "origin_xy_m": list(self.spec.origin_xy_m),
            },
            "vehicles": vehicles,
            "traffic_bytes_s": {k: number(v, 1) for k, v in progress.traffic_bytes_s.items()},
            "dropped": progress.dropped,
            "events": [
                {"sim_time_ms": e.sim_time_ms, "kind": e.kind.value, "sysid": e.sysid, "text": e.text}
                for e in list(self.events)[-50:]
            ],
        }
