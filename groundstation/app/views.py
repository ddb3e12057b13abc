"""The team table, mission progress and event log as pure functions of the picture -> rich renderables.

Kept apart from the textual screen so they can be rendered anywhere rich renders: in the
live app, in ``--once`` output, in the benchmark and in the documentation's text screenshot.
Formatting (units, dashes for unknowns, colours for stale links and warnings) lives here and
nowhere else.
"""

from __future__ import annotations

from collections.abc import Iterable

from rich.text import Text

from groundstation.app.map_render import UAV_COLOURS
from groundstation.app.picture import LINK_LOST_AFTER_S, Event, EventKind, Progress, TeamRow

DASH = "—"
EVENT_STYLES = {
    EventKind.WARNING: "bold #ff6b4a",
    EventKind.CONTEXT: "#8fd3ff",
    EventKind.ALLOCATION: "#b7f28a",
    EventKind.RELEASE: "#7fa36a",
    EventKind.FIPA: "#d6a8ff",
    EventKind.STATUSTEXT: "#e0e0e0",
    EventKind.COMMAND: "bold #ffe27a",
    EventKind.MEMBERSHIP: "#9aa0a6",
}
TEAM_COLUMNS = (
    "UAV",
    "type",
    "mode",
    "arm",
    "alt m",
    "gs m/s",
    "batt",
    "dmg",
    "GPS",
    "mav s",
    "zen s",
    "context",
    "sub-context",
    "status",
    "goal (x, y) r",
    "dist m",
)


def _number(value: float | None, digits: int = 1) -> str:
    return DASH if value is None else f"{value:.{digits}f}"


def _percent(value: float | None) -> str:
    return DASH if value is None else f"{value:.0%}"


def _age(value: float | None) -> Text:
    if value is None:
        return Text(DASH)
    return Text(f"{value:.1f}", style="bold #ff6b4a" if value > LINK_LOST_AFTER_S else "")


def team_table(rows: Iterable[TeamRow], focus: int | None = None) -> Text:
    """One line per UAV under a header, columns padded to their widest cell; each UAV's label in the
    colour its glyph has on the map, the focused one marked ``▶``.

    Plain ``Text`` rather than a ``rich.table.Table``: textual measures an auto-height table by
    rendering it over and over, which cost most of a redraw; these lines cost a few spans.
    """
    cells: list[list[Text]] = [[Text(name, style="bold #c8c8c8") for name in TEAM_COLUMNS]]
    for index, row in enumerate(rows):
        goal = (
            DASH
            if row.goal is None
            else f"({row.goal.goal_xy_m[0]:.0f}, {row.goal.goal_xy_m[1]:.0f}) {row.goal.radius_m:.0f}"
        )
        label = f"{'▶' if row.sysid == focus else ' '}{row.sysid}/{row.agent_id}"
        cells.append(
            [
                Text(label, style=f"bold {UAV_COLOURS[index % len(UAV_COLOURS)]}"),
                *(
                    Text(value)
                    for value in (
                        row.vehicle_type,
                        row.mode,
                        DASH if row.armed is None else ("yes" if row.armed else "no"),
                        _number(row.alt_m),
                        _number(row.ground_speed_m_s),
                        _percent(row.battery_frac),
                        _percent(row.damage_frac),
                        row.gps,
                    )
                ),
                _age(row.mavlink_age_s),
                _age(row.zenoh_age_s),
                *(
                    Text(value)
                    for value in (
                        row.context or DASH,
                        row.sub_context or DASH,
                        row.status or DASH,
                        goal,
                        f"{row.distance_m:.0f}",
                    )
                ),
            ]
        )
    widths = [max(len(line[i].plain) for line in cells) for i in range(len(TEAM_COLUMNS))]
    text = Text(no_wrap=True, overflow="ellipsis")
    for number, line in enumerate(cells):
        if number:
            text.append("\n")
        for i, cell in enumerate(line):
            pad = " " * (widths[i] - len(cell.plain))
            text.append_text(Text(pad) + cell if i in _RIGHT_ALIGNED else cell + Text(pad))
            text.append("  ")
    return text


# Numbers are right-aligned: the columns whose header ends in a unit (not "arm", which ends in "m").
_RIGHT_ALIGNED = frozenset(i for i, name in enumerate(TEAM_COLUMNS) if name.endswith((" m", " m/s", " s")))


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return DASH
    minutes, secs = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}"


def progress_line(progress: Progress, width: int, source: str) -> Text:
    """``coverage ███░░ 42%  sim 0:03:10  ETA 0:04:00  team 12.3 kB/s (map 11.0) drops 0  <source>``."""
    rates = progress.traffic_bytes_s
    total_kb_s = sum(rates.values()) / 1000.0
    tail = (
        f" {progress.coverage_frac:5.1%}  sim {_duration(progress.sim_time_s)}  "
        f"ETA {_duration(progress.eta_s)}  team {total_kb_s:.1f} kB/s "
        f"(map {rates.get('map', 0.0) / 1000.0:.1f}, state {rates.get('state', 0.0) / 1000.0:.1f}) "
        f"drops {progress.dropped}  {source}"
    )
    bar_width = max(10, min(40, width - len(tail) - 10))
    filled = round(progress.coverage_frac * bar_width)
    line = Text("coverage ", style="bold")
    line.append("█" * filled, style="#a8c8a0")
    line.append("░" * (bar_width - filled), style="#3c3c3c")
    line.append(tail)
    if progress.dropped:
        line.highlight_words([f"drops {progress.dropped}"], style="bold #ff6b4a")
    return line


def event_lines(events: Iterable[Event], sysid_filter: int | None, height: int) -> Text:
    """The newest ``height`` events, oldest first; with a filter, that UAV's and team-wide ones only."""
    chosen = [e for e in events if sysid_filter is None or e.sysid in (None, sysid_filter)][-max(height, 0) :]
    text = Text(no_wrap=True, overflow="ellipsis")
    for i, event in enumerate(chosen):
        if i:
            text.append("\n")
        text.append(f"{event.sim_time_ms / 1000.0:7.1f} ", style="#9aa0a6")
        text.append(event.text, style=EVENT_STYLES[event.kind])
    return text
