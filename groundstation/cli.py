"""The `skyscout` command line: one table of subcommands, each its own entry module.

Every subcommand lives in the package that owns it and exposes ``build_parser()`` and
``main(argv=None) -> int`` (STYLE.md, habit 7). This module only dispatches: it imports
the chosen module lazily, so ``skyscout sitl`` never pays for textual or zenoh, and a
package that is not built yet cannot break the others. The rejected alternative, one
argparse tree with every subparser declared here, would make this file import the whole
stack at start-up and would spread each program's options over two files.
"""

from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass

from groundstation.allocator import keep_large_blocks


@dataclass(frozen=True)
class Subcommand:
    """A `skyscout NAME` program: where its entry function lives and one line of help."""

    module: str
    summary: str
    entry: str = "main"


COMMANDS: dict[str, Subcommand] = {
    "sitl": Subcommand("sitl.cli", "run the world process: N JSBSim vehicles behind PX4-style autopilots"),
    "companion": Subcommand("companion.cli", "run one UAV's CxBR mapping agent against its autopilot"),
    "router": Subcommand("companion.router", "host a Zenoh router for the team"),
    "gcs": Subcommand("groundstation.gcs", "the text ground station: watch and command the team"),
    "run": Subcommand("groundstation.launcher", "run a whole mapping mission and score it"),
    "bench": Subcommand("groundstation.cli", "benchmarks, printed as JSON (bench --help)", "bench_main"),
}

BENCHMARKS: dict[str, Subcommand] = {
    "sitl": Subcommand("sitl.bench", "real-time factors, sensor sweep, controller step, tracking"),
    "maps": Subcommand("maps.bench", "grid update, tile codec, A*, Dijkstra, frontiers, decision"),
    "cxbr": Subcommand("companion.cxbr.bench", "one agent tick with 10 contexts and 50 facts"),
    "team": Subcommand("companion.team_bench", "Zenoh round trip and tile throughput"),
    "gcs": Subcommand("groundstation.bench", "ground station redraw time and CPU share"),
    "machine": Subcommand("groundstation.machine_probe",
                          "this machine's speed now (read run figures against it)"),
    "stack": Subcommand("groundstation.stack_bench",
                        "a running stack's CPU and instructions per sim second, per process"),
}


def _usage(title: str, table: dict[str, Subcommand]) -> str:
    width = max(len(name) for name in table)
    return "\n".join([title, ""] + [f"  {name:<{width}}  {cmd.summary}" for name, cmd in table.items()])


def _dispatch(prog: str, table: dict[str, Subcommand], argv: list[str]) -> int:
    title = f"usage: {prog} NAME [options]"
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage(title, table), file=sys.stdout if argv else sys.stderr)
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in table:
        print(f"{prog}: unknown command {name!r}\n\n{_usage(title, table)}", file=sys.stderr)
        return 2
    command = table[name]
    entry = getattr(importlib.import_module(command.module), command.entry)
    return int(entry(rest) or 0)


def bench_main(argv: list[str] | None = None) -> int:
    """Run `skyscout bench NAME ...`: each benchmark prints one JSON object."""
    return _dispatch("skyscout bench", BENCHMARKS, list(argv or []))


def main(argv: list[str] | None = None) -> int:
    """Run `skyscout ARGS`; returns the process exit code."""
    keep_large_blocks()  # every skyscout process: companions and benchmarks build grids per decision
    return _dispatch("skyscout", COMMANDS, list(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    raise SystemExit(main())
