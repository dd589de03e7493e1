"""The worker's side of a sweep: one task flies a batch of seeds (MIL batched, SIL one after the other)
and returns one row per run. ``run_batch`` is the one function both executors call."""
from __future__ import annotations

import dataclasses
import math
import os
import socket
import time

import numpy as np

from tiltctl.app.sweep.config import DT, draw_values, materialise

def sweep_plant(challenges, seeds, wind_frac=None, servo_rate_dps=None, model_error=None):
    """The true plant for a batch of seeds with per-flight wind magnitude, servo rate and model error.

    wind_frac[i] / servo_rate_dps[i] / model_error[i] (None: the plant's own value) override the draw
    of flight i: the wind keeps its seeded direction and gets the magnitude wind_frac * m g; the servo
    rate goes into flight i's row of the plant's step configuration; the model error s scales the
    paper's parameter errors (flight i's parameters nominal + s (challenged - nominal); needs the
    params challenge on, whose plant is the s = 1 one)."""
    from tiltctl.vehicle.plant import Plant
    plant = Plant(challenges, seeds)
    if wind_frac is not None:
        weight = plant.nominal.m * plant.nominal.g
        draws = []
        for d, f in zip(plant.draws, wind_frac):
            if f is not None:
                n = float(np.linalg.norm(d.wind))
                direction = d.wind / n if n > 0 else np.array([1.0, 0.0, 0.0])
                d = dataclasses.replace(d, wind=direction * (f * weight))
            draws.append(d)
        plant.draws = draws
    if servo_rate_dps is not None and any(v is not None for v in servo_rate_dps):
        for i, v in enumerate(servo_rate_dps):
            if v is not None:
                plant.cfg[i, 3] = math.radians(v)
    if model_error is not None and any(v is not None for v in model_error):
        if not challenges.params:
            raise ValueError("model_error: needs the params challenge on")
        nominal, full = plant.nominal.vector(), plant.params.vector()
        params = plant._step.args[2]            # (B, NP): one parameter row per flight
        for i, s in enumerate(model_error):
            if s is not None:
                params[i] = nominal + float(s) * (full - nominal)
    return plant


def mixed_plant(challenged, seeds):
    """One batch in which flight i flies the challenged plant (all five challenges, seed i) when
    challenged[i] and the nominal plant otherwise, so baseline and challenged flights share one
    batched simulation. A nominal row has every challenge switched off through its own inputs (motor
    lag and servo limit flags 0, nominal parameters, no wind, zero actuation errors): the same numbers
    as a nominal-plant batch, bit for bit (tests/test_reproduce_schedule.py). One exception: the
    log's xbar_ddot (sim.simulate evaluates it with plant.params, one set for the batch) is the
    challenged parameters' for every row; nothing that flies a mixed batch reads it."""
    from tiltctl.vehicle.plant import Challenges, Plant
    plant = Plant(Challenges.parse(None, all_on=True), seeds)
    params = plant._step.args[2]
    for i, on in enumerate(challenged):
        if not on:
            d = plant.draws[i]
            plant.draws[i] = dataclasses.replace(d, eps_motor=np.zeros(4), eps_servo=np.zeros(4), wind=np.zeros(3))
            plant.cfg[i, 2] = 0.0
            plant.cfg[i, 4] = 0.0
            params[i] = plant.nominal.vector()
    return plant


_CACHE: dict = {}


def _controller(spec: dict, slew: float | None = None):
    """The MIL controller of the spec (cached per process); ``slew``: the servo rate its law plans with
    (deg/s; None: the spec's, else the default)."""
    from tiltctl.app import controllers
    from tiltctl.control.smc import SLEW_MATCHED
    if slew is None and spec.get("slew") not in (None, SLEW_MATCHED):
        slew = spec["slew"]
    allocation = spec.get("allocation")
    if allocation == "paper":           # the paper's law: no slew plan (config.validate: no --slew with it)
        allocation, slew = None, 0.0
    key = ("py", spec["controller"], spec.get("net"), spec.get("model_sha256"), allocation, slew)
    if key not in _CACHE:
        model_dir = materialise("models", spec["model_files"]) if spec.get("model_files") else None
        if spec["controller"] != "smc":
            try:
                import torch
                torch.set_num_threads(1)
            except Exception:   # noqa: BLE001 - torch missing means no neural controller anyway
                pass
        if allocation is not None or slew is not None:     # the SMC under another law
            source = None if spec["controller"] == "smc" else controllers.neural_source(
                controllers.resolve(spec["controller"], spec.get("net"), model_dir)[1])
            _CACHE[key] = controllers.SMC(source=source, allocation=allocation,
                                          **({} if slew is None else {"slew_dps": float(slew)}))
        else:
            _CACHE[key] = controllers.make(spec["controller"], spec.get("net"), model_dir)
    return _CACHE[key]


def _sil_controller(spec: dict):
    from hil.sil import SilController
    key = ("sil", spec["gen_sha256"])
    if key not in _CACHE:
        _CACHE[key] = SilController(materialise("gen", spec["gen_files"]))
    return _CACHE[key]


def _challenges(spec: dict):
    from tiltctl.vehicle.plant import Challenges
    from tiltctl.vehicle.vehicles import Vehicle, from_dict
    rec = spec.get("vehicle")
    vehicle = None if rec is None else Vehicle(rec["name"], from_dict(rec["params"], "sweep spec"), rec["source"])
    return Challenges.parse(",".join(spec["challenges"]) or None, actuation_mode=spec.get("actuation_mode", "bias"),
                            vehicle=vehicle)


def _row(spec: dict, seed: int, values: dict, m: dict, wall: float, task_wall: float, n: int,
         task_cpu: float) -> dict:
    ch = spec["challenges"]
    return {"seed": int(seed), "cell": values.get("cell"), "level": spec["level"], "controller": spec["label"],
            "maneuver": spec["maneuver"], "duration_s": float(spec["duration"]), "challenges": ",".join(ch),
            "wind_frac": values["wind_frac"], "servo_rate_dps": values["servo_rate_dps"],
            "model_error": values["model_error"],
            "tt_mae": float(m["tt_mae"]), "tt_mae_axes": [float(v) for v in m["tt_mae_axes"]],
            "diverged": bool(m["diverged"]), "t_diverge": None if m["t_diverge"] is None else float(m["t_diverge"]),
            "steps": int(m["steps"]), "wall_s": float(wall), "task_wall_s": float(task_wall), "task_cpu_s": float(task_cpu),
            "task_runs": int(n),
            "worker": f"{socket.gethostname()}:{os.getpid()}"}


def _values(spec: dict, runs) -> list[dict]:
    """Per run (cell, seed): the challenge values it flies (a grid cell's, or drawn from the seed)."""
    from tiltctl.vehicle.plant import Draw
    from tiltctl.app.sweep.grid import cells
    grid_cells = cells(spec["grid"]) if spec.get("grid") else None
    ch = spec["challenges"]
    out = []
    for cell, s in runs:
        if grid_cells is not None and cell is not None:
            v = {"wind_frac": None, "servo_rate_dps": None, **grid_cells[cell]}
        else:
            v = draw_values(s, spec.get("wind"), spec.get("servo_rate"))
        v["cell"] = cell
        if "wind" not in ch:
            v["wind_frac"] = 0.0
        elif v["wind_frac"] is None:
            d = Draw.from_seed(s)
            from tiltctl.vehicle.params import NOMINAL
            v["wind_frac"] = float(np.linalg.norm(d.wind) / (NOMINAL.m * NOMINAL.g))
        if "servo-rate" in ch and v["servo_rate_dps"] is None:
            v["servo_rate_dps"] = 150.0
        if "servo-rate" not in ch:
            v["servo_rate_dps"] = None
        v["model_error"] = (v.get("model_error", 1.0) if "params" in ch else 0.0)
        out.append(v)
    return out


def runs_of(spec: dict) -> list[tuple]:
    """The task's runs as (cell, seed): spec["runs"] for a grid, spec["seeds"] (cell None) otherwise."""
    if spec.get("runs") is not None:
        return [(None if c is None else int(c), int(s)) for c, s in spec["runs"]]
    return [(None, int(s)) for s in spec["seeds"]]


def _law_groups(spec: dict, ch, servo, n: int) -> list[tuple]:
    """The batch's flights by the servo rate their law plans with: [(slew or None, [indices])]. One
    group (the spec's law) unless spec["slew"] is "matched": then each flight's law is told its own
    servo (its row of ``servo``, else the plant's servo challenge rate, else the ideal servo: 0)."""
    from tiltctl.control.smc import SLEW_MATCHED
    if spec.get("slew") != SLEW_MATCHED:
        return [(None, list(range(n)))]
    own = ch.servo_dps
    rates = [own if servo is None or servo[i] is None else float(servo[i]) for i in range(n)]
    return [(r, [i for i in range(n) if rates[i] == r]) for r in dict.fromkeys(rates)]


def run_batch(spec: dict) -> list[dict]:
    """One task: the runs of spec["seeds"] (or a grid's spec["runs"]) -> one row per run. The function
    both executors call."""
    from tiltctl.vehicle import sim, trajectory
    t0, c0 = time.perf_counter(), time.process_time()
    runs = runs_of(spec)
    seeds = [s for _, s in runs]
    traj = trajectory.maneuver(spec["maneuver"])
    ch = _challenges(spec)
    vals = _values(spec, runs)
    grid = spec.get("grid") or []
    axes = {name for name, _ in grid}
    wind = [v["wind_frac"] for v in vals] if spec.get("wind") or "wind" in axes else None
    servo = [v["servo_rate_dps"] for v in vals] if spec.get("servo_rate") or "servo-rate" in axes else None
    merr = [v["model_error"] for v in vals] if "model-error" in axes else None
    rows = []
    if spec["level"] == "mil":
        res, wall = [None] * len(seeds), 0.0
        for laws_slew, idx in _law_groups(spec, ch, servo, len(seeds)):
            pick = lambda v: None if v is None else [v[i] for i in idx]      # noqa: E731
            plant = sweep_plant(ch, pick(seeds), pick(wind), pick(servo), pick(merr))
            got, w = sim.simulate(_controller(spec, laws_slew), [traj] * len(idx), pick(seeds), spec["duration"], ch,
                                  plant=plant, log_every=10 ** 9)
            wall += w
            for i, r in zip(idx, got):
                res[i] = r
        task_wall, task_cpu = time.perf_counter() - t0, time.process_time() - c0
        for s, v, r in zip(seeds, vals, res):
            rows.append(_row(spec, s, v, {"tt_mae": r.tt_mae, "tt_mae_axes": r.tt_mae_axes, "diverged": r.diverged,
                                          "t_diverge": r.t_diverge, "steps": r.steps},
                             wall / len(seeds), task_wall, len(seeds), task_cpu))
        return rows
    from hil.plant_link import PlantLink, traj_dict
    from hil.sil import run_sil
    ctl = _sil_controller(spec)
    n = int(round(spec["duration"] / DT))
    walls, metrics = [], []
    for i, s in enumerate(seeds):
        t1 = time.perf_counter()
        link = PlantLink(traj, ch, s, DT)
        link.plant = sweep_plant(ch, [s], None if wind is None else [wind[i]], None if servo is None else [servo[i]],
                                 None if merr is None else [merr[i]])
        link.plant.reset()
        link.states = [link.plant.x[0].copy()]
        with np.errstate(all="ignore"):   # a diverged flight is flown on (and frozen in the metrics)
            run_sil(ctl, traj_dict(traj), DT, n, link, np.zeros(6, np.float32), np.zeros(6, np.float32))
        m = link.metrics()
        m["steps"] = int(round(m["t_diverge"] / DT)) if m["diverged"] else n
        metrics.append(m)
        walls.append(time.perf_counter() - t1)
    task_wall, task_cpu = time.perf_counter() - t0, time.process_time() - c0
    return [_row(spec, s, v, m, w, task_wall, len(seeds), task_cpu) for s, v, m, w in zip(seeds, vals, metrics, walls)]


def run_one(spec: dict) -> dict:
    """One run (spec["seed"] or the single entry of spec["seeds"]) -> its row."""
    spec = dict(spec)
    spec["seeds"] = [spec.pop("seed")] if "seed" in spec else list(spec["seeds"])[:1]
    return run_batch(spec)[0]
