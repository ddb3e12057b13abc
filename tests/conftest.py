"""Shared fixtures: free loopback ports, so that suites (and developers) can run side by side."""

from __future__ import annotations

import os
import socket

import pytest

os.environ.setdefault("MAVLINK20", "1")  # pymavlink reads this at import: MAVLink 2 everywhere


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A port on 127.0.0.1 that nobody holds right now (UDP by default)."""
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def free_port_block(count: int, kind: int = socket.SOCK_DGRAM) -> int:
    """The first of ``count`` consecutive free ports (for per-vehicle port bases)."""
    for _ in range(200):
        base = free_port(kind)
        if base + count >= 65535:
            continue
        socks = []
        try:
            for offset in range(count):
                sock = socket.socket(socket.AF_INET, kind)
                socks.append(sock)
                sock.bind(("127.0.0.1", base + offset))
            return base
        except OSError:
            continue
        finally:
            for sock in socks:
                sock.close()
    raise RuntimeError(f"no block of {count} free ports found")


@pytest.fixture
def port_block():
    """A factory: ``port_block(count, kind=SOCK_DGRAM)`` gives the first of ``count`` free ports."""
    return free_port_block


@pytest.fixture
def udp_port() -> int:
    return free_port(socket.SOCK_DGRAM)


@pytest.fixture
def tcp_port() -> int:
    return free_port(socket.SOCK_STREAM)
