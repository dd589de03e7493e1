"""Closed-loop simulation (model in the loop): a batch of flights flown in lockstep at the control rate.

TT-MAE (trajectory-tracking mean absolute error) is the mean over every control step and over the six
coordinates of |x_bar - x_bar_d| (metres and radians); ``tt_mae_axes`` are the six per-axis means.
A flight diverges when its state stops being finite, a position error exceeds DIVERGE_POS, an angle
error exceeds DIVERGE_ANGLE or |theta| leaves the Euler envelope; it is frozen from then on and its
TT-MAE covers the part flown.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np
from tqdm import tqdm

from tiltctl.vehicle import model
from tiltctl.vehicle.params import NOMINAL, VehicleParams
from tiltctl.vehicle.plant import Challenges, Plant
from tiltctl.vehicle.trajectory import Sinusoid

DIVERGE_POS = 5.0      # m
DIVERGE_ANGLE = 1.0    # rad
LOG_FIELDS = ("t", "x", "ref", "u", "status", "u_actual", "xbar_ddot")


@dataclasses.dataclass
class FlightResult:
    trajectory: str
    seed: int
    challenges: list
    steps: int
    tt_mae: float
    tt_mae_axes: list
    diverged: bool
    t_diverge: float | None
    max_abs_beta_deg: float
    max_w: float
    status_counts: dict
    log: dict            # arrays at the log rate, keys LOG_FIELDS

    def summary(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("log")
        return d


def simulate(controller, trajectories: list[Sinusoid], seeds: list[int], duration: float,
             challenges: Challenges = Challenges(), nominal: VehicleParams = NOMINAL,
             dt: float = 1e-3, substeps: int = 4, log_every: int = 100, progress: bool = False,
             plant=None, x0=None) -> tuple[list[FlightResult], float]:
    """Fly B = len(trajectories) flights (trajectory i with challenge seed i) for ``duration`` s.
    ``plant`` overrides the true plant (e.g. the learned-model simulator). Returns (results, wall_s)."""
    if len(trajectories) != len(seeds):
        raise ValueError("trajectories and seeds: one seed per flight expected")
    if not (duration > 0 and np.isfinite(duration)):
        raise ValueError(f"duration: expected a positive number of seconds, found {duration!r}")
    b = len(trajectories)
    n_steps = int(round(duration / dt))
    plant = plant or Plant(challenges, seeds, nominal, dt, substeps)
    plant.reset(x0)
    controller.reset(b)
    active = np.ones(b, dtype=bool)
    t_div = [None] * b
    steps_flown = np.zeros(b, dtype=np.int64)
    err_sum = np.zeros((b, 6))
    max_beta = np.zeros(b)
    max_w = np.zeros(b)
    codes = (-4, -2, -1, 0, 1, 2)               # the controllers' status codes (tiltctl.control.smc.STATUS_NAMES)
    status_counts = np.zeros((b, len(codes)), dtype=np.int64)
    # All flights' references in one vectorised evaluation per step.
    amp, nu, ph, off = (np.stack([tr.arrays()[i] for tr in trajectories]) for i in range(4))
    logs = {k: [] for k in LOG_FIELDS}
    t0 = time.perf_counter()
    bar = tqdm(total=n_steps, disable=None if progress else True, unit="step", mininterval=0.5, leave=False,
               desc=f"simulate {b} flight(s)")
    for k in range(n_steps):
        t = k * dt
        arg = nu * t + ph
        sn, cs = np.sin(arg), np.cos(arg)
        ref = np.concatenate([off + amp * sn, amp * nu * cs, -amp * nu * nu * sn], axis=1)
        x = plant.x
        u, status, _ = controller.command(x, ref)
        err = np.abs(x[:, :6] - ref[:, :6])
        bad = ~np.isfinite(x).all(axis=1)
        with np.errstate(invalid="ignore"):
            bad |= (err[:, :3] > DIVERGE_POS).any(axis=1) | (err[:, 3:5] > DIVERGE_ANGLE).any(axis=1)
            bad |= np.abs(x[:, 4]) > model.THETA_ENVELOPE
        newly = bad & active
        for i in np.flatnonzero(newly):
            t_div[i] = t
        active &= ~bad
        if not active.any():
            break
        err_sum[active] += err[active]
        steps_flown[active] += 1
        max_beta[active] = np.maximum(max_beta[active], np.abs(u[active, 4:]).max(axis=1))
        max_w[active] = np.maximum(max_w[active], u[active, :4].max(axis=1))
        for j, code in enumerate(codes):
            status_counts[:, j] += active & (status == code)
        if k % log_every == 0:
            ua = plant.actual_commands(u)
            logs["t"].append(np.full(b, t))
            logs["x"].append(x.copy())
            logs["ref"].append(ref)
            logs["u"].append(u)
            logs["status"].append(status)
            logs["u_actual"].append(ua)
            xa = np.where(active[:, None], x, 0.0)
            logs["xbar_ddot"].append(model.accel(xa, ua, plant.params, plant.wind(t)))
        plant.step(u, t, active)
        if k % 1000 == 999:
            bar.update(1000)
    bar.close()
    wall = time.perf_counter() - t0
    stacked = {k: np.stack(v, axis=1) if v else np.zeros((b, 0)) for k, v in logs.items()}
    results = []
    for i in range(b):
        n = max(int(steps_flown[i]), 1)
        keep = stacked["t"][i] <= (t_div[i] if t_div[i] is not None else np.inf)
        results.append(FlightResult(
            trajectory=trajectories[i].name, seed=int(seeds[i]), challenges=challenges.names,
            steps=int(steps_flown[i]), tt_mae=float(err_sum[i].mean() / n),
            tt_mae_axes=[float(v) for v in err_sum[i] / n], diverged=t_div[i] is not None,
            t_diverge=t_div[i], max_abs_beta_deg=float(np.degrees(max_beta[i])), max_w=float(max_w[i]),
            status_counts={str(c): int(n) for c, n in zip(codes, status_counts[i]) if n},
            log={k: v[i][keep] for k, v in stacked.items()}))
    return results, wall
