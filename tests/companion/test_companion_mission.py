"""`skyscout companion` flies a short mapping mission: real SITL, real MAVSDK, real Zenoh router.

The mission area is a 100 m square around the base of `small`, flown 20 m above home, so that a
whole mission (take-off, explore, the map done, home, land) is short enough to fly at speed-up 1
as well as 20: the same assertions at both speeds show that nothing in the companion assumes how
fast sim time runs. An observer on the team link checks what the companion publishes: its state
(the status words in order, take-off time, distance) and its tiles, whose merged map is scored
against the world's ground truth (the test may read it; the companion never does).
"""

from __future__ import annotations

import os
import signal
import socket
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
import zenoh

from companion import zenoh_config
from companion.scenario import load_scenario
from companion.team import TeamLink, TeamLinkConfig
from groundstation.processes import ProcessGroup
from maps.grid import CellState, classify
from maps.world import bundled_world, load_world

pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.timeout(150)]

FLIGHT_ALTITUDE_M = 80  # 20 m above home (the base is 60 m above the origin), clear of the hill tops
FAST_CLIMB = ["MPC_TKO_SPEED=4", "MPC_Z_VEL_MAX_DN=3", "MPC_LAND_SPEED=1.5", "MPC_LAND_ALT1=3",
              "MPC_LAND_ALT2=1"]


def short_scenario(path: Path, team: str) -> Path:
    """100 m × 100 m around the base pixel [60, 114] of `small` (5 m cells), 20 m above home."""
    world = yaml.safe_load((bundled_world("small") / "world.yaml").read_text())
    base_x_m, base_y_m = (c * world["cell_size_m"] + 2.5 for c in world["base"])
    origin = world["origin"]
    path.write_text(yaml.safe_dump({
        "name": "short", "world": "small", "team": team,
        "area": {"origin": {"lat": origin["lat"], "lon": origin["lon"], "alt_m": origin["alt_m"]},
                 "bounds_m": {"x_min": base_x_m - 52.5, "y_min": base_y_m - 77.5,
                              "x_max": base_x_m + 47.5, "y_max": base_y_m + 22.5}},
        "cell_size_m": 5, "flight_altitude_m": FLIGHT_ALTITUDE_M, "sensor_range_m": 60, "speed_m_s": 8,
        "agents": 1,
    }))
    return path


def wait_for_line(log_path: Path, text: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if log_path.exists() and text in log_path.read_text(errors="replace"):
            return
        time.sleep(0.05)
    raise AssertionError(f"{log_path.name} never said {text!r}")


def fly_short_mission(tmp_path: Path, speedup: float, port_block, wait_for_exit: bool,
                      pause_sitl_s: float = 0.0, pause_router_s: float = 0.0) -> dict:
    """Fly the short mission; with ``pause_sitl_s`` (``pause_router_s``), freeze the SITL (the Zenoh
    router) with SIGSTOP that long once exploring."""
    tcp = socket.socket()
    tcp.bind(("127.0.0.1", 0))
    endpoint = f"tcp/127.0.0.1:{tcp.getsockname()[1]}"
    tcp.close()
    companion_port, gcs_port = port_block(1), port_block(1)
    scenario_path = short_scenario(tmp_path / "short.yaml", f"short{int(speedup)}")
    scenario = load_scenario(scenario_path)
    spec = scenario.grid_spec()
    py = sys.executable
    statuses: list[str] = []
    with ProcessGroup(tmp_path / "logs") as group:
        router = group.start("router", [py, "-m", "companion.router", "--listen", endpoint])
        wait_for_line(router.log_path, "listening", 10)
        params = [arg for p in FAST_CLIMB for arg in ("--param", p)]
        sitl = group.start("sitl", [py, "-m", "sitl.cli", "--world", "small", "--speedup", str(speedup),
                             "--companion-port-base", str(companion_port), "--gcs-port", str(gcs_port),
                             *params])
        companion = group.start("companion", [
            py, "-m", "companion.cli", "--id", "0", "--mavlink", f"udpin://127.0.0.1:{companion_port}",
            "--zenoh", endpoint, "--scenario", str(scenario_path)], expected_exit=True)
        observer = TeamLink(TeamLinkConfig(scenario.team, None, spec, zenoh_config.client(endpoint)))
        with observer:
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                time.sleep(0.1)
                group.poll()
                observer.poll(0)
                state = observer.states.get(0)
                if state is not None and (not statuses or statuses[-1] != state.status):
                    statuses.append(state.status)
                if pause_sitl_s and statuses[-1:] == ["exploring"]:
                    os.kill(sitl.process.pid, signal.SIGSTOP)
                    time.sleep(pause_sitl_s)
                    observer.poll(0)
                    statuses.append(observer.states[0].status)
                    os.kill(sitl.process.pid, signal.SIGCONT)
                    pause_sitl_s = 0.0
                if pause_router_s and statuses[-1:] == ["exploring"]:
                    os.kill(router.process.pid, signal.SIGSTOP)
                    time.sleep(pause_router_s)
                    os.kill(router.process.pid, signal.SIGCONT)
                    pause_router_s = 0.0
                if wait_for_exit and companion.process.poll() is not None:
                    break
                if not wait_for_exit and statuses and statuses[-1] == "done":
                    break
            time.sleep(0.3)
            observer.poll(0)
            final = observer.states.get(0)
            merged = classify(observer.merged.log_odds)
            traffic = observer.traffic()
        exit_code = companion.process.poll()
        if wait_for_exit and exit_code is None:
            for signum in (signal.SIGUSR1, signal.SIGUSR2):  # threads' and tasks' stacks to its log
                os.kill(companion.process.pid, signum)
                time.sleep(1.0)
    log_tail = companion.log_path.read_text(errors="replace")[-15000:]
    return {"statuses": statuses, "final": final, "merged": merged, "traffic": traffic, "exit": exit_code,
            "spec": spec, "log_tail": log_tail}


def score_area(merged: np.ndarray, spec) -> tuple[float, float]:
    """Classified share of the area's mappable cells at the flight level, and the share classified right.

    Mappable as the referee defines it, within the area: free cells connected to the base and the
    occupied cells touching them.
    """
    world = load_world(bundled_world("small"))
    row0 = round(spec.origin_xy_m[1] / world.cell_size_m)
    col0 = round(spec.origin_xy_m[0] / world.cell_size_m)
    window = (slice(row0, row0 + spec.rows), slice(col0, col0 + spec.cols))
    occupied = world.occupied_at(FLIGHT_ALTITUDE_M)[window]
    _, labels = cv2.connectedComponents((~occupied).astype(np.uint8), connectivity=4)
    base_col, base_row = world.base_px
    reachable = labels == labels[base_row - row0, base_col - col0]
    touching = cv2.dilate(reachable.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    mappable = reachable | (touching & occupied)
    classified = (merged != CellState.UNKNOWN) & mappable
    correct = classified & ((merged == CellState.OCCUPIED) == occupied)
    return classified.sum() / mappable.sum(), correct.sum() / max(classified.sum(), 1)


def check_mission(result: dict) -> None:
    statuses = result["statuses"]
    assert statuses[:1] == ["launching"], statuses
    assert "exploring" in statuses and "done" in statuses, statuses
    assert statuses.index("exploring") < statuses.index("done")
    final = result["final"]
    assert final.takeoff_time_ms is not None and final.distance_m > 0
    coverage, accuracy = score_area(result["merged"], result["spec"])
    assert coverage >= 0.95, f"only {coverage:.3f} of the area's mappable cells classified"
    assert accuracy >= 0.97, accuracy
    assert result["traffic"]["map"]["rx_msgs"] > 0 and result["traffic"]["intent"]["rx_msgs"] > 0


def test_a_short_mission_maps_its_area_lands_and_exits_at_speedup_20(tmp_path, port_block):
    result = fly_short_mission(tmp_path, 20.0, port_block, wait_for_exit=True)
    check_mission(result)
    assert result["exit"] == 0, result["log_tail"]
    assert result["final"].status == "done" and result["final"].context == "Done"
    assert not result["final"].in_air and not result["final"].armed


def test_the_same_mission_at_speedup_1_reaches_done(tmp_path, port_block):
    check_mission(fly_short_mission(tmp_path, 1.0, port_block, wait_for_exit=False))


def test_a_frozen_vehicle_link_is_reported_and_the_mission_goes_on(tmp_path, port_block):
    result = fly_short_mission(tmp_path, 20.0, port_block, wait_for_exit=True, pause_sitl_s=5.0)
    statuses = result["statuses"]
    assert "vehicle_lost" in statuses, statuses
    lost = statuses.index("vehicle_lost")
    assert "done" in statuses[lost:], statuses
    check_mission(result)
    assert result["exit"] == 0, result["log_tail"]


def test_a_vehicle_link_lost_for_good_fails_the_mission_with_exit_3(tmp_path, port_block):
    result = fly_short_mission(tmp_path, 20.0, port_block, wait_for_exit=True, pause_sitl_s=12.0)
    assert result["exit"] == 3
    assert "exploring" in result["statuses"] and result["final"].status == "failed"
    log = (tmp_path / "logs" / "companion.log").read_text()
    assert "vehicle link lost for 10 s: the mission fails" in log and "mission failed" in log


def test_a_lost_team_link_holds_in_lost_link_and_the_mission_resumes_when_it_is_back(tmp_path, port_block):
    """A frozen router: the companion's session loses it after one link lease (1 s wall), the LostLink
    context holds, and when the router answers again the mission goes on to done. Speed-up 5 keeps the
    outage (~4 s wall, ~20 s sim) under the mission's 30 s sim give-up time."""
    result = fly_short_mission(tmp_path, 5.0, port_block, wait_for_exit=True, pause_router_s=4.0)
    log = (tmp_path / "logs" / "companion.log").read_text()
    assert "team link lost" in log and "team link back" in log
    assert "LostLink" in log[log.index("team link lost"):]
    check_mission(result)
    assert result["exit"] == 0, result["log_tail"]


def test_a_ground_station_hold_is_kept_until_resume_and_every_request_is_answered(tmp_path, port_block):
    """The operator has the vehicle: a FIPA ``hold`` from the ground station's id parks it, the
    mission does not undo it (it used to re-upload its plan within a second), and ``resume``
    gives it back; the companion answers each request on the sender's key."""
    from companion import protocol as p

    tcp = socket.socket()
    tcp.bind(("127.0.0.1", 0))
    endpoint = f"tcp/127.0.0.1:{tcp.getsockname()[1]}"
    tcp.close()
    companion_port, gcs_port = port_block(1), port_block(1)
    scenario_path = short_scenario(tmp_path / "short.yaml", "operator")
    scenario = load_scenario(scenario_path)
    py, station = sys.executable, 65535
    with ProcessGroup(tmp_path / "logs") as group:
        router = group.start("router", [py, "-m", "companion.router", "--listen", endpoint])
        wait_for_line(router.log_path, "listening", 10)
        params = [arg for p_ in FAST_CLIMB for arg in ("--param", p_)]
        ports = ["--companion-port-base", str(companion_port), "--gcs-port", str(gcs_port)]
        group.start("sitl", [py, "-m", "sitl.cli", "--world", "small", "--speedup", "5", *ports, *params])
        companion = group.start("companion", [
            py, "-m", "companion.cli", "--id", "0", "--mavlink", f"udpin://127.0.0.1:{companion_port}",
            "--zenoh", endpoint, "--scenario", str(scenario_path)], expected_exit=True)
        settings = zenoh_config.client(endpoint)
        observer = TeamLink(TeamLinkConfig(scenario.team, None, scenario.grid_spec(), settings))
        replies: list[p.FipaMessage] = []
        with observer, zenoh.open(zenoh_config.client(endpoint).to_config()) as session:
            answers = session.declare_subscriber(
                p.msg_key(scenario.team, station),
                lambda sample: replies.append(p.FipaMessage.decode(bytes(sample.payload.to_bytes()))))

            def request(action: str, conversation: str) -> None:
                message = p.FipaMessage(p.Performative.REQUEST, station, (0,), conversation,
                                        {"action": action}, 0, reply_with=conversation)
                session.put(p.msg_key(scenario.team, 0), message.encode())

            def wait_state(predicate, timeout_s: float = 60.0):
                deadline = time.monotonic() + timeout_s
                while time.monotonic() < deadline:
                    group.poll()
                    observer.poll(0)
                    state = observer.states.get(0)
                    if state is not None and predicate(state):
                        return state
                    time.sleep(0.1)
                raise AssertionError(f"state never matched; last {observer.states.get(0)}")

            wait_state(lambda s: s.status == "exploring")
            request("hold", "op-1")
            held = wait_state(lambda s: s.status == "operator" and s.mode == "HOLD", 20.0)
            time.sleep(2.0)  # 10 s sim: the mission would have re-flown its plan long before
            observer.poll(0)
            assert observer.states[0].mode == "HOLD" and observer.states[0].status == "operator"
            request("resume", "op-2")
            wait_state(lambda s: s.status in ("exploring", "done") and s.mode == "MISSION", 20.0)
            request("resume", "op-3")  # nobody holds it now
            request("dance", "op-4")
            wait_state(lambda s: s.status == "done", 90.0)
            deadline = time.monotonic() + 10
            while len(replies) < 4 and time.monotonic() < deadline:
                time.sleep(0.1)
            answers.undeclare()
        companion.process.wait(60)
    by_conversation = {r.conversation_id: r.performative for r in replies}
    assert by_conversation == {"op-1": p.Performative.AGREE, "op-2": p.Performative.AGREE,
                               "op-3": p.Performative.REFUSE, "op-4": p.Performative.NOT_UNDERSTOOD}
    assert held.context != "" and companion.process.returncode == 0
    log = (tmp_path / "logs" / "companion.log").read_text()
    assert "operator has the vehicle: hold requested by 65535" in log and "resumed by 65535" in log
