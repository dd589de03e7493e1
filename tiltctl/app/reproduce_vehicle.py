"""reproduce's stage "vehicle" (issue 25): on vehicles that are not the nominal model, the model learnt
from each vehicle's own flights (tiltctl identify) flies beside the nominal-model SMC and the oracle
(the SMC told the true parameters), on the test maneuver and on random envelope trajectories,
without and with the other challenges. Its section "Learning the vehicle" of the report."""
from __future__ import annotations

from tiltctl.app.reproduce_context import Context, check
from tiltctl.control.smc import SMC

VEHICLES = ("paper", "paper-x2")         # the paper's parameter changes at scales 1 and 2
TARGET_BELOW = {"paper": 0.40, "paper-x2": 0.70}      # issue 25: at least this much below the nominal SMC
ORACLE_WITHIN = 1.25


def _design(ctx: Context):
    """Envelope flights without challenges and without the corner: only flights without actuation
    errors identify, and the nominal SMC does not fly the challenged corner of paper-x2 (flight 2
    diverged at 4.7 s)."""
    from tiltctl.learning import dataset
    return dataset.EnvelopeDesign(flights=4 if ctx.quick else 10, duration=5.0 if ctx.quick else 20.0,
                                  draw_seed=2000, challenged_every=0, corners=0)


def part_vehicle_identify(ctx: Context, vehicle: str) -> dict:
    """The nominal SMC's envelope flights on the vehicle, and the parameters identified from them."""
    from tiltctl.learning import dataset, identify
    from tiltctl.vehicle import vehicles
    v = vehicles.named(vehicle)
    ds = dataset.collect_envelope(SMC(), _design(ctx), vehicle=v, progress=False)
    dataset.save(ds, ctx.out / f"data-{vehicle}")
    fit = identify.identify(ds)
    path = vehicles.write(vehicles.Vehicle(f"{vehicle}-identified", fit.params, f"identified from data-{vehicle}"),
                          ctx.out / "vehicles" / f"{vehicle}-identified.json")
    ratio = lambda p, a, b: getattr(p, a) / getattr(p, b)        # noqa: E731 - what the accelerations see
    err = {f"{a}/{b}": abs(ratio(fit.params, a, b) / ratio(v.params, a, b) - 1)
           for a, b in (("kf", "m"), ("km", "Izz"), ("kf", "Ixx"), ("kf", "Iyy"))}
    return {"file": str(path), "samples": fit.samples, "flight_s": fit.samples * ds.meta["log_dt_s"],
            "data_samples": int(len(ds.arrays["t"])), "iterations": fit.iterations,
            "fitted": {f: getattr(fit.params, f) for f in identify.FREE},
            "truth": {f: getattr(v.params, f) for f in identify.FREE}, "ratio_error": err}


def part_vehicle_eval(ctx: Context, vehicle: str) -> dict:
    """The nominal SMC, the identified model and the oracle on the vehicle: evaluate's envelope
    trajectories and the test maneuver, nominal and challenged."""
    from tiltctl.app import evaluate
    from tiltctl.vehicle import sim, trajectory, vehicles
    from tiltctl.vehicle.plant import Challenges
    v = vehicles.named(vehicle)
    fitted = vehicles.load(ctx.out / "vehicles" / f"{vehicle}-identified.json").params
    cfg = evaluate.Config(groups=(evaluate.Group(identified=(("identified", fitted),)),), vehicles=(v,),
                          n=2 if ctx.quick else 12, duration=2.0 if ctx.quick else 20.0)
    ev = evaluate.evaluate(cfg, progress=False)
    env = {r["plant"].split(" ", 1)[1]: {} for r in ev["table"]}
    for r in ev["table"]:
        env[r["plant"].split(" ", 1)[1]][r["controller"]] = {"median_tt_mae": r["median_tt_mae"], "diverged": r["diverged"],
                                                            "n": r["n"]}
    m5 = {}
    dur = 3.0 if ctx.quick else 20.0
    for plant in ("nominal", "challenged"):
        ch = Challenges.parse(None, all_on=plant == "challenged", vehicle=v)
        m5[plant] = {}
        for name, params in (("smc", None), ("identified", fitted), ("oracle", v.params)):
            ctrl = SMC() if params is None else SMC(params=params)
            r = sim.simulate(ctrl, [trajectory.maneuver(5)], [1], dur, ch, log_every=10 ** 9)[0][0]
            m5[plant][name] = {"median_tt_mae": r.tt_mae, "diverged": int(r.diverged), "n": 1}
    return {"envelope": env, "m5": m5, "m5_duration_s": dur, "envelope_n": cfg.n, "envelope_duration_s": cfg.duration,
            "verdict": ev["verdict"]}


def merge_vehicle(ctx: Context, parts: dict) -> dict:
    rows, checks = [], []
    for v in VEHICLES:
        fit, ev = parts[f"identify-{v}"], parts[f"eval-{v}"]
        worst = max(fit["ratio_error"].values())
        checks.append(check(f"{v}: the identified parameters' ratios within 1 % of the truth",
                            worst < 0.01, f"worst {100 * worst:.3g} %"))
        for where, block in (("test maneuver", ev["m5"]), ("envelope", ev["envelope"])):
            for plant, c in block.items():
                smc, ide, orc = (c[k]["median_tt_mae"] for k in ("smc", "identified", "oracle"))
                div_smc, div_ide = c["smc"]["diverged"], c["identified"]["diverged"]
                rows.append({"vehicle": v, "where": where, "plant": plant, "smc": smc, "identified": ide,
                             "oracle": orc, "vs_smc": ide / smc, "vs_oracle": ide / orc,
                             "diverged": {k: c[k]["diverged"] for k in c}, "n": c["smc"]["n"],
                             "target_below": TARGET_BELOW[v],
                             "reached": ide <= (1 - TARGET_BELOW[v]) * smc and ide <= ORACLE_WITHIN * orc,
                             "oracle_reaches": orc <= (1 - TARGET_BELOW[v]) * smc})
                checks.append(check(f"{v}, {where}, {plant}: the identified model diverges nowhere the nominal "
                                    "SMC flies", div_ide <= div_smc, f"{div_ide} against {div_smc}"))
        checks.append(check(f"{v}: identified within {ORACLE_WITHIN}x of the oracle on the test maneuver",
                            all(r["vs_oracle"] <= ORACLE_WITHIN for r in rows if r["vehicle"] == v
                                and r["where"] == "test maneuver"), ""))
    return {"identify": {v: parts[f"identify-{v}"] for v in VEHICLES}, "rows": rows,
            "m5_duration_s": parts[f"eval-{VEHICLES[0]}"]["m5_duration_s"],
            "envelope_n": parts[f"eval-{VEHICLES[0]}"]["envelope_n"],
            "envelope_duration_s": parts[f"eval-{VEHICLES[0]}"]["envelope_duration_s"], "checks": checks}


def stages(quick: bool) -> list:
    from tiltctl.app.schedule import Part, Stage
    parts = []
    for v in VEHICLES:
        parts.append(Part(f"identify-{v}", part_vehicle_identify, {"vehicle": v}, est=40))
        parts.append(Part(f"eval-{v}", part_vehicle_eval, {"vehicle": v}, after=(f"vehicle.identify-{v}",), est=90))
    return [Stage("vehicle", tuple(parts), merge_vehicle)]
