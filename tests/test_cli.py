"""The command line: the DESIGN.md contract keys, --help, and clear errors without tracebacks.

`--help` runs `python -m tiltctl` as a process of its own (the entry point); the other commands run
the CLI's main in this process (its exit status and what it printed; an exception it lets through
fails the test, as a traceback on a process's stderr did)."""
import json

import pytest
from cli_support import run_in_process, run_process


def run(*args, check=True, process=False):
    proc = run_process(args) if process else run_in_process(args)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_help_for_every_command():
    out = run("--help", process=True).stdout
    for cmd in ("simulate", "collect", "train", "export", "hil", "budget", "bench", "sweep", "reproduce"):
        assert cmd in out
        assert "--json" in run(cmd, "--help").stdout


def test_simulate_json_contract(tmp_path):
    plot = tmp_path / "f.png"
    proc = run("simulate", "--controller", "smc", "--maneuver", "5", "--duration", "3", "--challenged",
               "--seed", "2", "--json", "--plot", str(plot))
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    for key in ("tt_mae", "tt_mae_axes", "diverged", "steps", "wall_s"):
        assert key in doc
    assert len(doc["tt_mae_axes"]) == 6 and doc["steps"] == 3000 and doc["diverged"] is False
    assert doc["challenges"] == ["motor-lag", "servo-rate", "actuation-error", "params", "wind"]
    assert plot.stat().st_size > 10_000


@pytest.mark.parametrize("args, message", [
    (["simulate", "--maneuver", "7"], "maneuvers 1..5"),
    (["simulate", "--duration", "-1"], "positive"),
    (["simulate", "--seed", "x"], "whole number"),
    (["simulate", "--challenge", "gust"], "unknown challenge 'gust'"),
    (["simulate", "--trajectory", "/nonexistent.json"], "no such trajectory file"),
    (["simulate", "--controller", "smc", "--net", "mlp"], "--net applies"),
    (["simulate", "--controller", "neural-smc", "--model", "/nonexistent-model"], "nonexistent-model"),
])
def test_bad_input_is_one_clear_line(args, message):
    proc = run(*args, check=False)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
