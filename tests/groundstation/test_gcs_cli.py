"""``skyscout gcs`` flags and ``--once --json``, and the MAVLink monitor's command protocol against a bare
pymavlink autopilot (acknowledging, refusing, or silent)."""

from __future__ import annotations

import json
import math
import os
import socket
import threading
import time
from pathlib import Path

import pytest
import zenoh

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink

from companion import zenoh_config
from groundstation.app.picture import EventKind, TeamPicture
from groundstation.bench import SyntheticTeam
from groundstation.commands import TeamAction
from groundstation.gcs import build_parser, config_from_args, main
from groundstation.mavlink_monitor import MavlinkMonitor, MavlinkUrlError, mode_name, parse_udpin
from maps.grid import GridSpec

pytestmark = pytest.mark.timeout(30)
ROOT = Path(__file__).resolve().parents[2]


def test_flags_and_their_refusals(capsys):
    config = config_from_args(
        build_parser().parse_args(["--world", "small", "--mavlink", "none", "--team", "t1"])
    )
    assert (config.spec.rows, config.spec.resolution_m, config.mavlink_url, config.team) == (
        120,
        5.0,
        None,
        "t1",
    )
    assert config.zenoh.connect == (zenoh_config.DEFAULT_ENDPOINT,)
    assert main(["--team", "no/slash"]) == 2 and "not a team name" in capsys.readouterr().err
    assert main(["--mavlink", "tcp:127.0.0.1:5760", "--once"]) == 2
    assert "listens on UDP" in capsys.readouterr().err
    assert (
        main(["--replay", "/nonexistent", "--once"]) == 2
        and "not a skyscout recording" in capsys.readouterr().err
    )
    assert main(["--world", "nowhere"]) == 2


def test_once_json_prints_the_team(tcp_port, capsys):
    endpoint = f"tcp/127.0.0.1:{tcp_port}"
    spec = GridSpec(64, 64, 5.0)
    with zenoh.open(zenoh_config.router((endpoint,)).to_config()):
        team = SyntheticTeam(zenoh_config.client(endpoint), 2, spec, orbit_m=50.0).open()
        stop = threading.Event()

        def pump() -> None:
            wall0 = time.monotonic()
            while not stop.is_set():
                team.step(int((time.monotonic() - wall0) * 4000))
                time.sleep(0.05)

        thread = threading.Thread(target=pump, daemon=True)
        thread.start()
        try:
            argv = ["--zenoh", endpoint, "--mavlink", "none", "--once", "--json", "--wait", "3"]
            assert main(argv) == 0
        finally:
            stop.set()
            thread.join(5)
            team.close()
    # the default grid is the valley world's; the team's tiles lie inside it, so they merge
    snapshot = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [v["sysid"] for v in snapshot["vehicles"]] == [1, 2]
    assert all(v["member"] and v["context"] == "Mapping" for v in snapshot["vehicles"])
    assert snapshot["coverage"] > 0 and snapshot["traffic_bytes_s"]["state"] > 0


def test_url_and_mode_names():
    assert parse_udpin("udpin:0.0.0.0:14550") == ("0.0.0.0", 14550)
    assert parse_udpin("udpin://127.0.0.1:9") == ("127.0.0.1", 9)
    for bad in ("serial:/dev/ttyACM0", "udpin:14550", "udpin:host:port"):
        with pytest.raises(MavlinkUrlError):
            parse_udpin(bad)
    assert mode_name(4 << 16 | 5 << 24) == "AUTO_RTL" and mode_name(3 << 16) == "POSCTL"
    assert mode_name(9 << 16).startswith("custom")


class BareAutopilot:
    """A pymavlink autopilot ``sysid``: heartbeats, and COMMAND_ACKs with ``result`` (None: silent)."""

    def __init__(self, gcs_port: int, sysid: int, result: int | None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.target = ("127.0.0.1", gcs_port)
        self.result = result
        self.commands: list = []

    def beat(self) -> None:
        message = self.mav.heartbeat_encode(
            mavlink.MAV_TYPE_QUADROTOR,
            mavlink.MAV_AUTOPILOT_PX4,
            129,
            4 << 16 | 3 << 24,
            mavlink.MAV_STATE_ACTIVE,
        )
        self.sock.sendto(message.pack(self.mav), self.target)

    def serve(self) -> None:
        try:
            data = self.sock.recv(4096)
        except TimeoutError:
            return
        for message in self.mav.parse_buffer(data) or ():
            if message.get_type() == "COMMAND_LONG":
                self.commands.append(message)
                if self.result is not None:
                    ack = self.mav.command_ack_encode(message.command, self.result)
                    self.sock.sendto(ack.pack(self.mav), self.target)


def run_override(udp_port: int, result: int | None, seconds: float) -> tuple[TeamPicture, BareAutopilot]:
    picture = TeamPicture(GridSpec(8, 8, 1.0))
    monitor = MavlinkMonitor(f"udpin:127.0.0.1:{udp_port}").open()
    autopilot = BareAutopilot(udp_port, 4, result)
    try:
        autopilot.beat()
        deadline = time.monotonic() + 2.0
        while 4 not in monitor.addresses and time.monotonic() < deadline:
            monitor.poll(picture)
        lines = monitor.override(TeamAction.LAND, (4, 5), picture)
        assert "not heard on MAVLink" in lines[1] and "waiting for its ACK" in lines[0]
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            autopilot.serve()
            monitor.poll(picture)
    finally:
        monitor.close()
        autopilot.sock.close()
    return picture, autopilot


def test_override_acknowledged(udp_port):
    picture, autopilot = run_override(udp_port, mavlink.MAV_RESULT_ACCEPTED, 0.5)
    (command,) = autopilot.commands
    assert command.command == mavlink.MAV_CMD_NAV_LAND and command.target_system == 4
    assert math.isnan(command.param5) and picture.telemetry[4].mode == "AUTO_LOITER"
    assert any("NAV_LAND accepted" in e.text for e in picture.events if e.kind is EventKind.COMMAND)


def test_override_refused_says_the_result(udp_port):
    picture, _ = run_override(udp_port, mavlink.MAV_RESULT_DENIED, 0.5)
    assert any(
        "refused by the autopilot (DENIED)" in e.text for e in picture.events if e.kind is EventKind.WARNING
    )


def test_override_unanswered_is_retried_then_reported(udp_port):
    picture, autopilot = run_override(udp_port, None, 3.4)
    assert [c.confirmation for c in autopilot.commands] == [0, 1, 2]
    assert any("no ACK after 3 tries" in e.text for e in picture.events)


def test_scenario_grid_is_the_companions(tmp_path):
    """An area that is not a whole number of cells wide: the last partial cell is kept, as the companions
    keep it (``companion.runtime.grid_spec``), so the ground station's merge accepts their tiles."""
    text = (ROOT / "companion" / "scenarios" / "small.yaml").read_text()
    scenario = tmp_path / "odd.yaml"
    scenario.write_text(text.replace("x_max: 600, y_max: 600", "x_max: 512, y_max: 437"))
    config = config_from_args(build_parser().parse_args(["--scenario", str(scenario), "--mavlink", "none"]))
    assert (config.spec.rows, config.spec.cols, config.spec.origin_xy_m) == (88, 103, (0.0, 0.0))
