"""MAVProxy 1.8 against `skyscout sitl`: it reads every parameter and round-trips a mission file.

MAVProxy is driven as FACTS.md describes: commands piped into ``mavproxy.py --no-state`` with
pauses (``--cmd`` would run them before the heartbeat). It tries MAVFTP for parameters first;
the SITL NAKs at once, so the fall-back to PARAM_REQUEST_LIST happens within seconds.
"""

from __future__ import annotations

import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(90)]

MAVPROXY = Path(sys.executable).with_name("mavproxy.py")
MISSION = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t28.5972344\t-81.1970073\t60.0\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10.0\t1
2\t0\t3\t16\t0\t2\t0\t0\t28.5975\t-81.1970\t15.0\t1
3\t0\t3\t16\t0\t2\t0\t0\t28.5977\t-81.1968\t15.0\t1
4\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1
"""


class Console:
    """MAVProxy's stdin/stdout: send a line, wait for a line containing some text (wall time)."""

    def __init__(self, process: subprocess.Popen) -> None:
        self.process = process
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.process.stdout:
            self.lines.put(line.rstrip())

    def send(self, command: str) -> None:
        self.process.stdin.write(command + "\n")
        self.process.stdin.flush()

    def expect(self, text: str, timeout_s: float) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                continue
            self.seen.append(line)
            if text in line:
                return line
        raise AssertionError(f"MAVProxy never printed {text!r}; last lines: {self.seen[-15:]}")


def rows(path: Path) -> list[list[float]]:
    return [
        [float(v) for v in line.split("\t")] for line in path.read_text().splitlines()[1:] if line.strip()
    ]


@pytest.mark.skipif(
    not MAVPROXY.exists() and shutil.which("mavproxy.py") is None, reason="MAVProxy not installed"
)
def test_mavproxy_reads_params_and_round_trips_a_mission(port_block, tmp_path):
    gcs_port, companion_port = port_block(1), port_block(1)
    env = {**os.environ, "MAVLINK20": "1", "PYTHONUNBUFFERED": "1"}
    sitl = subprocess.Popen(
        [sys.executable, "-m", "sitl.cli", "--world", "small", "--speedup", "10", "--log-level", "WARNING",
         "--companion-port-base", str(companion_port), "--gcs-port", str(gcs_port)],
        env=env,
    )  # fmt: skip
    executable = str(MAVPROXY if MAVPROXY.exists() else shutil.which("mavproxy.py"))
    mavproxy = subprocess.Popen(
        [executable, f"--master=udpin:127.0.0.1:{gcs_port}", "--no-state"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, cwd=tmp_path, env=env,
    )  # fmt: skip
    console = Console(mavproxy)
    try:
        console.expect("Detected vehicle 1:1", 20)
        received = None
        while received is None:  # "Received 25 parameters", maybe after the prompt or another line
            received = re.search(r"Received (\d+) parameters", console.expect("Received", 20))
        count = int(received.group(1))
        assert count >= 20
        console.send("param show MPC_XY_CRUISE")
        assert console.expect("MPC_XY_CRUISE", 5).split()[-1] == "5.0"
        console.send("param set MPC_XY_CRUISE 6.5")
        time.sleep(0.5)
        console.send("param show MPC_XY_CRUISE")
        assert console.expect("MPC_XY_CRUISE", 5).split()[-1] == "6.5"

        (tmp_path / "mission.txt").write_text(MISSION)
        console.send("wp load mission.txt")
        console.expect("Sent all 5 waypoints", 10)
        console.send("wp list")
        console.expect("Requesting 5 waypoints", 5)
        time.sleep(1.0)
        console.send("wp save out.txt")
        console.expect("Saved 5 waypoints", 10)
    finally:
        mavproxy.kill()  # MAVProxy ignores SIGTERM while its console thread waits
        mavproxy.wait(timeout=10)
        sitl.send_signal(signal.SIGINT)  # Ctrl-C: a clean stop too
        assert sitl.wait(timeout=10) == 0
    saved, sent = rows(tmp_path / "out.txt"), rows(tmp_path / "mission.txt")
    assert len(saved) == len(sent) == 5
    for got, want in zip(saved, sent, strict=True):
        assert got == pytest.approx(want, abs=1e-6)
