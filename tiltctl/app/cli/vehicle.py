"""The vehicle commands: ``tiltctl log-flights`` (rehearse the flight-log route on a vehicle),
``tiltctl identify`` (the vehicle's parameters learnt from a data set's flights) and ``tiltctl vehicle``
(write a named or drawn vehicle as a file, to edit or to pass to --vehicle)."""
from __future__ import annotations

from pathlib import Path

from tiltctl.app.cli.common import CliError, add_command, add_vehicle_arg, positive_arg, seed_arg, vehicle_setup
from tiltctl.common.paths import build_path


def cmd_log_flights(args) -> dict:
    from tiltctl.learning.logs import flights
    from tiltctl.learning.logs.formats import FORMATS
    from tiltctl.vehicle.plant import Challenges
    from tiltctl.vehicle.vehicles import NOMINAL_VEHICLE
    formats = [f.strip() for f in args.format.split(",") if f.strip()]
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        raise CliError(f"--format: expected a comma-separated list of {', '.join(FORMATS)}, found {args.format!r}")
    if args.flights < 1:
        raise CliError(f"--flights: expected a number of flights >= 1, found {args.flights}")
    vehicle = vehicle_setup(args.vehicle) or NOMINAL_VEHICLE
    ch = Challenges(vehicle=None if vehicle.name == "nominal" else vehicle)
    out = Path(args.out) if args.out else build_path("logs", vehicle.name)
    results = flights.fly(args.flights, args.duration, args.rate, ch, seed0=args.seed, progress=not args.no_progress)
    written = flights.write_all(results, out, formats)
    if not args.json:
        print(f"{args.flights} attitude-only flights of {args.duration:g} s on vehicle {vehicle.name}, logged at "
              f"{args.rate:g} Hz: {out}/ ({', '.join(formats)})")
        print(f"train on them: tiltctl train pdp --arch lstm --logs {out}/*.{formats[0]}")
    return {"out": str(out), "vehicle": vehicle.record(), "flights": args.flights, "duration_s": args.duration,
            "rate_hz": args.rate, "files": {f: [str(p) for p in ps] for f, ps in written.items()}}


def cmd_vehicle(args) -> dict:
    from tiltctl.vehicle import vehicles
    if (args.family is None) != (args.spread is None):
        raise CliError("--family N and --spread P go together")
    chosen = (vehicles.family(args.family, args.spread, args.seed) if args.family is not None
              else [vehicle_setup(args.vehicle or "nominal")])
    if args.out is None:
        raise CliError("--out FILE (one vehicle) or --out DIR (a family) is required")
    out = Path(args.out)
    paths = ([vehicles.write(chosen[0], out)] if args.family is None
             else [vehicles.write(v, out / f"{v.name}.json") for v in chosen])
    if not args.json:
        for v, p in zip(chosen, paths):
            print(f"{p}: {v.name} ({v.source})")
    return {"files": [str(p) for p in paths], "vehicles": [v.record() for v in chosen]}


def cmd_identify(args) -> dict:
    from tiltctl.learning import dataset, identify
    from tiltctl.vehicle import vehicles
    from tiltctl.vehicle.params import NOMINAL
    ds = dataset.load(args.data)
    try:
        fit = identify.identify(ds)
    except identify.IdentifyError as exc:
        raise CliError(f"--data {args.data}: {exc}") from None
    name = Path(args.out).stem
    path = vehicles.write(vehicles.Vehicle(name, fit.params, f"identified from {args.data}"), args.out)
    truth = vehicle_setup(args.truth) if args.truth else None
    rows = {f: {"nominal": getattr(NOMINAL, f), "fitted": getattr(fit.params, f),
                **({"truth": getattr(truth.params, f)} if truth else {})} for f in identify.FREE}
    if not args.json:
        print(f"wrote {path}: {fit.samples} samples, {fit.iterations} Gauss-Newton iterations")
        print(f"{'field':6s} {'nominal':>12s} {'fitted':>12s}" + (f" {'truth':>12s}" if truth else ""))
        for f, r in rows.items():
            print(f"{f:6s} {r['nominal']:12.5g} {r['fitted']:12.5g}" + (f" {r['truth']:12.5g}" if truth else ""))
        print("rms residual per axis, nominal -> fitted: " + ", ".join(
            f"{a:.3g} -> {b:.3g}" for a, b in zip(fit.rms_residual_nominal, fit.rms_residual)))
        print(f"fly it: tiltctl simulate --controller smc --model-params {path} --vehicle ...; "
              f"export it: tiltctl export --exact --model-params {path}")
    return {"out": str(path), "samples": fit.samples, "iterations": fit.iterations, "fields": rows,
            "rms_residual": fit.rms_residual, "rms_residual_nominal": fit.rms_residual_nominal,
            "vehicle": ds.meta.get("vehicle", "unknown")}


def register(sub) -> None:
    p = add_command(sub, "log-flights", cmd_log_flights, "fly the attitude-only controller on a vehicle and write flight logs",
                    "The flight-log route rehearsed: --flights flights of the attitude-only controller "
                    "(tiltctl/control/attitude.py) on random excitation references, on --vehicle, written as PX4 "
                    "ULog (.ulg), ArduPilot DataFlash (.bin) and/or MAVLink telemetry (.tlog); `tiltctl train pdp "
                    "--logs FILES` learns that vehicle from them.")
    add_vehicle_arg(p)
    p.add_argument("--flights", type=int, default=6, metavar="N", help="number of flights (default 6)")
    p.add_argument("--duration", type=positive_arg, default=120.0, metavar="S", help="seconds per flight (default 120)")
    p.add_argument("--rate", type=positive_arg, default=100.0, metavar="HZ", help="log rate (default 100 Hz)")
    p.add_argument("--format", default="tlog", metavar="LIST", help="ulg, bin, tlog, comma-separated (default tlog)")
    p.add_argument("--seed", type=seed_arg, default=1, help="first flight's seed (default 1)")
    p.add_argument("--out", metavar="DIR", help="output folder (default build/logs/<vehicle>)")
    p = add_command(sub, "identify", cmd_identify, "learn the vehicle's parameters from its flights",
                    "Fit the model's physical parameters (kf, km, e, Ixx, Iyy, Izz; m, l and g stay nominal: only "
                    "their ratios act) to the accelerations a data set's flights measured (tiltctl/learning/"
                    "identify.py), from its flights without actuation errors, and write them as a vehicle file: "
                    "`simulate --model-params FILE` flies the SMC on them, `export --exact --model-params FILE` "
                    "compiles them into the exact controller's C.")
    p.add_argument("--data", default=str(build_path("data")), metavar="DIR", help="the data set (default build/data)")
    p.add_argument("--out", required=True, metavar="FILE", help="the vehicle file to write")
    p.add_argument("--truth", metavar="FILE|NAME", help="a vehicle to print beside the fit (e.g. the one the data flew)")
    p = add_command(sub, "vehicle", cmd_vehicle, "write a vehicle file (a named vehicle, or a seeded family)",
                    "Write the parameters of --vehicle NAME (nominal, paper, paper-x<S>; or a file, checked) to "
                    "--out FILE, or a family of --family N vehicles within --spread P % of nominal (and a CG "
                    "offset) to --out DIR, one file each: the files --vehicle takes.")
    add_vehicle_arg(p)
    p.add_argument("--family", type=int, metavar="N", help="N vehicles drawn within --spread P %% of nominal")
    p.add_argument("--spread", type=float, metavar="P", help="the family's spread, %%")
    p.add_argument("--seed", type=seed_arg, default=0, help="the family's seed (default 0)")
    p.add_argument("--out", metavar="FILE|DIR", help="where to write")
