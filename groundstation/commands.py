"""The ground station's commands as a registry: name, handler, usage, help and completion (MAVProxy style).

Every command is one :class:`Command` row; ``help`` and docs/groundstation.md are generated
from the table (:func:`help_lines`, :func:`markdown_table`) and the command line's completion
asks it (:meth:`CommandRegistry.complete`), so a command cannot exist without its help. A
handler ``cmd_<verb>(station, args)`` parses its arguments at the edge (system ids, metres,
file names), calls the station and returns the lines to show; a refusal is a
:class:`CommandRefused` whose message says why, and the registry turns it into a failed
:class:`CommandResult` — nothing a user types can raise through the UI. MAVProxy's modules
registering into a global ``mpstate`` were the model for the table and rejected for the
state: the station a command acts on is passed in.

Targets: ``N`` is a MAVLink system id (the number the map and table show; the companion's
agent id is ``N - 1``). Without a target a command goes to the focused vehicle (``vehicle N``);
``all`` is the whole team. There is no silent default to the whole team: an ``rtl`` typed
with nothing focused is refused.
"""

from __future__ import annotations

import shlex
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Protocol


class CommandRefused(Exception):
    """A command that cannot be carried out; the message says why, in words for the user."""


class TeamAction(StrEnum):
    """What a flight command asks of a UAV; the FIPA ``request`` content and the MAVLink override."""

    PAUSE = "pause"
    RESUME = "resume"
    RTL = "rtl"
    LAND = "land"
    HOLD = "hold"


class Station(Protocol):
    """What commands act on (``groundstation.app.station.Station`` is the real one)."""

    focus: int | None
    log_filter: int | None

    def known_sysids(self) -> list[int]: ...

    def request(self, action: TeamAction, sysids: tuple[int, ...] | None) -> str: ...

    def override(self, action: TeamAction, sysids: tuple[int, ...]) -> list[str]: ...

    def save_map(self, path: Path) -> list[Path]: ...

    def set_zoom(self, zoom: int | None) -> None: ...

    def set_centre(self, centre_xy_m: tuple[float, float] | None) -> None: ...


@dataclass(frozen=True)
class CommandResult:
    """What a command line did: ``ok`` False when refused, and the lines to show either way."""

    ok: bool
    lines: tuple[str, ...]


Handler = Callable[[Station, list[str]], list[str]]
Completer = Callable[[Station, list[str]], list[str]]


@dataclass(frozen=True)
class Command:
    """One row of the registry: ``name`` (first word), ``usage``, one line of ``help``, handler, completer."""

    name: str
    usage: str
    help: str
    handler: Handler
    complete: Completer | None = None


class CommandRegistry:
    """The table of commands; dispatches a typed line and completes a partial one."""

    def __init__(self, commands: Sequence[Command] = ()) -> None:
        self._commands: dict[str, Command] = {}
        for command in commands:
            self.register(command)

    def register(self, command: Command) -> None:
        if command.name in self._commands:
            raise ValueError(f"command {command.name!r} registered twice")
        self._commands[command.name] = command

    @property
    def commands(self) -> list[Command]:
        return list(self._commands.values())

    def dispatch(self, station: Station, line: str) -> CommandResult:
        """Run one typed line; refusals and bad syntax come back as ``ok=False`` with the reason."""
        try:
            words = shlex.split(line)
        except ValueError as error:
            return CommandResult(False, (f"cannot parse {line!r}: {error}",))
        if not words:
            return CommandResult(True, ())
        command = self._commands.get(words[0].lower())
        if command is None:
            return CommandResult(False, (f"unknown command {words[0]!r}; try 'help'",))
        try:
            return CommandResult(True, tuple(command.handler(station, words[1:])))
        except CommandRefused as refusal:
            return CommandResult(False, (f"{command.name}: {refusal}", f"usage: {command.usage}"))

    def complete(self, station: Station, line: str) -> list[str]:
        """Whole-line completions of ``line`` (command names, then each command's arguments)."""
        words = line.split(" ")
        if len(words) == 1:
            return [f"{name} " for name in self._commands if name.startswith(words[0].lower())]
        command = self._commands.get(words[0].lower())
        if command is None or command.complete is None:
            return []
        head, partial = " ".join(words[:-1]), words[-1]
        candidates = command.complete(station, words[1:-1])
        return [f"{head} {word}" for word in candidates if word.startswith(partial)]

    def help_lines(self, name: str | None = None) -> list[str]:
        if name is not None:
            command = self._commands.get(name)
            if command is None:
                raise CommandRefused(f"no command {name!r}")
            return [f"{command.usage}  —  {command.help}"]
        width = max(len(c.usage) for c in self._commands.values())
        return [f"{c.usage:<{width}}  {c.help}" for c in self._commands.values()]

    def markdown_table(self) -> str:
        rows = ["| command | what it does |", "|---|---|"]

        def cell(text: str) -> str:  # a bar inside a table cell must be escaped, also inside code
            return text.replace("|", "\\|")

        rows += [f"| `{cell(c.usage)}` | {cell(c.help)} |" for c in self._commands.values()]
        return "\n".join(rows)


# ------------------------------------------------------------------------------------ argument parsing


def parse_targets(station: Station, args: Sequence[str]) -> tuple[int, ...] | None:
    """``[N ...|all]`` -> the system ids, None for the whole team; no args: the focused vehicle."""
    known = station.known_sysids()
    if not args:
        if station.focus is None:
            raise CommandRefused("which UAV? give N (or several), 'all', or focus one with 'vehicle N'")
        return (station.focus,)
    if [a.lower() for a in args] == ["all"]:
        if not known:
            raise CommandRefused("no UAV has been seen yet")
        return None
    sysids = []
    for arg in args:
        sysid = _sysid(arg)
        if sysid not in known:
            raise CommandRefused(f"no UAV {sysid} (known: {', '.join(map(str, known)) or 'none yet'})")
        sysids.append(sysid)
    return tuple(dict.fromkeys(sysids))


def _sysid(text: str) -> int:
    if not text.isdigit() or not 1 <= int(text) <= 255:
        raise CommandRefused(f"{text!r} is not a system id 1..255")
    return int(text)


def _complete_one_or(word: str) -> Completer:
    def complete(station: Station, done: list[str]) -> list[str]:
        return [] if done else [word, *map(str, station.known_sysids())]

    return complete


def _complete_targets(station: Station, done: list[str]) -> list[str]:
    return ["all", *map(str, station.known_sysids())] if not done else list(map(str, station.known_sysids()))


# ------------------------------------------------------------------------------------------- handlers


def _flight_command(action: TeamAction) -> Handler:
    def handler(station: Station, args: list[str]) -> list[str]:
        targets = parse_targets(station, args)
        lines = [station.request(action, targets)]
        lines += station.override(action, tuple(station.known_sysids()) if targets is None else targets)
        return lines

    handler.__name__ = f"cmd_{action.value}"
    return handler


def cmd_vehicle(station: Station, args: list[str]) -> list[str]:
    if len(args) != 1:
        raise CommandRefused("give one system id, or 'none' to clear the focus")
    if args[0].lower() == "none":
        station.focus = None
        station.log_filter = None
        return ["focus cleared; the log shows every UAV"]
    targets = parse_targets(station, args)
    if targets is None:
        raise CommandRefused("focus one UAV, not the whole team")
    (sysid,) = targets
    station.focus = sysid
    station.log_filter = sysid
    return [f"focus on UAV {sysid}; commands without a target go to it, the log shows only it"]


def cmd_log(station: Station, args: list[str]) -> list[str]:
    if len(args) != 1:
        raise CommandRefused("give a system id or 'all'")
    if args[0].lower() == "all":
        station.log_filter = None
        return ["the log shows every UAV"]
    station.log_filter = _sysid(args[0])
    return [f"the log shows UAV {station.log_filter} and team-wide events"]


MAP_FORMATS = (".pgm", ".yaml", ".png")


def cmd_map(station: Station, args: list[str]) -> list[str]:
    if not args:
        raise CommandRefused("give a subcommand: save, zoom, centre")
    verb, rest = args[0].lower(), args[1:]
    if verb == "save":
        if len(rest) != 1:
            raise CommandRefused("give one file name ending in .pgm, .yaml or .png")
        path = Path(rest[0]).expanduser()
        if path.suffix.lower() not in MAP_FORMATS:
            suffix = path.suffix or "no suffix"
            raise CommandRefused(f"{path.name}: the map is saved as PGM+YAML or PNG, not {suffix!r}")
        try:
            written = station.save_map(path)
        except OSError as error:
            raise CommandRefused(f"cannot write {path}: {error}") from None
        return [f"map saved: {', '.join(str(p) for p in written)}"]
    if verb == "zoom":
        if len(rest) != 1 or not (rest[0] == "fit" or (rest[0].isdigit() and int(rest[0]) >= 1)):
            raise CommandRefused("give cells per pixel (1, 2, ...) or 'fit'")
        station.set_zoom(None if rest[0] == "fit" else int(rest[0]))
        return [f"map zoom {rest[0]}"]
    if verb == "centre":
        if rest == ["reset"]:
            station.set_centre(None)
            return ["map centred on the whole area"]
        try:
            x_m, y_m = (float(v) for v in rest)
        except ValueError:
            raise CommandRefused("give X Y in metres (world frame: x east, y south) or 'reset'") from None
        station.set_centre((x_m, y_m))
        return [f"map centred on ({x_m:.0f}, {y_m:.0f}) m"]
    raise CommandRefused(f"unknown subcommand {verb!r}: save, zoom, centre")


def _complete_map(station: Station, done: list[str]) -> list[str]:
    if not done:
        return ["save", "zoom", "centre"]
    if done == ["zoom"]:
        return ["fit", "1", "2", "4", "8"]
    if done == ["save"]:
        return ["map.png", "map.yaml", "map.pgm"]
    return ["reset"] if done == ["centre"] else []


def build_registry() -> CommandRegistry:
    """The ground station's commands; ``help`` is one of them and reads the same table."""
    registry = CommandRegistry()

    def cmd_help(station: Station, args: list[str]) -> list[str]:
        if len(args) > 1:
            raise CommandRefused("give at most one command name")
        return registry.help_lines(args[0] if args else None)

    flight_help = {  # what the autopilots are commanded; the companions are sent the same request
        TeamAction.PAUSE: "pause: autopilots hold position (AUTO_LOITER)",
        TeamAction.RESUME: "resume: autopilots fly their mission on (AUTO_MISSION)",
        TeamAction.RTL: "return to launch: autopilots commanded (NAV_RETURN_TO_LAUNCH)",
        TeamAction.LAND: "land where it is: autopilots commanded (NAV_LAND)",
        TeamAction.HOLD: "hold position: autopilots switched to AUTO_LOITER",
    }
    registry.register(
        Command(
            "vehicle",
            "vehicle N|none",
            "focus UAV N: default target, log filter, track",
            cmd_vehicle,
            _complete_one_or("none"),
        )
    )
    for action in TeamAction:
        registry.register(
            Command(
                action.value,
                f"{action.value} [N ...|all]",
                f"{flight_help[action]}; companions sent a FIPA request on msg/<id> or msg/all",
                _flight_command(action),
                _complete_targets,
            )
        )
    registry.register(
        Command(
            "map",
            "map save FILE | map zoom Z|fit | map centre X Y|reset",
            "save the merged map (.pgm/.yaml: ROS map_server, .png: picture); pan and zoom",
            cmd_map,
            _complete_map,
        )
    )
    registry.register(
        Command(
            "log",
            "log N|all",
            "show only UAV N's events (and team-wide ones), or all",
            cmd_log,
            _complete_one_or("all"),
        )
    )
    registry.register(
        Command(
            "help",
            "help [COMMAND]",
            "list the commands, or explain one",
            cmd_help,
            lambda s, done: [] if done else [c.name for c in registry.commands],
        )
    )
    return registry
