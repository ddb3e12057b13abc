"""`skyscout bench stack` on a real stack: a 2-agent `small` run, counted over a short window."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from groundstation.stack_bench import _per_sim_s, process_class

pytestmark = pytest.mark.sitl


def test_per_process_figures_are_per_sim_second_and_companions_are_averaged():
    values = {"companion-0": 2.0, "companion-1": 4.0, "sitl": 3.0, "launcher": 1.0}
    figures = _per_sim_s(values, sim_s=10.0, scale=1000.0)
    assert figures == {"companion": 300.0, "companions": 600.0, "sitl": 300.0, "launcher": 100.0,
                       "total": 1000.0}
    assert process_class("companion-12") == "companion" and process_class("router") == "router"


def test_the_bench_counts_a_running_stack_and_stops_it(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "groundstation", "bench", "stack", "--world", "small", "--agents", "2",
         "--after-sim-s", "20", "--window-s", "4", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=240,
    )
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout.splitlines()[-1])
    assert figures["agents"] == 2 and figures["sim_window_s"] > 0
    cpu = figures["cpu_ms_per_sim_s"]
    assert {"companion", "companions", "sitl", "router", "launcher", "total"} <= set(cpu)
    assert cpu["sitl"] > 0 and cpu["companions"] == pytest.approx(2 * cpu["companion"], abs=0.2)
    parts = sum(value for name, value in cpu.items() if name not in ("companion", "total"))
    assert cpu["total"] == pytest.approx(parts, abs=0.5)
    if figures["instructions_m_per_sim_s"] is not None:
        assert figures["instructions_m_per_sim_s"]["sitl"] > 0
    rows = json.loads((tmp_path / "processes.json").read_text())
    assert all(row["returncode"] is not None for row in rows)  # the run was stopped, everything with it
