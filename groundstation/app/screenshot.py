"""The documentation's screenshot: the real screen, headless, watching a synthetic team for a few seconds.

``python -m groundstation.app.screenshot DIR`` writes ``DIR/groundstation.svg`` (textual's own
SVG export, colours and all) and ``DIR/groundstation.txt`` (the same screen as plain text, for
docs/groundstation.md), from a private router, a synthetic 4-agent team and its autopilots'
telemetry — the same publishers the tests and the benchmark use — so the picture shows what
the program shows, not a mock-up.
"""

from __future__ import annotations

import asyncio
import socket
import sys
import time
from pathlib import Path

import zenoh

from companion import zenoh_config
from groundstation.app.picture import TeamPicture
from groundstation.app.screen import GcsApp
from groundstation.app.station import Station
from groundstation.app.team_feed import TeamFeed
from groundstation.bench import SyntheticAutopilots, SyntheticTeam
from groundstation.commands import build_registry
from groundstation.mavlink_monitor import MavlinkMonitor
from maps.grid import GridSpec

SPEC = GridSpec(160, 200, 5.0)
SIZE = (150, 44)


def screen_text(app: GcsApp) -> str:
    """Progress line, team table, map beside the event log, as plain text."""
    progress, team = app.query_one("#progress").plain(), app.query_one("#team").plain()
    pane = app.query_one("#map")
    frame = app.station.map_frame(pane.content_size.width, pane.content_size.height, monochrome=True)
    map_lines = frame.plain().splitlines()
    event_lines = app.query_one("#events").plain().splitlines()
    height = max(len(map_lines), len(event_lines))
    map_lines += [""] * (height - len(map_lines))
    event_lines += [""] * (height - len(event_lines))
    width = max((len(line) for line in map_lines), default=0)
    pairs = zip(map_lines, event_lines, strict=True)
    middle = [f"{left:<{width}} │ {right}".rstrip() for left, right in pairs]
    return "\n".join([progress, team, *middle, "> rtl 2"]) + "\n"


def main(argv: list[str] | None = None) -> int:
    out = Path((argv or sys.argv[1:] or ["docs/img"])[0])
    out.mkdir(parents=True, exist_ok=True)
    with socket.socket() as tcp, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp:
        tcp.bind(("127.0.0.1", 0))
        udp.bind(("127.0.0.1", 0))
        endpoint, port = f"tcp/127.0.0.1:{tcp.getsockname()[1]}", udp.getsockname()[1]

    async def drive() -> None:
        with zenoh.open(zenoh_config.router((endpoint,)).to_config()):
            team = SyntheticTeam(zenoh_config.client(endpoint), 4, SPEC, orbit_m=140.0).open()
            autopilots = SyntheticAutopilots(("127.0.0.1", port), 4)
            feed = TeamFeed("team", SPEC, zenoh_config.client(endpoint)).open()
            monitor = MavlinkMonitor(f"udpin:127.0.0.1:{port}").open()
            station = Station(TeamPicture(SPEC), feed, monitor)
            station.focus = 2
            app = GcsApp(station, build_registry(), f"zenoh {endpoint}", tick_hz=10.0, redraw_hz=4.0)
            try:
                async with app.run_test(size=SIZE) as pilot:
                    wall0 = time.monotonic()
                    while (elapsed := time.monotonic() - wall0) < 8.0:
                        team.step(int(elapsed * 8000))
                        autopilots.step(elapsed, int(elapsed * 8000))
                        await pilot.pause(0.05)
                    app.run_command("vehicle 2")
                    await pilot.pause(0.3)
                    app.redraw()
                    await pilot.pause(0.2)
                    (out / "groundstation.svg").write_text(app.export_screenshot(title="skyscout gcs"))
                    (out / "groundstation.txt").write_text(screen_text(app))
            finally:
                feed.close()
                monitor.close()
                autopilots.close()
                team.close()

    asyncio.run(drive())
    print(f"wrote {out / 'groundstation.svg'} and {out / 'groundstation.txt'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
