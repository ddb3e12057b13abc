"""The command registry: dispatch, refusals that say why, help and completion from one table."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.protocol import AgentState
from groundstation.app.picture import TeamPicture
from groundstation.app.station import Station
from groundstation.commands import CommandRefused, TeamAction, build_registry, parse_targets
from maps.export import load_ros_map
from maps.grid import GridSpec


def station_with(agents: int = 3, replay: bool = False) -> Station:
    picture = TeamPicture(GridSpec(20, 30, 2.0))
    for agent in range(agents):
        picture.apply_state(
            AgentState(
                agent, 1000, 0.0, 0.0, 20.0, 5.0 * agent, 4.0, (1.0, 0.0, 0.0), "AUTO_MISSION", "Explore",
                1.0, 0.9, 1.0,
            ),
            0.0,
        )
    return Station(picture, replay=replay)


def test_help_lists_every_command_from_the_table():
    registry = build_registry()
    result = registry.dispatch(station_with(), "help")
    assert result.ok and len(result.lines) == len(registry.commands)
    for name in ("vehicle", "pause", "resume", "rtl", "land", "hold", "map", "help"):
        assert any(line.startswith(name) for line in result.lines)
    assert "| `rtl [N ...\\|all]` |" in registry.markdown_table()


def test_refusals_say_why():
    registry, station = build_registry(), station_with()
    cases = {
        "rtl": "which UAV?",
        "rtl 7": "no UAV 7 (known: 1, 2, 3)",
        "vehicle x": "not a system id",
        "fly": "unknown command",
        "map save map.txt": "PGM+YAML or PNG",
        "map zoom 0": "cells per pixel",
        'rtl "1': "cannot parse",
    }
    for line, reason in cases.items():
        result = registry.dispatch(station, line)
        assert not result.ok and reason in " ".join(result.lines), (line, result)


def test_flight_commands_without_a_link_or_in_a_replay_are_refused():
    registry = build_registry()
    offline = registry.dispatch(station_with(), "rtl all")
    assert not offline.ok and "no Zenoh team link" in offline.lines[0]
    replay = registry.dispatch(station_with(replay=True), "land 2")
    assert not replay.ok and "replay" in replay.lines[0]


def test_vehicle_focus_becomes_the_default_target_and_log_filter():
    registry, station = build_registry(), station_with()
    assert registry.dispatch(station, "vehicle 2").ok
    assert (station.focus, station.log_filter) == (2, 2)
    assert parse_targets(station, []) == (2,)
    assert parse_targets(station, ["all"]) is None and parse_targets(station, ["3", "1", "3"]) == (3, 1)
    assert registry.dispatch(station, "vehicle none").ok and station.focus is None
    with pytest.raises(CommandRefused):
        parse_targets(station, [])


def test_map_save_writes_ros_map_and_png(tmp_path):
    registry, station = build_registry(), station_with()
    station.picture.cells[2:5, 3:9] = 1
    result = registry.dispatch(station, f"map save {tmp_path / 'out.yaml'}")
    assert result.ok, result
    assert (load_ros_map(tmp_path / "out.yaml").states[2:5, 3:9] == 1).all()
    assert registry.dispatch(station, f"map save {tmp_path / 'pic.png'}").ok
    assert (tmp_path / "pic.png").stat().st_size > 100
    denied = registry.dispatch(station, "map save /proc/forbidden/map.yaml")
    assert not denied.ok and "cannot write" in denied.lines[0]


def test_map_zoom_and_centre_set_the_view():
    registry, station = build_registry(), station_with()
    assert registry.dispatch(station, "map zoom 3").ok and station.zoom == 3
    assert registry.dispatch(station, "map zoom fit").ok and station.zoom is None
    assert registry.dispatch(station, "map centre 10 20").ok and station.centre_xy_m == (10.0, 20.0)


def test_completion_of_names_targets_and_subcommands():
    registry, station = build_registry(), station_with()
    assert registry.complete(station, "r") == ["resume ", "rtl "]
    assert registry.complete(station, "rtl ") == ["rtl all", "rtl 1", "rtl 2", "rtl 3"]
    assert registry.complete(station, "map s") == ["map save"]
    assert registry.complete(station, "map zoom f") == ["map zoom fit"]
    assert registry.complete(station, "nothing ") == []


def test_every_flight_action_has_a_command():
    registry = build_registry()
    assert {a.value for a in TeamAction} <= {c.name for c in registry.commands}


def test_the_documented_command_table_is_the_registry():
    doc = (Path(__file__).resolve().parents[2] / "docs" / "groundstation.md").read_text()
    assert build_registry().markdown_table() in doc, "regenerate the table in docs/groundstation.md"
