"""`skyscout companion`: one UAV's CxBR mapping agent, between its autopilot and its team.

``main(argv)`` parses the flags (DESIGN.md: ``--id I``, ``--mavlink URL`` defaulting to
``udpin://0.0.0.0:14540+I``, ``--zenoh ENDPOINT``, ``--scenario FILE``, ``--log-level``) into a
:class:`~companion.runtime.CompanionConfig` and hands it to :func:`run`, which tests call
directly. Exit codes: 0 the mission ended done (or the companion was stopped by SIGINT/SIGTERM),
1 the vehicle or the team link could not be reached, 2 bad arguments or a bad scenario, 3 the
mission failed or cannot be flown from where the vehicle stands (vehicle link lost, flight
altitude not above home). Every failure prints one line naming what is wrong.

``main`` shortens the process's GIL switch interval to ``GIL_SWITCH_INTERVAL_S``. A decision runs
in a worker thread while the event loop serves the links, and each side lets the GIL go many
times a second (a numba kernel, a Zenoh ``put``, a wait for a datagram); taking it back waits up
to the interval whenever the other side is busy in Python. At CPython's 5 ms, waking from a wait
and putting a state beside a thread busy in Python took 5.5 ms of wall time (0.8 ms at 0.5 ms;
``skyscout bench team``), and a decision of 15 ms of CPU took 79 ms of wall time in a 6-agent
valley run at 7.9×, 0.6 s of sim time.
"""

from __future__ import annotations

import argparse
import asyncio
import faulthandler
import io
import logging
import signal
import sys
import time

import zenoh

from companion import zenoh_config
from companion.cxbr.agent import AgentState
from companion.runtime import Companion, CompanionConfig, CompanionError
from companion.scenario import ScenarioError, load_scenario
from companion.vehicle_link import VehicleLinkError

COMPANION_PORT_BASE = 14540
EXIT_OK, EXIT_LINK, EXIT_USAGE, EXIT_FAILED = 0, 1, 2, 3
GIL_SWITCH_INTERVAL_S = 0.0005
"""How long a thread that wants the GIL waits before it asks the holder to let go (CPython's
default: 5 ms; see the module docstring)."""

log = logging.getLogger("skyscout.companion")


def default_mavlink_url(agent_id: int) -> str:
    """PX4's SITL convention: vehicle I sends to the companion at UDP 14540 + I."""
    return f"udpin://0.0.0.0:{COMPANION_PORT_BASE + agent_id}"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="skyscout companion",
                                     description="one UAV's CxBR mapping agent against its autopilot")
    parser.add_argument("--id", type=int, required=True, dest="agent_id",
                        help="agent id (0-based; its autopilot is MAVLink system id + 1)")
    parser.add_argument("--mavlink", metavar="URL", default=None,
                        help="MAVSDK connection URL (default udpin://0.0.0.0:14540+ID; a real vehicle: "
                             "serial:///dev/ttyACM0:921600 or udpin://0.0.0.0:14540)")
    parser.add_argument("--scenario", metavar="FILE", required=True, help="scenario YAML file")
    parser.add_argument("--connect-timeout", type=float, default=15.0, metavar="S",
                        help="wall seconds to wait for the autopilot (default 15)")
    parser.add_argument("--log-level", default="INFO", help="logging level (default INFO)")
    zenoh_config.add_zenoh_arguments(parser)
    return parser


def log_tasks() -> None:
    """`kill -USR2 PID`: every asyncio task's stack to the log (SIGUSR1 gives the threads')."""
    for task in asyncio.all_tasks():
        stream = io.StringIO()
        task.print_stack(file=stream)
        log.warning("task %s:\n%s", task.get_name(), stream.getvalue())


def run(config: CompanionConfig) -> int:
    """Fly ``config``'s mission until it ends; returns the exit code."""
    companion = Companion(config)
    cpu_start_s = time.process_time()

    async def fly() -> AgentState:
        loop = asyncio.get_running_loop()
        for signum in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(signum, companion.stop)
        loop.add_signal_handler(signal.SIGUSR2, log_tasks)
        return await companion.run()

    try:
        final = asyncio.run(fly())
    except VehicleLinkError as error:
        log.error("vehicle link: %s", error)
        return EXIT_LINK
    except zenoh.ZError as error:
        log.error("team link: cannot open Zenoh session (%s): %s", config.zenoh.connect, error)
        return EXIT_LINK
    except CompanionError as error:
        log.error("%s", error)
        return EXIT_FAILED
    finally:
        faulthandler.cancel_dump_traceback_later()  # shut down: no hang to report
    if final is AgentState.FAILED:
        log.error("mission failed: %s", companion.status.value)
        return EXIT_FAILED
    sim_s = companion.sim_elapsed_s
    cpu_s = time.process_time() - cpu_start_s
    steady = companion.steady_cpu_ms_per_sim_s
    log.info("companion %d ends: agent %s, status %s, %d sweeps mapped (%d off the flight level), "
             "%d decisions, %.1f s sim (%.1f s below cruise speed near walls), CPU %.1f s in all, "
             "%s ms per sim s while mapping, longest gap between speed checks %.1f s sim (%d over 1 s), "
             "longest link lag %.1f s sim (%d TIMESYNC answers), %s",
             config.agent_id, final.value, companion.status.value,
             companion.sweeps_used, companion.sweeps_skipped, companion.planner.decisions, sim_s,
             companion.executor.state.slowed_ms / 1000, cpu_s, "?" if steady is None else f"{steady:.1f}",
             companion.guard_gaps.longest_ms / 1000, companion.guard_gaps.over_1s,
             companion.link.lag.longest_ms / 1000, companion.link.lag.answered,
             companion.executor.uploads.summary())
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    try:
        scenario = load_scenario(args.scenario)
        scenario.agent(args.agent_id)
        zenoh_settings = zenoh_config.settings_from_args(args)
    except (ScenarioError, zenoh_config.ZenohConfigError) as error:
        print(f"skyscout companion: {error}", file=sys.stderr)
        return EXIT_USAGE
    if args.connect_timeout <= 0:
        print(f"skyscout companion: --connect-timeout must be positive, got {args.connect_timeout}",
              file=sys.stderr)
        return EXIT_USAGE
    # `kill -USR1 PID` writes every thread's stack to the log: what a hung companion is doing
    faulthandler.register(signal.SIGUSR1, file=sys.stderr, all_threads=True)
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)  # process-wide, as the handler above: set by main only
    config = CompanionConfig(
        agent_id=args.agent_id,
        mavlink_url=args.mavlink or default_mavlink_url(args.agent_id),
        zenoh=zenoh_settings,
        scenario=scenario,
        connect_timeout_s=args.connect_timeout,
    )
    return run(config)


if __name__ == "__main__":
    raise SystemExit(main())
