"""Recording a synthetic team and replaying it through the ground station's own inputs and views."""

from __future__ import annotations

import asyncio
import json
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from companion import zenoh_config
from groundstation.app.screen import GcsApp
from groundstation.bench import SyntheticAutopilots, SyntheticTeam
from groundstation.commands import build_registry
from groundstation.gcs import GcsConfig, main, open_station
from groundstation.recorder import TEAM_FILE, TLOG_FILE
from groundstation.replay import RecordingError, load_recording, read_tlog
from maps.export import load_ros_map
from maps.grid import CellState, GridSpec

pytestmark = pytest.mark.timeout(60)

SPEC = GridSpec(96, 96, 5.0)
AGENTS = 3


def record_mission(directory: Path, tcp_port: int, udp_port: int, seconds: float = 3.0) -> None:
    """A synthetic 3-agent team and its autopilots' telemetry, watched and recorded by the station."""
    endpoint = f"tcp/127.0.0.1:{tcp_port}"
    with zenoh.open(zenoh_config.router((endpoint,)).to_config()):
        config = GcsConfig(
            zenoh_config.client(endpoint),
            spec=SPEC,
            mavlink_url=f"udpin:127.0.0.1:{udp_port}",
            record_dir=directory,
            snapshot_period_s=1.0,
        )
        with open_station(config) as (station, _):
            team = SyntheticTeam(zenoh_config.client(endpoint), AGENTS, SPEC, orbit_m=80.0).open()
            autopilots = SyntheticAutopilots(("127.0.0.1", udp_port), AGENTS)
            team.malformed("agent/1/intent", b"\x00\x01 garbage")
            wall0 = time.monotonic()
            while (elapsed := time.monotonic() - wall0) < seconds:
                team.step(int(elapsed * 10_000))  # 10x sim
                autopilots.step(elapsed, int(elapsed * 10_000))
                station.tick(feed_timeout_s=0.02)
            team.close()
            autopilots.close()
            drain_until = time.monotonic() + 1.0
            while time.monotonic() < drain_until:
                station.tick(feed_timeout_s=0.05)
            assert station.picture.progress(station.clock()).coverage_frac > 0.05


def test_replay_reproduces_the_final_map_in_the_same_views(tcp_port, udp_port, tmp_path):
    mission = tmp_path / "mission"
    record_mission(mission, tcp_port, udp_port)
    recording = load_recording(mission)
    final = load_ros_map(recording.final_map).states
    assert recording.packets and recording.team_records and np.count_nonzero(final) > 0

    async def drive() -> None:
        config = GcsConfig(zenoh_config.client(), replay_dir=mission, speed=4.0)
        with open_station(config) as (station, replayer):
            app = GcsApp(station, build_registry(), "replay", tick_hz=20.0, redraw_hz=5.0)
            async with app.run_test(size=(180, 50)) as pilot:
                deadline = time.monotonic() + 20.0
                while not replayer.finished.is_set() and time.monotonic() < deadline:
                    await pilot.pause(0.1)
                assert replayer.finished.is_set(), "the replay did not finish"
                picture = station.picture
                deadline = time.monotonic() + 10.0  # the last tiles may still be on their way
                while not np.array_equal(picture.cells, final) and time.monotonic() < deadline:
                    await pilot.pause(0.1)
                assert np.array_equal(picture.cells, final), (
                    f"{np.count_nonzero(picture.cells != final)} cells differ from the recorded final map"
                )
                assert [row.sysid for row in picture.rows(station.clock())] == [1, 2, 3]
                assert {t.mode for t in picture.telemetry.values()} == {"AUTO_MISSION"}
                assert picture.dropped >= 1  # the recorded malformed intent shows again
                assert all(f"{s}/{s - 1}" in app.query_one("#team").plain() for s in (1, 2, 3))
                assert not app.run_command("rtl all")
                assert "replay" in picture.events[-2].text
            redraws = app.redraws
            app.redraw()  # a redraw timer firing during shutdown: the panes are gone, nothing is drawn
            assert app.redraws == redraws

    asyncio.run(drive())


def test_once_json_of_a_replay_prints_the_final_picture(tcp_port, udp_port, tmp_path, capsys):
    mission = tmp_path / "mission"
    record_mission(mission, tcp_port, udp_port, seconds=2.0)
    assert main(["--replay", str(mission), "--speed", "8", "--once", "--json", "--wait", "15"]) == 0
    snapshot = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [v["sysid"] for v in snapshot["vehicles"]] == [1, 2, 3]
    final = load_ros_map(load_recording(mission).final_map).states
    assert snapshot["coverage"] == pytest.approx(
        np.count_nonzero(final != CellState.UNKNOWN) / final.size, abs=1e-4
    )


def test_bad_recordings_are_refused_naming_the_file(tmp_path):
    with pytest.raises(RecordingError, match=r"meta\.json"):
        load_recording(tmp_path)
    (tmp_path / TLOG_FILE).write_bytes(b"\x00" * 8 + b"\x42junk")
    with pytest.raises(RecordingError, match="not a MAVLink start byte"):
        read_tlog(tmp_path / TLOG_FILE)


def test_a_truncated_last_team_line_is_tolerated(tcp_port, udp_port, tmp_path):
    mission = tmp_path / "mission"
    record_mission(mission, tcp_port, udp_port, seconds=1.0)
    team_file = mission / TEAM_FILE
    lines = team_file.read_text().splitlines()
    team_file.write_text("\n".join([*lines[:-1], lines[-1][: len(lines[-1]) // 2]]) + "\n")
    assert len(load_recording(mission).team_records) == len(lines) - 1
    team_file.write_text("\n".join(["{broken", *lines]) + "\n")
    with pytest.raises(RecordingError, match=f"{TEAM_FILE}:1"):
        load_recording(mission)
    unknown = json.dumps({**json.loads(lines[0]), "kind": "delete"})
    team_file.write_text("\n".join([lines[0], unknown, *lines[1:]]) + "\n")
    with pytest.raises(RecordingError, match=f"{TEAM_FILE}:2: bad record .*'delete'"):
        load_recording(mission)
