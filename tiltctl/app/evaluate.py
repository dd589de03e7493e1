"""``tiltctl evaluate``: how the controllers generalise beyond the paper's five trajectories.

N random trajectories are drawn from an envelope (tiltctl.vehicle.trajectory.Envelope: the paper's
ranges by default, draw seed 0 so they are not the envelope data design's flights, which draw with
1000), and every controller flies all of them at MIL, on the nominal plant and on the challenged one
(flight i with challenge seed seed0 + i), in batches (tiltctl.vehicle.sim.simulate).  Per controller
and plant: the diverged count, the median and 95th percentile TT-MAE, and the median over the
trajectories neither diverged on of the ratio of its TT-MAE to the exact SMC's on the same flight,
and the fraction of its control steps (flown before any divergence) whose state was outside the PDP's
training envelope (status outside-envelope: tiltctl.learning.envelope, the same box the exported C
checks; None for the exact SMC, which has none, and for a model directory that records none).

Controllers fly in groups (``Group``): a group is a law (the SMC's gains and its allocation:
``slew_dps`` 0 is the paper's, None the default slew-aware one) with the exact SMC and PDP models
under it, so "the old defaults" (paper data, raw psi inputs, the paper's law) and "the new" fly the
same trajectories side by side; a PDP's ratio is to its own group's exact SMC. ``slew_dps`` "matched"
tells each plant's flights the plant's own servo (smc.SLEW_MATCHED: the paper's law on the ideal servo
of the plant without challenges, the challenged servo's rate on the challenged plant). A plain run is one
unnamed group with the default law. ``load_groups`` reads them from a controllers file.

Verdict (exit status 1): a learned controller of a judged group diverged on a flight its group's
exact SMC flew through (a group marked ``judged: false``, e.g. the old defaults shown for
comparison, is reported, not judged).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from tiltctl.common.progress import bar as progress_bar
from tiltctl.control import smc
from tiltctl.control.gains_file import GainsFile
from tiltctl.vehicle import sim
from tiltctl.vehicle.params import NOMINAL
from tiltctl.vehicle.plant import Challenges
from tiltctl.vehicle.trajectory import PAPER_ENVELOPE, Envelope

EXACT = "smc"
ORACLE = "oracle"          # the exact SMC told the vehicle's true parameters (only on another vehicle than nominal)
PLANTS = ("nominal", "challenged")


class ControllersFileError(ValueError):
    """A controllers file that cannot be flown (its message names the field)."""


@dataclasses.dataclass(frozen=True)
class Group:
    """The exact SMC and ``models`` ((name, PDP model directory) each) under one law: ``gains`` (a
    checked gains file; None: the default gains) and ``slew_dps`` (None: the gains file's, else the
    default; 0: the paper's allocation; smc.SLEW_MATCHED: each plant's own servo rate). ``judged``:
    part of the verdict."""
    name: str = ""
    models: tuple[tuple[str, Path], ...] = ()
    slew_dps: float | str | None = None
    gains: GainsFile | None = None
    judged: bool = True
    identified: tuple = ()        # (name, VehicleParams): the exact SMC told these parameters (tiltctl identify)
    allocation: str | None = None  # the slew-aware allocation (None: the gains file's, else smc.ALLOCATION)

    def slew(self, challenges: Challenges | None = None) -> float:
        """The servo rate the law plans with on the plant of ``challenges`` (a matched law: that plant's
        servo, the ideal one when not given)."""
        if self.slew_dps == smc.SLEW_MATCHED:
            return challenges.servo_dps if challenges is not None else 0.0
        if self.slew_dps is not None:
            return float(self.slew_dps)
        return self.gains.slew() if self.gains is not None else smc.SLEW_DPS

    def alloc(self) -> str:
        if self.allocation is not None:
            return self.allocation
        return self.gains.alloc() if self.gains is not None else smc.ALLOCATION

    def key(self, controller: str) -> str:
        """The controller's key in the results: its name, prefixed by the group's when it has one."""
        return f"{self.name}: {controller}" if self.name else controller

    def law(self) -> dict:
        slew = self.slew_dps if self.slew_dps == smc.SLEW_MATCHED else self.slew()
        law = {"slew_dps": slew, "gains": self.gains.record() if self.gains else None, "judged": self.judged}
        if self.allocation is not None or (self.gains is not None and self.gains.allocation is not None):
            law["allocation"] = self.alloc()      # named when chosen (the default's records are as before)
        return law


@dataclasses.dataclass(frozen=True)
class Config:
    models: tuple[tuple[str, Path], ...] = ()     # one unnamed group, default law (or give groups)
    n: int = 100
    duration: float = 30.0
    envelope: Envelope = PAPER_ENVELOPE
    draw_seed: int = 0
    seed0: int = 1
    plants: tuple[str, ...] = PLANTS
    batch: int = 50                               # flights per simulate call
    groups: tuple[Group, ...] = ()
    vehicles: tuple = ()                          # tiltctl.vehicle.vehicles.Vehicle each; () = the nominal one

    def __post_init__(self):
        if not (isinstance(self.n, int) and self.n >= 1):
            raise ValueError(f"n: expected a number of trajectories >= 1, found {self.n!r}")
        if not (self.duration > 0 and np.isfinite(self.duration)):
            raise ValueError(f"duration: expected positive seconds, found {self.duration!r}")
        bad = [p for p in self.plants if p not in PLANTS]
        if bad or not self.plants:
            raise ValueError(f"plants: expected some of {', '.join(PLANTS)}, found {list(self.plants)}")
        if self.groups and self.models:
            raise ValueError("models and groups: give one (models is the one unnamed group)")
        groups = self.all_groups()
        if len({g.name for g in groups}) != len(groups) or (len(groups) > 1 and not all(g.name for g in groups)):
            raise ValueError(f"groups: every group needs a name of its own, found {[g.name for g in groups]}")
        for g in groups:
            names = [EXACT, ORACLE] + [name for name, _ in g.models] + [name for name, _ in g.identified]
            if len(set(names)) != len(names):
                raise ValueError(f"models: names must differ from each other and from {EXACT!r} and {ORACLE!r}, "
                                 f"found {names}")

        names = [v.name for v in self.all_vehicles()]
        if len(set(names)) != len(names):
            raise ValueError(f"vehicles: every vehicle needs a name of its own, found {names}")

    def all_groups(self) -> tuple[Group, ...]:
        return self.groups or (Group(models=self.models),)

    def all_vehicles(self) -> tuple:
        from tiltctl.vehicle.vehicles import NOMINAL_VEHICLE
        return self.vehicles or (NOMINAL_VEHICLE,)


def make_controller(model_dir: Path | None, group: Group = Group(), model_params=None,
                    challenges: Challenges | None = None):
    """The exact SMC (None) or the neural SMC of a PDP model directory, under the group's law on the
    plant of ``challenges``; ``model_params``: the exact SMC's own model (the oracle's: the vehicle's
    true parameters)."""
    from tiltctl.app import controllers
    if model_dir is not None and not Path(model_dir).is_dir():
        raise FileNotFoundError(f"--model {model_dir}: no such model directory (train one with `tiltctl train pdp`)")
    source = None if model_dir is None else controllers.neural_source(model_dir)
    gf = group.gains
    params = model_params if model_params is not None else (gf.params() if gf else NOMINAL)
    if model_params is not None and gf is not None:        # the gains file's w_max, the vehicle's physics
        params = model_params.replace(w_max=gf.params().w_max)
    return controllers.SMC(source=source, gains=gf.gains if gf else None, params=params,
                           slew_dps=group.slew(challenges), allocation=group.alloc())


def load_groups(path) -> tuple[Group, ...]:
    """The groups of a controllers file (README, "Comparing defaults"): {"groups": [{"name": ...,
    "models": {NAME: DIR}, "slew_dps": deg/s or "matched", "gains": FILE, "judged": true|false}, ...]}; relative
    paths are taken from the file's folder. Every problem is named by its field."""
    from tiltctl.common.fileio import read_json
    from tiltctl.control import gains_file
    path = Path(path)
    doc = read_json(path, "controllers file", ControllersFileError)
    where = str(path)
    if (not isinstance(doc, dict) or "groups" not in doc or not set(doc) <= {"groups", "vehicles"}
            or not isinstance(doc["groups"], list) or not doc["groups"]):
        raise ControllersFileError(f"{where}: expected {{\"groups\": [a group, ...], \"vehicles\": [optional]}} "
                                   "(README, 'Comparing defaults')")
    out = []
    for i, g in enumerate(doc["groups"]):
        at = f"{where}: groups[{i}]"
        if not isinstance(g, dict):
            raise ControllersFileError(f"{at}: expected an object with fields name, models, slew_dps, allocation, "
                                       "gains, judged")
        unknown = sorted(set(g) - {"name", "models", "slew_dps", "allocation", "gains", "judged"})
        if unknown:
            raise ControllersFileError(f"{at}: unknown field(s) {unknown} (fields: name, models, slew_dps, allocation, "
                                       "gains, judged)")
        name = g.get("name")
        if not isinstance(name, str) or not name.strip():
            raise ControllersFileError(f"{at}: field 'name': expected a non-empty string, found {name!r}")
        models = g.get("models", {})
        if not isinstance(models, dict) or not all(isinstance(k, str) and k and isinstance(v, str) for k, v in models.items()):
            raise ControllersFileError(f"{at}: field 'models': expected {{NAME: model directory}}, found {models!r}"[:300])
        dirs = []
        for k, v in models.items():
            d = Path(v) if Path(v).is_absolute() else path.parent / v
            if not d.is_dir():
                raise ControllersFileError(f"{at}: field 'models': {k!r}: {d}: no such model directory "
                                           "(train one with `tiltctl train pdp`)")
            dirs.append((k, d))
        slew = g.get("slew_dps")
        if slew is not None and slew != smc.SLEW_MATCHED and gains_file.slew_problem(slew):
            raise ControllersFileError(f"{at}: {gains_file.slew_problem(slew)} or \"{smc.SLEW_MATCHED}\" "
                                       "(each plant's own servo)")
        alloc = g.get("allocation")
        if alloc is not None and gains_file.allocation_problem(alloc):
            raise ControllersFileError(f"{at}: {gains_file.allocation_problem(alloc)}")
        gains = g.get("gains")
        if gains is not None and not isinstance(gains, str):
            raise ControllersFileError(f"{at}: field 'gains': expected a gains file's path, found {gains!r}")
        try:
            gf = None if gains is None else gains_file.load(Path(gains) if Path(gains).is_absolute() else path.parent / gains)
        except gains_file.GainsFileError as e:
            raise ControllersFileError(f"{at}: field 'gains': {e}") from None
        judged = g.get("judged", True)
        if not isinstance(judged, bool):
            raise ControllersFileError(f"{at}: field 'judged': expected true or false, found {judged!r}")
        slew = slew if slew in (None, smc.SLEW_MATCHED) else float(slew)
        out.append(Group(name.strip(), tuple(dirs), slew, gf, judged, allocation=alloc))
    try:
        Config(groups=tuple(out))
    except ValueError as e:
        raise ControllersFileError(f"{where}: {e}") from None
    return tuple(out)


def load_file_vehicles(path) -> tuple:
    """The controllers file's "vehicles": a list of vehicle files (relative to the file's folder) or
    names (nominal, paper, paper-x<S>); none: ()."""
    from tiltctl.common.fileio import read_json
    from tiltctl.vehicle import vehicles
    path = Path(path)
    doc = read_json(path, "controllers file", ControllersFileError)
    items = doc.get("vehicles", []) if isinstance(doc, dict) else []
    if not isinstance(items, list) or not all(isinstance(v, str) and v for v in items):
        raise ControllersFileError(f"{path}: field 'vehicles': expected a list of vehicle files or names, found {items!r}"[:300])
    out = []
    for i, v in enumerate(items):
        at = v if Path(v).is_absolute() or not (path.parent / v).is_file() else str(path.parent / v)
        try:
            out.append(vehicles.resolve(at))
        except vehicles.VehicleError as exc:
            raise ControllersFileError(f"{path}: vehicles[{i}]: {exc}") from None
    return tuple(out)


def outside_steps(status_counts: dict) -> int:
    """Steps whose status says the state was outside the envelope (flying on, or the safe output)."""
    return sum(int(status_counts.get(str(c), 0)) for c in (smc.STATUS_OUTSIDE, smc.STATUS_OUTSIDE_SAFE))


def summarize(rows: list[dict], ref_rows: list[dict] | None = None, oracle_rows: list[dict] | None = None) -> dict:
    tt = np.array([r["tt_mae"] for r in rows])
    div = np.array([r["diverged"] for r in rows])
    out = {"n": len(rows), "diverged": int(div.sum()), "median_tt_mae": float(np.median(tt)),
           "p95_tt_mae": float(np.percentile(tt, 95)),
           "diverged_flights": [i for i, d in enumerate(div) if d]}
    if rows and all(r.get("outside_envelope_steps") is not None for r in rows):
        frac = np.array([r["outside_envelope_steps"] / max(r["steps"], 1) for r in rows])
        out["outside_envelope_fraction"] = (sum(r["outside_envelope_steps"] for r in rows)
                                            / max(sum(r["steps"] for r in rows), 1))
        out["median_outside_envelope_fraction"] = float(np.median(frac))
        out["flights_outside_envelope"] = int((frac > 0).sum())
    else:
        out["outside_envelope_fraction"] = None
    if ref_rows is not None:
        ref = np.array([r["tt_mae"] for r in ref_rows])
        ref_div = np.array([r["diverged"] for r in ref_rows])
        ok = ~div & ~ref_div
        out["median_ratio_to_smc"] = float(np.median(tt[ok] / ref[ok])) if ok.any() else None
        out["diverged_where_smc_did_not"] = [i for i in range(len(rows)) if div[i] and not ref_div[i]]
    if oracle_rows is not None:
        orc = np.array([r["tt_mae"] for r in oracle_rows])
        ok = ~div & ~np.array([r["diverged"] for r in oracle_rows])
        out["median_ratio_to_oracle"] = float(np.median(tt[ok] / orc[ok])) if ok.any() else None
    return out


def plant_label(vehicle, plant: str, cfg: Config) -> str:
    """A results block's name: the plant, prefixed by the vehicle when the run flies other vehicles."""
    return plant if cfg.all_vehicles() == (vehicle,) and vehicle.name == "nominal" else f"{vehicle.name} {plant}"


@dataclasses.dataclass(frozen=True)
class _Batch:
    """One simulate call of evaluate: a controller (a model folder or the exact SMC, its group's law,
    its own model's parameters) on some flights of one plant."""
    block: tuple              # (vehicle name, plant, controller key)
    first: int                # the index of its first flight
    model_dir: Path | None
    group: Group
    model_params: object
    challenges: Challenges
    trajectories: tuple
    seeds: tuple
    duration: float


_CONTROLLERS: dict = {}      # per evaluate call (a pool's workers: per process): a controller built once for its batches


def _controller(model_dir, group: Group, model_params, challenges: Challenges | None = None):
    import pickle
    slew = group.slew(challenges)           # a matched law differs from plant to plant
    key = pickle.dumps((None if model_dir is None else str(model_dir), group, model_params, slew))
    if key not in _CONTROLLERS:
        _CONTROLLERS[key] = make_controller(model_dir, group, model_params=model_params, challenges=challenges)
    return _CONTROLLERS[key]


def _fly_batch(t: _Batch):
    ctrl = _controller(t.model_dir, t.group, t.model_params, t.challenges)
    boxed = getattr(getattr(ctrl, "source", None), "envelope", None) is not None
    res, wall = sim.simulate(ctrl, list(t.trajectories), list(t.seeds), t.duration, t.challenges, log_every=10 ** 9)
    rows = [{"flight": t.first + k, "seed": r.seed, "tt_mae": r.tt_mae, "diverged": r.diverged,
             "t_diverge": r.t_diverge, "max_abs_beta_deg": r.max_abs_beta_deg, "steps": r.steps,
             "outside_envelope_steps": outside_steps(r.status_counts) if boxed else None} for k, r in enumerate(res)]
    return rows, wall


def _run_batches(tasks: list, workers: int, bar):
    """(task, its rows and wall) for every task: in this process, or on a pool of ``workers``."""
    if workers <= 1:
        for t in tasks:
            out = _fly_batch(t)
            bar.update(len(t.seeds))
            yield t, out
        return
    from tiltctl.app.sweep.executors import make_executor
    ex = make_executor(workers)
    try:
        futures = {ex.submit(_fly_batch, t): t for t in tasks}
        for f in ex.as_completed(list(futures)):
            t = futures[f]
            bar.update(len(t.seeds))
            yield t, f.result()
    finally:
        ex.close()


def evaluate(cfg: Config, progress: bool = True, workers: int = 1) -> dict:
    """Fly every group's controllers on every drawn trajectory, vehicle and plant; on a vehicle other
    than the nominal one, each group's oracle (its exact SMC told the true parameters) too. The
    result is JSON-able, with ``exit_status`` its verdict. ``workers`` > 1: the batches of flights run
    on a local process pool of that many workers (the same flights, the same figures: each flight is
    deterministic wherever it flies)."""
    trajs = cfg.envelope.draw(cfg.n, cfg.draw_seed)
    seeds = [cfg.seed0 + i for i in range(cfg.n)]
    entries = [(g, name, path) for g in cfg.all_groups()
               for name, path in ((EXACT, None), *g.models, *((n, None) for n, _ in g.identified))]
    told = {g.key(n): p for g in cfg.all_groups() for n, p in g.identified}
    _CONTROLLERS.clear()                    # a model folder may have changed since the last call
    for g, name, path in entries:           # bad model folders fail here, before any flight
        _controller(path, g, told.get(g.key(name)))
    vehicles = cfg.all_vehicles()
    tasks, blocks = [], {}
    for vehicle in vehicles:
        mine = [(g, name, path, told.get(g.key(name))) for g, name, path in entries]
        if vehicle.name != "nominal":
            mine += [(g, ORACLE, None, vehicle.params) for g in cfg.all_groups()]
        for plant in cfg.plants:
            ch = Challenges.parse(None, all_on=plant == "challenged",
                                  vehicle=None if vehicle.name == "nominal" else vehicle)
            for g, name, path, params in mine:
                blocks[(vehicle.name, plant, g.key(name))] = (vehicle, plant, g, name)
                tasks += [_Batch((vehicle.name, plant, g.key(name)), i, path, g, params, ch,
                                 tuple(trajs[i:i + cfg.batch]), tuple(seeds[i:i + cfg.batch]), cfg.duration)
                          for i in range(0, cfg.n, cfg.batch)]
    bar = progress_bar(total=sum(len(t.seeds) for t in tasks), desc="evaluate", unit="flight",
                       enabled=progress)
    flown: dict = {}
    for t, (rows, wall) in _run_batches(tasks, workers, bar):
        flown.setdefault(t.block, []).append((t.first, rows, wall))
    results, failed = {}, []
    for vehicle in vehicles:
        for plant in cfg.plants:
            label = plant_label(vehicle, plant, cfg)
            block = {}
            for (vname, pname, key), (_, _, g, name) in blocks.items():
                if (vname, pname) != (vehicle.name, plant):
                    continue
                parts = sorted(flown[(vname, pname, key)], key=lambda x: x[0])
                block[key] = {"group": g.name, "controller": name, "vehicle": vehicle.name, "plant": plant,
                              "rows": [r for _, rows, _ in parts for r in rows],
                              "wall_s": sum(w for _, _, w in parts)}
            for key, b in block.items():
                g, name = blocks[(vehicle.name, plant, key)][2:]
                oracle = block.get(g.key(ORACLE))
                b["summary"] = summarize(b["rows"], None if name == EXACT else block[g.key(EXACT)]["rows"],
                                         None if oracle is None or name == ORACLE else oracle["rows"])
                if g.judged and name != ORACLE and b["summary"].get("diverged_where_smc_did_not"):
                    failed.append(f"{g.key(name)} diverged on {len(b['summary']['diverged_where_smc_did_not'])} "
                                  f"{label} flight(s) the exact SMC flew through")
            results[label] = block
    bar.close()
    out = {"n": cfg.n, "duration_s": cfg.duration, "draw_seed": cfg.draw_seed, "seed0": cfg.seed0,
           "envelope": cfg.envelope.to_dict(),
           "groups": {g.name: {"models": {name: str(p) for name, p in g.models}, **g.law()} for g in cfg.all_groups()},
           "vehicles": [v.record() for v in vehicles],
           "table": table(results), "results": results,
           "trajectories": [t.to_dict() for t in trajs],
           "verdict": {"holds": not failed, "failed": failed}, "exit_status": 1 if failed else 0}
    if len(vehicles) > 1:
        out["pooled"] = pooled(results, cfg)
    return out


def pooled(results: dict, cfg: Config) -> list[dict]:
    """Per plant and controller, the summary over every vehicle's flights at once (median over the
    vehicles and the trajectories; ratios flight by flight, to the same vehicle's exact SMC and oracle)."""
    out = []
    for plant in cfg.plants:
        blocks = [results[plant_label(v, plant, cfg)] for v in cfg.all_vehicles()]
        for key in dict.fromkeys(k for b in blocks for k in b):
            have = [b for b in blocks if key in b]
            rows = [r for b in have for r in b[key]["rows"]]
            first = have[0][key]
            name, g = first["controller"], first["group"]
            gkey = Group(name=g).key         # the results key of a controller of this group
            ref = None if name == EXACT else [r for b in have for r in b[gkey(EXACT)]["rows"]]
            orc = None       # on the nominal vehicle the exact SMC is its own oracle
            if name != ORACLE and any(gkey(ORACLE) in b for b in have):
                orc = [r for b in have for r in b[gkey(ORACLE) if gkey(ORACLE) in b else gkey(EXACT)]["rows"]]
            s = summarize(rows, ref, orc)
            out.append({"plant": plant, "vehicle": f"all {len(have)}", "group": g, "controller": name,
                        "diverged": s["diverged"], "n": s["n"], "median_tt_mae": s["median_tt_mae"],
                        "median_ratio_to_smc": s.get("median_ratio_to_smc"),
                        "median_ratio_to_oracle": s.get("median_ratio_to_oracle"),
                        "outside_envelope_fraction": s.get("outside_envelope_fraction")})
    return out


def table(results: dict) -> list[dict]:
    """One row per controller and plant: what the report and the console print."""
    out = []
    for plant, block in results.items():
        for key, b in block.items():
            s = b["summary"]
            out.append({"plant": plant, "group": b.get("group", ""), "controller": b.get("controller", key),
                        "diverged": s["diverged"], "n": s["n"],
                        "median_tt_mae": s["median_tt_mae"], "median_ratio_to_smc": s.get("median_ratio_to_smc"),
                        "median_ratio_to_oracle": s.get("median_ratio_to_oracle"),
                        "outside_envelope_fraction": s.get("outside_envelope_fraction")})
    return out


def format_table(rows: list[dict]) -> str:
    """A markdown table; with a "group" column when the rows come from named groups, a "vehicle" one
    for pooled rows and a ratio to the oracle when the run flew another vehicle."""
    grouped = any(r.get("group") for r in rows)
    vehicle = any(r.get("vehicle") for r in rows)
    oracle = any(r.get("median_ratio_to_oracle") is not None for r in rows)
    head = ["plant", *(["vehicle"] if vehicle else []), *(["group"] if grouped else []), "controller", "diverged",
            "median TT-MAE", "median ratio to exact SMC", *(["median ratio to oracle"] if oracle else []),
            "steps outside envelope"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def ratio(v):
        return "-" if v is None else f"{v:.2f}"
    for r in rows:
        frac = r.get("outside_envelope_fraction")
        cells = [r["plant"], *([r.get("vehicle", "")] if vehicle else []), *([r.get("group", "")] if grouped else []),
                 r["controller"], f"{r['diverged']} / {r['n']}", f"{r['median_tt_mae']:.4f}",
                 ratio(r["median_ratio_to_smc"]), *([ratio(r.get("median_ratio_to_oracle"))] if oracle else []),
                 "-" if frac is None else f"{100 * frac:.1f} %"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def format_side_by_side(rows: list[dict]) -> str:
    """The groups side by side, a row per position within each group (the exact SMC first, then the
    models in their order): controller, diverged and median TT-MAE per group, per plant."""
    groups = list(dict.fromkeys(r.get("group", "") for r in rows))
    head = ["plant"] + [f"{g or 'controllers'}: {c}" for g in groups for c in ("controller", "diverged", "median TT-MAE")]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for plant in dict.fromkeys(r["plant"] for r in rows):
        cols = [[r for r in rows if r["plant"] == plant and r.get("group", "") == g] for g in groups]
        for i in range(max(len(c) for c in cols)):
            cells = [plant]
            for c in cols:
                r = c[i] if i < len(c) else None
                cells += (["", "", ""] if r is None else
                          ["exact SMC" if r["controller"] == EXACT else r["controller"], f"{r['diverged']} / {r['n']}",
                           f"{r['median_tt_mae']:.4f}"])
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
