"""The Zenoh side of the ground station: a read-only ``TeamLink`` observer feeding the team picture.

The observer link (``companion.team``) already keeps what the ground station shows: the
latest state of every agent, their allocations with leases, membership from liveliness
tokens, every ``msg/*`` message, the per-source tiles merged by ``maps.merge.EvidenceStore``,
traffic and drop counters. :meth:`TeamFeed.poll` drains it on the UI's thread and converts
what changed into the picture's terms. The observer cannot publish (by design, so a ground
station can never pose as an agent), so commands go out on a second session of our own:
FIPA ``request`` messages from :data:`GCS_SENDER_ID`, on ``msg/<id>`` or ``msg/all``.

Malformed team messages: the link drops them, counts them per reason and logs a warning on
the ``skyscout.team`` logger; the feed turns both into event-log warnings (the count on every
poll, the logged detail as the link rate-limits it), and nothing else changes.
"""

from __future__ import annotations

import itertools
import logging
import threading

import zenoh

from companion import protocol
from companion.protocol import FipaMessage, Performative
from companion.team import TeamLink, TeamLinkConfig
from companion.zenoh_config import ZenohSettings
from groundstation.app.picture import TeamPicture, agent_of_sysid
from groundstation.commands import TeamAction
from maps.grid import GridSpec

GCS_SENDER_ID = protocol.MAX_AGENT_ID  # the ground station's id as a FIPA sender; no companion uses it
TEAM_LOGGER = "skyscout.team"


class _WarningTap(logging.Handler):
    """Collects the team link's warnings (any thread) for the next poll."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self._lock = threading.Lock()
        self._lines: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        with self._lock:
            self._lines.append(record.getMessage())

    def take(self) -> list[str]:
        with self._lock:
            lines, self._lines = self._lines, []
        return lines


class TeamFeed:
    """The observer link plus a command publisher; ``open()``/``close()`` or a context manager."""

    def __init__(self, team: str, spec: GridSpec, settings: ZenohSettings) -> None:
        self.team = protocol.validate_team(team)
        self.settings = settings
        self.link = TeamLink(TeamLinkConfig(team, None, spec, settings))
        self._session: zenoh.Session | None = None
        self._tap = _WarningTap()
        self._reported: dict[int, int] = {}  # agent -> sim time of the last report passed on
        self._map_rx = -1
        self._conversations = itertools.count(1)

    def open(self) -> TeamFeed:
        logging.getLogger(TEAM_LOGGER).addHandler(self._tap)
        self.link.open()
        self._session = zenoh.open(self.settings.to_config())
        return self

    def close(self) -> None:
        logging.getLogger(TEAM_LOGGER).removeHandler(self._tap)
        self.link.close()
        if self._session is not None:
            self._session.close()
            self._session = None

    def __enter__(self) -> TeamFeed:
        return self.open()

    def __exit__(self, *_exc) -> None:
        self.close()

    def poll(self, picture: TeamPicture, now_s: float, timeout_s: float = 0.0) -> int:
        """Apply what the link received since the last poll to ``picture``; returns samples handled."""
        report = self.link.poll(picture.sim_time_ms, timeout_s)
        for agent, state in self.link.states.items():
            if self._reported.get(agent) != state.sim_time_ms:
                self._reported[agent] = state.sim_time_ms
                picture.apply_state(state, now_s)
        if self.link.allocations != picture.goals:
            picture.apply_goals(dict(self.link.allocations), now_s)
        if self.link.members != picture.members:
            picture.apply_members(set(self.link.members), now_s)
        for message in self.link.take_messages():
            sender = None if message.sender == GCS_SENDER_ID else message.sender
            picture.apply_message(
                now_s, message.performative.value, sender, message.receivers, message.content
            )
        traffic = self.link.traffic()
        map_rx = traffic["map"]["rx_msgs"]
        if map_rx != self._map_rx:
            self._map_rx = map_rx
            picture.apply_cells(self.link.merged.classify())
        picture.apply_traffic(now_s, traffic, sum(self.link.drops().values()))
        for line in self._tap.take():
            picture.warn(now_s, line)
        return report.handled

    def request(self, action: TeamAction, sysids: tuple[int, ...] | None, sim_time_ms: int) -> str:
        """Send ``action`` as a FIPA ``request`` to the given UAVs' companions (None: ``msg/all``)."""
        receivers = () if sysids is None else tuple(agent_of_sysid(s) for s in sysids)
        conversation = f"gcs-{next(self._conversations)}"
        message = FipaMessage(
            Performative.REQUEST,
            GCS_SENDER_ID,
            receivers,
            conversation,
            {"action": action.value},
            sim_time_ms,
        )
        payload = message.encode()
        keys = message.keys(self.team)
        for key in keys:
            self._session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
        where = ", ".join(k.removeprefix(protocol.team_prefix(self.team) + "/") for k in keys)
        return f"FIPA request {action.value} sent on {where}"
