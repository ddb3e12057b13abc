"""The ground station headless (textual pilot) against a live small setup.

A SITL subprocess with 3 vehicles sends MAVLink to the ground station's free port; a Zenoh
router and a synthetic team of 3 real team links publish states, intents and tiles. Synthetic
rather than ``skyscout companion``: a companion flies its vehicle and puts it back in
AUTO_MISSION, which would undo the ``rtl`` this test checks (docs/groundstation.md), and three of
them would not start within this test's budget. The test drives the screen like a user: the table
shows every UAV, the map's coverage grows, ``rtl 2`` is a FIPA request to agent 1 and a
MAVLink override the autopilot acknowledges and flies (HEARTBEAT custom mode AUTO_RTL), a
malformed team message shows as a warning and nothing else breaks, and the recording it
made is a mission directory whose ``.tlog`` pymavlink (MAVProxy's reader) parses.
"""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import pytest
import zenoh

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil

from companion import zenoh_config
from groundstation.app.picture import EventKind
from groundstation.app.screen import GcsApp
from groundstation.bench import SyntheticTeam
from groundstation.commands import build_registry
from groundstation.gcs import GcsConfig, open_station, world_spec
from groundstation.recorder import META_FILE, TEAM_FILE, TLOG_FILE

pytestmark = pytest.mark.timeout(150)
SLACK = 2.5  # on a loaded machine every wait may take longer; each ends as soon as its condition holds

ROOT = Path(__file__).resolve().parents[2]
WORLD = "small"
VEHICLES = 3


@contextmanager
def router(port: int):
    endpoint = f"tcp/127.0.0.1:{port}"
    session = zenoh.open(zenoh_config.router((endpoint,)).to_config())
    try:
        yield endpoint
    finally:
        session.close()


@contextmanager
def synthetic_team(endpoint: str, spec, inbox_agent: int | None = None, speedup: float = 4.0):
    """A synthetic team stepped by its own thread; ``received`` collects ``inbox_agent``'s FIPA messages."""
    team = SyntheticTeam(zenoh_config.client(endpoint), VEHICLES, spec, orbit_m=120.0).open()
    stop, received = threading.Event(), []

    def pump() -> None:
        wall0 = time.monotonic()
        while not stop.is_set():
            sim_ms = int((time.monotonic() - wall0) * 1000 * speedup)
            team.step(sim_ms)
            if inbox_agent is not None:
                received.extend(team.inbox(inbox_agent, sim_ms))
            time.sleep(0.05)

    thread = threading.Thread(target=pump, daemon=True)
    thread.start()
    try:
        yield team, received
    finally:
        stop.set()
        thread.join(5.0)
        team.close()


@contextmanager
def sitl(gcs_port: int, companion_base: int, tmp_path: Path):
    log = (tmp_path / "sitl.log").open("wb")
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sitl.cli",
            "--world",
            WORLD,
            "--vehicles",
            str(VEHICLES),
            "--speedup",
            "4",
            "--companion-port-base",
            str(companion_base),
            "--gcs-port",
            str(gcs_port),
        ],
        cwd=ROOT,
        stdout=log,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
    )
    try:
        yield process
    finally:
        process.terminate()
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
        log.close()


async def until(pilot, predicate, timeout_s: float, what: str, seen=None) -> None:
    """Wait for ``predicate`` (the very condition a test asserts), ``SLACK × timeout_s`` at most.

    Screen contents are asserted this way too, never after a fixed pause: the table, the progress
    bar and the map are redrawn at ``redraw_hz``, and on a loaded machine a redraw can come late.
    ``seen()``, if given, says what was there instead when the wait runs out.
    """
    limit_s = SLACK * timeout_s
    deadline = time.monotonic() + limit_s
    while not predicate():
        if time.monotonic() > deadline:
            instead = f"; seen: {seen()}" if seen is not None else ""
            raise AssertionError(f"timed out after {limit_s:g} s waiting for {what}{instead}")
        await pilot.pause(0.1)


async def type_line(pilot, line: str) -> None:
    await pilot.press(*line, "enter")


def events_text(station, kind: EventKind | None = None) -> str:
    return "\n".join(e.text for e in station.picture.events if kind is None or e.kind is kind)


def test_live_team_sitl_commands_and_recording(tcp_port, udp_port, port_block, tmp_path):
    spec = world_spec(WORLD)
    record = tmp_path / "mission"
    with (
        router(tcp_port) as endpoint,
        synthetic_team(endpoint, spec, inbox_agent=1) as (team, received),
        sitl(udp_port, port_block(VEHICLES), tmp_path) as sitl_process,
    ):
        config = GcsConfig(
            zenoh_config.client(endpoint),
            spec=spec,
            mavlink_url=f"udpin:127.0.0.1:{udp_port}",
            record_dir=record,
            snapshot_period_s=1.0,
        )

        async def drive() -> None:
            with open_station(config) as (station, _):
                app = GcsApp(station, build_registry(), "test", tick_hz=20.0, redraw_hz=5.0)
                async with app.run_test(size=(200, 60)) as pilot:
                    picture = station.picture

                    def everyone_heard() -> bool:
                        if sitl_process.poll() is not None:
                            log = (tmp_path / "sitl.log").read_text(errors="replace")[-2000:]
                            raise AssertionError(f"the SITL exited ({sitl_process.returncode}):\n{log}")
                        return len(station.monitor.addresses) == VEHICLES and len(picture.reports) == VEHICLES

                    def heard() -> str:
                        return f"MAVLink {sorted(station.monitor.addresses)}, Zenoh {sorted(picture.reports)}"

                    await until(pilot, everyone_heard, 30.0, "3 UAVs on MAVLink and Zenoh", heard)

                    def table_shows_everyone() -> bool:
                        table = app.query_one("#team").plain()
                        labels = [f"{sysid}/{sysid - 1}" for sysid in range(1, VEHICLES + 1)]
                        return all(label in table for label in [*labels, "QUADROTOR", "GoToFrontier"])

                    await until(
                        pilot,
                        table_shows_everyone,
                        10.0,
                        "every UAV's row in the team table",
                        lambda: app.query_one("#team").plain(),
                    )

                    first = picture.progress(station.clock()).coverage_frac
                    await until(
                        pilot,
                        lambda: picture.progress(station.clock()).coverage_frac > first + 0.02,
                        15.0,
                        f"coverage to grow from {first:.3f}",
                        lambda: f"{picture.progress(station.clock()).coverage_frac:.3f}",
                    )
                    await until(
                        pilot, lambda: "█" in app.query_one("#progress").plain(), 10.0, "the progress bar"
                    )

                    def map_shows_the_team() -> bool:
                        text = app.last_map.plain() if app.last_map is not None else ""
                        return all(label in text for label in ("1", "2", "3", "✚"))

                    await until(
                        pilot,
                        map_shows_the_team,
                        10.0,
                        "the UAVs' ids and goals on the map",
                        lambda: app.last_map.plain() if app.last_map is not None else "no map drawn",
                    )

                    team.malformed("agent/2/state", b"{this is not json")
                    await until(
                        pilot, lambda: picture.dropped >= 1, 10.0, "the malformed sample to be dropped"
                    )
                    assert "malformed" in events_text(station, EventKind.WARNING)
                    reports_before = picture.reports[2].sim_time_ms
                    await until(
                        pilot,
                        lambda: picture.reports[2].sim_time_ms > reports_before,
                        10.0,
                        "agent 2's states to keep coming after the bad one",
                    )

                    monitor = station.monitor
                    monitor.send_command(2, 400, (1, 0, 0, 0, 0, 0, 0))  # COMPONENT_ARM_DISARM: arm
                    await until(pilot, lambda: picture.telemetry[2].armed, 10.0, "UAV 2 armed")
                    await until(
                        pilot,
                        lambda: "UAV 2 [info]: Armed" in events_text(station, EventKind.STATUSTEXT),
                        5.0,
                        "the autopilot's STATUSTEXT in the log",
                    )
                    monitor.send_command(
                        2, 22, (0, 0, 0, float("nan"), float("nan"), float("nan"), float("nan"))
                    )
                    await until(
                        pilot, lambda: (picture.telemetry[2].alt_m or 0.0) > 1.0, 20.0, "UAV 2 airborne"
                    )

                    await type_line(pilot, "rtl 2")
                    await until(
                        pilot,
                        lambda: picture.telemetry[2].mode == "AUTO_RTL",
                        10.0,
                        "UAV 2's HEARTBEAT custom mode AUTO_RTL",
                    )
                    await until(
                        pilot,
                        lambda: "NAV_RETURN_TO_LAUNCH accepted" in events_text(station),
                        5.0,
                        "the override's COMMAND_ACK",
                    )
                    assert picture.telemetry[1].mode != "AUTO_RTL" and picture.telemetry[3].mode != "AUTO_RTL"
                    await until(
                        pilot,
                        lambda: any(m.content == {"action": "rtl"} for m in received),
                        5.0,
                        "the FIPA request at agent 1",
                    )

                    await type_line(pilot, "land 9")
                    await until(
                        pilot,
                        lambda: "no UAV 9" in events_text(station, EventKind.WARNING),
                        5.0,
                        "the refusal of a command to an unknown UAV",
                    )
                    assert len(picture.rows(station.clock())) == VEHICLES

        asyncio.run(drive())
    meta = json.loads((record / META_FILE).read_text())
    assert meta["grid"]["rows"] == spec.rows and meta["team"] == "team"
    keys = [json.loads(line)["key"] for line in (record / TEAM_FILE).read_text().splitlines()]
    assert any(k.endswith("agent/0/state") for k in keys) and any("/map/" in k for k in keys)
    assert any(k.endswith("msg/1") for k in keys)  # our own request is part of the record
    tlog = mavutil.mavlink_connection(str(record / TLOG_FILE), dialect="common")
    heartbeats = set()
    while (message := tlog.recv_match(type="HEARTBEAT")) is not None:
        heartbeats.add(message.get_srcSystem())
    assert heartbeats >= {1, 2, 3}
    assert (record / "maps" / "map_final.pgm").exists() and len(
        list((record / "maps").glob("map_*.yaml"))
    ) >= 2
