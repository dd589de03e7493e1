"""`tiltctl hil` ends in an exit status that is its verdict: 0 holds, 1 failed, 3 the target failed.

Each non-zero path is provoked for real: the firmware is built from a controller that differs from
the one SIL runs (one gain constant; only the status; a trap; an endless loop), through the CLI's
test hook (tiltctl.app.cli.TEST_FIRMWARE_GEN_ENV), and the fault accounting is broken by an injector
that damages one frame without counting it.
"""
from __future__ import annotations

import json
import re
import shutil
import stat
from pathlib import Path

import numpy as np
import pytest

from hil.faults import FaultyTransport
from hil_support import require_tool
from tiltctl.app import cli

@pytest.fixture(scope="module")
def exact():
    require_tool("gcc")
    from shared_gen import exact_gen
    return exact_gen()


def variant(src: Path, dst: Path, edit) -> Path:
    """A copy of the controller folder ``src`` whose tilt_smc_law.c is ``edit(text)``."""
    shutil.copytree(src, dst)
    law = dst / "tilt_smc_law.c"
    law.chmod(law.stat().st_mode | stat.S_IWUSR)
    text = law.read_text()
    new = edit(text)
    assert new != text, "the edit changed nothing"
    law.write_text(new)
    return dst


def _output_index(text: str, name: str) -> int:
    outs = re.search(r"float\* const res\[\d+\] = \{([^}]*)\};", text).group(1)
    return [o.strip() for o in outs.split(",")].index(name)


def one_gain_changed(text: str) -> str:
    """K for X (2.2) nudged by a few ulp: a controller that differs in one constant."""
    return text.replace("=2.20000005f;", "=2.20000029f;", 1)


def saturated_flipped(text: str) -> str:
    """The law's saturated flag flipped (0 and 1 swapped): w and beta unchanged, only the status
    differs, on every step (the default law saturates on the start's first step)."""
    i = _output_index(text, "saturated")
    return re.sub(rf"res\[{i}\]\[0\]=(a\d+);", rf"res[{i}][0]=(1.0f-\1);", text, count=1)


def at_call(n: int, statement: str):
    """``statement`` executed at the n-th call of the law (the firmware's n-th step)."""
    def edit(text: str) -> str:
        head = "    const float* const arg[7] = {xbar, xbar_dot, ref, a, g, beta_hat, dt};\n"
        hook = (f"    static uint32_t tilt_test_calls_ = 0u;\n    tilt_test_calls_++;\n"
                f"    if (tilt_test_calls_ == {n}u) {{ {statement} }}\n")
        return text.replace(head, head + hook, 1)
    return edit


def run_cli(argv, capsys, monkeypatch, firmware_gen: Path | None = None):
    if firmware_gen is not None:
        monkeypatch.setenv(cli.TEST_FIRMWARE_GEN_ENV, str(firmware_gen))
    code = cli.main(argv)
    out, err = capsys.readouterr()
    lines = out.strip().splitlines()
    return code, (json.loads(lines[-1]) if code in (0, 1) and lines else None), err


def hil_args(gen: Path) -> list:
    return ["hil", "--gen", str(gen), "--maneuver", "1", "--duration", "0.2", "--json", "--no-progress"]


def test_same_controller_exit_0(exact, capsys, monkeypatch):
    code, r, _ = run_cli(hil_args(exact) + ["--target", "host"], capsys, monkeypatch)
    assert code == 0 and r["bit_exact"] is True and r["verdict"]["holds"] is True


def test_one_constant_differs_exit_1(exact, tmp_path, capsys, monkeypatch):
    fw = variant(exact, tmp_path / "k", one_gain_changed)
    code, r, _ = run_cli(hil_args(exact) + ["--target", "host"], capsys, monkeypatch, firmware_gen=fw)
    assert code == 1 and r["bit_exact"] is False and r["exit_status"] == 1
    assert r["first_mismatch"]["field"].startswith(("w", "beta"))
    assert "not bit-exact" in r["verdict"]["failed"][0]


@pytest.mark.parametrize("target", ["host", "m4f"])
def test_status_only_mismatch_exit_1(exact, tmp_path, capsys, monkeypatch, target):
    if target == "m4f":
        require_tool("arm-none-eabi-gcc")
        require_tool("qemu-system-arm")
    fw = variant(exact, tmp_path / "sat", saturated_flipped)
    code, r, _ = run_cli(hil_args(exact) + ["--target", target], capsys, monkeypatch, firmware_gen=fw)
    assert code == 1 and r["bit_exact"] is False
    first = r["first_mismatch"]
    assert first["field"] == "status" and first["step"] == 0 and {first["a"], first["b"]} == {0, 1}
    assert (first["a_hex"], first["b_hex"]) == tuple(f"0x{v:08x}" for v in (first["a"], first["b"]))
    assert r["mismatches"] == r["steps"]          # every step, and only its status


def test_killed_firmware_exit_3(exact, tmp_path, capsys, monkeypatch):
    fw = variant(exact, tmp_path / "trap", at_call(30, "__builtin_trap();"))
    code, r, err = run_cli(hil_args(exact) + ["--target", "host"], capsys, monkeypatch, firmware_gen=fw)
    assert code == 3 and r is None
    assert "the target failed" in err and "exited with status" in err and "killed by a signal" in err
    assert "TILT_STEP_OUT(step 28" in err       # the last frames the host received


def test_hung_firmware_exit_3(exact, tmp_path, capsys, monkeypatch):
    fw = variant(exact, tmp_path / "hang", at_call(30, "for (;;) { }"))
    code, r, err = run_cli(hil_args(exact) + ["--target", "host"], capsys, monkeypatch, firmware_gen=fw)
    assert code == 3 and r is None
    assert "no TILT_STEP_OUT" in err and "still running (it stopped answering)" in err


def test_sil_has_no_bit_exact_verdict(exact, capsys, monkeypatch):
    code, r, _ = run_cli(["hil", "--target", "sil", "--exact", "--maneuver", "1", "--duration", "0.2", "--json",
                          "--no-progress"], capsys, monkeypatch)
    assert code == 0 and r["bit_exact"] is None and r["mismatches"] is None
    assert r["verdict"]["holds"] is True and r["sil_vs_mil_tt_mae_rel"] <= 0.01
    assert r["sil_vs_mil_tt_mae_rel"] == abs(r["tt_mae"] - r["mil_tt_mae"]) / r["mil_tt_mae"] > 0


@pytest.mark.parametrize("target, rate, seed, steps", [
    ("host", 0.3, 5, 150), ("host", 0.45, 2, 150), ("m4f", 0.3, 5, 120), ("m4f", 0.45, 1, 120)])
def test_high_fault_rates_exit_0_and_match(exact, capsys, monkeypatch, target, rate, seed, steps):
    """The accounting is exact at every accepted rate: exit 0, bit-exact, faults_match. (Rates 0 and
    0.01 on both targets: test_same_controller_exit_0 and tests/hil/test_faults.py.)"""
    if target == "m4f":
        require_tool("arm-none-eabi-gcc")
        require_tool("qemu-system-arm")
    argv = ["hil", "--gen", str(exact), "--maneuver", "5", "--duration", str(steps / 1000), "--json",
            "--no-progress", "--target", target, "--fault-rate", str(rate), "--fault-seed", str(seed)]
    code, r, _ = run_cli(argv, capsys, monkeypatch)
    assert (code, r["bit_exact"], r["faults_match"]) == (0, True, True), r.get("fault_accounting")
    assert r["faults_injected"]["total"] >= rate * steps * 0.5


def test_fault_rate_at_or_above_the_limit_is_refused(capsys):
    assert cli.main(["hil", "--target", "host", "--exact", "--fault-rate", "0.5"]) == 2
    assert "--fault-rate" in capsys.readouterr().err


class UncountedFault(FaultyTransport):
    """Flips one bit of one step frame it lets through, without counting it."""

    def __init__(self, *a, at_step: int = 20, **kw):
        super().__init__(*a, **kw)
        self._at = at_step

    def _apply(self, d, frame, eligible):
        chunks = super()._apply(d, frame, eligible)
        from hil.faults import frame_step
        if d == "h2t" and eligible and frame_step(frame) == self._at and chunks == [frame]:
            b = bytearray(frame)
            b[12] ^= 0x01
            return [bytes(b)]
        return chunks


def test_an_uncounted_fault_breaks_the_accounting(exact, monkeypatch):
    """The rule compares independent counters: a fault the injector did not count is seen by the
    target (one more bad CRC) and by the host (one more resend), so faults_match is false."""
    import hil.targets as targets
    from hil.plant_link import PlantLink, traj_dict
    from tiltctl.vehicle.plant import Challenges
    from tiltctl.vehicle.trajectory import maneuver
    monkeypatch.setattr(targets, "FaultyTransport", UncountedFault)
    traj = maneuver(1)
    out = targets.run_target("host", exact, traj_dict(traj), 1e-3, 100, lambda: PlantLink(traj, Challenges(), 1),
                             np.zeros(6), np.zeros(6), fault_rate=0.02, fault_seed=3)
    acc = out["fault_accounting"]
    assert out["bit_exact"] and out["faults_match"] is False
    assert "target_bad_crc" in acc["mismatched"] and "resends" not in acc["mismatched"]
    assert acc["observed"]["target_bad_crc"] == acc["expected"]["target_bad_crc"] + 1


def test_sil_off_its_design_exit_1(exact, tmp_path):
    """SIL of a C whose K for X is 3.0 instead of the design's 2.2, compared with the design: the
    per-step commands leave their bounds, the verdict fails (exit status 1)."""
    from tiltctl.app import hil_run
    from tiltctl.vehicle.trajectory import maneuver
    fw = variant(exact, tmp_path / "k3", lambda t: t.replace("=2.20000005f;", "=3.f;", 1))
    spec = hil_run.HilSpec(target="sil", controller=hil_run.ControllerArtefact(gen=fw, exact=True),
                           flight=hil_run.Flight(maneuver(5), duration=0.5))
    r = hil_run.run(spec, progress_print=False)
    assert r["exit_status"] == 1 and r["verdict"]["holds"] is False
    assert any("per-step w" in f for f in r["verdict"]["failed"]), r["verdict"]


# -- SIL against the Python design, row by row (command_difference, sil_verdict) --------------------

def _box(lo=-1.0, hi=1.0):
    """A paper-mode envelope: every checked input of both nets in [lo, hi] (the a-net's psi unchecked)."""
    from tiltctl.learning.envelope import Envelope, input_names
    nets = {w: {"inputs": input_names(w, "paper"), "lo": [lo] * n, "hi": [hi] * n, "checked": checked}
            for w, n, checked in (("a", 6, [True, True, False, True, True, True]), ("G", 3, [True] * 3))}
    return Envelope({"version": 1, "input_mode": "paper", "nets": nets})


class _Design:
    """A Python 'design' that answers chosen commands and statuses, step by step in order."""

    def __init__(self, u, status, envelope=None, stateful=False):
        from types import SimpleNamespace
        self.u, self.status, self.stateful = u, status, stateful
        self.source = SimpleNamespace(envelope=envelope)
        self.at, self.calls, self.resets = 0, [], []

    def reset(self, batch=1):
        self.resets.append(batch)

    def command(self, x, ref):
        k, n = self.at, x.shape[0]
        self.at += n
        self.calls.append(n)
        return self.u[k:k + n], self.status[k:k + n], None


# step:            0  1  2  3   4  5  6   7
PY_STATUS = [0, 2, 2, -4, -1, 1, 0, -4]
C_STATUS = [0, 0, 0, 0, -1, 0, -4, 2]
# phi: inside, on the hi bound (near), far out, far out, inside, inside, 1e-7 under lo (near), far out
PHI = [0.0, 1.0, 1.5, 1.5, 0.2, 0.0, -1.0 + 1e-7, 1.7]


def _sil_inputs():
    from types import SimpleNamespace
    n = len(PHI)
    x = np.zeros((n, 12))
    x[:, 3] = PHI
    u = np.zeros((n, 8))
    u[:, :4], u[:, 4:] = 600.0, 0.1
    u[5, 0] = 0.5                                   # a slow rotor: its error is relative to 1 rad/s
    w, beta = u[:, :4].astype(np.float32), u[:, 4:].astype(np.float32)
    w[2, 0] = np.float32(600.3)                     # 5e-4 relative
    w[5, 0] = np.float32(0.5025)                    # 0.0025 rad/s at 0.5 rad/s: 2.5e-3 against 1 rad/s
    beta[4, 3] = np.float32(0.1 + 7e-4)
    res = SimpleNamespace(steps=n, x_in=x[:, :6].astype(np.float32), x_dot_in=x[:, 6:].astype(np.float32),
                          w=w, beta=beta, status=np.array(C_STATUS, np.int8))
    return u, res


@pytest.mark.parametrize("stateful", [False, True])
def test_command_difference_counts_each_row(stateful):
    """The status rows of SIL against the design, on chosen steps: every status mismatch, the steps
    where only one side gave the safe output (a negative status), those where only one side flagged
    the envelope, and of those the ones away from its bounds (Envelope.near_bound exempts float32
    rounding at a bound); the largest w error relative to max(|w|, 1 rad/s), the largest beta error."""
    from tiltctl.app.hil_run import command_difference
    from tiltctl.vehicle.trajectory import maneuver
    u, res = _sil_inputs()
    design = _Design(u, np.array(PY_STATUS, np.int32), _box(), stateful=stateful)
    cd = command_difference(design, maneuver(1), res)
    assert design.calls == ([1] * 8 if stateful else [8])
    assert design.resets == ([1] if stateful else [1, 8])         # a stateful design keeps its state
    assert cd["status_mismatches"] == 6                      # steps 1, 2, 3, 5, 6, 7
    assert cd["safe_output_mismatches"] == 3                 # steps 3, 6, 7
    assert cd["outside_envelope_steps_python"] == 4          # steps 1, 2, 3, 7
    assert cd["envelope_flag_mismatches"] == 4               # steps 1, 2, 3, 6
    assert cd["envelope_flag_mismatches_off_bound"] == 2     # steps 2, 3 (1 and 6 are at a bound)
    assert cd["max_rel_w"] == pytest.approx(0.0025, rel=1e-4)
    assert cd["max_abs_beta_rad"] == pytest.approx(7e-4, rel=1e-3)
    bare = command_difference(_Design(u, np.array(PY_STATUS, np.int32)), maneuver(1), res)
    assert bare["envelope_flag_mismatches_off_bound"] == bare["envelope_flag_mismatches"] == 4   # no box: no exemption


def _sil_result(**cd):
    base = {"max_rel_w": 0.0, "max_abs_beta_rad": 0.0, "envelope_flag_mismatches_off_bound": 0,
            "safe_output_mismatches": 0}
    return {"sil_vs_mil_tt_mae_rel": 0.0, "command_difference": {**base, **cd}}


def test_sil_verdict_each_row_alone_and_its_limit_inclusive():
    from tiltctl.app.hil_run import SIL_BETA_ABS_MAX, SIL_TT_MAE_REL_MAX, SIL_W_REL_MAX, sil_verdict
    assert sil_verdict(_sil_result()) == []
    at = _sil_result(max_rel_w=SIL_W_REL_MAX, max_abs_beta_rad=SIL_BETA_ABS_MAX)
    at["sil_vs_mil_tt_mae_rel"] = SIL_TT_MAE_REL_MAX
    assert sil_verdict(at) == []
    up = lambda v: float(np.nextafter(v, np.inf))     # noqa: E731
    tt = _sil_result()
    tt["sil_vs_mil_tt_mae_rel"] = up(SIL_TT_MAE_REL_MAX)
    nan = _sil_result()
    nan["sil_vs_mil_tt_mae_rel"] = float("nan")       # a diverged MIL: not within the bound
    rows = [(tt, "SIL TT-MAE differs from MIL by 1 % (limit 1 %)"),
            (nan, "SIL TT-MAE differs from MIL by nan % (limit 1 %)"),
            (_sil_result(max_rel_w=up(SIL_W_REL_MAX)), "per-step w differs by 0.001 relative (limit 0.001)"),
            (_sil_result(max_rel_w=float("nan")), "per-step w differs by nan relative (limit 0.001)"),
            (_sil_result(max_abs_beta_rad=up(SIL_BETA_ABS_MAX)), "per-step beta differs by 0.001 rad (limit 0.001)"),
            (_sil_result(envelope_flag_mismatches_off_bound=1),
             "1 steps where only one of C and Python flagged the state outside the envelope, away from its bounds"),
            (_sil_result(safe_output_mismatches=3), "3 steps where only one of C and Python gave the safe output")]
    for result, want in rows:
        assert sil_verdict(result) == [want]
    # the same counts from command_difference on the chosen steps above
    from tiltctl.app.hil_run import command_difference
    from tiltctl.vehicle.trajectory import maneuver
    u, res = _sil_inputs()
    res.w, res.beta = u[:, :4].astype(np.float32), u[:, 4:].astype(np.float32)
    cd = command_difference(_Design(u, np.array(PY_STATUS, np.int32), _box()), maneuver(1), res)
    assert sil_verdict({"sil_vs_mil_tt_mae_rel": 0.0, "command_difference": cd}) == [
        "2 steps where only one of C and Python flagged the state outside the envelope, away from its bounds",
        "3 steps where only one of C and Python gave the safe output"]


def test_link_verdict_each_row_alone():
    from tiltctl.app.hil_run import link_verdict
    ok = {"bit_exact": True, "outside_envelope_match": True, "faults_match": True,
          "realtime": {"deadline_misses": 2, "max_deadline_misses": 2, "period_ms": 1.0}}
    assert link_verdict(ok) == [] and link_verdict({"bit_exact": None}) == []
    first = {"step": 4, "field": "status", "a_hex": "0x00000000", "b_hex": "0x00000001"}
    rows = [({"bit_exact": False, "mismatches": 3, "first_mismatch": first},
             "not bit-exact vs SIL: 3 mismatches, first at step 4 field status (0x00000000 vs 0x00000001)"),
            ({"outside_envelope_match": False, "outside_envelope_target": 5, "outside_envelope_steps": 6},
             "the target counted 5 steps outside the envelope (TILT_STATUS), its replies 6"),
            ({"faults_match": False, "fault_accounting": {"mismatched": ["resends", "target_repeats"]}},
             "fault accounting does not match: rows resends, target_repeats"),
            ({"realtime": {"deadline_misses": 3, "max_deadline_misses": 2, "period_ms": 2.0}},
             "3 deadline misses at 500 Hz (limit 2)")]
    for bad, want in rows:
        assert link_verdict({**ok, **bad}) == [want]
    r = with_verdict_of({}, ["x"])
    assert r["verdict"] == {"holds": False, "failed": ["x"]} and r["exit_status"] == 1
    r = with_verdict_of({}, [])
    assert r["verdict"] == {"holds": True, "failed": []} and r["exit_status"] == 0
    r = with_verdict_of({}, [], applies=False)
    assert r["verdict"] == {"holds": None, "failed": []} and r["exit_status"] == 0


def with_verdict_of(result, failed, applies=True):
    from tiltctl.app.hil_run import with_verdict
    return with_verdict(result, failed, applies)


def test_command_difference_batches_a_stateless_design_by_2000_steps():
    from types import SimpleNamespace
    from tiltctl.app.hil_run import command_difference
    from tiltctl.vehicle.trajectory import maneuver
    n = 4001
    u = np.zeros((n, 8))
    u[:, :4] = 600.0
    design = _Design(u, np.zeros(n, np.int32))
    res = SimpleNamespace(steps=n, x_in=np.zeros((n, 6), np.float32), x_dot_in=np.zeros((n, 6), np.float32),
                          w=u[:, :4].astype(np.float32), beta=u[:, 4:].astype(np.float32), status=np.zeros(n, np.int8))
    cd = command_difference(design, maneuver(1), res)
    assert design.calls == [2000, 2000, 1] and design.resets == [1, 2000, 2000, 1]
    assert cd["max_rel_w"] == 0.0 and cd["status_mismatches"] == 0
