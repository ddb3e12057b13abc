"""``skyscout bench maps`` prints the figures the issue asks for, from a real (short) exploration."""

from __future__ import annotations

import json

import cv2

from maps.bench import main, write_figures

KEYS = {"sweep_update_ms", "tile_codec_ms", "astar_ms", "dijkstra_ms", "frontiers_ms", "decision_ms",
        "tile_traffic_ratio"}


def test_bench_prints_one_json_object_with_the_figures(capsys):
    assert main(["--repeats", "1", "--sweeps", "4", "--agents", "2"]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert figures.keys() >= KEYS
    assert all(figures[key] > 0 for key in KEYS)
    assert figures["tile_traffic_ratio"] < 1.0 and figures["decisions"] >= 2


def test_figures_are_written_as_pngs(tmp_path):
    paths = write_figures(tmp_path)
    assert len(paths) == 4
    assert all(cv2.imread(str(path)).shape == (320, 320, 3) for path in paths)


def test_spread_runs_the_team_at_each_cadence_and_reports_the_range(capsys):
    assert main(["--explore", "small", "--agents", "2", "--spread"]) == 0
    figures = json.loads(capsys.readouterr().out)
    runs = figures["runs"]
    assert [run["cadence_ms"] for run in runs] == [
        {"sweep_period_ms": 200},
        {"sweep_period_ms": 100},
        {"check_period_ms": 800, "replan_period_ms": 4000, "sweep_period_ms": 100},
    ]
    assert all(run["complete"] and run["coverage"] > 0.98 for run in runs)
    times = [run["mapping_time_s"] for run in runs]
    assert figures["mapping_time_s"]["min"] == min(times) and figures["mapping_time_s"]["max"] == max(times)
    assert min(times) <= figures["mapping_time_s"]["mean"] <= max(times)
