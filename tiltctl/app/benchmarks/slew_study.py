"""Where the slew-aware allocation pays its tracking price (issue 26, part 1).

``python -m tiltctl.app.benchmarks.slew_study [--n N] [--duration S] [--out DIR]`` flies the same random
envelope trajectories (``tiltctl evaluate``'s draw: seed 0, challenge seed i + 1) on the nominal plant
with each law (the paper's, slew 0; last round's slew-aware "clip" and issue 26's "ls") and splits
each axis' absolute tracking error by phase of the flight:

* ``start``: the first START_S seconds (the vehicle starts at rest, the reference with velocity);
* ``reversal``: within REVERSAL_S of a zero of that axis' reference velocity (a reversal);
* ``steady``: the rest.

Per law, axis and phase: the error summed over steps and flights divided by the total step count of
the flight (so the phases of an axis add up to its TT-MAE contribution), and the median over flights
of the whole TT-MAE. For the paper's law it also measures the commanded tilt rate: how often and by
how much it exceeds the servo's 150 deg/s, and, on those steps, the least worst tilt change any
allocation with the same wrench could command (the 2-dimensional null space of G: found by bisection
on a linear feasibility problem per step, for a sample of the steps): the part of the excess that is
the null space's choice, not the demanded wrench's. Writes ``slew_study.json`` and ``slew_study.png``.

``--servo-match`` instead flies the default allocation at each assumed servo rate (0: the paper's law)
on plants whose only challenge is the servo's slew limit, at each rate (and the ideal servo): where the
price on the ideal servo comes from (assuming a slow servo) and why it cannot be dropped (assuming a
faster servo than the plant's diverges).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from tiltctl.control import smc
from tiltctl.vehicle import model, sim
from tiltctl.vehicle.params import NOMINAL
from tiltctl.vehicle.plant import Challenges
from tiltctl.vehicle.trajectory import AXES, PAPER_ENVELOPE

START_S = 2.0
REVERSAL_S = 0.5
PHASES = ("start", "reversal", "steady")
DT = 1e-3


class Recorder:
    """Wraps a controller: keeps |x_bar - x_bar_d| per step and axis and the commanded tilts."""

    def __init__(self, inner, n_steps: int):
        self.inner, self.n_steps = inner, n_steps
        self.k = 0

    def reset(self, batch: int = 1) -> None:
        self.inner.reset(batch)
        self.err = np.zeros((self.n_steps, batch, 6), np.float32)
        self.beta = np.zeros((self.n_steps, batch, 4))
        self.x = np.zeros((self.n_steps, batch, 12), np.float32)
        self.w = np.zeros((self.n_steps, batch, 4))
        self.k = 0

    def command(self, x, ref):
        u, status, s = self.inner.command(x, ref)
        if self.k < self.n_steps:
            self.err[self.k] = np.abs(x[:, :6] - ref[:, :6])
            self.beta[self.k] = u[:, 4:]
            self.w[self.k] = u[:, :4]
            self.x[self.k] = x
        self.k += 1
        return u, status, s


def phase_masks(trajs, n_steps: int) -> np.ndarray:
    """(n_steps, B, 6) phase index per step, flight and axis (0 start, 1 reversal, 2 steady)."""
    t = np.arange(n_steps) * DT
    out = np.full((n_steps, len(trajs), 6), 2, np.int8)
    for b, tr in enumerate(trajs):
        amp, nu, ph, _ = tr.arrays()
        for i in range(6):
            if nu[i] > 0 and amp[i] != 0:
                # reference velocity amp nu cos(nu t + ph) = 0 at nu t + ph = pi/2 + k pi
                arg = nu[i] * t + ph[i]
                dist = np.abs(((arg - np.pi / 2 + np.pi / 2) % np.pi) - np.pi / 2) / nu[i]
                out[dist <= REVERSAL_S, b, i] = 1
    out[t < START_S] = 0
    return out


def _feasible_2d(a_ub, b_ub, tol=1e-9) -> bool:
    """Is {z in R^2: a_ub z <= b_ub} non-empty? Its vertices are intersections of two of the lines;
    a non-empty region with a vertex has one there (the region here is a cone's slice with one)."""
    scale = np.maximum(np.abs(a_ub).max(axis=1), 1e-300)
    a, b = a_ub / scale[:, None], b_ub / scale
    m = len(b)
    i, j = np.triu_indices(m, 1)
    det = a[i, 0] * a[j, 1] - a[i, 1] * a[j, 0]
    good = np.abs(det) > 1e-12
    i, j, det = i[good], j[good], det[good]
    z0 = (b[i] * a[j, 1] - b[j] * a[i, 1]) / det
    z1 = (a[i, 0] * b[j] - a[j, 0] * b[i]) / det
    viol = a[:, 0:1] * z0 + a[:, 1:2] * z1 - b[:, None]
    bound = tol * (1.0 + np.abs(b)[:, None] + np.abs(z0) + np.abs(z1))
    return bool((viol <= bound).all(axis=0).any())


def min_tilt_change(g, v, beta_prev, iters: int = 40):
    """The smallest max_n |tilt change| (rad) over every v' with G v' = G v (v' = v + N z), from the
    tilts beta_prev: bisection on tan(tau) with a 2-dimensional linear feasibility problem in z."""
    gs = g / np.linalg.norm(g, axis=1, keepdims=True)
    _, _, vt = np.linalg.svd(gs)
    nmat = vt[6:].T * np.linalg.norm(v)               # 8 x 2 null-space basis (scaled like v)
    sb, cb = np.sin(beta_prev), np.cos(beta_prev)
    # pair n: parallel q = v_n sin b + v_{n+4} cos b, perpendicular p = v_n cos b - v_{n+4} sin b
    par = np.zeros((4, 8))
    perp = np.zeros((4, 8))
    for n in range(4):
        par[n, n], par[n, n + 4] = sb[n], cb[n]
        perp[n, n], perp[n, n + 4] = cb[n], -sb[n]
    lo, hi = 0.0, np.pi / 2
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        tt = np.tan(mid)
        # |p| <= tt q  <=>  p - tt q <= 0 and -p - tt q <= 0 (so q >= 0)
        a_ub = np.vstack([(perp - tt * par) @ nmat, (-perp - tt * par) @ nmat])
        b_ub = -np.concatenate([(perp - tt * par) @ v, (-perp - tt * par) @ v])
        if _feasible_2d(a_ub, b_ub):
            hi = mid
        else:
            lo = mid
    return hi


def fly(ctrl, trajs, seeds, duration):
    n_steps = int(round(duration / DT))
    rec = Recorder(ctrl, n_steps)
    res, _ = sim.simulate(rec, trajs, seeds, duration, Challenges(), log_every=10 ** 9)
    return rec, res


def study(laws: dict, n: int = 100, duration: float = 30.0, sample: int = 3000, seed: int = 0) -> dict:
    trajs = PAPER_ENVELOPE.draw(n, 0)
    seeds = [1 + i for i in range(n)]
    n_steps = int(round(duration / DT))
    phases = phase_masks(trajs, n_steps)
    out = {"n": n, "duration_s": duration, "start_s": START_S, "reversal_s": REVERSAL_S, "laws": {}}
    reach = smc.slew_reach(smc.SLEW_DPS, DT)
    for label, make in laws.items():
        rec, res = fly(make(), trajs, seeds, duration)
        diverged = np.array([r.diverged for r in res])
        ok = ~diverged
        steps = np.array([r.steps for r in res])
        by = {}
        for ai, axis in enumerate(AXES):
            by[axis] = {}
            for pi, ph in enumerate(PHASES):
                m = phases[:, ok, ai] == pi
                e = rec.err[:, ok, ai].astype(float)
                by[axis][ph] = float((e * m).sum() / (n_steps * ok.sum())) if ok.any() else None
        ttm = np.array([r.tt_mae for r in res])
        entry = {"diverged": int(diverged.sum()), "median_tt_mae": float(np.median(ttm)),
                 "tt_mae": [float(v) for v in ttm], "axis_phase_mean_abs_error": by}
        # the error time course (mean over the flights), for the figure
        entry["_curve"] = rec.err[:, ok].mean(axis=(1, 2))
        rate = np.abs(np.diff(rec.beta, axis=0))         # rad per step
        entry["tilt_steps_over_reach"] = float((rate[:, ok] > reach * (1 + 1e-9)).mean())
        for pi, ph in enumerate(PHASES):
            m = (phases[1:, ok, :].min(axis=2) == pi) if ph == "start" else None
        start = np.arange(1, n_steps) * DT < START_S
        over = rate[:, ok] > reach * (1 + 1e-9)
        entry["tilt_over_reach_fraction_start"] = float(over[start].mean())
        entry["tilt_over_reach_fraction_after_start"] = float(over[~start].mean())
        entry["tilt_rate_max_dps"] = float(np.degrees(rate[:, ok].max()) / DT)
        entry["tilt_rate_p99_dps"] = float(np.degrees(np.percentile(rate[:, ok].max(axis=2), 99)) / DT)
        if smc_slew(make) == 0:
            entry["null_space"] = null_space_part(rec, ok, reach, sample, seed)
        out["laws"][label] = entry
    return out


def smc_slew(make) -> float:
    return getattr(make, "slew", None) if getattr(make, "slew", None) is not None else -1


def null_space_part(rec, ok, reach, sample, seed) -> dict:
    """On steps where the paper's law moves a tilt by more than the reach: how small the worst tilt
    change could be with the same wrench (the null space), on a random sample of those steps."""
    rate = np.abs(np.diff(rec.beta, axis=0)).max(axis=2)     # (n_steps-1, B)
    rate[:, ~ok] = 0
    ks, bs = np.nonzero(rate > reach * (1 + 1e-9))
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(ks), size=min(sample, len(ks)), replace=False) if len(ks) else np.array([], int)
    best, paper, t = [], [], []
    for j in pick:
        k, b = ks[j] + 1, bs[j]
        x = rec.x[k, b].astype(float)
        _, g = model.affine(x, NOMINAL)
        w2 = rec.w[k, b] ** 2
        bet = rec.beta[k, b]
        v = np.r_[w2 * np.sin(bet), w2 * np.cos(bet)]
        best.append(min_tilt_change(np.asarray(g), v, rec.beta[k - 1, b]))
        paper.append(rate[k - 1, b])
        t.append(k * DT)
    best, paper, t = np.array(best), np.array(paper), np.array(t)
    avoid = best <= reach * (1 + 1e-6)
    excess = np.maximum(paper - reach, 0)
    removable = np.minimum(excess, np.maximum(paper - np.maximum(best, reach), 0))
    return {"steps_over_reach": int(len(ks)), "sampled": int(len(pick)),
            "fraction_avoidable_by_null_space": float(avoid.mean()) if len(pick) else None,
            "fraction_of_excess_removable_by_null_space": float(removable.sum() / excess.sum()) if len(pick) else None,
            "sampled_in_start_fraction": float((t < START_S).mean()) if len(pick) else None,
            "avoidable_after_start": float(avoid[t >= START_S].mean()) if (t >= START_S).any() else None,
            "median_excess_dps": float(np.degrees(np.median(excess)) / DT) if len(pick) else None,
            "median_min_possible_dps": float(np.degrees(np.median(best)) / DT) if len(pick) else None}


def figure(result: dict, path) -> Path:
    from tiltctl.app import plots
    plt = plots.plt
    laws = list(result["laws"])
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    ax = axes[0]
    width = 0.8 / len(laws)
    xs = np.arange(6 * 3)
    for j, law in enumerate(laws):
        by = result["laws"][law]["axis_phase_mean_abs_error"]
        vals = [by[a][p] or 0.0 for a in AXES for p in PHASES]
        ax.bar(xs + j * width, np.maximum(vals, 1e-9), width, label=law)
    ax.set_xticks(xs + 0.4 - width / 2)
    ax.set_xticklabels([f"{a}\n{p[:5]}" for a in AXES for p in PHASES], fontsize=6)
    ax.set_yscale("log")
    ax.set_ylabel("error share of TT-MAE (m, rad)")
    ax.set_title("per axis and phase (nominal plant)", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, axis="y")
    ax = axes[1]
    for law in laws:
        c = result["laws"][law]["_curve"]
        t = np.arange(len(c)) * DT
        ax.semilogy(t, np.maximum(c, 1e-9), lw=0.8, label=law)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("mean |x_bar - x_bar_d| over flights, axes")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.suptitle(f"slew study: {result['n']} envelope trajectories, {result['duration_s']:g} s, nominal", fontsize=10)
    fig.tight_layout()
    return plots._save(fig, path)


# The servo-match table: the law's assumed servo rate (0: the paper's law) against the plant's (None:
# the nominal plant's ideal servo), on the same flights, nothing else challenged.
MATCH_LAW_DPS = (0.0, 150.0, 300.0, 600.0)
MATCH_PLANT_DPS = (None, 600.0, 300.0, 150.0)


def servo_match(n: int = 100, duration: float = 30.0) -> list[dict]:
    """Each law (the default allocation at each MATCH_LAW_DPS) on plants whose only challenge is the
    servo's slew limit (MATCH_PLANT_DPS): median TT-MAE and divergences per pair. Flown through the
    compiled loop (tiltctl.vehicle.sim), about 1 CPU s per 100 flights of 30 s and pair."""
    trajs = PAPER_ENVELOPE.draw(n, 0)
    seeds = [1 + i for i in range(n)]
    rows = []
    for plant_dps in MATCH_PLANT_DPS:
        ch = Challenges() if plant_dps is None else Challenges(servo_rate=True, servo_rate_dps=plant_dps)
        for law_dps in MATCH_LAW_DPS:
            res, _ = sim.simulate(smc.SMC(slew_dps=law_dps), trajs, seeds, duration, ch, log_every=10 ** 9)
            tt = np.array([r.tt_mae for r in res])
            rows.append({"plant_servo_dps": plant_dps, "law_slew_dps": law_dps, "allocation": smc.ALLOCATION,
                         "median_tt_mae": float(np.median(tt)), "diverged": int(sum(r.diverged for r in res))})
    return rows


def servo_match_faults(rows: list[dict]) -> list[str]:
    """The pairs that break the rule the table shows: a law that assumes the plant's own servo rate or
    a slower one (the ideal servo is faster than any) never diverges. Empty when it holds."""
    bad = []
    for r in rows:
        plant = float("inf") if r["plant_servo_dps"] is None else r["plant_servo_dps"]
        if r["law_slew_dps"] > 0 and r["law_slew_dps"] <= plant and r["diverged"]:
            servo = "the ideal servo" if r["plant_servo_dps"] is None else f"a {plant:g} deg/s servo"
            bad.append(f"{r['allocation']} @ {r['law_slew_dps']:g} deg/s on {servo}: {r['diverged']} diverged")
    return bad


def servo_match_grid(rows: list[dict]) -> tuple[list, list, dict]:
    """The table's layout: the laws' servo rates (columns, ascending), the plants' (rows, as flown) and
    the row of each (plant, law) pair."""
    laws = sorted({r["law_slew_dps"] for r in rows})
    plants = list(dict.fromkeys(r["plant_servo_dps"] for r in rows))
    return laws, plants, {(r["plant_servo_dps"], r["law_slew_dps"]): r for r in rows}


def format_servo_match(rows: list[dict]) -> str:
    laws, plants, cells = servo_match_grid(rows)
    head = "plant servo  " + "".join(f"{'paper (0)' if d == 0 else f'{smc.ALLOCATION} @ {d:g}':>18s}" for d in laws)
    lines = [head]
    for plant in plants:
        lines.append(f"{'ideal' if plant is None else f'{plant:g} deg/s':11s}  "
                     + "".join(f"{cells[plant, d]['median_tt_mae']:>11.4f} ({cells[plant, d]['diverged']:>3d})"
                               for d in laws))
    return "\n".join(lines) + "\n(median TT-MAE, diverged flights in brackets)"


def default_laws() -> dict:
    def maker(**kw):
        def make():
            return smc.SMC(**kw)
        make.slew = kw.get("slew_dps", smc.SLEW_DPS)
        return make
    laws = {"paper (slew 0)": maker(slew_dps=0.0)}
    for name in smc.ALLOCATIONS:
        laws[f"{name} ({smc.SLEW_DPS:g})"] = maker(slew_dps=smc.SLEW_DPS, allocation=name)
    return laws


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m tiltctl.app.benchmarks.slew_study", description=__doc__.split("\n")[0])
    p.add_argument("--n", type=int, default=100)
    p.add_argument("--duration", type=float, default=30.0)
    p.add_argument("--sample", type=int, default=3000, help="exceedance steps checked for the null-space part")
    p.add_argument("--out", default="build/slew26")
    p.add_argument("--servo-match", action="store_true",
                   help="only the servo-match table: each assumed servo rate on each plant servo rate")
    args = p.parse_args(argv)
    if args.n < 1 or not args.duration > 0:
        p.error("--n: expected at least 1 flight; --duration: expected seconds > 0")
    out = Path(args.out)
    if args.servo_match:
        rows = servo_match(args.n, args.duration)
        out.mkdir(parents=True, exist_ok=True)
        (out / "servo_match.json").write_text(json.dumps(rows, indent=1))
        print(format_servo_match(rows))
        print(f"wrote {out / 'servo_match.json'}")
        return 0
    res = study(default_laws(), args.n, args.duration, args.sample)
    out.mkdir(parents=True, exist_ok=True)
    figure(res, out / "slew_study.png")
    for e in res["laws"].values():
        e.pop("_curve")
    (out / "slew_study.json").write_text(json.dumps(res, indent=1))
    for law, e in res["laws"].items():
        print(f"{law}: diverged {e['diverged']}, median TT-MAE {e['median_tt_mae']:.5f}, steps over reach "
              f"{e['tilt_steps_over_reach']:.4f} (start {e['tilt_over_reach_fraction_start']:.3f}, after "
              f"{e['tilt_over_reach_fraction_after_start']:.5f}), max rate {e['tilt_rate_max_dps']:.0f} deg/s")
        for axis in AXES:
            print("   ", axis, " ".join(f"{ph} {e['axis_phase_mean_abs_error'][axis][ph]:.2e}" for ph in PHASES))
        if "null_space" in e:
            print("    null space:", json.dumps(e["null_space"]))
    print(f"wrote {out / 'slew_study.json'} and {out / 'slew_study.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
