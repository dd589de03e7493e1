"""The plant (truth): rigid body + actuators, with the paper's four challenges (MODEL.md section 7).

Plant state per flight: [x (12), w (4), beta (4)].  The controller's command (w_cmd, beta_cmd) is held
over each control step (zero-order hold).  Within a step the actuator trajectories are known in
closed form (exact first-order motor lag, linear servo slew), and the body is integrated with RK4 on
``substeps`` sub-intervals, sampling the actuators exactly at each RK4 stage time.  The whole step is
one compiled CasADi function, mapped over a batch of flights.
"""
from __future__ import annotations

import dataclasses
import functools
import math

import casadi as ca
import numpy as np

from tiltctl.vehicle import model
from tiltctl.common.jit import BatchedCall, compiled
from tiltctl.vehicle.params import NOMINAL, VehicleParams, challenged
from tiltctl.vehicle.vehicles import Vehicle  # noqa: F401 - Challenges.vehicle's type

CHALLENGES = ("motor-lag", "servo-rate", "actuation-error", "params", "wind")
NS = model.NX + 8


class ChallengeError(ValueError):
    pass


@dataclasses.dataclass(frozen=True)
class Challenges:
    """Which of the paper's challenges are on, and their settings (defaults: MODEL.md decisions)."""

    motor_lag: bool = False
    servo_rate: bool = False
    actuation_error: bool = False
    params: bool = False
    wind: bool = False
    motor_tau: float = 100e-6            # s, first-order BLDC lag (a)
    servo_rate_dps: float = 150.0        # deg/s slew limit: "0.4 s per 60 deg" (a)
    actuation_mode: str = "bias"         # "bias": drawn once per run; "noise": redrawn every step (b)
    e_plant: float = 0.06                # m, unmodelled CG offset (c, option B)
    wind_t_on: float = 0.0               # s, wind step time (d)
    # The vehicle the plant is (tiltctl.vehicle.vehicles.Vehicle; None: the nominal one). The other
    # challenges act on it; the params challenge (the paper's changes to the nominal vehicle) is the
    # vehicle's business then and stays off: stacked, "paper" would be the paper's changes twice.
    vehicle: "Vehicle | None" = None

    def __post_init__(self):
        if self.vehicle is not None and self.params:
            object.__setattr__(self, "params", False)

    @classmethod
    def parse(cls, text: str | None, all_on: bool = False, **settings) -> "Challenges":
        """From '--challenge motor-lag,wind' or '--challenged' (all)."""
        names = set(CHALLENGES) if all_on else set()
        if text:
            for item in (s.strip() for s in text.split(",")):
                if item not in CHALLENGES:
                    raise ChallengeError(f"--challenge: unknown challenge {item!r}; expected a comma-separated "
                                         f"list of {', '.join(CHALLENGES)}")
                names.add(item)
        if settings.get("actuation_mode", "bias") not in ("bias", "noise"):
            raise ChallengeError("actuation_mode: expected 'bias' or 'noise'")
        return cls(**{n.replace("-", "_"): True for n in names}, **settings)

    @property
    def names(self) -> list[str]:
        return [n for n in CHALLENGES if getattr(self, n.replace("-", "_"))]

    @property
    def servo_dps(self) -> float:
        """The plant's servo slew rate (deg/s), 0 for the ideal servo (no servo-rate challenge): what a
        slew-aware law told its servo plans with (tiltctl.control.smc: slew_dps 0 is the paper's law)."""
        return float(self.servo_rate_dps) if self.servo_rate else 0.0

    def plant_params(self, nominal: VehicleParams = NOMINAL) -> VehicleParams:
        if self.vehicle is not None:
            return self.vehicle.params
        return challenged(nominal, self.e_plant) if self.params else nominal

    @property
    def vehicle_name(self) -> str:
        return self.vehicle.name if self.vehicle is not None else "nominal"


@dataclasses.dataclass(frozen=True)
class Draw:
    """The random quantities of one run, drawn in a fixed order from the seed (so switching one
    challenge on or off never changes another's draw)."""

    eps_motor: np.ndarray   # (4,) relative error on commanded w
    eps_servo: np.ndarray   # (4,) relative error on commanded beta
    wind: np.ndarray        # (3,) inertial force, N
    rng: np.random.Generator  # stream for per-step noise

    @classmethod
    def from_seed(cls, seed: int, nominal: VehicleParams = NOMINAL) -> "Draw":
        rng = np.random.default_rng(seed)
        eps_m = rng.uniform(0.04, 0.10, 4) * rng.choice([-1.0, 1.0], 4)
        eps_s = rng.uniform(0.01, 0.05, 4) * rng.choice([-1.0, 1.0], 4)
        mag = rng.uniform(0.05, 0.10) * nominal.m * nominal.g
        chi = rng.uniform(0.0, 2.0 * math.pi)
        return cls(eps_m, eps_s, np.array([mag * math.cos(chi), mag * math.sin(chi), 0.0]), rng)


def _actuators(w0, b0, w_cmd, b_cmd, tau, decay_on, rate, rate_on, t):
    """Actuator state at time t into the step (exact solutions of the lag and the slew)."""
    decay = ca.if_else(decay_on, ca.exp(-t / ca.fmax(tau, 1e-12)), 0.0)
    w = w_cmd + (w0 - w_cmd) * decay
    d = b_cmd - b0
    b = ca.if_else(rate_on, b0 + ca.fmin(ca.fmax(d, -rate * t), rate * t), b_cmd)
    return w, b


@functools.lru_cache(maxsize=None)
def step_function(layout: str, substeps: int) -> ca.Function:
    """step(xs[20], cmd[8], p[9], f_ext[3], cfg[5]) -> xs_next[20]; cfg = [dt, tau, lag_on, rate, rate_on]."""
    return rk4_step_function(model.functions(layout)["accel"], substeps)


def rk4_step_function(accel: ca.Function, substeps: int, inline: bool = True) -> ca.Function:
    """One control step of RK4 on ``substeps`` sub-intervals for an acceleration function
    accel(x[12], u[8], p[9], f_ext[3]) -> x_bar_ddot[6], with the actuators solved exactly.
    ``inline=False`` keeps accel a called function (an MX graph): for a large accel, such as a learned
    model's networks, 16 inlined copies would be too big to compile."""
    sym = ca.SX if inline else ca.MX
    xs = sym.sym("xs", NS)
    cmd = sym.sym("cmd", 8)
    p = sym.sym("p", model.NP)
    f_ext = sym.sym("f_ext", 3)
    cfg = sym.sym("cfg", 5)
    dt, tau, lag_on, rate, rate_on = (cfg[i] for i in range(5))
    w0, b0 = xs[12:16], xs[16:20]
    w_cmd, b_cmd = cmd[:4], cmd[4:]
    h = dt / substeps

    def deriv(x, t):
        w, b = _actuators(w0, b0, w_cmd, b_cmd, tau, lag_on, rate, rate_on, t)
        return ca.vertcat(x[6:12], accel(x, ca.vertcat(w, b), p, f_ext))

    x = xs[:12]
    for j in range(substeps):
        t0 = j * h
        k1 = deriv(x, t0)
        k2 = deriv(x + 0.5 * h * k1, t0 + 0.5 * h)
        k3 = deriv(x + 0.5 * h * k2, t0 + 0.5 * h)
        k4 = deriv(x + h * k3, t0 + h)
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    w1, b1 = _actuators(w0, b0, w_cmd, b_cmd, tau, lag_on, rate, rate_on, dt)
    return ca.Function("plant_step", [xs, cmd, p, f_ext, cfg], [ca.vertcat(x, w1, b1)])


class Plant:
    """A batch of B flights of the true vehicle, each with its own challenge draw."""

    def __init__(self, challenges: Challenges, seeds, nominal: VehicleParams = NOMINAL,
                 dt: float = 1e-3, substeps: int = 4, step_fn: ca.Function | None = None):
        self.challenges = challenges
        self.nominal = nominal
        self.params = challenges.plant_params(nominal)
        self.dt = dt
        self.seeds = list(seeds)
        self.batch = len(self.seeds)
        self.draws = [Draw.from_seed(s, nominal) for s in self.seeds]
        self.step_fn = step_fn or step_function(self.params.layout, substeps)   # uncompiled: the compiled loop's
        self._step = BatchedCall(compiled(self.step_fn), self.batch)
        c = challenges
        # Per-flight step configuration, one row per flight (the sweep varies the servo rate per flight).
        self.cfg = np.tile([dt, c.motor_tau, float(c.motor_lag), math.radians(c.servo_rate_dps),
                            float(c.servo_rate)], (self.batch, 1))
        self._step.args[2][...] = self.params.vector()
        self.state = np.zeros((self.batch, NS))

    def reset(self, x0=None) -> None:
        """Start at x0 (default: rest at the origin) with the rotors at the nominal hover speed."""
        self.state = np.zeros((self.batch, NS))
        if x0 is not None:
            self.state[:, :12] = x0
        self.state[:, 12:16] = self.nominal.w_hover

    @property
    def x(self) -> np.ndarray:
        return self.state[:, :12]

    def wind(self, t: float) -> np.ndarray:
        on = self.challenges.wind and t >= self.challenges.wind_t_on
        return np.array([d.wind if on else np.zeros(3) for d in self.draws])

    def winds(self, t: np.ndarray) -> np.ndarray:
        """wind(t) at each of the times t (n,): (B, n, 3), the same numbers."""
        on = (t >= self.challenges.wind_t_on) if self.challenges.wind else np.zeros(len(t), dtype=bool)
        return np.where(on[None, :, None], np.array([d.wind for d in self.draws])[:, None, :], 0.0)

    @property
    def per_step_noise(self) -> bool:
        """The actuation errors are redrawn every step (from each flight's stream, in Python)."""
        return self.challenges.actuation_error and self.challenges.actuation_mode != "bias"

    def loop_constants(self) -> np.ndarray:
        """What the compiled loop's step holds for each flight, (B, NP + 5 + 8 + 1): the parameter row,
        the step configuration, the factors actual_commands applies (1 + the bias; 1 without actuation
        errors: the same numbers, x * 1 is x) and the rotor-speed limit."""
        if self.per_step_noise:
            raise ValueError("per-step actuation noise is drawn in Python: no compiled loop")
        if self.challenges.actuation_error:
            mult = np.array([np.r_[1.0 + d.eps_motor, 1.0 + d.eps_servo] for d in self.draws])
        else:
            mult = np.ones((self.batch, 8))
        return np.hstack([self._step.args[2], self.cfg, mult, np.full((self.batch, 1), self.params.w_max)])

    def actual_commands(self, u: np.ndarray) -> np.ndarray:
        """Apply the actuation errors (challenge b) and the rotor-speed limit to commands u (B, 8)."""
        u = np.array(u, dtype=float)
        if self.challenges.actuation_error:
            if self.challenges.actuation_mode == "bias":
                eps_m = np.array([d.eps_motor for d in self.draws])
                eps_s = np.array([d.eps_servo for d in self.draws])
            else:
                eps_m = np.array([d.rng.uniform(0.04, 0.10, 4) * d.rng.choice([-1.0, 1.0], 4) for d in self.draws])
                eps_s = np.array([d.rng.uniform(0.01, 0.05, 4) * d.rng.choice([-1.0, 1.0], 4) for d in self.draws])
            u[:, :4] *= 1.0 + eps_m
            u[:, 4:] *= 1.0 + eps_s
        u[:, :4] = np.clip(u[:, :4], 0.0, self.params.w_max)
        return u

    def step(self, u: np.ndarray, t: float, active=None) -> None:
        """Advance every flight by one control period under commands u (B, 8) applied from time t.
        Flights with active[i] False are frozen (diverged)."""
        cmd = self.actual_commands(u)
        nxt = self._step.call(self.state, cmd, None, self.wind(t), self.cfg)[0]
        if active is None:
            self.state = nxt.copy()
        else:
            self.state[active] = nxt[active]
