"""``tiltctl hil``: one flight of the controller C at a chosen level, compared with the level below.

* sil: the C in-process against the Python plant; compared with the Python design (MIL): the per-step
  command difference at the very inputs the C saw, and the TT-MAE of the two closed loops.
* host / m4f / a real board: the firmware behind the MAVLink link; every command of every step compared
  bit for bit with an in-process SIL run of the same scenario.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from . import controllers, sim
from .plant import Challenges
from .trajectory import Sinusoid

DT = 1e-3


def gen_dir_for(args) -> tuple[Path, str]:
    """The exported controller to fly (exported now unless --gen names one)."""
    from codegen.cli import export
    if args.gen:
        gen = Path(args.gen)
        if not (gen / "tilt_ctl.c").is_file():
            raise FileNotFoundError(f"--gen {gen}: no tilt_ctl.c there; run `tiltctl export` first")
        return gen, "exported"
    if args.exact:
        gen = Path("build/gen/exact")
        export(None, gen, exact=True)
        return gen, "exact"
    model = Path(args.model or controllers.default_model_dir("neural-smc", "lstm"))
    if not model.is_dir():
        raise FileNotFoundError(f"--model {model}: no such model directory; train one with "
                                "`tiltctl train pdp --arch lstm` (or pass --exact)")
    gen = Path("build/gen") / model.resolve().name
    export(model, gen)
    return gen, str(model)


def python_controller(args, source: str):
    """The Python design the SIL run is compared with (None: an exported directory of unknown origin,
    unless ``args.mil_model`` names the model it was exported from)."""
    if getattr(args, "mil_model", None):
        source = str(args.mil_model)
    if source == "exact" or args.exact:
        return controllers.make("smc")
    if source == "exported":
        return None
    from .controllers import SMC, neural_source
    return SMC(source=neural_source(source))


def command_difference(ctrl, traj: Sinusoid, res) -> dict:
    """The Python law evaluated at every input the C saw: max relative w error, max beta error."""
    n = res.steps
    x = np.concatenate([res.x_in, res.x_dot_in], axis=1).astype(np.float64)
    ref = traj.evaluate(np.arange(n) * DT)
    ctrl.reset(1)
    u = np.zeros((n, 8))
    status = np.zeros(n, dtype=np.int32)
    chunk = 1 if getattr(ctrl.source, "__class__", None).__name__ == "StatefulPDP" else 2000
    for i in range(0, n, chunk):
        if chunk > 1:
            ctrl.reset(min(chunk, n - i))
        u[i:i + chunk], status[i:i + chunk], _ = ctrl.command(x[i:i + chunk], ref[i:i + chunk])
    w_rel = np.abs(res.w.astype(np.float64) - u[:, :4]) / np.maximum(np.abs(u[:, :4]), 1.0)
    beta = np.abs(res.beta.astype(np.float64) - u[:, 4:])
    return {"max_rel_w": float(w_rel.max()), "max_abs_beta_rad": float(beta.max()),
            "status_mismatches": int(np.sum(status != res.status.astype(np.int32)))}


def run(args, traj: Sinusoid, challenges: Challenges) -> dict:
    from hil.plant_link import PlantLink, traj_dict
    from hil.targets import run_target
    gen, source = gen_dir_for(args)
    n = int(round(args.duration / DT))
    plants = []

    def make_plant():
        p = PlantLink(traj, challenges, args.seed, DT)
        plants.append(p)
        return p

    x0, xd0 = np.zeros(6, np.float32), np.zeros(6, np.float32)
    target = "serial" if args.port else args.target
    tlog = Path(args.tlog) if args.tlog else Path("build/hil") / f"{target}.tlog"
    if target != "sil":
        tlog.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    out = run_target(target, gen, traj_dict(traj), DT, n, make_plant, x0, xd0, port=args.port, baud=args.baud,
                     tlog_path=None if target == "sil" else tlog,
                     fault_rate=getattr(args, "fault_rate", 0.0), fault_seed=getattr(args, "fault_seed", 0))
    wall = time.perf_counter() - t0
    res = out.pop("result")
    sil_ref = out.pop("reference")
    if getattr(args, "keep_result", False):
        out["_lockstep"] = res
    metrics = plants[-1].metrics()
    result = {k: v for k, v in out.items()}
    result.update(metrics)
    result.update({"gen_dir": str(gen), "controller": source, "trajectory": traj.name, "seed": args.seed,
                   "challenges": challenges.names, "duration_s": args.duration, "total_wall_s": wall,
                   "tlog": None if target == "sil" else str(tlog)})
    if target == "sil":
        ctrl = python_controller(args, source)
        if ctrl is not None:
            mil, _ = sim.simulate(ctrl, [traj], [args.seed], args.duration, challenges, log_every=10 ** 9)
            result["mil_tt_mae"] = mil[0].tt_mae
            result["sil_vs_mil_tt_mae_rel"] = abs(metrics["tt_mae"] - mil[0].tt_mae) / mil[0].tt_mae
            result["command_difference"] = command_difference(ctrl, traj, sil_ref)
    if not args.json:
        print(f"{target}: {result['steps']} steps, {result['steps_per_s']:.0f} steps/s, TT-MAE {result['tt_mae']:.5f}"
              + ("" if target == "sil" else f", bit-exact vs SIL: {result['bit_exact']} "
                                            f"({result['mismatches']} mismatches)"))
        if "mil_tt_mae" in result:
            cd = result["command_difference"]
            print(f"  MIL TT-MAE {result['mil_tt_mae']:.5f} (SIL differs by {100 * result['sil_vs_mil_tt_mae_rel']:.3f} %); "
                  f"per-step command difference: w {cd['max_rel_w']:.2e} relative, beta {cd['max_abs_beta_rad']:.2e} rad")
        if result.get("faults_injected"):
            print(f"  faults injected: {result['faults_injected']}; recoveries: {result.get('recoveries')}; "
                  f"accounting {'matches' if result.get('faults_match') else 'DOES NOT MATCH'}")
        if result.get("step_instructions_max"):
            print(f"  instructions per step: max {result['step_instructions_max']}, "
                  f"median {result['step_instructions_median']:.0f}")
    return result


def budget_of_run(gen: Path, source: str, res, bit_exact: bool, budget_file: Path, plot=None,
                  traj_name: str = "") -> dict:
    """The budget report of one finished M4F lockstep run ``res`` (its per-step instruction counts)."""
    from hil.budget import check_budget
    from hil.build import build_firmware
    elf = build_firmware("m4f", gen)
    rep = check_budget(elf, budget_file, step_costs=res.cost)
    result = {"target": "m4f", "controller": source, "gen_dir": str(gen), "elf": str(elf),
              "budget_file": str(budget_file), "steps": res.steps, "bit_exact": bit_exact,
              **{k: rep[k] for k in ("ok", "flash_bytes", "ram_bytes", "stack_bytes", "step_instructions_max",
                                     "step_instructions_p99", "step_instructions_median", "cycles_per_period",
                                     "step_period_fraction_at_1_cpi", "checks", "failed")},
              "exit_status": 0 if rep["ok"] else 1}
    if plot:
        from .plots import cost_figure
        cost_figure(np.arange(res.steps) * DT, res.cost, plot, rep["checks"], f"per-step instructions, {traj_name}")
        result["plot"] = str(plot)
    return result


def run_budget(args, traj: Sinusoid, challenges: Challenges) -> dict:
    """``tiltctl budget``: sizes and stack from the M4F ELF, per-step instructions from a whole QEMU
    flight (-icount, exact), all against hil/budget_m4f.json; exit status 1 when a limit is crossed."""
    from hil.budget import DEFAULT_BUDGET
    from hil.plant_link import PlantLink, traj_dict
    from hil.targets import run_target
    budget_file = Path(args.budget) if args.budget else DEFAULT_BUDGET
    gen, source = gen_dir_for(args)
    n = int(round(args.duration / DT))
    out = run_target("m4f", gen, traj_dict(traj), DT, n, lambda: PlantLink(traj, challenges, args.seed, DT),
                     np.zeros(6, np.float32), np.zeros(6, np.float32))
    rep = budget_of_run(gen, source, out["result"], out["bit_exact"], budget_file, args.plot, traj.name)
    if not args.json:
        print(f"budget ({budget_file.name}) for {source}: {'ok' if rep['ok'] else 'FAILED: ' + ', '.join(rep['failed'])}")
        for c in rep["checks"]:
            print(f"  {c['name']:24s} {c['value']!s:>10} <= {c['limit']!s:>10}  {'ok' if c['ok'] else 'OVER'}")
        print(f"  per step: median {rep['step_instructions_median']:.0f}, p99 {rep['step_instructions_p99']:.0f} "
              f"instructions ({100 * rep['step_period_fraction_at_1_cpi']:.1f} % of a 1 kHz period at 1 instruction/cycle)")
    return rep
