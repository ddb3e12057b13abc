"""The AgentState fields the ground station and the launcher watch: round trip and validation."""

import json

import pytest

from companion import protocol as p

STATE = p.AgentState(
    sender=3, sim_time_ms=61_000, lat_deg=28.6, lon_deg=-81.2, alt_m=120.0, x_m=100.0, y_m=250.0,
    vel_ned_m_s=(1.0, 2.0, 0.0), mode="MISSION", context="Explore", fuel_frac=1.0, battery_frac=0.8,
    health_frac=1.0, subcontext="Transit", armed=True, in_air=True, goal_xy_m=(400.0, 300.0),
    path_xy_m=((100.0, 250.0), (400.0, 300.0)), distance_m=1234.5, status="exploring", takeoff_time_ms=2_000,
)


def test_watched_fields_round_trip():
    assert p.AgentState.decode(STATE.encode()) == STATE


def test_defaults_describe_an_agent_on_the_ground():
    bare = p.AgentState(0, 0, 28.6, -81.2, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0), "READY", "Launch", 1.0, 1.0, 1.0)
    decoded = p.AgentState.decode(bare.encode())
    assert decoded.goal_xy_m is None and decoded.path_xy_m == () and decoded.takeoff_time_ms is None
    assert decoded.status == "idle" and not decoded.armed


@pytest.mark.parametrize(
    ("field", "value"),
    [("armed", 1), ("goal_xy_m", [1.0]), ("path_xy_m", [[0.0, 0.0]] * (p.MAX_PATH_POINTS + 1)),
     ("path_xy_m", [[0.0, float("nan")]]), ("distance_m", -1.0), ("status", "two words"),
     ("takeoff_time_ms", -5)],
)
def test_bad_watched_fields_are_rejected_by_name(field, value):
    obj = json.loads(STATE.encode())
    obj[field] = value
    with pytest.raises(p.ProtocolError) as err:
        p.AgentState.decode(json.dumps(obj).encode())
    assert err.value.field == field


def test_an_intent_carries_its_path_cost_for_conflict_resolution():
    intent = p.Intent(2, 1_000, (10.0, 20.0), 60.0, 61_000, path_cost_m=345.5)
    assert p.Intent.decode(intent.encode()).path_cost_m == 345.5
    obj = json.loads(intent.encode())
    obj["path_cost_m"] = -1.0
    with pytest.raises(p.ProtocolError) as err:
        p.Intent.decode(json.dumps(obj).encode())
    assert err.value.field == "path_cost_m"


def test_a_team_allocation_is_the_planners_claim():
    from companion.team import Allocation

    held = Allocation(2, (10.0, 20.0), 60.0, 61_000, 1_000, 345.5)
    claim = held.as_claim()
    assert (claim.agent_id, claim.goal_xy_m, claim.radius_m, claim.lease_expiry_ms, claim.path_cost_m) == (
        2, (10.0, 20.0), 60.0, 61_000, 345.5)
