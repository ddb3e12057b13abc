"""Whole missions through `launcher.run`: router, SITL, companions as real processes, real MAVLink and Zenoh.

1 and 3 agents map the bundled ``small`` world to completion (the 3-agent team faster in sim
time), and 2 agents map a world generated just now from a random seed, with nothing tuned to it.
The two ``small`` runs are made once for the module and shared by its assertions.
"""

from __future__ import annotations

import random

import numpy as np
import pytest

from groundstation.launcher import RunConfig, run
from groundstation.summary import read_summary
from maps.export import load_ros_map
from maps.grid import CellState
from maps.world import bundled_world, load_world
from maps.worldgen import generate_random_world

pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.timeout(420)]

SPEEDUP = 15.0
SMALL_TIME_LIMIT_S = 1500.0


@pytest.fixture(scope="module")
def small_runs(tmp_path_factory):
    """{agents: (summary, out folder)} for 1 and 3 agents on ``small``."""
    runs = {}
    for agents in (1, 3):
        out = tmp_path_factory.mktemp(f"small-{agents}")
        config = RunConfig(world=bundled_world("small"), agents=agents, speedup=SPEEDUP, seed=7, out=out,
                           time_limit_s=SMALL_TIME_LIMIT_S, gcs=False)
        runs[agents] = (run(config), out)
    return runs


@pytest.mark.parametrize("agents", [1, 3])
def test_small_is_mapped_completely_and_correctly_without_collisions(small_runs, agents):
    summary, _ = small_runs[agents]
    assert summary.complete, summary
    assert summary.coverage >= 0.99 and summary.accuracy >= 0.98, summary
    assert summary.collisions == 0
    assert summary.agents == agents and len(summary.distance_m) == agents
    assert all(distance > 100.0 for distance in summary.distance_m)
    assert 0.0 < summary.bound_s < summary.mapping_time_s
    assert summary.team_bytes > 0 and summary.realtime_factor > 2.0


def test_three_agents_map_small_faster_in_sim_time(small_runs):
    assert small_runs[3][0].mapping_time_s < small_runs[1][0].mapping_time_s


def test_the_run_files_say_what_the_summary_says(small_runs):
    summary, out = small_runs[3]
    assert read_summary(out / "summary.json").as_dict() == summary.as_dict()
    world = load_world(bundled_world("small"))
    ros = load_ros_map(out / "map.yaml")
    assert ros.spec == world.grid_spec
    truth = np.where(world.ground_truth_occupied, CellState.OCCUPIED, CellState.FREE)
    correct = ros.states[world.mappable] == truth[world.mappable]
    assert correct.mean() >= 0.97  # coverage × accuracy, read back from the map file
    assert (out / "map.png").stat().st_size > 10_000
    for log in sorted((out / "logs").glob("companion-*.log")):
        assert "missions climb at 6 m/s" in log.read_text(), f"{log.name}: the climb speed was not set"


def test_a_fresh_random_world_is_mapped_by_two_agents(tmp_path):
    seed = random.SystemRandom().randrange(1, 2**31)
    kind = random.SystemRandom().choice(["rooms", "hills"])
    world_dir = tmp_path / f"world-{kind}-{seed}"
    generate_random_world(seed, kind, size_px=80).write(world_dir)
    config = RunConfig(world=world_dir, agents=2, speedup=SPEEDUP, seed=seed % 1000, out=tmp_path / "out",
                       time_limit_s=SMALL_TIME_LIMIT_S, gcs=False)
    summary = run(config)
    context = f"world {kind} seed {seed}: {summary}"
    assert summary.complete, context
    assert summary.coverage >= 0.99 and summary.accuracy >= 0.98, context
    assert summary.collisions == 0, context
