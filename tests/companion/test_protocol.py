"""The team protocol: keys, message round trips, and validation of everything a teammate can get wrong."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion import protocol as p
from maps.tiles import Tile, encode_tile

STATE = p.AgentState(
    sender=1, sim_time_ms=12_500, lat_deg=28.6, lon_deg=-81.2, alt_m=120.0, x_m=350.0, y_m=410.5,
    vel_ned_m_s=(1.5, -2.0, 0.0), mode="MISSION", context="MappingMajor", fuel_frac=0.8, battery_frac=0.9,
    health_frac=1.0,
)
INTENT = p.Intent(sender=1, sim_time_ms=12_500, goal_xy_m=(400.0, 200.0), radius_m=60.0,
                  lease_expiry_ms=42_500, path_cost_m=812.5)
MESSAGE = p.FipaMessage(
    performative=p.Performative.CFP, sender=1, receivers=(2, 3), conversation_id="alloc-7",
    content={"frontier": [400, 200]}, sim_time_ms=12_500, reply_with="r1",
)


def test_the_full_fipa_set_of_22_performatives():
    assert len(p.Performative) == 22
    assert {"inform-if", "request-whenever", "not-understood", "accept-proposal", "cfp", "proxy"} <= {
        x.value for x in p.Performative
    }


@pytest.mark.parametrize("message", [STATE, INTENT, MESSAGE, p.Intent(1, 5, None, 0.0, 5, 0.0)])
def test_messages_round_trip(message):
    assert type(message).decode(message.encode()) == message


@pytest.mark.parametrize("message", [STATE, INTENT, MESSAGE])
def test_the_wire_object_is_exactly_the_field_set_the_decoder_accepts(message):
    wire = json.loads(message.encode())
    assert wire.keys() == type(message).FIELDS
    assert wire["schema"] == p.SCHEMA_VERSION


def test_an_intent_goes_out_as_a_fipa_inform():
    assert json.loads(INTENT.encode())["performative"] == "inform"


def test_keys_are_built_and_parsed_back():
    assert p.state_key("alpha", 1) == "skyscout/alpha/agent/1/state"
    assert p.parse_key(p.intent_key("alpha", 1)) == p.ParsedKey("alpha", p.KeyClass.INTENT, 1)
    tile = p.ParsedKey("alpha", p.KeyClass.MAP, 1, (3, 12))
    assert p.parse_key(p.tile_key("alpha", 1, 3, 12)) == tile
    assert p.parse_key(p.msg_key("alpha", None)) == p.ParsedKey("alpha", p.KeyClass.MSG, None)
    assert p.parse_key(p.msg_key("alpha", 2)).agent_id == 2
    assert p.parse_key(p.alive_key("alpha", 0)) == p.ParsedKey("alpha", p.KeyClass.ALIVE, 0)
    assert MESSAGE.keys("alpha") == ["skyscout/alpha/msg/2", "skyscout/alpha/msg/3"]


@pytest.mark.parametrize("key", [
    "skyscout/alpha/agent/1", "other/alpha/agent/1/state", "skyscout/alpha/agent/1/pose",
    "skyscout/alpha/map/1/3-4", "skyscout/alpha/map/1/03_4", "skyscout/alpha/map/1/99999_1",
    "skyscout/al*ha/agent/1/state", "skyscout/alpha/agent/all/state", "skyscout/alpha/alive/1/b",
    "skyscout/alpha/agent/uav1/state", "skyscout/alpha/agent/01/state", "skyscout/alpha/agent/65536/state",
    "skyscout/" + "x" * 40 + "/agent/1/state", "",
])
def test_bad_keys_are_rejected(key):
    with pytest.raises(p.ProtocolError) as error:
        p.parse_key(key)
    assert error.value.reason is p.DropReason.BAD_KEY


def test_ids_and_team_names_refuse_wildcards_and_non_integers():
    for bad in ("1", -1, 65_536, True, 1.0):
        with pytest.raises(p.ProtocolError):
            p.state_key("alpha", bad)
    for team in ("a/b", "*", "-x", "", "a" * 33, 7):
        with pytest.raises(p.ProtocolError):
            p.state_key(team, 1)


def _mutated(message, **changes) -> bytes:
    obj = json.loads(message.encode())
    for name, value in changes.items():
        if value is KeyError:
            del obj[name]
        else:
            obj[name] = value
    return json.dumps(obj).encode()


@pytest.mark.parametrize(("changes", "field", "reason"), [
    ({"lat_deg": 91.0}, "lat_deg", p.DropReason.MALFORMED),
    ({"x_m": True}, "x_m", p.DropReason.MALFORMED),
    ({"vel_ned_m_s": [1, 2]}, "vel_ned_m_s", p.DropReason.MALFORMED),
    ({"vel_ned_m_s": [1, 2, "3"]}, "vel_ned_m_s", p.DropReason.MALFORMED),
    ({"fuel_frac": 1.5}, "fuel_frac", p.DropReason.MALFORMED),
    ({"sim_time_ms": 1.5}, "sim_time_ms", p.DropReason.MALFORMED),
    ({"sim_time_ms": -1}, "sim_time_ms", p.DropReason.MALFORMED),
    ({"mode": "a b"}, "mode", p.DropReason.MALFORMED),
    ({"sender": "1"}, "sender", p.DropReason.MALFORMED),
    ({"sender": 70_000}, "sender", p.DropReason.MALFORMED),
    ({"schema": 2}, "schema", p.DropReason.WRONG_VERSION),
    ({"schema": KeyError}, "schema", p.DropReason.MALFORMED),
    ({"health_frac": KeyError}, "health_frac", p.DropReason.MALFORMED),
    ({"extra": 1}, "extra", p.DropReason.MALFORMED),
    ({"x_m": 10**400}, "x_m", p.DropReason.MALFORMED),  # an integer no float holds
    ({"vel_ned_m_s": [1, -10**400, 3]}, "vel_ned_m_s", p.DropReason.MALFORMED),
    ({"path_xy_m": [[1.0, 2.0], [10**400, 2.0]]}, "path_xy_m", p.DropReason.MALFORMED),
    ({"path_xy_m": [[1.0, 2.0], [1.0, True]]}, "path_xy_m", p.DropReason.MALFORMED),
    ({"path_xy_m": [[1.0, 2.0], [1.0, 1e9]]}, "path_xy_m", p.DropReason.MALFORMED),
    ({"path_xy_m": [[1.0, 2.0], [1.0]]}, "path_xy_m", p.DropReason.MALFORMED),
])
def test_state_decoder_names_the_bad_field(changes, field, reason):
    with pytest.raises(p.ProtocolError) as error:
        p.AgentState.decode(_mutated(STATE, **changes))
    assert (error.value.field, error.value.reason) == (field, reason)
    assert field in str(error.value)


def test_non_finite_numbers_and_non_json_are_malformed():
    nan_payload = STATE.encode().replace(b'"alt_m":120.0', b'"alt_m":NaN')
    assert b"NaN" in nan_payload
    with pytest.raises(p.ProtocolError, match="alt_m"):
        p.AgentState.decode(nan_payload)
    with pytest.raises(p.ProtocolError, match="content"):
        p.FipaMessage.decode(MESSAGE.encode().replace(b"[400,200]", b"[Infinity,200]"))
    for payload in (b"\xff\xfe", b"[1,2]", b"{", b""):
        with pytest.raises(p.ProtocolError) as error:
            p.AgentState.decode(payload)
        assert error.value.reason is p.DropReason.MALFORMED
    # a 4,400-digit integer is more than Python's int() parses from text (a ValueError, not JSON's)
    with pytest.raises(p.ProtocolError, match="payload"):
        p.FipaMessage.decode(MESSAGE.encode().replace(b"[400,200]", b"[" + b"9" * 4400 + b",200]"))


def test_oversized_payloads_are_refused_before_parsing():
    with pytest.raises(p.ProtocolError) as error:
        p.FipaMessage.decode(b" " * (p.MAX_PAYLOAD_BYTES[p.KeyClass.MSG] + 1))
    assert error.value.reason is p.DropReason.OVERSIZED


def test_intent_checks_performative_and_lease():
    with pytest.raises(p.ProtocolError, match="performative"):
        p.Intent.decode(_mutated(INTENT, performative="request"))
    with pytest.raises(p.ProtocolError, match="lease_expiry_ms"):
        p.Intent.decode(_mutated(INTENT, lease_expiry_ms=INTENT.sim_time_ms - 1))


def test_envelope_checks_performative_receivers_and_tokens():
    cases = (({"performative": "shout"}, "performative"), ({"receivers": ["a", "a"]}, "receivers"),
             ({"receivers": 2}, "receivers"), ({"reply_with": ""}, "reply_with"),
             ({"conversation_id": None}, "conversation_id"))
    for changes, field in cases:
        with pytest.raises(p.ProtocolError) as error:
            p.FipaMessage.decode(_mutated(MESSAGE, **changes))
        assert error.value.field == field


def test_encode_refuses_what_teammates_would_drop():
    with pytest.raises(p.ProtocolError, match="lat_deg"):
        p.AgentState(**{**STATE.__dict__, "lat_deg": float("nan")}).encode()
    with pytest.raises(p.ProtocolError, match="content"):
        p.FipaMessage(p.Performative.INFORM, 1, (), "c", {"x": object()}, 0).encode()


def test_sender_must_match_the_key():
    good = p.decode_json_sample(p.parse_key(p.state_key("alpha", 1)), STATE.encode())
    assert good == STATE
    for key in (p.state_key("alpha", 2), p.intent_key("alpha", 2)):
        parsed = p.parse_key(key)
        payload = (STATE if parsed.key_class is p.KeyClass.STATE else INTENT).encode()
        with pytest.raises(p.ProtocolError) as error:
            p.decode_json_sample(parsed, payload)
        assert error.value.reason is p.DropReason.SPOOFED


def test_message_key_must_be_a_receiver_or_broadcast():
    assert p.decode_json_sample(p.parse_key(p.msg_key("alpha", 3)), MESSAGE.encode()) == MESSAGE
    for receiver in (4, None):
        with pytest.raises(p.ProtocolError) as error:
            p.decode_json_sample(p.parse_key(p.msg_key("alpha", receiver)), MESSAGE.encode())
        assert error.value.reason is p.DropReason.SPOOFED


def _tile(source_id=1, tile_x=3, tile_y=4) -> Tile:
    q = np.zeros((32, 32), dtype=np.int8)
    q[5:9, 2:30] = 40
    return Tile(source_id, tile_x, tile_y, version=2, sim_time_ms=9_000, log_odds_q=q)


def test_tile_samples_are_checked_against_their_key():
    key = p.parse_key(p.tile_key("alpha", 1, 3, 4))
    tile = p.decode_tile_sample(key, encode_tile(_tile()))
    assert (tile.source_id, tile.tile_x, tile.tile_y, tile.version) == (1, 3, 4, 2)
    cases = ((encode_tile(_tile(source_id=2)), p.DropReason.SPOOFED),
             (encode_tile(_tile(tile_x=5)), p.DropReason.MALFORMED),
             (encode_tile(_tile())[:-3], p.DropReason.MALFORMED),
             (b"SKYT\x07" + encode_tile(_tile())[5:], p.DropReason.WRONG_VERSION),
             (b"\0" * (p.MAX_PAYLOAD_BYTES[p.KeyClass.MAP] + 1), p.DropReason.OVERSIZED))
    for payload, reason in cases:
        with pytest.raises(p.ProtocolError) as error:
            p.decode_tile_sample(key, payload)
        assert error.value.reason is reason


@settings(max_examples=150, deadline=None, derandomize=True)
@given(payload=st.binary(max_size=300), flips=st.lists(st.integers(0, 10_000), max_size=4))
def test_fuzzed_tile_payloads_only_ever_raise_protocol_errors(payload, flips):
    key = p.parse_key(p.tile_key("alpha", 1, 3, 4))
    corrupted = bytearray(encode_tile(_tile()))
    for flip in flips:
        corrupted[flip % len(corrupted)] ^= 0x5A
    for candidate in (payload, bytes(corrupted)):
        try:
            p.decode_tile_sample(key, candidate)
        except p.ProtocolError as error:
            assert error.field
        else:
            assert not flips or candidate == encode_tile(_tile())


JSON_KEYS = [p.state_key("alpha", 1), p.intent_key("alpha", 1), p.msg_key("alpha", None),
             p.msg_key("alpha", 2)]
json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=20),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=12), kids, max_size=5),
    max_leaves=20,
)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(key=st.sampled_from(JSON_KEYS), payload=st.binary(max_size=300))
def test_fuzzed_bytes_only_ever_raise_protocol_errors(key, payload):
    try:
        p.decode_json_sample(p.parse_key(key), payload)
    except p.ProtocolError as error:
        assert error.field
        return
    pytest.fail("random bytes decoded")


@settings(max_examples=150, deadline=None, derandomize=True)
@given(key=st.sampled_from(JSON_KEYS), base=st.sampled_from([STATE, INTENT, MESSAGE]),
       field=st.sampled_from(sorted(p.AgentState.FIELDS | p.Intent.FIELDS | p.FipaMessage.FIELDS)),
       value=json_values)
def test_fuzzed_fields_decode_or_raise_protocol_errors(key, base, field, value):
    payload = _mutated(base, **{field: value})
    try:
        message = p.decode_json_sample(p.parse_key(key), payload)
    except p.ProtocolError:
        return
    assert type(message).decode(message.encode()) == message
