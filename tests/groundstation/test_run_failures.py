"""`skyscout run` as a user runs it, when things go wrong: a companion dies, the user presses Ctrl-C.

The launcher is a real child process here, with its real router, SITL and companions; the test
reads ``OUT/processes.json`` (names and pids of what the launcher started) to hit a companion
and to check afterwards that nothing the launcher started is left running.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.sitl


def launch(out, *extra) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "groundstation", "run", "--world", "small", "--agents", "2", "--no-gcs",
         "--out", str(out), *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


def started(out) -> dict[str, int]:
    try:
        return {row["name"]: row["pid"] for row in json.loads((out / "processes.json").read_text())}
    except (OSError, json.JSONDecodeError):
        return {}


def wait_for_children(launcher: subprocess.Popen, out, names: set[str], timeout_s: float = 60.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        pids = started(out)
        if names <= set(pids):
            return pids
        assert launcher.poll() is None, f"launcher ended early: {launcher.communicate()}"
        time.sleep(0.1)
    raise AssertionError(f"{names} never all started: {started(out)}")


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as stat:  # a zombie is dead, only not yet reaped by its parent
        return stat.read().split(") ")[-1][0] != "Z"


def test_a_companion_that_dies_stops_the_run_with_its_log(tmp_path):
    launcher = launch(tmp_path / "out")
    pids = wait_for_children(launcher, tmp_path / "out", {"router", "sitl", "companion-0", "companion-1"})
    time.sleep(2.0)  # the companions are connecting or flying
    os.kill(pids["companion-1"], signal.SIGKILL)
    _, stderr = launcher.communicate(timeout=60)
    assert launcher.returncode == 1
    assert "companion-1 exited with code -9" in stderr
    for name, pid in started(tmp_path / "out").items():
        assert not alive(pid), f"{name} ({pid}) still running"


def test_ctrl_c_stops_every_child(tmp_path):
    launcher = launch(tmp_path / "out")
    wait_for_children(launcher, tmp_path / "out", {"router", "sitl", "companion-0", "companion-1"})
    time.sleep(2.0)
    launcher.send_signal(signal.SIGINT)
    _, stderr = launcher.communicate(timeout=60)
    assert launcher.returncode == 130, stderr
    assert "every process stopped" in stderr
    pids = started(tmp_path / "out")
    assert len(pids) == 4
    for name, pid in pids.items():
        assert not alive(pid), f"{name} ({pid}) still running"
