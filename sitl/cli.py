"""`skyscout sitl`: run the world process until SIGINT/SIGTERM.

``build_parser()`` and ``main(argv)`` are the command line; ``run(config)`` takes a
``SitlConfig`` and is what tests and the launcher call. Signals only set the world's stop
flag, so the loop finishes its step and closes its sockets (a KeyboardInterrupt raised in the
middle of a JSBSim step or a send was the rejected alternative).
"""

from __future__ import annotations

import argparse
import gc
import logging
import math
import signal
import sys
from pathlib import Path

from maps.world import WorldError, bundled_world
from sitl.params import ParamError
from sitl.world_process import SitlConfig, WorldProcess

log = logging.getLogger("sitl")


def _world_dir(text: str) -> Path:
    """A folder, or the name of a bundled world (``small``, ``valley``)."""
    path = Path(text)
    if path.is_dir():
        return path
    try:
        return bundled_world(text)
    except (WorldError, FileNotFoundError, ValueError) as error:
        raise argparse.ArgumentTypeError(f"no world folder or bundled world {text!r}") from error


def _speedup(text: str) -> float:
    """A positive factor; 0 or 'max' runs flat out (no pacing)."""
    if text in ("0", "max", "inf"):
        return math.inf
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"speed-up must be > 0 (or 0/max for flat out), got {text}")
    return value


def _param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    return name.strip(), float(value)


def _sensor_params(args: argparse.Namespace) -> list[tuple[str, float]]:
    """The sensor options are parameters (clients may change them too); ``--param`` still wins."""
    options = (
        ("SIM_RANGE_M", args.range_m),
        ("SIM_RANGE_HZ", args.range_hz),
        ("SIM_RANGE_NOISE", args.range_noise_m),
    )
    return [(name, value) for name, value in options if value is not None]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="skyscout sitl",
        description="N JSBSim quadrotors behind PX4-style MAVLink 2 autopilots on one sim clock.",
    )
    parser.add_argument("--world", type=_world_dir, required=True, help="world folder or bundled world name")
    parser.add_argument("--vehicles", type=int, default=1, help="number of vehicles (system ids 1..N)")
    parser.add_argument(
        "--speedup", type=_speedup, default=1.0, help="sim seconds per wall second; 0 = flat out"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    parser.add_argument("--companion-port-base", type=int, default=14540, help="vehicle i sends to this + i")
    parser.add_argument("--gcs-port", type=int, default=14550, help="every vehicle also sends here")
    parser.add_argument("--host", default="127.0.0.1", help="address the vehicles' sockets bind to")
    parser.add_argument(
        "--companion-local-port-base",
        type=int,
        default=0,
        help="bind companion links to this + i (0: ephemeral)",
    )
    parser.add_argument("--gcs-local-port-base", type=int, default=0, help="bind gcs links to this + i")
    parser.add_argument("--physics-hz", type=float, default=120.0, help="physics rate [Hz sim]")
    parser.add_argument(
        "--gcs-obstacle-distance", action="store_true", help="send OBSTACLE_DISTANCE to the gcs too"
    )
    parser.add_argument(
        "--param", type=_param, action="append", default=[], help="NAME=VALUE for every vehicle"
    )
    parser.add_argument("--range-m", type=float, help="range sensor reach [m] (SIM_RANGE_M, default 60)")
    parser.add_argument(
        "--range-hz", type=float, help="range sweeps per sim second (SIM_RANGE_HZ, default 10)"
    )
    parser.add_argument(
        "--range-noise-m", type=float, help="range noise std [m] (SIM_RANGE_NOISE, default 0)"
    )
    parser.add_argument("--log-level", default="INFO", help="logging level (stderr)")
    return parser


def run(config: SitlConfig) -> int:
    """Run until SIGINT/SIGTERM; returns the exit code.

    The world built, its ~120,000 objects are frozen out of the cyclic garbage collector: a full
    collection of them paused the world process for 41 ms (six vehicles), 0.4 s of sim time at
    10× that the clock then caught up in a burst the companions had to keep up with. (The
    companion does the same, ``companion.runtime.freeze_start_up_objects``; the SITL imports none
    of the companion.)
    """
    world = WorldProcess(config)
    gc.collect()
    gc.freeze()
    return serve(world, config)


def serve(world: WorldProcess, config: SitlConfig) -> int:
    """Run a built world process until SIGINT/SIGTERM, then close it; returns the exit code."""
    previous = {}

    def on_signal(signum, frame) -> None:
        world.stop()

    for signum in (signal.SIGINT, signal.SIGTERM):
        previous[signum] = signal.signal(signum, on_signal)
    try:
        log.info(
            "sitl: %d vehicle(s) on %s, speed-up %gx, ready",
            config.vehicles,
            world.world.name,
            config.speedup,
        )
        world.run()
    finally:
        world.close()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    log.info("sitl: stopped at sim time %.1f s", world.clock.now_s)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=args.log_level.upper(), stream=sys.stderr, format="%(asctime)s %(name)s %(message)s"
    )
    try:
        config = SitlConfig(
            world=args.world,
            vehicles=args.vehicles,
            speedup=args.speedup,
            seed=args.seed,
            companion_port_base=args.companion_port_base,
            gcs_port=args.gcs_port,
            host=args.host,
            companion_local_port_base=args.companion_local_port_base,
            gcs_local_port_base=args.gcs_local_port_base,
            physics_hz=args.physics_hz,
            gcs_obstacle_distance=args.gcs_obstacle_distance,
            params=tuple(_sensor_params(args)) + tuple(args.param),
        )
        world = WorldProcess(config)
    except (ValueError, WorldError, ParamError, OSError) as error:
        # bad options, world or parameters, or a port taken: refused before the first step. A
        # failure of the running loop is a bug, not bad input: it keeps its traceback.
        print(f"skyscout sitl: {error}", file=sys.stderr)
        return 2
    return serve(world, config)


if __name__ == "__main__":
    raise SystemExit(main())
