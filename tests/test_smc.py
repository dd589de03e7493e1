"""The sliding-mode controller: the law, the allocation, the safe outputs, closed-loop tracking."""
import math

import numpy as np
import pytest

from tiltctl.control import smc
from tiltctl.vehicle import model, sim, trajectory
from tiltctl.vehicle.params import NOMINAL
from tiltctl.vehicle.plant import Challenges
from tiltctl.control.smc import LS_RHO, PACK, SMC, STATUS_OK, STATUS_REJECTED, STATUS_SATURATED, STATUS_SINGULAR, Gains, exact_law_function, packed_law_function


@pytest.mark.parametrize("law", [dict(slew_dps=0.0), dict(allocation="clip"), dict(allocation="ls")],
                         ids=["paper", "clip", "ls"])
def test_hover_is_a_fixed_point(law):
    u, status, s = SMC(**law).command(np.zeros((1, 12)), np.zeros((1, 18)))
    assert status[0] == STATUS_OK
    # "ls" fits w^2 with a Tikhonov term of LS_RHO times the trace, which shrinks the exact fit by about
    # LS_RHO times the trace over the smallest eigenvalue (1.5 LS_RHO at hover): well below float32's
    # 6e-8, so the C's command is the paper's.
    rtol = 4 * LS_RHO if law.get("allocation") == "ls" else 1e-12
    np.testing.assert_allclose(u[0, :4], NOMINAL.w_hover, rtol=rtol)
    np.testing.assert_allclose(u[0, 4:], 0.0, atol=1e-12)
    np.testing.assert_allclose(s, 0.0)


def test_allocation_realises_the_desired_acceleration():
    """With the exact model, the commanded (w, beta) produce exactly x_d_ddot - lambda e_dot - K tanh(sigma s)
    (the paper's law, slew_dps=0; the slew-aware one reaches it once its tilts are reachable: below)."""
    rng = np.random.default_rng(0)
    ctl = SMC(slew_dps=0)
    g = Gains()
    lam, K, sig = (np.array(v) for v in (g.lam, g.K, g.sigma))
    for _ in range(50):
        x = np.zeros(12)
        x[3:5] = rng.uniform(-0.8, 0.8, 2)
        x[5] = rng.uniform(-3, 3)
        x[6:] = rng.uniform(-1, 1, 6)
        ref = rng.uniform(-0.5, 0.5, 18)
        u, status, s = ctl.command(x[None], ref[None])
        if status[0] != STATUS_OK:
            continue
        e, e_dot = x[:6] - ref[:6], x[6:] - ref[6:12]
        want = ref[12:] - lam * e_dot - K * np.tanh(sig * (e_dot + lam * e))
        got = model.accel(x, u[0])
        np.testing.assert_allclose(got, want, atol=1e-9 * max(1.0, np.abs(want).max()))


def test_minimum_norm_matches_pseudo_inverse():
    rng = np.random.default_rng(1)
    fn = packed_law_function(None)
    for _ in range(20):
        x = np.zeros(12)
        x[3:6] = rng.uniform(-1, 1, 3)
        a, g = model.affine(x)
        ref = np.zeros(18)
        ref[:6] = x[:6]                       # on the reference: e = e_dot = s = 0
        ref[12:] = rng.uniform(-2, 2, 6)
        out = np.asarray(fn(x, ref, Gains().vector(), 1e9, np.zeros(4), a, g)).ravel()
        w_des = ref[12:] - a
        np.testing.assert_allclose(out[PACK["v"]], np.linalg.pinv(g) @ w_des, rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize("allocation", ["clip", "ls"])
def test_slew_aware_allocation_limits_the_tilt_and_converges_to_the_paper_law(allocation):
    """beta moves at most slew*dt per step from beta_hat; with "clip" w^2 is the desired rotor force
    projected on the reachable tilt; once the tilts are reached (constant input, enough steps) the
    command is the paper's."""
    rng = np.random.default_rng(4)
    x = np.zeros((6, 12))
    x[:, 3:6] = rng.uniform(-0.5, 0.5, (6, 3))
    x[:, 6:] = rng.uniform(-1, 1, (6, 6))
    ref = rng.uniform(-0.5, 0.5, (6, 18))
    paper, _, _ = SMC(slew_dps=0).command(x, ref)
    ctl = SMC(slew_dps=150.0, allocation=allocation)
    ctl.reset(6)
    reach = math.radians(150.0) * 1e-3
    prev = np.zeros((6, 4))
    for k in range(2000):
        u, status, _ = ctl.command(x, ref)
        assert np.all(np.abs(u[:, 4:] - prev) <= reach * (1 + 1e-12))
        if k == 0 and allocation == "clip":
            # the first step: w^2 = (v_n, v_{n+4}) . (sin beta, cos beta) with v the paper's min-norm v
            v = np.stack([np.asarray(exact_law_function(NOMINAL)(x[i], ref[i], Gains().vector(), 1e9,
                                                                np.zeros(4))).ravel()[PACK["v"]] for i in range(6)])
            w2 = v[:, :4] * np.sin(u[:, 4:]) + v[:, 4:] * np.cos(u[:, 4:])
            np.testing.assert_allclose(u[:, :4] ** 2, np.maximum(w2, 0.0), rtol=1e-9)
            assert (np.abs(u[:, 4:]) < np.abs(paper[:, 4:]) - 1e-9).any()     # some tilt was limited
        prev = u[:, 4:]
    ok = status == STATUS_OK
    assert ok.any()
    # the tilts are the paper's; "ls" fits w^2 with its Tikhonov term (LS_RHO times the trace), a shrink
    # of LS_RHO times the fit's condition number (1.6e-8 here), below float32's rounding of the C
    rtol = 1e-7 if allocation == "ls" else 1e-9
    np.testing.assert_allclose(u[ok, :4], paper[ok, :4], rtol=rtol, atol=1e-9)
    np.testing.assert_allclose(u[ok, 4:], paper[ok, 4:], rtol=1e-9, atol=1e-9)


def test_slew_state_follows_the_safe_output_and_resets():
    ctl = SMC(slew_dps=150.0)
    ctl.reset(1)
    x = np.zeros((1, 12))
    x[0, 5] = 0.4
    ref = np.zeros((1, 18))
    ref[0, 12] = 3.0
    for _ in range(50):
        u, _, _ = ctl.command(x, ref)
    assert np.abs(u[0, 4:]).max() > 0.05          # tilted after 50 steps
    tilt = u[0, 4:].copy()
    bad = x.copy()
    bad[0, 0] = np.nan
    u, status, _ = ctl.command(bad, ref)           # the safe output: the servos head back to 0
    assert status[0] == STATUS_REJECTED
    reach = math.radians(150.0) * 1e-3
    np.testing.assert_allclose(ctl._beta_hat[0], tilt - np.clip(tilt, -reach, reach), atol=1e-15)
    ctl.reset(1)
    np.testing.assert_array_equal(ctl._beta_hat, 0.0)
    with pytest.raises(ValueError, match="batch size"):
        ctl.command(np.zeros((2, 12)), np.zeros((2, 18)))


def test_bad_numbers_give_the_safe_command():
    ctl = SMC()
    x = np.zeros((5, 12))
    x[0, 0] = np.nan
    x[1, 9] = np.inf
    x[2, 4] = math.radians(88.0)
    ref = np.zeros((5, 18))
    ref[3, 2] = np.nan
    u, status, s = ctl.command(x, ref)
    assert list(status) == [STATUS_REJECTED] * 4 + [STATUS_OK]
    assert np.all(np.isfinite(u))
    np.testing.assert_allclose(u[:4, :4], NOMINAL.w_hover)
    np.testing.assert_array_equal(u[:4, 4:], 0.0)


class _ZeroRowSource:
    name = "broken"
    params = NOMINAL

    def reset(self, batch=1):
        pass

    def affine(self, x):
        a, g = model.affine(x)
        g = g.copy()
        g[:, 3, :] = g[:, 4, :]      # two equal rows: G G^T singular
        return a, g


def test_singular_g_gives_the_safe_command():
    u, status, _ = SMC(source=_ZeroRowSource()).command(np.zeros((1, 12)), np.zeros((1, 18)))
    assert status[0] == STATUS_SINGULAR
    np.testing.assert_allclose(u[0, :4], NOMINAL.w_hover)


def test_saturation_status():
    ref = np.zeros((1, 18))
    ref[0, 14] = 60.0         # 6 g upwards: more than the rotors can give
    u, status, _ = SMC().command(np.zeros((1, 12)), ref)
    assert status[0] == STATUS_SATURATED and np.max(u[0, :4]) == pytest.approx(NOMINAL.w_max)


def test_tracking_all_maneuvers_and_seeds():
    """The five maneuvers on the challenged plant, seeds 1-5, through the start-from-rest transient
    (20 s; the 100 s acceptance figures are in the reproduce report), and the nominal test trajectory."""
    trajs = [trajectory.maneuver(m) for m in range(1, 6) for _ in range(5)]
    seeds = [s for _ in range(1, 6) for s in range(1, 6)]
    res, _ = sim.simulate(SMC(), trajs, seeds, 20.0, Challenges.parse(None, all_on=True))
    for r in res:
        assert not r.diverged and r.tt_mae < 0.05, (r.trajectory, r.seed, r.tt_mae)
    res, _ = sim.simulate(SMC(), [trajectory.maneuver(5)], [1], 20.0)
    assert not res[0].diverged and res[0].tt_mae < 0.01
    assert res[0].tt_mae_axes[3] < 1e-4   # attitude converges fast


def test_gains_validation():
    with pytest.raises(ValueError, match="gains.K"):
        Gains(K=(1, 2, 3))


def test_compiled_loop_matches_the_plain_python_reference():
    """The CasADi MIL loop and the hand-written numpy loop (benchmark baseline) fly the same flight."""
    from tiltctl.app.benchmarks import plain_loop
    traj = trajectory.maneuver(5)
    x_plain, _ = plain_loop.run_loop(traj, 500, Gains())
    res, _ = sim.simulate(SMC(slew_dps=0), [traj], [1], 0.501, log_every=500)    # the paper's law
    np.testing.assert_allclose(res[0].log["x"][-1], x_plain, atol=1e-12)


class _NanSymbolicSource:
    """A source whose (inlined) model output is NaN: rejected, as the C glue does."""
    name, params = "nan", NOMINAL

    def reset(self, batch=1):
        pass

    def symbolic(self, x):
        import casadi as ca
        a, g = model.functions()["affine"](x, ca.DM(NOMINAL.vector()))
        return a + ca.DM([np.nan, 0, 0, 0, 0, 0]), g


def test_non_finite_inlined_model_is_rejected():
    u, status, _ = SMC(source=_NanSymbolicSource()).command(np.zeros((1, 12)), np.zeros((1, 18)))
    assert status[0] == STATUS_REJECTED
    np.testing.assert_allclose(u[0, :4], NOMINAL.w_hover)


@pytest.mark.parametrize("allocation", smc.ALLOCATIONS)
def test_the_law_divides_once_per_reciprocal(allocation):
    """A division costs 14 cycles on the Cortex-M4 and a multiplication 1 (issue 29): the law divides
    once per row norm (6), once per Cholesky diagonal of the 6 x 6 solve (6) and of the "ls" fit's
    4 x 4 (4); every other use multiplies by the reciprocal. smc.reciprocal
    is 1/x to the last bit, in float64 and float32."""
    import casadi as ca
    f = smc.law_function(smc.slew_reach(smc.SLEW_DPS, 1e-3), allocation)
    divisions = sum(f.instruction_id(k) == ca.OP_DIV for k in range(f.n_instructions()))
    assert divisions == 6 + 6 + (4 if allocation == "ls" else 0), divisions
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(1e-15, 1.0, 10_000), 10.0 ** rng.uniform(-15, 30, 10_000)])
    for dt in (np.float64, np.float32):
        v = x.astype(dt)
        assert np.array_equal(dt(0.5) * (dt(2.0) / v), dt(1.0) / v)
    xs = ca.SX.sym("x")
    assert float(ca.Function("r", [xs], [smc.reciprocal(xs)])(3.0)) == 1.0 / 3.0
