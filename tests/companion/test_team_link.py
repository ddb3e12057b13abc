"""Three team links in separate processes, through a router and as router-less peers.

Each child process (this file run as a script) owns one agent: it writes a known pattern of
evidence into its grid, publishes its tiles and an intent, then polls its link and answers
``report`` requests on stdin with a digest of its merged map, its members and allocations.
Evidence values are multiples of the tile codec's log-odds step, so every process's merged
map (own float evidence + teammates' quantized tiles) is identical to the bit.
"""

from __future__ import annotations

import hashlib
import json
import os
import select
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
if REPO not in sys.path:  # run as a child script
    sys.path.insert(0, REPO)

from companion import protocol, zenoh_config  # noqa: E402
from companion.team import TeamLink, TeamLinkConfig  # noqa: E402
from maps.grid import CellBounds, GridSpec, OccupancyGrid  # noqa: E402

TEAM = "t"
SPEC = GridSpec(rows=96, cols=128, resolution_m=5.0)
LEASE_MS = 10_000
AGENTS = (1, 2, 3)


def evidence_of(agent_id: int) -> tuple[CellBounds, float]:
    """Overlapping bands, so that the merge sums evidence of several sources in places."""
    row0 = 10 + 20 * agent_id
    return CellBounds(row0, row0 + 30, 8 * agent_id, 8 * agent_id + 70), 0.5 * (-1) ** agent_id


def expected_digest(agents=AGENTS) -> str:
    total = np.zeros((SPEC.rows, SPEC.cols), dtype=np.float32)
    for agent_id in agents:
        bounds, value = evidence_of(agent_id)
        total[bounds.slices] += np.float32(value)
    return digest(total)


def digest(log_odds: np.ndarray) -> str:
    return hashlib.sha1(np.ascontiguousarray(log_odds, dtype=np.float32).tobytes()).hexdigest()


def child_main(agent_id: int, settings_json: str) -> None:
    """One agent in its own process; commands are JSON lines on stdin."""
    settings = zenoh_config.ZenohSettings(**json.loads(settings_json))
    grid = OccupancyGrid(SPEC)
    bounds, value = evidence_of(agent_id)
    grid.log_odds[bounds.slices] = value
    now_ms = 1_000
    with TeamLink(TeamLinkConfig(TEAM, agent_id, SPEC, settings), grid) as link:
        link.mark_changed(bounds)
        link.publish_tiles(now_ms)
        goal = (100.0 * agent_id, 50.0)
        link.publish_intent(protocol.Intent(agent_id, now_ms, goal, 40.0, now_ms + LEASE_MS, 100.0))
        print(json.dumps({"ready": agent_id}), flush=True)
        while True:
            link.poll(now_ms)
            readable, _, _ = select.select([sys.stdin], [], [], 0.005)
            if not readable:
                continue
            command = json.loads(sys.stdin.readline() or '{"exit": true}')
            if command.get("exit"):
                return
            now_ms = command.get("now_ms", now_ms)
            link.poll(now_ms)
            print(json.dumps({
                "id": agent_id, "digest": digest(link.merged.log_odds), "members": sorted(link.members),
                "allocations": sorted(link.allocations), "drops": link.drops(), "traffic": link.traffic(),
            }), flush=True)


class Agent:
    """A child process running one team link."""

    def __init__(self, agent_id: int, settings: zenoh_config.ZenohSettings):
        self.agent_id = agent_id
        argv = [sys.executable, __file__, "child", str(agent_id), json.dumps(settings.as_dict())]
        self.proc = subprocess.Popen(argv,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)

    def wait_ready(self) -> None:
        line = self.proc.stdout.readline()
        assert json.loads(line) == {"ready": self.agent_id}, line

    def report(self, now_ms: int | None = None) -> dict:
        command = {"report": True} if now_ms is None else {"now_ms": now_ms}
        self.proc.stdin.write(json.dumps(command) + "\n")
        return json.loads(self.proc.stdout.readline())

    def stop(self) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write('{"exit": true}\n')
                self.proc.stdin.flush()
                self.proc.wait(timeout=5)
            except (BrokenPipeError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()


def wait_for(agents, predicate, timeout_s=5.0, now_ms=None) -> list[dict]:
    deadline = time.monotonic() + timeout_s
    while True:
        reports = [agent.report(now_ms) for agent in agents]
        if all(predicate(r) for r in reports) or time.monotonic() > deadline:
            return reports
        time.sleep(0.01)


@pytest.fixture(params=["router", "peers"])
def team(request, port_block):
    """Three agent processes, through a router on loopback or as a peer mesh; multicast off."""
    base = port_block(len(AGENTS) + 2, socket.SOCK_STREAM)  # router, the agents, a late joiner
    endpoints = [f"tcp/127.0.0.1:{base + i}" for i in range(len(AGENTS) + 2)]
    router_proc = None
    if request.param == "router":
        router_proc = subprocess.Popen([sys.executable, "-m", "companion.router", "--listen", endpoints[0]],
                                       stdout=subprocess.PIPE, text=True)
        assert "listening" in router_proc.stdout.readline()

        def settings_of(index):
            return zenoh_config.client(endpoints[0])
    else:
        def settings_of(index):
            return zenoh_config.peer(listen=(endpoints[index + 1],), connect=tuple(endpoints[1:index + 1]))
    agents = [Agent(agent_id, settings_of(i)) for i, agent_id in enumerate(AGENTS)]
    try:
        for agent in agents:
            agent.wait_ready()
        yield agents, settings_of
    finally:
        for agent in agents:
            agent.stop()
        if router_proc is not None:
            router_proc.send_signal(signal.SIGTERM)
            router_proc.wait(timeout=5)


def test_tiles_merge_identically_everywhere_and_a_late_joiner_converges(team):
    agents, settings_of = team
    want = expected_digest()
    reports = wait_for(agents, lambda r: r["digest"] == want and len(r["allocations"]) == 2)
    for report in reports:
        others = sorted(set(AGENTS) - {report["id"]})
        assert report["digest"] == want
        assert report["members"] == others and report["allocations"] == others
        assert report["traffic"]["map"]["rx_msgs"] >= 2 and not any(report["drops"].values())
    observer_settings = settings_of(len(AGENTS))
    with TeamLink(TeamLinkConfig(TEAM, None, SPEC, observer_settings)) as observer:
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            observer.poll(1_000, timeout_s=0.01)
            if digest(observer.merged.log_odds) == want and len(observer.allocations) == 3:
                break
        assert digest(observer.merged.log_odds) == want
        assert sorted(observer.members) == list(AGENTS) and sorted(observer.allocations) == list(AGENTS)


def test_leases_expire_on_the_owners_sim_clock(team):
    agents, _ = team
    first = agents[0]
    wait_for(agents, lambda r: len(r["allocations"]) == 2)  # every intent delivered everywhere first
    assert first.report(now_ms=1_000 + LEASE_MS - 1)["allocations"] == [2, 3]
    assert first.report(now_ms=1_000 + LEASE_MS)["allocations"] == []
    assert agents[1].report()["allocations"] == [1, 3]  # the others' clocks have not moved


def test_killing_a_process_releases_its_allocations_within_one_lease(team):
    agents, _ = team
    survivors = agents[:2]
    wait_for(survivors, lambda r: 3 in r["allocations"])
    agents[2].proc.send_signal(signal.SIGKILL)
    killed_at = time.monotonic()
    reports = wait_for(survivors, lambda r: 3 not in r["allocations"] and 3 not in r["members"],
                       timeout_s=zenoh_config.DEFAULT_LEASE_MS / 1000 + 1.0)
    released_after_s = time.monotonic() - killed_at
    assert all(3 not in r["allocations"] and 3 not in r["members"] for r in reports)
    assert released_after_s <= zenoh_config.DEFAULT_LEASE_MS / 1000
    assert reports[0]["digest"] == expected_digest()  # the dead teammate's map evidence stays


def test_a_frozen_process_loses_its_allocations_when_its_link_lease_runs_out(team):
    agents, _ = team
    survivors, frozen = agents[:2], agents[2]
    wait_for(survivors, lambda r: 3 in r["allocations"])
    frozen.proc.send_signal(signal.SIGSTOP)  # its TCP links stay up: only the lease can tell
    try:
        frozen_at = time.monotonic()
        lease_s = zenoh_config.DEFAULT_LEASE_MS / 1000
        reports = wait_for(survivors, lambda r: 3 not in r["allocations"], timeout_s=lease_s + 2.0)
        released_after_s = time.monotonic() - frozen_at
    finally:
        frozen.proc.kill()
        frozen.proc.wait()
    assert all(3 not in r["allocations"] and 3 not in r["members"] for r in reports)
    assert 0.5 * lease_s <= released_after_s <= lease_s + 0.5


if __name__ == "__main__" and sys.argv[1:2] == ["child"]:
    child_main(int(sys.argv[2]), sys.argv[3])
