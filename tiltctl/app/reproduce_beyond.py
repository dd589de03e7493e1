"""reproduce's stages beyond the paper (issue 12): the envelope data design and its PDPs on random
envelope trajectories, the robustness envelope (a grid over wind, servo rate and model error), and
the divergence rate against the size of the data set. Parts and merges as in reproduce.py."""
from __future__ import annotations

from tiltctl.app import plots
from tiltctl.app.reproduce_context import Context, check
from tiltctl.control.smc import SLEW_MATCHED, SMC

# The groups of the envelope evaluation (tiltctl evaluate --controllers): the new defaults (the
# envelope data design, psi through sin and cos, the slew-aware allocation) and, beside them, the old
# ones (the paper's data set, the state as the nets' input, the paper's allocation) as issue 12 found
# them. The paper-data PDPs of the paper's tables (new input mode) fly under the new law.
NEW, OLD = "new defaults", "old defaults"
# The other slew-aware allocation beside them: the envelope PDPs and the exact SMC under last round's
# "clip" law (tiltctl.control.smc; the default is issue 26's "ls"); the old defaults' exact SMC is the
# paper's law.
ALT_ALLOCATION = "clip"
ALT = f"{ALT_ALLOCATION} law"
# The default law told each plant's own servo (evaluate's slew_dps "matched"): the paper's law on the
# nominal plant's ideal servo, 150 deg/s on the challenged plant's (issue 26: the price only where paid).
MATCHED = "told its servo"
ENV_MODELS = {"MLP PDP, envelope data": "pdp-mlp-envelope", "LSTM PDP, envelope data": "pdp-lstm-envelope"}
OTHER_MODELS = {"MLP PDP, paper data": "pdp-mlp", "LSTM PDP, paper data": "pdp-lstm",
                "LSTM PDP, flight logs": "pdp-lstm-logs"}
OLD_MODELS = {"MLP PDP, paper data, raw psi": "pdp-mlp-paper-inputs", "LSTM PDP, paper data, raw psi": "pdp-lstm-paper-inputs",
              "LSTM PDP, flight logs": "pdp-lstm-logs"}


def _design(ctx: Context, flights: int | None = None):
    from tiltctl.learning import dataset
    if ctx.quick:
        return dataset.EnvelopeDesign(flights=flights or 10, duration=4.0)
    return dataset.EnvelopeDesign(**({"flights": flights} if flights else {}))


def part_envelope_data(ctx: Context, flights: int | None = None, name: str = "data-envelope") -> dict:
    """The envelope data design (`tiltctl collect`'s default), or the same design with fewer flights."""
    from tiltctl.learning import dataset
    ds = dataset.collect_envelope(SMC(), _design(ctx, flights), progress=False)
    dataset.save(ds, ctx.out / name)
    return {"design": ds.meta["design"], "samples_per_split": ds.meta["samples_per_split"],
            "samples": int(len(ds.arrays["t"])), "collect_wall_s": ds.meta["collect_wall_s"]}


def part_envelope_train(ctx: Context, arch: str, data: str = "data-envelope", model: str | None = None,
                        inputs: str | None = None) -> dict:
    """A PDP on a data set of this run (``inputs``: the nets' input mode, None the default)."""
    from tiltctl.learning import dataset, training
    m = training.train_pdp(arch, dataset.load(ctx.out / data), ctx.out / "models" / (model or f"pdp-{arch}-envelope"),
                           progress=False, quick=ctx.quick, **({"inputs": inputs} if inputs else {}))
    return {"params": m["params"], "wall_s": m["wall_s"], "epochs": m["epochs"],
            "mae_test": {w: m["mae"][w]["test"]["mae"] for w in ("a", "G")}}


def _law_group(name: str, dirs: tuple = ()):
    """The evaluate group of one of the laws flown here, by its name: the old defaults (the paper's law,
    not judged), the other allocation (ALT), the law told its servo (MATCHED), else the default."""
    from tiltctl.app import evaluate
    law = {OLD: {"slew_dps": 0.0, "judged": False}, ALT: {"allocation": ALT_ALLOCATION},
           MATCHED: {"slew_dps": SLEW_MATCHED}}.get(name, {})
    return evaluate.Group(name, dirs, **law)


def _eval_config(ctx: Context, models: dict, n: int | None = None, duration: float | None = None,
                 group: str | None = None):
    from tiltctl.app import evaluate
    dirs = tuple((name, ctx.out / "models" / d) for name, d in models.items())
    groups = () if group is None else (_law_group(group, dirs),)
    return evaluate.Config(models=() if groups else dirs, groups=groups,
                           n=n or (4 if ctx.quick else 12), duration=duration or (2.0 if ctx.quick else 20.0))


def part_envelope_eval(ctx: Context, which: str) -> dict:
    """Some models (and the exact SMC) of one group on the random envelope trajectories (tiltctl
    evaluate): the envelope PDPs, the others of this run (new defaults), the old defaults, the
    envelope PDPs under the other slew-aware allocation (ALT_ALLOCATION), or under the default law told
    each plant's servo (MATCHED)."""
    from tiltctl.app import evaluate
    models = {"envelope": ENV_MODELS, "others": OTHER_MODELS, "old": OLD_MODELS, "alt": ENV_MODELS,
              "matched": ENV_MODELS}[which]
    models = {k: v for k, v in models.items()
              if which in ("envelope", "alt", "matched") or (ctx.out / "models" / v).is_dir()}
    group = {"old": OLD, "alt": ALT, "matched": MATCHED}.get(which, NEW)
    ev = evaluate.evaluate(_eval_config(ctx, models, group=group), progress=False)
    return {k: ev[k] for k in ("n", "duration_s", "results", "verdict", "groups")}


def part_test_maneuver_laws(ctx: Context) -> dict:
    """The exact SMC on the test maneuver (maneuver 5, the evaluation flights' duration) under the
    paper's law, the default and the law told its servo, nominal and challenged (seed 1): issue 26
    part 3's test-maneuver figures."""
    from tiltctl.app import evaluate
    from tiltctl.vehicle import sim, trajectory
    from tiltctl.vehicle.plant import Challenges
    laws = {name: _law_group(name) for name in (OLD, NEW, MATCHED)}
    out = {}
    for plant in ("nominal", "challenged"):
        ch = Challenges.parse(None, all_on=plant == "challenged")
        for name, group in laws.items():
            (r,), _ = sim.simulate(evaluate.make_controller(None, group, challenges=ch), [trajectory.maneuver(5)],
                                   [1], ctx.duration, ch, log_every=10 ** 9)
            out[f"{name}|{plant}"] = {"tt_mae": r.tt_mae, "diverged": r.diverged, "slew_dps": group.slew(ch)}
    return {"duration_s": ctx.duration, "flights": out}


def part_servo_match(ctx: Context) -> dict:
    """Issue 26's servo-match table (tiltctl.app.benchmarks.slew_study.servo_match): the default law at
    each assumed servo rate (and the paper's law) on plants whose only challenge is the servo's slew
    limit, at each rate and the ideal servo: why the law pays on the nominal plant, and why it must."""
    from tiltctl.app.benchmarks.slew_study import servo_match
    n, duration = (2, 1.0) if ctx.quick else (12, 20.0)
    return {"n": n, "duration_s": duration, "rows": servo_match(n, duration)}


def merge_envelope(ctx: Context, parts: dict) -> dict:
    """Beyond the paper's trajectories: the evaluations' tables joined, the old defaults beside the new
    (the exact SMC of a group flies the same flights in each of its parts: its rows are taken from the
    first)."""
    from tiltctl.app import evaluate
    data = {**{k: parts["data"][k] for k in ("design", "samples_per_split", "collect_wall_s")},
            "train": {a: parts[f"train-{a}"] for a in ("mlp", "lstm")},
            "train_old": {a: parts[f"train-{a}-old"] for a in ("mlp", "lstm")}}
    evs = [parts["eval-old"], parts["eval-envelope"], parts["eval-others"]]     # the old defaults first (left)
    evs += [parts[k] for k in ("eval-alt", "eval-matched") if k in parts]       # the other laws (right)
    data["groups"] = {name: g for ev in evs for name, g in ev["groups"].items()}
    results = {plant: {} for plant in evs[0]["results"]}
    for ev in evs:
        for plant, block in ev["results"].items():
            for name, b in block.items():
                results[plant].setdefault(name, b)
    failed = [f for ev in evs for f in ev["verdict"]["failed"]]
    # the side-by-side table's rows: the exact SMC, the old defaults' PDPs and the new ones'
    data["side_by_side"] = [evaluate.EXACT, *OLD_MODELS, *ENV_MODELS]
    data.update({"n": evs[0]["n"], "duration_s": evs[0]["duration_s"], "table": evaluate.table(results),
                 "verdict": {"holds": not failed, "failed": failed}})
    env = list(ENV_MODELS)
    bad = [f"{r['group']}: {r['controller']} ({r['plant']}): {r['diverged']}" for r in data["table"]
           if r["group"] in (NEW, ALT, MATCHED) and r["controller"] in env + [evaluate.EXACT] and r["diverged"]]
    data["checks"] = [check(f"exact SMC and envelope-trained PDPs: no divergence on {data['n']} random envelope "
                            "trajectories, nominal and challenged", not bad, ", ".join(bad) or "none diverged",
                            applies=not ctx.quick)]
    if "test-maneuver-laws" in parts:
        data["test_maneuver_laws"] = parts["test-maneuver-laws"]
    if "servo-match" in parts:
        from tiltctl.app.benchmarks.slew_study import servo_match_faults
        data["servo_match"] = parts["servo-match"]
        faults = servo_match_faults(data["servo_match"]["rows"])
        data["checks"].append(check("slew-aware law: no divergence on a servo at least as fast as it assumes "
                                    "(servo-match table)", not faults, "; ".join(faults) or "none diverged",
                                    applies=not ctx.quick))
    return data


# --- the robustness envelope (issue 12 part 5) ----------------------------------------------------
ROBUST_CONTROLLERS = {"exact SMC": None, "MLP PDP (envelope)": "pdp-mlp-envelope",
                      "LSTM PDP (envelope)": "pdp-lstm-envelope"}
# The same controllers under the other slew-aware allocation, and the exact SMC under the paper's law.
ROBUST_ALT = {f"{name}, {ALT}": model for name, model in ROBUST_CONTROLLERS.items()}
ROBUST_PAPER = {"exact SMC, paper's law": None}
# The exact SMC whose law is told each flight's own servo rate (tiltctl sweep --slew matched): what a
# law set to the vehicle's servo holds, the 50 deg/s column included (issue 26 part 4).
ROBUST_MATCHED = {"exact SMC, told its servo": None}
# Issue 26 part 4's region: up to the paper's wind (10 % of the weight) and model error 1, every servo rate.
MATCHED_REGION = {"wind_frac": 0.10, "model_error": 1.0}
# Issue 26 part 4: twice the paper's parameter errors tracked within this factor of none (median TT-MAE of
# the same wind and servo cell), at every wind up to the paper's, by the default law's controllers.
MODEL_ERROR_2_RATIO_MAX = 3.0


def model_error_ratios(grid: dict) -> list[dict]:
    """Per (wind, servo rate) of a grid with model errors 0 and 2 where no flight of model error 0's cell
    diverged: the ratio of model error 2's median TT-MAE to it, and model error 2's divergences."""
    cells = {(c["wind_frac"], c["servo_rate_dps"], c["model_error"]): c for c in grid["cells"]}
    out = []
    for (w, v, m), c0 in cells.items():
        c2 = cells.get((w, v, 2.0))
        if m != 0.0 or c2 is None or c0["diverged"] or not c0["tt_mae_median"]:
            continue
        out.append({"wind_frac": w, "servo_rate_dps": v, "diverged": c2["diverged"], "runs": c2["runs"],
                    "ratio": None if c2["tt_mae_median"] is None else c2["tt_mae_median"] / c0["tt_mae_median"]})
    return out


def robustness_grid(quick: bool):
    from tiltctl.app.sweep import parse_grid
    if quick:
        return parse_grid("wind=0,0.2,servo-rate=150,600,model-error=1")
    return parse_grid("wind=0,0.05,0.1,0.2,servo-rate=50,150,300,600,model-error=0,1,2")


def _robust_seeds(ctx: Context) -> list[int]:
    return [1] if ctx.quick else [1, 2]


def part_robustness(ctx: Context, name: str) -> dict:
    """One controller over the grid (tiltctl sweep --grid, maneuver 5, all challenges), in this process."""
    from tiltctl.app import sweep
    from tiltctl.app.sweep.executors import InlineExecutor
    model = {**ROBUST_CONTROLLERS, **ROBUST_ALT, **ROBUST_PAPER, **ROBUST_MATCHED}[name]
    law = ALT_ALLOCATION if name in ROBUST_ALT else "paper" if name in ROBUST_PAPER else None
    slew = SLEW_MATCHED if name in ROBUST_MATCHED else None
    cfg = sweep.Config(level="mil", controller="smc" if model is None else "neural-smc",
                       model=None if model is None else str(ctx.out / "models" / model),
                       duration=2.0 if ctx.quick else 10.0, grid=robustness_grid(ctx.quick), allocation=law, slew=slew)
    out = ctx.out / "robustness" / f"{model or 'smc'}{'-' + law if law else ''}{'-' + slew if slew else ''}.parquet"
    out.parent.mkdir(parents=True, exist_ok=True)
    res = sweep.run(cfg, _robust_seeds(ctx), out, executor=InlineExecutor(), batch=60, progress=False,
                    make_plot=False, fresh=True)
    return {"grid": res["grid"], "runs": res["runs"], "diverged": res["diverged"], "wall_s": res["wall_s"],
            "results_file": out.name, "duration_s": cfg.duration}


def merge_robustness(ctx: Context, parts: dict) -> dict:
    from tiltctl.app.sweep.grid_plot import plot_grid
    first = next(iter(parts.values()))
    seeds = _robust_seeds(ctx)
    fig = plot_grid({name: p["grid"] for name, p in parts.items()}, ctx.out / "robustness_map.png",
                    f"Maneuver 5, {first['duration_s']:g} s, all challenges, seed(s) {', '.join(map(str, seeds))} in every cell")
    paper_bad = [f"{name}: {p['grid']['paper_diverged']} of {p['grid']['paper_runs']}" for name, p in parts.items()
                 if p["grid"]["paper_diverged"] and name not in ROBUST_PAPER]     # the paper's law: shown, not judged
    checks = [check("exact SMC and envelope-trained PDPs: no divergence at the paper's challenged condition "
                    "(the grid's cells nearest to it)", not paper_bad, ", ".join(paper_bad) or "none diverged",
                    applies=not ctx.quick)]
    for name in (n for n in ROBUST_MATCHED if n in parts):
        bad = [f"wind {c['wind_frac']:g}, {c['servo_rate_dps']:g} deg/s, model error {c['model_error']:g}: "
               f"{c['diverged']} of {c['runs']}" for c in parts[name]["grid"]["cells"]
               if c["diverged"] and all(c[k] <= v for k, v in MATCHED_REGION.items())]
        checks.append(check(f"{name}: no divergence at any servo rate up to the paper's wind and model error 1",
                            not bad, "; ".join(bad) or "none diverged", applies=not ctx.quick))
    for name in (n for n in ROBUST_CONTROLLERS if n in parts):
        ratios = [r for r in model_error_ratios(parts[name]["grid"]) if r["wind_frac"] <= MATCHED_REGION["wind_frac"]]
        bad = [f"wind {r['wind_frac']:g}, {r['servo_rate_dps']:g} deg/s: "
               + (f"{r['diverged']} of {r['runs']} diverged" if r["diverged"] else f"{r['ratio']:.1f}x") for r in ratios
               if r["diverged"] or r["ratio"] is None or r["ratio"] > MODEL_ERROR_2_RATIO_MAX]
        worst = max((r["ratio"] for r in ratios if r["ratio"] is not None), default=None)
        checks.append(check(f"{name}: model error 2 within {MODEL_ERROR_2_RATIO_MAX:g}x model error 0's median TT-MAE "
                            "at every wind up to the paper's (every servo rate where model error 0 flies)",
                            not bad, "; ".join(bad) or ("" if worst is None else f"at most {worst:.1f}x"),
                            applies=not ctx.quick and bool(ratios)))
    return {"controllers": parts, "seeds": seeds, "duration_s": first["duration_s"], "figure": fig.name,
            "checks": checks}


# --- divergence rate against the data set's size (issue 12 part 2, issue 24 part 5) ---------------
def sample_flights(quick: bool) -> list[int]:
    """Flights of the envelope design per point; the last is the default design's, whose data set and
    models are the envelope stage's (what each point's data set and training hold is read back from the
    run's folder: sample_counts)."""
    return [3, 10] if quick else [3, 12, 50]


def _sample_models(ctx: Context, flights: int) -> dict:
    full = sample_flights(ctx.quick)[-1]
    if flights == full:
        return {"MLP PDP": "pdp-mlp-envelope", "LSTM PDP": "pdp-lstm-envelope"}
    return {"MLP PDP": f"pdp-mlp-envelope-{flights}", "LSTM PDP": f"pdp-lstm-envelope-{flights}"}


def _sample_data(ctx: Context, flights: int) -> str:
    """The data set folder of a point (the largest point's is the envelope stage's)."""
    return "data-envelope" if flights == sample_flights(ctx.quick)[-1] else f"data-envelope-{flights}"


def sample_counts(ctx: Context, flights: int) -> dict:
    """The samples behind one point, read from what the run wrote: the data set's own count per split
    (its arrays, split by flight as `collect` recorded) and, per PDP, the training samples its training
    used (model.json metrics.n_samples: every other one of the training split) and whether it was
    trained on this very data set (the data set's content hash in model.json)."""
    from tiltctl.learning import dataset, modeldir
    name = _sample_data(ctx, flights)
    ds = dataset.load(ctx.out / name)
    split = {s: int(len(v["t"])) for s, v in ds.splits.items()}
    used, same = {}, {}
    for label, model in _sample_models(ctx, flights).items():
        meta = modeldir.read_meta(ctx.out / "models" / model, "pdp")
        used[label] = int(meta["metrics"]["n_samples"]["train"])
        same[label] = meta["dataset"]["meta"].get("content_sha256") == ds.meta["content_sha256"]
    return {"data_set": {"folder": name, "flights": len(ds.meta["usage"]), "samples": split,
                         "total": int(len(ds.arrays["t"]))},
            "trained_on": used, "trained_on_this_data_set": same}


def part_samples_eval(ctx: Context, flights: int) -> dict:
    """The PDPs trained on `flights` envelope flights on random envelope trajectories (tiltctl evaluate)."""
    from tiltctl.app import evaluate
    cfg = _eval_config(ctx, _sample_models(ctx, flights), n=4 if ctx.quick else 8, duration=2.0 if ctx.quick else 15.0)
    ev = evaluate.evaluate(cfg, progress=False)
    rows = {}
    for name in _sample_models(ctx, flights):
        div = sum(ev["results"][p][name]["summary"]["diverged"] for p in ev["results"])
        n = sum(ev["results"][p][name]["summary"]["n"] for p in ev["results"])
        rows[name] = {"diverged": div, "flights": n, "rate": div / n,
                      "median_tt_mae": {p: ev["results"][p][name]["summary"]["median_tt_mae"] for p in ev["results"]}}
    smc = {p: ev["results"][p][evaluate.EXACT]["summary"] for p in ev["results"]}
    return {"models": rows, **sample_counts(ctx, flights), "n": cfg.n, "duration_s": cfg.duration,
            "smc_diverged": sum(s["diverged"] for s in smc.values()), "smc_flights": sum(s["n"] for s in smc.values())}


def merge_samples(ctx: Context, parts: dict) -> dict:
    points = sorted((p for k, p in parts.items() if k.startswith("eval-")), key=lambda p: p["data_set"]["total"])
    fig = plots.samples_figure(points, ctx.out / "samples_curve.png", budget=10_000)
    other = [f"{p['data_set']['folder']}: {name}" for p in points
             for name, same in p["trained_on_this_data_set"].items() if not same]
    checks = [check("every point's PDPs were trained on that point's data set (its content hash in model.json)",
                    not other, ", ".join(other) or "all were")]
    return {"points": points, "figure": fig.name, "budget": 10_000, "checks": checks}


def stages(quick: bool) -> list:
    """The issue-12 stages; the parts' estimated seconds (measured on 2 cores) order the schedule."""
    from tiltctl.app.schedule import Part, Stage
    env = Stage("envelope", (
        Part("data", part_envelope_data, est=40),
        *(Part(f"train-{a}", part_envelope_train, {"arch": a}, after=("envelope.data",), est=50) for a in ("mlp", "lstm")),
        Part("eval-envelope", part_envelope_eval, {"which": "envelope"},
             after=("envelope.train-mlp", "envelope.train-lstm"), est=60),
        Part("eval-others", part_envelope_eval, {"which": "others"}, after=("train_pdp", "flight_logs.tlog"), est=90),
        *(Part(f"train-{a}-old", part_envelope_train, {"arch": a, "data": "data", "model": f"pdp-{a}-paper-inputs",
                                                       "inputs": "paper"}, after=("data",), est=40) for a in ("mlp", "lstm")),
        *(Part(f"eval-{w}", part_envelope_eval, {"which": w},
               after=("envelope.train-mlp", "envelope.train-lstm"), est=60) for w in ("alt", "matched")),
        Part("servo-match", part_servo_match, est=30),
        Part("test-maneuver-laws", part_test_maneuver_laws, est=15),
        Part("eval-old", part_envelope_eval, {"which": "old"},
             after=("envelope.train-mlp-old", "envelope.train-lstm-old", "flight_logs.tlog"), est=60),
    ), merge_envelope)
    trained = {"exact SMC": (), "MLP PDP (envelope)": ("envelope.train-mlp",),
               "LSTM PDP (envelope)": ("envelope.train-lstm",)}
    trained.update({**{f"{name}, {ALT}": after for name, after in trained.items()},
                    **{name: () for name in (*ROBUST_PAPER, *ROBUST_MATCHED)}})
    robust = Stage("robustness", tuple(Part(name, part_robustness, {"name": name}, after=trained[name],
                                            est=20 if not trained[name] else 45)
                                       for name in (*ROBUST_PAPER, *ROBUST_CONTROLLERS, *ROBUST_ALT, *ROBUST_MATCHED)),
                   merge_robustness)
    parts = []
    flights = sample_flights(quick)
    for f in flights[:-1]:
        data = f"data-envelope-{f}"
        parts.append(Part(f"data-{f}", part_envelope_data, {"flights": f, "name": data}, est=10))
        for arch in ("mlp", "lstm"):
            parts.append(Part(f"train-{arch}-{f}", part_envelope_train,
                              {"arch": arch, "data": data, "model": f"pdp-{arch}-envelope-{f}"},
                              after=(f"samples.data-{f}",), est=25))
        parts.append(Part(f"eval-{f}", part_samples_eval, {"flights": f},
                          after=(f"samples.train-mlp-{f}", f"samples.train-lstm-{f}"), est=35))
    parts.append(Part(f"eval-{flights[-1]}", part_samples_eval, {"flights": flights[-1]},
                      after=("envelope.train-mlp", "envelope.train-lstm"), est=35))
    return [env, robust, Stage("samples", tuple(parts), merge_samples)]
