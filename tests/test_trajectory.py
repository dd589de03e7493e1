"""Reference trajectories: the paper's table, analytic derivatives, JSON files with clear errors."""
import json
import math

import numpy as np
import pytest

from tiltctl.vehicle import trajectory
from tiltctl.vehicle.trajectory import TrajectoryError


def test_paper_table():
    m1 = trajectory.maneuver(1)
    assert m1.amplitude[:3] == (3.0, 3.0, 3.0)
    assert m1.amplitude[5] == pytest.approx(2 * math.pi)
    assert m1.frequency == (0.3, 0.4, 0.1, 0.4, 0.3, 0.2)
    assert trajectory.maneuver(5).frequency[0] == 0.5
    with pytest.raises(TrajectoryError, match="1..5"):
        trajectory.maneuver(6)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_derivatives_by_finite_differences(n):
    tr = trajectory.maneuver(n)
    t = np.linspace(0, 50, 101)
    h = 1e-5
    d = tr.evaluate(t)
    fd1 = (tr.evaluate(t + h)[:, :6] - tr.evaluate(t - h)[:, :6]) / (2 * h)
    fd2 = (tr.evaluate(t + h)[:, 6:12] - tr.evaluate(t - h)[:, 6:12]) / (2 * h)
    np.testing.assert_allclose(d[:, 6:12], fd1, atol=1e-6)
    np.testing.assert_allclose(d[:, 12:], fd2, atol=1e-6)


def test_json_round_trip(tmp_path):
    f = tmp_path / "t.json"
    doc = {"name": "hover circle", "axes": {"X": {"amplitude": 2, "frequency": 0.5},
                                            "Y": {"amplitude": 2, "frequency": 0.5, "phase": 90},
                                            "Z": {"offset": 1.5}, "psi": {"amplitude": 45, "frequency": 0.2}}}
    f.write_text(json.dumps(doc))
    tr = trajectory.load(f)
    assert tr.name == "hover circle"
    assert tr.phase[1] == pytest.approx(math.pi / 2) and tr.amplitude[5] == pytest.approx(math.pi / 4)
    np.testing.assert_allclose(tr.evaluate(0.0)[:6], [0, 2, 1.5, 0, 0, 0], atol=1e-12)
    again = trajectory.from_dict(tr.to_dict())
    np.testing.assert_allclose(again.evaluate(3.0), tr.evaluate(3.0))


@pytest.mark.parametrize("doc, field", [
    ({"axes": {"X": {"amplitude": "big"}}}, "axes.X.amplitude"),
    ({"axes": {"W": {}}}, "axes.W"),
    ({"axes": {"X": {"amp": 1}}}, "axes.X.amp"),
    ({"axes": {"theta": {"amplitude": 80, "offset": 10}}}, "axes.theta"),
    ({"axes": {"Z": {"frequency": -1}}}, "axes.Z.frequency"),
    ({"axes": [], "colour": 1}, "colour"),
    ({"axes": {}, "units": "imperial"}, "units"),
])
def test_bad_files_name_the_field(tmp_path, doc, field):
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(doc))
    with pytest.raises(TrajectoryError, match=field.replace(".", r"\.")):
        trajectory.load(f)


def test_missing_and_corrupt_files(tmp_path):
    with pytest.raises(TrajectoryError, match="no such trajectory file"):
        trajectory.load(tmp_path / "nope.json")
    f = tmp_path / "c.json"
    f.write_text("{ broken")
    with pytest.raises(TrajectoryError, match="not JSON: .* line 1 column 3"):
        trajectory.load(f)
    f.write_bytes(b"\xff\xfe{}")
    with pytest.raises(TrajectoryError, match="not a UTF-8 text file"):
        trajectory.load(f)
