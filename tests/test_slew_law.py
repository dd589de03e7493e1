"""The slew-aware allocations: issue 26's "ls" (the default; tiltctl.control.smc.reachable_magnitudes)
and issue 12's "clip".

* its float32 C (codegen.smc_to_c, the same CasADi expression) against the float64 law on the same
  float32-rounded inputs, with tilts limited on about half of the rotors;
* the exported controller with the other law, "clip" (a gains file's "allocation"), flies bit for bit
  alike at every level (SIL, host, m4f, m7, f405), its steps within the M4F budget (the default law's
  export is flown at every level by tests/hil/test_boards.py);
* the plan relaxes: after the start from rest, the "ls" law's command is the paper's whenever the
  paper's tilts are within the servo's reach of beta_hat, and it does not sit on the slew limit (the
  flight on which last round's "clip" law stays in a yaw limit cycle of the rate-limited tilts).
"""
from __future__ import annotations

import ctypes
import json

import numpy as np
import pytest

from codegen import smc_to_c
from law_inputs import random_law_inputs
from levels import assert_all_agree, fly_every_level, require_tools
from tiltctl.common import toolchain
from tiltctl.control import gains_file, smc
from tiltctl.vehicle import sim, trajectory
from tiltctl.vehicle.params import NOMINAL
from tiltctl.vehicle.plant import Challenges

EPS32 = 2.0 ** -24
FP = ctypes.POINTER(ctypes.c_float)
DT = 1e-3
REACH = smc.slew_reach(smc.SLEW_DPS, DT)


# ---- float32 C against the float64 law ------------------------------------------------------------

@pytest.fixture(scope="module")
def ls_lib(tmp_path_factory):
    d = tmp_path_factory.mktemp("ls_law")
    for name, text in smc_to_c.generate_law(slew_dps=smc.SLEW_DPS, allocation="ls").items():
        (d / name).write_text(text)
    so = toolchain.compile_host_shared([d / "tilt_smc_law.c", toolchain.FIRMWARE / "tilt_math.c"],
                                       d / "libtilt_smc_law.so", include_dirs=[d, toolchain.FIRMWARE])
    lib = ctypes.CDLL(str(so))
    lib.tilt_smc_law.argtypes = [FP] * 13
    lib.tilt_smc_law.restype = None
    return lib


def _c_law(lib, xbar, xbar_dot, ref, a, g, beta_hat, dt):
    ins = [np.ascontiguousarray(v, dtype=np.float32)
           for v in (xbar, xbar_dot, ref, a, np.asarray(g).T.reshape(-1), beta_hat, [dt])]
    outs = [np.zeros(k, np.float32) for k in (4, 4, 6, 1, 1, 4)]
    lib.tilt_smc_law(*[v.ctypes.data_as(FP) for v in ins + outs])
    return outs


def test_ls_c_against_float64(ls_lib):
    """Tolerances (eps = 2^-24), from each output's conditioning:

    * w^2 (absolute, over the flight's largest w^2): the 4 x 4 normal equations of the weighted fit
      M f = ws (M = Wr gs D, 6 x 4) square M's condition; the error of f is ~ cond(M^T M) * c * eps
      relative to |f|, c a small multiple of the operations (the 6 x 6 solve of the tilts' v feeds
      D, whose error enters once more). Bound: 16 cond(M^T M) eps (measured max 2.3 cond eps over
      these 2000 inputs, cond up to 8.5e3).
    * beta (absolute, rad, weighted by w^2 as in test_smc_to_c): the tilts are the clip law's
      (the minimum-norm v's atan2, then the slew clip), the same bound, 40 eps (measured 7.5 eps).
    * beta_next - beta within a few ulp (the servo rule applied to a reachable tilt).
    """
    n = 2000
    xs, refs, a, g = random_law_inputs(n)
    r32 = lambda v: np.asarray(v, np.float32).astype(np.float64)   # noqa: E731
    x, r, a32, g32 = r32(xs), r32(refs), r32(a), r32(g)
    args = (x[:, :6].T, x[:, 6:].T, r.T, a32.T, np.hstack(list(g32)))
    paper = smc_to_c.law_function(smc.Gains(), NOMINAL.w_max, 0.0)
    law = smc_to_c.law_function(smc.Gains(), NOMINAL.w_max, smc.SLEW_DPS, allocation="ls")
    clip = smc_to_c.law_function(smc.Gains(), NOMINAL.w_max, smc.SLEW_DPS, allocation="clip")
    beta_paper = np.asarray(paper.map(n)(*args, np.zeros((4, n)), DT)[1]).T
    rng = np.random.default_rng(5)
    bh = r32(beta_paper + rng.uniform(-2, 2, (n, 4)) * REACH)
    dt = float(np.float32(DT))
    want = [np.asarray(o).T for o in law.map(n)(*args, bh.T, dt)]
    w_clip = np.asarray(clip.map(n)(*args, bh.T, dt)[0]).T
    got = [np.zeros_like(v) for v in want]
    for i in range(n):
        for k, oc in enumerate(_c_law(ls_lib, x[i, :6], x[i, 6:], r[i], a32[i], g32[i], bh[i], dt)):
            got[k][i] = oc
    w_want, beta_want, _, _, sat_want, _ = want
    w_got, beta_got, _, _, _, next_got = got
    limited = np.abs(beta_want - beta_paper) > 1e-12
    assert 0.2 < limited.mean() < 0.8, limited.mean()
    rows = limited.any(axis=1)
    # the fit is in use: where a tilt is limited the rotor speeds are not the clip law's
    assert np.median(np.abs(w_want[rows] - w_clip[rows]).max(axis=1)) > 0.1    # rad/s; the C errs by ~1e-3
    # and where no tilt is limited they are the paper's (the fit is exact), to the Tikhonov term
    w_paper = np.asarray(paper.map(n)(*args, np.zeros((4, n)), DT)[0]).T
    free = ~rows & (sat_want.ravel() == 0)
    assert free.sum() > 50
    np.testing.assert_allclose(w_want[free], w_paper[free], rtol=1e-6)
    # conditioning of each input's fit
    sb, cb = np.sin(beta_want), np.cos(beta_want)
    gs = g32 / np.linalg.norm(g32, axis=2, keepdims=True)
    m = (gs[:, :, :4] * sb[:, None, :] + gs[:, :, 4:] * cb[:, None, :]) * np.array(smc.LS_ROW_WEIGHTS)[None, :, None]
    cond = np.linalg.cond(m.transpose(0, 2, 1) @ m)
    unsat = sat_want.ravel() == 0
    w2_err = np.abs(w_got.astype(float) ** 2 - w_want ** 2).max(axis=1) / (w_want ** 2).max(axis=1)
    db = np.abs(beta_got - beta_want)
    db = np.minimum(db, 2 * np.pi - db)
    w2 = w_want ** 2
    beta_norm = db * w2 / w2.max(axis=1, keepdims=True)
    print(f"[ls law C vs float64: w^2 {(w2_err[unsat] / (cond[unsat] * EPS32)).max():.2f} cond eps "
          f"(cond max {cond.max():.3g}), beta {beta_norm.max() / EPS32:.2f} eps]")
    assert (w2_err[unsat] / (cond[unsat] * EPS32)).max() < 16, (w2_err[unsat] / (cond[unsat] * EPS32)).max()
    assert beta_norm.max() < 40 * EPS32, beta_norm.max() / EPS32
    np.testing.assert_array_less(np.abs(next_got - beta_got), 4 * EPS32 * (1 + np.abs(beta_got)))


# ---- the plan relaxes ------------------------------------------------------------------------------

class _Recorder:
    """The controller's inputs and commands per step, and its beta_hat before the step."""

    def __init__(self, inner):
        self.inner = inner

    def reset(self, batch: int = 1) -> None:
        self.inner.reset(batch)
        self.x, self.ref, self.u, self.bh = [], [], [], []

    def command(self, x, ref):
        self.bh.append(self.inner._state(x.shape[0]).copy())
        u, status, s = self.inner.command(x, ref)
        self.x.append(x.copy())
        self.ref.append(ref.copy())
        self.u.append(u.copy())
        return u, status, s


# Envelope trajectory 0:2 (tiltctl evaluate's draw): on the nominal plant the clip law's tilts sit on
# the slew limit on 66 % of the steps after 5 s (a yaw limit cycle), the paper's never after 2 s.
FLIGHT = 2
AFTER_S = 5.0


def _fly(allocation: str, duration: float = 12.0):
    tr = trajectory.PAPER_ENVELOPE.draw(FLIGHT + 1, 0)[FLIGHT]
    rec = _Recorder(smc.SMC(allocation=allocation))
    res, _ = sim.simulate(rec, [tr], [FLIGHT + 1], duration, Challenges(), log_every=10 ** 9)
    return rec, res[0]


def _at_limit(rec) -> np.ndarray:
    beta = np.array([u[0, 4:] for u in rec.u])
    bh = np.array([b[0] for b in rec.bh])
    return (np.abs(beta - bh) > 0.999 * REACH).any(axis=1)


def test_ls_plan_relaxes_to_the_papers_law():
    rec, res = _fly("ls")
    assert not res.diverged
    k0 = int(AFTER_S / DT)
    x, ref = np.concatenate(rec.x[k0:]), np.concatenate(rec.ref[k0:])
    bh, u = np.concatenate(rec.bh[k0:]), np.concatenate(rec.u[k0:])
    n = len(x)
    paper = smc.exact_law_function(NOMINAL, None)
    out = np.asarray(paper.map(n)(x.T, ref.T, smc.Gains().vector(), NOMINAL.w_max, bh.T)).T
    u_paper = out[:, 0:8]
    within = (np.abs(u_paper[:, 4:] - bh) <= REACH).all(axis=1)
    # the paper's law needs no more than the reach on (nearly) every step of the flight's remainder
    assert within.mean() > 0.99, within.mean()
    # there the plan has relaxed: the command is the paper's (the fit exact, the tilts unclipped)
    np.testing.assert_allclose(u[within, :4], u_paper[within, :4], rtol=1e-6)
    np.testing.assert_allclose(u[within, 4:], u_paper[within, 4:], rtol=0, atol=1e-9)
    assert _at_limit(rec)[k0:].mean() < 0.01
    assert res.tt_mae_axes[5] < 0.005, res.tt_mae_axes     # yaw tracked (the clip law: 0.08 rad here)


def test_the_clip_law_stays_on_the_limit_on_this_flight():
    """What the test above tells apart: last round's law on the same flight."""
    rec, res = _fly("clip")
    k0 = int(AFTER_S / DT)
    assert _at_limit(rec)[k0:].mean() > 0.3
    assert res.tt_mae_axes[5] > 0.02, res.tt_mae_axes


# ---- the exported controller of the other allocation, every level bit for bit ----------------------

OTHER = next(a for a in smc.ALLOCATIONS if a != smc.ALLOCATION)


@pytest.fixture(scope="module")
def other_gen(tmp_path_factory):
    require_tools()
    path = tmp_path_factory.mktemp("other_gains") / f"{OTHER}.json"
    path.write_text(gains_file.dumps(smc.Gains(), allocation=OTHER))
    from shared_gen import exported
    return exported(f"exact-{OTHER}", None, exact=True, gains_file=gains_file.load(path))


def test_other_allocation_export_every_level_bit_exact(other_gen):
    man = json.loads((other_gen / "manifest.json").read_text())
    assert man["allocation"] == OTHER and man["slew_dps"] == smc.SLEW_DPS
    n_steps = 300
    runs = fly_every_level(other_gen, n_steps)
    assert_all_agree(runs, n_steps)
    # the start from rest limits tilts, so the fit was in the flown steps
    beta = runs["sil"]["result"].beta.astype(np.float64)
    steps = np.abs(np.diff(np.vstack([np.zeros((1, 4)), beta]), axis=0))
    assert (np.abs(steps - REACH) < 1e-6).any(axis=1).sum() > 20
    budget = json.loads((toolchain.REPO / "hil" / "budgets" / "m4f.json").read_text())
    m4f = runs["m4f"]["step_instructions_max"]
    print(f"[{OTHER} law: M4F instructions per step, max over {n_steps} steps: {m4f}]")
    assert 0 < m4f <= budget["step_cost_max"]["instructions"], (m4f, budget["step_cost_max"])


def test_servo_match_faults_only_a_law_no_faster_than_its_servo():
    """The servo-match check (reproduce's, slew_study.servo_match_faults): a divergence counts against
    a law told the plant's servo rate or a slower one (the ideal servo is faster than any), not against
    a law told a faster servo or the paper's law."""
    from tiltctl.app.benchmarks.slew_study import servo_match_faults
    row = lambda plant, law, div: {"plant_servo_dps": plant, "law_slew_dps": law, "allocation": "ls",    # noqa: E731
                                   "median_tt_mae": 0.01, "diverged": div}
    assert servo_match_faults([row(150.0, 300.0, 5), row(150.0, 0.0, 9), row(None, 600.0, 0)]) == []
    assert servo_match_faults([row(150.0, 150.0, 1)]) == ["ls @ 150 deg/s on a 150 deg/s servo: 1 diverged"]
    assert servo_match_faults([row(None, 600.0, 2), row(300.0, 150.0, 1)]) == [
        "ls @ 600 deg/s on the ideal servo: 2 diverged", "ls @ 150 deg/s on a 300 deg/s servo: 1 diverged"]


def test_the_paper_s_law_export_every_level_bit_exact(tmp_path_factory):
    """The law told an ideal servo is the paper's (slew_dps 0: evaluate's "matched" on the plant
    without challenges, issue 26): its export agrees bit for bit at every level too, and plans no
    slew (its tilts jump further than the 150 deg/s servo could in one step)."""
    require_tools()
    path = tmp_path_factory.mktemp("paper_gains") / "paper.json"
    path.write_text(gains_file.dumps(smc.Gains(), slew_dps=0.0))
    from shared_gen import exported
    gen = exported("exact-paper", None, exact=True, gains_file=gains_file.load(path))
    assert json.loads((gen / "manifest.json").read_text())["slew_dps"] == 0
    n_steps = 150
    runs = fly_every_level(gen, n_steps)
    assert_all_agree(runs, n_steps)
    beta = runs["sil"]["result"].beta.astype(np.float64)
    assert np.abs(np.diff(np.vstack([np.zeros((1, 4)), beta]), axis=0)).max() > 2 * REACH
