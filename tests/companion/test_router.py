"""`skyscout router`: a real router process that clients reach, and that stops cleanly on SIGINT/SIGTERM."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading

import pytest
import zenoh

from companion import router, zenoh_config


def start_router(port: int) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-m", "companion.router", "--listen", f"tcp/127.0.0.1:{port}"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    line = proc.stdout.readline()
    assert line.startswith(f"skyscout router listening on tcp/127.0.0.1:{port}"), proc.stderr.read()
    return proc


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_router_process_relays_between_clients_and_stops_on_signal(tcp_port, signum):
    proc = start_router(tcp_port)
    try:
        got = threading.Event()
        settings = zenoh_config.client(f"tcp/127.0.0.1:{tcp_port}")
        with zenoh.open(settings.to_config()) as sub_session, zenoh.open(settings.to_config()) as pub_session:
            received = []
            sub_session.declare_subscriber("skyscout/t/x", lambda s: (received.append(s.payload.to_bytes()),
                                                                     got.set()))
            for _ in range(250):  # up to 5 s for the subscription to reach the publisher
                pub_session.put("skyscout/t/x", b"hello")
                if got.wait(0.02):
                    break
            assert received and received[0] == b"hello"
    finally:
        proc.send_signal(signum)
        assert proc.wait(timeout=5) == 0


def test_router_run_returns_when_stopped(tcp_port):
    stop, lines = threading.Event(), []
    thread = threading.Thread(
        target=router.run, args=(zenoh_config.router((f"tcp/127.0.0.1:{tcp_port}",)), stop, lines.append)
    )
    thread.start()
    stop.set()
    thread.join(timeout=5)
    assert not thread.is_alive() and "listening on" in lines[0]


def test_bad_endpoint_is_refused_by_name():
    assert router.main(["--listen", "nonsense"]) == 2
    with pytest.raises(zenoh_config.ZenohConfigError, match="connect"):
        zenoh_config.ZenohSettings(zenoh_config.ZenohMode.CLIENT, connect=())
    with pytest.raises(zenoh_config.ZenohConfigError, match="lease_ms"):
        zenoh_config.client(lease_ms=5)
