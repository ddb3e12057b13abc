"""`skyscout companion` fails fast and clearly: a bad scenario, an unknown agent, a silent vehicle."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from companion.cli import EXIT_LINK, EXIT_USAGE, build_parser, default_mavlink_url

GOOD = {
    "area": {"origin": {"lat": 28.6024, "lon": -81.2001, "alt_m": 30},
             "bounds_m": {"x_min": 0, "y_min": 0, "x_max": 600, "y_max": 600}},
    "cell_size_m": 5, "flight_altitude_m": 120, "agents": 2,
}


def companion(*args: str, timeout_s: float = 30.0) -> tuple[int, str, float]:
    started = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "companion.cli", *args], capture_output=True, text=True,
                          timeout=timeout_s)
    return done.returncode, done.stderr, time.monotonic() - started


def write(path: Path, data: dict) -> str:
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_a_scenario_with_a_bad_value_fails_with_exit_2_naming_file_and_key(tmp_path):
    bad = write(tmp_path / "bad.yaml", {**GOOD, "cell_size_m": -5})
    code, stderr, elapsed_s = companion("--id", "0", "--scenario", bad)
    assert code == EXIT_USAGE
    assert "bad.yaml" in stderr and "cell_size_m" in stderr and "must be positive" in stderr
    assert elapsed_s < 10


def test_a_scenario_typo_and_an_agent_it_does_not_list_fail_with_exit_2(tmp_path):
    typo = write(tmp_path / "typo.yaml", {**GOOD, "sensor_rnage_m": 60})
    code, stderr, _ = companion("--id", "0", "--scenario", typo)
    assert code == EXIT_USAGE and "sensor_rnage_m" in stderr and "unknown key" in stderr
    good = write(tmp_path / "good.yaml", GOOD)
    code, stderr, _ = companion("--id", "5", "--scenario", good)
    assert code == EXIT_USAGE and "no agent with id 5" in stderr


def test_a_vehicle_that_never_answers_fails_within_the_connect_timeout(tmp_path, udp_port, tcp_port):
    good = write(tmp_path / "good.yaml", GOOD)
    url = f"udpin://127.0.0.1:{udp_port}"
    code, stderr, elapsed_s = companion("--id", "1", "--mavlink", url, "--zenoh", f"tcp/127.0.0.1:{tcp_port}",
                                        "--scenario", good, "--connect-timeout", "1.5")
    assert code == EXIT_LINK
    assert f"no autopilot answered on {url} within 1.5 s" in stderr
    assert elapsed_s < 8  # the timeout plus the interpreter's start-up


def test_flags_follow_the_design_defaults():
    args = build_parser().parse_args(["--id", "3", "--scenario", "s.yaml"])
    assert args.agent_id == 3 and args.mavlink is None and args.zenoh is None
    assert default_mavlink_url(3) == "udpin://0.0.0.0:14543"


@pytest.mark.parametrize(("hang_s", "reported"), [(1.0, True), (0.0, False)])
def test_a_companion_that_hangs_after_its_mission_writes_its_stacks_to_its_log(hang_s, reported):
    """``report_a_hung_shutdown``: past its timeout every thread's stack goes to stderr, the log."""
    script = ("import time; from companion.runtime import report_a_hung_shutdown; "
              f"report_a_hung_shutdown(0.2); time.sleep({hang_s})")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0
    assert ("Thread" in done.stderr and "<string>" in done.stderr) is reported, done.stderr
