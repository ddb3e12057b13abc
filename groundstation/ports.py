"""Free loopback ports, for the launcher's children and for tests that run side by side.

A port is "free" when a bind succeeds now; another process may still take it before the child
binds it, which is why callers pass the port on at once and the children bind it themselves.
"""

from __future__ import annotations

import socket


class NoFreePorts(RuntimeError):
    """No block of consecutive free ports was found on 127.0.0.1."""


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A port on 127.0.0.1 that nobody holds right now (UDP by default)."""
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def free_port_block(count: int, kind: int = socket.SOCK_DGRAM, attempts: int = 200) -> int:
    """The first of ``count`` consecutive free ports (per-vehicle port bases)."""
    for _ in range(attempts):
        base = free_port(kind)
        if base + count >= 65535:
            continue
        socks: list[socket.socket] = []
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
    kind_name = "UDP" if kind == socket.SOCK_DGRAM else "TCP"
    raise NoFreePorts(f"no block of {count} free {kind_name} ports on 127.0.0.1")
