"""The running ground station without its screen: sources, model, recorder and what commands act on.

``Station`` wires the team feed (Zenoh), the MAVLink monitor and the recorder to one
``TeamPicture`` and implements ``commands.Station``. :meth:`tick` is the whole periodic job —
poll both sources, watch link ages, keep the recorder's map snapshots — so the textual app
calls it from a timer, ``--once`` calls it in a loop, and tests call it directly. Every source
is optional: a replay has neither a command channel nor autopilots to command, and commands
then say so instead of pretending.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from groundstation.app.map_render import GoalMark, MapView, TrackMark, UavMark, render_map
from groundstation.app.picture import TeamPicture, grid_of_cells, sysid_of_agent
from groundstation.commands import CommandRefused, TeamAction
from groundstation.mavlink_monitor import MavlinkMonitor
from groundstation.recorder import Recorder
from maps import export


class Station:
    """See the module docstring; ``clock`` is the wall clock link ages are measured on."""

    def __init__(
        self,
        picture: TeamPicture,
        feed=None,
        monitor: MavlinkMonitor | None = None,
        recorder: Recorder | None = None,
        replay: bool = False,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.picture = picture
        self.feed = feed
        self.monitor = monitor
        self.recorder = recorder
        self.replay = replay
        self.clock = clock
        self.focus: int | None = None
        self.log_filter: int | None = None
        self.zoom: int | None = None
        self.centre_xy_m: tuple[float, float] | None = None

    def tick(self, feed_timeout_s: float = 0.0) -> int:
        """Poll both sources (the feed waits up to ``feed_timeout_s``); returns the messages handled."""
        now_s = self.clock()
        handled = 0
        if self.feed is not None:
            handled += self.feed.poll(self.picture, now_s, feed_timeout_s)
        if self.monitor is not None:
            handled += self.monitor.poll(self.picture)
        self.picture.check_links(now_s)
        if self.recorder is not None:
            self.recorder.snapshot(self.picture.cells, self.picture.sim_time_ms, now_s)
        return handled

    # ---------------------------------------------------------------------------- commands.Station

    def known_sysids(self) -> list[int]:
        return self.picture.sysids()

    def request(self, action: TeamAction, sysids: tuple[int, ...] | None) -> str:
        if self.replay:
            raise CommandRefused("this is a replay: there is no team to command")
        if self.feed is None:
            raise CommandRefused("no Zenoh team link: the companions cannot be asked")
        return self.feed.request(action, sysids, self.picture.sim_time_ms)

    def override(self, action: TeamAction, sysids: tuple[int, ...]) -> list[str]:
        if self.replay:
            raise CommandRefused("this is a replay: there are no autopilots to command")
        if self.monitor is None:
            return ["no MAVLink link: no safety override sent to the autopilots"]
        return self.monitor.override(action, sysids, self.picture)

    def save_map(self, path: Path) -> list[Path]:
        """``.png``: a picture labelled by system id, as on screen; else ROS map_server YAML + PGM."""
        grid = grid_of_cells(self.picture.cells, self.picture.spec)
        if path.suffix.lower() == ".png":
            rows = self.picture.rows(self.clock())
            vehicles = [export.VehicleMark(r.sysid, r.xy_m, r.heading_deg or 0.0) for r in rows if r.xy_m]
            allocations = [
                export.AllocationMark(sysid_of_agent(g.agent_id), g.goal_xy_m, g.radius_m)
                for g in self.picture.goals.values()
            ]
            tracks = [
                export.Track(sysid_of_agent(agent), np.asarray(list(points)))
                for agent, points in self.picture.tracks.items()
                if len(points) >= 2
            ]
            tracks += [
                export.Track(r.sysid, np.asarray([r.xy_m, *r.path_xy_m]), planned=True)
                for r in rows
                if r.path_xy_m and r.xy_m
            ]
            path.parent.mkdir(parents=True, exist_ok=True)
            export.write_png(
                path, export.render_map(grid, tracks=tracks, vehicles=vehicles, allocations=allocations)
            )
            return [path]
        path.parent.mkdir(parents=True, exist_ok=True)
        pgm = export.write_ros_map(grid, path.with_suffix(".yaml"))
        return [path.with_suffix(".yaml"), pgm]

    def set_zoom(self, zoom: int | None) -> None:
        self.zoom = zoom

    def set_centre(self, centre_xy_m: tuple[float, float] | None) -> None:
        self.centre_xy_m = centre_xy_m

    # ------------------------------------------------------------------------------------- views

    def map_frame(self, width_chars: int, height_chars: int, monochrome: bool = False):
        """The map as the map view shows it now (pure rendering of the picture)."""
        picture = self.picture
        rows = picture.rows(self.clock())
        order = {row.sysid: i for i, row in enumerate(rows)}
        uavs = [UavMark(str(r.sysid), r.xy_m, r.heading_deg, order[r.sysid]) for r in rows if r.xy_m]
        goals = [
            GoalMark(g.goal_xy_m, g.radius_m, order.get(sysid_of_agent(g.agent_id), 0))
            for g in picture.goals.values()
        ]
        tracks = [
            TrackMark(tuple(points), order.get(sysid_of_agent(agent), 0))
            for agent, points in picture.tracks.items()
            if sysid_of_agent(agent) == self.focus
        ]
        tracks += [
            TrackMark(((r.xy_m, *r.path_xy_m)), order[r.sysid], planned=True)
            for r in rows
            if r.path_xy_m and r.xy_m
        ]
        view = MapView(width_chars, height_chars, self.centre_xy_m, self.zoom, monochrome)
        return render_map(picture.cells, picture.spec, view, uavs, goals, tracks)
