"""`skyscout bench sitl` prints one JSON object with the figures of issue 2."""

from __future__ import annotations

import json

import pytest

from sitl import bench

pytestmark = pytest.mark.sitl

KEYS = ("rtf_1", "rtf_6", "rtf_1_cpu", "rtf_6_cpu", "sweep_ms", "controller_step_ms", "hover_alt_err_m",
        "leg_crosstrack_m")  # fmt: skip


def test_bench_prints_every_figure_with_vehicles_really_flying(capsys):
    assert bench.main(["--measure-s", "2"]) == 0
    figures = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert all(isinstance(figures[key], float) and figures[key] >= 0 for key in KEYS)
    assert figures["rtf_vehicles_in_mission"] is True
    # no speed floors: the machine is shared by many suites (factors of 7 were seen at load 20);
    # the targets (100 / 25) are measured by hand, see docs/sitl.md
    assert figures["rtf_1"] > 0 and figures["rtf_6"] > 0
    assert figures["rtf_1_cpu"] >= figures["rtf_1"] * 0.9  # CPU time cannot exceed wall time (one thread)
