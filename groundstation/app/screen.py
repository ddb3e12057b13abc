"""The textual screen of ``skyscout gcs``: progress line, team table, map, event log, command line.

textual over plain rich: the ground station is interactive (a command line with completion,
keys to pan and zoom, a screen that resizes over SSH), and textual gives that plus a
headless pilot (``App.run_test``) the tests drive like a user, which a ``rich.live`` loop
cannot offer; rich still does all the drawing (``views`` and ``map_render`` return rich
renderables, so they are tested and benchmarked without the app).

Two timers: ``tick_hz`` polls the sources (the station's ``tick``), ``redraw_hz`` redraws the
views from the picture. Drawing is the expensive half, so it runs at a few hertz, as a
person reads; polling runs faster so ACK timeouts and link ages stay accurate.
"""

from __future__ import annotations

from typing import ClassVar

from rich.segment import Segment
from rich.text import Text
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal
from textual.strip import Strip
from textual.suggester import Suggester
from textual.widget import Widget
from textual.widgets import Input

from groundstation.app.map_render import MapFrame
from groundstation.app.picture import EventKind
from groundstation.app.station import Station
from groundstation.app.views import event_lines, progress_line, team_table
from groundstation.commands import CommandRegistry

PAN_FRACTION = 0.25  # of the visible map width/height per key press


class RegistrySuggester(Suggester):
    """Inline completion from the command registry (Tab or → accepts it)."""

    def __init__(self, registry: CommandRegistry, station: Station) -> None:
        super().__init__(use_cache=False, case_sensitive=True)
        self.registry = registry
        self.station = station

    async def get_suggestion(self, value: str) -> str | None:
        candidates = self.registry.complete(self.station, value)
        return candidates[0] if candidates else None


class CommandInput(Input):
    """The command line; Tab takes the registry's completion."""

    BINDINGS: ClassVar = [Binding("tab", "accept_suggestion", "complete", show=False)]

    def action_accept_suggestion(self) -> None:
        if self._suggestion:
            self.value = self._suggestion
            self.cursor_position = len(self.value)


class StripPane(Widget):
    """A view that shows prepared lines as strips, redrawn without a layout pass.

    ``Static.update`` asks textual for a full re-layout (its content could change size), which
    was the largest cost of a redraw; these panes have fixed sizes from the CSS, so a redraw
    only repaints them. Map lines become strips straight from their spans with their width
    given (every glyph the renderer uses is one cell wide), so textual never measures them.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._strips: list[Strip] = []

    def show_map(self, frame: MapFrame) -> None:
        strips = []
        for line in frame.lines:
            plain = line.plain
            segments = [Segment(plain[span.start : span.end], span.style) for span in line.spans]
            strips.append(Strip(segments, len(plain)))
        self._strips = strips
        self.refresh()

    def show_text(self, text: Text) -> None:
        console = self.app.console
        self._strips = [Strip(list(line.render(console, end=""))) for line in text.split("\n")]
        self.refresh()

    def plain(self) -> str:
        """What the pane shows now, as plain text (tests, screenshots)."""
        return "\n".join(strip.text for strip in self._strips)

    def render_line(self, y: int) -> Strip:
        return self._strips[y] if y < len(self._strips) else Strip.blank(self.size.width)


class GcsApp(App):
    """The live (or replayed) ground station; ``station`` does all the work, this only shows it."""

    TITLE = "skyscout gcs"
    CSS = """
    Screen { layout: vertical; }
    #progress { height: 1; }
    #team { height: 1; }
    #middle { height: 1fr; }
    #map { width: 3fr; }
    #events { width: 2fr; border-left: solid #3c3c3c; padding-left: 1; }
    #command { dock: bottom; height: 3; }
    """
    BINDINGS: ClassVar = [
        Binding("ctrl+up", "pan(0, -1)", "pan north", priority=True),
        Binding("ctrl+down", "pan(0, 1)", "pan south", priority=True),
        Binding("ctrl+left", "pan(-1, 0)", "pan west", priority=True),
        Binding("ctrl+right", "pan(1, 0)", "pan east", priority=True),
        Binding("pageup", "zoom(-1)", "zoom in", priority=True),
        Binding("pagedown", "zoom(1)", "zoom out", priority=True),
        Binding("ctrl+q", "quit", "quit", priority=True),
    ]

    def __init__(
        self,
        station: Station,
        registry: CommandRegistry,
        source: str,
        tick_hz: float = 10.0,
        redraw_hz: float = 4.0,
    ) -> None:
        super().__init__()
        self.station = station
        self.registry = registry
        self.source = source
        self.tick_hz = tick_hz
        self.redraw_hz = redraw_hz
        self.last_map = None
        self.redraws = 0

    def compose(self) -> ComposeResult:
        yield StripPane(id="progress")
        yield StripPane(id="team")
        with Horizontal(id="middle"):
            yield StripPane(id="map")
            yield StripPane(id="events")
        yield CommandInput(
            placeholder="command (help, vehicle N, rtl N|all, map save FILE, ...)  Tab completes",
            suggester=RegistrySuggester(self.registry, self.station),
            id="command",
        )

    def on_mount(self) -> None:
        self.set_interval(1.0 / self.tick_hz, self.tick)
        self.set_interval(1.0 / self.redraw_hz, self.redraw)
        self.query_one("#command", Input).focus()
        self.redraw()

    def tick(self) -> None:
        """Poll the sources, while the app runs (see :meth:`redraw`)."""
        if self.is_running:
            self.station.tick()

    def redraw(self) -> None:
        """Draw every view from the picture (the whole screen's content).

        Nothing once the app has begun to shut down: textual removes the screen's panes before it
        stops the app's timers, and a redraw that fired in between failed on the missing panes.
        """
        if not self.is_running:
            return
        station, now_s = self.station, self.station.clock()
        picture = station.picture
        width = max(self.size.width, 20)
        self.query_one("#progress", StripPane).show_text(
            progress_line(picture.progress(now_s), width, self.source)
        )
        rows = picture.rows(now_s)
        team = self.query_one("#team", StripPane)
        if team.styles.height is None or team.styles.height.value != len(rows) + 1:
            team.styles.height = len(rows) + 1
        team.show_text(team_table(rows, station.focus))
        map_pane = self.query_one("#map", StripPane)
        size = map_pane.content_size
        self.last_map = station.map_frame(max(size.width, 10), max(size.height, 4))
        map_pane.show_map(self.last_map)
        events = self.query_one("#events", StripPane)
        events.show_text(event_lines(picture.events, station.log_filter, max(events.content_size.height, 1)))
        self.redraws += 1

    def on_input_submitted(self, message: Input.Submitted) -> None:
        self.run_command(message.value)
        message.input.value = ""

    def run_command(self, line: str) -> bool:
        """Run a typed line; its result lines go into the event log. Returns whether it was accepted."""
        picture, now_s = self.station.picture, self.station.clock()
        if line.strip():
            picture.log(now_s, EventKind.COMMAND, f"> {line.strip()}")
        result = self.registry.dispatch(self.station, line)
        for text in result.lines:
            picture.log(now_s, EventKind.COMMAND if result.ok else EventKind.WARNING, text)
        self.redraw()
        return result.ok

    def action_pan(self, dx: int, dy: int) -> None:
        frame, spec = self.last_map, self.station.picture.spec
        if frame is None:
            return
        width_m = len(frame.lines[0].plain) * frame.zoom * spec.resolution_m
        height_m = 2 * len(frame.lines) * frame.zoom * spec.resolution_m
        x_m, y_m = self.station.centre_xy_m or (
            spec.origin_xy_m[0] + spec.cols * spec.resolution_m / 2,
            spec.origin_xy_m[1] + spec.rows * spec.resolution_m / 2,
        )
        self.station.set_centre((x_m + dx * PAN_FRACTION * width_m, y_m + dy * PAN_FRACTION * height_m))
        self.redraw()

    def action_zoom(self, direction: int) -> None:
        current = self.last_map.zoom if self.last_map else 1
        self.station.set_zoom(max(1, current * 2 if direction > 0 else current // 2))
        self.redraw()
