"""The planner's whole-grid arrays reuse freed memory once ``keep_large_blocks`` has run."""

from __future__ import annotations

import subprocess
import sys

import pytest

from groundstation.allocator import keep_large_blocks

# A short headless team run on valley (500 x 500 cells): real decisions, each building and
# freeing its grid-sized arrays, as a companion's decision worker does.
FAULTS_OF_A_RUN = """
import resource, sys
from groundstation.allocator import keep_large_blocks
from maps.exploration import ExploreConfig, explore
from maps.sensor_model import SensorModel
from maps.team_mapping import Strategy, explore_params
from maps.world import bundled_world, load_world
if sys.argv[1] == "keep":
    assert keep_large_blocks()
world = load_world(bundled_world("valley"))
params = explore_params(Strategy.COVERAGE, SensorModel().max_range_m, 2)
explore(world, params, ExploreConfig(agents=2, max_time_s=20)).figures()  # warm-up: numba, heap
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
explore(world, params, ExploreConfig(agents=2, max_time_s=150)).figures()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def page_faults(mode: str) -> int:
    out = subprocess.run([sys.executable, "-c", FAULTS_OF_A_RUN, mode], capture_output=True, text=True,
                         check=True, timeout=120)
    return int(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_a_team_run_reuses_freed_grid_arrays_instead_of_faulting_them_in_again():
    assert keep_large_blocks()
    kept, default = page_faults("keep"), page_faults("default")
    assert kept < default / 4, f"{kept} page faults with the thresholds raised, {default} without"
