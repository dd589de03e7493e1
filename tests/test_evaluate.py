"""tiltctl evaluate and the envelope it draws from (issue 12)."""
import json
import re

import numpy as np
import pytest

from tiltctl.app import evaluate
from tiltctl.app.cli import main as cli_main
from tiltctl.vehicle import trajectory
from tiltctl.vehicle.plant import Challenges

PLANTS = evaluate.PLANTS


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


def test_corner_flights_fly_the_top_of_every_range_and_leave_the_others_alone():
    env = trajectory.PAPER_ENVELOPE
    plain, cornered = env.draw(12, seed=3), env.draw(12, seed=3, corners=[0, 5])
    assert [t for k, t in enumerate(cornered) if k not in (0, 5)] == [t for k, t in enumerate(plain)
                                                                      if k not in (0, 5)]
    for k in (0, 5):
        c, p = cornered[k], plain[k]
        assert np.allclose(np.abs(c.amplitude), [5, 5, 5, np.radians(30), np.radians(30), np.radians(360)])
        assert c.frequency == (0.5,) * 6 and c.name.startswith("corner")
        assert np.array_equal(np.sign(c.amplitude), np.sign(p.amplitude))     # signs drawn as usual
    # the uniform draws come near the top of the roll and pitch range but never reach it
    amp = np.abs([t.amplitude for t in env.draw(200, seed=3)])[:, 3:5]
    assert amp.max() < np.radians(30)


def test_envelope_design_corners():
    from tiltctl.learning.dataset import EnvelopeDesign, split_of
    d = EnvelopeDesign()
    assert d.corners == 2 and d.corner_flights() == [0, 1]           # the first two training flights
    assert all(split_of(i, 50, d.split) == "train" for i in d.corner_flights())
    assert EnvelopeDesign(corners=0).corner_flights() == []
    assert EnvelopeDesign(flights=10, corners=4).corner_flights() == [0, 1, 2, 4]     # flight 3 validates
    small = EnvelopeDesign(flights=3)
    assert len(small.corner_candidates()) == 1 and small.corners == 1     # the default: at most the training flights
    with pytest.raises(ValueError, match="corners: expected an integer from 0 to the 1 training flights"):
        EnvelopeDesign(flights=3, corners=2)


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
    monkeypatch.setattr(evaluate, "make_controller",
                        lambda p, g=evaluate.Group(), **kw: _Falling() if p == "falls" else real(p, g, **kw))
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


def test_groups_fly_side_by_side_each_under_its_law(monkeypatch):
    """Each group's controllers (its exact SMC included) fly its law; a PDP is judged against its own
    group's exact SMC, and only a judged group's divergence fails the verdict."""
    assert evaluate.make_controller(None, evaluate.Group("old", slew_dps=0.0)).slew_dps == 0
    assert evaluate.make_controller(None, evaluate.Group("new")).slew_dps == evaluate.smc.SLEW_DPS
    real = evaluate.make_controller
    monkeypatch.setattr(evaluate, "make_controller",
                        lambda p, g=evaluate.Group(), **kw: _Falling() if p == "falls" else real(p, g, **kw))
    old = evaluate.Group("old", (("falls", "falls"),), slew_dps=0.0, judged=False)
    new = evaluate.Group("new")
    out = evaluate.evaluate(evaluate.Config(groups=(old, new), n=2, duration=1.3, plants=("nominal",)), progress=False)
    block = out["results"]["nominal"]
    assert list(block) == ["old: smc", "old: falls", "new: smc"]
    assert block["old: falls"]["summary"]["diverged_where_smc_did_not"] == [0, 1]
    assert out["exit_status"] == 0 and out["groups"]["old"] == {"models": {"falls": "falls"}, "slew_dps": 0.0,
                                                                 "gains": None, "judged": False}
    # the two laws fly the same trajectories differently: the slew-aware allocation is not the paper's
    assert block["old: smc"]["summary"]["median_tt_mae"] != block["new: smc"]["summary"]["median_tt_mae"]
    judged = evaluate.Group("old", (("falls", "falls"),), slew_dps=0.0)
    bad = evaluate.evaluate(evaluate.Config(groups=(judged, new), n=1, duration=1.3, plants=("nominal",)), progress=False)
    assert bad["exit_status"] == 1 and bad["verdict"]["failed"] == ["old: falls diverged on 1 nominal flight(s) "
                                                                     "the exact SMC flew through"]
    text = evaluate.format_side_by_side(out["table"])
    assert "| plant | old: controller | old: diverged | old: median TT-MAE | new: controller |" in text
    assert "| nominal | falls | 2 / 2 |" in text and text.count("exact SMC") == 2
    with pytest.raises(ValueError, match="a name of its own"):
        evaluate.Config(groups=(evaluate.Group("a"), evaluate.Group("a")))
    with pytest.raises(ValueError, match="give one"):
        evaluate.Config(models=(("m", "m"),), groups=(new,))


def test_a_matched_group_tells_each_plant_its_own_servo():
    """slew_dps "matched": on the plant without challenges (ideal servo) the group's law is the paper's,
    on the challenged plant it plans with that plant's servo rate: the same flights, the same figures
    as a group fixed at each rate, while a fixed group flies one law on both."""
    ch = Challenges.parse(None, all_on=True)
    matched = evaluate.Group("told", slew_dps=evaluate.smc.SLEW_MATCHED)
    assert evaluate.make_controller(None, matched).slew_dps == 0
    assert evaluate.make_controller(None, matched, challenges=ch).slew_dps == ch.servo_dps > 0
    groups = (matched, evaluate.Group("paper", slew_dps=0.0), evaluate.Group("servo", slew_dps=ch.servo_dps))
    out = evaluate.evaluate(evaluate.Config(groups=groups, n=1, duration=1.3), progress=False)
    tt = {plant: {k: b["summary"]["median_tt_mae"] for k, b in out["results"][plant].items()} for plant in PLANTS}
    assert tt["nominal"]["told: smc"] == tt["nominal"]["paper: smc"] != tt["nominal"]["servo: smc"]
    assert tt["challenged"]["told: smc"] == tt["challenged"]["servo: smc"] != tt["challenged"]["paper: smc"]
    assert out["groups"]["told"]["slew_dps"] == "matched"


def test_controllers_file_is_checked_field_by_field(tmp_path, capsys):
    from tiltctl.learning import modeldir
    sys_path_codegen()
    from random_nets import make_net
    (tmp_path / "models").mkdir()
    modeldir.save_pdp(tmp_path / "models" / "m", make_net("mlp", "a", 1), make_net("mlp", "G", 2), arch="mlp")
    f = tmp_path / "c.json"

    def load(doc):
        f.write_text(doc if isinstance(doc, str) else json.dumps(doc))
        return evaluate.load_groups(f)

    groups = load({"groups": [{"name": "old", "models": {"M": "models/m"}, "slew_dps": 0, "judged": False},
                              {"name": "new", "models": {"M": str(tmp_path / "models" / "m")}},
                              {"name": "told", "slew_dps": "matched"}]})
    assert [g.name for g in groups] == ["old", "new", "told"] and groups[0].models == (("M", tmp_path / "models" / "m"),)
    assert groups[0].slew() == 0 and not groups[0].judged and groups[1].judged and groups[1].slew() > 0
    assert groups[2].slew_dps == "matched" and groups[2].slew(Challenges.parse(None, all_on=True)) > 0
    for doc, msg in (("{ nope", "not JSON"), ({"groups": []}, "expected {\"groups\""),
                     ({"groups": [{"name": "a", "wobble": 1}]}, "unknown field(s) ['wobble']"),
                     ({"groups": [{"models": {}}]}, "field 'name'"),
                     ({"groups": [{"name": "a", "models": {"M": "models/none"}}]}, "no such model directory"),
                     ({"groups": [{"name": "a", "slew_dps": -1}]}, "field 'slew_dps'"),
                     ({"groups": [{"name": "a", "slew_dps": "fast"}]}, 'or "matched"'),
                     ({"groups": [{"name": "a", "judged": "yes"}]}, "field 'judged'"),
                     ({"groups": [{"name": "a", "gains": "none.json"}]}, "field 'gains'"),
                     ({"groups": [{"name": "a"}, {"name": "a"}]}, "a name of its own")):
        with pytest.raises(evaluate.ControllersFileError, match=re.escape(msg)):
            load(doc)
    assert cli_main(["evaluate", "--controllers", str(tmp_path / "missing.json")]) == 2
    assert "no such controllers file" in capsys.readouterr().err
    f.write_text(json.dumps({"groups": [{"name": "a"}]}))
    assert cli_main(["evaluate", "--controllers", str(f), "--model", str(tmp_path / "models" / "m")]) == 2
    assert "drop --model" in capsys.readouterr().err


def sys_path_codegen():
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parent / "codegen"))


def test_summarize_counts_and_the_verdict_list():
    """summarize on chosen rows: the divergences, the median and p95 TT-MAE, the ratio to the exact SMC
    over the flights neither diverged on, the flights diverged where the exact SMC did not (the
    verdict), and the share of steps outside the envelope (None when a row has no count)."""
    def rows(tt, div, out=None, steps=100):
        return [{"tt_mae": t, "diverged": d, "steps": steps,
                 "outside_envelope_steps": None if out is None else o} for t, d, o in zip(tt, div, out or [0] * len(tt))]
    ref = rows([1.0, 2.0, 4.0, 8.0, 1.0], [False, False, True, False, False])
    pdp = rows([2.0, 3.0, 4.0, 5.0, 9.0], [False, True, True, False, True], out=[0, 10, 0, 30, 1])
    s = evaluate.summarize(pdp, ref)
    assert s["n"] == 5 and s["diverged"] == 3 and s["diverged_flights"] == [1, 2, 4]
    assert s["diverged_where_smc_did_not"] == [1, 4]                # flight 2: the exact SMC diverged too
    assert s["median_ratio_to_smc"] == np.median([2.0 / 1.0, 5.0 / 8.0])
    assert s["median_tt_mae"] == 4.0 and s["p95_tt_mae"] == np.percentile([2, 3, 4, 5, 9], 95)
    assert s["outside_envelope_fraction"] == 41 / 500 and s["flights_outside_envelope"] == 3
    assert s["median_outside_envelope_fraction"] == 0.01
    oracle = rows([8.0, 1.0, 2.0, 10.0, 3.0], [True, False, False, False, False])
    to_oracle = evaluate.summarize(pdp, oracle_rows=oracle)
    assert to_oracle["median_ratio_to_oracle"] == 5.0 / 10.0        # flight 3 alone: 0 and 1, 2, 4 diverged
    assert "median_ratio_to_oracle" not in s
    assert evaluate.summarize(rows([2.0], [False]), oracle_rows=rows([1.0], [True]))["median_ratio_to_oracle"] is None
    exact = evaluate.summarize(ref)
    assert exact["outside_envelope_fraction"] is None and "diverged_where_smc_did_not" not in exact
    all_div = evaluate.summarize(rows([1.0], [True]), rows([1.0], [True]))
    assert all_div["median_ratio_to_smc"] is None and all_div["diverged_where_smc_did_not"] == []
    assert evaluate.outside_steps({"2": 3, "-4": 5, "0": 100, "1": 7, "-1": 2}) == 8
    assert evaluate.outside_steps({"2": 3}) == 3 and evaluate.outside_steps({"0": 9}) == 0
    # a flight of one step, outside, and one of none (diverged at once): shares of the steps flown
    short = evaluate.summarize([{"tt_mae": 1.0, "diverged": False, "steps": 1, "outside_envelope_steps": 1},
                                {"tt_mae": 1.0, "diverged": True, "steps": 0, "outside_envelope_steps": 0}])
    assert short["outside_envelope_fraction"] == 1.0 and short["median_outside_envelope_fraction"] == 0.5
    one = evaluate.summarize([{"tt_mae": 1.0, "diverged": False, "steps": 1, "outside_envelope_steps": 1}])
    assert one["outside_envelope_fraction"] == 1.0
    none = evaluate.summarize([{"tt_mae": 1.0, "diverged": True, "steps": 0, "outside_envelope_steps": 0}])
    assert none["outside_envelope_fraction"] == 0.0 and none["flights_outside_envelope"] == 0


def test_a_pool_of_workers_flies_the_same_figures(capsys, monkeypatch):
    """--workers 2 (batches of flights on a spawned pool) gives every figure of --workers 1, in the same
    order; a bad --workers exits 2. (Seen failing: the batches of a block in the order they finish.)"""
    from tiltctl.app.sweep import executors
    pools = []
    real = executors.make_executor
    monkeypatch.setattr(executors, "make_executor", lambda w: pools.append(w) or real(w))
    cfg = evaluate.Config(n=5, duration=0.6, batch=1)
    one = evaluate.evaluate(cfg, progress=False, workers=1)
    two = evaluate.evaluate(cfg, progress=False, workers=2)
    assert pools == [2]
    for out in (one, two):
        for block in out["results"].values():
            for b in block.values():
                b.pop("wall_s")
    assert one == two and [r["flight"] for r in two["results"]["nominal"]["smc"]["rows"]] == [0, 1, 2, 3, 4]
    assert cli_main(["evaluate", "--workers", "0", "--n", "1", "--model", "x=."]) == 2
    assert "--workers: expected at least 1" in capsys.readouterr().err
