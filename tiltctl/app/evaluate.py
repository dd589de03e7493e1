"""``tiltctl evaluate``: how the controllers generalise beyond the paper's five trajectories.

N random trajectories are drawn from an envelope (tiltctl.vehicle.trajectory.Envelope: the paper's
ranges by default, draw seed 0 so they are not the envelope data design's flights, which draw with
1000), and every controller flies all of them at MIL, on the nominal plant and on the challenged one
(flight i with challenge seed seed0 + i), in batches (tiltctl.vehicle.sim.simulate).  Per controller
and plant: the diverged count, the median and 95th percentile TT-MAE, and the median over the
trajectories neither diverged on of the ratio of its TT-MAE to the exact SMC's on the same flight,
and the fraction of its control steps (flown before any divergence) whose state was outside the PDP's
training envelope (status outside-envelope: tiltctl.learning.envelope, the same box the exported C
checks; None for the exact SMC, which has none, and for a model directory that records none).

Verdict (exit status 1): a learned controller diverged on a flight the exact SMC flew through.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from tqdm import tqdm

from tiltctl.control import smc
from tiltctl.vehicle import sim
from tiltctl.vehicle.plant import Challenges
from tiltctl.vehicle.trajectory import PAPER_ENVELOPE, Envelope

EXACT = "smc"
PLANTS = ("nominal", "challenged")


@dataclasses.dataclass(frozen=True)
class Config:
    models: tuple[tuple[str, Path], ...] = ()     # (name, PDP model directory); the exact SMC always flies
    n: int = 100
    duration: float = 30.0
    envelope: Envelope = PAPER_ENVELOPE
    draw_seed: int = 0
    seed0: int = 1
    plants: tuple[str, ...] = PLANTS
    batch: int = 50                               # flights per simulate call

    def __post_init__(self):
        if not (isinstance(self.n, int) and self.n >= 1):
            raise ValueError(f"n: expected a number of trajectories >= 1, found {self.n!r}")
        if not (self.duration > 0 and np.isfinite(self.duration)):
            raise ValueError(f"duration: expected positive seconds, found {self.duration!r}")
        bad = [p for p in self.plants if p not in PLANTS]
        if bad or not self.plants:
            raise ValueError(f"plants: expected some of {', '.join(PLANTS)}, found {list(self.plants)}")
        names = [EXACT] + [name for name, _ in self.models]
        if len(set(names)) != len(names):
            raise ValueError(f"models: names must differ from each other and from {EXACT!r}, found {names}")


def make_controller(model_dir: Path | None):
    """The exact SMC (None) or the neural SMC of a PDP model directory, with the default law."""
    from tiltctl.app import controllers
    if model_dir is None:
        return controllers.make("smc")
    if not Path(model_dir).is_dir():
        raise FileNotFoundError(f"--model {model_dir}: no such model directory (train one with `tiltctl train pdp`)")
    return controllers.SMC(source=controllers.neural_source(model_dir))


def outside_steps(status_counts: dict) -> int:
    """Steps whose status says the state was outside the envelope (flying on, or the safe output)."""
    return sum(int(status_counts.get(str(c), 0)) for c in (smc.STATUS_OUTSIDE, smc.STATUS_OUTSIDE_SAFE))


def summarize(rows: list[dict], ref_rows: list[dict] | None = None) -> dict:
    tt = np.array([r["tt_mae"] for r in rows])
    div = np.array([r["diverged"] for r in rows])
    out = {"n": len(rows), "diverged": int(div.sum()), "median_tt_mae": float(np.median(tt)),
           "p95_tt_mae": float(np.percentile(tt, 95)),
           "diverged_flights": [i for i, d in enumerate(div) if d]}
    if rows and all(r.get("outside_envelope_steps") is not None for r in rows):
        frac = np.array([r["outside_envelope_steps"] / max(r["steps"], 1) for r in rows])
        out["outside_envelope_fraction"] = (sum(r["outside_envelope_steps"] for r in rows)
                                            / max(sum(r["steps"] for r in rows), 1))
        out["median_outside_envelope_fraction"] = float(np.median(frac))
        out["flights_outside_envelope"] = int((frac > 0).sum())
    else:
        out["outside_envelope_fraction"] = None
    if ref_rows is not None:
        ref = np.array([r["tt_mae"] for r in ref_rows])
        ref_div = np.array([r["diverged"] for r in ref_rows])
        ok = ~div & ~ref_div
        out["median_ratio_to_smc"] = float(np.median(tt[ok] / ref[ok])) if ok.any() else None
        out["diverged_where_smc_did_not"] = [i for i in range(len(rows)) if div[i] and not ref_div[i]]
    return out


def evaluate(cfg: Config, progress: bool = True) -> dict:
    """Fly every controller on every drawn trajectory and plant; the result is JSON-able, with
    ``exit_status`` its verdict."""
    trajs = cfg.envelope.draw(cfg.n, cfg.draw_seed)
    seeds = [cfg.seed0 + i for i in range(cfg.n)]
    entries = [(EXACT, None), *cfg.models]
    ctrls = {name: make_controller(path) for name, path in entries}
    bar = tqdm(total=len(cfg.plants) * len(entries) * cfg.n, unit="flight", disable=None if progress else True,
               desc="evaluate", mininterval=0.5)
    results, failed = {}, []
    for plant in cfg.plants:
        ch = Challenges.parse(None, all_on=plant == "challenged")
        block = {}
        for name, _ in entries:
            rows, wall = [], 0.0
            for i in range(0, cfg.n, cfg.batch):
                res, w = sim.simulate(ctrls[name], trajs[i:i + cfg.batch], seeds[i:i + cfg.batch], cfg.duration, ch,
                                      log_every=10 ** 9)
                wall += w
                rows += [{"flight": i + k, "seed": r.seed, "tt_mae": r.tt_mae, "diverged": r.diverged,
                          "t_diverge": r.t_diverge, "max_abs_beta_deg": r.max_abs_beta_deg, "steps": r.steps,
                          "outside_envelope_steps": outside_steps(r.status_counts)
                          if getattr(getattr(ctrls[name], "source", None), "envelope", None) is not None else None}
                         for k, r in enumerate(res)]
                bar.update(len(res))
            block[name] = {"rows": rows, "wall_s": wall}
        for name, b in block.items():
            b["summary"] = summarize(b["rows"], None if name == EXACT else block[EXACT]["rows"])
            if b["summary"].get("diverged_where_smc_did_not"):
                failed.append(f"{name} diverged on {len(b['summary']['diverged_where_smc_did_not'])} {plant} "
                              f"flight(s) the exact SMC flew through")
        results[plant] = block
    bar.close()
    return {"n": cfg.n, "duration_s": cfg.duration, "draw_seed": cfg.draw_seed, "seed0": cfg.seed0,
            "envelope": cfg.envelope.to_dict(), "models": {name: str(p) for name, p in cfg.models},
            "table": table(results), "results": results,
            "trajectories": [t.to_dict() for t in trajs],
            "verdict": {"holds": not failed, "failed": failed}, "exit_status": 1 if failed else 0}


def table(results: dict) -> list[dict]:
    """One row per controller and plant: what the report and the console print."""
    out = []
    for plant, block in results.items():
        for name, b in block.items():
            s = b["summary"]
            out.append({"plant": plant, "controller": name, "diverged": s["diverged"], "n": s["n"],
                        "median_tt_mae": s["median_tt_mae"], "median_ratio_to_smc": s.get("median_ratio_to_smc"),
                        "outside_envelope_fraction": s.get("outside_envelope_fraction")})
    return out


def format_table(rows: list[dict]) -> str:
    lines = ["| plant | controller | diverged | median TT-MAE | median ratio to exact SMC | steps outside envelope |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        ratio = "-" if r["median_ratio_to_smc"] is None else f"{r['median_ratio_to_smc']:.2f}"
        frac = r.get("outside_envelope_fraction")
        lines.append(f"| {r['plant']} | {r['controller']} | {r['diverged']} / {r['n']} | "
                     f"{r['median_tt_mae']:.4f} | {ratio} | {'-' if frac is None else f'{100 * frac:.1f} %'} |")
    return "\n".join(lines)
