"""`tiltctl soak`: a long faulty host flight checked at every step with nothing kept per step.

Short flights here (the million-step run is the documented command, README "Long runs"); each
verdict is provoked for real: a firmware from another controller (one gain constant), an injector
that damages a frame without counting it, and a plant callback that leaks memory.
"""
from __future__ import annotations

import numpy as np
import pytest

import hil.faults as faults
from hil.plant_link import PlantLink, traj_dict
from test_verdicts import EXACT, UncountedFault, exact, one_gain_changed, run_cli, variant  # noqa: F401
from tiltctl.app import soak
from tiltctl.app.hil_run import ControllerArtefact, Flight
from tiltctl.vehicle.plant import Challenges
from tiltctl.vehicle.trajectory import maneuver

SOAK = ["soak", "--gen", str(EXACT), "--maneuver", "1", "--json", "--no-progress"]


def test_soak_holds_and_reports_memory(exact, capsys, monkeypatch):
    code, r, _ = run_cli(SOAK + ["--duration", "3", "--fault-rate", "0.02", "--sample-every", "500"],
                         capsys, monkeypatch)
    assert code == 0 and r["verdict"]["holds"] is True
    assert r["steps"] == 3000 and r["bit_exact"] and r["mismatches"] == 0 and r["faults_match"]
    assert r["faults_injected"]["total"] > 0
    mem = r["memory"]
    assert len(mem["samples"]) == 7 and mem["samples"][-1]["step"] == 3000
    assert mem["firmware_rss"]["flat"] and mem["harness_heap"]["flat"] and mem["harness_blocks"]["flat"]
    assert mem["firmware_rss"]["start"] > 0 and mem["harness_rss"]["start"] > 0


def test_soak_one_constant_differs_exit_1(exact, tmp_path, capsys, monkeypatch):
    fw = variant(exact, tmp_path / "k", one_gain_changed)
    code, r, _ = run_cli(SOAK + ["--duration", "0.3"], capsys, monkeypatch, firmware_gen=fw)
    assert code == 1 and r["bit_exact"] is False and r["mismatches"] > 0
    assert r["first_mismatch"]["field"].startswith(("w", "beta")) and "not bit-exact" in r["verdict"]["failed"][0]


def test_soak_uncounted_fault_exit_1(exact, capsys, monkeypatch):
    monkeypatch.setattr(faults, "FaultyTransport", UncountedFault)
    code, r, _ = run_cli(SOAK + ["--duration", "0.3", "--fault-rate", "0.02", "--fault-seed", "3"],
                         capsys, monkeypatch)
    assert code == 1 and r["bit_exact"] and r["faults_match"] is False
    assert "target_bad_crc" in r["fault_accounting"]["mismatched"]


@pytest.mark.parametrize("leak, field", [(lambda: np.ones(1024, np.float32), "harness_heap"),
                                         (lambda: [float(len("ab")), 2.5], "harness_blocks")])
def test_soak_memory_growth_fails(exact, monkeypatch, leak, field):
    """A plant callback that keeps 4 KiB of numpy (~11 MiB after the warm-up of 3,000 steps; RSS
    alone would not show it: the export leaves more free heap than that), or 40 small Python
    lists per step (two new blocks each: ~216,000 blocks)."""
    kept = []
    real = soak.StepChecker.__call__

    def leaky(self, k, out):
        kept.append(leak() if field == "harness_heap" else [leak() for _ in range(40)])
        return real(self, k, out)

    monkeypatch.setattr(soak.StepChecker, "__call__", leaky)
    spec = soak.SoakSpec(ControllerArtefact(gen=exact), Flight(maneuver(1), 3.0), fault_rate=0.01,
                         sample_every=250)
    r = soak.run_soak(spec, progress=False)
    assert r["bit_exact"] and r["faults_match"] and r["memory"]["firmware_rss"]["flat"]
    assert r["memory"][field]["flat"] is False and r["exit_status"] == 1, r["memory"][field]
    assert len(r["verdict"]["failed"]) == 1 and "grew by" in r["verdict"]["failed"][0]


def test_soak_blocks_growth_seen_past_a_full_collection(exact, monkeypatch):
    """Garbage left by what ran before the soak (cycles, 300,000 blocks), then a full collection in
    the middle of the flight: it must not hide the 40 small lists a step kept (~216,000 blocks), as it
    did when a test file earlier in the same pytest worker had left its garbage behind."""
    import gc

    kept, real = [], soak.StepChecker.__call__

    def leaky(self, k, out):
        kept.append([[float(len("ab")), 2.5] for _ in range(40)])
        if k == 1500:
            gc.collect()
        return real(self, k, out)

    monkeypatch.setattr(soak.StepChecker, "__call__", leaky)
    gc.disable()                 # so the garbage is still there when the soak starts
    try:
        for _ in range(100_000):
            a, b = [], []        # a list, its items array, a cycle: ~3 blocks
            a.append(b)
            b.append(a)
        del a, b
        spec = soak.SoakSpec(ControllerArtefact(gen=exact), Flight(maneuver(1), 3.0), fault_rate=0.01,
                             sample_every=250)
        r = soak.run_soak(spec, progress=False)
    finally:
        gc.enable()
    assert r["memory"]["harness_blocks"]["flat"] is False and r["exit_status"] == 1, r["memory"]["harness_blocks"]


@pytest.mark.parametrize("seed", [2, 7])
def test_folded_counts_equal_the_unfolded(exact, monkeypatch, seed):
    """The injector folds its per-step records into counters every FOLD_EVERY steps; folding every 7
    steps gives the same counts as never folding, on the same faulty flight."""
    from hil.targets import run_target
    traj = maneuver(1)
    counts = []
    for every in (10 ** 9, 7):
        monkeypatch.setattr(faults, "FOLD_EVERY", every)
        out = run_target("host", exact, traj_dict(traj), 1e-3, 400, lambda: PlantLink(traj, Challenges(), 1),
                         np.zeros(6), np.zeros(6), fault_rate=0.1, fault_seed=seed)
        assert out["bit_exact"] and out["faults_match"]
        counts.append(out["faults_injected"])
    assert counts[0] == counts[1] and counts[0]["resends_seen"] > 0


@pytest.mark.parametrize("challenged", [False, True])
def test_streaming_plant_metrics_equal_the_recorded(challenged):
    """PlantLink(record=False) accumulates the same TT-MAE and divergence as the recorded states,
    on a flight that stays up (hover speed: the reference's sway is under 5 m in 1.5 s) and on one
    that diverges (zero thrust: it falls)."""
    from hil.lockstep import StepOut
    from tiltctl.vehicle.params import NOMINAL
    traj = maneuver(2)
    ch = Challenges(motor_lag=True, servo_rate=True, wind=True) if challenged else Challenges()
    for cmd_w, diverges in ((None, False), (0.0, True)):
        links = [PlantLink(traj, ch, 3, record=r) for r in (True, False)]
        for link in links:
            x, xd = link.measurement()
            for k in range(1500):
                w = np.full(4, NOMINAL.w_hover if cmd_w is None else cmd_w, np.float32)
                x, xd = link(k, StepOut(step=k, w=w, beta=np.zeros(4, np.float32), status=0, cost=0, s=None))
        a, b = (link.metrics() for link in links)
        assert a["diverged"] is b["diverged"] is diverges and a["t_diverge"] == b["t_diverge"]
        assert np.allclose(a["tt_mae_axes"], b["tt_mae_axes"], rtol=1e-9, atol=0)
        assert a["tt_mae"] == pytest.approx(b["tt_mae"], rel=1e-9)


def test_soak_status_only_mismatch_exit_1(exact, tmp_path, capsys, monkeypatch):
    """A firmware whose law reports saturated on every step: w and beta are the same bits, only the
    status differs, and the soak's step-by-step check fails on it (exit 1)."""
    from test_verdicts import always_saturated
    fw = variant(exact, tmp_path / "sat", always_saturated)
    code, r, _ = run_cli(SOAK + ["--duration", "0.3"], capsys, monkeypatch, firmware_gen=fw)
    assert code == 1 and r["bit_exact"] is False and r["faults_match"] is True
    assert r["mismatches"] == r["steps"] == 300                 # every step, and only its status
    assert r["first_mismatch"] == {"step": 0, "field": "status", "a": 1, "b": 0, "a_hex": "0x00000001",
                                   "b_hex": "0x00000000"}
    assert r["verdict"]["failed"] == ["not bit-exact vs SIL: 300 steps differ, first at step 0 (status)"]
