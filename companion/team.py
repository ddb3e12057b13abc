"""The team link: one agent's (or the ground station's) Zenoh presence in its team.

A :class:`TeamLink` publishes its owner's state, intent (allocated frontier with a lease),
changed map tiles and FIPA messages, and keeps a team picture from what teammates publish:
their latest states, their allocations with lease expiry in sim time, the per-source tile
evidence merged by ``maps.merge.EvidenceStore``, membership from liveliness tokens, and the
FIPA messages addressed to it. It is configured in ``__init__`` (no I/O), connects in
:meth:`open` and leaves in :meth:`close` (or as a context manager).

Threads. The subscribers hand their samples to Zenoh's own FIFO channels (Rust, no Python on
Zenoh's threads); liveliness changes and catch-up replies, which are rare, come through
callbacks that only copy the key and payload into a bounded ``queue.Queue`` (full: the item is
dropped and counted as ``backlog``). :meth:`poll`, called by the owner on its own thread, drains
both, validates and applies. So the team picture, the evidence store and the merged map are
touched by one thread only, without a lock the planner would have to take on every read. A
channel holds ``inbox_limit`` samples, minutes of a team's traffic; an owner that stops polling
for longer than that stalls its own session. Callbacks for the samples too (the design before)
cost a Python call, a GIL hand-over and a thread switch on every sample: 40 a sim second per
companion of six. The rejected alternative, a lock around the picture taken by the callbacks,
would put NumPy tile merges on Zenoh's threads and make every reader lock. The only state shared
with Zenoh's threads is the traffic counters and the snapshot of the latest published tiles that
the queryable serves; each has its own small lock.

Late joiners. Each agent declares queryables on ``map/<id>/**`` and ``agent/<id>/*`` answering
with the latest publication of each of its tiles, its state and its intent; a link that opens
asks ``map/*/*``, ``agent/*/state`` and ``agent/*/intent``, and one that sees a teammate's token
appear asks that teammate's keys (all queryables, no consolidation). Replies are applied like
samples — the evidence store is idempotent and states/intents are ordered by sim time, so
overlaps with live samples cost nothing. zenoh-ext's
``AdvancedPublisher`` with a cache does the same job per key, but one publisher (and one
liveliness token) per tile key is hundreds per agent, and the API is marked unstable in
zenoh-python 1.10; the queryable is one declaration per agent on the stable API.

Membership and leases. ``alive/<id>`` tokens live as long as their session: a closed link
withdraws its token at once and a killed process loses it when its link lease runs out
(``ZenohSettings.lease_ms``; on loopback the router sees the TCP reset sooner). A teammate whose
token disappears has its allocation released in the next :meth:`poll`; an intent arriving
from it afterwards is ignored until its token comes back. An allocation whose
``lease_expiry_ms`` is not after the ``now_ms`` given to :meth:`poll` — the owner's sim clock,
which all processes share through the SITL — is released too.

QoS. State is best-effort in spirit: ``CongestionControl.DROP`` (the next one supersedes it)
and ``express`` (no batching, lowest latency). Intents and messages are small and must not
be lost: ``BLOCK`` and ``express``. Tiles are the bulk: ``BLOCK`` (a lost tile would be missing
evidence until that tile changes again) and batched (not express), for throughput. All are
reliable (Zenoh's default on TCP).
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import Enum

import zenoh

from companion import protocol
from companion.protocol import AgentState, DropReason, FipaMessage, Intent, KeyClass, ProtocolError
from companion.zenoh_config import ZenohSettings
from maps.allocation import Allocation as Claim
from maps.grid import CellBounds, GridSpec, OccupancyGrid
from maps.merge import EvidenceStore, TileRejected
from maps.tiles import DEFAULT_TILE_CELLS, Publication, TileLayout, TileStore

LOG = logging.getLogger("skyscout.team")

DEFAULT_INBOX_LIMIT = 200_000
CHANNEL_WAIT_S = 0.005  # wall: how often a blocking poll looks at the channels again (its latency)
ACCOUNTED_CLASSES = (KeyClass.STATE, KeyClass.INTENT, KeyClass.MAP, KeyClass.MSG)


class TeamLinkError(RuntimeError):
    """The link was used in the wrong state (not open, observer publishing, foreign sender)."""


@dataclass(frozen=True)
class TeamLinkConfig:
    """What a link needs to know: its team, its id (None for a read-only observer), the map and Zenoh.

    ``grid_spec`` and ``tile_cells`` must be the team's (every agent maps the same area);
    ``catch_up_timeout_s`` bounds the late-joiner tile query; ``inbox_limit`` bounds the
    samples waiting for :meth:`TeamLink.poll`; ``drop_log_interval_s`` rate-limits the
    warning logged per drop reason (wall time: it is about log volume, not behaviour).
    """

    team: str
    agent_id: int | None
    grid_spec: GridSpec
    zenoh: ZenohSettings
    tile_cells: int = DEFAULT_TILE_CELLS
    catch_up_timeout_s: float = 2.0
    inbox_limit: int = DEFAULT_INBOX_LIMIT
    drop_log_interval_s: float = 5.0

    def __post_init__(self) -> None:
        protocol.validate_team(self.team)
        if self.agent_id is not None:
            protocol.validate_agent_id(self.agent_id)

    @property
    def observer(self) -> bool:
        return self.agent_id is None


@dataclass(frozen=True)
class Allocation:
    """A teammate's allocated frontier (thesis 4.2.2.1): goal and vicinity radius in the world frame [m].

    ``sim_time_ms`` orders intents from one sender; ``as_claim()`` is the planner's view of it.
    """

    agent_id: int
    goal_xy_m: tuple[float, float]
    radius_m: float
    lease_expiry_ms: int
    sim_time_ms: int
    path_cost_m: float

    def as_claim(self) -> Claim:
        """The allocation as ``maps.allocation`` filters frontiers with it."""
        return Claim(self.agent_id, self.goal_xy_m, self.radius_m, self.lease_expiry_ms, self.path_cost_m)


@dataclass(frozen=True)
class PollReport:
    """What one :meth:`TeamLink.poll` did: samples handled, teammates that joined or left, leases released."""

    handled: int = 0
    joined: tuple[int, ...] = ()
    left: tuple[int, ...] = ()
    released: tuple[int, ...] = ()
    dropped: int = 0


@dataclass
class _Traffic:
    """Bytes and messages per key class and direction; shared with Zenoh's threads (queryable replies)."""

    lock: threading.Lock = field(default_factory=threading.Lock)
    counts: dict[str, dict[str, int]] = field(
        default_factory=lambda: {k.value: dict.fromkeys(("tx_bytes", "tx_msgs", "rx_bytes", "rx_msgs"), 0)
                                 for k in ACCOUNTED_CLASSES}
    )

    def add(self, key_class: KeyClass, direction: str, nbytes: int) -> None:
        with self.lock:
            row = self.counts[key_class.value]
            row[f"{direction}_bytes"] += nbytes
            row[f"{direction}_msgs"] += 1

    def snapshot(self) -> dict[str, dict[str, int]]:
        with self.lock:
            return {name: dict(row) for name, row in self.counts.items()}


class _Inbound(Enum):
    SAMPLE = "sample"
    JOINED = "joined"
    LEFT = "left"


def _inbound_sample(sample: zenoh.Sample) -> tuple[_Inbound, str, bytes]:
    return _Inbound.SAMPLE, str(sample.key_expr), sample.payload.to_bytes()


class TeamLink:
    """One process's link to its team over Zenoh; see the module docstring for threads and semantics.

    ``own_grid`` is the agent's live occupancy grid (its sensor model writes it); the link keeps
    a ``TileStore`` over it for publishing and an ``EvidenceStore`` for the merged map. An
    observer (``config.agent_id`` None) has no own grid, publishes nothing and merges every tile.
    """

    def __init__(self, config: TeamLinkConfig, own_grid: OccupancyGrid | None = None):
        self.config = config
        if own_grid is not None and own_grid.spec != config.grid_spec:
            raise TeamLinkError(f"own grid {own_grid.spec} is not the team's {config.grid_spec}")
        if config.observer and own_grid is not None:
            raise TeamLinkError("an observer has no own grid")
        layout = TileLayout(config.grid_spec, config.tile_cells)
        self.own_grid = own_grid if own_grid is not None else OccupancyGrid(config.grid_spec)
        self.evidence = EvidenceStore(self.own_grid, None if config.observer else config.agent_id, layout)
        self._tiles = None if config.observer else TileStore(self.own_grid, config.agent_id, layout)
        self._selectors = protocol.TeamSelectors.for_team(config.team)
        self.states: dict[int, AgentState] = {}
        self.allocations: dict[int, Allocation] = {}
        self.members: set[int] = set()
        self._departed: set[int] = set()
        self._intent_time_ms: dict[int, int] = {}
        self._messages: list[FipaMessage] = []
        self._inbox: queue.Queue = queue.Queue(maxsize=config.inbox_limit)
        self._traffic = _Traffic()
        self._served_lock = threading.Lock()
        self._served: dict[str, tuple[KeyClass, bytes]] = {}  # key -> latest own payload, for late joiners
        self._drop_lock = threading.Lock()
        self._drops: dict[str, int] = {reason.value: 0 for reason in DropReason}
        self._drop_logged_at: dict[DropReason, float] = {}
        self._drops_unlogged: dict[DropReason, int] = {}
        self._session: zenoh.Session | None = None
        self._declared: list = []
        self._channels: list[zenoh.Subscriber] = []  # subscribers whose samples wait in Zenoh's FIFO channels
        self._state_pub = None
        self._intent_pub = None

    # ------------------------------------------------------------------------------------ lifecycle

    def open(self) -> TeamLink:
        """Connect; declare subscribers, then publishers, queryables and token; ask for current payloads.

        Subscribers come first so that nothing published while we catch up falls in a gap. On a
        Zenoh error the session is closed again and the error propagates.
        """
        if self._session is not None:
            raise TeamLinkError("team link already open")
        self._session = zenoh.open(self.config.zenoh.to_config())
        try:
            self._declare_all(self._session)
        except zenoh.ZError:
            self.close()
            raise
        return self

    def _declare_all(self, session: zenoh.Session) -> None:
        cfg = self.config
        subscriptions = [self._selectors.state, self._selectors.intent, self._selectors.map]
        if cfg.observer:
            subscriptions.append(f"{protocol.team_prefix(cfg.team)}/msg/*")
        else:
            subscriptions += [self._selectors.msg_all, protocol.msg_key(cfg.team, cfg.agent_id)]
        declare, remote = self._declared.append, zenoh.Locality.REMOTE
        for selector in subscriptions:
            channel = zenoh.handlers.FifoChannel(cfg.inbox_limit)
            self._channels.append(session.declare_subscriber(selector, channel, allowed_origin=remote))
            declare(self._channels[-1])
        liveliness = session.liveliness()
        declare(liveliness.declare_subscriber(self._selectors.alive, self._handle_liveliness, history=True))
        if not cfg.observer:
            team, own = cfg.team, cfg.agent_id
            self._state_pub = session.declare_publisher(
                protocol.state_key(team, own), congestion_control=zenoh.CongestionControl.DROP, express=True
            )
            self._intent_pub = session.declare_publisher(
                protocol.intent_key(team, own), congestion_control=zenoh.CongestionControl.BLOCK, express=True
            )
            declare(self._state_pub)
            declare(self._intent_pub)
            for selector in (protocol.agent_tiles_selector(team, own), protocol.agent_selector(team, own)):
                declare(session.declare_queryable(selector, self._handle_query, complete=True))
            declare(liveliness.declare_token(protocol.alive_key(team, own)))
        self._catch_up(self._selectors.map, self._selectors.state, self._selectors.intent)

    def close(self) -> None:
        """Withdraw the token and declarations and close the session; teammates see us leave at once."""
        if self._session is None:
            return
        for declared in reversed(self._declared):
            declared.undeclare()
        self._declared.clear()
        self._channels.clear()
        self._state_pub = self._intent_pub = None
        self._session.close()
        self._session = None

    @property
    def connected(self) -> bool:
        """True while the session reaches the team: a router (client mode) or a router or peer.

        Zenoh re-connects by itself after a router restart, so this can turn True again; the
        companion feeds it to its LostLink context. Asks the session each time (a few µs), so
        call it at the agent's rate, not per sample.
        """
        if self._session is None:
            return False
        info = self._session.info
        return any(True for _ in info.routers_zid()) or any(True for _ in info.peers_zid())

    def __enter__(self) -> TeamLink:
        return self.open()

    def __exit__(self, *_exc) -> None:
        self.close()

    @property
    def is_open(self) -> bool:
        return self._session is not None

    # ----------------------------------------------------------------------------------- publishing

    def publish_state(self, state: AgentState) -> None:
        payload = self._own(state).encode()
        self._serve(str(self._state_pub.key_expr), KeyClass.STATE, payload)
        self._state_pub.put(payload)
        self._traffic.add(KeyClass.STATE, "tx", len(payload))

    def publish_intent(self, intent: Intent) -> None:
        """Inform the team of our allocation (or, with ``goal_xy_m`` None, of its release)."""
        payload = self._own(intent).encode()
        self._serve(str(self._intent_pub.key_expr), KeyClass.INTENT, payload)
        self._intent_pub.put(payload)
        self._traffic.add(KeyClass.INTENT, "tx", len(payload))

    def send(self, message: FipaMessage) -> None:
        """Send a FIPA message: one copy per receiver on ``msg/<r>``, or one on ``msg/all``."""
        payload = self._own(message).encode()
        for key in message.keys(self.config.team):
            self._session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
            self._traffic.add(KeyClass.MSG, "tx", len(payload))

    def mark_changed(self, bounds: CellBounds) -> None:
        """Tell the link that the sensor model changed ``bounds`` of the own grid."""
        if self._tiles is None:
            raise TeamLinkError("an observer has no own grid")
        self._tiles.mark_changed(bounds)
        self.evidence.refresh_own(bounds)

    def publish_tiles(self, now_ms: int, min_interval_ms: int = 0) -> int:
        """Publish the dirty tiles whose content changed (``TileStore.publish``); returns how many."""
        self._require_publisher()
        publications = self._tiles.publish(now_ms, min_interval_ms)
        self.put_tiles(publications)
        return len(publications)

    def put_tiles(self, publications: Iterable[Publication]) -> None:
        """Put already encoded tiles of our own evidence on the wire and serve them to late joiners."""
        self._require_publisher()
        team, own = self.config.team, self.config.agent_id
        for publication in publications:
            tile = publication.tile
            if tile.source_id != own:
                raise TeamLinkError(f"tile of source {tile.source_id} is not ours ({own})")
            key = protocol.tile_key(team, own, tile.tile_x, tile.tile_y)
            self._serve(key, KeyClass.MAP, publication.payload)
            self._session.put(key, publication.payload, congestion_control=zenoh.CongestionControl.BLOCK)
            self._traffic.add(KeyClass.MAP, "tx", len(publication.payload))

    def _serve(self, key: str, key_class: KeyClass, payload: bytes) -> None:
        with self._served_lock:
            self._served[key] = (key_class, payload)

    def _own(self, message):
        self._require_publisher()
        if message.sender != self.config.agent_id:
            raise TeamLinkError(f"sender {message.sender} is not this link's agent {self.config.agent_id}")
        return message

    def _require_publisher(self) -> None:
        if self._session is None:
            raise TeamLinkError("team link is not open")
        if self.config.observer:
            raise TeamLinkError("an observer link publishes nothing")

    # ------------------------------------------------------------------------------ zenoh's threads

    def _enqueue(self, item: tuple) -> None:
        try:
            self._inbox.put_nowait(item)
        except queue.Full:
            self._count_drop(ProtocolError(DropReason.BACKLOG, "inbox", f"{self.config.inbox_limit} waiting"))

    def _handle_reply(self, reply: zenoh.Reply) -> None:
        sample = reply.ok
        if sample is not None and sample.kind == zenoh.SampleKind.PUT:
            self._enqueue(_inbound_sample(sample))

    def _handle_liveliness(self, sample: zenoh.Sample) -> None:
        kind = _Inbound.JOINED if sample.kind == zenoh.SampleKind.PUT else _Inbound.LEFT
        self._enqueue((kind, str(sample.key_expr), b""))

    def _handle_query(self, query: zenoh.Query) -> None:
        """Answer a late joiner with the latest own payload of every key its selector matches."""
        with self._served_lock:
            served = list(self._served.items())
        wanted = query.key_expr
        for key, (key_class, payload) in served:
            if wanted.intersects(key):
                query.reply(key, payload)
                self._traffic.add(key_class, "tx", len(payload))

    def _catch_up(self, *selectors: str) -> None:
        """Ask every matching queryable for its current payloads; replies arrive like samples."""
        for selector in selectors:
            self._session.get(
                selector, self._handle_reply, target=zenoh.QueryTarget.ALL,
                consolidation=zenoh.ConsolidationMode.NONE, timeout=self.config.catch_up_timeout_s,
                allowed_destination=zenoh.Locality.REMOTE,
            )

    # ---------------------------------------------------------------------------- the owner's thread

    def poll(self, now_ms: int, timeout_s: float = 0.0, max_items: int | None = None) -> PollReport:
        """Apply what arrived (waiting up to ``timeout_s`` for the first item), then release expired leases.

        ``now_ms`` is the owner's sim clock. Bad samples are dropped, counted and logged; nothing
        raised by a teammate's data escapes.
        """
        handled, dropped, joined, left = 0, 0, [], []
        deadline_s = time.monotonic() + timeout_s if timeout_s > 0.0 else None
        while max_items is None or handled + dropped < max_items:
            item = self._take(deadline_s)
            if item is None:
                break
            deadline_s = None
            kind, key, payload = item
            try:
                change = self._apply(kind, key, payload)
            except ProtocolError as error:
                self._count_drop(error, key)
                dropped += 1
                continue
            handled += 1
            if change is not None:
                (joined if kind is _Inbound.JOINED else left).append(change)
        released = self._expire(now_ms)
        return PollReport(handled, tuple(joined), tuple(left), tuple(released), dropped)

    def _take(self, deadline_s: float | None) -> tuple[_Inbound, str, bytes] | None:
        """The next inbound item: membership and replies first, then the channels' samples; None
        when nothing waits, after waiting until ``deadline_s`` (monotonic) if given."""
        while True:
            with contextlib.suppress(queue.Empty):
                return self._inbox.get_nowait()
            for subscriber in self._channels:
                while (sample := subscriber.try_recv()) is not None:
                    if sample.kind == zenoh.SampleKind.PUT:
                        return _inbound_sample(sample)
            remaining_s = None if deadline_s is None else deadline_s - time.monotonic()
            if remaining_s is None or remaining_s <= 0.0:
                return None
            with contextlib.suppress(queue.Empty):  # channels cannot be waited on together: look again soon
                return self._inbox.get(timeout=min(remaining_s, CHANNEL_WAIT_S))

    def _apply(self, kind: _Inbound, key_text: str, payload: bytes) -> int | None:
        key = protocol.parse_key(key_text)
        if key.team != self.config.team:
            raise ProtocolError(DropReason.BAD_KEY, "key", f"team {key.team!r} is not ours")
        if kind is not _Inbound.SAMPLE:
            return self._apply_membership(kind, key)
        if key.key_class is KeyClass.ALIVE:
            raise ProtocolError(DropReason.BAD_KEY, "key", "alive keys carry no samples")
        if key.key_class is not KeyClass.MSG and key.agent_id == self.config.agent_id:
            return None  # our own key: only an impostor publishes there, and we know our own picture
        self._traffic.add(key.key_class, "rx", len(payload))
        if key.key_class is KeyClass.MAP:
            tile = protocol.decode_tile_sample(key, payload)
            try:
                self.evidence.receive(tile)
            except TileRejected as error:
                raise ProtocolError(DropReason.MALFORMED, "tile", str(error)) from None
            return None
        message = protocol.decode_json_sample(key, payload)
        if isinstance(message, AgentState):
            held = self.states.get(message.sender)
            if held is None or held.sim_time_ms <= message.sim_time_ms:
                self.states[message.sender] = message
        elif isinstance(message, Intent):
            self._apply_intent(message)
        else:
            self._messages.append(message)
        return None

    def _apply_membership(self, kind: _Inbound, key: protocol.ParsedKey) -> int | None:
        if key.key_class is not KeyClass.ALIVE:
            raise ProtocolError(DropReason.BAD_KEY, "key", "liveliness outside alive/")
        agent_id = key.agent_id
        if agent_id == self.config.agent_id:
            return None
        if kind is _Inbound.JOINED:
            self._departed.discard(agent_id)
            if agent_id in self.members:
                return None
            self.members.add(agent_id)
            if self._session is not None:
                team = self.config.team
                self._catch_up(protocol.agent_tiles_selector(team, agent_id),
                               protocol.agent_selector(team, agent_id))
            return agent_id
        self._departed.add(agent_id)
        self.allocations.pop(agent_id, None)
        if agent_id not in self.members:
            return None
        self.members.discard(agent_id)
        return agent_id

    def _apply_intent(self, intent: Intent) -> None:
        if intent.sender in self._departed:
            return
        # The newest intent per sender wins, releases included: a late catch-up reply carrying an
        # older claim must not resurrect an allocation its owner has already released.
        if intent.sim_time_ms < self._intent_time_ms.get(intent.sender, -1):
            return
        self._intent_time_ms[intent.sender] = intent.sim_time_ms
        if intent.goal_xy_m is None:
            self.allocations.pop(intent.sender, None)
            return
        self.allocations[intent.sender] = Allocation(
            intent.sender, intent.goal_xy_m, intent.radius_m, intent.lease_expiry_ms, intent.sim_time_ms,
            intent.path_cost_m,
        )

    def _expire(self, now_ms: int) -> list[int]:
        expired = [agent for agent, a in self.allocations.items() if a.lease_expiry_ms <= now_ms]
        for agent in expired:
            del self.allocations[agent]
        return expired

    def _count_drop(self, error: ProtocolError, key: str = "") -> None:
        """Count a dropped sample; log at most one warning per reason per interval (may run on any thread)."""
        reason, now = error.reason, time.monotonic()
        with self._drop_lock:
            self._drops[reason.value] += 1
            last = self._drop_logged_at.get(reason)
            if last is not None and now - last < self.config.drop_log_interval_s:
                self._drops_unlogged[reason] = self._drops_unlogged.get(reason, 0) + 1
                return
            self._drop_logged_at[reason] = now
            suppressed = self._drops_unlogged.pop(reason, 0)
        LOG.warning("team %s: dropped %s on %.80s: %s (+%d more since last report)",
                    self.config.team, reason.value, key, error, suppressed)

    # ------------------------------------------------------------------------------------ the picture

    @property
    def merged(self) -> OccupancyGrid:
        """The team's merged belief (own + Σ teammates' latest tiles); read-only for callers."""
        return self.evidence.merged

    def take_messages(self) -> list[FipaMessage]:
        """The FIPA messages received since the last call, oldest first."""
        messages, self._messages = self._messages, []
        return messages

    def drops(self) -> dict[str, int]:
        """Dropped inbound samples per ``DropReason``."""
        with self._drop_lock:
            return dict(self._drops)

    def traffic(self) -> dict[str, dict[str, int]]:
        """Per key class (state, intent, map, msg): tx/rx bytes and messages, for ``team_bytes``."""
        return self._traffic.snapshot()
