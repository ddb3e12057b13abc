"""Shared fixtures: free loopback ports, so that suites (and developers) can run side by side."""

from __future__ import annotations

import os
import socket

import pytest

from groundstation.ports import free_port, free_port_block

os.environ.setdefault("MAVLINK20", "1")  # pymavlink reads this at import: MAVLink 2 everywhere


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
