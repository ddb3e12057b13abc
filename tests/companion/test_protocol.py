"""The team protocol: keys, message round trips, and validation of everything a teammate can get wrong."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion import protocol as p

STATE = p.AgentState(
    sender="uav1", sim_time_ms=12_500, lat_deg=28.6, lon_deg=-81.2, alt_m=120.0, x_m=350.0, y_m=410.5,
    vel_ned_m_s=(1.5, -2.0, 0.0), mode="MISSION", context="MappingMajor", fuel_frac=0.8, battery_frac=0.9,
    health_frac=1.0,
)
INTENT = p.Intent(sender="uav1", sim_time_ms=12_500, goal_xy_m=(400.0, 200.0), radius_m=60.0,
                  lease_expiry_ms=42_500)
MESSAGE = p.FipaMessage(
    performative=p.Performative.CFP, sender="uav1", receivers=("uav2", "uav3"), conversation_id="alloc-7",
    content={"frontier": [400, 200]}, sim_time_ms=12_500, reply_with="r1",
)


def test_the_full_fipa_set_of_22_performatives():
    assert len(p.Performative) == 22
    assert {"inform-if", "request-whenever", "not-understood", "accept-proposal", "cfp", "proxy"} <= {
        x.value for x in p.Performative
    }


@pytest.mark.parametrize("message", [STATE, INTENT, MESSAGE, p.Intent("uav1", 5, None, 0.0, 5)])
def test_messages_round_trip(message):
    assert type(message).decode(message.encode()) == message


def test_keys_are_built_and_parsed_back():
    assert p.state_key("alpha", "uav1") == "skyscout/alpha/agent/uav1/state"
    assert p.parse_key(p.intent_key("alpha", "uav1")) == p.ParsedKey("alpha", p.KeyClass.INTENT, "uav1")
    tile = p.ParsedKey("alpha", p.KeyClass.MAP, "uav1", (3, 12))
    assert p.parse_key(p.tile_key("alpha", "uav1", 3, 12)) == tile
    assert p.parse_key(p.msg_key("alpha", None)) == p.ParsedKey("alpha", p.KeyClass.MSG, None)
    assert p.parse_key(p.msg_key("alpha", "uav2")).agent_id == "uav2"
    assert p.parse_key(p.alive_key("alpha", "0")) == p.ParsedKey("alpha", p.KeyClass.ALIVE, "0")
    assert MESSAGE.keys("alpha") == ["skyscout/alpha/msg/uav2", "skyscout/alpha/msg/uav3"]


@pytest.mark.parametrize("key", [
    "skyscout/alpha/agent/uav1", "other/alpha/agent/uav1/state", "skyscout/alpha/agent/uav1/pose",
    "skyscout/alpha/map/uav1/3-4", "skyscout/alpha/map/uav1/03_4", "skyscout/alpha/map/uav1/99999_1",
    "skyscout/al*ha/agent/uav1/state", "skyscout/alpha/agent/all/state", "skyscout/alpha/alive/a/b",
    "skyscout/alpha/agent/" + "x" * 40 + "/state", "",
])
def test_bad_keys_are_rejected(key):
    with pytest.raises(p.ProtocolError) as error:
        p.parse_key(key)
    assert error.value.reason is p.DropReason.BAD_KEY


def test_ids_refuse_wildcards_and_the_broadcast_name():
    for bad in ("all", "a/b", "*", "-x", "", "a" * 33, 7):
        with pytest.raises(p.ProtocolError):
            p.state_key("alpha", bad)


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
    ({"sender": "all"}, "sender", p.DropReason.MALFORMED),
    ({"schema": 2}, "schema", p.DropReason.WRONG_VERSION),
    ({"schema": KeyError}, "schema", p.DropReason.MALFORMED),
    ({"health_frac": KeyError}, "health_frac", p.DropReason.MALFORMED),
    ({"extra": 1}, "extra", p.DropReason.MALFORMED),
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
             ({"receivers": "uav2"}, "receivers"), ({"reply_with": ""}, "reply_with"),
             ({"conversation_id": None}, "conversation_id"))
    for changes, field in cases:
        with pytest.raises(p.ProtocolError) as error:
            p.FipaMessage.decode(_mutated(MESSAGE, **changes))
        assert error.value.field == field


def test_encode_refuses_what_teammates_would_drop():
    with pytest.raises(p.ProtocolError, match="lat_deg"):
        p.AgentState(**{**STATE.__dict__, "lat_deg": float("nan")}).encode()
    with pytest.raises(p.ProtocolError, match="content"):
        p.FipaMessage(p.Performative.INFORM, "uav1", (), "c", {"x": object()}, 0).encode()


def test_sender_must_match_the_key():
    good = p.decode_json_sample(p.parse_key(p.state_key("alpha", "uav1")), STATE.encode())
    assert good == STATE
    for key in (p.state_key("alpha", "uav2"), p.intent_key("alpha", "uav2")):
        parsed = p.parse_key(key)
        payload = (STATE if parsed.key_class is p.KeyClass.STATE else INTENT).encode()
        with pytest.raises(p.ProtocolError) as error:
            p.decode_json_sample(parsed, payload)
        assert error.value.reason is p.DropReason.SPOOFED


def test_message_key_must_be_a_receiver_or_broadcast():
    assert p.decode_json_sample(p.parse_key(p.msg_key("alpha", "uav3")), MESSAGE.encode()) == MESSAGE
    for receiver in ("uav4", None):
        with pytest.raises(p.ProtocolError) as error:
            p.decode_json_sample(p.parse_key(p.msg_key("alpha", receiver)), MESSAGE.encode())
        assert error.value.reason is p.DropReason.SPOOFED


JSON_KEYS = [p.state_key("alpha", "uav1"), p.intent_key("alpha", "uav1"), p.msg_key("alpha", None),
             p.msg_key("alpha", "uav2")]
json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=20),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=12), kids, max_size=5),
    max_leaves=20,
)


@settings(max_examples=150, deadline=None)
@given(key=st.sampled_from(JSON_KEYS), payload=st.binary(max_size=300))
def test_fuzzed_bytes_only_ever_raise_protocol_errors(key, payload):
    try:
        p.decode_json_sample(p.parse_key(key), payload)
    except p.ProtocolError as error:
        assert error.field
        return
    pytest.fail("random bytes decoded")


@settings(max_examples=150, deadline=None)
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
