"""Zenoh session configuration for every skyscout process, from one helper.

Every program that touches Zenoh (router, companion, ground station, benchmarks, tests) builds
its ``zenoh.Config`` here from a small frozen :class:`ZenohSettings`: the mode (router, peer,
client), where to listen, where to connect, multicast scouting on or off, and the link lease.
The shared command-line flags come from :func:`add_zenoh_arguments` and
:func:`settings_from_args`, so ``--zenoh`` means the same everywhere.

Defaults follow DESIGN.md: a client connecting to the team router on ``tcp/127.0.0.1:7447``,
multicast scouting off (on a laptop multicast finds stray sessions of other runs; on a field
network it is switched on explicitly), and a 1 s link lease instead of Zenoh's 10 s, because
membership — and with it the release of a dead teammate's allocations — follows the
liveliness token, which vanishes when the lease of the owner's link runs out. The rejected
alternative, JSON5 config files per deployment, would spread endpoints over files the tests
cannot see; a file can still be loaded with ``ZENOH_CONFIG`` semantics by ``zenohd`` itself.

Threads: Zenoh's receive runtime has two worker threads by default, and with a handful of links
carrying a few hundred small messages a second both wake for each batch. One is enough here, so
building a session's config (``to_config``) sets ``ZENOH_RUNTIME`` to ``RUNTIME_DEFAULT`` unless the
environment already names a runtime; Zenoh reads it once, when the process's first session starts
its runtime. In a 6-agent valley stack at 10× the companions' receive threads went from 7.0 to
5.1 ms of CPU per sim second, together (twelfth stop, docs/results.md).
"""

from __future__ import annotations

import argparse
import json
import os
import re
from dataclasses import dataclass
from enum import StrEnum

import zenoh

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
DEFAULT_ROUTER_LISTEN = "tcp/0.0.0.0:7447"
DEFAULT_LEASE_MS = 1000
RUNTIME_ENV = "ZENOH_RUNTIME"
RUNTIME_DEFAULT = "(rx: (worker_threads: 1))"  # Zenoh's RON syntax; its own default is 2
KEEP_ALIVES_PER_LEASE = 4
ENDPOINT_PATTERN = re.compile(r"(tcp|udp|tls|quic|ws|unixsock-stream)/\S+")


class ZenohConfigError(ValueError):
    """A bad endpoint, mode or lease; the message names the setting."""


class ZenohMode(StrEnum):
    """Zenoh's session modes: a router relays, a peer meshes with others, a client needs a router."""

    ROUTER = "router"
    PEER = "peer"
    CLIENT = "client"


def validate_endpoint(endpoint: str, setting: str = "endpoint") -> str:
    """``proto/address:port`` as Zenoh writes locators, e.g. ``tcp/127.0.0.1:7447``."""
    if not isinstance(endpoint, str) or not ENDPOINT_PATTERN.fullmatch(endpoint):
        raise ZenohConfigError(f"{setting}: {endpoint!r} is not a Zenoh endpoint such as {DEFAULT_ENDPOINT}")
    return endpoint


@dataclass(frozen=True)
class ZenohSettings:
    """How one process joins the team's Zenoh network.

    ``connect``: endpoints to dial (the router, or other peers); ``listen``: endpoints to accept
    on (a router or a peer others dial); ``multicast_scouting``: discover peers/routers by UDP
    multicast; ``lease_ms``: how long a silent link stays up — the failure-detection period.
    """

    mode: ZenohMode = ZenohMode.CLIENT
    connect: tuple[str, ...] = (DEFAULT_ENDPOINT,)
    listen: tuple[str, ...] = ()
    multicast_scouting: bool = False
    lease_ms: int = DEFAULT_LEASE_MS

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "mode", ZenohMode(self.mode))
        except ValueError:
            modes = [m.value for m in ZenohMode]
            raise ZenohConfigError(f"mode: {self.mode!r} is not one of {modes}") from None
        object.__setattr__(self, "connect", tuple(self.connect))
        object.__setattr__(self, "listen", tuple(self.listen))
        for endpoint in self.connect:
            validate_endpoint(endpoint, "connect")
        for endpoint in self.listen:
            validate_endpoint(endpoint, "listen")
        if self.mode is ZenohMode.CLIENT and not self.connect and not self.multicast_scouting:
            raise ZenohConfigError("connect: a client with multicast scouting off needs an endpoint")
        if self.mode is ZenohMode.ROUTER and not self.listen:
            raise ZenohConfigError("listen: a router needs an endpoint to listen on")
        if not isinstance(self.lease_ms, int) or not 100 <= self.lease_ms <= 600_000:
            raise ZenohConfigError(f"lease_ms: {self.lease_ms!r} outside [100, 600000]")

    def as_dict(self) -> dict[str, object]:
        """JSON-able fields, to hand the settings to a child process; ``ZenohSettings(**d)`` inverts it."""
        return {"mode": self.mode.value, "connect": list(self.connect), "listen": list(self.listen),
                "multicast_scouting": self.multicast_scouting, "lease_ms": self.lease_ms}

    def to_config(self) -> zenoh.Config:
        """The ``zenoh.Config`` these settings describe (and the runtime's threads, see the module)."""
        os.environ.setdefault(RUNTIME_ENV, RUNTIME_DEFAULT)
        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps(self.mode.value))
        conf.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        conf.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        conf.insert_json5("scouting/multicast/enabled", json.dumps(self.multicast_scouting))
        conf.insert_json5("transport/link/tx/lease", str(self.lease_ms))
        conf.insert_json5("transport/link/tx/keep_alive", str(KEEP_ALIVES_PER_LEASE))
        return conf


def client(endpoint: str = DEFAULT_ENDPOINT, lease_ms: int = DEFAULT_LEASE_MS) -> ZenohSettings:
    """A client of the router at ``endpoint`` (the usual companion and ground station)."""
    return ZenohSettings(ZenohMode.CLIENT, connect=(endpoint,), lease_ms=lease_ms)


def router(
    listen: tuple[str, ...] = (DEFAULT_ROUTER_LISTEN,),
    multicast_scouting: bool = False,
    lease_ms: int = DEFAULT_LEASE_MS,
) -> ZenohSettings:
    """A router accepting on ``listen``."""
    return ZenohSettings(ZenohMode.ROUTER, (), tuple(listen), multicast_scouting, lease_ms)


def peer(
    listen: tuple[str, ...] = (),
    connect: tuple[str, ...] = (),
    multicast_scouting: bool = False,
    lease_ms: int = DEFAULT_LEASE_MS,
) -> ZenohSettings:
    """A peer in a router-less mesh: it listens, dials the peers it knows and learns the rest by gossip."""
    return ZenohSettings(ZenohMode.PEER, tuple(connect), tuple(listen), multicast_scouting, lease_ms)


def add_zenoh_arguments(parser: argparse.ArgumentParser) -> None:
    """The Zenoh flags every skyscout program shares."""
    group = parser.add_argument_group("zenoh")
    group.add_argument("--zenoh", metavar="ENDPOINT", action="append", default=None,
                       help=f"endpoint to connect to (repeatable; default {DEFAULT_ENDPOINT})")
    group.add_argument("--zenoh-mode", choices=[m.value for m in ZenohMode if m is not ZenohMode.ROUTER],
                       default=ZenohMode.CLIENT.value, help="client of a router (default) or peer")
    group.add_argument("--zenoh-listen", metavar="ENDPOINT", action="append", default=[],
                       help="endpoint to listen on (peers; repeatable)")
    group.add_argument("--zenoh-multicast", action="store_true", help="enable multicast scouting")
    group.add_argument("--zenoh-lease-ms", type=int, default=DEFAULT_LEASE_MS,
                       help=f"link lease = failure-detection period (default {DEFAULT_LEASE_MS})")


def settings_from_args(args: argparse.Namespace) -> ZenohSettings:
    """:class:`ZenohSettings` from the flags of :func:`add_zenoh_arguments`."""
    mode = ZenohMode(args.zenoh_mode)
    connect = tuple(args.zenoh or (() if mode is ZenohMode.PEER else (DEFAULT_ENDPOINT,)))
    return ZenohSettings(mode, connect, tuple(args.zenoh_listen), args.zenoh_multicast, args.zenoh_lease_ms)
