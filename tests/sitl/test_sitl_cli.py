"""`skyscout sitl` options: parsed into SI values, bad ones refused with a message, not a traceback."""

from __future__ import annotations

import math

import pytest

from sitl import cli


def test_options_become_a_config():
    args = cli.build_parser().parse_args(
        [
            "--world",
            "small",
            "--vehicles",
            "3",
            "--speedup",
            "max",
            "--range-m",
            "40",
            "--param",
            "RTL_RETURN_ALT=30",
        ]
    )
    assert args.world.name == "small" and args.vehicles == 3 and math.isinf(args.speedup)
    assert cli._sensor_params(args) == [("SIM_RANGE_M", 40.0)]
    assert args.param == [("RTL_RETURN_ALT", 30.0)]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--world", "small", "--param", "NO_SUCH=1"], "no parameter 'NO_SUCH'"),
        (["--world", "small", "--param", "MPC_XY_CRUISE=900"], "outside"),
        (["--world", "small", "--vehicles", "0"], "vehicles must be in 1..250"),
    ],
)
def test_bad_values_exit_2_naming_the_problem(argv, message, capsys):
    assert cli.main(argv) == 2
    assert message in capsys.readouterr().err


def test_unknown_world_and_bad_speedup_are_usage_errors(capsys):
    for argv in (["--world", "atlantis"], ["--world", "small", "--speedup", "-3"]):
        with pytest.raises(SystemExit) as exit_info:
            cli.main(argv)
        assert exit_info.value.code == 2
    assert "speed-up must be > 0" in capsys.readouterr().err


def test_a_failure_of_the_running_loop_keeps_its_traceback(monkeypatch):
    """Only what is refused before the first step is bad input (exit 2, one line): a ValueError
    from the running loop is a bug, and printed as bad input it hid where it came from."""

    def fail(self) -> None:
        raise ValueError("cannot convert float NaN to integer")

    monkeypatch.setattr(cli.WorldProcess, "run", fail)
    with pytest.raises(ValueError, match="NaN"):
        cli.main(["--world", "small", "--companion-port-base", "24540", "--gcs-port", "24550"])
