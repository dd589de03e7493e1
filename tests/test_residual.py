"""The residual PDP (issue 25): nets that learn what the nominal model gets wrong about a vehicle,
from that vehicle's measured flights, fly it better than the nominal SMC, and export to C that is
bit-exact on the host and on the M4F."""
from __future__ import annotations

import json

import numpy as np
import pytest

from tiltctl.control.smc import SMC
from tiltctl.learning import dataset, modeldir, nets, residual, training
from tiltctl.vehicle import model, sim, trajectory, vehicles
from tiltctl.vehicle.params import NOMINAL
from tiltctl.vehicle.plant import Challenges

PAPER = vehicles.named("paper")


@pytest.fixture(scope="module")
def paper_data():
    """The nominal SMC's envelope flights on the paper's vehicle, without challenges (6 x 10 s)."""
    design = dataset.EnvelopeDesign(flights=6, duration=10.0, draw_seed=2000, challenged_every=0, corners=0)
    return dataset.collect_envelope(SMC(), design, vehicle=PAPER)


@pytest.fixture(scope="module")
def residual_dir(paper_data, tmp_path_factory):
    out = tmp_path_factory.mktemp("residual") / "pdp-mlp-residual"
    m = training.train_pdp("mlp", paper_data, out, targets="residual", progress=False, max_epochs=300, patience=300)
    return out, m


def _m5(ctrl, duration=10.0):
    r = sim.simulate(ctrl, [trajectory.maneuver(5)], [1], duration, Challenges(vehicle=PAPER), log_every=10 ** 9)[0][0]
    return r.tt_mae, r.diverged


def test_an_untrained_residual_is_the_nominal_model():
    """Zero output layers: a = a_nom + 0, G = G_nom + 0, so before training the residual PDP is the
    nominal SMC's own model (to float64 rounding: CasADi simplifies the two graphs differently)."""
    from tiltctl.learning.casadi_nets import SymbolicPDPSource
    net_a, net_g = nets.make_pdp("mlp", "a", "wrap", residual=True), nets.make_pdp("mlp", "G", "wrap", residual=True)
    x = np.zeros((5, 12))
    x[:, 3:6] = np.random.default_rng(0).uniform(-0.5, 0.5, (5, 3))
    x[:, 9:12] = np.random.default_rng(1).uniform(-1, 1, (5, 3))
    a, g = SymbolicPDPSource(net_a, net_g, base=NOMINAL).affine(x)
    a_nom, g_nom = model.affine(x)
    assert np.allclose(a, a_nom, rtol=1e-12, atol=1e-12) and np.allclose(g, g_nom, rtol=1e-12, atol=1e-12)


def test_residual_nets_are_small():
    for arch in nets.ARCHS:
        small = {w: nets.count_params(nets.make_pdp(arch, w, "wrap", residual=True)) for w in "aG"}
        full = {w: nets.count_params(nets.make_pdp(arch, w, "wrap")) for w in "aG"}
        assert small["a"] < full["a"] and small["G"] < full["G"] / 5, (arch, small, full)


def test_the_residual_learns_the_vehicle_and_flies_it_better_than_the_nominal_smc(residual_dir):
    """Trained on what the paper's vehicle measured, the residual PDP explains its accelerations far
    better than the nominal model and flies the test maneuver on it below the nominal SMC, winning back
    at least half of what the nominal SMC loses against the oracle, and near the oracle. (Seen failing:
    trained with targets="labels" the nets copy the nominal model and fly at 1.00x the nominal SMC.)"""
    from tiltctl.app.controllers import neural_source
    out, m = residual_dir
    acc, base = m["mae"]["accel"]["test"]["mae_norm"], m["mae"]["base_model"]["accel"]["test"]["mae_norm"]
    assert acc < 0.25 * base, (acc, base)
    nominal, d_nom = _m5(SMC())
    oracle, _ = _m5(SMC(params=PAPER.params))
    learned, d_res = _m5(SMC(source=neural_source(out)))
    assert not d_nom and not d_res
    assert oracle < nominal and learned < nominal - 0.5 * (nominal - oracle), (learned, nominal, oracle)
    assert learned < 1.5 * oracle, (learned, nominal, oracle)


def test_model_json_records_the_base_and_a_bad_base_is_refused(residual_dir, tmp_path):
    import shutil
    out, _ = residual_dir
    meta = json.loads((out / "model.json").read_text())
    assert residual.base_params(meta) == NOMINAL and meta["vehicle"]["name"] == "paper"
    net_a, net_g, meta2 = modeldir.load_pdp(out)
    assert getattr(net_a, "residual") and nets.count_params(net_g) == meta["params"]["G"]
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    meta["residual"] = {"base": {"m": 1.0, "wings": 2}}
    (bad / "model.json").write_text(json.dumps(meta))
    with pytest.raises(modeldir.ModelDirError, match="residual.base"):
        modeldir.load_pdp(bad)


def test_actuation_error_flights_are_left_out_of_the_residual_targets(paper_data):
    """v is computed from the logged commands; flights with actuation errors applied others."""
    ds = dataset.Dataset(dict(paper_data.arrays), dict(paper_data.meta, challenged_flights=[1, 2],
                                                       challenges=["actuation-error"]))
    raw = {s: ds.splits[s] for s in training.SPLITS}
    kept = training._without_actuation_errors(ds, raw)
    assert not np.isin(kept["train"]["maneuver"], [1, 2]).any()
    assert len(kept["train"]["x"]) < len(raw["train"]["x"])
    every = dataset.Dataset(dict(paper_data.arrays), dict(paper_data.meta, challenges=["actuation-error"],
                                                          challenged_flights=list(range(1, 7))))
    with pytest.raises(ValueError, match="every flight flew with actuation errors"):
        training.train_pdp("mlp", every, targets="residual", progress=False, quick=True)
    # a paper-design set collected with actuation errors lists no challenged flights: all of them flew so
    paper = dataset.Dataset(dict(paper_data.arrays), {**{k: v for k, v in paper_data.meta.items()
                                                          if k != "challenged_flights"},
                                                       "challenges": ["actuation-error"]})
    with pytest.raises(ValueError, match="every flight of the data set flew with actuation errors"):
        training.train_pdp("mlp", paper, targets="residual", progress=False, quick=True)


def test_train_defaults_to_the_residual_on_a_vehicle_s_data(paper_data, tmp_path):
    from tiltctl.app.cli import main
    data = dataset.save(paper_data, tmp_path / "data")
    out = tmp_path / "model"
    assert main(["train", "pdp", "--arch", "mlp", "--data", str(data), "--out", str(out), "--quick",
                 "--no-progress"]) == 0
    meta = json.loads((out / "model.json").read_text())
    assert meta["config"]["targets"] == "residual" and "residual" in meta


@pytest.fixture(scope="module")
def residual_gen(residual_dir, tmp_path_factory):
    from tiltctl.app import export
    gen = tmp_path_factory.mktemp("gen") / "residual"
    export.export(residual_dir[0], gen)
    return gen


def test_the_residual_c_compiles_the_base_model_beside_the_nets(residual_gen):
    man = json.loads((residual_gen / "manifest.json").read_text())
    assert "tilt_model_affine.c" in man["c_sources"] and "tilt_nn_pdp_a.c" in man["c_sources"]
    text = (residual_gen / "tilt_ctl_model.c").read_text()
    assert "tilt_model_affine(x12, a, g_colmajor)" in text and "a[i] += da[i]" in text
    assert "#define TILT_CTL_RESIDUAL 1" in (residual_gen / "tilt_ctl_model.h").read_text()


@pytest.mark.parametrize("target", ["host", "m4f"])
def test_the_residual_c_is_bit_exact_with_sil(residual_gen, residual_dir, target, tmp_path):
    """SIL (against the Python design of the same model), then the firmware on the host pty (clang)
    and on QEMU's Cortex-M4F: every command bit for bit with SIL, on the vehicle."""
    from tiltctl.app import hil_run
    flight = hil_run.Flight(trajectory.maneuver(5), duration=0.4, challenges=Challenges(vehicle=PAPER))
    sil = hil_run.run(hil_run.HilSpec(target="sil", flight=flight, keep_result=True,
                                      controller=hil_run.ControllerArtefact(gen=residual_gen,
                                                                            mil_model=residual_dir[0])),
                      progress_print=False)
    assert sil["exit_status"] == 0, sil["verdict"]
    r = hil_run.run(hil_run.HilSpec(target=target, flight=flight, tlog=tmp_path / "link.tlog",
                                    controller=hil_run.ControllerArtefact(gen=residual_gen)), progress_print=False)
    assert r["exit_status"] == 0 and r["bit_exact"] is True and r["mismatches"] == 0, r["verdict"]
    assert r["steps"] == 400
