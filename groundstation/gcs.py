"""`skyscout gcs`: the text ground station — watch, command and record the team, or replay a recording.

``build_parser()`` and ``main(argv)`` are the command line; ``run(config)`` takes a
:class:`GcsConfig`; :func:`open_station` builds the running station (sources, model,
recorder) as a context manager, which the screen, ``--once`` and the tests share.

Inputs: the team over Zenoh (a read-only observer link; ``--zenoh``, ``--team``), the
autopilots over MAVLink on the ground-station port (``--mavlink``, ``udpin:0.0.0.0:14550``;
``none`` to go without). The map's geometry must be the team's: it comes from ``--scenario``
(the file the companions were given), else ``--world`` (the whole world's grid, as
``skyscout run --world`` derives its scenario), else the bundled ``valley`` world of
``make demo``; a replay takes it from the recording.

Modes: the interactive screen (default); ``--once --json``, which watches for ``--wait``
seconds and prints one JSON snapshot of the team picture; ``--replay DIR [--speed X]``, which
plays a mission directory back through the same inputs and views (``groundstation.replay``).
``--record DIR`` writes a mission directory while watching.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import socket
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import zenoh

from companion import protocol, zenoh_config
from companion.scenario import ScenarioError, load_scenario
from companion.zenoh_config import ZenohConfigError, ZenohSettings
from groundstation.app.picture import TeamPicture
from groundstation.app.station import Station
from groundstation.app.team_feed import TeamFeed
from groundstation.commands import build_registry
from groundstation.mavlink_monitor import MavlinkMonitor, MavlinkUrlError
from groundstation.ports import free_port
from groundstation.recorder import Recorder
from groundstation.replay import Recording, RecordingError, Replayer, load_recording
from maps.grid import GridSpec
from maps.world import WorldError, bundled_world, load_world

DEFAULT_MAVLINK = "udpin:0.0.0.0:14550"
DEFAULT_WORLD = "valley"
DEFAULT_TEAM = "team"
NO_MAVLINK = "none"
ONCE_DRAIN_S = 3.0  # --once --replay: longest drain, after the replay ends, of its samples in flight


class GcsError(RuntimeError):
    """The ground station cannot start: a bad option, an unreadable file, a port in use."""


@dataclass(frozen=True)
class GcsConfig:
    """Everything ``skyscout gcs`` takes; ``mavlink_url`` None runs without autopilots."""

    zenoh: ZenohSettings
    team: str = DEFAULT_TEAM
    spec: GridSpec | None = None
    mavlink_url: str | None = DEFAULT_MAVLINK
    record_dir: Path | None = None
    replay_dir: Path | None = None
    speed: float = 1.0
    once: bool = False
    json: bool = False
    wait_s: float = 2.0
    tick_hz: float = 10.0
    redraw_hz: float = 4.0
    snapshot_period_s: float = 10.0


def scenario_spec(path: Path) -> GridSpec:
    """The team's grid over a scenario's area, by the companions' own rule (whole cells, ceil).

    Taken from the launcher's copy of ``companion.runtime.grid_spec`` (which would import MAVSDK):
    a grid one cell off the companions' (``round`` did that for areas not a whole number of cells
    wide) makes the merge reject every tile.
    """
    return load_scenario(path).grid_spec()


def world_spec(text: str) -> GridSpec:
    """The grid of a world folder or bundled world name (``skyscout run --world`` maps the whole world)."""
    path = Path(text)
    return load_world(path if path.is_dir() else bundled_world(text)).grid_spec


@contextlib.contextmanager
def open_station(config: GcsConfig) -> Iterator[tuple[Station, Replayer | None]]:
    """The running station (and the replayer of a replay); everything is closed on exit."""
    with contextlib.ExitStack() as stack:
        replayer, recording = None, None
        zenoh_settings, team, spec = config.zenoh, config.team, config.spec
        if config.replay_dir is not None:
            recording = load_recording(config.replay_dir)
            team, spec = recording.team, recording.spec
            endpoint = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
            router = zenoh.open(zenoh_config.router((endpoint,)).to_config())
            stack.callback(router.close)
            zenoh_settings = zenoh_config.client(endpoint)
        if spec is None:
            spec = world_spec(DEFAULT_WORLD)
        recorder = None
        if config.record_dir is not None:
            recorder = stack.enter_context(
                Recorder(config.record_dir, team, spec, zenoh_settings, config.snapshot_period_s)
            )
        monitor = None
        mavlink_url = "udpin:127.0.0.1:0" if recording is not None else config.mavlink_url
        if mavlink_url is not None:
            monitor = MavlinkMonitor(mavlink_url, recorder.write_mavlink if recorder else None).open()
            stack.callback(monitor.close)
        feed = stack.enter_context(TeamFeed(team, spec, zenoh_settings))
        station = Station(TeamPicture(spec), feed, monitor, recorder, replay=recording is not None)
        if recording is not None:
            target = ("127.0.0.1", monitor.port)
            replayer = Replayer(recording, config.speed, zenoh_settings, target).start()
            stack.callback(replayer.stop)
        yield station, replayer


def _source_label(config: GcsConfig, recording: Recording | None) -> str:
    if recording is not None:
        return f"replay {recording.directory} ×{config.speed:g}"
    links = f"zenoh {' '.join(config.zenoh.connect) or config.zenoh.mode.value}"
    return (
        links
        + (f"  mavlink {config.mavlink_url}" if config.mavlink_url else "")
        + (f"  rec {config.record_dir}" if config.record_dir else "")
    )


def run(config: GcsConfig, out=None) -> int:
    """Run the ground station as ``config`` says (``--once`` prints to ``out``, stdout by default).

    The views and the textual app are imported here, in the mode that needs them: ``--once``
    (scripts, monitoring) starts without loading textual.
    """
    out = out or sys.stdout
    with open_station(config) as (station, replayer):
        if config.once:
            deadline = time.monotonic() + config.wait_s
            while time.monotonic() < deadline and not (replayer and replayer.finished.is_set()):
                station.tick(feed_timeout_s=0.05)
            drain_until = time.monotonic() + (ONCE_DRAIN_S if replayer else 0.0)
            while station.tick(feed_timeout_s=0.1) and time.monotonic() < drain_until:
                pass  # a replay's last samples still on their way; a live team never goes quiet
            snapshot = station.picture.snapshot(station.clock())
            if config.json:
                print(json.dumps(snapshot), file=out)
            else:
                from rich.console import Console

                from groundstation.app.views import team_table

                Console(file=out).print(team_table(station.picture.rows(station.clock())))
            return 0
        from groundstation.app.screen import GcsApp

        source = _source_label(config, replayer.recording if replayer else None)
        GcsApp(station, build_registry(), source, config.tick_hz, config.redraw_hz).run()
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="skyscout gcs",
        description="the text ground station: watch and "
        "command the team over Zenoh and MAVLink, record, replay",
    )
    zenoh_config.add_zenoh_arguments(parser)
    parser.add_argument("--team", default=DEFAULT_TEAM, help=f"team name (default {DEFAULT_TEAM})")
    parser.add_argument(
        "--mavlink",
        default=DEFAULT_MAVLINK,
        metavar="URL",
        help=f"ground-station MAVLink port (default {DEFAULT_MAVLINK}; 'none': no autopilots)",
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--scenario", type=Path, help="the scenario the companions fly: the map's grid")
    where.add_argument(
        "--world", help=f"world folder or bundled name for the map's grid (default {DEFAULT_WORLD})"
    )
    parser.add_argument("--record", type=Path, metavar="DIR", help="write a mission directory while watching")
    parser.add_argument("--replay", type=Path, metavar="DIR", help="play a mission directory back")
    parser.add_argument("--speed", type=float, default=1.0, help="replay speed factor (default 1)")
    parser.add_argument("--once", action="store_true", help="watch --wait seconds, print one snapshot, exit")
    parser.add_argument("--json", action="store_true", help="with --once: the snapshot as one JSON object")
    parser.add_argument("--wait", type=float, default=2.0, metavar="S", help="with --once: seconds to watch")
    parser.add_argument("--redraw-hz", type=float, default=4.0, help="screen redraws per second (default 4)")
    return parser


def config_from_args(args: argparse.Namespace) -> GcsConfig:
    """Validate the flags into a :class:`GcsConfig`; raises GcsError naming the flag."""
    try:
        settings = zenoh_config.settings_from_args(args)
        protocol.validate_team(args.team)
        spec = (
            scenario_spec(args.scenario) if args.scenario else world_spec(args.world) if args.world else None
        )
    except (
        ZenohConfigError,
        protocol.ProtocolError,
        ScenarioError,
        WorldError,
        FileNotFoundError,
        ValueError,
    ) as error:
        raise GcsError(str(error)) from None
    if args.speed <= 0 or args.wait < 0 or args.redraw_hz <= 0:
        raise GcsError("--speed and --redraw-hz must be > 0, --wait >= 0")
    if args.replay and args.record:
        raise GcsError("--replay and --record together would record the replay; choose one")
    return GcsConfig(
        settings,
        args.team,
        spec,
        None if args.mavlink == NO_MAVLINK else args.mavlink,
        args.record,
        args.replay,
        args.speed,
        args.once,
        args.json,
        args.wait,
        redraw_hz=args.redraw_hz,
    )


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return run(config_from_args(args))
    except (GcsError, MavlinkUrlError, RecordingError, ScenarioError, WorldError) as error:
        print(f"skyscout gcs: {error}", file=sys.stderr)
        return 2
    except zenoh.ZError as error:
        print(f"skyscout gcs: cannot join the team over Zenoh: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
