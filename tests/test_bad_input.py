"""Bad input on the Python side: every command names what is wrong and what to do, exits 2, prints no
traceback; an interrupted write leaves no corrupt output behind."""
import json
import os
import sys

import numpy as np
import pytest
from cli_support import run_in_process, run_process

from tiltctl.learning import dataset

def run(*args, env=None):
    """`tiltctl ARGS`: in this process (the command's own main: its exit status, what it printed; an
    exception it lets through fails the test), or as a process of its own under ``env``."""
    if env is not None:
        proc = run_process(args, env=env)
        assert "Traceback" not in proc.stderr, proc.stderr
        return proc
    return run_in_process(args)


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    """A small real data set (the paper's design, 4 s per maneuver), collected through the command."""
    out = tmp_path_factory.mktemp("data")
    proc = run("collect", "--design", "paper", "--out", str(out), "--duration", "4", "--no-progress", "--json")
    assert proc.returncode == 0, proc.stderr
    return out


def test_collect_envelope_design_splits_by_flight(tmp_path):
    """The default design: random envelope flights, every other one challenged, whole flights per split."""
    proc = run("collect", "--out", str(tmp_path), "--flights", "10", "--duration", "1", "--no-progress", "--json")
    assert proc.returncode == 0, proc.stderr
    ds = dataset.load(tmp_path)
    assert ds.meta["design"]["kind"] == "envelope" and len(ds.arrays["t"]) == 10 * 10
    assert ds.meta["challenged_flights"] == [2, 4, 6, 8, 10]
    assert ds.meta["corner_flights"] == [1, 2] and ds.meta["design"]["corners"] == 2
    # the corner flights' references are the corner's: |rate| of each axis = top amplitude x top frequency
    top = np.array([5, 5, 5, np.radians(30), np.radians(30), np.radians(360)]) * 0.5
    for f in (1, 2):
        rate0 = ds.arrays["xd_dot"][(ds.arrays["maneuver"] == f) & (ds.arrays["t"] == 0)][0]
        np.testing.assert_allclose(np.abs(rate0), top, rtol=1e-12)
    rate0 = ds.arrays["xd_dot"][(ds.arrays["maneuver"] == 3) & (ds.arrays["t"] == 0)][0]
    assert (np.abs(rate0) < top).all()
    per_split = {s: set(np.unique(ds.splits[s]["maneuver"])) for s in ("train", "validation", "test")}
    assert [len(per_split[s]) for s in ("train", "validation", "test")] == [8, 1, 1]
    assert set.union(*per_split.values()) == set(range(1, 11))
    amps = {tuple(np.round(ds.arrays["xd"][ds.arrays["maneuver"] == f][5], 6)) for f in range(1, 11)}
    assert len(amps) == 10                                  # ten different trajectories
    nominal = np.isin(ds.arrays["maneuver"], [1, 3, 5, 7, 9])   # the truth is the nominal model there only
    pred = ds.arrays["a"] + np.einsum("nij,nj->ni", ds.arrays["G"], ds.arrays["v"])
    np.testing.assert_allclose(ds.arrays["xbar_ddot"][nominal], pred[nominal], atol=1e-8)
    assert np.abs(ds.arrays["xbar_ddot"][~nominal] - pred[~nominal]).max() > 0.1
    bad = run("collect", "--out", str(tmp_path / "x"), "--challenged", "--no-progress")
    assert bad.returncode == 2 and "--design paper" in bad.stderr
    for argv, msg in ((["--corners", "9"], "--corners: expected 0 to the 8 training flights of --flights 10, found 9"),
                      (["--corners", "-1"], "--corners: expected 0 to the 8"),
                      (["--design", "paper", "--corners", "1"], "--corners")):
        bad = run("collect", "--out", str(tmp_path / "y"), "--flights", "10", *argv, "--no-progress") \
            if argv[0] != "--design" else run("collect", "--out", str(tmp_path / "y"), *argv, "--no-progress")
        assert bad.returncode == 2 and msg in bad.stderr, (argv, bad.stderr)
        assert not (tmp_path / "y").exists()


def test_collect_writes_a_versioned_set(tiny_data):
    ds = dataset.load(tiny_data)
    assert ds.meta["format_version"] == dataset.FORMAT_VERSION
    assert len(ds.arrays["t"]) == 5 * 40
    assert set(ds.splits) == {"train", "validation", "test"}
    assert len(ds.splits["train"]["t"]) == 3 * 40
    np.testing.assert_allclose(ds.arrays["xbar_ddot"],
                               ds.arrays["a"] + np.einsum("nij,nj->ni", ds.arrays["G"], ds.arrays["v"]), atol=1e-8)


def test_data_set_of_another_version_or_with_missing_fields(tiny_data, tmp_path):
    bad = tmp_path / "old"
    bad.mkdir()
    meta = json.loads((tiny_data / "dataset.json").read_text())
    meta["format_version"] = 0
    (bad / "dataset.json").write_text(json.dumps(meta))
    (bad / "dataset.npz").write_bytes((tiny_data / "dataset.npz").read_bytes())
    proc = run("train", "pdp", "--arch", "mlp", "--data", str(bad), "--quick")
    assert proc.returncode == 2 and "format version 0" in proc.stderr and "re-collect" in proc.stderr
    meta["format_version"] = dataset.FORMAT_VERSION
    (bad / "dataset.json").write_text(json.dumps(meta))
    with np.load(tiny_data / "dataset.npz") as z:
        arrays = {k: z[k] for k in z.files if k != "G"}
    np.savez(bad / "dataset.npz", **arrays)
    proc = run("train", "pdp", "--arch", "mlp", "--data", str(bad), "--quick")
    assert proc.returncode == 2 and "field(s) G missing" in proc.stderr
    (bad / "dataset.npz").write_bytes(b"not a zip file")
    proc = run("train", "pdp", "--arch", "mlp", "--data", str(bad), "--quick")
    assert proc.returncode == 2 and "cannot be read" in proc.stderr


def test_missing_data_and_model_dirs(tmp_path):
    proc = run("train", "pdp", "--arch", "lstm", "--data", str(tmp_path / "none"))
    assert proc.returncode == 2 and "tiltctl collect" in proc.stderr
    proc = run("simulate", "--controller", "neural-smc", "--net", "mlp", "--model", str(tmp_path / "none"))
    assert proc.returncode == 2 and str(tmp_path / "none") in proc.stderr
    proc = run("export", "--model", str(tmp_path / "none"))
    assert proc.returncode == 2 and "none" in proc.stderr
    proc = run("export")
    assert proc.returncode == 2 and "--model DIR is required" in proc.stderr


def test_corrupt_and_truncated_model_dirs(tiny_data, tmp_path):
    model = tmp_path / "m"
    proc = run("train", "pdp", "--arch", "mlp", "--data", str(tiny_data), "--out", str(model), "--quick",
               "--no-progress")
    assert proc.returncode == 0, proc.stderr
    proc = run("simulate", "--controller", "neural-smc", "--net", "mlp", "--model", str(model), "--duration", "0.5")
    assert proc.returncode == 0, proc.stderr
    # the directory says which net it holds: a --net that disagrees is an error, none is fine
    proc = run("simulate", "--controller", "neural-smc", "--net", "lstm", "--model", str(model), "--duration", "0.5")
    assert proc.returncode == 2 and "--net lstm disagrees" in proc.stderr and "mlp pdp model" in proc.stderr
    proc = run("simulate", "--controller", "neural-smc", "--model", str(model), "--duration", "0.5", "--json",
               "--no-progress")
    assert proc.returncode == 0 and json.loads(proc.stdout.splitlines()[-1])["net"] == "mlp"
    weights = [p for p in model.iterdir() if p.suffix == ".pt"]
    assert weights
    weights[0].write_bytes(weights[0].read_bytes()[:100])          # truncated
    proc = run("simulate", "--controller", "neural-smc", "--net", "mlp", "--model", str(model))
    assert proc.returncode == 2 and weights[0].name in proc.stderr
    (model / "model.json").write_text("{ not json")
    proc = run("simulate", "--controller", "neural-smc", "--net", "mlp", "--model", str(model))
    assert proc.returncode == 2 and "model.json" in proc.stderr


@pytest.mark.parametrize("args, message", [
    (["train", "pdp", "--arch", "transformer"], "mlp or lstm"),
    (["train", "direct", "--arch", "mlp", "--targets", "structured"], "--targets applies to train pdp"),
    (["train", "pdp", "--arch", "mlp", "--stateful"], "--stateful applies"),
    (["simulate", "--controller", "neural-smc", "--net", "transformer"], "neural-smc takes one of mlp, lstm"),
    (["simulate", "--servo-rate", "0"], "positive"),
    (["collect", "--log-dt", "abc"], "expected a number"),
    (["hil", "--target", "quantum"], "invalid choice"),
])
def test_bad_flag_values(args, message):
    proc = run(*args)
    assert proc.returncode == 2 and message in proc.stderr


def test_absent_cross_compiler_and_emulator(tmp_path):
    """With the cross tools off PATH the HIL commands say which tool is missing and how to get it;
    the target could not be built: exit status 3."""
    env = dict(os.environ)
    env["PATH"] = os.path.dirname(sys.executable) + os.pathsep + "/usr/bin/false-dir"
    proc = run("hil", "--target", "m4f", "--exact", "--duration", "0.1", env=env)
    assert proc.returncode == 3, proc.stderr
    assert "not found" in proc.stderr and ("gcc" in proc.stderr or "qemu" in proc.stderr or "make" in proc.stderr)


def test_interrupted_save_leaves_no_corrupt_data_set(tiny_data, tmp_path, monkeypatch):
    ds = dataset.load(tiny_data)
    out = tmp_path / "set"

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(KeyboardInterrupt):
        dataset.save(ds, out)
    assert not (out / "dataset.npz").exists() and not (out / "dataset.json").exists()


def test_train_pdp_inputs_selects_the_nets_input_mode(tiny_data, tmp_path):
    """`train pdp --inputs paper` gives the paper's nets (psi raw, the G-net's 11888 parameters),
    the default psi through sin and cos (12016); a direct controller takes no --inputs."""
    from tiltctl.learning.modeldir import read_meta
    from tiltctl.learning.nets import INPUT_MODES
    for mode, g_params in (("paper", 11888), (None, 12016)):
        out = tmp_path / f"m-{mode}"
        proc = run("train", "pdp", "--arch", "mlp", "--data", str(tiny_data), "--out", str(out), "--quick",
                   "--max-epochs", "2", "--no-progress", *(["--inputs", mode] if mode else []))
        assert proc.returncode == 0, proc.stderr
        meta = read_meta(out, "pdp")
        assert meta["input_mode"] == (mode or "wrap") and meta["params"]["G"] == g_params
    proc = run("train", "direct", "--arch", "mlp", "--data", str(tiny_data), "--inputs", "paper", "--quick")
    assert proc.returncode == 2 and "--inputs applies to train pdp only" in proc.stderr
    proc = run("train", "pdp", "--arch", "mlp", "--data", str(tiny_data), "--inputs", "raw")
    assert proc.returncode == 2 and "invalid choice" in proc.stderr
    proc = run("train", "--help")
    assert all(m in proc.stdout for m in INPUT_MODES)
