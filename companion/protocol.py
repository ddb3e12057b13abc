"""Every team message and key expression of skyscout, declared once (DESIGN.md, "Team protocol").

Keys live under ``skyscout/<team>/``:

| key                       | message                                  | encoding            |
|---------------------------|------------------------------------------|---------------------|
| ``agent/<id>/state``      | :class:`AgentState`                      | JSON                |
| ``agent/<id>/intent``     | :class:`Intent` (a FIPA ``inform``)      | JSON                |
| ``map/<id>/<tx>_<ty>``    | a ``maps.tiles.Tile`` of ``<id>``'s own  | ``maps.tiles`` codec |
| ``msg/<id>``, ``msg/all`` | :class:`FipaMessage`                     | JSON envelope       |
| ``alive/<id>``            | liveliness token                         | —                   |

``<id>`` is the agent id, the companion's ``--id`` (an integer 0..65535, the tiles' source id);
``<team>`` a name of ``[A-Za-z0-9_-]``. Each JSON message is a frozen dataclass with
``encode() -> bytes`` and a ``decode(bytes)`` classmethod that validates everything a teammate
(or an attacker on the network) could get wrong: the JSON itself, the exact field set, types
(a bool is not a number), ranges, NaN and infinities, string sizes and id formats, the schema
version. Every failure is a :class:`ProtocolError` that names the field and says which
:class:`DropReason` the link counts it under. :func:`decode_json_sample` joins key and payload
and rejects a payload whose sender is not the id in its key (spoofing); :func:`decode_tile_sample`
does the same for tiles.

JSON was chosen over a binary struct for state, intent and messages: they travel at ~2 Hz per
agent, are a few hundred bytes, and stay readable in ``z_sub`` and recordings; only tiles, the
bulk of the traffic, are binary. Unknown fields are rejected rather than ignored: a new field
comes with a new schema version, so a mismatch is visible instead of silently half-understood.
This module does no I/O and never imports zenoh.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import StrEnum
from types import MappingProxyType
from typing import Any, ClassVar, Self, TypeVar

from maps.tiles import FORMAT_VERSION as TILE_FORMAT_VERSION
from maps.tiles import MAGIC as TILE_MAGIC
from maps.tiles import Tile, TileDecodeError, decode_tile

SCHEMA_VERSION = 1
KEY_ROOT = "skyscout"
BROADCAST = "all"  # the receiver part of ``msg/all``

TEAM_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,31}")
MAX_AGENT_ID = 65_535  # the tile header's u16 source id
_AGENT_ID_PART = re.compile(r"0|[1-9][0-9]{0,4}")
TOKEN_PATTERN = re.compile(r"[A-Za-z0-9_.:-]{1,64}")  # modes, context names, conversation ids

MAX_SIM_TIME_MS = 2**53  # exact in a JSON double
MAX_ABS_XY_M = 1.0e6
MAX_SPEED_M_S = 200.0
MAX_ALT_M = 20_000.0
MAX_RADIUS_M = 100_000.0
MAX_DISTANCE_M = 1.0e7
MAX_PATH_POINTS = 32
MAX_PATH_COST_M = 1.0e9
MAX_TILE_INDEX = 65_535
MAX_RECEIVERS = 64
MAX_CONTENT_BYTES = 8192


class DropReason(StrEnum):
    """Why an inbound sample was dropped; the link counts drops per reason."""

    BAD_KEY = "bad_key"
    OVERSIZED = "oversized"
    MALFORMED = "malformed"
    WRONG_VERSION = "wrong_version"
    SPOOFED = "spoofed"
    BACKLOG = "backlog"  # the owner did not poll and the inbound queue was full


class ProtocolError(ValueError):
    """A key or payload that does not follow the protocol; ``field`` names what is wrong."""

    def __init__(self, reason: DropReason, field: str, detail: str):
        super().__init__(f"{field}: {detail} ({reason.value})")
        self.reason = reason
        self.field = field
        self.detail = detail


class KeyClass(StrEnum):
    """The kinds of key under a team; bandwidth is accounted per class."""

    STATE = "state"
    INTENT = "intent"
    MAP = "map"
    MSG = "msg"
    ALIVE = "alive"


MAX_PAYLOAD_BYTES: Mapping[KeyClass, int] = MappingProxyType(
    {
        KeyClass.STATE: 4096,  # worst case with a full path is ~2.2 KiB
        KeyClass.INTENT: 1024,
        KeyClass.MAP: 16_384,  # a 32 × 32 int8 tile is 1 KiB raw (+ 34 B header); compressed less
        KeyClass.MSG: 16_384,
        KeyClass.ALIVE: 0,
    }
)


class Performative(StrEnum):
    """The 22 FIPA-ACL performatives (thesis 2.2.3.1, Tables 2.1–2.5), spelled as FIPA spells them."""

    # passing information (Table 2.1)
    CONFIRM = "confirm"
    DISCONFIRM = "disconfirm"
    INFORM = "inform"
    INFORM_IF = "inform-if"
    INFORM_REF = "inform-ref"
    # requesting information (Table 2.2; cancel is also an action)
    CANCEL = "cancel"
    QUERY_IF = "query-if"
    QUERY_REF = "query-ref"
    SUBSCRIBE = "subscribe"
    # error handling (Table 2.3)
    FAILURE = "failure"
    NOT_UNDERSTOOD = "not-understood"
    # performing actions (Table 2.4)
    AGREE = "agree"
    PROPAGATE = "propagate"
    PROXY = "proxy"
    REFUSE = "refuse"
    REQUEST = "request"
    REQUEST_WHEN = "request-when"
    REQUEST_WHENEVER = "request-whenever"
    # negotiation (Table 2.5)
    ACCEPT_PROPOSAL = "accept-proposal"
    CFP = "cfp"
    PROPOSE = "propose"
    REJECT_PROPOSAL = "reject-proposal"


# ---------------------------------------------------------------------------------------------- keys


def validate_agent_id(value: object, field: str = "agent_id") -> int:
    """An agent id: the companion's ``--id``, an integer 0..65535 (the tiles' source id)."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_AGENT_ID:
        raise ProtocolError(DropReason.MALFORMED, field, f"not an agent id 0..{MAX_AGENT_ID}: {value!r:.40}")
    return value


def validate_team(value: object) -> str:
    """A team name: 1–32 of ``[A-Za-z0-9_-]``, not starting with ``_`` or ``-`` (no key wildcards)."""
    if not isinstance(value, str) or not TEAM_PATTERN.fullmatch(value):
        raise ProtocolError(DropReason.MALFORMED, "team", f"not a team name: {value!r:.40}")
    return value


def _parse_agent_id(part: str) -> int:
    if not _AGENT_ID_PART.fullmatch(part) or int(part) > MAX_AGENT_ID:
        raise ProtocolError(DropReason.BAD_KEY, "key", f"not an agent id: {part[:40]!r}")
    return int(part)


def team_prefix(team: str) -> str:
    """``skyscout/<team>``: the root of every key of one team (validated, so no wildcard slips in)."""
    return f"{KEY_ROOT}/{validate_team(team)}"


def state_key(team: str, agent_id: int) -> str:
    """``agent/<id>/state``: where :class:`AgentState` of ``agent_id`` is published."""
    return f"{team_prefix(team)}/agent/{validate_agent_id(agent_id)}/state"


def intent_key(team: str, agent_id: int) -> str:
    """``agent/<id>/intent``: where :class:`Intent` of ``agent_id`` is published."""
    return f"{team_prefix(team)}/agent/{validate_agent_id(agent_id)}/intent"


def tile_key(team: str, agent_id: int, tile_x: int, tile_y: int) -> str:
    """``map/<id>/<tx>_<ty>``: tile column ``tx`` and row ``ty`` of ``agent_id``'s own evidence."""
    for name, index in (("tile_x", tile_x), ("tile_y", tile_y)):
        if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index <= MAX_TILE_INDEX:
            raise ProtocolError(DropReason.MALFORMED, name, f"not a tile index: {index!r}")
    return f"{team_prefix(team)}/map/{validate_agent_id(agent_id)}/{tile_x}_{tile_y}"


def agent_tiles_selector(team: str, agent_id: int) -> str:
    """Every tile of one agent: what its queryable answers and a late joiner asks for."""
    return f"{team_prefix(team)}/map/{validate_agent_id(agent_id)}/**"


def agent_selector(team: str, agent_id: int) -> str:
    """The state and intent of one agent: its second queryable."""
    return f"{team_prefix(team)}/agent/{validate_agent_id(agent_id)}/*"


def msg_key(team: str, receiver: int | None) -> str:
    """``msg/<receiver>``, or ``msg/all`` for the whole team when ``receiver`` is None."""
    part = BROADCAST if receiver is None else validate_agent_id(receiver, "receiver")
    return f"{team_prefix(team)}/msg/{part}"


def alive_key(team: str, agent_id: int) -> str:
    """``alive/<id>``: the liveliness token ``agent_id`` holds while its link is open."""
    return f"{team_prefix(team)}/alive/{validate_agent_id(agent_id)}"


@dataclass(frozen=True)
class TeamSelectors:
    """The wildcard key expressions one team link subscribes to."""

    state: str
    intent: str
    map: str
    msg_all: str
    alive: str

    @classmethod
    def for_team(cls, team: str) -> Self:
        prefix = team_prefix(team)
        return cls(
            state=f"{prefix}/agent/*/state",
            intent=f"{prefix}/agent/*/intent",
            map=f"{prefix}/map/*/*",
            msg_all=f"{prefix}/msg/{BROADCAST}",
            alive=f"{prefix}/alive/*",
        )


@dataclass(frozen=True)
class ParsedKey:
    """A key taken apart; ``agent_id`` is the owner (for ``msg`` the receiver, None for ``msg/all``)."""

    team: str
    key_class: KeyClass
    agent_id: int | None
    tile_xy: tuple[int, int] | None = None


_TILE_PART = re.compile(r"(0|[1-9][0-9]{0,4})_(0|[1-9][0-9]{0,4})")


def parse_key(key: str) -> ParsedKey:
    """Take a concrete skyscout key apart; raises :class:`ProtocolError` (BAD_KEY) for anything else."""
    return _parse_key_text(str(key))


@functools.lru_cache(maxsize=4096)
def _parse_key_text(key: str) -> ParsedKey:
    """``parse_key`` for the text, remembered: a team's keys are a few thousand (tiles, states), each
    heard again every second or so, and taking one apart cost more than decoding a small state's
    numbers. A bad key raises every time (an exception is not cached)."""
    parts = key.split("/")

    def bad(detail: str) -> ProtocolError:
        return ProtocolError(DropReason.BAD_KEY, "key", f"{detail}: {key[:80]!r}")

    if len(parts) < 4 or parts[0] != KEY_ROOT:
        raise bad("not a skyscout key")
    try:
        team = validate_team(parts[1])
        kind, rest = parts[2], parts[3:]
        if kind == "agent" and len(rest) == 2 and rest[1] in (KeyClass.STATE, KeyClass.INTENT):
            return ParsedKey(team, KeyClass(rest[1]), _parse_agent_id(rest[0]))
        if kind == "map" and len(rest) == 2:
            match = _TILE_PART.fullmatch(rest[1])
            if match is None or max(int(match[1]), int(match[2])) > MAX_TILE_INDEX:
                raise bad("bad tile part")
            return ParsedKey(team, KeyClass.MAP, _parse_agent_id(rest[0]), (int(match[1]), int(match[2])))
        if kind == "msg" and len(rest) == 1:
            receiver = None if rest[0] == BROADCAST else _parse_agent_id(rest[0])
            return ParsedKey(team, KeyClass.MSG, receiver)
        if kind == "alive" and len(rest) == 1:
            return ParsedKey(team, KeyClass.ALIVE, _parse_agent_id(rest[0]))
    except ProtocolError as error:
        if error.reason is DropReason.BAD_KEY:
            raise
        raise bad(error.detail) from None
    raise bad("unknown key layout")


# ------------------------------------------------------------------------------------- field checks


def _as_float(name: str, value: int | float) -> float:
    """``float(value)``; a JSON integer beyond a float's range is MALFORMED, not an OverflowError."""
    try:
        return float(value)
    except OverflowError:
        raise ProtocolError(DropReason.MALFORMED, name, f"an integer of {value.bit_length()} bits") from None


class _Fields:
    """Reads one decoded JSON object field by field; every error names the field."""

    def __init__(self, obj: object, names: frozenset[str]):
        if not isinstance(obj, dict):
            raise ProtocolError(DropReason.MALFORMED, "payload", "not a JSON object")
        version = obj.get("schema")
        if version != SCHEMA_VERSION:
            reason = DropReason.MALFORMED if "schema" not in obj else DropReason.WRONG_VERSION
            raise ProtocolError(reason, "schema", f"expected {SCHEMA_VERSION}, got {version!r:.20}")
        missing, extra = names - obj.keys(), obj.keys() - names
        if missing:
            raise ProtocolError(DropReason.MALFORMED, sorted(missing)[0], "missing")
        if extra:
            raise ProtocolError(DropReason.MALFORMED, str(sorted(extra)[0])[:40], "unknown field")
        self._obj = obj

    def raw(self, name: str) -> Any:
        return self._obj[name]

    def number(self, name: str, low: float, high: float) -> float:
        value = self._obj[name]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ProtocolError(DropReason.MALFORMED, name, f"not a number: {value!r:.40}")
        value = _as_float(name, value)
        if not math.isfinite(value) or not low <= value <= high:
            raise ProtocolError(DropReason.MALFORMED, name, f"{value!r} outside [{low}, {high}]")
        return value

    def integer(self, name: str, low: int, high: int) -> int:
        value = self._obj[name]
        if isinstance(value, bool) or not isinstance(value, int):
            raise ProtocolError(DropReason.MALFORMED, name, f"not an integer: {value!r:.40}")
        if not low <= value <= high:
            raise ProtocolError(DropReason.MALFORMED, name, f"{value} outside [{low}, {high}]")
        return value

    def vector(self, name: str, length: int, limit: float) -> tuple[float, ...]:
        value = self._obj[name]
        if not isinstance(value, list) or len(value) != length:
            raise ProtocolError(DropReason.MALFORMED, name, f"not a list of {length} numbers")
        return tuple(_Fields._element(name, item, limit) for item in value)

    @staticmethod
    def _element(name: str, item: object, limit: float) -> float:
        if isinstance(item, bool) or not isinstance(item, int | float):
            raise ProtocolError(DropReason.MALFORMED, name, f"element {item!r:.20} is not a finite number")
        value = _as_float(name, item)
        if not math.isfinite(value):
            raise ProtocolError(DropReason.MALFORMED, name, f"element {item!r:.20} is not a finite number")
        if abs(value) > limit:
            raise ProtocolError(DropReason.MALFORMED, name, f"element {item} beyond ±{limit}")
        return value

    def boolean(self, name: str) -> bool:
        value = self._obj[name]
        if not isinstance(value, bool):
            raise ProtocolError(DropReason.MALFORMED, name, f"not a boolean: {value!r:.40}")
        return value

    def optional_integer(self, name: str, low: int, high: int) -> int | None:
        return None if self._obj[name] is None else self.integer(name, low, high)

    def optional_vector(self, name: str, length: int, limit: float) -> tuple[float, ...] | None:
        return None if self._obj[name] is None else self.vector(name, length, limit)

    def points(self, name: str, max_points: int, limit: float) -> tuple[tuple[float, float], ...]:
        value = self._obj[name]
        if not isinstance(value, list) or len(value) > max_points:
            raise ProtocolError(DropReason.MALFORMED, name, f"not a list of at most {max_points} points")
        # the common case checked in C-level loops (a state's path is up to 64 points, a dozen
        # teammates' states a sim second); a failure is named element by element below
        if all(type(item) is list and len(item) == 2 for item in value):
            coordinates = [c for item in value for c in item]
            with contextlib.suppress(OverflowError):  # an integer beyond float: named below
                if (all(type(c) is float or type(c) is int for c in coordinates)
                        and all(map(math.isfinite, coordinates))
                        and max(map(abs, coordinates), default=0) <= limit):
                    return tuple((float(x), float(y)) for x, y in value)
        points = []
        for item in value:
            if not isinstance(item, list) or len(item) != 2:
                raise ProtocolError(DropReason.MALFORMED, name, f"point {item!r:.30} is not [x, y]")
            points.append((self._element(name, item[0], limit), self._element(name, item[1], limit)))
        return tuple(points)

    def token(self, name: str) -> str:
        value = self._obj[name]
        if not isinstance(value, str) or not TOKEN_PATTERN.fullmatch(value):
            raise ProtocolError(DropReason.MALFORMED, name, f"not a token: {value!r:.40}")
        return value

    def optional_token(self, name: str) -> str | None:
        return None if self._obj[name] is None else self.token(name)

    def agent_id(self, name: str) -> int:
        return validate_agent_id(self._obj[name], name)


# NaN/Infinity parse into floats so that the field check names the field that holds them. One
# decoder for every payload: json.loads with any option builds a new decoder per call (a third of
# a state's 27 µs of parsing).
_JSON_DECODER = json.JSONDecoder(parse_constant=float)


def _load_json(payload: bytes, key_class: KeyClass) -> object:
    if not isinstance(payload, bytes | bytearray | memoryview):
        raise ProtocolError(DropReason.MALFORMED, "payload", f"not bytes: {type(payload).__name__}")
    if len(payload) > MAX_PAYLOAD_BYTES[key_class]:
        raise ProtocolError(
            DropReason.OVERSIZED, "payload", f"{len(payload)} bytes > {MAX_PAYLOAD_BYTES[key_class]}"
        )
    try:
        return _JSON_DECODER.decode(bytes(payload).decode("utf-8"))
    except (ValueError, RecursionError) as error:  # JSONDecodeError, bad UTF-8, a 5000-digit integer
        raise ProtocolError(DropReason.MALFORMED, "payload", f"not JSON: {error}") from None


class _JsonMessage:
    """What the JSON messages share on the wire: ``schema``, their constant fields, their dataclass fields.

    The wire object is derived from the dataclass fields (tuples become JSON lists), so each field
    is declared once, in its dataclass, and checked once, in its ``decode``; ``FIELDS``, the exact
    key set a decoder accepts, is derived by :func:`_json_message`. The rejected alternative, a
    hand-written dict per message and a literal field set beside it, kept three lists of the same
    names in step by hand.
    """

    WIRE_CONSTANTS: ClassVar[Mapping[str, str]] = MappingProxyType({})
    FIELDS: ClassVar[frozenset[str]] = frozenset()

    def encode_unchecked(self) -> bytes:
        """The JSON payload, without checking that teammates would accept it."""
        wire: dict[str, Any] = {"schema": SCHEMA_VERSION, **self.WIRE_CONSTANTS}
        wire.update((f.name, getattr(self, f.name)) for f in dataclasses.fields(self))  # type: ignore[arg-type]
        return json.dumps(wire, separators=(",", ":")).encode("utf-8")

    def encode(self) -> bytes:
        """The JSON payload, run through ``decode`` first: we never publish what teammates would drop."""
        try:
            payload = self.encode_unchecked()
        except (TypeError, ValueError) as error:
            raise ProtocolError(DropReason.MALFORMED, "content", f"not JSON-encodable: {error}") from None
        type(self).decode(payload)  # type: ignore[attr-defined]
        return payload


_Message = TypeVar("_Message", bound=_JsonMessage)


def _json_message(cls: type[_Message]) -> type[_Message]:
    """Derive ``cls.FIELDS`` from its dataclass fields; stacked above ``@dataclass``."""
    names = (f.name for f in dataclasses.fields(cls))  # type: ignore[arg-type]
    cls.FIELDS = frozenset({"schema", *cls.WIRE_CONSTANTS, *names})
    return cls


# ------------------------------------------------------------------------------------------ messages


@_json_message
@dataclass(frozen=True)
class AgentState(_JsonMessage):
    """``agent/<id>/state``, ~2 Hz sim: where an agent is and how it is doing.

    Position both geodetic (``lat_deg``, ``lon_deg``, ``alt_m`` above the world origin's
    altitude) and in the world frame (``x_m`` east, ``y_m`` south, see ``maps.geo``);
    ``vel_ned_m_s`` in NED; ``mode`` the autopilot's flight mode name; ``context`` the
    CxBR context active now; fractions in [0, 1] (``health_frac`` 1 = undamaged).

    What the ground station and the launcher watch: ``subcontext`` (the active sub-context, or
    None), ``armed``/``in_air`` as the autopilot reports them, ``goal_xy_m`` and ``path_xy_m``
    (the allocated frontier and the waypoints being flown, world frame, at most
    ``MAX_PATH_POINTS``), ``distance_m`` flown since take-off, ``status`` (the mission's
    progress word: e.g. ``launching``, ``exploring``, ``starved``, ``done``, ``returning``,
    ``landed``) and ``takeoff_time_ms`` (sim time of the first take-off, None before).
    """

    sender: int
    sim_time_ms: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    x_m: float
    y_m: float
    vel_ned_m_s: tuple[float, float, float]
    mode: str
    context: str
    fuel_frac: float
    battery_frac: float
    health_frac: float
    subcontext: str | None = None
    armed: bool = False
    in_air: bool = False
    goal_xy_m: tuple[float, float] | None = None
    path_xy_m: tuple[tuple[float, float], ...] = ()
    distance_m: float = 0.0
    status: str = "idle"
    takeoff_time_ms: int | None = None

    @classmethod
    def decode(cls, payload: bytes) -> Self:
        f = _Fields(_load_json(payload, KeyClass.STATE), cls.FIELDS)
        return cls(
            sender=f.agent_id("sender"),
            sim_time_ms=f.integer("sim_time_ms", 0, MAX_SIM_TIME_MS),
            lat_deg=f.number("lat_deg", -90.0, 90.0),
            lon_deg=f.number("lon_deg", -180.0, 180.0),
            alt_m=f.number("alt_m", -MAX_ALT_M, MAX_ALT_M),
            x_m=f.number("x_m", -MAX_ABS_XY_M, MAX_ABS_XY_M),
            y_m=f.number("y_m", -MAX_ABS_XY_M, MAX_ABS_XY_M),
            vel_ned_m_s=f.vector("vel_ned_m_s", 3, MAX_SPEED_M_S),  # type: ignore[arg-type]
            mode=f.token("mode"),
            context=f.token("context"),
            fuel_frac=f.number("fuel_frac", 0.0, 1.0),
            battery_frac=f.number("battery_frac", 0.0, 1.0),
            health_frac=f.number("health_frac", 0.0, 1.0),
            subcontext=f.optional_token("subcontext"),
            armed=f.boolean("armed"),
            in_air=f.boolean("in_air"),
            goal_xy_m=f.optional_vector("goal_xy_m", 2, MAX_ABS_XY_M),  # type: ignore[arg-type]
            path_xy_m=f.points("path_xy_m", MAX_PATH_POINTS, MAX_ABS_XY_M),
            distance_m=f.number("distance_m", 0.0, MAX_DISTANCE_M),
            status=f.token("status"),
            takeoff_time_ms=f.optional_integer("takeoff_time_ms", 0, MAX_SIM_TIME_MS),
        )


@_json_message
@dataclass(frozen=True)
class Intent(_JsonMessage):
    """``agent/<id>/intent``: a FIPA ``inform`` of the frontier goal an agent has allocated (thesis 4.2.2.1).

    ``goal_xy_m`` is the allocated frontier point in the world frame and ``radius_m`` the
    vicinity teammates filter out around it (the sensor-based estimate); the allocation holds
    until ``lease_expiry_ms`` on the sender's sim clock unless renewed. ``goal_xy_m`` None
    releases the sender's allocation (goal reached or given up). ``path_cost_m`` is the
    cost of the sender's planned path to the goal (metres of flight, weighted by the cost map):
    when two agents claim the same frontier at once the lower cost keeps it, ties to the lower id
    (``maps.allocation``), so every receiver resolves the conflict the same way.
    """

    sender: int
    sim_time_ms: int
    goal_xy_m: tuple[float, float] | None
    radius_m: float
    lease_expiry_ms: int
    path_cost_m: float

    WIRE_CONSTANTS = MappingProxyType({"performative": Performative.INFORM.value})

    @classmethod
    def decode(cls, payload: bytes) -> Self:
        f = _Fields(_load_json(payload, KeyClass.INTENT), cls.FIELDS)
        if f.raw("performative") != Performative.INFORM.value:
            raise ProtocolError(DropReason.MALFORMED, "performative", "an intent is a FIPA inform")
        sim_time_ms = f.integer("sim_time_ms", 0, MAX_SIM_TIME_MS)
        goal = None if f.raw("goal_xy_m") is None else f.vector("goal_xy_m", 2, MAX_ABS_XY_M)
        return cls(
            sender=f.agent_id("sender"),
            sim_time_ms=sim_time_ms,
            goal_xy_m=goal,  # type: ignore[arg-type]
            radius_m=f.number("radius_m", 0.0, MAX_RADIUS_M),
            lease_expiry_ms=f.integer("lease_expiry_ms", sim_time_ms, MAX_SIM_TIME_MS),
            path_cost_m=f.number("path_cost_m", 0.0, MAX_PATH_COST_M),
        )


def _content_size(content: object) -> int:
    try:
        return len(json.dumps(content, separators=(",", ":"), allow_nan=False))
    except ValueError:
        raise ProtocolError(DropReason.MALFORMED, "content", "holds a non-finite number") from None


@_json_message
@dataclass(frozen=True)
class FipaMessage(_JsonMessage):
    """``msg/<id>`` or ``msg/all``: a FIPA-ACL message (thesis 2.2.3.1, Figure 2.2).

    ``receivers`` empty means the whole team (published on ``msg/all``); otherwise one copy
    goes to ``msg/<r>`` for each receiver. ``content`` is any JSON value (≤ 8 KiB encoded);
    ``conversation_id``, ``reply_with`` and ``in_reply_to`` are FIPA's conversation-control
    parameters (tokens, optional except the conversation id). ``sim_time_ms`` is the sender's
    sim clock at sending.
    """

    performative: Performative
    sender: int
    receivers: tuple[int, ...]
    conversation_id: str
    content: Any
    sim_time_ms: int
    reply_with: str | None = None
    in_reply_to: str | None = None

    def keys(self, team: str) -> list[str]:
        """The key(s) this message is published on."""
        return [msg_key(team, None)] if not self.receivers else [msg_key(team, r) for r in self.receivers]

    @classmethod
    def decode(cls, payload: bytes) -> Self:
        f = _Fields(_load_json(payload, KeyClass.MSG), cls.FIELDS)
        try:
            performative = Performative(f.raw("performative"))
        except ValueError:
            detail = f"not a FIPA performative: {f.raw('performative')!r:.40}"
            raise ProtocolError(DropReason.MALFORMED, "performative", detail) from None
        receivers = f.raw("receivers")
        if not isinstance(receivers, list) or len(receivers) > MAX_RECEIVERS:
            raise ProtocolError(DropReason.MALFORMED, "receivers", f"not a list of ≤ {MAX_RECEIVERS} ids")
        receivers = tuple(validate_agent_id(r, "receivers") for r in receivers)
        if len(set(receivers)) != len(receivers):
            raise ProtocolError(DropReason.MALFORMED, "receivers", "duplicate receiver")
        if _content_size(f.raw("content")) > MAX_CONTENT_BYTES:
            raise ProtocolError(DropReason.OVERSIZED, "content", f"more than {MAX_CONTENT_BYTES} bytes")
        return cls(
            performative=performative,
            sender=f.agent_id("sender"),
            receivers=receivers,
            conversation_id=f.token("conversation_id"),
            content=f.raw("content"),
            sim_time_ms=f.integer("sim_time_ms", 0, MAX_SIM_TIME_MS),
            reply_with=f.optional_token("reply_with"),
            in_reply_to=f.optional_token("in_reply_to"),
        )


# ------------------------------------------------------------------------------------- key + payload

_JSON_DECODERS: Mapping[KeyClass, Callable[[bytes], AgentState | Intent | FipaMessage]] = MappingProxyType(
    {KeyClass.STATE: AgentState.decode, KeyClass.INTENT: Intent.decode, KeyClass.MSG: FipaMessage.decode}
)


def decode_json_sample(key: ParsedKey, payload: bytes) -> AgentState | Intent | FipaMessage:
    """Decode the JSON payload of a state, intent or msg sample and check it against its key.

    Raises :class:`ProtocolError`: SPOOFED when a state/intent sender is not the key's id or a
    ``msg/<id>`` does not list ``<id>`` among its receivers (or a ``msg/all`` lists any).
    """
    decode = _JSON_DECODERS.get(key.key_class)
    if decode is None:
        raise ProtocolError(DropReason.BAD_KEY, "key", f"{key.key_class.value} keys carry no JSON")
    message = decode(payload)
    if isinstance(message, FipaMessage):
        if (key.agent_id is None) != (not message.receivers) or (
            key.agent_id is not None and key.agent_id not in message.receivers
        ):
            detail = f"do not match the key's receiver {key.agent_id!r}"
            raise ProtocolError(DropReason.SPOOFED, "receivers", detail)
    elif message.sender != key.agent_id:
        raise ProtocolError(DropReason.SPOOFED, "sender", f"{message.sender!r} ≠ key's {key.agent_id!r}")
    return message


def decode_tile_sample(key: ParsedKey, payload: bytes) -> Tile:
    """Decode a ``map/<id>/<tx>_<ty>`` payload with the tile codec and check it against its key.

    Raises :class:`ProtocolError`: OVERSIZED beyond the map limit, WRONG_VERSION for another
    tile format version, MALFORMED for anything the codec refuses or a tile position that is
    not the key's, SPOOFED when the tile's source id is not the key's agent id.
    """
    if key.key_class is not KeyClass.MAP or key.tile_xy is None:
        raise ProtocolError(DropReason.BAD_KEY, "key", f"{key.key_class.value} keys carry no tiles")
    if len(payload) > MAX_PAYLOAD_BYTES[KeyClass.MAP]:
        detail = f"{len(payload)} bytes > {MAX_PAYLOAD_BYTES[KeyClass.MAP]}"
        raise ProtocolError(DropReason.OVERSIZED, "payload", detail)
    payload = bytes(payload)
    if payload[:4] == TILE_MAGIC and len(payload) > 4 and payload[4] != TILE_FORMAT_VERSION:
        detail = f"tile format {payload[4]}, this decoder reads {TILE_FORMAT_VERSION}"
        raise ProtocolError(DropReason.WRONG_VERSION, "tile.format_version", detail)
    try:
        tile = decode_tile(payload)
    except TileDecodeError as error:
        raise ProtocolError(DropReason.MALFORMED, "tile", str(error)) from None
    if tile.source_id != key.agent_id:
        raise ProtocolError(DropReason.SPOOFED, "tile.source_id", f"{tile.source_id} ≠ key's {key.agent_id}")
    if (tile.tile_x, tile.tile_y) != key.tile_xy:
        detail = f"({tile.tile_x}, {tile.tile_y}) ≠ key's {key.tile_xy}"
        raise ProtocolError(DropReason.MALFORMED, "tile.position", detail)
    return tile
