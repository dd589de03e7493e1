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
from test_verdicts import UncountedFault, exact, one_gain_changed, run_cli, variant  # noqa: F401
from tiltctl.app import soak
from tiltctl.app.hil_run import ControllerArtefact, Flight
from tiltctl.vehicle.plant import Challenges
from tiltctl.vehicle.trajectory import maneuver

# The memory tests' step timeout: each injected fault that needs a resend waits for it (0.1 s by default,
# ~3 s of a 3,000-step flight at 1 %); the memory verdicts do not depend on it, and a reply later than it
# on a loaded machine is a spurious timeout the accounting counts exactly.
RESEND_AFTER_S = 0.02


def soak_args(gen) -> list:
    return ["soak", "--gen", str(gen), "--maneuver", "1", "--json", "--no-progress"]


def test_soak_holds_and_reports_memory(exact, capsys, monkeypatch):
    code, r, _ = run_cli(soak_args(exact) + ["--duration", "3", "--fault-rate", "0.02", "--sample-every", "500"],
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
    code, r, _ = run_cli(soak_args(exact) + ["--duration", "0.3"], capsys, monkeypatch, firmware_gen=fw)
    assert code == 1 and r["bit_exact"] is False and r["mismatches"] > 0
    assert r["first_mismatch"]["field"].startswith(("w", "beta")) and "not bit-exact" in r["verdict"]["failed"][0]


def test_soak_uncounted_fault_exit_1(exact, capsys, monkeypatch):
    monkeypatch.setattr(faults, "FaultyTransport", UncountedFault)
    code, r, _ = run_cli(soak_args(exact) + ["--duration", "0.3", "--fault-rate", "0.02", "--fault-seed", "3"],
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
    spec = soak.SoakSpec(ControllerArtefact(gen=exact), Flight(maneuver(1), 3.0), fault_rate=0.01, step_timeout=RESEND_AFTER_S,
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
        spec = soak.SoakSpec(ControllerArtefact(gen=exact), Flight(maneuver(1), 3.0), fault_rate=0.01, step_timeout=RESEND_AFTER_S,
                             sample_every=250)
        r = soak.run_soak(spec, progress=False)
    finally:
        gc.enable()
    assert r["memory"]["harness_blocks"]["flat"] is False and r["exit_status"] == 1, r["memory"]["harness_blocks"]


@pytest.mark.parametrize("seed", [2, 7])
def test_folded_counts_equal_the_unfolded(exact, monkeypatch, seed):
    """The injector folds its per-step records into counters every FOLD_EVERY steps; folding every 7
    steps gives the same counts as never folding, on the same faulty flight (200 steps: 28 folds).
    A spurious timeout (a reply later than the step timeout: the machine's load, not the injector)
    adds a resend, whose frame takes the injector's next draw, so the two flights' faults differ from
    there on: the counts are compared on the first of up to three pairs with none (each flight's
    accounting must hold on every pair)."""
    from hil.targets import run_target
    traj = maneuver(1)
    for _ in range(3):
        counts = []
        for every in (10 ** 9, 7):
            monkeypatch.setattr(faults, "FOLD_EVERY", every)
            out = run_target("host", exact, traj_dict(traj), 1e-3, 200, lambda: PlantLink(traj, Challenges(), 1),
                             np.zeros(6), np.zeros(6), fault_rate=0.1, fault_seed=seed)
            assert out["bit_exact"] and out["faults_match"]
            counts.append(out["faults_injected"])
        if counts[0]["spurious"] == counts[1]["spurious"] == 0:
            break
    else:
        pytest.fail(f"every pair of flights had a spurious timeout: {counts}")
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
    """A firmware whose law's saturated flag is flipped on every step: w and beta are the same bits,
    only the status differs, and the soak's step-by-step check fails on it (exit 1)."""
    from test_verdicts import saturated_flipped
    fw = variant(exact, tmp_path / "sat", saturated_flipped)
    code, r, _ = run_cli(soak_args(exact) + ["--duration", "0.3"], capsys, monkeypatch, firmware_gen=fw)
    assert code == 1 and r["bit_exact"] is False and r["faults_match"] is True
    assert r["mismatches"] == r["steps"] == 300                 # every step, and only its status
    # the target's statuses, the flipped SIL's: ok on the first steps (the start saturates), then
    # saturated; and its costs
    assert set(r["status_counts"]) == {"0", "1"} and sum(r["status_counts"].values()) == 300
    assert r["status_counts"]["1"] > 250 and r["step_cost_max"] > 0
    assert r["steps_per_s"] == r["steps"] / r["wall_s"]
    assert r["first_mismatch"] == {"step": 0, "field": "status", "a": 0, "b": 1, "a_hex": "0x00000000",
                                   "b_hex": "0x00000001"}
    assert r["verdict"]["failed"] == ["not bit-exact vs SIL: 300 steps differ, first at step 0 (status)"]


def leaks_a_page_a_step(text: str) -> str:
    """The law allocates 4 KiB on every call and touches each of its cache lines: the commands are
    the same bits, the firmware's resident set grows by a page a step."""
    head = "    const float* const arg[7] = {xbar, xbar_dot, ref, a, g, beta_hat, dt};\n"
    leak = ("    { volatile char* tilt_test_leak_ = (volatile char*)__builtin_malloc(4096u);\n"
            "      if (tilt_test_leak_ != 0) { for (unsigned i_ = 0u; i_ < 4096u; i_ += 64u) { tilt_test_leak_[i_] = 1; } } }\n")
    return text.replace(head, head + leak, 1)


def test_soak_firmware_memory_growth_fails(exact, tmp_path):
    """A firmware that leaks a page a step (~10 MiB after the warm-up of 3,000 steps, the limit is
    FIRMWARE_RSS_GROWTH_KIB): still bit-exact and every fault counted, but the firmware's RSS is not
    flat and the verdict fails on it alone."""
    fw = variant(exact, tmp_path / "leak", leaks_a_page_a_step)
    spec = soak.SoakSpec(ControllerArtefact(gen=exact), Flight(maneuver(1), 3.0), fault_rate=0.01, step_timeout=RESEND_AFTER_S,
                         sample_every=250, firmware_gen=fw)
    r = soak.run_soak(spec, progress=False)
    m = r["memory"]["firmware_rss"]
    assert r["bit_exact"] and r["faults_match"] and r["memory"]["harness_heap"]["flat"]
    assert m["flat"] is False and m["growth"] > 100 * soak.FIRMWARE_RSS_GROWTH_KIB and r["exit_status"] == 1, m
    assert r["verdict"]["failed"] == [f"firmware RSS (KiB) grew by {m['growth']} (limit "
                                      f"{soak.FIRMWARE_RSS_GROWTH_KIB}) from step 500 to the end"]   # the first sample past 300


def test_memory_verdict_limits_are_inclusive_and_measured_from_the_warmup():
    """Each growth is the last sample less the first one at or after the warm-up step (not the first
    sample, nor the largest), held to its limit inclusively; the harness's RSS is shown, not judged."""
    limits = {"firmware_kib": soak.FIRMWARE_RSS_GROWTH_KIB, "heap_kib": soak.HARNESS_HEAP_GROWTH_KIB,
              "py_blocks": soak.HARNESS_BLOCKS_GROWTH}
    names = {"firmware_kib": "firmware_rss", "heap_kib": "harness_heap", "py_blocks": "harness_blocks"}

    def samples(growth):
        base = {"firmware_kib": 5000, "harness_kib": 90000, "heap_kib": 40000, "py_blocks": 300000}
        start = {k: v - 777 for k, v in base.items()}           # before the warm-up: lower
        peak = {k: v + 10 ** 7 for k, v in base.items()}        # a transient peak in the middle
        end = {k: v + growth.get(k, 0) for k, v in base.items()}
        return [{"step": 0, **start}, {"step": 100, **base}, {"step": 200, **peak}, {"step": 300, **end}]

    at = soak.memory_verdict(samples({k: lim for k, lim in limits.items()}), warmup_step=50)
    assert at["reference_step"] == 100
    for key, lim in limits.items():
        m = at[names[key]]
        assert (m["growth"], m["growth_limit"], m["flat"]) == (lim, lim, True), (key, m)
        assert m["start"] == samples({})[0][key] and m["max"] == samples({})[2][key]
    assert at["harness_rss"]["flat"] is None and at["harness_rss"]["growth_limit"] is None
    for key, lim in limits.items():
        over = soak.memory_verdict(samples({key: lim + 1}), warmup_step=50)
        assert [n for n in names.values() if over[n]["flat"] is False] == [names[key]], key
    assert soak.memory_verdict(samples({}), warmup_step=10 ** 9)["reference_step"] == 0   # no sample after it
    assert soak.memory_verdict(samples({}), warmup_step=100)["reference_step"] == 100
