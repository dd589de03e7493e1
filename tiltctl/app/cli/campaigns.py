"""The campaign commands: bench (speed figures), sweep (robustness campaigns), soak (a long faulty
host flight), reproduce (the main job)."""
from __future__ import annotations

import json
from pathlib import Path

from tiltctl.app.cli.common import add_command, add_flight_args, add_vehicle_arg, seed_arg, vehicle_setup
from tiltctl.common.paths import build_path


def _parse_seeds(args) -> list[int]:
    if args.seeds < 1:
        raise ValueError(f"--seeds: expected at least 1 run, found {args.seeds}")
    if args.seed_start < 0:
        raise ValueError(f"--seed-start: expected a seed >= 0, found {args.seed_start}")
    return list(range(args.seed_start, args.seed_start + args.seeds))


def _parse_challenges(text: str | None) -> tuple:
    from tiltctl.vehicle.plant import CHALLENGES
    if text is None or text.strip() == "all":
        return tuple(CHALLENGES)
    if text.strip() == "none":
        return ()
    names = [s.strip() for s in text.split(",") if s.strip()]
    for n in names:
        if n not in CHALLENGES:
            raise ValueError(f"--challenge: unknown challenge {n!r}; expected a comma-separated list of "
                             f"{', '.join(CHALLENGES)} (or all, none)")
    return tuple(c for c in CHALLENGES if c in names)


def _parse_slew(text: str | None):
    from tiltctl.control.smc import SLEW_MATCHED
    if text is None or text == SLEW_MATCHED:
        return text
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"--slew: expected the law's servo rate in deg/s or matched, found {text!r}") from None


def config_from_args(args):
    """The sweep's typed settings (tiltctl.app.sweep.Config) from the command's flags."""
    from tiltctl.app import sweep
    from tiltctl.app.sweep import grid as sweep_grid
    wind = sweep.parse_range(args.wind, "wind")
    servo = sweep.parse_range(args.servo_rate, "servo_rate")
    grid = sweep_grid.parse_grid(getattr(args, "grid", None))
    ch = set(_parse_challenges(args.challenge)) | sweep_grid.challenges_of(grid)
    if wind is not None:
        ch.add("wind")
    if servo is not None:
        ch.add("servo-rate")
    from tiltctl.vehicle.plant import CHALLENGES
    cfg = sweep.Config(level=args.level, controller=args.controller, net=args.net, model=args.model,
                 maneuver=args.maneuver, duration=args.duration, challenges=tuple(c for c in CHALLENGES if c in ch),
                 wind=wind, servo_rate=servo, actuation_mode=args.actuation_mode, grid=grid,
                 vehicle=None if getattr(args, "vehicle", None) is None else vehicle_setup(args.vehicle).record(),
                 slew=_parse_slew(getattr(args, "slew", None)))
    sweep.validate(cfg)
    return cfg


def cmd_sweep(args) -> dict:
    from tiltctl.app import sweep
    progress = not getattr(args, "no_progress", False)
    quiet = getattr(args, "json", False)
    if args.scaling:
        res = sweep.scaling(level=args.level if args.level in sweep.LEVELS else "mil", progress=progress)
        if not quiet:
            print(json.dumps(res, indent=1))
        return res
    if args.batch is not None and args.batch < 1:
        raise ValueError(f"--batch: expected at least 1, found {args.batch}")
    cfg = config_from_args(args)
    seeds = _parse_seeds(args)
    label = (cfg.controller if cfg.controller == "smc" else
             f"{cfg.controller}-{cfg.net or (Path(cfg.model).name if cfg.model else 'lstm')}")
    out = Path(args.out) if args.out else build_path("sweep", f"{label}-{cfg.level}{'-grid' if cfg.grid else ''}.parquet")
    if out.suffix != ".parquet":
        raise ValueError(f"--out: expected a .parquet file name, found {str(out)!r}")
    res = sweep.run(cfg, seeds, out, plot_path=Path(args.plot) if args.plot else None, workers=args.workers,
              scheduler=args.scheduler, batch=args.batch, fresh=args.fresh, progress=progress)
    if not quiet:
        print(sweep.format_table(res, cfg))
        if cfg.grid:
            from tiltctl.app.sweep.grid import format_grid
            g = res["grid"]
            print(format_grid(g))
            print(f"no divergence in {len(g['safe_cells'])} of {len(g['cells'])} cells; the paper's condition "
                  f"(cells {g['paper_cells']}): {g['paper_diverged']} of {g['paper_runs']} diverged")
        print(f"results: {res['results_file']}  plot: {res['plot']}  ({res['runs_new']} new runs, "
              f"{res['runs_resumed']} resumed, {res['wall_s']:.1f} s)")
    return res


def cmd_bench(args) -> dict:
    from tiltctl.app import bench
    progress = not getattr(args, "no_progress", False)
    quiet = getattr(args, "json", False)
    if args.update_baseline or args.check_baseline:
        det = bench.deterministic_figures(progress=progress)
        if args.update_baseline:
            path = bench.write_baseline(det)
            res = {"baseline": str(path), "figures": det, "updated": True}
        else:
            if not bench.BASELINE.is_file():
                raise ValueError(f"--check-baseline: {bench.BASELINE} does not exist; run --update-baseline first")
            problems = bench.compare_baseline(det, bench.load_baseline())
            res = {"baseline": str(bench.BASELINE), "figures": det, "baseline_ok": not problems,
                   "baseline_differences": problems, "exit_status": 1 if problems else 0}
        if not quiet:
            print(json.dumps(res, indent=1))
        return res
    rep = None if args.reproduce is None else args.reproduce == "yes"
    res = bench.run(quick=args.quick, progress=progress, reproduce=rep, scaling=not args.no_scaling,
                    kernel=args.kernel)
    if not quiet:
        print(bench.format_report(res))
    return res


def cmd_soak(args) -> dict:
    from hil.faults import MAX_RATE
    from tiltctl.app import soak
    from tiltctl.app.cli.loop import _artefact, _flight
    if not 0.0 < args.fault_rate <= MAX_RATE:
        raise ValueError(f"--fault-rate: expected a fraction in (0, {MAX_RATE:g}], found {args.fault_rate}")
    if args.sample_every < 1:
        raise ValueError(f"--sample-every: expected at least 1 step, found {args.sample_every}")
    import os
    from tiltctl.app.cli.common import TEST_FIRMWARE_GEN_ENV
    test_fw = os.environ.get(TEST_FIRMWARE_GEN_ENV)
    spec = soak.SoakSpec(controller=_artefact(args), flight=_flight(args), fault_rate=args.fault_rate,
                         fault_seed=args.fault_seed, sample_every=args.sample_every,
                         firmware_gen=Path(test_fw) if test_fw else None)
    res = soak.run_soak(spec, progress=not args.no_progress)
    if not args.json:
        soak.print_soak(res)
    return res


def cmd_reproduce(args) -> dict:
    from tiltctl.app import reproduce
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers: expected at least 1, found {args.workers}")
    return reproduce.run(Path(args.out), quick=args.quick, progress=not args.no_progress, workers=args.workers)


def register(sub) -> None:
    p = add_command(sub, "bench", cmd_bench, "every speed figure, each as a ratio against a baseline run alongside",
            "MIL vs a plain-Python loop, SIL vs MIL, host and QEMU lockstep vs SIL, generated-C inference vs "
            "onnxruntime and torch, M4F instructions per step vs the MAC floor, reproduce --quick wall time; "
            "deterministic figures (instruction counts, byte sizes) against tiltctl/app/bench_baseline.json.",
            verdict="verdict (--check-baseline only): every deterministic figure equal to the baseline's. "
                    "A plain bench run measures and has no verdict.")
    p.add_argument("--quick", action="store_true",
                   help="short flights, fewer calls, no reproduce run (a couple of minutes)")
    p.add_argument("--reproduce", choices=("yes", "no"),
                   help="time `reproduce --quick` (default: yes, and no with --quick)")
    p.add_argument("--no-scaling", action="store_true", help="skip the sweep scaling figures")
    p.add_argument("--kernel", choices=("fast", "reference"), default="fast",
                   help="the nets' C of the bench's controllers (the fast-vs-reference section builds both)")
    p.add_argument("--update-baseline", action="store_true",
                   help="only recompute the deterministic figures and rewrite tiltctl/app/bench_baseline.json")
    p.add_argument("--check-baseline", action="store_true",
                   help="only recompute the deterministic figures and compare them with the baseline")
    p = add_command(sub, "sweep", cmd_sweep, "a robustness campaign over seeds and challenge ranges",
            "Fly the challenged plant over N seeds (optionally drawing wind and servo rate from ranges) at MIL or "
            "SIL, on a local process pool or a Dask cluster (--scheduler tcp://...); results in a parquet file "
            "that an interrupted sweep resumes from, a table and a plot.\n\n"
            "With --grid, a robustness envelope instead: every cell of a grid over wind, servo rate and model "
            "error is flown with the same --seeds, and the table and the map give each cell's divergence rate "
            "and TT-MAE (median of the flights that did not diverge), the cells where nothing diverged and the "
            "paper's single challenged condition (wind 0.05-0.10 of the weight, 150 deg/s, model error 1). "
            "Example: tiltctl sweep --controller neural-smc --model build/models/pdp-lstm --seeds 4 "
            "--grid wind=0:0.2:5,servo-rate=50,100,150,300,600,model-error=0,1,2",
            verdict="no verdict: a diverged flight is data (counted in the table, the JSON and the plot), "
                    "not a failure; the exit status is 0 unless the input is bad (2) or a run could not be "
                    "flown (3: a SIL library that cannot be built).")
    p.add_argument("--controller", default="smc", metavar="NAME",
                   help="smc (exact model), neural-smc (PDP nets) or direct (MIL only); default smc")
    p.add_argument("--net", metavar="ARCH", help="network of neural-smc/direct: mlp or lstm (default lstm)")
    p.add_argument("--model", metavar="DIR", help="trained model directory (default build/models/<kind>-<net>)")
    p.add_argument("--level", default="mil", metavar="LEVEL",
                   help="mil: the Python design, batched; sil: the exported C in-process (default mil)")
    p.add_argument("--seeds", type=int, default=100, metavar="N", help="number of runs (default 100)")
    p.add_argument("--seed-start", type=int, default=1, metavar="S", help="first seed (default 1)")
    p.add_argument("--maneuver", type=int, default=5, metavar="N", help="the paper's maneuver 1..5 (default 5)")
    p.add_argument("--duration", type=float, default=10.0, metavar="S", help="flight time per run (default 10 s)")
    p.add_argument("--challenge", metavar="LIST",
                   help="challenges on: all (default), none, or a comma-separated subset of motor-lag,"
                        "servo-rate,actuation-error,params,wind")
    p.add_argument("--actuation-mode", choices=("bias", "noise"), default="bias",
                   help="actuation errors drawn once per run (bias, default) or every step (noise)")
    p.add_argument("--wind", metavar="LO:HI",
                   help="wind magnitude per run, uniform in [LO, HI] as a fraction of the weight m g, drawn from "
                        "the seed (e.g. 0:0.2; turns the wind challenge on; default: the plant's 0.05-0.10)")
    p.add_argument("--servo-rate", metavar="LO:HI",
                   help="servo slew limit per run in deg/s, uniform in [LO, HI], drawn from the seed (e.g. 50:600; "
                        "turns the servo-rate challenge on; default 150)")
    p.add_argument("--grid", action="append", metavar="AXIS=VALUES",
                   help="a grid sweep: AXIS=LO:HI:N (N values, ends included) or AXIS=V1,V2,...; axes wind "
                        "(fraction of the weight), servo-rate (deg/s), model-error (multiple of the paper's "
                        "parameter errors: 0 exact, 1 the paper's); several axes comma-separated or as repeated "
                        "--grid; each cell flies every seed of --seeds (cells x seeds flights: pass a few seeds); "
                        "an axis turns its challenge on")
    p.add_argument("--slew", metavar="DEG_S|matched",
                   help="the servo rate the SMC's slew-aware law plans with (deg/s; 0 the paper's law; default 150), "
                        "or matched: each flight's law told that flight's own servo rate (its grid cell's or its "
                        "--servo-rate draw): what a law set to the vehicle's servo holds (MIL only)")
    add_vehicle_arg(p)
    p.add_argument("--batch", type=int, metavar="N", help="runs per task (default 10 at mil, 50 for a grid, 2 at sil)")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the number of cores)")
    p.add_argument("--scheduler", metavar="ADDR", help="a Dask scheduler (tcp://HOST:PORT) instead of the local pool")
    p.add_argument("--out", metavar="FILE", help="results parquet (default build/sweep/<controller>-<level>[-grid].parquet); "
                   "an existing file is resumed")
    p.add_argument("--plot", metavar="FILE", help="summary figure (default: the results file with .png)")
    p.add_argument("--fresh", action="store_true", help="ignore (overwrite) an existing results file")
    p.add_argument("--scaling", action="store_true",
                   help="measure throughput with 1 and 2 workers and per-run cost vs duration instead")
    p = add_command(sub, "soak", cmd_soak, "a long host flight with link faults both ways, checked at every step",
            "Fly the host firmware for --duration seconds (default 1,000 s: a million 1 ms steps) in lockstep "
            "with --fault-rate of the frames damaged in each direction, compare every step's command bit for bit "
            "with the in-process SIL controller at the same state, reconcile every fault, and sample the resident "
            "memory of the harness and the firmware (nothing is kept per step). About 20-30 minutes on an idle "
            "machine for the default million steps.",
            verdict="verdict: every command bit-exact, the fault accounting exact, and the memory of both "
                    "processes flat after the first 10 % of the flight (firmware +64 KiB, harness +8 MiB at most).")
    p.add_argument("--model", metavar="DIR", help="trained PDP model directory (default build/models/pdp-lstm)")
    p.add_argument("--exact", action="store_true", help="fly the exact-model controller C (no networks)")
    p.add_argument("--gen", metavar="DIR", help="an already exported controller directory")
    p.add_argument("--fault-rate", type=float, default=0.01, metavar="P",
                   help="fraction of the lockstep frames damaged in each direction (default 0.01)")
    p.add_argument("--fault-seed", type=seed_arg, default=1, help="seed of the fault injection (default 1)")
    p.add_argument("--sample-every", type=int, default=10_000, metavar="N",
                   help="sample the memory every N steps (default 10000)")
    add_flight_args(p, 1000.0)
    p = add_command(sub, "reproduce", cmd_reproduce, "the main job: the whole pipeline on its defaults, one report",
            "Run every stage on its defaults and write a Markdown report with figures and the paper's "
            "tables beside the measured ones.",
            verdict="verdict: every stage ran and every check it makes held (host and M4F bit-exact with SIL, "
                    "SIL within its bounds of MIL, the budget, no divergence where the report requires none); "
                    "the report lists each check, and the failed ones, in its section 'Verdicts'.")
    p.add_argument("--out", default=str(build_path("reproduce")), metavar="DIR", help="report directory (default build/reproduce)")
    p.add_argument("--quick", action="store_true", help="short flights and few epochs (for tests)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes the stages' parts run on (default: the number of cores; 1: one after "
                        "the other in this process)")
