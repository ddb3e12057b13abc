"""One team link against a raw Zenoh session that publishes garbage, spoofs and floods on every key."""

from __future__ import annotations

import json
import logging
import random
import time

import numpy as np
import pytest
import zenoh

from companion import protocol as p
from companion import zenoh_config
from companion.team import TeamLink, TeamLinkConfig, TeamLinkError
from maps.grid import CellBounds, GridSpec, OccupancyGrid
from maps.tiles import Tile, encode_tile

TEAM = "fz"
SPEC = GridSpec(rows=64, cols=64, resolution_m=5.0)


def state_of(agent_id: int, sim_time_ms: int = 1_000) -> p.AgentState:
    return p.AgentState(agent_id, sim_time_ms, 28.6, -81.2, 120.0, 10.0, 20.0, (0.0, 1.0, 0.0), "MISSION",
                        "Mapping", 0.9, 0.9, 1.0)


def poll_until(link: TeamLink, predicate, now_ms: int = 1_000, timeout_s: float = 3.0) -> bool:
    """Poll until ``predicate()`` holds or the timeout passes; returns whether it held."""
    deadline = time.monotonic() + timeout_s
    while not predicate() and time.monotonic() < deadline:
        link.poll(now_ms, timeout_s=0.01)
    return predicate()


def poll_reports(link: TeamLink, until, now_ms: int = 1_000, timeout_s: float = 3.0) -> list:
    """Poll, keeping every ``PollReport``, until ``until(reports)`` holds."""
    reports, deadline = [], time.monotonic() + timeout_s
    while not until(reports) and time.monotonic() < deadline:
        reports.append(link.poll(now_ms, timeout_s=0.01))
    return reports


@pytest.fixture
def mesh(port_block):
    """Endpoints for a small peer mesh on loopback; the first one is where the link listens."""
    import socket

    base = port_block(3, socket.SOCK_STREAM)
    return [f"tcp/127.0.0.1:{base + i}" for i in range(3)]


@pytest.fixture
def link(mesh):
    settings = zenoh_config.peer(listen=(mesh[0],))
    # warnings once per reason for the whole test, however slow the machine
    config = TeamLinkConfig(TEAM, 1, SPEC, settings, drop_log_interval_s=3600.0)
    with TeamLink(config, OccupancyGrid(SPEC)) as team_link:
        yield team_link


@pytest.fixture
def raw(mesh, link):
    """A bare Zenoh peer connected to the link: the attacker (or a buggy teammate)."""
    with zenoh.open(zenoh_config.peer(listen=(mesh[1],), connect=(mesh[0],)).to_config()) as session:
        token = session.liveliness().declare_token(p.alive_key(TEAM, 2))
        poll_until(link, lambda: 2 in link.members)
        yield session
        token.undeclare()


def test_fuzzed_payloads_on_every_key_are_dropped_and_counted_and_the_link_keeps_running(link, raw, caplog):
    caplog.set_level(logging.WARNING, logger="skyscout.team")
    rng = random.Random(5)
    tile = Tile(2, 1, 1, 1, 1_000, np.full((32, 32), 16, dtype=np.int8))
    valid = {
        p.state_key(TEAM, 2): state_of(2).encode(),
        p.intent_key(TEAM, 2): p.Intent(2, 1_000, (5.0, 5.0), 20.0, 9_000, 100.0).encode(),
        p.tile_key(TEAM, 2, 1, 1): encode_tile(tile),
        p.msg_key(TEAM, None): p.FipaMessage(p.Performative.INFORM, 2, (), "c1", "hi", 1_000).encode(),
        p.msg_key(TEAM, 1): p.FipaMessage(p.Performative.REQUEST, 2, (1,), "c2", {"go": 1}, 1_000).encode(),
    }
    sent = 0
    for key, good in valid.items():
        for _ in range(40):
            garbage = bytearray(good)
            for _ in range(rng.randint(1, 6)):
                garbage[rng.randrange(len(garbage))] = rng.randrange(256)
            truncated = good[: rng.randrange(len(good))]
            for payload in (bytes(garbage), rng.randbytes(rng.randint(0, 200)), truncated):
                raw.put(key, payload)
                sent += 1
    def put_counted(key: str, payload: bytes) -> None:
        """A sample the assertions count on: blocking, so the burst above cannot crowd it out of the
        sender's queue (Zenoh's default drops under congestion; a loaded CI host lost the oversized one)."""
        raw.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)

    spoofed = {p.state_key(TEAM, 3): state_of(2).encode(), p.tile_key(TEAM, 3, 1, 1): encode_tile(tile),
               p.msg_key(TEAM, 1): valid[p.msg_key(TEAM, None)]}
    for key, payload in spoofed.items():
        put_counted(key, payload)
    wrong_version = json.loads(valid[p.state_key(TEAM, 2)])
    wrong_version["schema"] = 99
    put_counted(p.state_key(TEAM, 2), json.dumps(wrong_version).encode())
    put_counted(p.msg_key(TEAM, None), b"{" * 20_000)
    put_counted(f"skyscout/{TEAM}/agent/x/state", valid[p.state_key(TEAM, 2)])
    bogus_token = raw.liveliness().declare_token(f"skyscout/{TEAM}/alive/uav9")
    for key, payload in valid.items():
        put_counted(key, payload)
    def settled() -> bool:
        """Wait on what is asserted, not on a proxy: the spoofed samples may arrive last."""
        drops = link.drops()
        return (2 in link.states and 2 in link.allocations and link.evidence.latest(2, 1, 1) is not None
                and drops["spoofed"] >= 3
                and drops["wrong_version"] >= 1 and drops["oversized"] >= 1 and drops["bad_key"] >= 2
                and drops["malformed"] >= sent // 2)

    assert poll_until(link, settled, timeout_s=10.0), link.drops()
    assert link.members == {2}
    bogus_token.undeclare()
    assert link.states[2] == state_of(2)
    assert link.evidence.latest(2, 1, 1) is not None
    assert link.traffic()["map"]["rx_msgs"] >= 120
    warnings = [record for record in caplog.records if record.name == "skyscout.team"]
    assert 5 <= len(warnings) <= len(p.DropReason)  # one per reason seen, rate-limited, not one per drop


def test_messages_reach_their_receivers_and_broadcasts_reach_everyone(link, raw, mesh):
    got = []

    def handle_msg(sample):
        got.append(p.FipaMessage.decode(sample.payload.to_bytes()))

    raw.declare_subscriber(p.msg_key(TEAM, 2), handle_msg)
    token = raw.liveliness().declare_token(p.alive_key(TEAM, 5))  # after the subscriber, so seen after it
    poll_until(link, lambda: 5 in link.members)
    direct = p.FipaMessage(p.Performative.PROPOSE, 1, (2,), "alloc-1", {"goal": [1, 2]}, 5, reply_with="r")
    link.send(direct)
    raw.put(p.msg_key(TEAM, None), p.FipaMessage(p.Performative.CFP, 2, (), "a", None, 7).encode())
    received = []
    poll_until(link, lambda: bool(received.extend(link.take_messages()) or received) and bool(got))
    assert got == [direct]
    assert [m.performative for m in received] == [p.Performative.CFP]
    assert link.traffic()["msg"] == {"tx_bytes": len(direct.encode()), "tx_msgs": 1,
                                     "rx_bytes": len(received[0].encode()), "rx_msgs": 1}
    token.undeclare()


def test_a_released_intent_and_a_withdrawn_token_free_the_allocation(link, raw):
    raw.put(p.intent_key(TEAM, 2), p.Intent(2, 1_000, (5.0, 5.0), 20.0, 90_000, 100.0).encode())
    poll_until(link, lambda: 2 in link.allocations)
    raw.put(p.intent_key(TEAM, 2), p.Intent(2, 2_000, None, 0.0, 2_000, 100.0).encode())
    poll_until(link, lambda: 2 not in link.allocations)
    assert 2 not in link.allocations
    late = p.Intent(2, 1_500, (5.0, 5.0), 20.0, 90_000, 100.0)  # older than the release: a stale reply
    raw.put(p.intent_key(TEAM, 2), late.encode())
    assert poll_reports(link, lambda reports: any(r.handled for r in reports))[-1].handled == 1
    assert 2 not in link.allocations
    raw.put(p.intent_key(TEAM, 2), p.Intent(2, 3_000, (9.0, 9.0), 20.0, 90_000, 100.0).encode())
    poll_until(link, lambda: 2 in link.allocations)
    assert link.allocations[2].goal_xy_m == (9.0, 9.0)
    token = raw.liveliness().declare_token(p.alive_key(TEAM, 4))
    raw.put(p.intent_key(TEAM, 4), p.Intent(4, 3_000, (7.0, 7.0), 20.0, 90_000, 100.0).encode())
    poll_until(link, lambda: 4 in link.allocations and 4 in link.members)
    token.undeclare()
    left = poll_reports(link, lambda reports: any(r.left for r in reports))
    assert [agent for r in left for agent in r.left] == [4]
    assert 4 not in link.allocations and 4 not in link.members
    in_flight = p.Intent(4, 3_500, (7.0, 7.0), 20.0, 90_000, 100.0)
    raw.put(p.intent_key(TEAM, 4), in_flight.encode())
    assert poll_reports(link, lambda reports: any(r.handled for r in reports))[-1].handled == 1
    assert 4 not in link.allocations


def test_an_observer_publishes_nothing_and_catches_up_with_states_intents_and_tiles(link, mesh):
    grid = link.own_grid
    grid.log_odds[0:40, 0:40] = 0.75
    link.mark_changed(CellBounds(0, 40, 0, 40))
    assert link.publish_tiles(1_000) == 4
    link.publish_state(state_of(1))
    link.publish_intent(p.Intent(1, 1_000, (1.0, 2.0), 30.0, 5_000, 100.0))
    observer_settings = zenoh_config.peer(listen=(mesh[2],), connect=(mesh[0],))
    with TeamLink(TeamLinkConfig(TEAM, None, SPEC, observer_settings)) as observer:
        poll_until(observer, lambda: 1 in observer.states and 1 in observer.allocations
                   and np.array_equal(observer.merged.log_odds, grid.log_odds))
        assert np.array_equal(observer.merged.log_odds, grid.log_odds)
        assert observer.states[1] == state_of(1) and observer.members == {1}
        with pytest.raises(TeamLinkError):
            observer.publish_state(state_of(1))
        with pytest.raises(TeamLinkError):
            observer.mark_changed(CellBounds(0, 1, 0, 1))
        assert observer.poll(6_000).released == (1,)  # the lease ran out on the observer's clock
    with pytest.raises(TeamLinkError, match="sender"):
        link.publish_state(state_of(2))


def test_a_link_used_before_open_says_so():
    settings = zenoh_config.peer()
    closed = TeamLink(TeamLinkConfig(TEAM, 1, SPEC, settings), OccupancyGrid(SPEC))
    with pytest.raises(TeamLinkError, match="not open"):
        closed.publish_state(state_of(1))
    with pytest.raises(TeamLinkError, match="is not the team's"):
        TeamLink(TeamLinkConfig(TEAM, 1, SPEC, settings), OccupancyGrid(GridSpec(8, 8, 5.0)))
