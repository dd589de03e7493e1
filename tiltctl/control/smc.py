"""The sliding-mode controller of the paper's section III.

    s = (x_dot - x_d_dot) + lambda (x - x_d)
    w = x_d_ddot + lambda (x_d_dot - x_dot) - a - K tanh(sigma s)        (equation "Gv")
    v = G^T (G G^T)^-1 w                                                 (minimum norm)
    beta_n = atan2(v_n, v_{n+4}),  w_n = (v_n^2 + v_{n+4}^2)^(1/4)

The law is built once as a CasADi expression (``law_function``); the Python controller evaluates it
in float64 and the code generator turns the very same expression into float32 C.  Two numerical
choices beyond the paper, both exact in real arithmetic:
  * the rows of G (and w) are scaled to unit norm before the solve: row scaling does not change the
    minimum-norm solution, and it brings G G^T from a condition number ~1e4 to ~1e2, which matters
    in float32;
  * G G^T is solved by an explicit Cholesky factorisation (fixed operation order, no pivoting, no
    library call), whose smallest pivot is an output: a pivot below ``PIVOT_MIN`` means G G^T is
    numerically singular and the command is replaced by the safe command.
Beyond the paper, the allocation can know the servo slew limit (``slew_dps`` > 0; 0 is the paper's
law).  The controller keeps beta_hat, its estimate of the servo angles (4 floats of controller state,
reset to the servos' initial angle 0, advanced once per step by the servo's own rule applied to what
was commanded), limits the commanded tilt to beta_hat +- slew*dt, and sets each rotor's w^2 to the
component of the desired rotor force (v_n, v_{n+4}) along the tilt it can reach.  It
removes the start-from-rest transient in which the paper's law asks for tilts the servos reach only
tens of milliseconds later, with the full thrust already along them (issue 12: seed 188 and the
random envelope trajectories diverged there).
Two slew-aware allocations (``allocation``): "clip" (issue 12) sets each w^2 as above, one rotor at a
time; "ls" (issue 26, the default) keeps the same slew-limited tilts and chooses the four w^2 together,
by a weighted least-squares fit of the whole wrench with the rotor forces along the reachable tilts
(``reachable_magnitudes``).  With the tilts fixed for a step the four w^2 still command the thrust and
the three torques (yaw through the rotors' drag and tangential thrust), so the fit gives the attitude
and yaw the wrench they asked for while the servos catch up, and the lateral force what the tilts can
give.  Whenever the paper's tilts are within reach both give the paper's command (the fit is then
exact but for its Tikhonov term LS_RHO: a relative 1e-8 at most in the tests, below float32's rounding).  Issue 26's study (tiltctl/app/benchmarks/slew_study.py): "clip" pays mostly in yaw, in a
limit cycle of the rate-limited tilts under the yaw loop's high gain that can last the whole flight
(on the nominal plant, where the paper's law never asks for more than the reach after the first 2 s);
"ls" pays only in the start from rest, where the reference's velocity asks for tilts of 40-85 deg
within milliseconds and a law that assumes a 150 deg/s servo needs a quarter of a second to tilt that
far.  The study's servo-match table: a law assuming the plant's own servo rate or a slower one never
diverged, one assuming a faster servo did; so slew_dps is the servo's rate, and the price on an ideal
servo is what assuming a real one costs.
a and G come from a pluggable source with ``affine(x (B,12)) -> (a (B,6), G (B,6,8))``: the exact
model (``ExactSource``) or the PDP networks (tiltctl.learning.pdp_source.PDPSource, tiltctl.learning.casadi_nets).
"""
from __future__ import annotations

import dataclasses
import functools

import casadi as ca
import numpy as np

from tiltctl.vehicle import model
from tiltctl.common.jit import BatchedCall, compiled
from tiltctl.vehicle.params import NOMINAL, VehicleParams

STATUS_OK, STATUS_SATURATED, STATUS_REJECTED, STATUS_SINGULAR = 0, 1, -1, -2
# Outside the source's validity envelope (its training data's range): flying on, or the safe output.
STATUS_OUTSIDE, STATUS_OUTSIDE_SAFE = 2, -4
STATUS_NAMES = {0: "ok", 1: "saturated", -1: "rejected-input", -2: "singular", 2: "outside-envelope",
                -4: "outside-envelope-safe"}
PIVOT_MIN = 1e-6    # on the unit-diagonal Gram matrix; ~1/cond^2 of the row-scaled G
# The slew limit the allocation assumes (deg/s): the challenged plant's servo (MODEL.md 7a, "0.4 s per
# 60 deg").  Issue 12's measurements: with it, 0/1000 (maneuver 5) and 0/200 (maneuvers 1-4) challenged
# seeds and 0/100 challenged random envelope trajectories diverge, against 20/100 with the paper's law
# (0 here).  A faster servo (600 deg/s) is flown correctly too: the limit is then never reached.
SLEW_DPS = 150.0
# "Told its servo": a law whose slew_dps is the plant's own servo rate (Challenges.servo_dps: 0, the
# paper's law, on an ideal servo), the value `sweep --slew` and a controllers file's group take for it.
SLEW_MATCHED = "matched"
# The slew-aware allocations (module docstring); ALLOCATION is the default with slew_dps > 0.  "ls"
# against "clip" on 100 random envelope trajectories of 30 s (`tiltctl evaluate --n 100 --duration 30`
# with each allocation): median TT-MAE nominal 0.0047 against 0.0073, challenged 0.0107 against 0.0117,
# neither diverging; its price is one 4 x 4 Cholesky fit per step (M4F: about 730 instructions).
ALLOCATIONS = ("clip", "ls")
ALLOCATION = "ls"
# "ls": the weights of the wrench rows (X, Y, Z, phi, theta, psi of the row-scaled G) in the fit of
# the rotor forces along the reachable tilts. The lateral rows weigh less: the tilts, not the four
# rotor speeds, make lateral force, and a full weight trades attitude and yaw for it (issue 26's
# measurements, 20 envelope trajectories, 30 s, nominal: median TT-MAE 0.0226 at lateral weight 1 over
# 10 s, 0.00497 at 0.5, 0.00428 at 0.3, 0.00438 at 0.2; clip 0.00716, the paper's law 0.00248).
LS_ROW_WEIGHTS = (0.3, 0.3, 1.0, 1.0, 1.0, 1.0)
LS_RHO = 1e-9          # Tikhonov term of the 4 x 4 fit, relative to its trace (keeps it positive definite)
INITIAL_BETA = 0.0  # rad: the servos' angle at a reset (flights start level, MODEL.md section 7)


def all_true(flags):
    """1 when every entry of a column of 0/1 comparisons is 1 (a CasADi product)."""
    out = flags[0]
    for i in range(1, flags.numel()):
        out = out * flags[i]
    return out


def all_finite(v):
    """1 when every entry of the CasADi column v is finite: NaN and +-inf both fail |v| < inf."""
    return all_true(ca.fabs(v) < ca.inf)


def slew_reach(slew_dps: float, dt: float) -> float:
    """The largest tilt change per control step (rad) the allocation assumes; 0 means unlimited."""
    if not (np.isfinite(slew_dps) and slew_dps >= 0):
        raise ValueError(f"slew_dps: expected a finite number >= 0 (deg/s; 0 = the paper's law), found {slew_dps!r}")
    return float(np.radians(slew_dps) * dt)


def servo_advance(beta_hat, beta_cmd, reach):
    """The servo's rule (tiltctl.vehicle.plant): beta_hat + clip(beta_cmd - beta_hat, +-reach)."""
    return beta_hat + ca.fmin(ca.fmax(beta_cmd - beta_hat, -reach), reach)


@dataclasses.dataclass(frozen=True)
class Gains:
    """Per-axis gains for (X, Y, Z, phi, theta, psi).

    Defaults: the tuning of MODEL.md section 12, checked here over maneuvers 1-5 and challenge
    seeds 1-20 (README, "Tuning"), with K_z 8 in place of its 5 (issue 26).  lambda sets the
    sliding-surface bandwidth (1/s), K the reaching acceleration (m/s^2, rad/s^2), sigma the tanh slope
    (boundary layer width 1/sigma).

    Why K_z 8: at twice the paper's parameter errors (kf -20 %, m +10 %) the thrust falls 27 % short of
    what the nominal model expects, about 2.7 m/s^2 at hover before the motor bias and the maneuver's own
    vertical acceleration, and K_z 5 could not hold it: on the grid's maneuver-5 flights (10 s, all
    challenges, servo 150 deg/s, seeds 1-2) one flight sank 0.9 m, median TT-MAE 0.171 against 0.015 at
    model error 0 (11.5x). With K_z 8: 0.027 (1.9x), and up to the paper's wind at most 1.9x; on 100
    envelope trajectories (30 s) the median TT-MAE moved from 0.0047 to 0.0045 nominal and from 0.0107
    to 0.0097 challenged, none diverging; on the test maneuver (100 s) the paper's law 0.00086 -> 0.00083
    nominal, the default law 0.00900 -> 0.00737 challenged (seed 1)."""

    lam: tuple[float, ...] = (1.5, 1.5, 1.3, 22.0, 22.0, 10.0)
    K: tuple[float, ...] = (2.2, 2.2, 8.0, 170.0, 170.0, 45.0)
    sigma: tuple[float, ...] = (50.0, 50.0, 30.0, 3.0, 3.0, 2.0)

    def __post_init__(self):
        for name in ("lam", "K", "sigma"):
            vals = getattr(self, name)
            if len(vals) != 6 or not all(np.isfinite(vals)) or min(vals) <= 0:
                raise ValueError(f"gains.{name}: expected 6 finite positive numbers, found {vals!r}")

    def vector(self) -> np.ndarray:
        return np.concatenate([self.lam, self.K, self.sigma]).astype(float)


def reciprocal(x):
    """1/x as a value the law multiplies by. CasADi rewrites y * (1/x) into y / x, one division per
    use: VDIV.F32 takes 14 cycles on the Cortex-M4 where VMUL.F32 takes 1 (issue 29: the exact SMC's
    row scaling and two Cholesky solves made 89 divisions a step). 0.5 * (2 / x) is 1/x bit for bit
    (scaling by 2 is exact short of overflow and subnormals, and the law's divisors are at least
    1e-15), and CasADi keeps it as it is, so each reciprocal is one division and its uses multiply."""
    return 0.5 * (2.0 / x)


def cholesky_solve(m, b, n: int):
    """Solve m y = b for symmetric positive definite m (n x n) with an explicit Cholesky
    factorisation; returns (y, smallest pivot before its square root). Each diagonal's reciprocal is
    taken once (n divisions, not n (n + 3) / 2)."""
    L = [[None] * n for _ in range(n)]
    inv = [None] * n
    pivots = []
    for j in range(n):
        d = m[j, j] - sum(L[j][k] ** 2 for k in range(j))
        pivots.append(d)
        L[j][j] = ca.sqrt(ca.fmax(d, 1e-30))
        inv[j] = reciprocal(L[j][j])
        for i in range(j + 1, n):
            L[i][j] = (m[i, j] - sum(L[i][k] * L[j][k] for k in range(j))) * inv[j]
    z = [None] * n
    for i in range(n):                       # L z = b
        z[i] = (b[i] - sum(L[i][k] * z[k] for k in range(i))) * inv[i]
    y = [None] * n
    for i in reversed(range(n)):             # L^T y = z
        y[i] = (z[i] - sum(L[k][i] * y[k] for k in range(i + 1, n))) * inv[i]
    pmin = pivots[0]
    for d in pivots[1:]:
        pmin = ca.fmin(pmin, d)
    return ca.vertcat(*y), pmin


def reachable_magnitudes(gs, ws, beta):
    """The "ls" allocation's rotor forces w^2 (4) along the tilts beta: the weighted least-squares fit
    min |Wr (gs D f - ws)|^2 + rho |f|^2 (D: 8 x 4, column n the rotor's direction (sin, cos) beta_n
    in its pair of v; Wr = diag(LS_ROW_WEIGHTS)) by the explicit Cholesky solve, then >= 0. A fixed
    operation count (one 4 x 4 factorisation); with the paper's tilts f = |v_pair| fits exactly."""
    rw = ca.DM(LS_ROW_WEIGHTS)
    sb = [ca.sin(beta[n]) for n in range(4)]
    cb = [ca.cos(beta[n]) for n in range(4)]
    m = ca.horzcat(*[(gs[:, n] * sb[n] + gs[:, n + 4] * cb[n]) * rw for n in range(4)])     # 6 x 4
    mtm = m.T @ m
    rho = LS_RHO * (mtm[0, 0] + mtm[1, 1] + mtm[2, 2] + mtm[3, 3])
    f, _ = cholesky_solve(mtm + rho * ca.DM.eye(4), m.T @ (rw * ws), 4)
    return ca.fmax(f, 0.0), sb, cb


def law_expr(xbar, xbar_dot, ref, a, g_mat, gains, w_max, beta_hat=None, reach=None, allocation=ALLOCATION):
    """The SMC law as CasADi expressions. ref = [x_d, x_d_dot, x_d_ddot] (18); g_mat 6x8;
    gains = [lambda (6), K (6), sigma (6)]. Returns w (4), beta (4), s (6), v (8), pivot, saturated,
    beta_next (4).  With ``reach`` (the tilt change per step the servos can make, rad) the allocation
    is slew-aware: beta is limited to beta_hat (4, the controller state) +- reach, w^2 is the desired
    rotor force projected on the reachable tilt, v is what that command gives, and beta_next is the
    servo rule applied to beta.  Without it (the paper's law) beta_next = beta.  ``allocation`` (with
    ``reach``): "clip", w^2 per rotor as just said, or "ls", the four w^2 fitted together to the wrench
    along the reachable tilts (reachable_magnitudes)."""
    if allocation not in ALLOCATIONS:
        raise ValueError(f"allocation: expected one of {ALLOCATIONS}, found {allocation!r}")
    lam, k_gain, sig = gains[0:6], gains[6:12], gains[12:18]
    xd, xd_dot, xd_ddot = ref[0:6], ref[6:12], ref[12:18]
    s = (xbar_dot - xd_dot) + lam * (xbar - xd)
    w_des = xd_ddot + lam * (xd_dot - xbar_dot) - a - k_gain * ca.tanh(sig * s)
    # Row equilibration, then the minimum-norm solution v = Gs^T (Gs Gs^T)^-1 ws.
    row_scale = ca.vertcat(*[reciprocal(ca.sqrt(ca.fmax(ca.sumsqr(g_mat[i, :]), 1e-30))) for i in range(6)])
    gs = ca.diag(row_scale) @ g_mat
    ws = row_scale * w_des
    y, pivot = cholesky_solve(gs @ gs.T, ws, 6)
    v = gs.T @ y
    beta = ca.vertcat(*[ca.atan2(v[n], v[n + 4]) for n in range(4)])
    if reach is None:
        w_raw = ca.vertcat(*[ca.sqrt(ca.sqrt(v[n] ** 2 + v[n + 4] ** 2)) for n in range(4)])
        beta_next = beta
    else:
        # w^2 = (v_n, v_{n+4}) . (sin beta, cos beta) = |v_pair| cos(beta - beta_raw)
        beta_raw = beta
        mag = ca.vertcat(*[ca.sqrt(v[n] ** 2 + v[n + 4] ** 2) for n in range(4)])
        # fmin/fmax return the other operand of a NaN, so the clip and the saturation would turn a
        # non-finite v (a broken model) into a finite command; nan_guard is exactly 0 for a finite
        # |v_pair| and NaN otherwise, and keeps the command non-finite (status rule 5: singular).
        nan_guard = ca.fmax(mag, 0.0) - mag
        beta = servo_advance(beta_hat, beta_raw, reach) + nan_guard
        if allocation == "ls":
            w2, sb, cb = reachable_magnitudes(gs, ws, beta)
            w_raw = ca.sqrt(w2) + nan_guard
            v = ca.vertcat(*[w2[n] * sb[n] for n in range(4)], *[w2[n] * cb[n] for n in range(4)])
        else:
            w2 = mag * ca.fmax(ca.cos(beta - beta_raw), 0.0)
            w_raw = ca.sqrt(w2) + nan_guard
            v = ca.vertcat(w2 * ca.sin(beta), w2 * ca.cos(beta))
        beta_next = servo_advance(beta_hat, beta, reach)
    w = ca.fmin(w_raw, w_max)
    saturated = ca.mmax(w_raw) > w_max
    return w, beta, s, v, pivot, saturated, beta_next


@functools.lru_cache(maxsize=None)
def law_function(reach: float | None = None, allocation: str = ALLOCATION) -> ca.Function:
    """smc_law(xbar[6], xbar_dot[6], ref[18], a[6], G[6x8], gains[18], w_max, beta_hat[4]) ->
    (w[4], beta[4], s[6], v[8], pivot, saturated, beta_next[4]); ``reach`` as in law_expr."""
    xbar, xbar_dot = ca.SX.sym("xbar", 6), ca.SX.sym("xbar_dot", 6)
    ref, a = ca.SX.sym("ref", 18), ca.SX.sym("a", 6)
    g_mat, gains, w_max = ca.SX.sym("G", 6, 8), ca.SX.sym("gains", 18), ca.SX.sym("w_max")
    beta_hat = ca.SX.sym("beta_hat", 4)
    outs = law_expr(xbar, xbar_dot, ref, a, g_mat, gains, w_max, beta_hat, reach, allocation)
    return ca.Function("smc_law", [xbar, xbar_dot, ref, a, g_mat, gains, w_max, beta_hat], list(outs),
                       ["xbar", "xbar_dot", "ref", "a", "G", "gains", "w_max", "beta_hat"],
                       ["w", "beta", "s", "v", "pivot", "saturated", "beta_next"])


PACK = {"w": slice(0, 4), "beta": slice(4, 8), "s": slice(8, 14), "v": slice(14, 22),
        "pivot": 22, "saturated": 23, "beta_next": slice(24, 28), "a": slice(28, 34),
        "G": slice(34, 82)}   # G column-major


def packed_law_function(symbolic_affine=None, reach: float | None = None, allocation: str = ALLOCATION) -> ca.Function:
    """The law with all outputs packed in one column (one conversion per call from Python).
    With ``symbolic_affine`` (x -> (a, G) as CasADi expressions) a and G are inlined:
    f(x[12], ref[18], gains[18], w_max, beta_hat[4]); otherwise
    f(x[12], ref[18], gains[18], w_max, beta_hat[4], a[6], G[6x8]). ``reach``, ``allocation`` as in law_expr."""
    x, ref = ca.SX.sym("x", 12), ca.SX.sym("ref", 18)
    gains, w_max, beta_hat = ca.SX.sym("gains", 18), ca.SX.sym("w_max"), ca.SX.sym("beta_hat", 4)
    if symbolic_affine is not None:
        a, g_mat = symbolic_affine(x)
        extra = []
    else:
        a, g_mat = ca.SX.sym("a", 6), ca.SX.sym("G", 6, 8)
        extra = [a, g_mat]
    outs = law_expr(x[:6], x[6:], ref, a, g_mat, gains, w_max, beta_hat, reach, allocation)
    # a and G go out too, so the caller can reject a non-finite model output before trusting the law.
    return ca.Function("smc_packed", [x, ref, gains, w_max, beta_hat, *extra],
                       [ca.vertcat(*outs, a, ca.vec(g_mat))])


@functools.lru_cache(maxsize=None)
def exact_law_function(params: VehicleParams, reach: float | None = None, allocation: str = ALLOCATION) -> ca.Function:
    affine = model.functions(params.layout)["affine"]
    pvec = ca.DM(params.vector())
    return packed_law_function(lambda x: affine(x, pvec), reach, allocation)


class ExactSource:
    """a and G from the nominal model (the controller's model: it never sees the plant's changes)."""

    name = "exact"

    def __init__(self, params: VehicleParams = NOMINAL):
        self.params = params
        self._fn = model.functions(params.layout)["affine"]
        self._maps = {}

    def law(self, reach: float | None = None, allocation: str = ALLOCATION) -> ca.Function:
        if allocation == ALLOCATION:
            return exact_law_function(self.params, reach)
        return exact_law_function(self.params, reach, allocation)

    def reset(self, batch: int = 1) -> None:
        pass

    def affine(self, x: np.ndarray):
        b = x.shape[0]
        fn = self._maps.get(b) or self._maps.setdefault(b, self._fn.map(b))
        a, g = fn(x.T, self.params.vector())
        return np.asarray(a).T, np.asarray(g).reshape(6, b, 8).transpose(1, 0, 2)


class SMC:
    """The sliding-mode controller for a batch of flights. ``command`` never raises on bad numbers:
    it returns the safe command (nominal hover speed, zero tilt) with a status per flight.
    ``slew_dps`` > 0: the slew-aware allocation (module docstring; ``allocation`` "clip" or "ls", None
    the default ALLOCATION; ignored with slew_dps 0) for the control period ``dt``; the
    controller then carries beta_hat from one call to the next (one row per flight: ``reset(batch)``
    sizes it, and a call with another batch size is an error)."""

    def __init__(self, source=None, gains: Gains | None = None, params: VehicleParams = NOMINAL,
                 slew_dps: float = SLEW_DPS, dt: float = 1e-3, allocation: str | None = None):
        self.source = source or ExactSource(params)
        self.gains = gains or Gains()
        self.params = params
        self.slew_dps = float(slew_dps)
        self._reach = slew_reach(self.slew_dps, dt) if self.slew_dps > 0 else None
        self.allocation = ALLOCATION if allocation is None else allocation
        if self.allocation not in ALLOCATIONS:
            raise ValueError(f"allocation: expected one of {ALLOCATIONS}, found {self.allocation!r}")
        self._beta_hat = None
        self._exact = isinstance(self.source, ExactSource)
        # Sources that can be written as CasADi expressions are inlined into one compiled function.
        if self._exact:
            law, self._fused = self.source.law(self._reach, self.allocation), True
        elif hasattr(self.source, "symbolic"):
            law, self._fused = packed_law_function(self.source.symbolic, self._reach, self.allocation), True
        else:
            law, self._fused = packed_law_function(None, self._reach, self.allocation), False
        self._law_expr = law                # the SX function, for the compiled closed loop (loop_step)
        self._law = compiled(law)
        self._calls = {}
        self.safe_u = np.r_[[params.w_hover] * 4, [0.0] * 4]
        self._g_level = model.affine(np.zeros(12), params)[1]   # stand-in G for rejected rows
        self._limits = np.array(model.STATE_LIMITS)
        # A learned source may carry its training envelope (tiltctl.learning.envelope) and the policy
        # beyond it ("fly": flagged, "safe": the safe output), as firmware_c/tilt_ctl.c applies them.
        self._envelope = getattr(self.source, "envelope", None)
        self._outside_safe = getattr(self.source, "outside", "fly") == "safe"

    @property
    def name(self) -> str:
        return "smc" if self._exact else f"neural-smc ({self.source.name})"

    @property
    def envelope(self):
        """The source's validity envelope (tiltctl.learning.envelope.Envelope) or None."""
        return self._envelope

    @property
    def stateful(self) -> bool:
        """True when a command depends on earlier ones (beta_hat, or a stateful source)."""
        return self._reach is not None or bool(getattr(self.source, "stateful", False))

    def reset(self, batch: int = 1) -> None:
        self.source.reset(batch)
        self._beta_hat = np.full((batch, 4), INITIAL_BETA)

    def _state(self, b: int) -> np.ndarray:
        if self._beta_hat is None:
            self._beta_hat = np.full((b, 4), INITIAL_BETA)
        if self._beta_hat.shape[0] != b:
            raise ValueError(f"x: batch size {b} differs from the controller state's {self._beta_hat.shape[0]}; "
                             "call reset(batch) first")
        return self._beta_hat

    def loop_step(self) -> "ca.Function | None":
        """The whole of ``command`` as one CasADi function, for the compiled closed loop
        (tiltctl.vehicle.sim): ctl_step(x[12], ref[18], beta_hat[4]) -> (u[8], status, beta_next[4]), with
        command's rules (a rejected input, a non-finite model output, singular, saturated, the safe output
        and beta_hat's advance towards it) except the envelope's flag, which the loop adds from the states
        flown: under the "fly" policy it changes no command. None where command needs Python: a source
        without a CasADi form (the stateful LSTM PDP) or the "safe" policy beyond an envelope."""
        if not self._fused or (self._envelope is not None and self._outside_safe):
            return None
        x, ref, bh = ca.SX.sym("x", 12), ca.SX.sym("ref", 18), ca.SX.sym("beta_hat", 4)
        valid = all_true(ca.fabs(x) <= ca.DM(self._limits)) * all_finite(ref)
        xs, refs = ca.if_else(valid, x, 0.0), ca.if_else(valid, ref, 0.0)
        out = self._law_expr(xs, refs, ca.DM(self.gains.vector()), self.params.w_max, bh)
        if not self._exact:
            valid = valid * all_finite(out[PACK["a"]]) * all_finite(out[PACK["G"]])
        u, s = out[0:8], out[PACK["s"]]
        status = ca.if_else(out[PACK["saturated"]] > 0, float(STATUS_SATURATED), float(STATUS_OK))
        singular = valid * (1 - (out[PACK["pivot"]] >= PIVOT_MIN))
        singular = ca.logic_or(singular, valid * (1 - all_finite(u) * all_finite(s)))
        status = ca.if_else(singular, float(STATUS_SINGULAR), status)
        status = ca.if_else(valid, status, float(STATUS_REJECTED))
        unsafe = status < 0
        u = ca.if_else(unsafe, ca.DM(self.safe_u), u)
        nxt = out[PACK["beta_next"]]
        if self._reach is not None:
            towards = bh + ca.fmin(ca.fmax(u[4:] - bh, -self._reach), self._reach)
            nxt = ca.if_else(unsafe, towards, nxt)
        else:
            nxt = ca.if_else(unsafe, u[4:], nxt)
        return ca.Function("ctl_step", [x, ref, bh], [u, status, nxt], ["x", "ref", "beta_hat"],
                           ["u", "status", "beta_next"])

    def initial_state(self, batch: int) -> np.ndarray:
        """The state loop_step carries, at a reset: beta_hat (batch, 4)."""
        return np.full((batch, 4), INITIAL_BETA)

    def _batched_law(self, b: int) -> BatchedCall:
        call = BatchedCall(self._law, b)
        call.args[2][...] = self.gains.vector()      # constant inputs are written once
        call.args[3][...] = self.params.w_max
        self._calls[b] = call
        return call

    def command(self, x: np.ndarray, ref: np.ndarray):
        """x (B, 12), ref (B, 18) -> u (B, 8), status (B,), s (B, 6)."""
        b = x.shape[0]
        valid = np.isfinite(x).all(axis=1) & np.isfinite(ref).all(axis=1)
        with np.errstate(invalid="ignore"):
            valid &= (np.abs(x) <= self._limits).all(axis=1)
        if valid.all():
            xs, refs = x, ref
        else:
            xs, refs = np.where(valid[:, None], x, 0.0), np.where(valid[:, None], ref, 0.0)
        call = self._calls.get(b) or self._batched_law(b)
        beta_hat = self._state(b)
        call.args[4][...] = beta_hat
        if self._fused:
            out = call.call(xs, refs)[0]
        else:
            a, g = self.source.affine(xs)
            valid &= np.isfinite(a).all(axis=1) & np.isfinite(g).all(axis=(1, 2))
            if not valid.all():
                a = np.where(valid[:, None], a, 0.0)
                g = np.where(valid[:, None, None], g, self._g_level)
            # one flight's G goes in column-major: its 48 values are G.T row by row
            out = call.call(xs, refs, None, None, None, a, g.transpose(0, 2, 1).reshape(b, 48))[0]
        if self._fused and not self._exact:
            # The nets' a and G are checked (as the C does); the exact model's are finite for every
            # input within the limits, and a non-finite one would still end as singular below.
            valid &= np.isfinite(out[:, PACK["a"]]).all(axis=1) & np.isfinite(out[:, PACK["G"]]).all(axis=1)
        u = out[:, 0:8].copy()
        s = out[:, PACK["s"]].copy()
        status = np.where(out[:, PACK["saturated"]] > 0, STATUS_SATURATED, STATUS_OK).astype(np.int32)
        singular = valid & ~(out[:, PACK["pivot"]] >= PIVOT_MIN)
        singular |= valid & ~(np.isfinite(u).all(axis=1) & np.isfinite(s).all(axis=1))
        status[singular] = STATUS_SINGULAR
        if self._envelope is not None:
            outside = valid & self._envelope.outside(xs)
            if self._outside_safe:
                status[outside] = STATUS_OUTSIDE_SAFE
            else:
                status[outside & (status >= 0)] = STATUS_OUTSIDE
        status[~valid] = STATUS_REJECTED
        unsafe = status < 0
        u[unsafe] = self.safe_u
        s[unsafe] = 0.0
        # beta_hat follows what was commanded: the law's next value, or the servo rule towards the
        # safe output's zero tilt (tilt_ctl.c does the same).
        nxt = out[:, PACK["beta_next"]]
        if self._reach is not None and unsafe.any():
            b0 = beta_hat[unsafe]
            nxt = nxt.copy()
            nxt[unsafe] = b0 + np.clip(u[unsafe, 4:] - b0, -self._reach, self._reach)
        elif unsafe.any():
            nxt = np.where(unsafe[:, None], u[:, 4:], nxt)
        self._beta_hat = np.array(nxt, dtype=float)
        return u, status, s
