import sys
import time

import pytest

from groundstation.processes import ChildDied, ProcessGroup

SLEEPER = [sys.executable, "-c", "import time; print('up', flush=True); time.sleep(60)"]
# A child that ignores SIGINT and SIGTERM must still be ended (SIGKILL).
STUBBORN = [sys.executable, "-c",
            "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
            "signal.signal(signal.SIGTERM, signal.SIG_IGN); print('up', flush=True); time.sleep(60)"]


def wait_for_output(path, text, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text():
            return
        time.sleep(0.05)
    raise AssertionError(f"{text!r} never appeared in {path}")


def test_stop_ends_every_child_even_a_stubborn_one(tmp_path):
    with ProcessGroup(tmp_path) as group:
        polite = group.start("polite", SLEEPER)
        stubborn = group.start("stubborn", STUBBORN)
        wait_for_output(stubborn.log_path, "up")
        codes = group.stop(grace_s=0.5)
    assert polite.process.poll() is not None and stubborn.process.poll() is not None
    assert codes["stubborn"] == -9


def test_a_child_that_dies_is_reported_with_its_log(tmp_path):
    with ProcessGroup(tmp_path) as group:
        group.start("sitl", SLEEPER)
        group.start("companion-0", [sys.executable, "-c", "print('bad scenario'); raise SystemExit(3)"])
        deadline = time.monotonic() + 10
        with pytest.raises(ChildDied) as died:
            while time.monotonic() < deadline:
                group.poll()
                time.sleep(0.05)
    assert died.value.name == "companion-0" and died.value.returncode == 3
    assert "bad scenario" in str(died.value)
    assert not group.running("sitl")


def test_an_expected_clean_exit_is_not_a_death(tmp_path):
    with ProcessGroup(tmp_path) as group:
        done = group.start("companion-0", [sys.executable, "-c", "pass"], expected_exit=True)
        done.process.wait(10)
        group.poll()
