"""The vehicle as an input (tiltctl/vehicle/vehicles.py, --vehicle): files, names, families, and every
command that flies a plant flying it, with the controller's model left nominal."""
import json

import numpy as np
import pytest
from cli_support import Ran

from tiltctl.app import cli
from tiltctl.learning import dataset
from tiltctl.vehicle import sim, trajectory, vehicles
from tiltctl.vehicle.params import NOMINAL, VehicleParams, challenged
from tiltctl.vehicle.plant import Challenges, Plant

@pytest.fixture
def run(capsys):
    """The command in this process (as `tiltctl ARGS` would run it): exit status, stdout, stderr."""
    def call(*args):
        capsys.readouterr()
        code = cli.main([str(a) for a in args])
        out = capsys.readouterr()
        assert "Traceback" not in out.err, out.err
        return Ran(code, out.out, out.err)
    return call


def test_a_vehicle_file_round_trips(tmp_path):
    v = vehicles.Vehicle("heavy", NOMINAL.replace(m=1.3, Izz=0.02, e=-0.01, layout="x"), "test")
    path = vehicles.write(v, tmp_path / "heavy.json")
    back = vehicles.load(path)
    assert back.params == v.params and back.name == "heavy"
    # a partial file: the rest nominal; a Vehicle.record() is read back too
    (tmp_path / "part.json").write_text('{"m": 1.2}')
    assert vehicles.load(tmp_path / "part.json").params == NOMINAL.replace(m=1.2)
    (tmp_path / "rec.json").write_text(json.dumps(v.record()))
    assert vehicles.load(tmp_path / "rec.json").params == v.params


@pytest.mark.parametrize("text,field", [('{"mass": 1.0}', "'mass'"), ('{"m": -1}', "'m'"), ('{"m": "1"}', "'m'"),
                                        ('{"Ixx": 0}', "'Ixx'"), ('{"e": NaN}', "'e'"), ('{"layout": "h"}', "'layout'"),
                                        ('{"kf": true}', "'kf'"), ('[1, 2]', "JSON object"), ('{"m": ', "JSON")])
def test_bad_vehicle_files_exit_2_naming_the_field(tmp_path, text, field, run):
    f = tmp_path / "bad.json"
    f.write_text(text)
    proc = run("simulate", "--duration", "0.01", "--vehicle", str(f))
    assert proc.returncode == 2, proc.stderr
    assert field in proc.stderr and str(f) in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_a_missing_file_or_unknown_name_exits_2(tmp_path, run):
    for arg in (str(tmp_path / "none.json"), "papr"):
        proc = run("simulate", "--duration", "0.01", "--vehicle", arg)
        assert proc.returncode == 2 and arg in proc.stderr


def test_named_vehicles_are_the_papers_changes_at_a_scale():
    assert vehicles.named("nominal").params == NOMINAL
    assert vehicles.named("paper").params == challenged(NOMINAL)
    assert vehicles.named("paper-x0").params == NOMINAL
    two = vehicles.named("paper-x2").params
    full = challenged(NOMINAL)
    for f in VehicleParams.VECTOR_FIELDS:
        assert getattr(two, f) == pytest.approx(2 * getattr(full, f) - getattr(NOMINAL, f), rel=1e-12)


def test_a_family_is_seeded_and_within_its_spread():
    fam = vehicles.family(20, 20.0, seed=3)
    assert [v.params for v in fam] == [v.params for v in vehicles.family(20, 20.0, seed=3)]
    assert fam[:5] == vehicles.family(5, 20.0, seed=3)             # vehicle k does not depend on n
    assert fam[0].params != vehicles.family(1, 20.0, seed=4)[0].params
    for v in fam:
        for f in vehicles.SPREAD_FIELDS:
            assert abs(getattr(v.params, f) / getattr(NOMINAL, f) - 1) <= 0.2
        assert abs(v.params.e) <= 0.2 * NOMINAL.l
    assert len({v.params.m for v in fam}) == 20
    with pytest.raises(vehicles.VehicleError):
        vehicles.family(0, 10.0)


def test_the_plant_flies_the_vehicle_and_the_challenges_act_on_it():
    heavy = vehicles.Vehicle("heavy", NOMINAL.replace(m=1.2), "test")
    assert Plant(Challenges(vehicle=heavy), [1]).params == heavy.params
    assert Plant(Challenges(), [1]).params == NOMINAL
    # the params challenge is the paper's change of the nominal vehicle: on a vehicle it stays off
    both = Challenges.parse(None, all_on=True, vehicle=heavy)
    assert Plant(both, [1]).params == heavy.params and "params" not in both.names and both.wind


def test_on_another_vehicle_the_nominal_smc_loses_and_the_oracle_wins_it_back():
    """The room a learned model has: on twice the paper's parameter errors the nominal-model SMC tracks
    worse than on the nominal vehicle, and the SMC told the vehicle's parameters tracks better than the
    nominal SMC. (At the paper's own errors the default K_z of 8 already holds this 2 s flight within
    1.2x.)"""
    from tiltctl.control.smc import SMC
    paper = vehicles.named("paper-x2")
    traj = [trajectory.maneuver(5)]
    nom, _ = sim.simulate(SMC(), traj, [1], 2.0, Challenges(), log_every=10 ** 9)
    mis, _ = sim.simulate(SMC(), traj, [1], 2.0, Challenges(vehicle=paper), log_every=10 ** 9)
    orc, _ = sim.simulate(SMC(params=paper.params), traj, [1], 2.0, Challenges(vehicle=paper), log_every=10 ** 9)
    assert mis[0].tt_mae > 1.2 * nom[0].tt_mae
    assert orc[0].tt_mae < 0.9 * mis[0].tt_mae


def test_simulate_reports_the_vehicle_and_the_oracle(run):
    proc = run("simulate", "--duration", "0.5", "--vehicle", "paper", "--model-params", "paper", "--json", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.splitlines()[-1])
    assert out["vehicle"]["name"] == "paper" and out["model_params"]["params"]["m"] == pytest.approx(1.05)
    proc = run("simulate", "--duration", "0.5", "--controller", "direct", "--model-params", "paper")
    assert proc.returncode == 2 and "--model-params" in proc.stderr


def test_collect_records_the_vehicle_and_training_defaults_to_what_was_measured(tmp_path, run):
    data = tmp_path / "data"
    proc = run("collect", "--flights", "3", "--duration", "1", "--vehicle", "paper-x2", "--challenged-every", "0",
               "--out", str(data), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    ds = dataset.load(data)
    assert ds.meta["vehicle"]["name"] == "paper-x2" and dataset.from_vehicle(ds.meta)
    assert ds.meta["vehicle"]["params"] == vehicles.named("paper-x2").params.to_dict()
    # what the vehicle measured is not what the nominal model labels
    a_g = ds.arrays["a"] + np.einsum("nkj,nj->nk", ds.arrays["G"], ds.arrays["v"])
    assert np.abs(a_g - ds.arrays["xbar_ddot"]).max() > 0.1
    model = tmp_path / "model"
    proc = run("train", "pdp", "--arch", "mlp", "--data", str(data), "--out", str(model), "--quick", "--max-epochs", "2", "--json",
               "--no-progress")
    assert proc.returncode == 0, proc.stderr
    meta = json.loads((model / "model.json").read_text())
    assert meta["config"]["targets"] == "residual" and meta["vehicle"]["name"] == "paper-x2" and "residual" in meta


def test_log_flights_on_a_vehicle_write_every_format_and_train_as_unknown(tmp_path, run):
    out = tmp_path / "logs"
    proc = run("log-flights", "--vehicle", "paper", "--flights", "2", "--duration", "2", "--format", "tlog,ulg,bin",
               "--out", str(out), "--json", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == [f"flight_00{i}.{f}" for i in (1, 2) for f in ("bin", "tlog", "ulg")]
    model = tmp_path / "model"
    proc = run("train", "pdp", "--arch", "mlp", "--logs", str(out / "flight_001.ulg"), str(out / "flight_002.bin"),
               "--out", str(model), "--quick", "--max-epochs", "2", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert json.loads((model / "model.json").read_text())["vehicle"] == "unknown"
    assert run("log-flights", "--format", "csv", "--out", str(out)).returncode == 2


def test_evaluate_flies_the_vehicles_with_an_oracle_each(tmp_path, run):
    proc = run("evaluate", "--n", "2", "--duration", "1", "--model", "x=" + str(tmp_path), "--no-progress")
    assert proc.returncode == 2          # not a model directory: the flags are checked first
    ctl = tmp_path / "ctl.json"
    ctl.write_text(json.dumps({"groups": [{"name": "exact", "models": {}}], "vehicles": ["paper"]}))
    proc = run("evaluate", "--controllers", str(ctl), "--n", "2", "--duration", "1", "--plant", "nominal",
               "--vehicles", "2", "--spread", "10", "--json", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.splitlines()[-1])
    assert [v["name"] for v in out["vehicles"]] == ["paper", "family0-0", "family0-1"]
    rows = {(r["plant"], r["controller"]): r for r in out["table"]}
    assert rows[("paper nominal", "oracle")]["n"] == 2
    assert rows[("paper nominal", "smc")]["median_ratio_to_oracle"] > 1.0
    pooled = {r["controller"]: r for r in out["pooled"]}
    assert pooled["smc"]["n"] == 6 and pooled["oracle"]["n"] == 6
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"groups": [{"name": "exact", "models": {}}], "vehicles": ["nope"]}))
    proc = run("evaluate", "--controllers", str(bad), "--n", "1", "--duration", "1")
    assert proc.returncode == 2 and "vehicles[0]" in proc.stderr


def test_sweep_records_the_vehicle(tmp_path, run):
    out = tmp_path / "s.parquet"
    proc = run("sweep", "--seeds", "2", "--duration", "0.5", "--vehicle", "paper", "--challenge", "none",
               "--out", str(out), "--json", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    from tiltctl.app.sweep.results import read_results
    rows, meta = read_results(out)
    assert meta["vehicle"]["name"] == "paper" and len(rows) == 2


def test_identify_learns_the_vehicle_from_its_flights_and_beats_the_nominal_smc(tmp_path, run):
    """The learning route that pays: the nominal SMC's own flights on the paper's vehicle identify its
    parameters (every ratio that acts, to 0.1 %), and the SMC told them tracks that vehicle better
    than the nominal-model SMC, as the oracle does. Seen failing with the nominal model's labels
    (a + G v) fitted in place of the measured accelerations."""
    data, fitted = tmp_path / "data", tmp_path / "fitted.json"
    assert run("collect", "--flights", "4", "--duration", "5", "--vehicle", "paper", "--out", data,
               "--no-progress").returncode == 0
    proc = run("identify", "--data", data, "--out", fitted, "--truth", "paper", "--json")
    assert proc.returncode == 0, proc.stderr
    got, truth = vehicles.load(fitted).params, vehicles.named("paper").params
    for num, den in (("kf", "m"), ("km", "Izz"), ("kf", "Ixx"), ("kf", "Iyy")):
        assert getattr(got, num) / getattr(got, den) == pytest.approx(getattr(truth, num) / getattr(truth, den), rel=1e-3)
    assert got.e == pytest.approx(truth.e, abs=1e-4)
    out = {}
    for label, extra in (("nominal", []), ("identified", ["--model-params", fitted])):
        # 10 s: the start from rest, law-limited and alike for every model, is 3 s's largest part
        proc = run("simulate", "--duration", "10", "--vehicle", "paper", *extra, "--json", "--no-progress")
        out[label] = json.loads(proc.stdout.splitlines()[-1])["tt_mae"]
    assert out["identified"] < 0.8 * out["nominal"], out
    assert run("export", "--model", data, "--model-params", fitted).returncode == 2     # --exact only


def test_evaluate_flies_identified_parameters_beside_the_oracle(tmp_path, run):
    """--model-params NAME=FILE|NAME: the exact SMC told those parameters flies beside the nominal
    SMC and the oracle; told the vehicle's own, it is the oracle flight for flight."""
    proc = run("evaluate", "--model-params", "told=paper", "--vehicle", "paper", "--n", "2", "--duration", "1",
               "--plant", "nominal", "--json", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.splitlines()[-1])
    rows = {r["controller"]: r for r in out["table"]}
    assert set(rows) == {"smc", "told", "oracle"}
    assert rows["told"]["median_ratio_to_oracle"] == 1.0 and rows["told"]["median_tt_mae"] == rows["oracle"]["median_tt_mae"]
    assert run("evaluate", "--model-params", "oracle=paper", "--n", "1", "--duration", "1").returncode == 2


def test_collect_challenged_every_0_flies_no_challenged_flight(tmp_path, run):
    """--challenged-every 0: every flight on the vehicle without challenges (what identify learns
    from); negative or with --design paper: exit 2."""
    out = tmp_path / "d"
    assert run("collect", "--flights", "3", "--duration", "1", "--vehicle", "paper", "--challenged-every", "0",
               "--out", out, "--no-progress").returncode == 0
    assert dataset.load(out).meta["challenged_flights"] == []
    assert run("collect", "--challenged-every", "-1", "--out", out).returncode == 2
    assert run("collect", "--design", "paper", "--challenged-every", "0", "--out", out).returncode == 2
