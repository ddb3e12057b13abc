"""`skyscout router`: a Zenoh router hosted from the Python wheel, for a team on one or many machines.

``skyscout run`` starts one on ``tcp/127.0.0.1:7447`` and every companion and ground station
connects to it. Hosting it from ``eclipse-zenoh`` itself (a session in router mode) means no
second install: the rejected alternative, requiring the ``zenohd`` binary, adds a Rust build
or a package repository to a two-command set-up. ``zenohd`` remains a drop-in replacement
(docs/team-protocol.md). The router prints one line, ``skyscout router listening on <endpoints>``,
once it accepts connections, then runs until SIGINT or SIGTERM and closes its session.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Callable

import zenoh

from companion import zenoh_config


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="skyscout router", description="host a Zenoh router for the team")
    parser.add_argument("--listen", metavar="ENDPOINT", action="append", default=None,
                        help=f"endpoint to accept on (repeatable; {zenoh_config.DEFAULT_ROUTER_LISTEN})")
    parser.add_argument("--multicast", action="store_true", help="answer multicast scouting (off by default)")
    parser.add_argument("--lease-ms", type=int, default=zenoh_config.DEFAULT_LEASE_MS,
                        help="link lease = failure-detection period of connected sessions")
    return parser


def run(
    settings: zenoh_config.ZenohSettings, stop: threading.Event, announce: Callable[[str], None] = print
) -> None:
    """Host a router with ``settings`` until ``stop`` is set; ``announce`` gets the ready line."""
    with zenoh.open(settings.to_config()) as session:
        announce(f"skyscout router listening on {' '.join(settings.listen)} (zid {session.info.zid()})")
        stop.wait()


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        listen = tuple(args.listen or (zenoh_config.DEFAULT_ROUTER_LISTEN,))
        settings = zenoh_config.router(listen, args.multicast, args.lease_ms)
    except zenoh_config.ZenohConfigError as error:
        print(f"skyscout router: {error}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    try:
        run(settings, stop, announce=lambda line: print(line, flush=True))
    except zenoh.ZError as error:
        print(f"skyscout router: cannot listen on {' '.join(settings.listen)}: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
