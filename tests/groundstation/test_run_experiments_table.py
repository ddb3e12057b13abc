"""The experiment table: speed-up against one agent, means over runs, traffic per agent per sim second."""

from __future__ import annotations

import json

import pytest

from groundstation import machine_probe
from groundstation.experiments import (
    ExperimentPlan,
    markdown_table,
    read_results,
    results_rows,
    write_results,
)
from groundstation.summary import Summary


def summary(agents: int, mapping_time_s: float, team_bytes: int = 0, coverage: float = 0.995) -> Summary:
    return Summary(world="valley", agents=agents, complete=True, mapping_time_s=mapping_time_s,
                   coverage=coverage, accuracy=0.99, collisions=0, distance_m=(1.0,) * agents,
                   team_bytes=team_bytes, bound_s=0.8 * mapping_time_s, wall_s=100.0, realtime_factor=10.0)


def test_speedup_is_mean_single_time_over_mean_team_time():
    rows = results_rows({1: [summary(1, 1000.0), summary(1, 1200.0)],
                         2: [summary(2, 500.0), summary(2, 600.0)],
                         4: [summary(4, 250.0, team_bytes=4 * 250 * 3000)]})
    by_agents = {row.agents: row for row in rows}
    assert by_agents[1].speedup == pytest.approx(1.0)
    assert by_agents[2].speedup == pytest.approx(1100.0 / 550.0)
    assert by_agents[4].speedup == pytest.approx(1100.0 / 250.0)
    assert by_agents[1].mapping_time_sd_s == pytest.approx(141.42, abs=0.01)
    assert by_agents[4].traffic_b_per_agent_s == pytest.approx(3000.0)
    assert by_agents[2].efficiency == pytest.approx(0.8)


def test_without_a_single_agent_row_there_is_no_speedup():
    rows = results_rows({2: [summary(2, 500.0)], 6: []})
    assert [row.agents for row in rows] == [2] and rows[0].speedup is None


def test_markdown_table_shows_the_thesis_beside_ours():
    table = markdown_table(results_rows({1: [summary(1, 1000.0)], 2: [summary(2, 400.0)]}))
    lines = table.splitlines()
    assert len(lines) == 4
    assert "| 2 | 1 (1) | 400 | 0.9950 |" in lines[3]
    assert "2.50" in lines[3] and "≥ 1.9 / 1.91" in lines[3]


def test_results_written_in_parts_make_one_table(tmp_path):
    for name, results in (("teams", {2: [summary(2, 500.0)]}), ("single", {1: [summary(1, 1000.0)]})):
        write_results(ExperimentPlan("valley", tuple(results), out=tmp_path / name), results, [])
    rows = results_rows(read_results([tmp_path / "teams", tmp_path / "single"]))
    assert [(row.agents, row.speedup) for row in rows] == [(1, 1.0), (2, 2.0)]


def test_the_machine_probe_is_kept_beside_the_runs(tmp_path):
    figures = machine_probe.probe(repeats=1)
    assert figures["python_ms"] > 0 and figures["dijkstra_ms"] > 0 and figures["load_avg_1min"] >= 0
    results = {2: [summary(2, 500.0)]}
    write_results(ExperimentPlan("valley", (2,), out=tmp_path), results, [], {"before": figures})
    assert json.loads((tmp_path / "results.json").read_text())["machine"] == {"before": figures}
    assert f"Machine before the runs (`skyscout bench machine`): {json.dumps(figures)}" in (
        tmp_path / "results.md").read_text()
