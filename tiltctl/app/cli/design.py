"""The design-world commands: simulate, collect, train, export."""
from __future__ import annotations

import dataclasses
import json
import os
import sys
from pathlib import Path

from tiltctl.app.cli.common import (CliError, add_command, add_flight_args, add_vehicle_arg, flight_setup,
                                    nonnegative_arg, positive_arg, seed_arg, vehicle_setup)
from tiltctl.common.paths import build_path


def load_gains(path):
    """The checked gains file of --gains (tiltctl.control.gains_file), or None."""
    if path is None:
        return None
    from tiltctl.control import gains_file
    return gains_file.load(path)


def cmd_simulate(args) -> dict:
    from tiltctl.app import controllers, plots
    from tiltctl.vehicle import sim
    from tiltctl.vehicle.vehicles import NOMINAL_VEHICLE
    traj, ch = flight_setup(args)
    gains_file = load_gains(args.gains)
    net, model_dir = controllers.resolve(args.controller, args.net, args.model)
    model_vehicle = vehicle_setup(args.model_params) if args.model_params else None
    if model_vehicle is not None and (args.controller != "smc" or gains_file is not None):
        raise CliError("--model-params applies to --controller smc without --gains (the exact SMC told the "
                       "vehicle's parameters); a gains file carries its own parameters")
    if gains_file is None:
        ctrl = controllers.make(args.controller, net, model_dir,
                                model_params=model_vehicle.params if model_vehicle else None)
    elif args.controller == "direct":
        raise CliError("--gains applies to --controller smc or neural-smc (a direct controller has no SMC gains)")
    else:       # the file's gains, w_max and slew rate, as `tiltctl export --gains` compiles them in
        source = controllers.neural_source(model_dir) if args.controller == "neural-smc" else None
        ctrl = controllers.SMC(source=source, gains=gains_file.gains, params=gains_file.params(),
                               slew_dps=gains_file.slew(), allocation=gains_file.alloc())
    plant = None
    if args.plant == "learned":
        from tiltctl.learning.learned_plant import LearnedPlant
        from tiltctl.learning.modeldir import load_pdp
        plant_model = args.plant_model or model_dir
        if not plant_model:
            raise CliError("--plant learned needs --model DIR (or --plant-model DIR): a trained PDP model directory")
        from tiltctl.learning.residual import base_params
        net_a, net_g, plant_meta = load_pdp(plant_model)
        plant = LearnedPlant(net_a, net_g, ch, [args.seed], base=base_params(plant_meta))
    results, wall = sim.simulate(ctrl, [traj], [args.seed], args.duration, ch, log_every=10,
                                 progress=not args.no_progress, plant=plant)
    r = results[0]
    out = {"controller": args.controller, "net": net, "model": str(model_dir) if model_dir else None,
           "plant": args.plant, "vehicle": (ch.vehicle or NOMINAL_VEHICLE).record(),
           "model_params": model_vehicle.record() if model_vehicle else None,
           "trajectory": r.trajectory, "seed": r.seed,
           "challenges": r.challenges, "duration_s": args.duration,
           "tt_mae": r.tt_mae, "tt_mae_axes": r.tt_mae_axes, "diverged": r.diverged,
           "t_diverge": r.t_diverge, "steps": r.steps, "wall_s": wall,
           "steps_per_s": r.steps / wall if wall > 0 else None,
           "max_abs_beta_deg": r.max_abs_beta_deg, "max_w": r.max_w, "status_counts": r.status_counts,
           "gains_file": gains_file.record() if gains_file else None}
    if args.plot:
        label = args.controller + (f" ({net})" if net else "")
        plots.flight_figure([r.log], [label], args.plot,
                            f"{label} on {r.trajectory}" + (f", challenged ({', '.join(r.challenges)})"
                                                            if r.challenges else ", nominal plant"))
        out["plot"] = str(args.plot)
    if not args.json:
        state = f"DIVERGED at t = {r.t_diverge:.2f} s" if r.diverged else "no divergence"
        told = f" told {model_vehicle.name}'s parameters" if model_vehicle else ""
        print(f"{out['controller']}{told} on {r.trajectory}, {args.duration:g} s, vehicle {ch.vehicle_name}, "
              f"{'challenged: ' + ','.join(r.challenges) if r.challenges else 'no challenge'}, seed {r.seed}")
        print(f"  TT-MAE {r.tt_mae:.5f}  per axis " + " ".join(f"{v:.4g}" for v in r.tt_mae_axes))
        print(f"  {state}; {r.steps} steps in {wall:.1f} s; max |beta| {r.max_abs_beta_deg:.1f} deg, "
              f"max w {r.max_w:.0f} rad/s")
    return out


def cmd_collect(args) -> dict:
    from tiltctl.learning import dataset
    from tiltctl.vehicle.plant import Challenges
    from tiltctl.vehicle.trajectory import Envelope, PAPER_ENVELOPE
    from tiltctl.control.smc import SMC
    vehicle = vehicle_setup(args.vehicle)
    if args.design == "paper":
        if args.flights is not None or args.envelope or args.corners is not None or args.challenged_every is not None:
            raise CliError("--flights, --corners, --challenged-every and --envelope apply to --design envelope, not paper")
        ch = Challenges.parse(args.challenge, args.challenged, vehicle=vehicle)
        ds = dataset.collect(SMC(slew_dps=dataset.PAPER_DESIGN_SLEW if args.slew is None else args.slew),
                             duration=args.duration or 200.0, log_dt=args.log_dt, challenges=ch,
                             seed=1 if args.seed is None else args.seed, progress=not args.no_progress,
                             controller_name=args.controller)
    else:
        if args.challenged or args.challenge:
            raise CliError("--challenged/--challenge apply to --design paper; the envelope design flies every "
                           "other flight on the challenged plant")
        env = Envelope.load(args.envelope) if args.envelope else PAPER_ENVELOPE
        if args.challenged_every is not None and args.challenged_every < 0:
            raise CliError(f"--challenged-every: expected 0 (no challenged flight) or more, found {args.challenged_every}")
        design = dataset.EnvelopeDesign(flights=args.flights or 50, duration=args.duration or 20.0,
                                        log_dt=args.log_dt, draw_seed=1000 if args.seed is None else args.seed,
                                        **({} if args.challenged_every is None else {"challenged_every": args.challenged_every}))
        n_train = len(design.corner_candidates())
        if args.corners is not None and not 0 <= args.corners <= n_train:
            raise CliError(f"--corners: expected 0 to the {n_train} training flights of --flights "
                           f"{design.flights}, found {args.corners}")
        if args.corners is not None:
            design = dataclasses.replace(design, corners=args.corners)
        ds = dataset.collect_envelope(SMC() if args.slew is None else SMC(slew_dps=args.slew), design, env,
                                      progress=not args.no_progress,
                                      controller_name=args.controller, vehicle=vehicle)
    out = dataset.save(ds, args.out)
    if not args.json:
        print(f"wrote {out}/dataset.npz and dataset.json ({args.design} design, vehicle "
              f"{ds.meta['vehicle']['name']}): {len(ds.arrays['t'])} samples "
              f"(train {ds.meta['samples_per_split']['train']}, validation "
              f"{ds.meta['samples_per_split']['validation']}, test {ds.meta['samples_per_split']['test']})")
    return {"out": str(out), "design": args.design, "vehicle": ds.meta["vehicle"], "samples": len(ds.arrays["t"]),
            "samples_per_split": ds.meta["samples_per_split"],
            "samples_per_maneuver": ds.meta["samples_per_maneuver"], "wall_s": ds.meta["collect_wall_s"]}


def log_training_set(logs, data):
    """The data set of ``train pdp --logs FILES``: the last file validates (early stopping), the others
    train; the test split is --data's (the SMC data set's maneuver 5, exact labels) when --data is given,
    else the validation log again (a and G are then unknown: only the accel MAE is meaningful)."""
    from tiltctl.learning import dataset
    from tiltctl.learning.logs import flights
    if len(logs) < 2:
        raise CliError(f"--logs: at least 2 flight logs (the last one validates, the others train), found {len(logs)}")
    paths = [Path(p) for p in logs]
    split = {"train": paths[:-1], "validation": paths[-1:]}
    if data is not None:
        return flights.log_dataset(split, dataset.load(data))
    return flights.log_dataset({**split, "test": paths[-1:]})


def cmd_train(args) -> dict:
    from tiltctl.learning import dataset, training
    if args.what == "pdp" and args.arch not in ("mlp", "lstm"):
        raise CliError(f"--arch: train pdp takes mlp or lstm, found {args.arch!r}")
    if args.stateful and (args.what != "pdp" or args.arch != "lstm"):
        raise CliError("--stateful applies to train pdp --arch lstm only")
    for flag, value in (("--targets", args.targets), ("--logs", args.logs), ("--inputs", args.inputs)):
        if args.what == "direct" and value is not None:
            raise CliError(f"{flag} applies to train pdp only")
    if args.logs and args.targets == "labels":
        raise CliError("--logs trains on measured accelerations (--targets residual or structured: a log has no "
                       "a and G labels), found --targets labels")
    ds = log_training_set(args.logs, args.data) if args.logs else dataset.load(args.data or build_path("data"))
    # flown on another vehicle than the nominal model (or logged): learn what was measured, never the
    # nominal model's labels, which would only copy what the exact SMC already knows
    measured = args.logs or dataset.from_vehicle(ds.meta)
    if measured and args.targets == "labels" and not args.logs:
        print(f"warning: {args.data}: flown on vehicle {ds.meta['vehicle']['name']!r}, but --targets labels fits the "
              "nominal model's a and G, not that vehicle", file=sys.stderr)
    targets = args.targets or ("residual" if measured else "labels")
    default = f"{args.what}-{args.arch}" + ("-logs" if args.logs else "")
    out = Path(args.out) if args.out else build_path("models", default)
    if args.what == "pdp":
        m = training.train_pdp(args.arch, ds, out, seed=args.seed, targets=targets, stateful=args.stateful,
                               progress=not args.no_progress, quick=args.quick, max_epochs=args.max_epochs,
                               **({"inputs": args.inputs} if args.inputs else {}))
        if args.logs:
            m["logs"] = ds.meta["logs"]
            m["log_formats"] = ds.meta["log_formats"]
    else:
        m = training.train_direct(args.arch, ds, out, seed=args.seed, progress=not args.no_progress,
                                  quick=args.quick, max_epochs=args.max_epochs)
    result = {"out": str(out), "what": args.what, "arch": args.arch, **m}
    if not args.json:
        print(f"wrote {out}")
        for net, params in (m["params"].items() if isinstance(m["params"], dict) else [(args.arch, m["params"])]):
            print(f"  {net}: {params} parameters")
        print("  MAE: " + json.dumps(m["mae"], default=str)[:2000])
    return result


def cmd_export(args) -> dict:
    from tiltctl.app.export import export
    if not args.exact and not args.model:
        raise CliError("--model DIR is required (a trained PDP model directory), or --exact for the "
                       "exact-model controller")
    name = "exact" if args.exact else Path(args.model).resolve().name
    out = Path(args.out) if args.out else build_path("gen", name)
    if args.exact and args.outside is not None:
        raise CliError("--outside applies to a PDP model (the exact-model controller has no envelope)")
    if args.model_params and not args.exact:
        raise CliError("--model-params applies to --exact (the exact model's C with those parameters)")
    extra = {"params": vehicle_setup(args.model_params).params} if args.model_params else {}
    man = export(None if args.exact else args.model, out, exact=args.exact, kernel=args.kernel,
                 gains_file=load_gains(args.gains), outside=args.outside or "fly", **extra)
    if not args.exact and not man["envelope"]["checked"]:
        print(f"warning: {args.model}: {man['envelope']['reason']}; exported without an envelope check",
              file=sys.stderr)
    if not args.json:
        print(f"wrote {len(man['written'])} files to {out}")
        for k in ("flash_const_bytes", "ram_bytes"):
            if k in man:
                print(f"  {k}: {man[k]}")
        env = man["envelope"]
        print(f"  envelope: {'checked every step, outside: ' + env['policy'] if env['checked'] else 'none'}")
    return {"out": str(out), "manifest": man, "onnx": [f for f in man["written"] if f.endswith(".onnx")],
            "c_sources": [f for f in man["written"] if f.endswith((".c", ".h"))]}


def evaluate_vehicles(args, file_vehicles=()) -> tuple:
    """The vehicles of evaluate: every --vehicle, the family of --vehicles N --spread P, the controllers
    file's; none given: the nominal one."""
    from tiltctl.vehicle import vehicles as vmod
    out = [vehicle_setup(v) for v in (args.vehicle or [])] + list(file_vehicles)
    if (args.vehicles is None) != (args.spread is None):
        raise CliError("--vehicles N and --spread P go together (N vehicles within +-P % of nominal)")
    if args.vehicles is not None:
        try:
            out += vmod.family(args.vehicles, args.spread, args.vehicle_seed)
        except vmod.VehicleError as exc:
            raise CliError(str(exc)) from None
    names = [v.name for v in out]
    if len(set(names)) != len(names):
        raise CliError(f"--vehicle: each vehicle once, found {names}")
    return tuple(out)


def cmd_evaluate(args) -> dict:
    from tiltctl.app import evaluate
    from tiltctl.vehicle.trajectory import Envelope, PAPER_ENVELOPE
    if args.controllers and (args.model or args.gains or args.model_params):
        raise CliError("--controllers FILE names every group's models and law: drop --model, --model-params and --gains")
    file_vehicles = ()
    if args.controllers:
        groups = evaluate.load_groups(args.controllers)
        file_vehicles = evaluate.load_file_vehicles(args.controllers)
    else:
        models = []
        default = [] if args.model_params else [str(build_path("models", "pdp-mlp")), str(build_path("models", "pdp-lstm"))]
        for spec in args.model or default:
            name, sep, path = spec.partition("=")
            name, path = (name, path) if sep else (Path(spec).resolve().name, spec)
            if not Path(path).is_dir():
                raise CliError(f"--model {path}: no such model directory (train one with `tiltctl train pdp`)")
            models.append((name, Path(path)))
        identified = []
        for spec in args.model_params or []:
            name, sep, path = spec.partition("=")
            name, path = (name, path) if sep else (Path(spec).stem, spec)
            identified.append((name, vehicle_setup(path).params))
        groups = (evaluate.Group(models=tuple(models), gains=load_gains(args.gains), identified=tuple(identified)),)
    plants = ("nominal", "challenged") if args.plant == "both" else (args.plant,)
    cfg = evaluate.Config(groups=groups, n=args.n, duration=args.duration,
                          envelope=Envelope.load(args.envelope) if args.envelope else PAPER_ENVELOPE,
                          draw_seed=args.draw_seed, plants=plants, vehicles=evaluate_vehicles(args, file_vehicles))
    if args.workers is not None and args.workers < 1:
        raise CliError(f"--workers: expected at least 1, found {args.workers}")
    out = evaluate.evaluate(cfg, progress=not args.no_progress, workers=args.workers or os.cpu_count() or 1)
    if args.out:
        from tiltctl.common.fileio import write_atomic
        write_atomic(Path(args.out), json.dumps(out, indent=1, default=str) + "\n")
        out["out"] = str(args.out)
    if not args.json:
        print(f"{args.n} random envelope trajectories, {args.duration:g} s each (draw seed {args.draw_seed})")
        for g in groups:
            law = (f"each plant's own servo ({g.alloc()}; the paper's allocation on an ideal servo)"
                   if g.slew_dps == evaluate.smc.SLEW_MATCHED else "the paper's allocation" if g.slew() == 0 else
                   f"slew-aware allocation at {g.slew():g} deg/s ({g.alloc()})")
            print(f"  {g.name or 'controllers'}: {law}, {'the gains of ' + g.gains.path if g.gains else 'default gains'}"
                  f"{'' if g.judged else '; reported, not judged'}")
        if len(groups) > 1:
            print(evaluate.format_side_by_side(out["table"]) + "\n")
        print(evaluate.format_table(out["table"]))
        if "pooled" in out:
            print(f"\nover all {len(out['vehicles'])} vehicles:")
            print(evaluate.format_table(out["pooled"]))
        print("verdict: " + ("holds" if out["verdict"]["holds"] else "FAILED: " + "; ".join(out["verdict"]["failed"])))
    if not args.rows:
        for block in out["results"].values():
            for b in block.values():
                b.pop("rows")
        out.pop("trajectories")
    return out


def register(sub) -> None:
    p = add_command(sub, "simulate", cmd_simulate, "fly a controller in closed loop against the plant (model in the loop)",
            "Fly one flight at 1 kHz (RK4, 4 substeps) and report the tracking error. TT-MAE is the mean over "
            "time and the six coordinates of |x_bar - x_bar_d| (m and rad).")
    p.add_argument("--controller", choices=("smc", "neural-smc", "direct"), default="smc",
                   help="smc: exact nominal model; neural-smc: a and G from the PDP networks; "
                        "direct: a network mapping (x_bar, x_bar_d) to commands (the paper's negative result)")
    p.add_argument("--net", choices=("mlp", "lstm", "transformer"), help="network type (default lstm)")
    p.add_argument("--model", metavar="DIR", help="trained model directory (default build/models/<kind>-<net>)")
    p.add_argument("--plot", metavar="FILE", help="write the paper-style figure (PNG)")
    p.add_argument("--plant", choices=("true", "learned"), default="true",
                   help="true: the vehicle (truth); learned: integrate x_bar_ddot = a_hat + G_hat v of a trained PDP")
    p.add_argument("--plant-model", metavar="DIR", help="PDP model directory of --plant learned (default: --model)")
    p.add_argument("--gains", metavar="FILE", help="SMC gains (and w_max, slew_dps) from a JSON file instead of the defaults "
                   "(format: README, 'Gains files'); `tiltctl export --gains FILE` compiles the same into the C")
    p.add_argument("--model-params", metavar="FILE|NAME",
                   help="--controller smc only: the exact SMC's own model has these parameters instead of the "
                        "nominal ones (a vehicle file or name as --vehicle takes): the 'oracle', told the "
                        "vehicle's true parameters")
    add_flight_args(p, duration=100.0)
    p = add_command(sub, "collect", cmd_collect, "fly the exact-model SMC and log the PDP data set",
            "--design envelope (default): --flights random trajectories from the paper's envelope (or "
            "--envelope FILE), --duration s each (default 50 x 20 s at 10 Hz = 10,000 samples, the paper's "
            "budget), every other flight on the challenged plant, split by flight 80/10/10 %. --design paper: "
            "the paper's maneuvers 1-5 for --duration s each (default 200), maneuvers 1-3 training, 4 "
            "validation, 5 test. Logged every --log-dt s: state, reference, commands, virtual inputs, true "
            "accelerations and the exact a and G (format: tiltctl/learning/dataset.py).")
    p.add_argument("--out", default=str(build_path("data")), metavar="DIR", help="output directory (default build/data)")
    p.add_argument("--design", choices=("envelope", "paper"), default="envelope",
                   help="envelope: random envelope trajectories (default); paper: the paper's five maneuvers")
    p.add_argument("--controller", choices=("smc",), default="smc",
                   help="the controller that flies the maneuvers (smc: the exact-model SMC)")
    p.add_argument("--flights", type=int, metavar="N", help="envelope design: number of flights (default 50)")
    p.add_argument("--challenged-every", type=int, metavar="K",
                   help="envelope design: every K-th flight flies the challenged plant (default 2; 0: none, the "
                        "flights `tiltctl identify` learns a vehicle from, since actuation errors bias what was "
                        "applied against what was logged)")
    p.add_argument("--corners", type=int, metavar="K",
                   help="envelope design: the first K training flights fly the envelope's corner, every amplitude "
                        "and frequency at the top of its range (default 2: one nominal, one challenged), so the "
                        "training box reaches the envelope's edges")
    p.add_argument("--envelope", metavar="FILE", help="envelope design: a JSON envelope (trajectory.Envelope fields; "
                   "default the paper's ranges)")
    p.add_argument("--duration", type=positive_arg, default=None, metavar="S",
                   help="seconds per flight (default 20 envelope, 200 paper)")
    p.add_argument("--log-dt", type=positive_arg, default=0.1, metavar="S", help="log interval (default 0.1 s)")
    p.add_argument("--slew", type=nonnegative_arg, default=None, metavar="DEG_S",
                   help="the collecting SMC's allocation: its servo slew limit in deg/s, 0 the paper's law "
                        "(default: 0 with --design paper, the paper's experiment; the slew-aware 150 with the "
                        "envelope design; README, 'Data, models and generated code')")
    p.add_argument("--challenged", action="store_true", help="paper design: fly the challenged plant")
    p.add_argument("--challenge", metavar="LIST", help="paper design: a comma-separated subset of the challenges")
    p.add_argument("--seed", type=seed_arg, default=None,
                   help="paper design: challenge seed (default 1); envelope design: the draw's seed (default "
                        "1000; the evaluation draws with 0)")
    add_vehicle_arg(p)
    p = add_command(sub, "evaluate", cmd_evaluate, "fly the controllers on random trajectories of the envelope",
            "Draw --n random trajectories from the paper's envelope (tiltctl/vehicle/trajectory.py Envelope: "
            "X, Y, Z amplitudes 2-5 m, roll and pitch 15-30 deg, yaw 90-360 deg, frequencies 0.1-0.5 rad/s, "
            "phase 0; or --envelope FILE) and fly the exact SMC and every --model on each, at MIL, on the nominal "
            "and the challenged plant (flight i: challenge seed i + 1): diverged count, median TT-MAE and its "
            "median ratio to the exact SMC's on the same flights.",
            verdict="0 when no learned controller diverges on a flight the exact SMC flies through, else 1")
    p.add_argument("--model", action="append", metavar="[NAME=]DIR",
                   help="a PDP model directory (repeatable; default build/models/pdp-mlp and pdp-lstm)")
    p.add_argument("--gains", metavar="FILE", help="fly every controller with these SMC gains (and w_max, slew_dps; "
                   "README, 'Gains files') instead of the defaults")
    p.add_argument("--controllers", metavar="FILE",
                   help="groups of controllers, each under its own law, side by side (e.g. the old defaults "
                        "beside the new; README, 'Comparing defaults'); instead of --model and --gains")
    p.add_argument("--model-params", action="append", metavar="[NAME=]FILE",
                   help="also the exact SMC told these parameters (a vehicle file, e.g. `tiltctl identify`'s; "
                        "repeatable)")
    p.add_argument("--vehicle", action="append", metavar="FILE|NAME",
                   help="fly this vehicle (repeatable): a vehicle file or a name (nominal, paper, paper-x<S>); on "
                        "a vehicle other than nominal each group's oracle (its exact SMC told the vehicle's "
                        "parameters) flies too, and every controller gets its ratio to it (default: nominal)")
    p.add_argument("--vehicles", type=int, metavar="N", help="also N vehicles drawn within --spread P %% of nominal "
                   "(every physical parameter, and a CG offset up to P %% of the arm)")
    p.add_argument("--spread", type=float, metavar="P", help="the family's spread, %% (with --vehicles)")
    p.add_argument("--vehicle-seed", type=seed_arg, default=0, metavar="S", help="the family's seed (default 0)")
    p.add_argument("--n", type=int, default=100, metavar="N", help="number of trajectories (default 100)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="processes flying the batches of flights (default: one per CPU; the figures do not depend on it)")
    p.add_argument("--duration", type=positive_arg, default=30.0, metavar="S", help="seconds per flight (default 30)")
    p.add_argument("--plant", choices=("both", "nominal", "challenged"), default="both", help="default both")
    p.add_argument("--envelope", metavar="FILE", help="a JSON envelope (default the paper's ranges)")
    p.add_argument("--draw-seed", type=seed_arg, default=0, help="the draw's seed (default 0)")
    p.add_argument("--out", metavar="FILE", help="write the whole result (with per-flight rows) as JSON")
    p.add_argument("--rows", action="store_true", help="keep the per-flight rows in the --json output")
    p = add_command(sub, "train", cmd_train, "train the plant dynamics predictors or a direct controller",
            "train pdp: the a-net and the G-net of the paper's section V (mlp or lstm); train direct: a "
            "network from (x_bar, x_bar_d) to commands (section IV; mlp, lstm or transformer). Writes a "
            "model directory (weights with their scaling, model.json with metadata and metrics).")
    p.add_argument("what", choices=("pdp", "direct"), help="what to train")
    p.add_argument("--arch", choices=("mlp", "lstm", "transformer"), required=True, help="network architecture")
    p.add_argument("--data", metavar="DIR", help="data set directory (default build/data); with --logs: the data "
                   "set whose test split evaluates the log-trained PDP (default: the validation log)")
    p.add_argument("--logs", nargs="+", metavar="FILE",
                   help="train pdp from flight logs instead of a data set: PX4 ULog (.ulg), ArduPilot DataFlash "
                        "(.bin) or MAVLink .tlog, told apart by their first bytes (topics and frames: README, "
                        "'Flight logs'); the last file validates, the others train; implies --targets residual")
    p.add_argument("--out", metavar="DIR", help="model directory (default build/models/<what>-<arch>, "
                   "<what>-<arch>-logs with --logs)")
    p.add_argument("--targets", choices=("labels", "structured", "residual"), default=None,
                   help="labels: the nominal model's a and G (the default for data flown on the nominal "
                        "vehicle); residual: the nets learn what the nominal model gets wrong about the measured "
                        "x_bar_ddot (a = a_nom + da, G = G_nom + dG; smaller nets, the nominal model compiled in "
                        "beside them; the default with --logs and for data collected with --vehicle on another "
                        "vehicle); structured: a and G whole from the measured x_bar_ddot = a + G v (unidentifiable "
                        "from one controller's flights: README, 'Your vehicle')")
    p.add_argument("--inputs", choices=("wrap", "paper"), default=None,
                   help="train pdp: the nets' inputs. wrap (default): the G-net takes psi as sin psi, cos psi, so it "
                        "is periodic in yaw as G is; paper: the state itself, as the paper (psi raw, the G-net "
                        "off the data wherever the yaw left the training range)")
    p.add_argument("--stateful", action="store_true", help="LSTM PDP carrying (h, c) across steps")
    p.add_argument("--seed", type=seed_arg, default=0, help="training seed (default 0)")
    p.add_argument("--max-epochs", type=int, metavar="N", help="epoch limit (default: the training defaults)")
    p.add_argument("--quick", action="store_true", help="a few epochs (for tests)")
    p = add_command(sub, "export", cmd_export, "generate the controller C (nets through ONNX, SMC law through CasADi)",
            "Export a trained PDP model as one fixed-size, allocation-free float32 C controller: the nets "
            "through ONNX (files kept beside the C), the SMC law through CasADi's code generator, the glue "
            "behind tilt_ctl_step (firmware_c/tilt_ctl_api.h) and manifest.json (sizes, MACs, error bounds, "
            "hashes). Files are written read-only; regenerating gives identical bytes.")
    p.add_argument("--model", metavar="DIR", help="trained PDP model directory")
    p.add_argument("--exact", action="store_true", help="the exact-model controller instead (no networks)")
    p.add_argument("--model-params", metavar="FILE|NAME", help="--exact: the model's parameters from a vehicle file "
                   "(e.g. `tiltctl identify`'s) or name instead of the nominal ones")
    p.add_argument("--kernel", choices=("fast", "reference"), default="fast",
                   help="the nets' C: fmaf chains, VLDM blocks and table activations (fast, default), or "
                        "the op-by-op kernel of before (reference)")
    p.add_argument("--out", metavar="DIR", help="output directory (default build/gen/<model name>)")
    p.add_argument("--outside", choices=("fly", "safe"), default=None,
                   help="beyond the nets' training envelope (model.json's per-input range, checked every step): "
                        "fly on and flag the step, status TILT_OUTSIDE_ENVELOPE (fly, default), or give "
                        "tilt_ctl_safe_output, status TILT_OUTSIDE_ENVELOPE_SAFE (safe)")
    p.add_argument("--gains", metavar="FILE", help="compile these SMC gains (and w_max, slew_dps) in instead of the defaults "
                   "(format: README, 'Gains files'); recorded in manifest.json and covered by the banners' spec hash")
