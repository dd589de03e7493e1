"""`tiltctl reproduce --quick`: the main job end to end (every stage, QEMU included) on short settings."""
import json
import re
import subprocess
import sys

import pytest

from tiltctl.reproduce import STAGES, reached

SECTIONS = ("Model in the loop", "Data set", "Plant dynamics predictors", "Neural SMC", "The negative result",
            "Training from flight logs", "The learned model as a simulator", "Generated C in the loop")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    proc = subprocess.run([sys.executable, "-m", "tiltctl.cli", "reproduce", "--quick", "--out", str(out),
                           "--json", "--no-progress"], capture_output=True, text=True)
    return out, proc


def test_every_stage_runs_and_the_report_has_every_section(quick_run):
    out, proc = quick_run
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    assert doc["failed"] == [] and doc["exit_status"] == 0
    assert doc["stages"] == [s.__name__ for s in STAGES]
    report = (out / "report.md").read_text()
    assert "FAILED" not in report
    for title in SECTIONS:
        assert f"## {title}" in report, title
    assert report.count("*Stage wall time:") == len(STAGES)
    for png in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report):     # every figure the report shows exists
        assert (out / png).stat().st_size > 5_000, png


def test_the_report_states_its_verdicts_and_the_hil_levels_agree(quick_run):
    out, _ = quick_run
    report = (out / "report.md").read_text()
    results = json.loads((out / "results.json").read_text())
    # quick training cannot reach the paper's MAE: the report must say so, item by item, with the reason
    assert "**Not reached:**" in report and "--quick trains for at most 100 epochs" in report
    assert set(results["train_pdp"]["input_coverage"]) == {"validation", "test"}
    neural = results["neural_smc"]
    assert set(neural) >= {"exact SMC", "MLP PDP", "LSTM PDP"}
    assert len(neural["LSTM PDP"]["challenged"]) == 4                   # quick: seeds 1-4
    hil = results["codegen_hil"]
    for label in ("nominal", "challenged"):
        assert hil[f"host_{label}"]["bit_exact"] and hil[f"m4f_{label}"]["bit_exact"]
        assert hil[f"sil_{label}"]["mil_tt_mae"] > 0                    # SIL is compared with MIL
    assert hil["budget"]["steps"] == hil["m4f_nominal"]["steps"]        # the budget reuses that flight
    assert hil["budget"]["step_instructions_max"] == hil["m4f_nominal"]["step_instructions_max"]


def test_reached_is_lower_is_better():
    assert reached(0.1, 0.2) == "reached" and reached(0.2, 0.2) == "reached"
    assert reached(0.3, 0.2) == "NOT reached" and reached(None, 0.2) == "-"
