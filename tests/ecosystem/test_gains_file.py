"""Gains without retraining (issue 17): `tiltctl simulate --gains` and `tiltctl export --gains` read the
same checked JSON file; the exported C flies like the simulation of the same gains."""
import hashlib
import json

import pytest

from tiltctl.app import cli
from tiltctl.control import gains_file
from tiltctl.control.smc import Gains

# Softer than the defaults on every axis (still converging on the challenged plant): a different flight.
TUNED = {"lambda": [1.2, 1.2, 1.1, 18, 18, 8], "K": [2.0, 2.0, 4.5, 150, 150, 40], "sigma": [40, 40, 25, 3, 3, 2]}
FLIGHT = ["--duration", "2", "--challenged", "--seed", "1", "--no-progress", "--json"]


def run_json(argv, capsys) -> dict:
    code = cli.main(argv)
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out.strip().splitlines()[-1])


def test_the_file_format_round_trips_and_the_defaults_are_the_controllers():
    g, w_max, slew = gains_file.parse(json.loads(gains_file.dumps(Gains())))
    assert g == Gains() and w_max is None
    g, w_max, slew = gains_file.parse({**TUNED, "w_max": 1100})
    assert g.lam == tuple(float(v) for v in TUNED["lambda"]) and w_max == 1100.0


@pytest.mark.parametrize("obj, field", [
    ({**TUNED, "lambda": [1, 2, 3]}, "'lambda'"),                         # not 6 numbers
    ({**TUNED, "K": [2, 2, 5, 170, "170", 45]}, "'K'"),                    # a string
    ({**TUNED, "sigma": [50, 50, 30, 3, 3, -2]}, "psi = -2"),              # not > 0, axis named
    ({"lambda": TUNED["lambda"], "K": TUNED["K"]}, "'sigma': missing"),
    ({**TUNED, "kappa": 1}, "unknown field 'kappa'"),
    ({**TUNED, "w_max": 100}, "'w_max'"),                                  # cannot hold a hover
    ({**TUNED, "w_max": 5000}, "'w_max'"),                                 # beyond the rotor limit
    ({**TUNED, "lambda": [1.5, 1.5, 1.3, 22, 22, True]}, "'lambda'"),     # a JSON bool is not a number
    ({**TUNED, "slew_dps": -150}, "'slew_dps'"),                           # a negative slew rate
    ({**TUNED, "slew_dps": "fast"}, "'slew_dps'"),
])
@pytest.mark.parametrize("command", ["simulate", "export"])
def test_a_bad_gains_file_is_one_line_naming_the_field_and_exit_2(tmp_path, capsys, obj, field, command):
    f = tmp_path / "gains.json"
    f.write_text(json.dumps(obj))
    argv = (["simulate", "--duration", "0.01"] if command == "simulate" else
            ["export", "--exact", "--out", str(tmp_path / "gen")]) + ["--gains", str(f), "--no-progress"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(f) in err and field in err, err
    assert not (tmp_path / "gen").exists()         # nothing exported from a bad file


def test_not_json_and_a_direct_controller_are_refused(tmp_path, capsys):
    f = tmp_path / "gains.json"
    f.write_text("{lambda: 1")
    assert cli.main(["simulate", "--gains", str(f), "--duration", "0.01", "--no-progress"]) == 2
    assert "not JSON" in capsys.readouterr().err
    f.write_text(json.dumps(TUNED))
    assert cli.main(["simulate", "--controller", "direct", "--gains", str(f), "--duration", "0.01"]) == 2
    assert "--gains applies to" in capsys.readouterr().err


def test_exported_gains_are_in_the_manifest_and_the_banner_hash(tmp_path, capsys):
    f = tmp_path / "gains.json"
    f.write_text(json.dumps({**TUNED, "w_max": 1150}))
    default = run_json(["export", "--exact", "--out", str(tmp_path / "default"), "--json"], capsys)["manifest"]
    tuned = run_json(["export", "--exact", "--out", str(tmp_path / "tuned"), "--gains", str(f), "--json"],
                     capsys)["manifest"]
    assert tuned["gains"] == {"lam": [float(v) for v in TUNED["lambda"]], "K": [float(v) for v in TUNED["K"]],
                              "sigma": [float(v) for v in TUNED["sigma"]]}
    assert tuned["params"]["w_max"] == 1150 and default["params"]["w_max"] == 1200
    assert tuned["gains_file"]["sha256"] == gains_file.load(f).sha256 and tuned["gains_file"]["w_max"] == 1150
    assert gains_file.load(f).sha256 == hashlib.sha256(f.read_bytes()).hexdigest()    # the bytes as read
    assert "gains_file" not in default
    assert tuned["spec_sha256"] != default["spec_sha256"]
    model_h = (tmp_path / "tuned" / "tilt_ctl_model.h").read_text()
    assert f"spec sha256: {tuned['spec_sha256']}" in model_h
    assert f"spec sha256: {tuned['spec_sha256']}" in (tmp_path / "tuned" / "CMakeLists.txt").read_text()
    law_banner = [(tmp_path / d / "tilt_smc_law.c").read_text().split("*/")[0] for d in ("default", "tuned")]
    assert law_banner[0] != law_banner[1]
    on_disk = json.loads((tmp_path / "tuned" / "manifest.json").read_text())
    assert on_disk["gains"] == tuned["gains"] and on_disk["spec_sha256"] == tuned["spec_sha256"]


def test_changed_gains_fly_the_same_in_sil_as_in_simulate(tmp_path, capsys):
    """SIL of `export --gains` within 1 % TT-MAE of `simulate --gains` (the issue's bar), while the
    default gains fly measurably differently (so gains that were silently dropped fail this test)."""
    f = tmp_path / "gains.json"
    f.write_text(json.dumps(TUNED))
    gen = tmp_path / "gen"
    run_json(["export", "--exact", "--out", str(gen), "--gains", str(f), "--json"], capsys)
    sil = run_json(["hil", "--target", "sil", "--gen", str(gen), *FLIGHT], capsys)["tt_mae"]
    mil = run_json(["simulate", "--controller", "smc", "--gains", str(f), *FLIGHT], capsys)["tt_mae"]
    mil_default = run_json(["simulate", "--controller", "smc", *FLIGHT], capsys)["tt_mae"]
    print(f"[TT-MAE: SIL tuned {sil:.6g}, MIL tuned {mil:.6g}, MIL default {mil_default:.6g}]")
    assert abs(sil - mil) <= 0.01 * mil
    assert abs(mil_default - mil) > 0.05 * mil


def test_the_slew_rate_of_the_file_is_flown_and_compiled_in(tmp_path, capsys):
    """slew_dps: 0 is the paper's law; simulate flies it and export compiles it (manifest, spec hash)."""
    g, w_max, slew = gains_file.parse({**TUNED, "slew_dps": 0})
    assert slew == 0.0
    f = tmp_path / "gains.json"
    f.write_text(gains_file.dumps(Gains(), slew_dps=0))
    default = run_json(["export", "--exact", "--out", str(tmp_path / "default"), "--json"], capsys)["manifest"]
    paper = run_json(["export", "--exact", "--out", str(tmp_path / "paper"), "--gains", str(f), "--json"],
                     capsys)["manifest"]
    assert paper["gains_file"]["slew_dps"] == 0 and paper["spec_sha256"] != default["spec_sha256"]
    assert json.dumps(paper).count('"slew_dps": 0') >= 2          # the spec's own record too, not only the file's
    fly = ["simulate", "--duration", "1", "--no-progress", "--json"]
    slewed, unlimited = run_json(fly, capsys), run_json(fly + ["--gains", str(f)], capsys)
    assert slewed["tt_mae"] != unlimited["tt_mae"] and unlimited["gains_file"]["slew_dps"] == 0
