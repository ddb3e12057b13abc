"""`skyscout bench machine`: how fast this machine is now, in the two kinds of work the stack spends.

A run's real-time factor says as much about the machine as about the code: on the shared 2-core
machine the same headless decision benchmark (same code, same 2,200 decisions) took 22.0 ms per
decision on 2026-12-13 and 26.2 ms on 2026-12-14, and the 6-agent stack ran the first 600 s of
valley at 10× one day and 7.8× the next. So an experiment records this probe before and after its
runs (``groundstation.experiments``), and figures from different days are read against it.

- ``python_ms``: CPU time of a fixed pure-Python workload (float maths, a dict, a small dataclass
  and a JSON round trip per item), the interpreter work most of a companion's and the SITL's
  time goes to;
- ``dijkstra_ms``: CPU time of one numba Dijkstra over a fixed 400 × 400 grid (``maps.search``),
  the decisions' kernel;
- each the median of ``repeats`` calls, in process time, with the 1-minute load average beside
  them. The median, not the best: a vCPU whose host sibling is busy runs slower without any
  steal time showing (0.1 % steal during a 6-agent run), and the best of five shows the
  machine's good moments only (it read 18.9 and 19.4 ms for ``python_ms`` an hour apart, while
  the same code ran the 6-agent stack at 7.3× and at 8.9× within 20 minutes).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from dataclasses import dataclass

import numpy as np

from maps.bench import median_ms
from maps.grid import GridSpec
from maps.search import cost_to_all

PYTHON_ITEMS = 20_000
GRID = GridSpec(400, 400, 5.0)
REPEATS = 5


@dataclass(frozen=True)
class _Item:
    x_m: float
    y_m: float


def python_workload(items: int = PYTHON_ITEMS) -> float:
    """The fixed interpreter workload; returns a checksum so that nothing is optimized away."""
    seen: dict[int, _Item] = {}
    total = 0.0
    for i in range(items):
        item = _Item(math.cos(i) * 100.0, math.sin(i) * 100.0)
        seen[i % 97] = item  # a dict store per item, as the companion's state tables take
        total += math.hypot(item.x_m, item.y_m)
        if i % 20 == 0:
            total += len(json.loads(json.dumps({"id": i, "x": item.x_m, "y": item.y_m})))
    return total


def probe_grid() -> np.ndarray:
    """A fixed cost map: ones with 10 % forbidden cells (seed 7)."""
    rng = np.random.default_rng(7)
    return np.where(rng.random(GRID.shape) < 0.1, np.inf, 1.0)


def probe(repeats: int = REPEATS) -> dict:
    """This machine's speed now (see the module docstring)."""
    cost = probe_grid()
    start_rc = (GRID.rows // 2, GRID.cols // 2)
    cost[start_rc] = 1.0

    def dijkstra() -> None:
        cost_to_all(cost, GRID, start_rc)

    # median_ms's untimed first call also compiles (or loads) the Dijkstra kernel
    return {
        "python_ms": round(median_ms(python_workload, repeats, time.process_time), 2),
        "dijkstra_ms": round(median_ms(dijkstra, repeats, time.process_time), 2),
        "load_avg_1min": round(os.getloadavg()[0], 2),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="skyscout bench machine", description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=REPEATS, help="timed calls of each (median kept)")
    args = parser.parse_args(argv)
    print(json.dumps(probe(args.repeats)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
