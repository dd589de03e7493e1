"""The validity envelope: recorded by training, compiled into the C, flagged by the C and the Python
SMC alike on every step, under both policies (fly on and flag; the safe output).

Real parts: gcc-built SIL libraries of exported controllers (untrained nets, an envelope from states
drawn in a box), the Python SMC with the same nets (tiltctl.learning.pdp_source) and the same box.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from codegen import bundle
from hil.sil import SilController
from tiltctl.app import controllers, export
from tiltctl.control import smc
from tiltctl.learning import envelope, modeldir, nets, pdp_source
from tiltctl.vehicle import trajectory

sys.path.insert(0, str(Path(__file__).resolve().parent))
from random_nets import make_net  # noqa: E402

DT = 1e-3
# The training states: a box around maneuver 3's attitudes and rates (the envelope is what it spans).
SPAN = np.array([1, 1, 1, .25, .25, 1.5, 1, 1, 1, .4, .4, .6])


def _envelope(mode: str, n: int = 400, seed: int = 0) -> dict:
    x = np.random.default_rng(seed).uniform(-1, 1, (n, 12)) * SPAN
    return envelope.record({w: nets.input_features(w, mode, x) for w in ("a", "G")}, mode)


def _model(tmp: Path, arch: str = "mlp", mode: str = "paper", env="record") -> Path:
    a, g = make_net(arch, "a", 1), make_net(arch, "G", 2)
    if mode != "paper":
        g = nets.make_pdp(arch, "G", mode)
        g.set_scaling(np.random.default_rng(3).normal(0, 1, (100, g.n_in)), np.random.default_rng(4).normal(0, 1, (100, 48)))
        g.eval()
    return modeldir.save_pdp(tmp / f"model-{arch}-{mode}", a, g, arch=arch,
                             envelope=_envelope(mode) if env == "record" else env)


def _states(n: int, seed: int = 1):
    """States half inside the training box, half beyond it (1.6x the span), float32-exact."""
    rng = np.random.default_rng(seed)
    scale = np.where(np.arange(n)[:, None] % 2 == 0, 0.8, 1.6) * SPAN
    x = (rng.uniform(-1, 1, (n, 12)) * scale).astype(np.float32).astype(np.float64)
    tr = trajectory.maneuver(3)
    ks = np.arange(n) * 3
    ref = np.stack([tr.evaluate((np.float32(k) * np.float32(DT)).astype(float)) for k in ks])
    return tr, ks, ref, x


def _traj(tr):
    return {f: np.asarray(getattr(tr, f)) for f in ("amplitude", "frequency", "phase", "offset")}


def _fly_both(mdir: Path, gen: Path, outside: str, n: int = 200):
    """(C statuses, Python statuses, C outputs, the states) on the same states, step by step."""
    ctl = SilController(gen)
    tr, ks, ref, x = _states(n)
    assert ctl.init(_traj(tr), DT) == 0
    py = smc.SMC(source=controllers.neural_source(mdir, outside=outside))
    py.reset(1)
    st_c, st_py, outs = [], [], []
    for i, k in enumerate(ks):
        st, w, beta, _ = ctl.step(int(k), x[i, :6], x[i, 6:])
        _, s_py, _ = py.command(x[i:i + 1], ref[i:i + 1])
        st_c.append(st)
        st_py.append(int(s_py[0]))
        outs.append((w, beta))
    return np.array(st_c), np.array(st_py), outs, x


@pytest.mark.parametrize("arch, mode", [("mlp", "paper"), ("lstm", "wrap")])
def test_training_records_envelope(tmp_path, arch, mode):
    """train_pdp writes each net's input range over its training split into model.json (both nets,
    MLP and LSTM, both input modes); the a-net's psi is recorded but not checked."""
    from tiltctl.learning import training
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    from test_training import synthetic_dataset
    data = synthetic_dataset(n=(300, 60, 60))
    res = training.train_pdp(arch, data, tmp_path / "m", quick=True, progress=False, max_epochs=1, inputs=mode,
                             half_data=False)
    meta = json.loads((tmp_path / "m" / "model.json").read_text())
    env = meta["envelope"]
    assert env == json.loads(json.dumps(res["envelope"])) and env["input_mode"] == mode
    assert env["n_samples"] == 300 and env["split"] == "train"
    for w in ("a", "G"):
        f = nets.input_features(w, mode, data.splits["train"]["x"])
        assert env["nets"][w]["lo"] == [float(v) for v in f.min(0)]
        assert env["nets"][w]["hi"] == [float(v) for v in f.max(0)]
        assert env["nets"][w]["inputs"] == envelope.input_names(w, mode)
    assert env["nets"]["a"]["checked"] == [True, True, False, True, True, True]
    assert all(env["nets"]["G"]["checked"])
    # every training state is inside its own envelope, in float64 and in the C's float32 bounds
    assert not envelope.Envelope(env).outside(data.splits["train"]["x"]).any()


@pytest.mark.parametrize("outside", ["fly", "safe"])
def test_c_and_python_flag_the_same_steps(tmp_path, outside):
    """The C (SIL) and the Python SMC give the same status on every step, inside and outside the box:
    TILT_OUTSIDE_ENVELOPE (2) flying on, or TILT_OUTSIDE_ENVELOPE_SAFE (-4) with the safe output."""
    mdir = _model(tmp_path)
    gen = tmp_path / "gen"
    man = export.export(mdir, gen, measure=False, outside=outside)
    assert man["envelope"]["checked"] and man["envelope"]["policy"] == outside
    assert f"#define TILT_CTL_OUTSIDE_SAFE {int(outside == 'safe')}" in (gen / "tilt_ctl_model.h").read_text()
    st_c, st_py, outs, x = _fly_both(mdir, gen, outside)
    assert np.array_equal(st_c, st_py), np.flatnonzero(st_c != st_py)[:10]
    flag = smc.STATUS_OUTSIDE if outside == "fly" else smc.STATUS_OUTSIDE_SAFE
    expect = envelope.Envelope(json.loads((mdir / "model.json").read_text())["envelope"]).outside(x)
    assert np.array_equal(st_c == flag, expect)
    assert 20 < expect.sum() < len(expect) - 20          # both kinds of step were flown
    safe_w = SilController(gen).safe_output()[0]
    flown = [np.array_equal(w, safe_w) for (w, _), s in zip(outs, st_c) if s == flag]
    assert all(flown) if outside == "safe" else not any(flown)


def test_flipped_bound_is_caught(tmp_path):
    """The comparison above catches a C box that is not the model's: one lower bound moved to the
    upper one in the generated C flags steps the Python does not."""
    mdir = _model(tmp_path)
    gen = tmp_path / "gen"
    export.export(mdir, gen, measure=False)
    src = gen / "tilt_ctl_model.c"
    text = src.read_text()
    lo = text.split("tilt_ctl_model_a_lo[TILT_NN_PDP_A_IN] = {")[1].split(",")[0]
    hi = text.split("tilt_ctl_model_a_hi[TILT_NN_PDP_A_IN] = {")[1].split(",")[0]
    src.chmod(0o644)
    src.write_text(text.replace(f"tilt_ctl_model_a_lo[TILT_NN_PDP_A_IN] = {{{lo},",
                                f"tilt_ctl_model_a_lo[TILT_NN_PDP_A_IN] = {{{hi},", 1))
    st_c, st_py, _, _ = _fly_both(mdir, gen, "fly")
    assert not np.array_equal(st_c, st_py)


@pytest.mark.parametrize("side", [0, 1])
def test_a_state_on_the_bounds_is_inside_in_c_and_python(tmp_path, side):
    """The box is closed: every checked input exactly at its float32 lower (upper) bound is inside for
    the C and the Python alike; one ulp beyond, outside (the C's comparisons are >= and <=)."""
    mdir = _model(tmp_path)
    gen = tmp_path / "gen"
    export.export(mdir, gen, measure=False)
    env = envelope.Envelope(json.loads((mdir / "model.json").read_text())["envelope"])
    x = np.zeros((1, 12))
    for w, idx in (("a", nets.A_INPUTS), ("G", nets.G_INPUTS)):      # paper mode: each input a state
        for k, i in enumerate(idx):
            if env.checked[w][k]:
                x[0, i] = env.bounds32[w][side][k]
    beyond = x.copy()
    beyond[0, 9] = np.nextafter(np.float32(x[0, 9]), np.float32(np.inf if side else -np.inf))
    tr = trajectory.maneuver(3)
    ctl = SilController(gen)
    assert ctl.init(_traj(tr), DT) == 0
    py = smc.SMC(source=controllers.neural_source(mdir))
    ref = tr.evaluate(0.0)[None]
    for state, out in ((x, False), (beyond, True)):
        py.reset(1)
        st, _, _, _ = ctl.step(0, state[0, :6].astype(np.float32), state[0, 6:].astype(np.float32))
        _, s_py, _ = py.command(state, ref)
        assert (st == smc.STATUS_OUTSIDE) == out and (int(s_py[0]) == smc.STATUS_OUTSIDE) == out, (st, s_py)
        assert bool(env.outside(state)[0]) == out


def test_manifest_records_the_box_and_its_hash(tmp_path):
    mdir = _model(tmp_path)
    spec = export.model_spec(mdir)[0]
    files, man = bundle.generate(spec)
    env = envelope.Envelope(json.loads((mdir / "model.json").read_text())["envelope"])
    assert man["envelope"]["boxes"]["G"]["lo"] == env.bounds32["G"][0]
    assert man["envelope"]["boxes"]["a"]["checked"][2] is False
    assert "3.40282347e+38f" in files["tilt_ctl_model.c"]          # the unchecked psi of the a-net
    # float32 bounds rounded outward: never inside the float64 range
    raw = env.data["nets"]["G"]
    assert all(b <= r for b, r in zip(env.bounds32["G"][0], raw["lo"]))
    assert all(b >= r for b, r in zip(env.bounds32["G"][1], raw["hi"]))
    # another box or another policy is another controller: another spec hash
    (tmp_path / "b").mkdir()
    mdir2 = _model(tmp_path / "b", env=_envelope("paper", seed=5))
    assert bundle.generate(export.model_spec(mdir2)[0])[1]["spec_sha256"] != man["spec_sha256"]
    assert bundle.generate(export.model_spec(mdir, outside="safe")[0])[1]["spec_sha256"] != man["spec_sha256"]


def test_model_without_envelope_exports_unchecked(tmp_path):
    """A model directory from before envelopes: exported without the check, said so in the manifest
    and the header; it flies with no outside status. The exact controller has none either."""
    mdir = _model(tmp_path, env=None)
    gen = tmp_path / "gen"
    man = export.export(mdir, gen, measure=False)
    assert man["envelope"]["checked"] is False and "no training envelope" in man["envelope"]["reason"]
    assert "#define TILT_CTL_ENVELOPE 0" in (gen / "tilt_ctl_model.h").read_text()
    st_c, st_py, _, _ = _fly_both(mdir, gen, "fly", n=60)
    assert np.array_equal(st_c, st_py) and not np.isin(st_c, (2, -4)).any()
    ex = export.export(None, tmp_path / "exact", exact=True)
    assert ex["envelope"]["checked"] is False and "exact-model" in ex["envelope"]["reason"]


def test_malformed_envelope_is_refused(tmp_path):
    mdir = _model(tmp_path)
    meta = json.loads((mdir / "model.json").read_text())
    meta["envelope"]["nets"]["G"]["lo"][1] = meta["envelope"]["nets"]["G"]["hi"][1] + 1.0   # crossed
    (mdir / "model.json").write_text(json.dumps(meta))
    with pytest.raises(modeldir.ModelDirError, match="envelope.nets.G input 1"):
        modeldir.load_pdp(mdir)
    with pytest.raises(envelope.EnvelopeError):
        modeldir.save_pdp(tmp_path / "x", make_net("mlp", "a"), make_net("mlp", "G"), arch="mlp",
                          envelope=meta["envelope"])


def test_stateful_lstm_source_carries_the_envelope(tmp_path):
    mdir = _model(tmp_path, "lstm")
    src = controllers.neural_source(mdir, stateful=True)
    assert isinstance(src, pdp_source.PDPSource) and src.envelope is not None


@pytest.mark.parametrize("outside", ["fly", "safe"])
def test_envelope_c_is_strict_for_the_m4f(tmp_path, outside):
    """The model unit with its box and tilt_ctl.c under either policy: strict flags on arm-none-eabi-gcc."""
    from tiltctl.common import toolchain
    toolchain.require(toolchain.ARM_CC)
    gen = tmp_path / "gen"
    man = export.export(_model(tmp_path), gen, measure=False, outside=outside)
    for src in [gen / "tilt_ctl_model.c", toolchain.FIRMWARE / "tilt_ctl.c"]:
        toolchain.compile_arm_object(src, tmp_path / (src.name + ".o"), include_dirs=[gen, toolchain.FIRMWARE])
    assert man["envelope"]["checked"]


def test_export_command_outside_option(tmp_path, capsys):
    from tiltctl.app.cli import main as cli_main
    mdir = _model(tmp_path)
    assert cli_main(["export", "--model", str(mdir), "--out", str(tmp_path / "g"), "--outside", "safe", "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["manifest"]["envelope"]["policy"] == "safe"
    assert cli_main(["export", "--exact", "--outside", "fly", "--out", str(tmp_path / "e")]) == 2
    assert "no envelope" in capsys.readouterr().err
    (tmp_path / "old").mkdir()
    bare = _model(tmp_path / "old", env=None)
    assert cli_main(["export", "--model", str(bare), "--out", str(tmp_path / "b")]) == 0
    assert "exported without an envelope check" in capsys.readouterr().err


@pytest.mark.parametrize("mode", ["paper", "wrap"])
def test_excursions_say_which_input_leaves_and_how_far(mode):
    env = envelope.Envelope(_envelope(mode))
    _, _, _, x = _states(400)
    rows = env.excursions(x)
    seen = set()
    for w in ("a", "G"):
        f = nets.input_features(w, mode, x)
        lo, hi = (np.array(b) for b in env.bounds32[w])
        for i, name in enumerate(env.data["nets"][w]["inputs"]):
            below, above = f[:, i] < lo[i], f[:, i] > hi[i]
            row = [r for r in rows if (r["net"], r["input"]) == (w, name)]
            if not env.checked[w][i] or not (below | above).any():
                assert not row, (w, name)      # an unchecked input (the a-net's psi) never counts
                continue
            (r,) = row
            seen.add((w, name))
            assert (r["steps"], r["below"], r["above"]) == (int((below | above).sum()), int(below.sum()),
                                                             int(above.sum()))
            assert r["max_past"] == pytest.approx(max((lo[i] - f[below, i]).max(initial=0.0),
                                                      (f[above, i] - hi[i]).max(initial=0.0)))
    assert len(seen) == len(rows) > 0
    assert [r["steps"] for r in rows] == sorted((r["steps"] for r in rows), reverse=True)
    # a step outside has at least one input out, and one inside has none
    out = env.outside(x)
    assert max(r["steps"] for r in rows) <= out.sum() <= sum(r["steps"] for r in rows)
    assert env.excursions(x[~out]) == []


def test_hil_reads_back_the_box_the_export_compiled(tmp_path):
    from tiltctl.app.hil_run import export_envelope
    mdir = _model(tmp_path, mode="wrap")
    export.export(mdir, tmp_path / "gen", measure=False)
    env = envelope.Envelope(json.loads((mdir / "model.json").read_text())["envelope"])
    back = export_envelope(tmp_path / "gen")
    assert back.mode == "wrap" and back.bounds32 == env.bounds32
    assert all((back.checked[w] == env.checked[w]).all() for w in ("a", "G"))
    _, _, _, x = _states(200)
    assert back.excursions(x) == env.excursions(x) != []
    export.export(None, tmp_path / "exact", exact=True)
    assert export_envelope(tmp_path / "exact") is None            # the exact model checks no box


def _box(lo, hi, mode="paper"):
    """An envelope whose every input of both nets is in [lo, hi] (the a-net's psi recorded, unchecked)."""
    nets = {}
    for w in ("a", "G"):
        n = len(envelope.input_names(w, mode))
        nets[w] = {"inputs": envelope.input_names(w, mode), "lo": [lo] * n, "hi": [hi] * n,
                   "checked": [not (w == "a" and i in envelope.IGNORED["a"]) for i in range(n)]}
    return envelope.Envelope({"version": 1, "input_mode": mode, "nets": nets})


@pytest.mark.parametrize("lo, hi", [(-0.25, 0.5), (-3.0, 4.0)])
def test_near_bound_is_within_rel_of_a_bound_scaled_by_max_of_bound_and_one(lo, hi):
    """near_bound: a checked input within rel x max(|bound|, 1) of its lo or its hi, on either side of
    it (inside or out); farther on either side, not near; an unchecked input (the a-net's psi) never."""
    env = _box(lo, hi)
    rel = 2.0 ** -21
    phi = 3                                        # the state index of phi: an input of both nets
    cases = []
    for b in (env.bounds32["G"][0][0], env.bounds32["G"][1][0]):
        tol = rel * max(abs(b), 1.0)
        for d, near in ((0.0, True), (0.999 * tol, True), (-0.999 * tol, True), (1.001 * tol, False),
                        (-1.001 * tol, False), (0.2, False), (-0.2, False)):
            cases.append((b + d, near))
    x = np.zeros((len(cases) + 2, 12))
    x[:len(cases), phi] = [v for v, _ in cases]
    x[-2, 5] = env.bounds32["a"][1][2]             # psi exactly at its bound: unchecked in the a-net
    want = np.array([n for _, n in cases])
    assert np.array_equal(env.near_bound(x)[:-2], want), np.flatnonzero(env.near_bound(x)[:-2] != want)
    a_only = _box(lo, hi)
    a_only.checked["G"][:] = False                 # psi is checked in the G-net: leave the a-net alone
    got = a_only.near_bound(x)
    assert np.array_equal(got[:-2], want) and not got[-2] and not got[-1]
    assert env.near_bound(x[-2:]).tolist() == [True, False]   # psi near as the G-net's input; the origin
    # rel sets the distance: 0 is exactly on a bound, a large one takes in the origin
    on = np.zeros((2, 12))
    on[0, phi], on[1, phi] = env.bounds32["G"][1][0], np.nextafter(env.bounds32["G"][1][0], np.inf)
    assert env.near_bound(on, rel=0.0).tolist() == [True, False]
    assert not env.near_bound(np.zeros((1, 12)), rel=0.1).any() and env.near_bound(np.zeros((1, 12)), rel=10.0).all()


def test_near_bound_of_a_rate_of_the_a_net_only():
    """An input of one net only (the a-net's theta_dot): near its bound is near; the same distance on
    an unchecked input is not; several states at once, one answer each."""
    env = _box(-1.0, 1.0)
    x = np.zeros((3, 12))
    x[0, 10] = 1.0 + 2.0 ** -23                     # theta_dot just past hi
    x[1, 10] = -1.0 - 2.0 ** -20                    # twice the tolerance past lo
    x[2, 5] = 1.0                                    # psi: checked in the G-net, so near
    assert env.near_bound(x).tolist() == [True, False, True]
    env.checked["G"][:] = False
    assert env.near_bound(x).tolist() == [True, False, False]
    assert env.near_bound(x[0]).shape == (1,)


def test_outside_flags_a_checked_input_past_either_bound_and_a_non_finite_state():
    """outside / outside_inputs on chosen states: the box is closed (on a bound is inside, the next
    float32 past it outside) on either side, only checked inputs count (the a-net's psi), a NaN or an
    infinity is outside; bounds32 rounds lo down and hi up to float32."""
    env = _box(-0.3, 0.7)
    lo, hi = env.bounds32["G"][0][0], env.bounds32["G"][1][0]
    assert lo <= -0.3 and hi >= 0.7 and np.float32(lo) == lo and np.float32(hi) == hi
    # the float32 next to each bound, outward: the largest not above lo, the smallest not below hi
    assert float(np.nextafter(np.float32(lo), np.float32(1))) > -0.3 and float(np.nextafter(np.float32(hi), np.float32(-1))) < 0.7
    assert _box(-0.25, 0.5).bounds32["G"] == ([-0.25] * 3, [0.5] * 3)       # float32 already: kept
    for v in (-0.7, 0.1, 0.3, -0.3):            # float32(v) above v (-0.7, 0.1) and below it (0.3, -0.3)
        (lo_v,), (hi_v,) = (b[:1] for b in _box(v, v).bounds32["G"])
        assert lo_v <= v < float(np.nextafter(np.float32(lo_v), np.float32(np.inf))), v
        assert hi_v >= v > float(np.nextafter(np.float32(hi_v), np.float32(-np.inf))), v
    x = np.zeros((9, 12))
    x[1, 3], x[2, 3] = lo, hi                                       # phi on its bounds: inside
    x[3, 3] = float(np.nextafter(np.float32(lo), np.float32(-1)))   # one float32 under lo
    x[4, 3] = float(np.nextafter(np.float32(hi), np.float32(1)))    # one over hi
    x[5, 10] = 2.0                                                   # theta_dot: an a-net input only
    x[6, 3] = np.nan
    x[7, 9] = -np.inf
    psi_only = _box(-0.3, 0.7)
    psi_only.checked["G"][:] = False
    x[8, 5] = 5.0                                                    # psi: unchecked for the a-net
    assert env.outside(x).tolist() == [False, False, False, True, True, True, True, True, True]
    assert psi_only.outside(x).tolist() == [False, False, False, True, True, True, True, True, False]
    o = env.outside_inputs(x)
    assert o["a"].shape == (9, 6) and o["G"].shape == (9, 3)
    assert o["G"][3].tolist() == [True, False, False] and o["a"][3].tolist() == [True] + [False] * 5
    assert o["a"][5].tolist() == [False] * 4 + [True, False] and not o["G"][5].any()
    assert o["G"][8].tolist() == [False, False, True] and not o["a"][8].any()
    assert env.outside(x[4]).tolist() == [True]                     # one state: a batch of one
