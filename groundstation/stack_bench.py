"""`skyscout bench stack`: the whole stack's work per sim second, per process class; one JSON object.

A run's real-time factor is the host's as much as the code's. On 2026-12-21 the shared 2-core
machine showed 50 % steal time, and the same tree ran the 6-agent valley stack at 2.1× and at
6.5× within the hour. CPU time per sim second moves with the host too (a vCPU whose sibling is
busy runs slower). The user-space instructions retired per sim second move much less: they
leave out the kernel's scheduling, which grows with contention (with kernel instructions
counted, one tree read 474 M per sim second in a window at 4.3× and 550 M at 3.1×). So a change to
the stack's CPU is judged on that count, side by side with the tree before it, and the
real-time factor is read against the host of the day.

Method: start ``skyscout run [SCENARIO] [--world W] --agents N --speedup S --seed K --no-gcs`` as a user
would, and follow its progress lines. Once one reads ``--after-sim-s`` or later (past the
launch, when every vehicle maps), take the window. It opens at that progress line and closes
at the first line ``--window-s`` wall seconds later, so the two lines' sim times bound it.
Over the window, for every process the run started (its ``processes.json``) and for the
launcher itself, count:

- the CPU time (``/proc/<pid>/stat``, all threads);
- with ``perf`` on the machine, the user-space instructions (``perf stat -e instructions:u -p
  PID``: the threads alive when it attaches).

Then stop the run with SIGINT, as Ctrl-C would. The figures are per sim second of the window:
``companion`` is the mean of the companions, ``companions`` their sum, ``total`` everything.
``steal_share`` is the host's steal time over the window (``/proc/stat``), a share of all CPU
time. ``instructions_m_per_sim_s`` is null where perf cannot count (no perf, or a kernel that
refuses).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

DEFAULT_SCENARIO = str(Path(__file__).resolve().parent.parent / "companion" / "scenarios" / "valley.yaml")
PROGRESS_SIM_S = re.compile(r"^sim\s+([\d.]+) s")
STOP_WAIT_S = 60.0
CLOCK_TICKS_S = os.sysconf("SC_CLK_TCK")


class StackBenchError(RuntimeError):
    """The run ended, or never reached the window; the message says which."""


def process_class(name: str) -> str:
    """``companion-3`` -> ``companion``; the launcher's own children keep their names."""
    return re.sub(r"-\d+$", "", name)


def cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of a process (all its threads), None once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS_S


def host_times() -> tuple[int, int]:
    """(steal, all) CPU ticks of the machine since boot (``/proc/stat``'s cpu line)."""
    values = [int(v) for v in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    return values[7], sum(values[:8])


class _Progress:
    """The run's progress lines, read on a thread: the latest line's sim time, and a wait for the next."""

    def __init__(self, stream) -> None:
        self._lines: list[str] = []
        self._changed = threading.Condition()
        self._sim_s: float | None = None
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:
        for line in stream:
            with self._changed:
                self._lines.append(line)
                match = PROGRESS_SIM_S.match(line)
                if match:
                    self._sim_s = float(match.group(1))
                self._changed.notify_all()
        with self._changed:
            self._lines.append("")  # end of output
            self._changed.notify_all()

    def next_sim_s(self, timeout_s: float) -> float:
        """The sim time of the next progress line; raises when the run ends or stays silent."""
        with self._changed:
            seen = len(self._lines)
            deadline = time.monotonic() + timeout_s
            while True:
                new = self._lines[seen:]
                if "" in new:
                    tail = "".join(self._lines[-5:])
                    raise StackBenchError(f"the run ended before the window closed:\n{tail}")
                if any(PROGRESS_SIM_S.match(line) for line in new):
                    return self._sim_s
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise StackBenchError(f"no progress line within {timeout_s:g} s wall")
                self._changed.wait(remaining)


def _start_counters(pids: dict[str, int], folder: Path) -> dict[str, subprocess.Popen] | None:
    """One ``perf stat`` per process, counting until SIGINT; None without perf."""
    if shutil.which("perf") is None:
        return None
    return {name: subprocess.Popen(["perf", "stat", "-x,", "-e", "instructions:u", "-p", str(pid),
                                    "-o", str(folder / f"{name}.perf")],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for name, pid in pids.items()}


def _read_counters(counters: dict[str, subprocess.Popen], folder: Path) -> dict[str, int] | None:
    """Stop the counters and read their instruction counts; None when any could not count."""
    for counter in counters.values():
        counter.send_signal(signal.SIGINT)
    counts = {}
    for name, counter in counters.items():
        counter.wait(timeout=STOP_WAIT_S)
        text = (folder / f"{name}.perf").read_text() if (folder / f"{name}.perf").exists() else ""
        numbers = [line.split(",")[0] for line in text.splitlines() if ",instructions" in line]
        if not numbers or not numbers[0].isdigit():
            return None
        counts[name] = int(numbers[0])
    return counts


def _per_sim_s(values: dict[str, float], sim_s: float, scale: float) -> dict[str, float]:
    by_class: dict[str, list[float]] = defaultdict(list)
    for name, value in values.items():
        by_class[process_class(name)].append(value)
    figures = {cls: round(sum(v) * scale / sim_s, 1) for cls, v in by_class.items()}
    companions = by_class.get("companion", [])
    if companions:
        figures["companions"] = figures["companion"]
        figures["companion"] = round(sum(companions) * scale / sim_s / len(companions), 1)
    figures["total"] = round(sum(values.values()) * scale / sim_s, 1)
    return figures


def measure(run_args: list[str], agents: int, speedup: float, seed: int, after_sim_s: float,
            window_s: float, out: Path) -> dict:
    """Run the stack (``run_args``: what names the mission, as ``skyscout run`` takes it), count the
    window, stop the run; the figures of the module docstring."""
    argv = [sys.executable, "-m", "groundstation", "run", *run_args, "--agents", str(agents),
            "--speedup", f"{speedup:g}", "--seed", str(seed), "--no-gcs", "--out", str(out)]
    run = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
    try:
        progress = _Progress(run.stdout)
        sim0_s = progress.next_sim_s(120.0)
        while sim0_s < after_sim_s:
            sim0_s = progress.next_sim_s(120.0)
        pids = {row["name"]: row["pid"] for row in json.loads((out / "processes.json").read_text())
                if row.get("returncode") is None}
        pids["launcher"] = run.pid
        wall0_s, steal0, all0 = time.monotonic(), *host_times()
        cpu0 = {name: cpu_s(pid) for name, pid in pids.items()}
        counters = _start_counters(pids, out)
        time.sleep(window_s)
        sim1_s = progress.next_sim_s(120.0)
        cpu1 = {name: cpu_s(pid) for name, pid in pids.items()}
        wall1_s, steal1, all1 = time.monotonic(), *host_times()
        instructions = _read_counters(counters, out) if counters is not None else None
    finally:
        if run.poll() is None:
            run.send_signal(signal.SIGINT)
        try:
            run.wait(timeout=STOP_WAIT_S)
        except subprocess.TimeoutExpired:
            run.kill()
            run.wait()
    sim_s = sim1_s - sim0_s
    if sim_s <= 0:
        raise StackBenchError(f"the window held no sim time ({sim0_s} -> {sim1_s} s)")
    lost = sorted(name for name in pids if cpu0[name] is None or cpu1[name] is None)
    if lost:
        raise StackBenchError(f"processes ended inside the window: {', '.join(lost)}")
    return {
        "mission": " ".join(run_args),
        "agents": agents,
        "speedup": speedup,
        "sim_window_s": round(sim_s, 1),
        "realtime_factor": round(sim_s / (wall1_s - wall0_s), 2),
        "steal_share": round((steal1 - steal0) / max(all1 - all0, 1), 3),
        "cpu_ms_per_sim_s": _per_sim_s({n: cpu1[n] - cpu0[n] for n in pids}, sim_s, 1000.0),
        "instructions_m_per_sim_s": None if instructions is None else _per_sim_s(instructions, sim_s, 1e-6),
    }


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="skyscout bench stack", description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default=None,
                        help="scenario file (default: the bundled valley one, unless --world names a world)")
    parser.add_argument("--world", default=None, help="a world to map, as skyscout run takes it")
    parser.add_argument("--agents", type=int, default=6, help="team size (default 6)")
    parser.add_argument("--speedup", type=float, default=10.0, help="SITL speed-up (default 10)")
    parser.add_argument("--seed", type=int, default=1, help="run seed (default 1)")
    parser.add_argument("--after-sim-s", type=float, default=80.0,
                        help="open the window at the first progress line this late in sim time (default 80)")
    parser.add_argument("--window-s", type=float, default=30.0, help="window length [s wall] (default 30)")
    parser.add_argument("--out", type=Path, default=None,
                        help="keep the run's folder here (default: a temporary one)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.agents < 1 or args.window_s <= 0 or args.speedup <= 0:
        print("skyscout bench stack: --agents, --window-s and --speedup must be positive", file=sys.stderr)
        return 2
    folder = args.out or Path(tempfile.mkdtemp(prefix="skyscout-stack-"))
    try:
        run_args = [args.scenario] if args.scenario else []
        run_args += ["--world", args.world] if args.world else []
        figures = measure(run_args or [DEFAULT_SCENARIO], args.agents, args.speedup, args.seed,
                          args.after_sim_s, args.window_s, folder)
    except StackBenchError as error:
        print(f"skyscout bench stack: {error}", file=sys.stderr)
        return 1
    finally:
        if args.out is None:
            shutil.rmtree(folder, ignore_errors=True)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
