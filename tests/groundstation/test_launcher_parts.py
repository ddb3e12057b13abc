"""The launcher's parts on real processes and sockets, without companions.

A scenario derived from a world; bad input failing before anything starts; the team watch and
the run files fed by a synthetic team (two in-process TeamLinks publishing ground-truth tiles
and states through a real `skyscout router`); the SITL watch reading a real SITL's clock and a
real MAVLink STATUSTEXT crash report.
"""

from __future__ import annotations

import io
import socket
import sys
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion import protocol, zenoh_config
from companion.scenario import ScenarioError
from companion.team import TeamLink, TeamLinkConfig
from groundstation.launcher import (
    COMPANION_MISSION_FAILED,
    COMPANION_WAITING_TEXT,
    ExitCode,
    Progress,
    RunConfig,
    _check_children,
    _start_companions,
    main,
    prepare_mission,
)
from groundstation.launcher_outputs import GridMismatch, score_team_map, states_on_world, write_run_files
from groundstation.launcher_watch import AgentRecord, Crash, SitlWatch, TeamWatch, mavlink2_packets
from groundstation.processes import ChildDied, ProcessGroup
from groundstation.summary import Summary, read_summary
from maps.export import load_ros_map
from maps.grid import CellBounds, OccupancyGrid
from maps.world import bundled_world, load_world

EVIDENCE_L = 2.0
PYTHON = sys.executable


def wait_for(predicate, timeout_s: float, what: str, step=None) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if step is not None:
            step()
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def test_a_world_alone_gives_a_scenario_of_the_whole_world(tmp_path):
    mission = prepare_mission(RunConfig(world=bundled_world("small"), agents=3, out=tmp_path))
    world, scenario = mission.world, mission.scenario
    assert mission.scenario_path == tmp_path / "scenario.yaml" and mission.scenario_path.is_file()
    assert scenario.grid_spec() == world.grid_spec
    assert scenario.area.origin == world.origin
    assert scenario.flight_altitude_m == world.flight_altitude_m and scenario.cell_size_m == world.cell_size_m
    assert [a.id for a in scenario.agents] == [0, 1, 2]


def test_a_bundled_scenario_with_overrides(tmp_path):
    config = RunConfig(scenario="companion/scenarios/small.yaml", agents=1, time_limit_s=99.0, out=tmp_path)
    mission = prepare_mission(config)
    assert mission.world.name == "small" and len(mission.scenario.agents) == 1
    assert mission.scenario.time_limit_s == 99.0


def test_both_bundled_scenarios_fit_their_worlds(tmp_path):
    for name in ("small", "valley"):
        mission = prepare_mission(RunConfig(scenario=f"companion/scenarios/{name}.yaml", out=tmp_path / name))
        assert mission.scenario.grid_spec() == mission.world.grid_spec


def test_a_bad_scenario_fails_fast_naming_the_key_and_starts_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("world: small\narea: {origin: {lat: 28.6, lon: -81.2}, bounds_m: {x_min: 0, y_min: 0, "
                   "x_max: 600, y_max: 600}}\ncell_size_m: -5\nflight_altitude_m: 120\n")
    started = time.monotonic()
    code = main([str(bad), "--out", str(tmp_path / "out"), "--no-gcs"])
    assert code == ExitCode.BAD_INPUT
    assert time.monotonic() - started < 5.0
    assert "cell_size_m" in capsys.readouterr().err
    assert not (tmp_path / "out" / "logs").exists()


def test_a_scenario_off_the_worlds_cells_is_refused(tmp_path):
    off = tmp_path / "off.yaml"
    off.write_text("world: small\narea: {origin: {lat: 28.6024, lon: -81.2001, alt_m: 30}, bounds_m: "
                   "{x_min: 2.5, y_min: 0, x_max: 600, y_max: 600}}\n"
                   "cell_size_m: 5\nflight_altitude_m: 120\n")
    with pytest.raises(GridMismatch, match="not on world"):
        prepare_mission(RunConfig(scenario=off, out=tmp_path / "out"))


def test_agent_ids_must_be_the_sitls_vehicles(tmp_path):
    gappy = tmp_path / "gappy.yaml"
    gappy.write_text("world: small\narea: {origin: {lat: 28.6024, lon: -81.2001, alt_m: 30}, bounds_m: "
                     "{x_min: 0, y_min: 0, x_max: 600, y_max: 600}}\ncell_size_m: 5\nflight_altitude_m: 120\n"
                     "agents: [{id: 0}, {id: 5}]\n")
    with pytest.raises(ScenarioError, match=r"0\.\.N-1"):
        prepare_mission(RunConfig(scenario=gappy, out=tmp_path / "out"))


@pytest.mark.parametrize("config", [
    RunConfig(),
    RunConfig(world=bundled_world("small"), agents=0),
    RunConfig(world=bundled_world("small"), speedup=0.0),
])
def test_missing_or_bad_options_are_scenario_errors(config, tmp_path):
    with pytest.raises(ScenarioError):
        prepare_mission(RunConfig(**{**config.__dict__, "out": tmp_path}))


def truth_evidence(world, columns: slice) -> np.ndarray:
    """Log-odds that say the ground truth on the mappable cells of ``columns`` (0 elsewhere)."""
    log_odds = np.zeros((world.rows, world.cols), dtype=np.float32)
    mask = np.zeros_like(world.mappable)
    mask[:, columns] = world.mappable[:, columns]
    log_odds[mask & world.ground_truth_occupied] = EVIDENCE_L
    log_odds[mask & ~world.ground_truth_occupied] = -EVIDENCE_L
    return log_odds


def agent_state(agent_id: int, sim_ms: int, xy_m, status: str, distance_m: float) -> protocol.AgentState:
    return protocol.AgentState(
        sender=agent_id, sim_time_ms=sim_ms, lat_deg=28.6, lon_deg=-81.2, alt_m=120.0,
        x_m=xy_m[0], y_m=xy_m[1],
        vel_ned_m_s=(0.0, 0.0, 0.0), mode="MISSION", context="Explore", fuel_frac=1.0, battery_frac=0.9,
        health_frac=1.0, subcontext="Transit", armed=True, in_air=True, distance_m=distance_m, status=status,
        takeoff_time_ms=1_000,
    )


def test_team_watch_and_run_files_from_a_synthetic_team(tmp_path, tcp_port):
    world = load_world(bundled_world("small"))
    mission = prepare_mission(RunConfig(world=bundled_world("small"), agents=2, out=tmp_path))
    endpoint = f"tcp/127.0.0.1:{tcp_port}"
    spec = mission.scenario.grid_spec()
    halves = {0: slice(0, world.cols // 2), 1: slice(world.cols // 2, world.cols)}
    with ProcessGroup(tmp_path / "logs") as group:
        router = group.start("router", [PYTHON, "-m", "groundstation", "router", "--listen", endpoint])
        wait_for(lambda: "listening" in router.log_path.read_text(), 20.0, "the router")
        with TeamWatch(mission.scenario, zenoh_config.client(endpoint)) as watch:
            links = {}
            for agent_id, columns in halves.items():
                grid = OccupancyGrid(spec, truth_evidence(world, columns))
                config = TeamLinkConfig("team", agent_id, spec, zenoh_config.client(endpoint))
                links[agent_id] = link = TeamLink(config, grid).open()
                link.mark_changed(CellBounds(0, spec.rows, 0, spec.cols))
                link.publish_tiles(2_000)
            # states go out once the watch knows both agents, as in a mission (hundreds of them)
            wait_for(lambda: watch.link.members == {0, 1}, 10.0, "both agents' tokens",
                     step=lambda: watch.poll(0.05))
            for agent_id, link in links.items():
                x_m = halves[agent_id].start * spec.resolution_m + 50.0
                for step in range(5):   # a short track along the half
                    link.publish_state(agent_state(agent_id, 2_000 + 1_000 * step, (x_m, 100.0 + 40 * step),
                                                   "exploring", 40.0 * step))
                    time.sleep(0.01)
                done_ms = 50_000 + 10_000 * agent_id
                link.publish_state(agent_state(agent_id, done_ms, (x_m, 300.0), "done", 500.0))
            try:
                wait_for(lambda: watch.team_done and score_team_map(watch.link.merged, world).coverage == 1.0,
                         15.0, "the team's done and every tile", step=lambda: watch.poll(0.05))
                assert watch.first_takeoff_ms == 1_000 and watch.done_ms == 60_000
                assert watch.distances_m() == (500.0, 500.0)
                assert watch.team_bytes() > 1000
                assert "0:Explore/Transit" in watch.contexts()
                tracks = {i: r.track_xy_m for i, r in watch.agents.items()}
                timelines = {i: r.timeline for i, r in watch.agents.items()}
                assert all(len(points) == 6 for points in tracks.values())
                grid = watch.link.merged.copy()
            finally:
                for link in links.values():
                    link.close()
    score = score_team_map(grid, world)
    assert score.coverage == 1.0 and score.accuracy == 1.0
    summary = Summary(world="small", agents=2, complete=True, mapping_time_s=59.0, coverage=score.coverage,
                      accuracy=score.accuracy, collisions=0, distance_m=(500.0, 500.0), team_bytes=1,
                      bound_s=30.0, wall_s=1.0, realtime_factor=10.0)
    files = write_run_files(tmp_path, grid, tracks, summary, timelines)
    ros = load_ros_map(files.map_yaml)
    assert np.array_equal(ros.states, states_on_world(grid, world))
    assert ros.spec == world.grid_spec
    assert files.map_png.stat().st_size > 1000
    assert read_summary(files.summary_json).as_dict() == summary.as_dict()
    rows = files.tracks_csv.read_text().splitlines()
    assert rows[0] == "agent,sim_time_s,x_m,y_m,speed_m_s,context"
    assert len(rows) == 1 + sum(len(points) for points in timelines.values())
    assert {row.split(",")[0] for row in rows[1:]} == {"0", "1"}


def test_sitl_watch_reads_a_real_sitls_clock(tmp_path, port_block):
    companion_base = port_block(1)
    with SitlWatch() as watch, ProcessGroup(tmp_path) as group:
        group.start("sitl", [PYTHON, "-m", "groundstation", "sitl", "--world", "small", "--vehicles", "1",
                             "--speedup", "10", "--companion-port-base", str(companion_base),
                             "--gcs-port", str(watch.port)])
        wait_for(lambda: (watch.sim_s or 0.0) > 5.0, 60.0, "5 s of sim time", step=group.poll)
        first_sim_s, first_wall_s = watch.sim_s, time.monotonic()
        wait_for(lambda: watch.sim_s >= first_sim_s + 10.0, 30.0, "10 more sim seconds", step=group.poll)
        elapsed_wall_s = time.monotonic() - first_wall_s
    assert 2.0 < watch.realtime_factor <= 11.0
    assert elapsed_wall_s > 0.8
    assert watch.crashes == {}


def test_sitl_watch_counts_each_crashed_vehicle_once():
    sender = mavlink.MAVLink(None, srcSystem=3, srcComponent=1)
    with SitlWatch() as watch, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for text, severity in (("Crash detected: crashed into obstacle", mavlink.MAV_SEVERITY_CRITICAL),
                               ("Crash detected: again", mavlink.MAV_SEVERITY_CRITICAL),
                               ("Crash detected: only a notice", mavlink.MAV_SEVERITY_NOTICE),
                               ("Takeoff detected", mavlink.MAV_SEVERITY_INFO)):
            packet = sender.statustext_encode(severity, text.encode()).pack(sender)
            sock.sendto(packet, ("127.0.0.1", watch.port))
        wait_for(lambda: len(watch._texts) == 4, 5.0, "four STATUSTEXTs")
    assert watch.crashes == {3: Crash("Crash detected: crashed into obstacle", 0)}


def test_sitl_watch_relays_a_ground_station_both_ways(tmp_path, port_block):
    """A ground station behind the watch hears each vehicle and is answered by it (PARAM_REQUEST_READ)."""
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(0.5)
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    with gcs, SitlWatch(relay_to=gcs.getsockname()) as watch, ProcessGroup(tmp_path) as group:
        group.start("sitl", [PYTHON, "-m", "groundstation", "sitl", "--world", "small", "--vehicles", "2",
                             "--speedup", "5", "--companion-port-base", str(port_block(2)),
                             "--gcs-port", str(watch.port)])
        vehicles: dict[int, tuple] = {}
        answer = None
        deadline = time.monotonic() + 60.0
        while answer is None and time.monotonic() < deadline:
            group.poll()
            try:
                data, address = gcs.recvfrom(2048)
            except TimeoutError:
                continue
            for message in mav.parse_buffer(data) or ():
                sysid = message.get_srcSystem()
                vehicles.setdefault(sysid, address)
                if message.get_type() == "PARAM_VALUE" and sysid == 2:
                    answer = message
            if 2 in vehicles:
                gcs.sendto(mav.param_request_read_encode(2, 1, b"SIM_RANGE_M", -1).pack(mav), vehicles[2])
    assert set(vehicles) == {1, 2} and vehicles[1] != vehicles[2]
    assert answer is not None and answer.param_id == "SIM_RANGE_M" and answer.param_value == 60.0
    assert watch.sim_s is not None


def test_a_done_after_a_crash_does_not_count(tmp_path):
    mission = prepare_mission(RunConfig(world=bundled_world("small"), agents=2, out=tmp_path))
    watch = TeamWatch(mission.scenario, zenoh_config.client("tcp/127.0.0.1:9"))  # never opened: no I/O
    watch.agents[0].add(agent_state(0, 100_000, (10.0, 10.0), "done", 900.0))
    watch.lose(1, 50_000)
    watch.agents[1].add(agent_state(1, 60_000, (20.0, 20.0), "done", 400.0))
    assert watch.team_done and watch.done_ms == 100_000
    assert watch.finished(1) and watch.agents[1].done_ms is None
    watch.lose(0, 40_000)  # had it crashed before its done too, nobody finished the map
    assert not watch.team_done and watch.done_ms is None


def test_a_companion_that_landed_before_done_retires_but_one_that_died_stops_the_run(tmp_path):
    """Exit 3 (mission failed: landed on its battery reserve) takes the agent out; the run goes on."""
    mission = prepare_mission(RunConfig(world=bundled_world("small"), agents=2, out=tmp_path))
    watch = TeamWatch(mission.scenario, zenoh_config.client("tcp/127.0.0.1:9"))  # never opened: no I/O
    companions = {0: "companion-0", 1: "companion-1"}
    notes = io.StringIO()
    with ProcessGroup(tmp_path / "logs") as group:
        landed = group.start("companion-0", [PYTHON, "-c", "import sys; print('mission failed: failed'); "
                                             f"sys.exit({COMPANION_MISSION_FAILED})"], expected_exit=True)
        broken = group.start("companion-1", [PYTHON, "-c", "import sys, time; time.sleep(1); sys.exit(1)"],
                             expected_exit=True)
        landed.process.wait()
        _check_children(group, watch, companions, 500_000, Progress(notes))
        assert watch.agents[0].retired_ms == 500_000 and watch.finished(0) and not watch.nobody_mapping
        assert "companion-0 ended its mission before done (exit 3): mission failed" in notes.getvalue()
        broken.process.wait()
        with pytest.raises(ChildDied, match="companion-1 exited with code 1"):
            _check_children(group, watch, companions, 600_000, Progress(notes))
    watch.lose(1, 600_000)
    assert watch.nobody_mapping and not watch.team_done


def fake_python(tmp_path, body: str) -> str:
    """An executable standing in for the interpreter the launcher starts its children with."""
    path = tmp_path / "fake-python"
    path.write_text(f"#!/bin/sh\n{body}\n")
    path.chmod(0o755)
    return str(path)


def test_the_companions_are_waiting_for_their_autopilots_before_the_sitl_starts(tmp_path):
    """Their start-up must be over before the SITL's clock runs (it held a 10x clock at 6x)."""
    body = f'echo "$@" > "$0.$$.argv"; sleep 1; echo "agent: {COMPANION_WAITING_TEXT} on udpin"; sleep 30'
    config = RunConfig(world=bundled_world("small"), agents=2, out=tmp_path,
                       python=fake_python(tmp_path, body))
    mission = prepare_mission(config)
    with ProcessGroup(tmp_path / "logs") as group:
        started_s = time.monotonic()
        companions = _start_companions(config, mission, group, 40_000, "tcp/127.0.0.1:9")
        assert time.monotonic() - started_s >= 1.0  # it waited for the line, not for the processes
        assert companions == {0: "companion-0", 1: "companion-1"}
        assert all(COMPANION_WAITING_TEXT in (tmp_path / "logs" / f"{name}.log").read_text()
                   for name in companions.values())
        argvs = sorted(path.read_text() for path in tmp_path.glob("fake-python.*.argv"))
    assert [argv.split()[3:7] for argv in argvs] == [["--id", "0", "--mavlink", "udpin://127.0.0.1:40000"],
                                                     ["--id", "1", "--mavlink", "udpin://127.0.0.1:40001"]]
    assert all("--connect-timeout 90.0" in argv for argv in argvs)  # covers the SITL's own start-up


def test_a_companion_that_fails_to_start_stops_the_launch_at_once(tmp_path):
    config = RunConfig(world=bundled_world("small"), agents=2, out=tmp_path,
                       python=fake_python(tmp_path, 'echo "skyscout companion: no such scenario"; exit 2'))
    mission = prepare_mission(config)
    with ProcessGroup(tmp_path / "logs") as group:
        started_s = time.monotonic()
        with pytest.raises(ChildDied, match="companion-0 exited with code 2"):
            _start_companions(config, mission, group, 40_000, "tcp/127.0.0.1:9")
        assert time.monotonic() - started_s < 10.0


def test_a_watch_without_a_ground_station_stops_the_streams_it_does_not_read(tmp_path, port_block):
    """The vehicles keep their clock and stop the rest: 2 vehicles sent 51 packets per sim s, then 2.4."""
    counter = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    counter.bind(("127.0.0.1", 0))
    counter.settimeout(0.05)
    watched = []

    def packets_per_sim_s(wall_s: float) -> float:
        start_sim_s, count, deadline = watch.sim_s, 0, time.monotonic() + wall_s
        while time.monotonic() < deadline:
            try:
                data = counter.recv(2048)
            except TimeoutError:
                continue
            ids = [msg_id for msg_id, _ in mavlink2_packets(data)]
            count += len(ids)
            watched.extend(ids)
        return count / (watch.sim_s - start_sim_s)

    with SitlWatch(relay_to=counter.getsockname()) as watch, ProcessGroup(tmp_path) as group:
        group.start("sitl", [PYTHON, "-m", "groundstation", "sitl", "--world", "small", "--vehicles", "2",
                             "--speedup", "10", "--companion-port-base", str(port_block(2)),
                             "--gcs-port", str(watch.port)])
        wait_for(lambda: (watch.sim_s or 0.0) > 2.0, 60.0, "2 s of sim time", step=group.poll)
        before = packets_per_sim_s(1.5)
        watch.quiet_streams()
        packets_per_sim_s(0.5)
        watched.clear()
        after = packets_per_sim_s(1.5)
    counter.close()
    assert before > 40.0 and after < 5.0, (before, after)
    assert set(watched) <= {mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, mavlink.MAVLINK_MSG_ID_HEARTBEAT,
                            mavlink.MAVLINK_MSG_ID_STATUSTEXT}
    assert mavlink.MAVLINK_MSG_ID_SYSTEM_TIME in watched


def test_the_watch_frames_each_packet_of_a_packed_datagram():
    mav = mavlink.MAVLink(None, srcSystem=3, srcComponent=1)
    heartbeat = mav.heartbeat_encode(2, 12, 0, 0, 4).pack(mav)
    clock = mav.system_time_encode(0, 41_000).pack(mav)
    text = mav.statustext_encode(6, b"done").pack(mav)
    datagram = heartbeat + clock + text + clock[:7]  # a truncated tail is not a packet
    packets = list(mavlink2_packets(datagram))
    assert [msg_id for msg_id, _ in packets] == [0, 2, 253]
    assert [packet for _, packet in packets] == [heartbeat, clock, text]
    assert mavlink.MAVLink(None).parse_buffer(packets[1][1])[0].time_boot_ms == 41_000


def test_distances_stop_at_the_end_of_the_mapping():
    """The summary's distances are the mapping's: the flight home after the team's done is not in them."""
    record = AgentRecord(0)
    for sim_ms, distance_m, status in ((1_000, 0.0, "exploring"), (2_000, 40.0, "exploring"),
                                       (3_000, 90.0, "done"), (4_000, 240.0, "done")):
        record.add(agent_state(0, sim_ms, (0.0, distance_m), status, distance_m))
    assert record.distance_at_m(3_000) == 90.0
    assert record.distance_at_m(3_999) == 90.0
    assert record.distance_at_m(999) == 0.0
    assert record.distance_at_m(10_000) == 240.0
