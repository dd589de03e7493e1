"""Damaged input files never crash the command line: whatever the damage (flipped bytes, a cut, bytes
put in), the command exits 0 (the damage left a valid file) or 2 with one line on stderr naming the
file; never a traceback, never another status. Property tests (hypothesis) over the parsers of the
trajectory JSON, the model directory and the data set (the flight-log readers: tests/ecosystem/test_flight_logs.py).
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from damage import damage, damaged

from tiltctl.app import cli

TRAJECTORY = {"name": "circle", "units": "SI, angles in degrees",
              "axes": {"X": {"amplitude": 2, "frequency": 0.5}, "Y": {"amplitude": 2, "frequency": 0.5, "phase": 90},
                       "Z": {"offset": 1.5}, "psi": {"amplitude": 45, "frequency": 0.2}}}

def run_cli(argv, capsys) -> tuple[int, str]:
    code = cli.main(argv)          # an uncaught exception here is the failure this file looks for
    err = capsys.readouterr().err
    assert code in (0, 2), (code, err)
    if code == 2:
        lines = [ln for ln in err.strip().splitlines() if ln]
        assert len(lines) == 1 and ": error: " in lines[0] and "Traceback" not in err, err
    return code, err


SETTINGS = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@SETTINGS
@given(damages=damage)
def test_damaged_trajectory_file(tmp_path, capsys, damages):
    f = tmp_path / "t.json"
    f.write_bytes(damaged(json.dumps(TRAJECTORY).encode(), damages))
    code, err = run_cli(["simulate", "--trajectory", str(f), "--duration", "0.005", "--no-progress"], capsys)
    if code == 2:
        assert str(f) in err


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    """A real (quick-trained) MLP PDP model directory and the data set it came from."""
    d = tmp_path_factory.mktemp("model")
    assert cli.main(["collect", "--out", str(d / "data"), "--flights", "6", "--duration", "2", "--no-progress",
                     "--json"]) == 0
    assert cli.main(["train", "pdp", "--arch", "mlp", "--data", str(d / "data"), "--out", str(d / "m"),
                     "--quick", "--max-epochs", "1", "--no-progress", "--json"]) == 0
    return d / "data", d / "m"


@SETTINGS
@given(which=st.sampled_from(["model.json", "a.pt", "G.pt"]), damages=damage)
def test_damaged_model_directory(tiny_model, tmp_path_factory, capsys, which, damages):
    _, model = tiny_model
    d = tmp_path_factory.mktemp("bad_model")
    shutil.copytree(model, d / "m")
    f = d / "m" / which
    f.write_bytes(damaged(f.read_bytes(), damages))
    code, err = run_cli(["simulate", "--controller", "neural-smc", "--model", str(d / "m"), "--duration", "0.005",
                         "--no-progress"], capsys)
    if code == 2:
        assert str(d / "m") in err


@SETTINGS
@given(which=st.sampled_from(["dataset.json", "dataset.npz"]), damages=damage)
def test_damaged_data_set(tiny_model, tmp_path_factory, capsys, which, damages):
    data, _ = tiny_model
    d = tmp_path_factory.mktemp("bad_data")
    shutil.copytree(data, d / "data")
    f = d / "data" / which
    f.write_bytes(damaged(f.read_bytes(), damages))
    code, err = run_cli(["train", "pdp", "--arch", "mlp", "--data", str(d / "data"), "--out", str(d / "m"),
                         "--quick", "--max-epochs", "1", "--no-progress"], capsys)
    if code == 2:
        assert str(d / "data") in err


def test_the_properties_can_fail(tiny_model, tmp_path, capsys, monkeypatch):
    """A parser that lets an unexpected exception through breaks the property: the check is live."""
    from tiltctl.learning import dataset
    data, _ = tiny_model

    def broken_load(path):
        raise KeyError("simulated parser bug")
    monkeypatch.setattr(dataset, "load", broken_load)
    with pytest.raises(KeyError):
        run_cli(["train", "pdp", "--arch", "mlp", "--data", str(data), "--quick", "--max-epochs", "1"], capsys)
