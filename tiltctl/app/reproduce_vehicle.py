"""reproduce's stage "vehicle" (issue 25): on vehicles that are not the nominal model, models learnt
from each vehicle's own flights fly beside the nominal-model SMC and the oracle (the SMC told the
true parameters), on the test maneuver and on random envelope trajectories, without and with the other
challenges. Its section "Learning the vehicle" of the report.

Vehicles: the paper's parameter changes at scales 1 and 2 (``paper``, ``paper-x2``) and a seeded
family of random ones (each parameter within +-20 % of nominal, and a CG offset:
tiltctl.vehicle.vehicles.family). On each, the nominal SMC flies envelope trajectories without
challenges (the data, ``collect --vehicle``); learnt from them:
  identified   the model's parameters fitted to the measured accelerations (tiltctl identify), flown
               as the exact SMC told them;
  residual     the residual PDP (tiltctl train pdp --targets residual): nets that learn what the
               nominal model gets wrong, on top of it;
and, on the two named vehicles, ``residual-logs``: the residual PDP trained from attitude-only log
flights (.tlog) of that vehicle (tiltctl log-flights), and the curve of the residual against the
minutes of training flight.
"""
from __future__ import annotations

import numpy as np

from tiltctl.app.reproduce_context import Context, check
from tiltctl.control.smc import SMC

VEHICLES = ("paper", "paper-x2")         # the paper's parameter changes at scales 1 and 2
FAMILY = dict(n=20, spread_pct=20.0, seed=0)
TARGET_BELOW = {"paper": 0.40, "paper-x2": 0.70}      # issue 25: at least this much below the nominal SMC
ORACLE_WITHIN = 1.25
LEARNED = ("identified", "residual", "residual-logs")
PLANTS = ("nominal", "challenged")
CURVE_FLIGHTS = (1, 2, 4, 8)             # training flights of the curve (20 s each)
# attitude-only log flights (number, seconds) at 100 Hz: five train (10,000 samples, the paper's budget),
# one validates; 6 x 120 s (60,000 samples) flew the paper's vehicle 0.61x the nominal SMC on the test
# maneuver against 0.55x for the oracle, training 165 s
LOG_FLIGHTS = (6, 20.0)


def _family(quick: bool):
    from tiltctl.vehicle import vehicles
    return vehicles.family(1 if quick else FAMILY["n"], FAMILY["spread_pct"], FAMILY["seed"])


def _vehicle(name: str, quick: bool):
    from tiltctl.vehicle import vehicles
    if name in VEHICLES:
        return vehicles.named(name)
    return next(v for v in _family(quick) if v.name == name)


def _design(ctx: Context):
    """Envelope flights without challenges and without the corner: only flights without actuation
    errors learn the vehicle (their logged commands are the applied ones), and the nominal SMC does not
    fly the challenged corner of paper-x2 (flight 2 diverged at 4.7 s)."""
    from tiltctl.learning import dataset
    return dataset.EnvelopeDesign(flights=4 if ctx.quick else 10, duration=5.0 if ctx.quick else 20.0,
                                  draw_seed=2000, challenged_every=0, corners=0)


def _flights(ctx: Context, vehicle: str) -> tuple[list, float]:
    """The evaluation flights: the test maneuver and random envelope trajectories (evaluate's draw, seed
    0); 20 s on the named vehicles, 10 s on the family (22 vehicles x 4 controllers x 2 plants)."""
    from tiltctl.vehicle import trajectory
    trajs = [trajectory.maneuver(5)] + trajectory.PAPER_ENVELOPE.draw(2 if ctx.quick else 12, 0)
    return trajs, (2.0 if ctx.quick else 20.0 if vehicle in VEHICLES else 10.0)


def _fly(ctrls: dict, vehicle, trajs, duration: float, plants=PLANTS) -> dict:
    """{plant: {controller: {"tt": [TT-MAE per flight], "div": [0/1 per flight]}}}; flight i has seed i + 1.
    ``ctrls``: {name: make(slew_dps) -> controller}; every controller's law is told the plant's servo
    (Challenges.servo_dps: the paper's law on the nominal plant's ideal servo, 150 deg/s on the
    challenged plant's), as a user sets slew_dps to the vehicle's servo (issue 26's servo-match
    table: planning for a slower servo than the plant's is the nominal price every model pays alike)."""
    from tiltctl.vehicle import sim
    from tiltctl.vehicle.plant import Challenges
    out = {}
    for plant in plants:
        ch = Challenges.parse(None, all_on=plant == "challenged", vehicle=vehicle)
        out[plant] = {}
        for name, make in ctrls.items():
            res, _ = sim.simulate(make(ch.servo_dps), trajs, list(range(1, len(trajs) + 1)), duration, ch,
                                  log_every=10 ** 9)
            out[plant][name] = {"tt": [float(r.tt_mae) for r in res], "div": [int(r.diverged) for r in res]}
    return out


def _residual(ctx: Context, ds, out_dir) -> dict:
    from tiltctl.learning import training
    m = training.train_pdp("mlp", ds, out_dir, targets="residual", progress=False, quick=ctx.quick)
    return {"epochs": m["epochs"]["joint"], "wall_s": m["wall_s"]["joint"], "samples": m["n_samples"]["train"],
            "accel_mae_norm": m["mae"]["accel"]["test"]["mae_norm"],
            "base_accel_mae_norm": m["mae"]["base_model"]["accel"]["test"]["mae_norm"]}


def _residual_smc(model_dir):
    """make(slew_dps) -> the residual PDP's SMC (the nets loaded once)."""
    from tiltctl.app.controllers import neural_source
    source = neural_source(model_dir)
    return lambda slew: SMC(source=source, slew_dps=slew)


def _exact_smc(params=None):
    """make(slew_dps) -> the exact SMC with the nominal model, or told ``params``."""
    return lambda slew: SMC(slew_dps=slew, **({} if params is None else {"params": params}))


def part_vehicle_learn(ctx: Context, vehicle: str) -> dict:
    """The nominal SMC's flights on the vehicle; the parameters identified and the residual PDP trained
    from them; the four controllers flown on the evaluation flights."""
    from tiltctl.learning import dataset, identify
    from tiltctl.vehicle import vehicles
    v = _vehicle(vehicle, ctx.quick)
    folder = ctx.out / "vehicles" / v.name
    ds = dataset.collect_envelope(SMC(), _design(ctx), vehicle=v, progress=False)
    dataset.save(ds, folder / "data")
    fit = identify.identify(ds)
    vehicles.write(vehicles.Vehicle(f"{v.name}-identified", fit.params, f"identified from {folder / 'data'}"),
                   folder / "identified.json")
    res = _residual(ctx, ds, folder / "pdp-mlp-residual")
    ratio = lambda p, a, b: getattr(p, a) / getattr(p, b)        # noqa: E731 - what the accelerations see
    err = {f"{a}/{b}": abs(ratio(fit.params, a, b) / ratio(v.params, a, b) - 1)
           for a, b in (("kf", "m"), ("km", "Izz"), ("kf", "Ixx"), ("kf", "Iyy"))}
    trajs, dur = _flights(ctx, vehicle)
    ctrls = {"smc": _exact_smc(), "oracle": _exact_smc(v.params), "identified": _exact_smc(fit.params),
             "residual": _residual_smc(folder / "pdp-mlp-residual")}
    return {"vehicle": v.record(), "named": vehicle in VEHICLES, "data_samples": int(len(ds.arrays["t"])),
            "flight_s": float(len(ds.arrays["t"]) * ds.meta["log_dt_s"]),
            "identify": {"samples": fit.samples, "ratio_error": err,
                         "fitted": {f: getattr(fit.params, f) for f in identify.FREE},
                         "truth": {f: getattr(v.params, f) for f in identify.FREE}},
            "residual": res, "duration_s": dur, "trajectories": [t.name for t in trajs],
            "flights": _fly(ctrls, v, trajs, dur)}


def part_vehicle_logs(ctx: Context, vehicle: str) -> dict:
    """Attitude-only log flights on the vehicle written as .tlog (tiltctl log-flights), the residual
    PDP trained from them (tiltctl train pdp --logs), flown on the evaluation flights."""
    from tiltctl.learning import training
    from tiltctl.learning.logs import flights
    from tiltctl.vehicle.plant import Challenges
    v = _vehicle(vehicle, ctx.quick)
    folder = ctx.out / "vehicles" / v.name
    n, dur_log = LOG_FLIGHTS if not ctx.quick else (2, 10.0)
    written = flights.write_all(flights.fly(n, dur_log, 100.0, Challenges(vehicle=v), seed0=0, progress=False),
                                folder / "logs", ("tlog",))["tlog"]
    ds = flights.log_dataset({"train": written[:-1], "validation": written[-1:], "test": written[-1:]})
    m = training.train_pdp("mlp", ds, folder / "pdp-mlp-residual-logs", targets="residual", progress=False,
                           quick=ctx.quick)
    trajs, dur = _flights(ctx, vehicle)
    return {"logs": n, "log_s": dur_log, "samples": m["n_samples"]["train"], "epochs": m["epochs"]["joint"],
            "flights": _fly({"residual-logs": _residual_smc(folder / "pdp-mlp-residual-logs")}, v, trajs, dur)}


def part_vehicle_curve(ctx: Context, vehicle: str) -> dict:
    """The residual PDP trained on the first k training flights of the vehicle's data (the same
    validation flights), flown on the evaluation flights without challenges: how much flying it needs."""
    from tiltctl.learning import dataset
    v = _vehicle(vehicle, ctx.quick)
    folder = ctx.out / "vehicles" / v.name
    ds = dataset.load(folder / "data")
    train = sorted(int(m) for m, s in ds.meta["usage"].items() if s == "train")
    trajs, dur = _flights(ctx, vehicle)
    points = []
    for k in [k for k in CURVE_FLIGHTS if k <= len(train)][:1 if ctx.quick else None]:
        drop = train[k:]
        keep = ~np.isin(ds.arrays["maneuver"], drop)
        sub = dataset.Dataset({a: arr[keep] for a, arr in ds.arrays.items()},
                              dict(ds.meta, usage={m: s for m, s in ds.meta["usage"].items() if int(m) not in drop}))
        res = _residual(ctx, sub, folder / f"curve-{k}")
        points.append({"flights": k, "flight_s": k * ds.meta["duration_s"], "samples": res["samples"],
                       "flights_flown": _fly({"residual": _residual_smc(folder / f"curve-{k}")}, v, trajs, dur,
                                             plants=("nominal",))["nominal"]["residual"]})
    return {"points": points}


# ----------------------------------------------------------------------------- merge

def _ratios(tt: list, ref: list, div: list, ref_div: list) -> list:
    """Per-flight TT-MAE ratios over the flights neither diverged on."""
    return [a / b for a, b, d, e in zip(tt, ref, div, ref_div) if not d and not e and b > 0]


def _median(xs) -> float | None:
    return float(np.median(xs)) if len(xs) else None


def _rows(name: str, flights: dict, where_all: bool = True) -> list[dict]:
    """One row per (plant, controller): median TT-MAE (m5 alone, envelope alone, all flights), median
    per-flight ratio to the nominal SMC and to the oracle, divergences (and where the SMC flew)."""
    rows = []
    for plant, ctrls in flights.items():
        smc, orc = ctrls["smc"], ctrls["oracle"]
        for c, f in ctrls.items():
            rows.append({"vehicle": name, "plant": plant, "controller": c,
                         "m5": f["tt"][0], "m5_diverged": f["div"][0],
                         "envelope_median": _median(f["tt"][1:]), "n": len(f["tt"]),
                         "diverged": sum(f["div"]),
                         "diverged_where_smc_flew": sum(d and not e for d, e in zip(f["div"], smc["div"])),
                         "vs_smc": _median(_ratios(f["tt"], smc["tt"], f["div"], smc["div"])),
                         "vs_oracle": _median(_ratios(f["tt"], orc["tt"], f["div"], orc["div"])),
                         "ratios_smc": _ratios(f["tt"], smc["tt"], f["div"], smc["div"]),
                         "ratios_oracle": _ratios(f["tt"], orc["tt"], f["div"], orc["div"])})
    return rows


def merge_vehicle(ctx: Context, parts: dict) -> dict:
    from tiltctl.app import plots
    learn = {k.split("-", 1)[1]: p for k, p in parts.items() if k.startswith("learn-")}
    checks, rows, targets = [], [], []
    for v, p in learn.items():
        flights = {plant: dict(c) for plant, c in p["flights"].items()}
        if f"logs-{v}" in parts:
            for plant, c in parts[f"logs-{v}"]["flights"].items():
                flights[plant].update(c)
        rows += _rows(v, flights)
    by = {(r["vehicle"], r["plant"], r["controller"]): r for r in rows}
    for v in VEHICLES:
        worst = max(learn[v]["identify"]["ratio_error"].values())
        checks.append(check(f"{v}: the identified parameters' ratios within 1 % of the truth",
                            worst < 0.01, f"worst {100 * worst:.3g} %"))
        m5 = [(plant, by[(v, plant, "identified")]["m5"] / by[(v, plant, "oracle")]["m5"]) for plant in PLANTS]
        checks.append(check(f"{v}: identified within {ORACLE_WITHIN}x of the oracle on the test maneuver",
                            all(r <= ORACLE_WITHIN for _, r in m5), ", ".join(f"{p} {r:.3g}x" for p, r in m5)))
        for plant in PLANTS:
            cands = [by[(v, plant, c)] for c in LEARNED if (v, plant, c) in by and by[(v, plant, c)]["vs_smc"]]
            best = min(cands, key=lambda r: r["vs_smc"])
            orc = by[(v, plant, "oracle")]
            targets.append({"vehicle": v, "plant": plant, "best": best["controller"], "vs_smc": best["vs_smc"],
                            "vs_oracle": best["vs_oracle"], "target_below": TARGET_BELOW[v],
                            "reached": best["vs_smc"] <= 1 - TARGET_BELOW[v] and best["vs_oracle"] <= ORACLE_WITHIN,
                            "oracle_vs_smc": orc["vs_smc"],
                            "oracle_reaches": orc["vs_smc"] <= 1 - TARGET_BELOW[v]})
    fam = [v for v, p in learn.items() if not p["named"]]
    pooled = []
    for plant in PLANTS:
        for c in ("smc", "oracle", "identified", "residual"):
            rs = [by[(v, plant, c)] for v in fam]
            pooled.append({"plant": plant, "controller": c, "vehicles": len(rs),
                           "flights": sum(r["n"] for r in rs), "diverged": sum(r["diverged"] for r in rs),
                           "diverged_where_smc_flew": sum(r["diverged_where_smc_flew"] for r in rs),
                           "vs_smc": _median([x for r in rs for x in r["ratios_smc"]]),
                           "vs_oracle": _median([x for r in rs for x in r["ratios_oracle"]]),
                           "median_tt_mae": _median([t for v in fam for t in learn[v]["flights"][plant][c]["tt"]])})
    bad = [f"{r['vehicle']} {r['plant']} {r['controller']} ({r['diverged_where_smc_flew']})"
           for r in rows if r["controller"] in LEARNED and r["diverged_where_smc_flew"]]
    checks.append(check("no learned model diverges on a flight the nominal SMC flies (every vehicle, plant and flight)",
                        not bad, ", ".join(bad) or f"{sum(r['n'] for r in rows if r['controller'] == 'smc')} "
                                                   "flights per controller"))
    for v in VEHICLES:
        r = by[(v, "nominal", "residual")]
        checks.append(check(f"{v}: the residual PDP below the nominal SMC on the median flight without challenges",
                            r["vs_smc"] is not None and r["vs_smc"] < 1.0, f"{r['vs_smc']:.3g}x", applies=not ctx.quick))
    r = next(p for p in pooled if p["plant"] == "nominal" and p["controller"] == "residual")
    checks.append(check(f"{len(fam)} random vehicles: the residual PDP below the nominal SMC on the median flight "
                        "without challenges", r["vs_smc"] is not None and r["vs_smc"] < 1.0,
                        f"{r['vs_smc']:.3g}x", applies=not ctx.quick))
    curves = {v: parts[f"curve-{v}"]["points"] for v in VEHICLES if f"curve-{v}" in parts}
    for v, pts in curves.items():
        smc = learn[v]["flights"]["nominal"]["smc"]
        for pt in pts:
            f = pt["flights_flown"]
            pt["vs_smc"] = _median(_ratios(f["tt"], smc["tt"], f["div"], smc["div"]))
            pt["diverged"] = sum(f["div"])
    fig = plots.learning_curve_figure(curves, ctx.out / "vehicle_curve.png",
                                      {v: {c: by[(v, "nominal", c)]["vs_smc"] for c in ("oracle", "residual", "identified")}
                                       for v in curves})
    return {"rows": [{k: x for k, x in r.items() if not k.startswith("ratios_")} for r in rows],
            "targets": targets, "pooled": pooled, "curves": curves, "figure": fig.name,
            "vehicles": {v: {k: p[k] for k in ("vehicle", "named", "data_samples", "flight_s", "identify", "residual",
                                               "duration_s")} for v, p in learn.items()},
            "logs": {v: {k: x for k, x in parts[f"logs-{v}"].items() if k != "flights"}
                     for v in VEHICLES if f"logs-{v}" in parts},
            "family": dict(FAMILY, n=len(fam)), "curve_flight_s": _design(ctx).duration, "checks": checks}


def stages(quick: bool) -> list:
    from tiltctl.app.schedule import Part, Stage
    parts = []
    for v in VEHICLES:
        parts.append(Part(f"learn-{v}", part_vehicle_learn, {"vehicle": v}, est=150))
        if quick and v != VEHICLES[0]:      # --quick: the log route and the curve once (each model compiles)
            continue
        parts.append(Part(f"logs-{v}", part_vehicle_logs, {"vehicle": v}, est=150))
        parts.append(Part(f"curve-{v}", part_vehicle_curve, {"vehicle": v}, after=(f"vehicle.learn-{v}",), est=120))
    for fv in _family(quick):
        parts.append(Part(f"learn-{fv.name}", part_vehicle_learn, {"vehicle": fv.name}, est=60))
    return [Stage("vehicle", tuple(parts), merge_vehicle)]
