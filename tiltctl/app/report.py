"""The reproduce report, rendered from a run's results alone (results.json: what each stage measured).

``render(results) -> markdown`` is pure: every "ours" number comes from ``results``; the paper's
figures are the constants below, each from the seed paper's tables (cited, not measured).
"""
from __future__ import annotations

import numpy as np

from tiltctl.vehicle import trajectory

# The seed paper's tables (../shared/seed): Table "Performance comparison" (PDP MAE: train, test,
# parameter count), Table "Comparison of performance and computation cost" (neural SMC TT-MAE
# baseline, challenged, run time s), and the direct networks' table (epochs, parameters, MAE).
PAPER_PDP_MAE = {("mlp", "a"): (0.0142, 0.0155, 942), ("mlp", "G"): (0.219, 0.222, 11888),
                 ("lstm", "a"): (0.0049, 0.0046, 1574), ("lstm", "G"): (0.077, 0.076, 20528)}
PAPER_SMC = {"mlp": (0.161, 1.05, 41.5), "lstm": (0.156, 0.21, 38.5)}
PAPER_DIRECT = {"mlp": (1400, 45000, 3.86, 10.85), "lstm": (300, 257864, 2.62, 10.61),
                "transformer": (10000, 14580, 5.26, 9.49)}
PAPER_SAMPLES = {"1": 2000, "2": 5000, "3": 1000, "4": 1000, "5": 1000}   # its data-set table


def fmt(v, digits=4) -> str:
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(v)
    if isinstance(v, str):
        return v
    return f"{v:.{digits}g}"


def reached(ours, paper) -> str:
    """Verdict of a lower-is-better figure against the paper's."""
    if ours is None or paper is None:
        return "-"
    return "reached" if ours <= paper else "NOT reached"


def table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _usage(m) -> str:
    return f"{m} ({trajectory.MANEUVER_USAGE[int(m)]})"


def render_mil(d: dict) -> tuple[str, str]:
    rows = []
    for i, (n, c) in enumerate(zip(d["nominal"], d["challenged"])):
        rows.append([_usage(i + 1), n["tt_mae"], c["tt_mae"], n["diverged"] or c["diverged"],
                     c["max_abs_beta_deg"], c["max_w"]])
    md = (f"Flights of {d['duration_s']:g} s at 1 kHz from rest at the origin; challenged = all four of the "
          "paper's challenges (MODEL.md decisions), seed 1.\n\n"
          + table(["maneuver", "TT-MAE nominal", "TT-MAE challenged", "diverged", "max abs(beta) deg (ch.)",
                   "max w rad/s (ch.)"], rows)
          + f"\n\n![exact-model SMC]({d['figure']})\n")
    return "Model in the loop: the exact-model SMC", md


def render_data(d: dict) -> tuple[str, str]:
    counts = d["samples_per_maneuver"]
    rows = [[_usage(m), PAPER_SAMPLES.get(m), n, d["tt_mae_per_maneuver"][m]] for m, n in counts.items()]
    total = sum(counts.values())
    per = sorted(set(counts.values()))
    per_text = f"{per[0]} of each" if len(per) == 1 else "per maneuver as listed"
    md = (f"Each maneuver flown for {d['duration_s']:g} s by the exact-model SMC on the nominal plant, logged "
          f"every {d['log_dt_s']:g} s (`tiltctl collect`). **Departure from the paper:** its table lists "
          + "/".join(str(PAPER_SAMPLES[m]) for m in sorted(PAPER_SAMPLES))
          + f" samples, which {d['duration_s']:g} s at {d['log_dt_s']:g} s cannot give; we keep every sample: "
          f"{per_text}, {total:,} in all (the paper states 10,000). The PDPs train on every other training "
          "sample (\"half the data points\").\n\n"
          + table(["maneuver", "paper's samples", "our samples", "TT-MAE while collecting"], rows))
    return "Data set (paper section IV.A)", md


def _pdp_rows(d: dict) -> list[list]:
    rows = []
    for arch in ("mlp", "lstm"):
        m = d[arch]
        for which in ("a", "G"):
            pm = PAPER_PDP_MAE[(arch, which)]
            mae = m["mae"][which]
            comparable = mae["test"]["mae"] if which == "a" else mae["test"]["mae_norm"]
            rows.append([arch.upper(), which, pm[0], pm[1], mae["train"]["mae"], mae["test"]["mae"],
                         mae["train"]["mae_norm"], mae["test"]["mae_norm"], reached(comparable, pm[1]),
                         pm[2], m["params"][which], m["epochs"][which], m["wall_s"][which]])
    return rows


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
               "the epoch on extrapolation error, not on fit. (psi, which a does not depend on, enters the "
               "a-nets with a zero gain: tiltctl/nets.py.)")
    return "\n**Not reached:**\n\n" + "\n".join(lines) + "\n\n" + why + "\n"


def render_train_pdp(d: dict) -> tuple[str, str]:
    rows = _pdp_rows(d)
    md = ("MAE of the predicted a and G against the exact model's, train split (the half used) and test split "
          "(maneuver 5). *phys*: physical units (a: m/s^2 and rad/s^2; G: the entries of "
          "d x_bar_ddot / d v, order 1e-6 to 1e-4). *norm*: each output column's error divided by that "
          "column's standard deviation over the training split (a's X, Y, Z rows are constant and left out). "
          "The paper gives no units or scaling for G: its G figures cannot be physical (all G entries are "
          "below 2e-4), so the comparable figure for G is the normalised one; for a the physical one is.\n\n"
          + table(["net", "item", "paper train", "paper test", "ours train (phys)", "ours test (phys)",
                   "ours train (norm)", "ours test (norm)", "paper test", "paper params", "our params", "epochs",
                   "train s"], rows)
          + "\n\n*paper test*: our comparable test figure (a: phys, G: norm) against the paper's test MAE.\n"
          + _pdp_misses(rows, d["input_coverage"], d["quick"]))
    return "Plant dynamics predictors (paper Table 'Performance comparison')", md


def render_neural_smc(d: dict) -> tuple[str, str]:
    seeds = d["seeds"]
    rows = []
    for name, c in d["controllers"].items():
        base, ch = c["baseline"], c["challenged"]
        tt = np.array([r["tt_mae"] for r in ch])
        paper = PAPER_SMC.get(name.split()[0].lower(), (None, None, None))
        verdict = ("-" if paper[0] is None else
                   f"{reached(base['tt_mae'], paper[0])} / {reached(ch[0]['tt_mae'], paper[1])}")
        us = c.get("us_per_step")
        rows.append([name, paper[0], base["tt_mae"], paper[1], ch[0]["tt_mae"],
                     float(np.median(tt)) if len(ch) > 1 else None, float(tt.max()) if len(ch) > 1 else None,
                     f"{len(c['diverged_seeds'])}/{len(ch)}", verdict, paper[2],
                     None if us is None else us * base["steps"] / 1e6, us])
    f1, f2 = d["figures"]
    md = (f"Test trajectory (maneuver 5), {d['duration_s']:g} s at 1 kHz. Baseline: the exact plant. Challenged: "
          f"all four challenges; seed 1 as the paper's single run, and seeds {seeds[0]}-{seeds[-1]} for the spread. "
          "The baseline and challenged flights of a controller fly in one batch; *run time*: the cost per "
          f"control step of a single baseline flight of {d['controllers']['exact SMC'].get('timing_flight_s', 0):g} s "
          "in its process (plant RK4 + controller, `tiltctl simulate` equivalent), and that cost times the "
          "flight's steps; the paper's run time is for its own (unstated) simulation set-up, so only the "
          "MLP/LSTM ratio is comparable.\n\n"
          + table(["controller", "paper baseline TT-MAE", "ours baseline", "paper challenged", "ours challenged seed 1",
                   f"ours challenged median ({len(seeds)} seeds)", "ours worst", "diverged",
                   "paper TT-MAE (baseline / challenged s1)", "paper run time s",
                   "our run time s (us per step x steps)", "us per step"], rows)
          + f"\n\n![baseline]({f1})\n\n![challenged]({f2})\n")
    return "Neural SMC (paper Table 'Comparison of performance and computation cost')", md


def render_direct(d: dict) -> tuple[str, str]:
    rows = []
    for arch, n in d["nets"].items():
        m, r, p = n["train"], n["flight"], PAPER_DIRECT[arch]
        mae = m["mae"]["direct"]
        rows.append([arch, p[0], m["epochs"]["direct"], p[1], m["params"]["direct"], p[2], mae["train"]["mae"], p[3],
                     mae["test"]["mae"], "diverged at %.2f s" % r["t_diverge"] if r["diverged"] else "no", r["tt_mae"]])
    md = ("Networks from (x_bar, x_bar_d) to u = (w, beta), trained on the same data (all training samples), "
          "MAE over the 8 commands in their physical units (rad/s and rad mixed, as the paper's table). Then "
          f"flown in closed loop on maneuver 1 (a training trajectory) for {d['fly_s']:g} s on the nominal plant; "
          "a flight diverges as defined in the README.\n\n"
          + table(["net", "paper epochs", "our epochs", "paper params", "our params", "paper train MAE",
                   "our train MAE", "paper test MAE", "our test MAE", "closed loop", "TT-MAE flown"], rows)
          + f"\n\n![direct]({d['figure']})\n")
    return "The negative result: direct input-output control (paper section IV)", md


LOG_FORMAT_NAMES = {"tlog": "MAVLink .tlog", "ulg": "PX4 ULog (.ulg)", "bin": "ArduPilot DataFlash (.bin)"}


def render_flight_logs(d: dict, results: dict) -> tuple[str, str]:
    label_trained = (results.get("train_pdp") or {}).get("lstm", {}).get("mae", {})
    mae_rows, rows = [], []
    for fmt, r in d["formats"].items():
        name = LOG_FORMAT_NAMES.get(fmt, fmt)
        mae = r["train"]["mae"]
        mae_rows += [[name, k, mae[k]["test"]["mae"], label_trained.get(k, {}).get("test", {}).get("mae")]
                     for k in ("a", "G", "accel") if k in mae and "test" in mae[k]]
        rows += [[name, label, f["tt_mae"], f["diverged"]] for label, f in r["flights"].items()]
    first = next(iter(d["formats"].values()))
    md = (f"{d['log_flights']} flights of {d['log_duration_s']:g} s of the attitude-only controller "
          "(tiltctl/control/attitude.py: PD per axis through the constant level-attitude allocation, with a "
          "multi-sine excitation) on random references, each written three times from the same simulated flight "
          f"({', '.join(first['logs'])} and the same names as .ulg and .bin): a MAVLink .tlog at 100 Hz, a PX4 ULog "
          "(vehicle_attitude, vehicle_angular_velocity, actuator_outputs at 100 Hz, vehicle_local_position at "
          "50 Hz) and an ArduPilot DataFlash log (ATT, IMU, RCOU at 100 Hz, XKF1 at 25 Hz, outputs as whole "
          "PWM microseconds); topics, frames and the resampling rule in the README's \"Flight logs\". Training "
          "sees the logs only: states, commands, and accelerations estimated by central differences; the loss is "
          "the structured x_bar_ddot = a_hat + G_hat v, one LSTM PDP per format. The test split (maneuver 5 of "
          "the SMC data set, with exact labels) is used only to evaluate.\n\n"
          + table(["log format", "item", "log-trained test MAE (phys)", "label-trained LSTM test MAE (phys)"],
                  mae_rows)
          + f"\n\nNeural SMC with each log-trained PDP on the test trajectory ({d['duration_s']:g} s):\n\n"
          + table(["log format", "plant", "TT-MAE", "diverged"], rows) + f"\n\n![log-trained]({d['figure']})\n")
    return "Training from flight logs (the paper's claim)", md


def render_learned_plant(d: dict) -> tuple[str, str]:
    rows = [[arch.upper(), r["pos_mean_m"], r["pos_max_m"], r["att_mean_deg"], r["att_max_deg"], r["tt_mae_learned"]]
            for arch, r in d["drift"].items()]
    md = ("`tiltctl simulate --plant learned --model DIR`: RK4 on x_bar_ddot = a_hat + G_hat v. The exact-model "
          f"SMC flies the test trajectory ({d['duration_s']:g} s) once on the true plant and once on the learned "
          "one; the table gives how far the two flights' x_bar drift apart.\n\n"
          + table(["PDP", "mean pos. drift m", "max pos. drift m", "mean att. drift deg", "max att. drift deg",
                   "TT-MAE on learned plant"], rows))
    return "The learned model as a simulator", md


ALT_GROUP = "clip law"      # reproduce_beyond.ALT
_ALLOCATION_NAMES = {"clip": "issue 12's: each rotor's force clipped to its reachable tilt",
                     "ls": "issue 26's: the four rotor forces fitted to the wrench along the reachable tilts"}


def render_envelope(d: dict) -> tuple[str, str]:
    from tiltctl.app.evaluate import format_side_by_side, format_table
    tr, old = d["train"], d.get("train_old", {})
    laws = "; ".join(f"{name}: " + ("the paper's allocation (slew_dps 0)" if g["slew_dps"] == 0 else
                                     "each plant's own servo (slew_dps matched: 0 on the nominal plant, "
                                     "150 deg/s on the challenged one)" if g["slew_dps"] == "matched" else
                                     f"the slew-aware allocation ({g['slew_dps']:g} deg/s"
                                     + (f", {_ALLOCATION_NAMES.get(g['allocation'], g['allocation'])})"
                                        if g.get("allocation") else ")"))
                     + ("" if g["judged"] else ", reported, not judged") for name, g in d.get("groups", {}).items())
    pair = [r for r in d["table"] if r["controller"] in d["side_by_side"]]
    md = ("`tiltctl evaluate`: random trajectories of the paper's envelope (X, Y, Z amplitudes 2-5 m, roll and "
          "pitch 15-30 deg, yaw 90-360 deg, frequencies 0.1-0.5 rad/s, phase 0; tiltctl/vehicle/trajectory.py "
          f"Envelope), {d['n']} of them, {d['duration_s']:g} s each, flown by the exact SMC and every PDP of this "
          "run, on the nominal plant and the challenged one (flight i: seed i + 1).\n\n"
          "**The old defaults beside the new** (`tiltctl evaluate --controllers FILE`, README 'Comparing "
          "defaults'). Old: the paper's data set (`collect --design paper`), the state as the nets' input "
          "(`train pdp --inputs paper`: psi raw), the paper's allocation; new: the envelope data design "
          f"(`tiltctl collect`'s default: {d['design']['flights']} flights x {d['design']['duration']:g} s, every "
          f"other one challenged, split by flight: "
          + " / ".join(f"{n:,} {split}" for split, n in d["samples_per_split"].items())
          + " samples), psi through sin and cos "
          "(`--inputs wrap`, the default), the slew-aware allocation. Parameters: new MLP "
          f"{tr['mlp']['params']}, LSTM {tr['lstm']['params']}"
          + (f"; old MLP {old['mlp']['params']}, LSTM {old['lstm']['params']}" if old else "")
          + f". Laws: {laws}.\n\n" + format_side_by_side(pair)
          + "\n\nEvery controller, with each one's ratio to its own group's exact SMC on the same flights and the "
          "steps outside its training envelope (the paper-data PDPs with psi through sin and cos are the ones of "
          "the paper's tables above, flown under the new law):\n\n" + format_table(d["table"])
          + (f"\n\n**Last round's law** (group `{ALT_GROUP}`): the exact SMC and the envelope PDPs under issue 12's "
             "\"clip\" allocation, beside the paper's law (the old defaults' exact SMC) and issue 26's \"ls\" (the new "
             "defaults'); the side-by-side table's columns." if ALT_GROUP in d.get("groups", {}) else "")
          + _matched_md(d)
          + "\n\nA learned controller of the new defaults that diverges where the exact SMC flies through: "
          + ("; ".join(d["verdict"]["failed"]) or "none") + "."
          + (_servo_match_md(d["servo_match"]) if "servo_match" in d else ""))
    return "Beyond the paper's trajectories", md


def _matched_md(d: dict) -> str:
    """The law told its servo against the paper's law and the default on the same flights (issue 26
    part 3): median TT-MAE and divergences of each exact SMC, per plant ("" without that group)."""
    from tiltctl.app.evaluate import EXACT
    from tiltctl.app.reproduce_beyond import MATCHED as MATCHED_GROUP, NEW, OLD
    if MATCHED_GROUP not in d.get("groups", {}):
        return ""
    cell = {(r["group"], r["plant"]): r for r in d["table"] if r["controller"] == EXACT}
    plants = [p for p in ("nominal", "challenged") if (MATCHED_GROUP, p) in cell]
    laws = [(OLD, "paper's law (slew 0)"), (NEW, "default (ls, 150 deg/s)"), (MATCHED_GROUP, "told its servo")]
    tm = d.get("test_maneuver_laws")
    rows = [[label] + [f"{cell[g, p]['median_tt_mae']:.4f} ({cell[g, p]['diverged']} / {cell[g, p]['n']} diverged)"
                       if (g, p) in cell else "-" for p in plants]
            + ([f"{tm['flights'][f'{g}|{p}']['tt_mae']:.6f}" + (" (diverged)" if tm["flights"][f"{g}|{p}"]["diverged"] else "")
                for p in plants] if tm else []) for g, label in laws]
    head = ["exact SMC's law", *(f"{p}: median over {d['n']}" for p in plants),
            *((f"{p}: test maneuver, {tm['duration_s']:g} s, seed 1" for p in plants) if tm else ())]
    return ("\n\n**The law told its servo** (group `told its servo`, `\"slew_dps\": \"matched\"`): the exact SMC's "
            "TT-MAE on the same flights under each law (the random envelope trajectories' median, and the test "
            "maneuver); told its servo, it flies the paper's law where the servo is ideal and plans for the "
            "150 deg/s servo where the plant has one.\n\n" + table(head, rows))


def _servo_match_md(sm: dict) -> str:
    """Issue 26's servo-match table: the law's assumed servo rate (columns) on each plant servo (rows)."""
    from tiltctl.app.benchmarks.slew_study import servo_match_grid
    laws, plants, cells = servo_match_grid(sm["rows"])
    alloc = sm["rows"][0]["allocation"]
    head = ["plant's servo"] + [("paper's law (0)" if v == 0 else f"{alloc} law told {v:g} deg/s") for v in laws]
    rows = [["ideal (nominal plant)" if plant is None else f"{plant:g} deg/s"]
            + [f"{cells[plant, v]['median_tt_mae']:.4f} ({cells[plant, v]['diverged']} / {sm['n']} diverged)"
               for v in laws] for plant in plants]
    return ("\n\n**Which servo the law assumes** (`python -m tiltctl.app.benchmarks.slew_study --servo-match`; "
            f"the same {sm['n']} envelope trajectories, {sm['duration_s']:g} s, the servo's slew limit the plant's "
            "only challenge; median TT-MAE): a law told the plant's own servo rate or a slower one holds, one told "
            "a faster servo diverges, so the slew-aware law's price on the nominal plant's ideal servo (its first "
            "row) is what planning for a real servo costs; set `slew_dps` to the servo's rate.\n\n"
            + table(head, rows))


def render_robustness(d: dict) -> tuple[str, str]:
    from tiltctl.app.sweep.grid import AXES, format_grid
    first = next(iter(d["controllers"].values()))["grid"]
    axes = "; ".join(f"{name} {', '.join(f'{v:g}' for v in vals)}" for name, vals in first["axes"])
    rows, detail = [], []
    for name, c in d["controllers"].items():
        g = c["grid"]
        safe = [x for x in g["cells"] if x["diverged"] == 0]
        rows.append([name, len(g["cells"]), f"{len(safe)} / {len(g['cells'])}", f"{c['diverged']} / {c['runs']}",
                     f"{g['paper_diverged']} / {g['paper_runs']}",
                     ", ".join(_edge(g, m) for m in sorted({x.get("model_error", 1.0) for x in g["cells"]}))])
        detail.append(f"<details><summary>{name}: every cell</summary>\n\n{format_grid(g)}\n\n</details>\n")
    md = ("`tiltctl sweep --grid` (tiltctl/app/sweep/grid.py): the exact SMC and the envelope-trained PDPs on the "
          f"test trajectory (maneuver 5), {d['duration_s']:g} s, all challenges, every cell flown with seed(s) "
          f"{', '.join(map(str, d['seeds']))} (the seed draws the actuation errors and the wind's direction; the "
          f"cell fixes the rest). Grid: {axes}. *Model error* multiplies the paper's parameter errors (m +5 %, "
          "J +20 %, kf and km -10 %, CG offset 0.06 m; 0 = exact model, 1 = the paper's): the third axis, because "
          "the switching gain has to dominate the model error on top of the disturbance, and a PDP's own error "
          "adds to it. The paper flies one condition (wind 5-10 % of the weight, 150 deg/s, model error 1): the "
          "cells nearest to it are its column below and the dashed cells of the map. TT-MAE per cell is the "
          "median over the flights that did not diverge. The slew-aware laws plan with a 150 deg/s servo, except "
          "the row *told its servo* (`tiltctl sweep --slew matched`), whose law is set to each cell's servo rate, "
          "as a user sets `slew_dps` to the vehicle's servo.\n\n"
          + table(["controller", "cells", "cells with no divergence", "flights diverged", "paper's condition diverged",
                   "no-divergence region (per model error: servo rates with no divergence up to the largest wind)"],
                  rows)
          + f"\n\n![robustness map]({d['figure']})\n\n" + "\n".join(detail))
    return "Robustness envelope: wind x servo rate x model error", md


def _edge(g: dict, m: float) -> str:
    """For model error m: the servo rates at which no wind level of the grid diverged."""
    cells = [c for c in g["cells"] if c.get("model_error", 1.0) == m and c.get("servo_rate_dps") is not None]
    ok = sorted({c["servo_rate_dps"] for c in cells
                 if all(x["diverged"] == 0 for x in cells if x["servo_rate_dps"] == c["servo_rate_dps"])})
    return f"model error {m:g}: " + ("none" if not ok else ", ".join(f"{v:g}" for v in ok) + " deg/s")


def _sample_row(p: dict, budget: int) -> list:
    """A point's samples as its data set and its training hold them (sample_counts in
    reproduce_beyond.py); a results.json from before they were recorded gives flights x duration / log
    interval over all splits instead, marked so."""
    if "data_set" not in p:
        return [f"{p['samples']:,} (flights x duration / log interval, all splits)", "not recorded", "not recorded"]
    ds, used = p["data_set"], sorted(set(p["trained_on"].values()))
    total = f"{ds['flights']} flights: {ds['total']:,}" + (" (the paper's budget)" if ds["total"] == budget else "")
    split = " / ".join(f"{ds['samples'][s]:,}" for s in ("train", "validation", "test"))
    trained = (f"{used[0]:,}" if len(used) == 1 else
               ", ".join(f"{name} {n:,}" for name, n in p["trained_on"].items()))
    return [total, split, trained]


def render_samples(d: dict) -> tuple[str, str]:
    pts = d["points"]
    names = list(pts[0]["models"])
    rows = [[*_sample_row(p, d["budget"]),
             *[f"{p['models'][n]['diverged']} / {p['models'][n]['flights']}" for n in names],
             *[p["models"][n]["median_tt_mae"].get("challenged") for n in names],
             f"{p['smc_diverged']} / {p['smc_flights']}"] for p in pts]
    old = ("\n\n**This results.json predates the per-split counts:** its first column is flights x duration / "
           "log interval over all three splits, not the samples trained on; run `tiltctl reproduce` again for the "
           "data sets' own counts." if any("data_set" not in p for p in pts) else "")
    p0 = pts[0]
    md = ("The envelope data design (`tiltctl collect`: random envelope trajectories of 20 s at 10 Hz, every other "
          "one challenged, whole flights to the splits) with fewer flights, a PDP pair trained on each, flown by "
          f"`tiltctl evaluate` on {p0['n']} random envelope trajectories ({p0['duration_s']:g} s, nominal and "
          "challenged plant; other draws than the training flights'). The largest point is the default design "
          "and its models are the envelope section's; the paper's budget, "
          f"{d['budget']:,} samples in its data set (all splits), is marked in the figure. *data set*: the samples "
          "each point's data set holds, and per split (train / validation / test, counted from its arrays); "
          "*trained on*: the training samples the PDPs' training used (every other one of the training split, "
          "\"half the data points\"; model.json of each PDP)." + old + "\n\n"
          + table(["data set (all splits)", "train / validation / test", "trained on",
                   *[f"{n} diverged" for n in names],
                   *[f"{n} median TT-MAE (challenged)" for n in names], "exact SMC diverged"], rows)
          + f"\n\n![divergence rate vs samples]({d['figure']})\n")
    return "Divergence rate against the data set's size", md


LEVELS = {"sil": "SIL (in-process)", "host": "PIL-host (pty)", "m4f": "PIL-M4F (QEMU mps2-an386)",
          "m7": "PIL-M7 (QEMU mps2-an500)", "f405": "PIL-STM32F405 (QEMU netduinoplus2)"}


def _level(target: str) -> str:
    """The level's label; a board without one here is named from hil/boards.py (no KeyError for a new board)."""
    if target in LEVELS:
        return LEVELS[target]
    from hil.boards import BOARDS
    return f"PIL-{target} ({BOARDS[target].description})"


def render_codegen_hil(d: dict) -> tuple[str, str]:
    rows = []
    for key, r in d["runs"].items():
        arch, target, label = key.split("_")
        if target == "sil":
            cd = r.get("command_difference") or {}
            rel = r.get("sil_vs_mil_tt_mae_rel")
            rows.append([label, f"{arch.upper()} PDP", _level(target), "reference", r["tt_mae"], r.get("mil_tt_mae"),
                         f"{100 * rel:.4f} %" if rel is not None else "-", cd.get("max_rel_w"),
                         cd.get("max_abs_beta_rad"), r["steps_per_s"], None])
        else:
            rows.append([label, f"{arch.upper()} PDP", _level(target),
                         f"{'yes' if r['bit_exact'] else 'NO'} ({r['mismatches']} mismatches)", r["tt_mae"], None,
                         "-", None, None, r["steps_per_s"], r.get("step_instructions_max")])
    b = d["budget"]
    md = (f"`tiltctl export` of both PDPs (nets through ONNX, law through CasADi, float32, fixed size), then "
          f"the test trajectory for {d['duration_s']:g} s: the LSTM PDP at each level and on each board, the MLP "
          "PDP at SIL. SIL is compared with the Python design (MIL: TT-MAE and the per-step command difference at "
          "the inputs the C saw, relative for w); PIL-host and the QEMU boards (in lockstep on their semihosting "
          "link) are compared with SIL bit for bit: w, beta and status of every step.\n\n"
          + table(["plant", "controller", "level", "bit-exact vs SIL", "TT-MAE", "MIL TT-MAE", "SIL vs MIL",
                   "max rel. w diff", "max beta diff rad", "lockstep steps/s", "instructions/step (max)"], rows)
          + f"\n\nBudget (`tiltctl budget --target m4f`, {b['budget_file'].split('/')[-1]}; per-step instructions "
            "of the nominal PIL-M4F flight above):\n\n"
          + table(["check", "value", "limit", "ok"], [[c["name"], c["value"], c["limit"], c["ok"]]
                                                     for c in b["checks"]])
          + "\n\n" + _step_share(d) + "\n\n"
            f"![per-step instructions]({d['budget_figure']})\n"
          + _budget_boards(d.get("budgets") or {})
          + _profile_section(d.get("profile") or {}, d.get("profile_figure"), _cycles_per_period(b))
          + (f"\nThe same parts in the unit a board pays (the cycle estimate of each part; the M7 priced with the "
             f"Cortex-M4 timings, an upper bound):\n\n![cycle estimate by part]({d['cycles_figure']})\n"
             if d.get("cycles_figure") else ""))
    return "Generated C in the loop: SIL, PIL-host, the QEMU boards, budget", md


def _cycles_per_period(b: dict) -> int:
    """Clock cycles in one control period of the budget's board (as hil/budget.py's cycles_per_period),
    from the clock and loop rate the report states beside it."""
    return int(round(b["clock_hz"] / b["loop_hz"]))


def _step_share(d: dict) -> str:
    """The step's share of the control period: first the cycle estimate's (cycles / cycles per period),
    the profile of the budget's controller, then the exact per-step instructions of the budget's
    flight (their share at 1 instruction per cycle: QEMU counts instructions, not cycles)."""
    b = d["budget"]
    period = _cycles_per_period(b)
    where = f"a {b['loop_hz'] / 1e3:g} kHz period at {b['clock_hz'] / 1e6:g} MHz ({period:,} cycles)"
    exact = (f"median {b['step_instructions_median']:.0f} instructions per step over the nominal PIL-M4F flight, "
             f"max {b['step_instructions_max']} ({100 * b['step_instructions_median'] / period:.1f} % and "
             f"{100 * b['step_instructions_max'] / period:.1f} % of the period at 1 instruction per cycle; "
             "QEMU counts instructions, not cycles)")
    name = d.get("budget_profile", "LSTM PDP")
    if b.get("step_cycles_estimate_max") is not None:       # the budget checked the estimate (issue 29)
        from hil.budget import lead_sentence
        return (f"The {name}: **{lead_sentence({**b, 'cycles_per_period': period})}**, the flight's largest step; the budget's limit "
                f"{b['step_cycles_estimate_limit']:,} cycles ({100 * b['step_cycles_estimate_period_share_limit']:.0f} % "
                "of the period; an estimate from the Cortex-M4 timings in hil/cortex_m4_timings.json, without "
                f"flash wait states). Exactly: {exact}.")
    p = (d.get("profile") or {}).get(name)
    if p is None:
        return f"No cycle estimate of this controller in this run's results (no profile); exactly: {exact}."
    cyc = p["step_cycles_estimate"]
    return (f"The {name}'s step: about {cyc:,.0f} cycles, **{100 * cyc / period:.1f} % of {where}** (an estimate "
            "from the Cortex-M4 timings in hil/cortex_m4_timings.json, of the median profiled step below, "
            f"{p['total']:,} instructions). Exactly: {exact}.")


def _profile_section(profiles: dict, figure: str | None, period: int) -> str:
    """Where the step goes (`tiltctl budget --profile`): M4F instructions of each part of the median
    profiled step, and the cycle estimate (an estimate from the Cortex-M4 timings, not a measurement)
    with its share of the control period (``period`` cycles)."""
    if not profiles:
        return ""
    parts: list[str] = []
    for p in profiles.values():
        parts += [k for k in p["parts"] if k not in parts]
    rows = [[part, *[p["parts"].get(part, 0) for p in profiles.values()]] for part in parts]
    rows.append(["total (the median profiled step)", *[p["total"] for p in profiles.values()]])
    rows.append(["cycle estimate (hil/cortex_m4_timings.json)",
                 *[round(p["step_cycles_estimate"]) for p in profiles.values()]])
    rows.append([f"cycle estimate's share of the period ({period:,} cycles)",
                 *[f"{100 * p['step_cycles_estimate'] / period:.1f} %" for p in profiles.values()]])
    n = {p["steps_profiled"] for p in profiles.values()}
    return ("\n\nWhere the step goes (`tiltctl budget --profile`; M4F instructions executed under QEMU, mapped to "
            f"the ELF's symbols, the median of {'/'.join(map(str, sorted(n)))} profiled steps; the parts add up "
            "to the total):\n\n" + table(["part", *profiles], rows)
            + (f"\n\n![per-part profile]({figure})\n" if figure else "\n"))


def _budget_boards(budgets: dict) -> str:
    """One row per board (hil/budgets/<board>.json): the LSTM PDP firmware's figures against its part."""
    if not budgets:
        return ""
    rows = []
    for board, b in budgets.items():
        regions = ", ".join(f"{k} {v}" for k, v in (b.get("regions") or {}).items()) or "-"
        cyc = b.get("step_cycles_estimate_max")
        rows.append([board, b["part"], f"{'yes' if b['bit_exact'] else 'NO'}", b["flash_bytes"], b["ram_bytes"],
                     regions, b["stack_bytes"],
                     "-" if cyc is None else f"{cyc:,.0f} ({100 * b['step_cycles_estimate_max_period_fraction']:.1f} %)",
                     "-" if cyc is None else f"{b['step_cycles_estimate_limit']:,}",
                     f"{b['step_instructions_median']:.0f}", b["step_instructions_max"], b["clock_hz"] / 1e6,
                     "ok" if b["ok"] else "FAILED: " + ", ".join(b["failed"])])
    return ("\nBudget per board (`tiltctl budget --target m4f|m7|f405`, hil/budgets/<board>.json; sizes and "
            "stack of the image a user flashes; per step, the cycle estimate of each board's own nominal flight "
            "(its first steps traced under QEMU -icount and priced from the Cortex-M4 timings, the M7's an upper "
            "bound; the later steps at their exact count times the traced steps' highest cycles per instruction) "
            "and its exact instructions):\n\n"
            + table(["board", "part", "bit-exact vs SIL", "flash B", "RAM B", "RAM regions B", "stack B",
                     "cycles/step max (estimate, of period)", "cycle limit", "instr/step median", "instr/step max",
                     "clock (MHz)", "budget"], rows)
            + "\n")


def render_vehicle(d: dict) -> tuple[str, str]:
    from tiltctl.app.reproduce_vehicle import ORACLE_WITHIN

    def r2(v):
        return "-" if v is None else f"{v:.2f}"
    named = {v: x for v, x in d["vehicles"].items() if x["named"]}
    learnt = [[v, x["data_samples"], f"{x['flight_s']:.0f}", x["identify"]["samples"],
               ", ".join(f"{k} {100 * e:.2g} %" for k, e in x["identify"]["ratio_error"].items()),
               x["residual"]["samples"], f"{x['residual']['base_accel_mae_norm']:.3g} -> {x['residual']['accel_mae_norm']:.3g}"]
              for v, x in named.items()]
    logs = [[v, f"{x['logs']} x {x['log_s']:g} s", x["samples"]] for v, x in d["logs"].items()]
    rows = [[r["vehicle"], r["plant"], r["controller"], fmt(r["m5"]) + (" (diverged)" if r["m5_diverged"] else ""),
             fmt(r["envelope_median"]), r2(r["vs_smc"]), r2(r["vs_oracle"]), f"{r['diverged']} of {r['n']}"]
            for r in d["rows"] if r["vehicle"] in named]
    targets = [[t["vehicle"], t["plant"], t["best"], r2(t["vs_smc"]), r2(t["vs_oracle"]),
                f"<= {1 - t['target_below']:.2f}x SMC, <= {ORACLE_WITHIN}x oracle", "yes" if t["reached"] else "no",
                f"{r2(t['oracle_vs_smc'])}" + ("" if t["oracle_reaches"] else " (misses it too)")] for t in d["targets"]]
    pooled = [[p["plant"], p["controller"], fmt(p["median_tt_mae"]), r2(p["vs_smc"]), r2(p["vs_oracle"]),
               f"{p['diverged']} of {p['flights']}", p["diverged_where_smc_flew"]] for p in d["pooled"]]
    curve = [[v, p["flights"], f"{p['flight_s'] / 60:.2g}", p["samples"], r2(p.get("vs_smc")), p.get("diverged", 0)]
             for v, pts in d["curves"].items() for p in pts]
    missed = [t for t in d["targets"] if not t["reached"]]
    also = sum(not t["oracle_reaches"] for t in missed)
    fam, first = d["family"], next(iter(named.values()))
    body = ("Each vehicle is flown by the nominal-model SMC on random envelope trajectories without challenges "
            "(actuation errors would bias the applied commands against the logged ones): its data "
            "(`tiltctl collect --vehicle V --challenged-every 0`). Learnt from them: **identified**, the model's "
            "parameters fitted to the measured accelerations (`tiltctl identify`), flown as the exact SMC told them; "
            "**residual**, the residual PDP (`tiltctl train pdp --targets residual`, the default on a vehicle's "
            "data): small nets that learn what the nominal model gets wrong, on top of it, exported to C beside the "
            "nominal model. On the two named vehicles also **residual-logs**: the residual PDP trained from "
            "attitude-only log flights (`tiltctl log-flights`, .tlog). The **oracle** is the SMC told the true "
            "parameters. Every controller's law is told the plant's servo, as a user sets `slew_dps` to the "
            "vehicle's: the paper's law (slew 0) on the plant without challenges, whose servo is ideal, and the "
            "slew-aware law at 150 deg/s on the challenged plant (the section above's servo-match table: a law "
            "planning for a slower servo than the plant's pays for it on every model alike). Evaluation: the test "
            "maneuver and "
            f"{d['rows'][0]['n'] - 1} envelope trajectories (seed 0), "
            f"{first['duration_s']:g} s each on the named vehicles, without and with the other challenges (motor "
            "lag, servo slew, actuation errors, wind); ratios are medians over the flights of each flight's "
            "TT-MAE over the nominal SMC's (or the oracle's) on the same flight.\n\n"
            + table(["vehicle", "data samples", "flight s", "identified from", "error of the ratios that act",
                     "residual trained on", "acceleration error, nominal model -> residual (test, normalised)"],
                    learnt)
            + ("\n\nLog flights: " + "; ".join(f"{v}: {n} ({s} samples trained on)" for v, n, s in logs) if logs else "")
            + "\n\n" + table(["vehicle", "plant", "controller", "test maneuver", "envelope median", "/ nominal SMC",
                               "/ oracle", "diverged"], rows)
            + "\n\n**Issue 25's targets** (the best learned model per vehicle and plant, median over its flights):\n\n"
            + table(["vehicle", "plant", "best learned", "/ nominal SMC", "/ oracle", "target", "reached",
                     "the oracle / nominal SMC"], targets)
            + f"\n\nThe target is missed in {len(missed)} of {len(d['targets'])} rows; in {also} of them the oracle, "
              "told the true parameters, does not get that far below the nominal SMC either, so no model of the "
              "vehicle reaches it under this law. (A study of issue 25 found why on the envelope: on its large yaw "
              "sweeps the right model asks for tilt rates past the slew-aware allocation's 150 deg/s, and the clamp "
              "costs yaw; the slew law is issue 26.)"
            + f"\n\n**{fam['n']} random vehicles** (`tiltctl vehicle --family {fam['n']} --spread {fam['spread_pct']:g} "
              f"--seed {fam['seed']}`: every parameter within +-{fam['spread_pct']:g} % of nominal and a CG offset), "
              "each learnt from its own flights as above, flights of "
              f"{next((x['duration_s'] for x in d['vehicles'].values() if not x['named']), 0):g} s, pooled over "
              "vehicles and flights:\n\n"
            + table(["plant", "controller", "median TT-MAE", "/ nominal SMC", "/ oracle", "diverged",
                     "diverged where the SMC flew"], pooled)
            + "\n\n**How much flying it needs**: the residual PDP trained on the first k training flights "
              f"({d.get('curve_flight_s', 20):g} s each; the same validation flights), flights without challenges:\n\n"
            + table(["vehicle", "training flights", "minutes", "samples trained on", "/ nominal SMC", "diverged"], curve)
            + f"\n\n![learning curve]({d['figure']})\n")
    return "Learning the vehicle", body


RENDER = {"mil": render_mil, "data": render_data, "train_pdp": render_train_pdp, "neural_smc": render_neural_smc,
          "direct": render_direct, "flight_logs": render_flight_logs, "learned_plant": render_learned_plant,
          "codegen_hil": render_codegen_hil, "envelope": render_envelope, "robustness": render_robustness,
          "samples": render_samples, "vehicle": render_vehicle}


def _verdicts(results: dict) -> str:
    rows, failed = [], 0
    for stage, d in results.items():
        if stage.startswith("_"):
            continue
        if "error" in d:
            rows.append([stage, "the stage ran", "NO", d["error"].splitlines()[0][:200] if d["error"] else "-"])
            failed += 1
        for c in d.get("checks", []):
            holds = "yes" if c["ok"] else "NO"
            if not c.get("applies", True):
                holds = "not checked (--quick)"
            rows.append([stage, c["name"], holds, c["detail"]])
            failed += not c["ok"]
    head = ("Every check of this run; the exit status of `tiltctl reproduce` is 1 when one does not hold. "
            + ("**All hold.**" if not failed else f"**{failed} FAILED.**"))
    return head + "\n\n" + table(["stage", "check", "holds", "detail"], rows)


def _timing(results: dict) -> str:
    """Where the time went: each part's start and wall time (the parts run on every core)."""
    meta = results.get("_meta", {})
    rows = []
    for stage, d in results.items():
        if stage.startswith("_"):
            continue
        for part, t in (d.get("parts") or {}).items():
            rows.append([stage, part, round(t["start_s"]), round(t["wall_s"]), round(t["start_s"] + t["wall_s"]),
                         round(t.get("cpu_s", 0))])
    if not rows:
        return ""
    rows.sort(key=lambda r: r[2])
    busy = sum(r[3] for r in rows)
    est = meta.get("idle_estimate_s") or {}
    idle = (f" The parts took {meta['cpu_s']:.0f} CPU s (their processes and children); at those CPU seconds "
            f"the same schedule takes {est['1']:.0f} s on one idle core and {est['2']:.0f} s on two "
            "(tiltctl/app/schedule.py makespan: an estimate that a loaded machine does not stretch)."
            if "cpu_s" in meta else "")
    return ("## Where the time goes\n\n"
            f"{len(rows)} parts on {meta.get('workers', '?')} worker process(es): {busy} s of part time in "
            f"{meta.get('wall_s', 0):.0f} s of wall time (a loaded machine stretches both).{idle}\n\n"
            "<details><summary>every part</summary>\n\n"
            + table(["stage", "part", "start s", "wall s", "end s", "CPU s"], rows) + "\n\n</details>\n")


def render(results: dict) -> str:
    meta = results.get("_meta", {})
    md = [f"# tiltctl reproduce{' (quick)' if meta.get('quick') else ''}\n",
          "The paper's experiments re-run on this project's model (MODEL.md). Every figure marked ours was "
          f"measured by this run ({'total' if meta.get('done') else 'so far'} {meta.get('wall_s', 0):.0f} s"
          f"{'' if meta.get('done', True) else ', still running'}); the paper's are quoted from its tables.\n",
          "## Verdicts\n\n" + _verdicts(results) + "\n"]
    md.append(_timing(results))
    for stage, d in results.items():
        if stage.startswith("_"):
            continue
        if "error" in d:
            title, body = f"Stage '{stage}' FAILED", f"```\n{d.get('traceback', d['error'])}\n```\n"
        else:
            fn = RENDER[stage]
            title, body = fn(d, results) if stage == "flight_logs" else fn(d)
        busy = d.get("stage_busy_s", d.get("stage_wall_s", 0))
        md.append(f"## {title}\n\n{body}\n\n*Stage time: {busy:.0f} s in its parts, "
                  f"{d.get('stage_wall_s', 0):.0f} s from its first part's start to its end.*\n")
    return "\n".join(md)
