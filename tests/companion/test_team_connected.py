"""A team link knows whether it reaches its team: the companion's LostLink context depends on it."""

import time

import zenoh

from companion import zenoh_config
from companion.team import TeamLink, TeamLinkConfig
from maps.grid import GridSpec, OccupancyGrid

SPEC = GridSpec(rows=32, cols=32, resolution_m=5.0)


def wait_for(predicate, timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.05)
    return predicate()


def test_connected_follows_the_router(tcp_port):
    endpoint = f"tcp/127.0.0.1:{tcp_port}"
    router = zenoh.open(zenoh_config.router(listen=(endpoint,)).to_config())
    link = TeamLink(TeamLinkConfig("cx", 0, SPEC, zenoh_config.client(endpoint)), OccupancyGrid(SPEC))
    assert not link.connected  # not open yet
    with link:
        assert wait_for(lambda: link.connected)
        router.close()
        assert wait_for(lambda: not link.connected), "the link still claims a router after it closed"
    assert not link.connected
