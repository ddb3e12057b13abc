"""Shared fixtures: free loopback ports, so that suites (and developers) can run side by side."""

from __future__ import annotations

import os
import socket
import subprocess
import sys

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


@pytest.fixture
def sitl_on_small():
    """A factory: ``sitl_on_small(companion_port, gcs_port, speedup)`` starts `skyscout sitl` on the
    bundled ``small`` world, its output discarded; every SITL it started is stopped at teardown."""
    started: list[subprocess.Popen] = []

    def start(companion_port: int, gcs_port: int, speedup: float) -> subprocess.Popen:
        command = [sys.executable, "-m", "sitl.cli", "--world", "small", "--speedup", str(speedup),
                   "--companion-port-base", str(companion_port), "--gcs-port", str(gcs_port)]
        started.append(subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        return started[-1]

    yield start
    for process in started:
        process.terminate()
        process.wait(timeout=10)
