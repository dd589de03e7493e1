"""tiltctl evaluate and the envelope it draws from (issue 12)."""
import json

import numpy as np
import pytest

from tiltctl.app import evaluate
from tiltctl.app.cli import main as cli_main
from tiltctl.vehicle import trajectory


def test_envelope_draws_within_the_paper_ranges_deterministically():
    env = trajectory.PAPER_ENVELOPE
    a, b = env.draw(40, seed=3), env.draw(10, seed=3)
    assert a[:10] == b and env.draw(40, seed=4) != a            # the k-th does not depend on n; seeds differ
    amp = np.abs([t.amplitude for t in a])
    freq = np.array([t.frequency for t in a])
    assert np.all((amp[:, :3] >= 2) & (amp[:, :3] <= 5))
    assert np.all((amp[:, 3:5] >= np.radians(15)) & (amp[:, 3:5] <= np.radians(30)))
    assert np.all((amp[:, 5] >= np.radians(90)) & (amp[:, 5] <= np.radians(360)))
    assert np.all((freq >= 0.1) & (freq <= 0.5))
    assert all(t.evaluate(0.0)[:6].tolist() == [0.0] * 6 for t in a)     # phase and offset 0: from the origin
    assert (np.array([t.amplitude for t in a]) < 0).any()            # signed
    assert trajectory.Envelope.from_dict(json.loads(json.dumps(env.to_dict()))) == env
    with pytest.raises(trajectory.TrajectoryError):
        trajectory.Envelope.from_dict({"frequency": [0.5, 0.1]})
    with pytest.raises(trajectory.TrajectoryError):
        trajectory.Envelope.from_dict({"wobble": 1})


class _Falling:
    """A 'learned controller' that stops the rotors: it diverges (falls 5 m) in about a second."""
    stateful = False

    def reset(self, batch=1):
        pass

    def command(self, x, ref):
        b = x.shape[0]
        return np.zeros((b, 8)), np.zeros(b, np.int32), np.zeros((b, 6))


def test_verdict_fails_only_where_the_exact_smc_flies_through(monkeypatch, tmp_path):
    real = evaluate.make_controller
    monkeypatch.setattr(evaluate, "make_controller", lambda p: _Falling() if p == "falls" else real(p))
    cfg = evaluate.Config(models=(("falls", "falls"),), n=3, duration=1.3, plants=("nominal",), batch=2)
    out = evaluate.evaluate(cfg, progress=False)
    smc, bad = (out["results"]["nominal"][k]["summary"] for k in ("smc", "falls"))
    assert smc["diverged"] == 0 and bad["diverged"] == 3 and bad["diverged_where_smc_did_not"] == [0, 1, 2]
    assert out["exit_status"] == 1 and not out["verdict"]["holds"]
    assert [r["controller"] for r in out["table"]] == ["smc", "falls"]
    monkeypatch.setattr(evaluate, "make_controller", real)
    ok = evaluate.evaluate(evaluate.Config(n=2, duration=0.3, plants=("challenged",)), progress=False)
    assert ok["exit_status"] == 0 and ok["results"]["challenged"]["smc"]["summary"]["median_tt_mae"] > 0


def test_evaluate_command_bad_input(capsys, tmp_path):
    assert cli_main(["evaluate", "--model", str(tmp_path / "none"), "--n", "1"]) == 2
    assert "no such model directory" in capsys.readouterr().err
    with pytest.raises(ValueError, match="names must differ"):
        evaluate.Config(models=(("smc", tmp_path),))


def test_outside_envelope_fraction_per_controller(tmp_path):
    """A PDP whose envelope is a box a flight leaves: the fraction of steps outside is counted from
    the SMC's statuses (steps flown), the exact SMC has none; a model without an envelope has none."""
    import sys
    from pathlib import Path
    from tiltctl.learning import envelope, modeldir, nets
    sys.path.insert(0, str(Path(__file__).resolve().parent / "codegen"))
    from random_nets import make_net
    x = np.random.default_rng(0).uniform(-1, 1, (200, 12)) * np.array([1, 1, 1, .05, .05, 3, 1, 1, 1, 1e-4, 1e-4, 1e-4])
    env = envelope.record({w: nets.input_features(w, "paper", x) for w in ("a", "G")}, "paper")
    boxed = modeldir.save_pdp(tmp_path / "boxed", make_net("mlp", "a", 1), make_net("mlp", "G", 2), arch="mlp",
                              envelope=env)
    bare = modeldir.save_pdp(tmp_path / "bare", make_net("mlp", "a", 1), make_net("mlp", "G", 2), arch="mlp")
    out = evaluate.evaluate(evaluate.Config(models=(("boxed", boxed), ("bare", bare)), n=2, duration=0.4,
                                            plants=("nominal",)), progress=False)
    block = out["results"]["nominal"]
    rows = block["boxed"]["rows"]
    assert all(r["outside_envelope_steps"] is not None for r in rows)
    frac = block["boxed"]["summary"]["outside_envelope_fraction"]
    assert frac == sum(r["outside_envelope_steps"] for r in rows) / sum(r["steps"] for r in rows)
    assert 0 < frac < 1, frac
    assert block["smc"]["summary"]["outside_envelope_fraction"] is None
    assert block["bare"]["summary"]["outside_envelope_fraction"] is None
    text = evaluate.format_table(out["table"])
    assert f"{100 * frac:.1f} %" in text and "steps outside envelope" in text
