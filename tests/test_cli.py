import subprocess
import sys

from groundstation import cli


def test_help_lists_every_command(capsys):
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in cli.COMMANDS:
        assert name in out


def test_unknown_command_is_refused_with_usage(capsys):
    assert cli.main(["fly-to-the-moon"]) == 2
    err = capsys.readouterr().err
    assert "unknown command 'fly-to-the-moon'" in err and "sitl" in err


def test_bench_help_lists_benchmarks(capsys):
    assert cli.main(["bench", "--help"]) == 0
    out = capsys.readouterr().out
    for name in cli.BENCHMARKS:
        assert name in out


def test_console_script_runs_as_module():
    done = subprocess.run([sys.executable, "-m", "groundstation", "--help"], capture_output=True, text=True)
    assert done.returncode == 0 and "usage: skyscout" in done.stdout
