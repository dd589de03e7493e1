"""``tiltctl reproduce``: the whole pipeline on its defaults, one Markdown report.

Each stage is a function ``stage(ctx) -> Section``; a stage that fails is reported as failed in the
report (with its error) and the job exits non-zero, so nothing is silently missing.
"""
from __future__ import annotations

import dataclasses
import json
import os
import time
import traceback
from pathlib import Path

import numpy as np

from . import plots, sim, trajectory
from .plant import Challenges
from .smc import SMC


@dataclasses.dataclass
class Context:
    out: Path
    quick: bool
    progress: bool
    results: dict = dataclasses.field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Flight time of the evaluation flights (the paper does not state it)."""
        return 10.0 if self.quick else 100.0


@dataclasses.dataclass
class Section:
    title: str
    markdown: str
    data: dict


def fmt(v, digits=4) -> str:
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(v)
    return f"{v:.{digits}g}"


def reached(ours, paper) -> str:
    """Verdict of a lower-is-better figure against the paper's."""
    if ours is None or paper is None:
        return "-"
    return "reached" if ours <= paper else "NOT reached"


def table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(c if isinstance(c, str) else fmt(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def stage_mil(ctx: Context) -> Section:
    """The exact-model SMC on the paper's five maneuvers, nominal plant and challenged plant."""
    trajs = [trajectory.maneuver(m) for m in range(1, 6)]
    runs = {}
    for label, ch in (("nominal", Challenges()), ("challenged", Challenges.parse(None, all_on=True))):
        res, wall = sim.simulate(SMC(), trajs, [1] * 5, ctx.duration, ch, log_every=20, progress=ctx.progress)
        runs[label] = (res, wall)
    rows = []
    for i in range(5):
        n, c = runs["nominal"][0][i], runs["challenged"][0][i]
        rows.append([f"{i + 1} ({trajectory.MANEUVER_USAGE[i + 1]})", n.tt_mae, c.tt_mae,
                     "yes" if (n.diverged or c.diverged) else "no", c.max_abs_beta_deg, c.max_w])
    fig = plots.flight_figure([runs["nominal"][0][4].log, runs["challenged"][0][4].log],
                              ["nominal plant", "challenged plant (seed 1)"], ctx.out / "mil_smc_m5.png",
                              "Exact-model SMC on the test trajectory (maneuver 5)")
    md = (f"Flights of {ctx.duration:g} s at 1 kHz from rest at the origin; challenged = all four of the "
          "paper's challenges (MODEL.md decisions), seed 1.\n\n"
          + table(["maneuver", "TT-MAE nominal", "TT-MAE challenged", "diverged", "max abs(beta) deg (ch.)",
                   "max w rad/s (ch.)"], rows)
          + f"\n\n![exact-model SMC]({fig.name})\n")
    data = {label: [r.summary() for r in res] for label, (res, _) in runs.items()}
    data["wall_s"] = {label: wall for label, (_, wall) in runs.items()}
    return Section("Model in the loop: the exact-model SMC", md, data)


PAPER_PDP_MAE = {("mlp", "a"): (0.0142, 0.0155, 942), ("mlp", "G"): (0.219, 0.222, 11888),
                 ("lstm", "a"): (0.0049, 0.0046, 1574), ("lstm", "G"): (0.077, 0.076, 20528)}
PAPER_SMC = {"mlp": (0.161, 1.05, 41.5), "lstm": (0.156, 0.21, 38.5)}
PAPER_DIRECT = {"mlp": (1400, 45000, 3.86, 10.85), "lstm": (300, 257864, 2.62, 10.61),
                "transformer": (10000, 14580, 5.26, 9.49)}
N_SEEDS = 20


def stage_data(ctx: Context) -> Section:
    """The paper's data set: maneuvers 1-5 flown by the exact-model SMC, logged at 10 Hz."""
    from . import dataset
    dur = 20.0 if ctx.quick else 200.0
    ds = dataset.collect(SMC(), duration=dur, progress=ctx.progress)
    dataset.save(ds, ctx.out / "data")
    ctx.results["_dataset"] = ds
    m = ds.meta
    rows = [[f"{k} ({trajectory.MANEUVER_USAGE[int(k)]})", p, v, m["tt_mae_per_maneuver"][k]]
            for k, v, p in zip(m["samples_per_maneuver"], m["samples_per_maneuver"].values(),
                               ["2000", "5000", "1000", "1000", "1000"])]
    md = (f"Each maneuver flown for {dur:g} s by the exact-model SMC on the nominal plant, logged every 0.1 s "
          "(`tiltctl collect`). **Departure from the paper:** its table lists 2000/5000/1000/1000/1000 "
          "samples, but 200 s at 0.1 s gives 2000 per maneuver; we keep all 2000 of each (10,000 in all, the "
          "paper's stated total). The PDPs train on every other training sample (\"half the data points\").\n\n"
          + table(["maneuver", "paper's samples", "our samples", "TT-MAE while collecting"], rows))
    return Section("Data set (paper section IV.A)", md, {k: v for k, v in m.items() if k != "fields"})


def stage_train_pdp(ctx: Context) -> Section:
    """Both PDPs (MLP and LSTM) trained on the exact labels; the MAE table beside the paper's."""
    from . import training
    ds = ctx.results["_dataset"]
    rows, data = [], {}
    for arch in ("mlp", "lstm"):
        m = training.train_pdp(arch, ds, ctx.out / "models" / f"pdp-{arch}", progress=ctx.progress, quick=ctx.quick)
        data[arch] = m
        for which in ("a", "G"):
            pm = PAPER_PDP_MAE[(arch, which)]
            mae = m["mae"][which]
            comparable = mae["test"]["mae"] if which == "a" else mae["test"]["mae_norm"]
            rows.append([arch.upper(), which, pm[0], pm[1], mae["train"]["mae"], mae["test"]["mae"],
                         mae["train"]["mae_norm"], mae["test"]["mae_norm"], reached(comparable, pm[1]),
                         pm[2], m["params"][which], m["epochs"][which], m["wall_s"][which]])
    md = ("MAE of the predicted a and G against the exact model's, train split (the half used) and test split "
          "(maneuver 5). *phys*: physical units (a: m/s^2 and rad/s^2; G: the entries of "
          "d x_bar_ddot / d v, order 1e-6 to 1e-4). *norm*: each output column's error divided by that "
          "column's standard deviation over the training split (a's X, Y, Z rows are constant and left out). "
          "The paper gives no units or scaling for G: its 0.2 / 0.08 cannot be physical (all G entries are "
          "below 2e-4), so the comparable figure for G is the normalised one; for a the physical one is.\n\n"
          + table(["net", "item", "paper train", "paper test", "ours train (phys)", "ours test (phys)",
                   "ours train (norm)", "ours test (norm)", "paper test", "paper params", "our params", "epochs",
                   "train s"], rows)
          + "\n\n*paper test*: our comparable test figure (a: phys, G: norm) against the paper's test MAE.\n"
          + _pdp_misses(rows, input_coverage(ds), ctx.quick))
    data["input_coverage"] = input_coverage(ds)
    return Section("Plant dynamics predictors (paper Table 'Performance comparison')", md, data)


def input_coverage(ds) -> dict:
    """Per split, how far the a-net's inputs (angles and rates) leave the range of the training split:
    the fraction of samples with an input outside it by more than 1 % of that range, and the largest
    excess per input."""
    from .nets import A_INPUTS
    from .training import INPUT_NAMES
    train = ds.splits["train"]["x"][:, A_INPUTS]
    lo, hi = train.min(axis=0), train.max(axis=0)
    out = {}
    for split in ("validation", "test"):
        x = ds.splits[split]["x"][:, A_INPUTS]
        excess = np.maximum(lo - x, 0.0) + np.maximum(x - hi, 0.0)
        out[split] = {"fraction_outside": float((excess > 0.01 * (hi - lo)).any(axis=1).mean()),
                      "max_excess": dict(zip(INPUT_NAMES["a"], excess.max(axis=0).tolist()))}
    return out


def _pdp_misses(rows, coverage: dict, quick: bool) -> str:
    """The paper figures not reached, with the measured value and what was measured about why."""
    missed = [r for r in rows if r[8] == "NOT reached"]
    if not missed:
        return ""
    lines = [f"- {r[0]} {r[1]}: test MAE {fmt(r[5] if r[1] == 'a' else r[7])} against the paper's {fmt(r[3])}."
             for r in missed]
    if quick:
        why = "--quick trains for at most 100 epochs: these figures are not comparable with the paper's."
    else:
        cov = "; ".join(f"{split}: {100 * c['fraction_outside']:.0f} % of the samples, largest excess "
                        + ", ".join(f"{k} {v:.2g}" for k, v in c["max_excess"].items() if v > 1e-3)
                        for split, c in coverage.items())
        why = ("Measured about the a-nets: their inputs leave the range of the training maneuvers by more than "
               f"1 % of it ({cov}; rad and rad/s). Early stopping watches the validation maneuver, so it picks "
               "the epoch on extrapolation error, not on fit. (psi, which a does not depend on, already enters "
               "the a-nets with a zero gain, tiltctl/nets.py: without that the LSTM a-net's test MAE was 0.026.)")
    return "\n**Not reached:**\n\n" + "\n".join(lines) + "\n\n" + why + "\n"


def _flights(ctrl, challenges, seeds, duration, ctx, log_every=20):
    trajs = [trajectory.maneuver(5)] * len(seeds)
    res, wall = sim.simulate(ctrl, trajs, seeds, duration, challenges, log_every=log_every, progress=ctx.progress)
    return res, wall


def stage_neural_smc(ctx: Context) -> Section:
    """Neural SMC on the test trajectory: baseline (exact plant) and challenged, both PDPs."""
    from . import controllers
    rows, data, figs = [], {}, []
    challenged = Challenges.parse(None, all_on=True)
    seeds = list(range(1, (4 if ctx.quick else N_SEEDS) + 1))
    base_logs, ch_logs, labels = [], [], []
    for name, mk in (("exact SMC", lambda: SMC()),
                     ("MLP PDP", lambda: controllers.make("neural-smc", "mlp", ctx.out / "models" / "pdp-mlp")),
                     ("LSTM PDP", lambda: controllers.make("neural-smc", "lstm", ctx.out / "models" / "pdp-lstm"))):
        base, wall = _flights(mk(), Challenges(), [1], ctx.duration, ctx)
        # The spread over seeds is for the PDP controllers; the exact-model SMC flies seed 1 only.
        ch, wall_ch = _flights(mk(), challenged, seeds if "PDP" in name else [1], ctx.duration, ctx)
        tt = np.array([r.tt_mae for r in ch])
        div = [r.seed for r in ch if r.diverged]
        key = name.split()[0].lower()
        paper = PAPER_SMC.get(key, (None, None, None))
        verdict = ("-" if paper[0] is None else
                   f"{reached(base[0].tt_mae, paper[0])} / {reached(ch[0].tt_mae, paper[1])}")
        rows.append([name, paper[0], base[0].tt_mae, paper[1], ch[0].tt_mae,
                     float(np.median(tt)) if len(ch) > 1 else None, float(tt.max()) if len(ch) > 1 else None,
                     f"{len(div)}/{len(ch)}", verdict, paper[2], wall, 1e6 * wall / base[0].steps])
        data[name] = {"baseline": base[0].summary(), "challenged": [r.summary() for r in ch],
                      "baseline_wall_s": wall, "challenged_wall_s": wall_ch, "diverged_seeds": div}
        base_logs.append(base[0].log)
        ch_logs.append(ch[0].log)
        labels.append(name)
    f1 = plots.flight_figure(base_logs, labels, ctx.out / "neural_smc_baseline.png",
                             "Baseline: exact plant, test trajectory (maneuver 5)")
    f2 = plots.flight_figure(ch_logs, labels, ctx.out / "neural_smc_challenged.png",
                             "Challenged plant, seed 1, test trajectory (maneuver 5)")
    md = (f"Test trajectory (maneuver 5), {ctx.duration:g} s at 1 kHz. Baseline: the exact plant. Challenged: all "
          f"four challenges; seed 1 as the paper's single run, and seeds 1-{seeds[-1]} for the spread. "
          "*Run time*: wall-clock seconds of the baseline flight in this process (plant RK4 + controller + "
          "logging, one flight, `tiltctl simulate` equivalent) and the cost per control step; the paper's "
          "run time is for its own (unstated) simulation set-up, so only the MLP/LSTM ratio is comparable.\n\n"
          + table(["controller", "paper baseline TT-MAE", "ours baseline", "paper challenged", "ours challenged seed 1",
                   f"ours challenged median ({len(seeds)} seeds)", "ours worst", "diverged",
                   "paper TT-MAE (baseline / challenged s1)", "paper run time s",
                   "our run time s", "us per step"], rows)
          + f"\n\n![baseline]({f1.name})\n\n![challenged]({f2.name})\n")
    return Section("Neural SMC (paper Table 'Comparison of performance and computation cost')", md, data)


def stage_direct(ctx: Context) -> Section:
    """The negative result: direct input-output networks, trained and flown on a training trajectory."""
    from . import controllers, training
    ds = ctx.results["_dataset"]
    rows, data, logs, labels = [], {}, [], []
    fly = 5.0 if ctx.quick else 30.0
    for arch in ("mlp", "lstm", "transformer"):
        out = ctx.out / "models" / f"direct-{arch}"
        m = training.train_direct(arch, ds, out, progress=ctx.progress, quick=ctx.quick,
                                  **({} if ctx.quick else {"max_epochs": 150}))
        ctrl = controllers.make("direct", arch, out)
        res, _ = sim.simulate(ctrl, [trajectory.maneuver(1)], [1], fly, log_every=10, progress=ctx.progress)
        r = res[0]
        p = PAPER_DIRECT[arch]
        mae = m["mae"]["direct"]
        rows.append([arch, p[0], m["epochs"]["direct"], p[1], m["params"]["direct"], p[2], mae["train"]["mae"], p[3],
                     mae["test"]["mae"], "diverged at %.2f s" % r.t_diverge if r.diverged else "no", r.tt_mae])
        data[arch] = {"train": m, "flight": r.summary()}
        logs.append(r.log)
        labels.append(f"direct {arch}")
    fig = plots.flight_figure(logs, labels, ctx.out / "direct_flights.png",
                              "Direct input-output controllers on a training trajectory (maneuver 1)")
    md = ("Networks from (x_bar, x_bar_d) to u = (w, beta), trained on the same data (all training samples), "
          f"MAE over the 8 commands in their physical units (rad/s and rad mixed, as the paper's table). Then "
          f"flown in closed loop on maneuver 1 (a training trajectory) for {fly:g} s on the nominal plant; a flight "
          "diverges as defined in the README.\n\n"
          + table(["net", "paper epochs", "our epochs", "paper params", "our params", "paper train MAE",
                   "our train MAE", "paper test MAE", "our test MAE", "closed loop", "TT-MAE flown"], rows)
          + f"\n\n![direct]({fig.name})\n")
    return Section("The negative result: direct input-output control (paper section IV)", md, data)


def stage_flight_logs(ctx: Context) -> Section:
    """PDP trained from flight logs of a low-performance attitude-only controller."""
    from . import controllers, dataset, flightlog, training
    n, dur = (3, 20.0) if ctx.quick else (6, 120.0)
    paths = flightlog.record(ctx.out / "logs", flights=n, duration=dur, progress=ctx.progress)
    ds = flightlog.log_dataset({"train": paths[:-1], "validation": paths[-1:]}, ctx.results["_dataset"])
    out = ctx.out / "models" / "pdp-lstm-logs"
    # Every other log sample (100 Hz logs: 50 Hz is plenty) and at most 300 epochs keep this stage to
    # a few minutes on 2 cores; the joint structured fit stops improving well before that.
    m = training.train_pdp("lstm", ds, out, targets="structured", progress=ctx.progress, quick=ctx.quick,
                           half_data=True, **({} if ctx.quick else {"max_epochs": 300}))
    challenged = Challenges.parse(None, all_on=True)
    rows, logs = [], []
    for label, ch in (("baseline", Challenges()), ("challenged seed 1", challenged)):
        res, _ = _flights(controllers.make("neural-smc", "lstm", out), ch, [1], ctx.duration, ctx)
        rows.append([label, res[0].tt_mae, "yes" if res[0].diverged else "no"])
        logs.append(res[0].log)
    fig = plots.flight_figure(logs, ["log-trained LSTM PDP, baseline", "log-trained LSTM PDP, challenged"],
                              ctx.out / "log_trained.png", "Neural SMC with a PDP learned from flight logs only")
    mae = m["mae"]
    md = (f"{n} flights of {dur:g} s of the attitude-only controller (tiltctl/attitude.py: PD per axis through the "
          "constant level-attitude allocation, with a multi-sine excitation) on random references, recorded as "
          f"MAVLink .tlog files at 100 Hz ({', '.join(p.name for p in paths)}; messages in tiltctl/flightlog.py). "
          "Training sees the logs only: states, commands, and accelerations estimated by central differences; "
          "the loss is the structured x_bar_ddot = a_hat + G_hat v. The test split (maneuver 5 of the SMC data "
          "set, with exact labels) is used only to evaluate.\n\n"
          + table(["item", "log-trained test MAE (phys)", "label-trained LSTM test MAE (phys)"],
                  [[k, mae[k]["test"]["mae"],
                    ctx.results.get("train_pdp", {}).get("lstm", {}).get("mae", {}).get(k, {}).get("test", {}).get("mae")]
                   for k in ("a", "G", "accel") if k in mae and "test" in mae[k]])
          + "\n\nNeural SMC with the log-trained PDP on the test trajectory:\n\n"
          + table(["plant", "TT-MAE", "diverged"], rows) + f"\n\n![log-trained]({fig.name})\n")
    return Section("Training from flight logs (the paper's claim)", md, {"train": m, "flights": rows,
                                                                         "logs": [str(p) for p in paths]})


def stage_learned_plant(ctx: Context) -> Section:
    """The learned model as a simulator: the same controller on the learned and on the true plant."""
    from .learned_plant import LearnedPlant
    from .modeldir import load_pdp
    rows, data = [], {}
    true, _ = _flights(SMC(), Challenges(), [1], ctx.duration, ctx, log_every=100)
    for arch in ("mlp", "lstm"):
        net_a, net_g, _ = load_pdp(ctx.out / "models" / f"pdp-{arch}")
        learned, _ = sim.simulate(SMC(), [trajectory.maneuver(5)], [1], ctx.duration, log_every=100,
                                  plant=LearnedPlant(net_a, net_g, Challenges(), [1]))
        n = min(len(true[0].log["t"]), len(learned[0].log["t"]))
        d = np.abs(true[0].log["x"][:n, :6] - learned[0].log["x"][:n, :6])
        rows.append([arch.upper(), float(d[:, :3].mean()), float(d[:, :3].max()), float(np.degrees(d[:, 3:].mean())),
                     float(np.degrees(d[:, 3:].max())), learned[0].tt_mae])
        data[arch] = {"pos_mean_m": rows[-1][1], "pos_max_m": rows[-1][2], "att_mean_deg": rows[-1][3],
                      "att_max_deg": rows[-1][4]}
    md = ("`tiltctl simulate --plant learned --model DIR`: RK4 on x_bar_ddot = a_hat + G_hat v. The exact-model "
          f"SMC flies the test trajectory ({ctx.duration:g} s) once on the true plant and once on the learned one; "
          "the table gives how far the two flights' x_bar drift apart.\n\n"
          + table(["PDP", "mean pos. drift m", "max pos. drift m", "mean att. drift deg", "max att. drift deg",
                   "TT-MAE on learned plant"], rows))
    return Section("The learned model as a simulator", md, data)


class _HilArgs:
    """The options of `tiltctl hil` for one run from the report."""

    def __init__(self, **kw):
        self.gen, self.exact, self.model, self.port, self.baud, self.tlog, self.json = None, False, None, None, 921600, None, True
        self.seed, self.duration, self.plot, self.budget = 1, 20.0, None, None
        self.mil_model, self.keep_result = None, False
        self.__dict__.update(kw)


def stage_codegen_hil(ctx: Context) -> Section:
    """Export the LSTM neural SMC to C, fly it at SIL, PIL-host and PIL-M4F, check the budget."""
    from codegen.cli import export
    from . import hil_run
    model = ctx.out / "models" / "pdp-lstm"
    gen = ctx.out / "gen" / "pdp-lstm"
    man = export(model, gen)
    dur = 2.0 if ctx.quick else 20.0
    traj = trajectory.maneuver(5)
    rows, data = [], {"manifest": {k: man.get(k) for k in ("flash_const_bytes", "ram_bytes", "nets")}}
    m4f_nominal = None
    for label, ch in (("nominal", Challenges()), ("challenged", Challenges.parse(None, all_on=True))):
        for target in ("sil", "host", "m4f"):
            args = _HilArgs(gen=str(gen), mil_model=model, target=target, duration=dur, keep_result=True,
                            tlog=str(ctx.out / "hil" / f"{target}_{label}.tlog"))
            r = hil_run.run(args, traj, ch)
            lockstep = r.pop("_lockstep")
            if (target, label) == ("m4f", "nominal"):
                m4f_nominal = (lockstep, r["bit_exact"])
            if target == "sil":
                mil = r.get("mil_tt_mae")
                rows.append([label, "SIL (in-process)", "reference", r["tt_mae"], mil,
                             f"{100 * abs(r['tt_mae'] - mil) / mil:.4f} %" if mil else "-",
                             r["command_difference"]["max_rel_w"] if "command_difference" in r else None,
                             r["steps_per_s"], None])
            else:
                rows.append([label, "PIL-host (pty)" if target == "host" else "PIL-M4F (QEMU)",
                             f"{'yes' if r['bit_exact'] else 'NO'} ({r['mismatches']} mismatches)", r["tt_mae"], None, "-",
                             None, r["steps_per_s"], r.get("step_instructions_max")])
            data[f"{target}_{label}"] = {k: v for k, v in r.items() if k not in ("link_status",)}
    # The budget's per-step instructions are those of the nominal M4F flight above (-icount: exact).
    from hil.budget import DEFAULT_BUDGET
    b = hil_run.budget_of_run(gen, str(model), m4f_nominal[0], m4f_nominal[1], DEFAULT_BUDGET,
                              ctx.out / "m4f_step_instructions.png", traj.name)
    data["budget"] = b
    md = (f"`tiltctl export` of the LSTM PDP (nets through ONNX, law through CasADi, float32, fixed size), then "
          f"the test trajectory for {dur:g} s at each level. SIL is compared with the Python design (MIL: TT-MAE "
          "and the per-step command difference at the inputs the C saw, relative for w); PIL-host and PIL-M4F "
          "are compared with SIL bit for bit, every command of every step.\n\n"
          + table(["plant", "level", "bit-exact vs SIL", "TT-MAE", "MIL TT-MAE", "SIL vs MIL", "max rel. w diff",
                   "lockstep steps/s", "M4F instructions/step (max)"], rows)
          + "\n\nBudget (`tiltctl budget --target m4f`, hil/budget_m4f.json; per-step instructions of the nominal "
            "PIL-M4F flight above):\n\n"
          + table(["check", "value", "limit", "ok"], [[c["name"], c["value"], c["limit"], "yes" if c["ok"] else "NO"]
                                                     for c in b["checks"]])
          + f"\n\nMedian {b['step_instructions_median']:.0f} instructions per step "
            f"({100 * b['step_period_fraction_at_1_cpi']:.1f} % of a 1 kHz period at 168 MHz and 1 instruction per cycle; "
            "QEMU counts instructions, not cycles).\n\n![per-step instructions](m4f_step_instructions.png)\n")
    return Section("Generated C in the loop: SIL, PIL-host, PIL-M4F, budget", md, data)


STAGES = [stage_mil, stage_data, stage_train_pdp, stage_neural_smc, stage_direct, stage_flight_logs,
          stage_learned_plant, stage_codegen_hil]


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def _write_report(ctx: Context, sections, wall: float, done: bool) -> None:
    md = [f"# tiltctl reproduce{' (quick)' if ctx.quick else ''}\n",
          "The paper's experiments re-run on this project's model (MODEL.md). Every number below was "
          f"measured by this run ({'total' if done else 'so far'} {wall:.0f} s"
          f"{'' if done else ', still running'}).\n"]
    for sec in sections:
        md.append(f"## {sec.title}\n\n{sec.markdown}\n")
    _write_atomic(ctx.out / "report.md", "\n".join(md))
    public = {k: v for k, v in ctx.results.items() if not k.startswith("_")}
    _write_atomic(ctx.out / "results.json", json.dumps(public, indent=1, default=_json_default))


def run(out: Path, quick: bool = False, progress: bool = True, stages=None) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ctx = Context(out, quick, progress)
    sections, failed = [], []
    t0 = time.perf_counter()
    for stage in stages or STAGES:
        t1 = time.perf_counter()
        name = stage.__name__.removeprefix("stage_")
        if progress:
            print(f"[reproduce] {name} ...", flush=True)
        try:
            sec = stage(ctx)
        except Exception as exc:   # a failed stage is reported, never hidden
            failed.append(name)
            sec = Section(f"Stage '{name}' FAILED", f"```\n{traceback.format_exc()}\n```\n", {"error": str(exc)})
        sec.data["stage_wall_s"] = time.perf_counter() - t1
        sec.markdown += f"\n*Stage wall time: {sec.data['stage_wall_s']:.0f} s.*\n"
        ctx.results[name] = sec.data
        sections.append(sec)
        _write_report(ctx, sections, time.perf_counter() - t0, done=False)   # nothing lost if interrupted
    wall = time.perf_counter() - t0
    _write_report(ctx, sections, wall, done=True)
    return {"report": str(out / "report.md"), "wall_s": wall, "stages": [s.__name__ for s in stages or STAGES],
            "failed": failed, "exit_status": 1 if failed else 0}


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)
