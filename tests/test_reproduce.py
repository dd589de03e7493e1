"""`tiltctl reproduce --quick`: the main job end to end (every stage, QEMU included) on short settings."""
import json
import re
import subprocess
import sys

import pytest

from tiltctl.app import report
from tiltctl.app.hil_run import SIL_BETA_ABS_MAX, SIL_TT_MAE_REL_MAX, SIL_W_REL_MAX
from tiltctl.app.reproduce import STAGE_NAMES
from tiltctl.app.report import reached
from tiltctl.app.reproduce_beyond import sample_flights
from tiltctl.learning import dataset
from tiltctl.learning.modeldir import read_meta

SECTIONS = ("Model in the loop", "Data set", "Plant dynamics predictors", "Neural SMC", "The negative result",
            "Training from flight logs", "Beyond the paper's trajectories", "Robustness envelope",
            "Divergence rate against the data set's size", "Learning the vehicle", "The learned model as a simulator",
            "Generated C in the loop", "Where the time goes")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    proc = subprocess.run([sys.executable, "-m", "tiltctl", "reproduce", "--quick", "--out", str(out),
                           "--json", "--no-progress"], capture_output=True, text=True)
    return out, proc


def test_every_stage_runs_and_the_report_has_every_section(quick_run):
    out, proc = quick_run
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    assert doc["failed"] == [] and doc["failed_checks"] == [] and doc["exit_status"] == 0
    assert doc["stages"] == STAGE_NAMES
    report = (out / "report.md").read_text()
    assert "FAILED" not in report
    for title in SECTIONS:
        assert f"## {title}" in report, title
    assert report.count("*Stage time:") == len(STAGE_NAMES)
    for png in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report):     # every figure the report shows exists
        assert (out / png).stat().st_size > 5_000, png


def test_the_report_states_its_verdicts_and_the_hil_levels_agree(quick_run):
    out, _ = quick_run
    report = (out / "report.md").read_text()
    results = json.loads((out / "results.json").read_text())
    # quick training cannot reach the paper's MAE: the report must say so, item by item, with the reason
    assert "**Not reached:**" in report and "--quick trains for at most 100 epochs" in report
    assert set(results["train_pdp"]["input_coverage"]) == {"validation", "test"}
    neural = results["neural_smc"]["controllers"]
    assert set(neural) >= {"exact SMC", "MLP PDP", "LSTM PDP"}
    assert len(neural["LSTM PDP"]["challenged"]) == 4                   # quick: seeds 1-4
    runs = results["codegen_hil"]["runs"]
    for label in ("nominal", "challenged"):
        assert runs[f"lstm_host_{label}"]["bit_exact"] and runs[f"lstm_m4f_{label}"]["bit_exact"]
        for board in ("m7", "f405"):                  # issue 15: every board, nominal and challenged, semihost
            r = runs[f"lstm_{board}_{label}"]
            assert r["bit_exact"] and r["mismatches"] == 0 and r["link"] == "semihost", (board, label)
    budget = results["codegen_hil"]["budget"]
    assert budget["steps"] == runs["lstm_m4f_nominal"]["steps"]          # the budget reuses that flight
    assert budget["step_instructions_max"] == runs["lstm_m4f_nominal"]["step_instructions_max"]
    # every board's budget checks the cycle estimate of its own flight's traced steps (issue 29)
    for board, b in results["codegen_hil"]["budgets"].items():
        assert b["unchecked"] == [] and b["step_cycles_estimate_max"] > b["step_instructions_max"], board
        assert any(c["name"] == "step_cycles_estimate_max" and c["ok"] for c in b["checks"]), board
        assert results["codegen_hil"]["board_profiles"][board]["target"] == board
    for name, prof in results["codegen_hil"]["profile"].items():       # where the step goes
        assert sum(prof["parts"].values()) == prof["total"] > 0, name
        assert f"| total (the median profiled step) |" in report and "m4f_step_profile.png" in report


@pytest.mark.parametrize("arch", ["mlp", "lstm"])
@pytest.mark.parametrize("label", ["nominal", "challenged"])
def test_sil_reproduces_mil_for_the_trained_pdps(quick_run, arch, label):
    """The C of each quick-trained PDP flies like its Python design: TT-MAE within 1 % of MIL's and
    every step's command within the stated bounds of the Python law at the inputs the C saw."""
    out, _ = quick_run
    r = json.loads((out / "results.json").read_text())["codegen_hil"]["runs"][f"{arch}_sil_{label}"]
    cd = r["command_difference"]
    print(f"[SIL vs MIL {arch} {label}: TT-MAE {r['tt_mae']:.6g} vs {r['mil_tt_mae']:.6g} "
          f"({100 * r['sil_vs_mil_tt_mae_rel']:.2g} %), w {cd['max_rel_w']:.2g}, beta {cd['max_abs_beta_rad']:.2g}]")
    assert r["bit_exact"] is None and r["verdict"]["holds"] is True, r["verdict"]
    assert r["sil_vs_mil_tt_mae_rel"] <= SIL_TT_MAE_REL_MAX
    assert cd["max_rel_w"] <= SIL_W_REL_MAX and cd["max_abs_beta_rad"] <= SIL_BETA_ABS_MAX
    assert cd["safe_output_mismatches"] == 0


def test_the_report_shows_this_runs_figures(quick_run):
    """The report is rendered from results.json alone: altered figures appear, the old ones do not."""
    out, _ = quick_run
    results = json.loads((out / "results.json").read_text())
    old = report.render(results)
    assert old == (out / "report.md").read_text()
    cg = results["codegen_hil"]
    lstm_cycles = cg["budget"]["step_cycles_estimate_max"]        # the budget's checked figure leads (issue 29)
    before = {"median": f"median {cg['budget']['step_instructions_median']:.0f} instructions per step",
              "clock": f"period at {cg['budget']['clock_hz'] / 1e6:g} MHz;",               # not a part's name
              "cycles": f"the step takes {lstm_cycles:,.0f} cycles (estimate)"}
    assert all(v in old for v in before.values())
    results["mil"]["nominal"][0]["tt_mae"] = 0.987654321
    results["data"]["samples_per_maneuver"]["1"] = 1234
    results["train_pdp"]["mlp"]["mae"]["a"]["test"]["mae"] = 0.0424242
    results["neural_smc"]["controllers"]["LSTM PDP"]["baseline"]["tt_mae"] = 0.0313131
    results["flight_logs"]["formats"]["ulg"]["flights"]["baseline"]["tt_mae"] = 0.0777777
    cg["budget"]["step_instructions_median"] = 12345
    cg["budget"]["clock_hz"] = 216e6
    cg["budget"]["step_cycles_estimate_max"] = 43200.0
    cg["runs"]["lstm_m4f_nominal"]["bit_exact"] = False
    new = report.render(results)
    for text in ("| 1 (train) | 0.9877 |", "| 1 (train) | 2000 | 1234 |", "| MLP | a | 0.0142 | 0.0155 |",
                 "0.04242", "| 0.03131 |", "| 0.07778 |", "median 12345 instructions per step",
                 "the step takes 43,200 cycles (estimate), 20.0 % of a 1 kHz period at 216 MHz;",
                 "(5.7 % and ", "| NO ("):
        assert text in new, text
    assert all(v not in new for v in before.values())


def test_reached_is_lower_is_better():
    assert reached(0.1, 0.2) == "reached" and reached(0.2, 0.2) == "reached"
    assert reached(0.3, 0.2) == "NOT reached" and reached(None, 0.2) == "-"


def test_the_issue_12_sections_and_the_schedule(quick_run):
    """The robustness grid per controller, the samples curve's points, and where the time went: every
    part's wall and CPU seconds, and the idle-core estimate (2 cores never slower than 1)."""
    out, _ = quick_run
    results = json.loads((out / "results.json").read_text())
    rob = results["robustness"]["controllers"]
    from tiltctl.app.reproduce_beyond import ROBUST_ALT, ROBUST_CONTROLLERS, ROBUST_MATCHED, ROBUST_PAPER
    # issue 26: the laws side by side, and the law told its servo with its check
    assert set(rob) == {*ROBUST_CONTROLLERS, *ROBUST_ALT, *ROBUST_PAPER, *ROBUST_MATCHED}
    names = [c["name"] for c in results["robustness"]["checks"]]
    assert any(n.startswith(f"{m}: no divergence at any servo rate") for m in ROBUST_MATCHED for n in names)
    for g in (c["grid"] for c in rob.values()):
        assert [c["runs"] for c in g["cells"]] == [1] * 4 and g["paper_cells"] == [0]
    # issue 26 part 3: beside the paper's law and the default, the law told each plant's servo, whose
    # exact SMC flies the paper's law's flights on the nominal plant and the default's on the challenged
    from tiltctl.app.reproduce_beyond import MATCHED, NEW, OLD
    env = results["envelope"]
    assert env["groups"][MATCHED]["slew_dps"] == "matched"
    exact = {(r["group"], r["plant"]): r["median_tt_mae"] for r in env["table"] if r["controller"] == "smc"}
    assert exact[MATCHED, "nominal"] == exact[OLD, "nominal"] != exact[NEW, "nominal"]
    assert exact[MATCHED, "challenged"] == exact[NEW, "challenged"]
    assert "**The law told its servo**" in (out / "report.md").read_text()
    tm = env["test_maneuver_laws"]["flights"]
    assert tm[f"{MATCHED}|nominal"]["tt_mae"] == tm[f"{OLD}|nominal"]["tt_mae"] != tm[f"{NEW}|nominal"]["tt_mae"]
    assert tm[f"{MATCHED}|challenged"]["tt_mae"] == tm[f"{NEW}|challenged"]["tt_mae"]
    assert tm[f"{MATCHED}|challenged"]["slew_dps"] > 0 == tm[f"{MATCHED}|nominal"]["slew_dps"]
    pts = results["samples"]["points"]
    assert [p["data_set"]["flights"] for p in pts] == sample_flights(True) == [3, 10]
    assert all(set(p["models"]) == {"MLP PDP", "LSTM PDP"} for p in pts)
    for p in pts:                     # the data set's own counts, and what the training used (issue 24)
        f = p["data_set"]["flights"]
        ds = dataset.load(out / p["data_set"]["folder"])
        assert p["data_set"]["samples"] == {s: len(v["t"]) for s, v in ds.splits.items()}
        assert p["data_set"]["total"] == len(ds.arrays["t"])
        for name, arch in (("MLP PDP", "mlp"), ("LSTM PDP", "lstm")):
            model = out / "models" / (f"pdp-{arch}-envelope" if f == 10 else f"pdp-{arch}-envelope-{f}")
            used = read_meta(model, "pdp")["metrics"]["n_samples"]["train"]
            assert p["trained_on"][name] == used == len(range(0, p["data_set"]["samples"]["train"], 2))
    assert all(c["ok"] for c in results["samples"]["checks"])
    meta = results["_meta"]
    assert meta["workers"] >= 1 and meta["cpu_s"] > 0
    assert 0 < meta["idle_estimate_s"]["2"] <= meta["idle_estimate_s"]["1"]
    for stage in STAGE_NAMES:
        assert results[stage]["parts"] and all(t["cpu_s"] >= 0 for t in results[stage]["parts"].values()), stage
    report_md = (out / "report.md").read_text()
    assert "## Robustness envelope" in report_md and "robustness_map.png" in report_md
    assert "samples_curve.png" in report_md and "the paper's budget" in report_md
    ds = pts[-1]["data_set"]
    split = " / ".join(f"{ds['samples'][s]:,}" for s in ("train", "validation", "test"))
    assert f"| 10 flights: {ds['total']:,} | {split} | {pts[-1]['trained_on']['LSTM PDP']:,} |" in report_md


def test_the_old_defaults_fly_beside_the_new(quick_run):
    """Issue 12's "old and new defaults side by side": the old group's PDPs take the state as input
    (psi raw) and fly the paper's allocation, reported and not judged; the new group's take psi
    through sin and cos and fly the slew-aware allocation; the report shows both in one table."""
    from tiltctl.learning.modeldir import read_meta
    out, _ = quick_run
    env = json.loads((out / "results.json").read_text())["envelope"]
    assert env["groups"]["old defaults"]["slew_dps"] == 0 and env["groups"]["old defaults"]["judged"] is False
    assert env["groups"]["new defaults"]["slew_dps"] > 0 and env["groups"]["new defaults"]["judged"] is True
    rows = {(r["group"], r["controller"]) for r in env["table"] if r["plant"] == "nominal"}
    assert {("old defaults", "smc"), ("old defaults", "MLP PDP, paper data, raw psi"),
            ("old defaults", "LSTM PDP, paper data, raw psi"), ("new defaults", "smc"),
            ("new defaults", "MLP PDP, envelope data"), ("new defaults", "LSTM PDP, envelope data")} <= rows
    for arch in ("mlp", "lstm"):
        assert read_meta(out / "models" / f"pdp-{arch}-paper-inputs", "pdp")["input_mode"] == "paper"
        assert read_meta(out / "models" / f"pdp-{arch}-envelope", "pdp")["input_mode"] == "wrap"
    report_md = (out / "report.md").read_text()
    assert "| plant | old defaults: controller | old defaults: diverged |" in report_md
    assert "new defaults: median TT-MAE |" in report_md
    # issue 26: the servo-match table, every assumed rate on every plant servo, and its check
    from tiltctl.app.benchmarks.slew_study import MATCH_LAW_DPS, MATCH_PLANT_DPS
    sm = env["servo_match"]["rows"]
    assert {(r["plant_servo_dps"], r["law_slew_dps"]) for r in sm} == {(p, v) for p in MATCH_PLANT_DPS for v in MATCH_LAW_DPS}
    assert "**Which servo the law assumes**" in report_md and "| ideal (nominal plant) |" in report_md
    assert any(c["name"].startswith("slew-aware law: no divergence on a servo") for c in env["checks"])
