"""The team-size experiment: `skyscout run --json` for 1/2/4/6 agents × K runs, and its results table.

Each run is the real command in its own process, so a figure in docs/results.md is what a user
gets from ``skyscout run`` (the rejected alternative, calling ``launcher.run`` in-process, would
share one interpreter's state between runs and measure something no user runs). Runs go one after
another: on a small machine two missions side by side would slow each other's SITL and skew the
real-time factor. Every summary is kept (``results.json``) beside the table (``results.md``).

Speed-up is the mean mapping time of 1 agent over the mean of N agents (thesis chapter 5,
which reached 1.91 / 3.01 / 3.17 for 2 / 4 / 6); team traffic is ``team_bytes`` per agent per
sim second of mapping.

``python -m groundstation.experiments --scenario companion/scenarios/valley.yaml --agents 1 2 4 6 --runs 3``
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from groundstation import machine_probe
from groundstation.summary import Summary, SummaryError, summary_from_dict

THESIS_SPEEDUP = {2: 1.91, 4: 3.01, 6: 3.17}
TARGET_SPEEDUP = {2: 1.9, 4: 3.6, 6: 5.0}


class ExperimentError(RuntimeError):
    """A run produced no summary (it failed before scoring); the message has its stderr tail."""


@dataclass(frozen=True)
class ExperimentPlan:
    world: str
    agent_counts: tuple[int, ...] = (1, 2, 4, 6)
    runs: int = 3
    seed: int = 1
    speedup: float = 10.0
    out: Path = Path("runs/experiments")
    time_limit_s: float | None = None
    scenario: Path | None = None  # the scenario file (its planner options); None: derived from the world
    speedup_of: tuple[tuple[int, float], ...] = ()  # (agents, speed-up) where it differs from ``speedup``

    def speedup_for(self, agents: int) -> float:
        return dict(self.speedup_of).get(agents, self.speedup)


@dataclass(frozen=True)
class Row:
    """One team size: means (and spread) over its runs."""

    agents: int
    runs: int
    complete: int
    mapping_time_s: float
    mapping_time_sd_s: float
    coverage: float
    accuracy: float
    collisions: int
    speedup: float | None
    efficiency: float
    realtime_factor: float
    traffic_b_per_agent_s: float


def run_once(plan: ExperimentPlan, agents: int, index: int, python: str = sys.executable) -> Summary:
    """One `skyscout run --json`; its summary from the last stdout line."""
    out = plan.out / f"{agents}-agents" / f"run-{index}"
    scenario = [str(plan.scenario)] if plan.scenario is not None else []
    argv = [python, "-m", "groundstation", "run", *scenario, "--world", plan.world, "--agents", str(agents),
            "--seed", str(plan.seed), "--speedup", f"{plan.speedup_for(agents):g}", "--out", str(out),
            "--json", "--no-gcs"]
    if plan.time_limit_s is not None:
        argv += ["--time-limit", f"{plan.time_limit_s:g}"]
    result = subprocess.run(argv, capture_output=True, text=True, check=False)
    if out.is_dir():
        (out / "stderr.log").write_text(result.stderr)
    lines = result.stdout.strip().splitlines()
    try:
        return summary_from_dict(json.loads(lines[-1]), f"{out} (exit {result.returncode})")
    except (IndexError, json.JSONDecodeError, SummaryError) as error:
        tail = "\n".join(result.stderr.splitlines()[-15:])
        raise ExperimentError(f"{agents} agents, run {index}: exit {result.returncode}, no summary "
                              f"({error}):\n{tail}") from None


def results_rows(results: dict[int, list[Summary]]) -> list[Row]:
    """The table's rows in team-size order; speed-up against the 1-agent row when there is one."""
    means = {n: statistics.fmean(s.mapping_time_s for s in runs) for n, runs in results.items() if runs}
    single = means.get(1)
    rows = []
    for agents, runs in sorted(results.items()):
        if not runs:
            continue
        times = [s.mapping_time_s for s in runs]
        traffic = [s.team_bytes / (agents * s.mapping_time_s) for s in runs if s.mapping_time_s > 0]
        rows.append(Row(
            agents=agents,
            runs=len(runs),
            complete=sum(s.complete for s in runs),
            mapping_time_s=means[agents],
            mapping_time_sd_s=statistics.stdev(times) if len(times) > 1 else 0.0,
            coverage=statistics.fmean(s.coverage for s in runs),
            accuracy=statistics.fmean(s.accuracy for s in runs),
            collisions=sum(s.collisions for s in runs),
            speedup=single / means[agents] if single and means[agents] > 0 else None,
            efficiency=statistics.fmean(s.efficiency for s in runs),
            realtime_factor=statistics.fmean(s.realtime_factor for s in runs),
            traffic_b_per_agent_s=statistics.fmean(traffic) if traffic else 0.0,
        ))
    return rows


def markdown_table(rows: Sequence[Row]) -> str:
    """The results as a Markdown table, with the thesis' speed-up and our targets beside ours."""
    header = ("| agents | runs (complete) | mapping time [s sim] | coverage | accuracy | collisions "
              "| speed-up | target / thesis | efficiency E_N | real-time factor | traffic [B/s per agent] |")
    lines = [header, "|" + "---|" * 11]
    for row in rows:
        speedup = "—" if row.speedup is None or row.agents == 1 else f"{row.speedup:.2f}"
        reference = (f"≥ {TARGET_SPEEDUP[row.agents]:.1f} / {THESIS_SPEEDUP[row.agents]:.2f}"
                     if row.agents in THESIS_SPEEDUP else "—")
        spread = f" ± {row.mapping_time_sd_s:.0f}" if row.runs > 1 else ""
        lines.append(
            f"| {row.agents} | {row.runs} ({row.complete}) | {row.mapping_time_s:.0f}{spread} | "
            f"{row.coverage:.4f} | {row.accuracy:.4f} | {row.collisions} | {speedup} | {reference} | "
            f"{row.efficiency:.2f} | {row.realtime_factor:.1f} | {row.traffic_b_per_agent_s:,.0f} |"
        )
    return "\n".join(lines) + "\n"


def run_experiment(plan: ExperimentPlan, report: Callable[[str], None] = print) -> list[Row]:
    """Every run of ``plan``, one after another; writes results.json and results.md as it goes."""
    plan.out.mkdir(parents=True, exist_ok=True)
    results: dict[int, list[Summary]] = {n: [] for n in plan.agent_counts}
    failures: list[str] = []
    machine = {"before": machine_probe.probe()}
    report(f"machine before the runs: {json.dumps(machine['before'])}")
    for agents in plan.agent_counts:
        for index in range(plan.runs):
            try:
                summary = run_once(plan, agents, index)
            except ExperimentError as error:
                failures.append(str(error))
                report(str(error))
                continue
            results[agents].append(summary)
            report(f"{agents} agents, run {index}: {summary.to_json()}")
            write_results(plan, results, failures, machine)
    machine["after"] = machine_probe.probe()
    report(f"machine after the runs: {json.dumps(machine['after'])}")
    write_results(plan, results, failures, machine)
    return results_rows(results)


def write_results(plan: ExperimentPlan, results: dict[int, list[Summary]], failures: list[str],
                  machine: dict | None = None) -> None:
    """``results.json`` (every summary and failure, the machine probe) and ``results.md`` (the table)."""
    plan.out.mkdir(parents=True, exist_ok=True)
    machine = machine or {}
    data = {"world": plan.world, "seed": plan.seed,
            "speedup": {n: plan.speedup_for(n) for n in plan.agent_counts},
            "runs": {str(n): [s.as_dict() for s in runs] for n, runs in results.items()},
            "failures": failures,
            "machine": machine}
    (plan.out / "results.json").write_text(json.dumps(data, indent=2) + "\n")
    table = markdown_table(results_rows(results))
    for when, figures in machine.items():
        table += f"\nMachine {when} the runs (`skyscout bench machine`): {json.dumps(figures)}\n"
    (plan.out / "results.md").write_text(table)


def _agents_speedup(text: str) -> tuple[int, float]:
    agents, sep, speedup = text.partition("=")
    try:
        if not sep:
            raise ValueError(text)
        return int(agents), float(speedup)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected AGENTS=SPEEDUP such as 1=25, got {text!r}") from None


def read_results(folders: Sequence[Path]) -> dict[int, list[Summary]]:
    """Every summary in the ``results.json`` of ``folders`` (experiments run in parts), by team size."""
    results: dict[int, list[Summary]] = {}
    for folder in folders:
        path = Path(folder) / "results.json"
        data = json.loads(path.read_text())
        for agents, runs in data["runs"].items():
            results.setdefault(int(agents), []).extend(summary_from_dict(run, str(path)) for run in runs)
    return results


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m groundstation.experiments",
                                     description="team-size experiment with skyscout run --json")
    parser.add_argument("--world", default="valley", help="world folder or bundled world name")
    parser.add_argument("--scenario", type=Path, help="scenario YAML (default: one derived from the world)")
    parser.add_argument("--agents", type=int, nargs="+", default=[1, 2, 4, 6], help="team sizes")
    parser.add_argument("--runs", type=int, default=3, help="runs per team size")
    parser.add_argument("--seed", type=int, default=1, help="SITL seed (fixed for every run)")
    parser.add_argument("--speedup", type=float, default=10.0, help="sim seconds per wall second")
    parser.add_argument("--speedup-of", type=_agents_speedup, nargs="*", default=[], metavar="N=S",
                        help="another speed-up for a team size, e.g. 1=25 (a lone agent needs the longest)")
    parser.add_argument("--time-limit", type=float, help="sim-time limit per run [s]")
    parser.add_argument("--out", type=Path, default=Path("runs/experiments"), help="output folder")
    parser.add_argument("--table", type=Path, nargs="+", metavar="DIR",
                        help="run nothing: print the table of the results.json in these folders")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.table:
        print(markdown_table(results_rows(read_results(args.table))), end="")
        return 0
    plan = ExperimentPlan(args.world, tuple(args.agents), args.runs, args.seed, args.speedup, args.out,
                          args.time_limit, scenario=args.scenario, speedup_of=tuple(args.speedup_of))
    rows = run_experiment(plan, report=lambda line: print(line, flush=True))
    print(markdown_table(rows), end="")
    return 0 if rows else 1


if __name__ == "__main__":
    raise SystemExit(main())
