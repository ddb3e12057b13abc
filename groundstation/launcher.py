"""`skyscout run`: a whole mapping mission — router, SITL, companions — scored against ground truth.

The launcher starts every program of the stack as its own process, exactly as a user would by
hand (``groundstation.processes``), so what is tested is what is deployed: a Zenoh router on a
free loopback port, one companion per vehicle with the scenario file, the SITL with N vehicles
once the companions wait for them, and, on a terminal, the ground station. It then watches
without taking part: the SITL's ground-station port for the sim clock and crash reports, and the
team's Zenoh keys as an observer for states, tracks and the merged map
(``groundstation.launcher_watch``). The run ends when every agent has said ``done``, at the
sim-time limit, or when no vehicle is left mapping (each crashed, or its companion ended the
mission before done, e.g. landed on its battery reserve); the merged map is scored by the
referee against the world's ground truth, which only the launcher and the SITL read, and
written with the summary (``groundstation.launcher_outputs``). Whatever happens — the
end, Ctrl-C, SIGTERM, a child that dies — every started process is stopped before ``run`` returns
or raises.

A scenario is the companions' whole knowledge of the mission. With ``--world DIR`` and no
scenario file, one is derived from the world (its whole area, origin, cell size and flight
altitude; range and speed as the SITL's sensor and the planner's defaults) and written into
OUT, so the run can be repeated from that file. The rejected alternative, companions reading
the world, would hand them ground truth.

Exit codes: 0 mapped; 3 stopped before the team was done (sim-time limit, every vehicle
crashed or landed before done); 1 a child died or the stack did not come up; 2 bad input
(scenario, world, options); 130 interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import json
import math
import signal
import socket
import sys
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from enum import IntEnum
from pathlib import Path
from typing import TextIO

import yaml

from companion import zenoh_config
from companion.scenario import Scenario, ScenarioError, load_scenario
from groundstation.launcher_outputs import GridMismatch, score_team_map, window_of, write_run_files
from groundstation.launcher_watch import SitlWatch, TeamWatch
from groundstation.ports import NoFreePorts, free_port, free_port_block
from groundstation.processes import ChildDied, ProcessGroup
from groundstation.summary import Summary
from maps.world import World, WorldError, bundled_world, load_world
from sitl.referee import coverage_bound_s

COMPANION_MISSION_FAILED = 3  # companion.cli.EXIT_FAILED (not imported: it would load MAVSDK here)

DEFAULT_SPEEDUP = 10.0
DEFAULT_SENSOR_RANGE_M = 60.0  # the SITL's SIM_RANGE_M default
DEFAULT_SPEED_M_S = 10.0
DEFAULT_CLIMB_SPEED_M_S = 6.0  # as the bundled scenarios: twice PX4's default, within what the F450 climbs
ROUTER_READY_TEXT = "skyscout router listening"
ROUTER_START_TIMEOUT_S = 30.0
SITL_START_TIMEOUT_S = 60.0
COMPANION_WAITING_TEXT = "waiting for the autopilot"  # companion.runtime logs it before connecting
COMPANION_START_TIMEOUT_S = 60.0
COMPANION_CONNECT_TIMEOUT_S = SITL_START_TIMEOUT_S + 30.0  # the SITL starts after the companions wait
CLOCK_STALL_TIMEOUT_S = 30.0  # wall seconds without a SYSTEM_TIME before the SITL counts as hung
DRAIN_WALL_S = 1.5  # after done: time for the last tiles to arrive
POLL_WALL_S = 0.1
PROGRESS_PIPE_WALL_S = 5.0
PROGRESS_TTY_WALL_S = 1.0
STOP_GRACE_S = 5.0


class ExitCode(IntEnum):
    MAPPED = 0
    CHILD_FAILED = 1
    BAD_INPUT = 2
    TIME_LIMIT = 3
    INTERRUPTED = 130


class LaunchError(RuntimeError):
    """The stack did not come up or stopped working (router not listening, SITL clock silent)."""


class RunInterrupted(RuntimeError):
    """SIGINT or SIGTERM reached the launcher; every child has been stopped."""


@dataclass(frozen=True)
class RunConfig:
    """One `skyscout run`. ``scenario`` or ``world`` (or both: the world overrides the scenario's).

    ``agents`` overrides the scenario's team size; ``time_limit_s`` its sim-time limit;
    ``zenoh_port`` 0 takes a free port; ``gcs`` starts the ground station (only on a terminal).
    """

    scenario: Path | None = None
    world: Path | None = None
    agents: int | None = None
    speedup: float = DEFAULT_SPEEDUP
    seed: int = 0
    out: Path | None = None
    time_limit_s: float | None = None
    zenoh_port: int = 0
    gcs: bool = True
    json: bool = False
    python: str = sys.executable


@dataclass(frozen=True)
class Mission:
    """What a run flies, resolved and validated before any process starts."""

    scenario: Scenario
    scenario_path: Path
    world: World
    world_dir: Path
    out: Path


# ---------------------------------------------------------------------------------------- scenario


def resolve_world_dir(text: str | Path, relative_to: Path | None = None) -> Path:
    """A world folder (absolute, relative to the scenario file, or to the cwd) or a bundled world's name."""
    path = Path(text)
    for candidate in ([relative_to / path] if relative_to and not path.is_absolute() else []) + [path]:
        if candidate.is_dir():
            return candidate
    return bundled_world(str(text))


def world_scenario(world: World, world_dir: Path, agents: int) -> dict:
    """A scenario mapping the whole world: its origin, area, cell size and flight altitude."""
    origin = world.origin
    return {
        "schema": 1,
        "name": f"{world.name}-{agents}",
        "world": str(world_dir.resolve()),
        "area": {
            "origin": {"lat": origin.lat0_deg, "lon": origin.lon0_deg, "alt_m": origin.alt0_m},
            "bounds_m": {"x_min": 0.0, "y_min": 0.0, "x_max": world.width_m, "y_max": world.height_m},
        },
        "cell_size_m": world.cell_size_m,
        "flight_altitude_m": world.flight_altitude_m,
        "sensor_range_m": DEFAULT_SENSOR_RANGE_M,
        "speed_m_s": DEFAULT_SPEED_M_S,
        "climb_speed_m_s": DEFAULT_CLIMB_SPEED_M_S,
        "agents": agents,
    }


def prepare_mission(config: RunConfig) -> Mission:
    """Resolve and validate world and scenario, write the scenario the companions get into OUT.

    Raises ``ScenarioError``, ``WorldError`` or ``GridMismatch`` naming what is wrong; nothing is
    started yet, so a bad input fails in well under a second.
    """
    if config.scenario is None and config.world is None:
        raise ScenarioError("give a SCENARIO file or --world DIR")
    if config.agents is not None and not 1 <= config.agents <= 254:
        raise ScenarioError(f"--agents {config.agents}: must be in [1, 254]")
    if not config.speedup > 0:
        raise ScenarioError(f"--speedup {config.speedup}: must be positive")
    if config.time_limit_s is not None and not config.time_limit_s > 0:
        raise ScenarioError(f"--time-limit {config.time_limit_s}: must be positive")
    if config.scenario is not None:
        scenario = load_scenario(config.scenario)
        if config.world is not None:
            world_dir = resolve_world_dir(config.world)
        elif scenario.world is not None:
            world_dir = resolve_world_dir(scenario.world, Path(config.scenario).parent)
        else:
            raise ScenarioError(f"{config.scenario}: no 'world' key and no --world given")
        world = load_world(world_dir)
        data = yaml.safe_load(Path(config.scenario).read_text())
        data["world"] = str(world_dir.resolve())
    else:
        world_dir = resolve_world_dir(config.world)
        world = load_world(world_dir)
        data = world_scenario(world, world_dir, config.agents or 1)
    if config.agents is not None:
        data["agents"] = config.agents
    if config.time_limit_s is not None:
        data["time_limit_s"] = config.time_limit_s
    out = config.out or Path("runs") / f"{world.name}-{datetime.now(UTC):%Y%m%d-%H%M%S}"
    out.mkdir(parents=True, exist_ok=True)
    scenario_path = out / "scenario.yaml"
    scenario_path.write_text(yaml.safe_dump(data, sort_keys=False))
    scenario = load_scenario(scenario_path)
    ids = sorted(spec.id for spec in scenario.agents)
    if ids != list(range(len(ids))):
        raise ScenarioError(f"{scenario_path}: agents = {ids}: the SITL's vehicles are 0..N-1 (system id = "
                            f"agent id + 1), so the agent ids must be too")
    window_of(scenario.grid_spec(), world)
    if scenario.flight_altitude_m != world.flight_altitude_m:
        raise ScenarioError(f"{scenario_path}: flight_altitude_m {scenario.flight_altitude_m:g} differs from "
                            f"world {world.name!r}'s {world.flight_altitude_m:g} (ground truth's altitude)")
    return Mission(scenario, scenario_path, world, world_dir, out)


# ------------------------------------------------------------------------------------------ ports


# ------------------------------------------------------------------------------------------- the run


class Progress:
    """Progress lines: one rewritten line on a terminal, a line every few seconds otherwise."""

    def __init__(self, stream: TextIO, enabled: bool = True):
        self.stream = stream
        self.tty = stream.isatty()
        self.enabled = enabled
        self._next_wall_s = 0.0

    def due(self) -> bool:
        return self.enabled and time.monotonic() >= self._next_wall_s

    def show(self, line: str) -> None:
        self._next_wall_s = time.monotonic() + (PROGRESS_TTY_WALL_S if self.tty else PROGRESS_PIPE_WALL_S)
        if self.tty:
            self.stream.write(f"\r\x1b[K{line[:200]}")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def note(self, line: str) -> None:
        if self.enabled:
            self.stream.write(("\r\x1b[K" if self.tty else "") + line + "\n")
            self.stream.flush()


def _module_argv(config: RunConfig, command: str, *args: object) -> list[str]:
    return [config.python, "-m", "groundstation", command, *(str(a) for a in args)]


def _wait_for_text(group: ProcessGroup, name: str, text: str, timeout_s: float) -> None:
    child = next(c for c in group.children if c.name == name)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        group.poll()
        with contextlib.suppress(OSError):
            if text in child.log_path.read_text(errors="replace"):
                return
        time.sleep(0.05)
    raise LaunchError(f"{name} did not say {text!r} within {timeout_s:g} s (log {child.log_path})")


class _Interrupt:
    """SIGINT/SIGTERM handler: raises ``RunInterrupted`` once, then lets the stopping finish."""

    def __init__(self) -> None:
        self.armed = True

    def handle(self, signum, _frame) -> None:
        if self.armed:
            self.armed = False
            raise RunInterrupted(f"stopped by {signal.Signals(signum).name}")


def run(config: RunConfig, progress_stream: TextIO | None = None) -> Summary:
    """Fly the mission of ``config`` and score it; see the module docstring.

    Raises ``ScenarioError``/``WorldError``/``GridMismatch`` (bad input, nothing started),
    ``ChildDied`` (a child exited; its log tail in the message), ``LaunchError`` (the stack did
    not come up) and ``RunInterrupted`` (SIGINT/SIGTERM). Every child is stopped in all cases.
    """
    wall_start_s = time.monotonic()
    mission = prepare_mission(config)
    stream = progress_stream if progress_stream is not None else (sys.stderr if config.json else sys.stdout)
    progress = Progress(stream)
    interrupt = _Interrupt()
    previous = {sig: signal.signal(sig, interrupt.handle) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with ProcessGroup(mission.out / "logs") as group, SitlWatch() as sitl:
            try:
                summary, grid, records = _fly(config, mission, group, sitl, progress, wall_start_s)
            finally:
                interrupt.armed = False  # a second Ctrl-C must not cut the stopping short
                group.stop(STOP_GRACE_S)
                _write_pids(mission.out, group)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    tracks = {agent_id: record.track_xy_m for agent_id, record in records.items()}
    timelines = {agent_id: record.timeline for agent_id, record in records.items()}
    files = write_run_files(mission.out, grid, tracks, summary, timelines)
    progress.note(f"wrote {files.map_png}, {files.map_yaml}, {files.summary_json}, {files.tracks_csv}")
    return summary


def _write_pids(out: Path, group: ProcessGroup) -> None:
    rows = [{"name": c.name, "pid": c.process.pid, "returncode": c.process.poll(), "log": str(c.log_path)}
            for c in group.children]
    (out / "processes.json").write_text(json.dumps(rows, indent=2) + "\n")


def _fly(config: RunConfig, mission: Mission, group: ProcessGroup, sitl: SitlWatch, progress: Progress,
         wall_start_s: float):
    scenario, world = mission.scenario, mission.world
    agents = len(scenario.agents)
    zenoh_port = config.zenoh_port or free_port(socket.SOCK_STREAM)
    endpoint = f"tcp/127.0.0.1:{zenoh_port}"
    group.start("router", _module_argv(config, "router", "--listen", endpoint))
    _write_pids(mission.out, group)
    _wait_for_text(group, "router", ROUTER_READY_TEXT, ROUTER_START_TIMEOUT_S)

    port_base = free_port_block(agents)
    with TeamWatch(scenario, zenoh_config.client(endpoint)) as team:
        companions = _start_companions(config, mission, group, port_base, endpoint)
        _start_sitl(config, mission, group, sitl, port_base)
        gcs_attached = _start_gcs(config, mission, group, sitl, endpoint, progress.stream)
        if not gcs_attached:
            sitl.quiet_streams()
        progress.enabled = not gcs_attached
        _write_pids(mission.out, group)
        progress.note(f"skyscout run: {agents} agent(s) on {world.name} at {config.speedup:g}x, "
                      f"logs in {group.log_dir}")
        limit_s = scenario.time_limit_s
        while True:
            _check_children(group, team, companions, round((sitl.sim_s or 0.0) * 1000), progress)
            team.poll(POLL_WALL_S, round((sitl.sim_s or 0.0) * 1000))
            _check_clock(sitl)
            if gcs_attached and not progress.enabled and not group.running("gcs"):
                progress.enabled = True  # the user closed the ground station: the terminal is ours again
            if progress.due():
                progress.show(_progress_line(sitl, team, world))
            for sysid, text in sitl.take_texts():
                if text.startswith("Crash"):
                    progress.note(f"vehicle {sysid}: {text}")
            for sysid, crash in sitl.crashes.items():
                team.lose(sysid - 1, crash.sim_time_ms)
            if team.team_done or (sitl.sim_s or 0.0) >= limit_s:
                break
            if team.nobody_mapping:
                progress.note("every vehicle has crashed or ended its mission: nothing left to map with")
                break
        drain_until = time.monotonic() + DRAIN_WALL_S
        while time.monotonic() < drain_until:
            team.poll(POLL_WALL_S)
        grid = team.link.merged.copy()
        score = score_team_map(grid, world)
        first_ms = team.first_takeoff_ms
        end_ms = team.done_ms if team.team_done else team.latest_sim_ms
        mapping_time_s = (end_ms - first_ms) / 1000.0 if first_ms is not None and end_ms is not None else 0.0
        summary = Summary(
            world=world.name,
            agents=agents,
            complete=team.team_done,
            mapping_time_s=max(mapping_time_s, 0.0),
            coverage=score.coverage,
            accuracy=score.accuracy,
            collisions=len(sitl.crashes),
            distance_m=team.distances_m(end_ms),
            team_bytes=team.team_bytes(),
            bound_s=coverage_bound_s(world, agents, scenario.sensor_range_m, scenario.speed_m_s),
            wall_s=time.monotonic() - wall_start_s,
            realtime_factor=sitl.realtime_factor,
        )
        ending = " - team done" if team.team_done else " - stopped before the team was done"
        progress.note(_progress_line(sitl, team, world) + ending)
        records = dict(team.agents)
    return summary, grid, records


def _start_companions(config: RunConfig, mission: Mission, group: ProcessGroup, port_base: int,
                      endpoint: str) -> dict[int, str]:
    """One companion per agent, each listening on its vehicle's port; returns agent id -> process name.

    Returns once every companion waits for its autopilot, so that their start-up (imports, the
    sweep kernel: 0.6-1 s of CPU each) is over before the SITL's clock runs. Started after the
    SITL, six of them held a 10x clock at 6x for two wall seconds while the vehicles stood on the
    ground, and the run's real-time factor read 9.9 for a stack that held 10 from then on.
    """
    companions = {}
    for spec in mission.scenario.agents:
        name = f"companion-{spec.id}"
        companions[spec.id] = name
        group.start(name, _module_argv(
            config, "companion", "--id", spec.id, "--mavlink", f"udpin://127.0.0.1:{port_base + spec.id}",
            "--zenoh", endpoint, "--scenario", mission.scenario_path.resolve(),
            "--connect-timeout", COMPANION_CONNECT_TIMEOUT_S), expected_exit=True)
    _write_pids(mission.out, group)
    deadline_s = time.monotonic() + COMPANION_START_TIMEOUT_S
    for name in companions.values():
        _wait_for_text(group, name, COMPANION_WAITING_TEXT, max(deadline_s - time.monotonic(), 0.0))
    return companions


def _start_sitl(config: RunConfig, mission: Mission, group: ProcessGroup, sitl: SitlWatch,
                port_base: int) -> None:
    """The SITL, a vehicle per agent, companion links from ``port_base``; returns once its clock runs."""
    group.start("sitl", _module_argv(
        config, "sitl", "--world", mission.world_dir, "--vehicles", len(mission.scenario.agents),
        "--speedup", config.speedup, "--seed", config.seed, "--companion-port-base", port_base,
        "--gcs-port", sitl.port))
    _write_pids(mission.out, group)
    deadline = time.monotonic() + SITL_START_TIMEOUT_S
    while sitl.sim_s is None:
        group.poll()
        if time.monotonic() > deadline:
            raise LaunchError(f"the SITL sent no SYSTEM_TIME within {SITL_START_TIMEOUT_S:g} s wall")
        time.sleep(0.05)


def _check_children(group: ProcessGroup, team: TeamWatch, companions: dict[int, str], sim_ms: int,
                    progress: Progress) -> None:
    """Raise ``ChildDied`` for a child that failed, or a companion that ended (even with 0) before its done.

    A companion ends by itself once the team is done and it has landed (exit 0). One that ends
    with the mission-failed code (its vehicle landed on its battery reserve, or could not fly the
    mission from where it stands) is a teammate out of the mission, not a broken stack: the run
    goes on with the others and is scored.
    """
    for agent_id, name in companions.items():
        child = next(c for c in group.children if c.name == name)
        code = child.process.poll()
        if code is None or team.finished(agent_id):
            continue
        if code != COMPANION_MISSION_FAILED:
            raise ChildDied(name, code, child.log_path)
        team.retire(agent_id, sim_ms)
        progress.note(f"{name} ended its mission before done (exit {code}): {_last_line(child.log_path)}")
    group.poll(ignore={name for agent_id, name in companions.items() if team.finished(agent_id)})


def _last_line(log_path: Path) -> str:
    lines = log_path.read_text(errors="replace").strip().splitlines()
    return lines[-1] if lines else "(empty log)"


def _check_clock(sitl: SitlWatch) -> None:
    heard = sitl.last_heard_wall_s
    if heard is not None and time.monotonic() - heard > CLOCK_STALL_TIMEOUT_S:
        raise LaunchError(f"the SITL's clock has been silent for {CLOCK_STALL_TIMEOUT_S:g} s wall")


def _progress_line(sitl: SitlWatch, team: TeamWatch, world: World) -> str:
    sim_s = sitl.sim_s or 0.0
    coverage = score_team_map(team.link.merged, world).coverage
    return (f"sim {sim_s:7.1f} s ({sitl.realtime_factor:4.1f}x)  coverage {100 * coverage:5.1f}%  "
            f"crashes {len(sitl.crashes)}  {team.contexts()}")


def _start_gcs(config: RunConfig, mission: Mission, group: ProcessGroup, sitl: SitlWatch, endpoint: str,
               stream: TextIO) -> bool:
    """The ground station, attached to the terminal, when wanted, possible and installed.

    It watches the team on Zenoh and the autopilots on MAVLink through the SITL watch's relay.
    """
    if not config.gcs or not (stream.isatty() and sys.stdin.isatty()):
        return False
    if importlib.util.find_spec("groundstation.gcs") is None:
        return False
    mavlink_port = free_port_block(1)
    sitl.relay_to = ("127.0.0.1", mavlink_port)
    group.start("gcs", _module_argv(
        config, "gcs", "--zenoh", endpoint, "--team", mission.scenario.team, "--scenario",
        mission.scenario_path.resolve(), "--mavlink", f"udpin:127.0.0.1:{mavlink_port}"),
        expected_exit=True, attached=True)
    return True


# ------------------------------------------------------------------------------------ command line


def _speedup(text: str) -> float:
    value = float(text)
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"speed-up must be a positive number, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="skyscout run", description="run a whole mapping mission (router, SITL, companions), score it")
    parser.add_argument("scenario", nargs="?", type=Path,
                        help="scenario YAML (e.g. companion/scenarios/small.yaml)")
    parser.add_argument("--world", type=Path,
                        help="world folder or bundled world name (overrides the scenario's)")
    parser.add_argument("--agents", type=int, help="number of agents (overrides the scenario's)")
    parser.add_argument("--speedup", type=_speedup, default=DEFAULT_SPEEDUP,
                        help=f"sim seconds per wall second (default {DEFAULT_SPEEDUP:g})")
    parser.add_argument("--seed", type=int, default=0, help="seed of the SITL's sensor noise")
    parser.add_argument("--out", type=Path, help="output folder (default runs/<world>-<UTC time>)")
    parser.add_argument("--json", action="store_true", help="print the summary JSON as the last stdout line")
    parser.add_argument("--no-gcs", action="store_true", help="do not start the ground station")
    parser.add_argument("--time-limit", type=float, metavar="S",
                        help="sim-time limit [s] (overrides the scenario's)")
    parser.add_argument("--zenoh-port", type=int, default=0,
                        help="router port on 127.0.0.1 (default: a free one)")
    return parser


def config_from_args(args: argparse.Namespace) -> RunConfig:
    return RunConfig(scenario=args.scenario, world=args.world, agents=args.agents, speedup=args.speedup,
                     seed=args.seed, out=args.out, time_limit_s=args.time_limit, zenoh_port=args.zenoh_port,
                     gcs=not args.no_gcs, json=args.json)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    config = config_from_args(args)
    try:
        summary = run(config)
    except (ScenarioError, WorldError, GridMismatch) as error:
        print(f"skyscout run: {error}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except (ChildDied, LaunchError, NoFreePorts) as error:
        print(f"skyscout run: {error}", file=sys.stderr)
        return ExitCode.CHILD_FAILED
    except RunInterrupted as error:
        print(f"skyscout run: {error}; every process stopped", file=sys.stderr)
        return ExitCode.INTERRUPTED
    if config.json:
        print(summary.to_json(), flush=True)
    else:
        print(json.dumps(summary.as_dict(), indent=2))
    return ExitCode.MAPPED if summary.complete else ExitCode.TIME_LIMIT

