"""`skyscout bench team`: Zenoh round trip and tile throughput between two processes through a router.

Three processes on loopback: a router (``companion.router``), this process (agent 1) and an
echo process (agent 2, this module with ``--echo``). Both agents use the real
:class:`~companion.team.TeamLink`, so the figures include validation, the queue hand-off to
``poll()`` and the evidence merge, not just Zenoh.

- ``roundtrip_ms``: median time from agent 1 publishing an intent to it applying agent 2's
  state that answers it (agent 2 re-publishes its state stamped with the intent's sim time);
  both ends poll every 0.1 ms.
- ``tiles_per_s`` / ``tiles_lost``: agent 1 puts ``--tiles`` tiles of ``--tile-bytes`` of
  incompressible content (so the codec writes them raw at that size), agent 2 applies them;
  throughput is tiles ÷ (last applied − first put), on the shared monotonic clock of the
  machine; lost = put − received. Agent 2 counts every tile it ever received: agent 1 serves
  none before the tile phase, so the count needs no hand-over between the phases. Tiles go
  reliable with ``CongestionControl.BLOCK``: the publisher waits for room in its queue instead
  of dropping, so none may be lost.

- ``put_after_wait_ms``: what the companion's event loop does many times a second, timed: wake
  from a 1 ms wait and put a state; the median wall time less the 1 ms. Alone
  (``alone``), and while a second thread of this process runs pure Python, at CPython's default
  GIL switch interval (``busy_thread_5ms``) and at the companion's (``busy_thread_0.5ms``,
  ``companion.cli.GIL_SWITCH_INTERVAL_S``): the waking thread must take the GIL back from the
  busy one, which lets it go only when the interval has passed. In a companion the decision
  thread and the event loop are that pair, each side in turn.

Prints one JSON object. Figures on a loaded machine are pessimistic.
"""

from __future__ import annotations

import argparse
import json
import math
import socket
import statistics
import subprocess
import sys
import threading
import time

import numpy as np

from companion import protocol, zenoh_config
from companion.cli import GIL_SWITCH_INTERVAL_S
from companion.team import TeamLink, TeamLinkConfig
from maps.grid import GridSpec, OccupancyGrid
from maps.tiles import Publication, Tile, encode_tile

TEAM = "bench"
TILE_CELLS = 32
TILES_PER_SIDE = 20
SPEC = GridSpec(rows=TILE_CELLS * TILES_PER_SIDE, cols=TILE_CELLS * TILES_PER_SIDE, resolution_m=5.0)
SENDER, ECHO = 1, 2
LONG_LEASE_MS = 10**12
ECHO_TIMEOUT_S = 5.0  # longest wait for one round trip
ECHO_IDLE_S = 3.0  # the echo reports once no tile arrived for this long
PUTS_AFTER_WAIT = 200  # put_after_wait_ms: waits and puts timed per case
CPYTHON_SWITCH_INTERVAL_S = 0.005
WAIT_BEFORE_PUT_S = 0.001  # put_after_wait_ms: the wait before each put
ROUNDTRIP_POLL_S = 0.0001  # wall: how often both ends poll in the round-trip phase


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="skyscout bench team", description=__doc__.splitlines()[0])
    parser.add_argument("--roundtrips", type=int, default=300, help="intent/state round trips to time")
    parser.add_argument("--tiles", type=int, default=10_000, help="tile messages to send")
    parser.add_argument("--tile-bytes", type=int, default=1024, help="tile body size (cells = bytes, square)")
    parser.add_argument("--echo", metavar="ENDPOINT", help=argparse.SUPPRESS)
    parser.add_argument("--expect", type=int, default=0, help=argparse.SUPPRESS)
    return parser


def _state(sender: int, sim_time_ms: int) -> protocol.AgentState:
    return protocol.AgentState(sender, sim_time_ms, lat_deg=0.0, lon_deg=0.0, alt_m=0.0, x_m=0.0, y_m=0.0,
                               vel_ned_m_s=(0.0, 0.0, 0.0), mode="BENCH", context="Bench", fuel_frac=1.0,
                               battery_frac=1.0, health_frac=1.0)


def _tiles(count: int, tile_cells: int) -> list[Publication]:
    """``count`` tiles of random content cycling over the grid, each a newer version of its slot."""
    rng = np.random.default_rng(7)
    slots = [(tx, ty) for ty in range(TILES_PER_SIDE) for tx in range(TILES_PER_SIDE)]
    out = []
    for index in range(count):
        tile_x, tile_y = slots[index % len(slots)]
        q = rng.integers(-127, 128, size=(tile_cells, tile_cells), dtype=np.int8)
        tile = Tile(SENDER, tile_x, tile_y, index // len(slots) + 1, index, q)
        out.append(Publication(tile, encode_tile(tile)))
    return out


def run_echo(endpoint: str, tile_cells: int, expect_tiles: int) -> None:
    """Agent 2: answer each intent of agent 1 with a state stamped with its sim time, then count tiles."""
    config = TeamLinkConfig(TEAM, ECHO, SPEC, zenoh_config.client(endpoint), tile_cells=tile_cells)
    with TeamLink(config, OccupancyGrid(SPEC)) as link:
        link.publish_state(_state(ECHO, 0))
        answered = -1
        print(json.dumps({"ready": True}), flush=True)
        while True:
            _poll_soon(link)
            allocation = link.allocations.get(SENDER)
            if allocation is not None and allocation.sim_time_ms != answered:
                answered = allocation.sim_time_ms
                if allocation.goal_xy_m == (0.0, 0.0):
                    break  # the round-trip phase is over
                link.publish_state(_state(ECHO, answered))
        last_at = idle_since = time.monotonic()
        while _tiles_received(link) < expect_tiles and time.monotonic() - idle_since < ECHO_IDLE_S:
            if link.poll(0, timeout_s=0.2).handled:
                last_at = idle_since = time.monotonic()
        received = _tiles_received(link)
        print(json.dumps({"received": received, "last_at": last_at, "drops": link.drops()}), flush=True)


def put_after_wait_ms(link: TeamLink, puts: int, switch_interval_s: float | None) -> float:
    """Median wall time [ms] of a 1 ms wait and a state put, less the wait; with
    ``switch_interval_s``, while a second thread spins in pure Python at that GIL switch interval
    (the process's own interval is restored)."""
    stop = threading.Event()

    def spin() -> None:
        count = 0
        while not stop.is_set():
            count += 1

    previous_s = sys.getswitchinterval()
    spinner = None
    if switch_interval_s is not None:
        sys.setswitchinterval(switch_interval_s)
        spinner = threading.Thread(target=spin, daemon=True)
        spinner.start()
    try:
        samples_ms = []
        for seq in range(puts):
            start = time.perf_counter()
            time.sleep(WAIT_BEFORE_PUT_S)
            link.publish_state(_state(SENDER, seq))
            samples_ms.append((time.perf_counter() - start - WAIT_BEFORE_PUT_S) * 1000.0)
    finally:
        stop.set()
        if spinner is not None:
            spinner.join()
        sys.setswitchinterval(previous_s)
    return round(statistics.median(samples_ms), 3)


def _poll_soon(link: TeamLink) -> None:
    """Poll without waiting, then sleep ``ROUNDTRIP_POLL_S``: the round trip times the transport
    and the link's handling, not a blocking poll's look-again period (``team.CHANNEL_WAIT_S``,
    5 ms), which a companion never waits on: it polls on its cycles."""
    link.poll(0)
    time.sleep(ROUNDTRIP_POLL_S)


def _tiles_received(link: TeamLink) -> int:
    return link.traffic()["map"]["rx_msgs"]


def _free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def run_bench(roundtrips: int, tiles: int, tile_bytes: int) -> dict[str, object]:
    """Start the router and the echo, time the round trips, then the tiles; returns the figures."""
    tile_cells = math.isqrt(tile_bytes)
    endpoint = f"tcp/127.0.0.1:{_free_tcp_port()}"
    router = subprocess.Popen([sys.executable, "-m", "companion.router", "--listen", endpoint],
                              stdout=subprocess.PIPE, text=True)
    echo = None
    try:
        ready = router.stdout.readline()
        if not ready.startswith("skyscout router listening"):
            raise RuntimeError(f"the router did not start on {endpoint}: {ready!r}")
        echo = subprocess.Popen(
            [sys.executable, "-m", "companion.team_bench", "--echo", endpoint, "--expect", str(tiles),
             "--tile-bytes", str(tile_bytes)], stdout=subprocess.PIPE, text=True,
        )
        echo.stdout.readline()
        publications = _tiles(tiles, tile_cells)
        config = TeamLinkConfig(TEAM, SENDER, SPEC, zenoh_config.client(endpoint), tile_cells=tile_cells)
        with TeamLink(config, OccupancyGrid(SPEC)) as link:
            while ECHO not in link.states:
                link.poll(0, timeout_s=0.05)
            samples_ms = []
            for seq in range(1, roundtrips + 1):
                start = time.perf_counter()
                link.publish_intent(protocol.Intent(SENDER, seq, (1.0, 1.0), 10.0, LONG_LEASE_MS, 100.0))
                while link.states[ECHO].sim_time_ms != seq:
                    if time.perf_counter() - start > ECHO_TIMEOUT_S:
                        raise TimeoutError(f"echo did not answer round trip {seq} in {ECHO_TIMEOUT_S} s")
                    _poll_soon(link)
                samples_ms.append((time.perf_counter() - start) * 1000.0)
            link.publish_intent(
                protocol.Intent(SENDER, roundtrips + 1, (0.0, 0.0), 10.0, LONG_LEASE_MS, 100.0)
            )
            first_at = time.monotonic()
            link.put_tiles(publications)
            put_s = time.monotonic() - first_at
            result = json.loads(echo.stdout.readline())
            tile_traffic = link.traffic()["map"]
            after_wait_ms = {"alone": put_after_wait_ms(link, PUTS_AFTER_WAIT, None)}
            after_wait_ms.update({f"busy_thread_{1000 * interval_s:g}ms":
                                  put_after_wait_ms(link, PUTS_AFTER_WAIT, interval_s)
                                  for interval_s in (CPYTHON_SWITCH_INTERVAL_S, GIL_SWITCH_INTERVAL_S)})
        span_s = max(result["last_at"] - first_at, 1e-9)
        return {
            "roundtrip_ms": round(statistics.median(samples_ms), 3),
            "roundtrip_p90_ms": round(statistics.quantiles(samples_ms, n=10)[-1], 3),
            "roundtrips": roundtrips,
            "tiles": tiles,
            "tile_message_bytes": len(publications[0].payload) if publications else 0,
            "tiles_per_s": round(result["received"] / span_s, 1),
            "tiles_lost": tiles - result["received"],
            "tiles_put_s": round(put_s, 3),
            "tiles_sent_msgs": tile_traffic["tx_msgs"],
            "receiver_drops": sum(result["drops"].values()),
            "put_after_wait_ms": after_wait_ms,
            "qos": "reliable; tiles and intents CongestionControl.BLOCK, state DROP+express",
        }
    finally:
        for proc in (echo, router):
            if proc is not None and proc.poll() is None:
                proc.terminate()
                proc.wait(timeout=5)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.echo:
        run_echo(args.echo, math.isqrt(args.tile_bytes), args.expect)
        return 0
    if math.isqrt(args.tile_bytes) ** 2 != args.tile_bytes or args.roundtrips < 2 or args.tiles < 1:
        print("skyscout bench team: --tile-bytes must be a square, --roundtrips ≥ 2, --tiles ≥ 1",
              file=sys.stderr)
        return 2
    print(json.dumps(run_bench(args.roundtrips, args.tiles, args.tile_bytes)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
