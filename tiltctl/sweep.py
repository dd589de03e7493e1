"""``tiltctl sweep``: a robustness campaign over many seeded runs of the challenged plant.

    tiltctl sweep --controller smc --level mil --seeds 200 --duration 10 \\
        --wind 0:0.2 --servo-rate 50:600 [--scheduler tcp://host:8786] [--json]

Each run is one flight of ``--maneuver`` for ``--duration`` s with the seed ``s`` (seeds
``--seed-start`` .. ``--seed-start + --seeds - 1``) against the plant with the chosen challenges
(default: all of them, i.e. ``--challenged``). The seed fixes every random quantity of the run:

* the plant's own draws (``tiltctl.plant.Draw.from_seed``: actuation errors, wind direction and, when
  no ``--wind`` range is given, the wind magnitude of 5-10 % of the weight);
* with ``--wind LO:HI`` the wind magnitude as a fraction of the nominal weight m g, uniform in
  [LO, HI] (the direction stays the plant's draw); with ``--servo-rate LO:HI`` the servo slew limit in
  deg/s, uniform in [LO, HI]. Both come from one separate stream, ``numpy.random.default_rng([seed,
  SWEEP_STREAM])``, drawn in the fixed order (wind, servo rate) whether or not the range is given,
  so turning one range on never changes another's value or the plant's draws. A range given as a
  single number (``--wind 0.1``) fixes the value. A range turns its challenge on.

Levels: ``mil`` flies the Python design (``tiltctl.sim.simulate``, float64), several seeds per task in
one batched simulation (``--batch``, default 10); ``sil`` flies the exported controller C in-process
(``hil.sil``) against ``hil.plant_link.PlantLink``, one run after the other inside a task.

Execution: the tasks (``run_batch(spec) -> [row, ...]``, one call of ``run_one`` per seed) go to a
local ``concurrent.futures.ProcessPoolExecutor`` (``--workers``, default the number of cores) or,
with ``--scheduler tcp://...``, to a Dask cluster through ``distributed.Client.submit`` and
``distributed.as_completed``; the very same function and spec in both cases. The spec carries the
model's weight files and the exported C sources as bytes, so Dask workers need the tiltctl package,
not the repository's build folder.

Results: one parquet row per run (``--out``, default build/sweep/<controller>-<level>.parquet; columns
in ``COLUMNS``), written atomically (a temporary parquet next to it, then a rename) after completed
tasks (at most every ``CHECKPOINT_S`` s) and at the end. A sweep that was interrupted resumes from its
file: runs whose seed is already there are skipped (the file's settings, stored in its metadata, must
match; ``--fresh`` starts over). The summary (TT-MAE median, 95th percentile, worst case, divergence
rate) is printed as a table and drawn as a PNG (``--plot``; histogram, CDF and, for each range, TT-MAE
against the drawn value).

``--scaling``: instead of a campaign, measure the sweep's throughput with 1 and 2 workers and the
per-run cost against flight duration (see ``scaling``).
"""
from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import hashlib
import json
import math
import multiprocessing
import os
import socket
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

DT = 1e-3
SWEEP_STREAM = 0x5357        # the second entropy word of the sweep's own random stream
CHECKPOINT_S = 2.0
LEVELS = ("mil", "sil")
SWEEP_CONTROLLERS = ("smc", "neural-smc", "direct")
RANGES = {   # name -> (flag, unit, lower bound, upper bound)
    "wind": ("--wind", "fraction of the nominal weight", 0.0, 1.0),
    "servo_rate": ("--servo-rate", "deg/s", 1e-6, 1e5),
}
COLUMNS = ("seed", "level", "controller", "maneuver", "duration_s", "challenges", "wind_frac",
           "servo_rate_dps", "tt_mae", "tt_mae_axes", "diverged", "t_diverge", "steps", "wall_s",
           "task_wall_s", "task_cpu_s", "task_runs", "worker")
TIMING_COLUMNS = ("wall_s", "task_wall_s", "task_cpu_s", "worker")   # the only columns that differ between repeats


# ---------------------------------------------------------------------------------------- parsing

def parse_range(text: str | None, name: str) -> tuple[float, float] | None:
    """'LO:HI' (or one number for a fixed value) -> (lo, hi); ValueError naming the flag."""
    if text is None:
        return None
    flag, unit, lo_min, hi_max = RANGES[name]
    parts = str(text).split(":")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = None
    if vals is None or len(vals) not in (1, 2) or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{flag}: expected LO:HI (two numbers, {unit}) or one number, found {text!r}")
    lo, hi = (vals[0], vals[0]) if len(vals) == 1 else vals
    if lo > hi:
        raise ValueError(f"{flag}: the lower end {lo:g} is above the upper end {hi:g}")
    if lo < lo_min or hi > hi_max:
        raise ValueError(f"{flag}: values must lie in [{lo_min:g}, {hi_max:g}] ({unit}), found {text!r}")
    return (lo, hi)


def draw_values(seed: int, wind: tuple | None, servo_rate: tuple | None) -> dict:
    """The per-run challenge values drawn from the seed (module docstring)."""
    rng = np.random.default_rng([int(seed), SWEEP_STREAM])
    u_wind, u_servo = rng.uniform(), rng.uniform()
    out = {"wind_frac": None, "servo_rate_dps": None}
    if wind is not None:
        out["wind_frac"] = float(wind[0] + (wind[1] - wind[0]) * u_wind)
    if servo_rate is not None:
        out["servo_rate_dps"] = float(servo_rate[0] + (servo_rate[1] - servo_rate[0]) * u_servo)
    return out


@dataclasses.dataclass(frozen=True)
class Config:
    """The settings of one campaign (everything but the seeds is stored in the results file)."""

    level: str = "mil"
    controller: str = "smc"
    net: str | None = None
    model: str | None = None
    maneuver: int = 5
    duration: float = 10.0
    challenges: tuple = ("motor-lag", "servo-rate", "actuation-error", "params", "wind")
    wind: tuple | None = None
    servo_rate: tuple | None = None
    actuation_mode: str = "bias"

    def key(self) -> dict:
        d = dataclasses.asdict(self)
        d["model_sha256"] = _model_hash(self)
        d.pop("model")
        return json.loads(json.dumps(d))


def _model_hash(cfg: Config) -> str | None:
    if cfg.controller == "smc":
        return None
    files = _model_files(cfg)
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode())
        h.update(files[name])
    return h.hexdigest()


def _model_dir(cfg: Config) -> Path:
    from . import controllers
    return Path(cfg.model) if cfg.model else controllers.default_model_dir(cfg.controller, cfg.net or "lstm")


def _model_files(cfg: Config) -> dict:
    d = _model_dir(cfg)
    if not d.is_dir():
        raise ValueError(f"--model: {d} is not a model directory; train one with "
                         f"`tiltctl train {'pdp' if cfg.controller == 'neural-smc' else 'direct'} "
                         f"--arch {cfg.net or 'lstm'}`")
    files = {p.name: p.read_bytes() for p in sorted(d.iterdir()) if p.is_file()}
    if "model.json" not in files:
        raise ValueError(f"--model: {d} has no model.json (not a tiltctl model directory)")
    from .modeldir import read_meta
    kind = "pdp" if cfg.controller == "neural-smc" else "direct"
    try:
        meta = read_meta(d, kind)
    except ValueError as e:
        raise ValueError(f"--model: {e}") from e
    if cfg.net and meta.get("arch") != cfg.net:
        raise ValueError(f"--model: {d} holds a {meta.get('arch')} model, not the --net {cfg.net} asked for")
    return files


def validate(cfg: Config) -> None:
    from .plant import CHALLENGES
    if cfg.level not in LEVELS:
        raise ValueError(f"--level: expected one of {', '.join(LEVELS)}, found {cfg.level!r}")
    if cfg.controller not in SWEEP_CONTROLLERS:
        raise ValueError(f"--controller: expected one of {', '.join(SWEEP_CONTROLLERS)}, found {cfg.controller!r}")
    if cfg.level == "sil" and cfg.controller == "direct":
        raise ValueError("--controller direct: only at --level mil (there is no C export of a direct net)")
    if cfg.controller == "smc" and cfg.net:
        raise ValueError("--net applies to --controller neural-smc or direct, not smc")
    if cfg.controller == "neural-smc" and cfg.net not in (None, "mlp", "lstm"):
        raise ValueError(f"--net: neural-smc takes mlp or lstm, found {cfg.net!r}")
    if cfg.maneuver not in (1, 2, 3, 4, 5):
        raise ValueError(f"--maneuver: expected 1..5, found {cfg.maneuver!r}")
    if not (cfg.duration > 0 and math.isfinite(cfg.duration)):
        raise ValueError(f"--duration: expected a positive number of seconds, found {cfg.duration!r}")
    for c in cfg.challenges:
        if c not in CHALLENGES:
            raise ValueError(f"--challenge: unknown challenge {c!r}; expected a comma-separated list of "
                             f"{', '.join(CHALLENGES)} (or all, none)")


# ------------------------------------------------------------------------------------- the plant

def sweep_plant(challenges, seeds, wind_frac=None, servo_rate_dps=None):
    """The true plant for a batch of seeds with per-flight wind magnitude and servo rate.

    wind_frac[i] / servo_rate_dps[i] (None: the plant's own value) override the draw of flight i:
    the wind keeps its seeded direction and gets the magnitude wind_frac * m g; the servo rate goes
    into flight i's row of the plant's step configuration."""
    from .plant import Plant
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
    return plant


# ------------------------------------------------------------------------------------ the worker

_CACHE: dict = {}


def _materialise(kind: str, files: dict) -> Path:
    """Write shipped files (name -> bytes) once per content into build/sweep/<kind>/<hash>/."""
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode())
        h.update(files[name])
    root = Path(__file__).resolve().parent.parent / "build" / "sweep" / kind
    d = root / h.hexdigest()[:16]
    if not (d / ".complete").is_file():
        root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=root, prefix=".tmp-"))
        for name, data in files.items():
            (tmp / name).parent.mkdir(parents=True, exist_ok=True)
            (tmp / name).write_bytes(data)
        (tmp / ".complete").write_text("")
        try:
            os.replace(tmp, d)
        except OSError:          # another worker got there first (same content)
            import shutil
            shutil.rmtree(tmp, ignore_errors=True)
    return d


def _controller(spec: dict):
    from . import controllers
    key = ("py", spec["controller"], spec.get("net"), spec.get("model_sha256"))
    if key not in _CACHE:
        model_dir = _materialise("models", spec["model_files"]) if spec.get("model_files") else None
        if spec["controller"] != "smc":
            try:
                import torch
                torch.set_num_threads(1)
            except Exception:   # noqa: BLE001 - torch missing means no neural controller anyway
                pass
        _CACHE[key] = controllers.make(spec["controller"], spec.get("net"), model_dir)
    return _CACHE[key]


def _sil_controller(spec: dict):
    from hil.sil import SilController
    key = ("sil", spec["gen_sha256"])
    if key not in _CACHE:
        _CACHE[key] = SilController(_materialise("gen", spec["gen_files"]))
    return _CACHE[key]


def _challenges(spec: dict):
    from .plant import Challenges
    return Challenges.parse(",".join(spec["challenges"]) or None, actuation_mode=spec.get("actuation_mode", "bias"))


def _row(spec: dict, seed: int, values: dict, m: dict, wall: float, task_wall: float, n: int,
         task_cpu: float) -> dict:
    ch = spec["challenges"]
    return {"seed": int(seed), "level": spec["level"], "controller": spec["label"], "maneuver": spec["maneuver"],
            "duration_s": float(spec["duration"]), "challenges": ",".join(ch),
            "wind_frac": values["wind_frac"], "servo_rate_dps": values["servo_rate_dps"],
            "tt_mae": float(m["tt_mae"]), "tt_mae_axes": [float(v) for v in m["tt_mae_axes"]],
            "diverged": bool(m["diverged"]), "t_diverge": None if m["t_diverge"] is None else float(m["t_diverge"]),
            "steps": int(m["steps"]), "wall_s": float(wall), "task_wall_s": float(task_wall), "task_cpu_s": float(task_cpu),
            "task_runs": int(n),
            "worker": f"{socket.gethostname()}:{os.getpid()}"}


def _values(spec: dict, seeds) -> list[dict]:
    from .plant import Draw
    out = []
    for s in seeds:
        v = draw_values(s, spec.get("wind"), spec.get("servo_rate"))
        ch = spec["challenges"]
        if "wind" not in ch:
            v["wind_frac"] = 0.0
        elif v["wind_frac"] is None:
            d = Draw.from_seed(s)
            from .params import NOMINAL
            v["wind_frac"] = float(np.linalg.norm(d.wind) / (NOMINAL.m * NOMINAL.g))
        if "servo-rate" in ch and v["servo_rate_dps"] is None:
            v["servo_rate_dps"] = 150.0
        if "servo-rate" not in ch:
            v["servo_rate_dps"] = None
        out.append(v)
    return out


def run_batch(spec: dict) -> list[dict]:
    """One task: the runs of spec["seeds"] -> one row per seed. The function both executors call."""
    from . import sim, trajectory
    t0, c0 = time.perf_counter(), time.process_time()
    seeds = [int(s) for s in spec["seeds"]]
    traj = trajectory.maneuver(spec["maneuver"])
    ch = _challenges(spec)
    vals = _values(spec, seeds)
    wind = [v["wind_frac"] for v in vals] if spec.get("wind") else None
    servo = [v["servo_rate_dps"] for v in vals] if spec.get("servo_rate") else None
    rows = []
    if spec["level"] == "mil":
        ctrl = _controller(spec)
        plant = sweep_plant(ch, seeds, wind, servo)
        res, wall = sim.simulate(ctrl, [traj] * len(seeds), seeds, spec["duration"], ch, plant=plant,
                                 log_every=10 ** 9)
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
        link.plant = sweep_plant(ch, [s], None if wind is None else [wind[i]], None if servo is None else [servo[i]])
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


# ------------------------------------------------------------------------------------ specs

def base_spec(cfg: Config) -> dict:
    """Everything a worker needs (model weights and exported C as bytes), seeds left out."""
    validate(cfg)
    spec = {"level": cfg.level, "controller": cfg.controller, "net": cfg.net, "maneuver": int(cfg.maneuver),
            "duration": float(cfg.duration), "challenges": list(cfg.challenges), "wind": cfg.wind,
            "servo_rate": cfg.servo_rate, "actuation_mode": cfg.actuation_mode}
    spec["label"] = cfg.controller if cfg.controller == "smc" else f"{cfg.controller}-{cfg.net or 'lstm'}"
    if cfg.controller != "smc":
        spec["model_files"] = _model_files(cfg)
        spec["model_sha256"] = _model_hash(cfg)
        arch = json.loads(spec["model_files"]["model.json"]).get("arch")
        spec["net"] = cfg.net or arch
        spec["label"] = f"{cfg.controller}-{spec['net']}"
    if cfg.level == "sil":
        from codegen.cli import export
        with tempfile.TemporaryDirectory(prefix="tiltctl-sweep-gen-") as tmp:
            if cfg.controller == "smc":
                export(None, tmp, exact=True)
            else:
                export(_materialise("models", spec["model_files"]), tmp)
            files = {str(p.relative_to(tmp)): p.read_bytes() for p in sorted(Path(tmp).rglob("*"))
                     if p.is_file() and p.suffix in (".c", ".h")}
        spec["gen_files"] = files
        spec["gen_sha256"] = hashlib.sha256(b"".join(k.encode() + v for k, v in sorted(files.items()))).hexdigest()
    return spec


def chunks(seeds, size: int):
    seeds = list(seeds)
    return [seeds[i:i + size] for i in range(0, len(seeds), max(1, size))]


# ------------------------------------------------------------------------------------ executors

# One BLAS/OpenMP thread per worker process: with workers = cores, more threads only oversubscribe
# the cores (measured here: about +40 % CPU per run with 2 workers on 2 cores at numpy's default).
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _warm(spec: dict) -> int:
    run_batch({**spec, "seeds": [99_999], "duration": 0.01})
    time.sleep(0.3)          # stay busy, so that the next warm-up task goes to another worker
    return os.getpid()


class _LocalPool:
    def __init__(self, workers: int):
        # spawn: workers start clean (no inherited torch / OpenMP threads from the parent)
        self.ex = concurrent.futures.ProcessPoolExecutor(max_workers=workers,
                                                         mp_context=multiprocessing.get_context("spawn"))
        self.workers = workers

    def submit(self, fn, arg):
        # worker processes are spawned inside submit(): they inherit the environment of that moment
        saved = {k: os.environ.get(k) for k in WORKER_ENV}
        for k, v in WORKER_ENV.items():
            os.environ.setdefault(k, v)
        try:
            return self.ex.submit(fn, arg)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)

    def warm_up(self, spec: dict) -> None:
        """Start every worker and load the compiled functions (a tiny run) before timing."""
        seen: set = set()
        for _ in range(20):
            futs = [self.submit(_warm, spec) for _ in range(self.workers)]
            seen |= {f.result() for f in futs}
            if len(seen) >= self.workers:
                return

    def as_completed(self, futures):
        return concurrent.futures.as_completed(futures)

    def close(self, cancel: bool = False):
        self.ex.shutdown(wait=not cancel, cancel_futures=cancel)


class _DaskPool:
    def __init__(self, scheduler: str):
        try:
            from distributed import Client
        except ImportError as e:
            raise ValueError("--scheduler: the 'distributed' package is not installed") from e
        try:
            self.client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as e:
            raise ValueError(f"--scheduler: cannot connect to {scheduler!r}: {e}") from e
        try:
            self.client.wait_for_workers(1, timeout=60)
        except (OSError, TimeoutError) as e:
            self.client.close()
            raise ValueError(f"--scheduler: {scheduler!r} has no workers (waited 60 s)") from e
        self.workers = max(1, sum(w.get("nthreads", 1) for w in self.client.scheduler_info()["workers"].values()))

    def submit(self, fn, arg):
        return self.client.submit(fn, arg, pure=False)

    def as_completed(self, futures):
        from distributed import as_completed
        return as_completed(futures)

    def close(self, cancel: bool = False):
        self.client.close()


def make_executor(workers: int | None = None, scheduler: str | None = None):
    if scheduler:
        if not str(scheduler).startswith(("tcp://", "tls://", "inproc://", "ws://", "wss://")):
            raise ValueError(f"--scheduler: expected an address like tcp://HOST:8786, found {scheduler!r}")
        return _DaskPool(scheduler)
    if workers is not None and workers < 1:
        raise ValueError(f"--workers: expected at least 1, found {workers}")
    return _LocalPool(workers or os.cpu_count() or 1)


# ------------------------------------------------------------------------------------ results file

def _table(rows: list[dict], meta: dict):
    import pyarrow as pa
    schema = pa.schema([("seed", pa.int64()), ("level", pa.string()), ("controller", pa.string()),
                        ("maneuver", pa.int64()), ("duration_s", pa.float64()), ("challenges", pa.string()),
                        ("wind_frac", pa.float64()), ("servo_rate_dps", pa.float64()), ("tt_mae", pa.float64()),
                        ("tt_mae_axes", pa.list_(pa.float64())), ("diverged", pa.bool_()),
                        ("t_diverge", pa.float64()), ("steps", pa.int64()), ("wall_s", pa.float64()),
                        ("task_wall_s", pa.float64()), ("task_cpu_s", pa.float64()), ("task_runs", pa.int64()),
                        ("worker", pa.string())],
                       metadata={b"tiltctl.sweep": json.dumps(meta, sort_keys=True).encode()})
    rows = sorted(rows, key=lambda r: r["seed"])
    return pa.Table.from_pylist([{c: r.get(c) for c in COLUMNS} for r in rows], schema=schema)


def write_results(path: Path, rows: list[dict], meta: dict) -> None:
    """Atomic: a temporary parquet beside ``path``, then a rename."""
    import pyarrow.parquet as pq
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    pq.write_table(_table(rows, meta), tmp)
    os.replace(tmp, path)


def read_results(path: Path) -> tuple[list[dict], dict | None]:
    import pyarrow.parquet as pq
    path = Path(path)
    if not path.is_file():
        return [], None
    try:
        t = pq.read_table(path)
    except Exception as e:   # noqa: BLE001 - pyarrow raises several types for a damaged file
        raise ValueError(f"--out: {path} is not a readable parquet file ({e}); use --fresh to start over") from e
    raw = (t.schema.metadata or {}).get(b"tiltctl.sweep")
    return t.to_pylist(), (json.loads(raw) if raw else None)


# ------------------------------------------------------------------------------------ summary

def summarise(rows: list[dict]) -> dict:
    if not rows:
        return {"runs": 0, "tt_mae_median": None, "tt_mae_p95": None, "tt_mae_worst": None,
                "tt_mae_worst_seed": None, "tt_mae_mean": None, "diverged_rate": None, "diverged": 0}
    e = np.array([r["tt_mae"] for r in rows], dtype=float)
    div = np.array([bool(r["diverged"]) for r in rows])
    worst = int(np.argmax(e))
    axes = np.array([r["tt_mae_axes"] for r in rows], dtype=float)
    return {"runs": len(rows), "tt_mae_median": float(np.median(e)), "tt_mae_p95": float(np.percentile(e, 95)),
            "tt_mae_worst": float(e[worst]), "tt_mae_worst_seed": int(rows[worst]["seed"]),
            "tt_mae_mean": float(e.mean()), "tt_mae_axes_median": [float(v) for v in np.median(axes, axis=0)],
            "diverged": int(div.sum()), "diverged_rate": float(div.mean()),
            "diverged_seeds": [int(r["seed"]) for r in rows if r["diverged"]][:50]}


def format_table(s: dict, cfg: Config) -> str:
    label = s.get("controller") or cfg.controller
    lines = [f"sweep: {label} at "
             f"{cfg.level.upper()}, maneuver {cfg.maneuver}, {cfg.duration:g} s, challenges "
             f"{','.join(cfg.challenges) or 'none'}"
             + (f", wind {cfg.wind[0]:g}:{cfg.wind[1]:g} of weight" if cfg.wind else "")
             + (f", servo {cfg.servo_rate[0]:g}:{cfg.servo_rate[1]:g} deg/s" if cfg.servo_rate else "")]
    if not s["runs"]:
        return lines[0] + "\n(no runs)"
    lines += [f"{'runs':>8} {'TT-MAE median':>14} {'p95':>10} {'worst':>10} {'(seed)':>7} {'mean':>10} {'diverged':>9}",
              f"{s['runs']:8d} {s['tt_mae_median']:14.5f} {s['tt_mae_p95']:10.5f} {s['tt_mae_worst']:10.5f} "
              f"{s['tt_mae_worst_seed']:7d} {s['tt_mae_mean']:10.5f} {100 * s['diverged_rate']:8.1f}%"]
    return "\n".join(lines)


def plot(rows: list[dict], path: Path, title: str) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter
    e = np.array([r["tt_mae"] for r in rows], dtype=float)
    div = np.array([bool(r["diverged"]) for r in rows])

    def tt_mae_axis(ax, ylabel):
        """TT-MAE along x (log when every run has a positive one), labels and legend."""
        if e.min() > 0:
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("TT-MAE")
        ax.set_ylabel(ylabel)
        ax.legend()

    extra = [k for k in ("wind_frac", "servo_rate_dps")
             if len({r[k] for r in rows if r[k] is not None}) > 1]
    fig, axs = plt.subplots(1, 2 + len(extra), figsize=(5 * (2 + len(extra)), 4))
    ax = axs[0]
    bins = np.geomspace(max(e.min(), 1e-6), max(e.max(), 1e-6) * 1.0001, 30) if e.min() > 0 else 30
    ax.hist([e[~div], e[div]], bins=bins, stacked=True, label=["converged", "diverged"], color=["C0", "C3"])
    tt_mae_axis(ax, "runs")
    ax = axs[1]
    xs = np.sort(e)
    ax.step(xs, np.arange(1, xs.size + 1) / xs.size, where="post")
    for q, ls in ((50, "--"), (95, ":")):
        ax.axvline(np.percentile(e, q), color="k", ls=ls, lw=0.8, label=f"p{q}")
    tt_mae_axis(ax, "fraction of runs")
    for ax, k in zip(axs[2:], extra):
        v = np.array([np.nan if r[k] is None else r[k] for r in rows], dtype=float)
        ax.scatter(v[~div], e[~div], s=8, label="converged")
        ax.scatter(v[div], e[div], s=12, color="C3", marker="x", label="diverged")
        ax.set_yscale("log")
        ax.set_xlabel({"wind_frac": "wind / weight", "servo_rate_dps": "servo rate (deg/s)"}[k])
        ax.set_ylabel("TT-MAE")
        ax.legend()
    fig.suptitle(f"{title}: {len(rows)} runs, {100 * div.mean():.1f} % diverged")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
    return path


# ------------------------------------------------------------------------------------ the campaign

def run(cfg: Config, seeds, out: Path, *, plot_path: Path | None = None, workers: int | None = None,
        scheduler: str | None = None, batch: int | None = None, fresh: bool = False,
        progress: bool = True, executor=None, stop_after: int | None = None, make_plot: bool = True) -> dict:
    """Run (or resume) a campaign; returns the summary dict (``main_from_args`` keys).

    ``executor``: an already made executor (``make_executor``) to reuse (kept open);
    ``stop_after``: stop after that many completed tasks (what an interruption leaves, for tests);
    ``make_plot``: False skips the figure (``plot`` is then None)."""
    from tqdm import tqdm
    t0 = time.perf_counter()
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("--seeds: at least one run expected")
    if len(set(seeds)) != len(seeds):
        raise ValueError("--seeds: seeds must be distinct")
    spec0 = base_spec(cfg)
    meta = cfg.key()
    out = Path(out)
    rows, old_meta = ([], None) if fresh else read_results(out)
    if rows and old_meta is None:
        raise ValueError(f"--out: {out} is not a tiltctl sweep results file (no sweep settings in its "
                         "metadata); pass --fresh to overwrite it or choose another --out")
    if rows and old_meta != meta:
        diff = sorted(k for k in set(meta) | set(old_meta) if meta.get(k) != old_meta.get(k))
        raise ValueError(f"--out: {out} holds a sweep with other settings ({', '.join(diff)}); "
                         "pass --fresh to overwrite it or choose another --out")
    done = {r["seed"] for r in rows}
    rows = [r for r in rows if r["seed"] in set(seeds)] + [r for r in rows if r["seed"] not in set(seeds)]
    todo = [s for s in seeds if s not in done]
    batch = batch or (10 if cfg.level == "mil" else 2)
    tasks = chunks(todo, batch)
    own = executor is None
    ex = executor
    new_rows = 0
    completed = 0
    if tasks:
        ex = ex or make_executor(workers, scheduler)
        bar = tqdm(total=len(seeds), initial=len(seeds) - len(todo), unit="run", desc="sweep",
                   disable=None if progress else True, mininterval=0.5)
        futures = [ex.submit(run_batch, {**spec0, "seeds": c}) for c in tasks]
        last_write = time.perf_counter()
        interrupted = False
        try:
            for fut in ex.as_completed(futures):
                got = fut.result()
                rows.extend(got)
                new_rows += len(got)
                completed += 1
                bar.update(len(got))
                if time.perf_counter() - last_write >= CHECKPOINT_S or completed == len(tasks):
                    write_results(out, rows, meta)
                    last_write = time.perf_counter()
                if stop_after is not None and completed >= stop_after:
                    interrupted = True
                    break
        except BaseException:
            write_results(out, rows, meta)       # keep what is done, then let the interruption through
            bar.close()
            if own:
                ex.close(cancel=True)
            raise
        bar.close()
        write_results(out, rows, meta)
        if interrupted:
            for f in futures:
                f.cancel()
        if own:
            ex.close(cancel=interrupted)
    elif not out.is_file() or fresh:
        write_results(out, rows, meta)
    selected = [r for r in rows if r["seed"] in set(seeds)]
    summ = summarise(selected)
    title = (f"{spec0['label']} at {cfg.level.upper()}, maneuver {cfg.maneuver}, {cfg.duration:g} s")
    png = plot(selected, plot_path or out.with_suffix(".png"), title) if selected and make_plot else None
    wall = time.perf_counter() - t0
    summ.update({"results_file": str(out), "plot": None if png is None else str(png), "wall_s": wall,
                 "runs_new": new_rows, "runs_resumed": len(seeds) - len(todo), "tasks": len(tasks),
                 "complete": len(selected) == len(seeds), "level": cfg.level, "controller": spec0["label"],
                 "settings": meta,
                 "runs_per_s": new_rows / wall if new_rows else None,
                 "executor": ("dask " + scheduler) if scheduler else
                             (f"local process pool ({ex.workers} workers)" if ex is not None else None)})
    return summ


# ------------------------------------------------------------------------------------ scaling

def scaling(level: str = "mil", runs: int = 40, duration: float = 2.0, batch: int = 5,
            durations=(2.0, 4.0, 8.0), cost_seeds: int = 10, progress: bool = True) -> dict:
    """Throughput of the sweep with 1 and 2 local workers, and the per-run cost against flight duration.

    Throughput: ``runs`` MIL runs of ``duration`` s in tasks of ``batch``, through ``run`` (dispatch,
    results and parquet checkpoints included, no figure) on a pool whose workers were started and
    warmed up first; runs/s = runs / that wall. The worker CPU seconds per run are reported beside it:
    when they stay flat while the 2-worker ratio falls short of 2, the cores were busy with other work.
    Cost vs duration: one task of ``cost_seeds`` flights per duration in this process; wall per run
    fitted by least squares as intercept + slope * duration (with R^2)."""
    cfg = Config(level=level, duration=duration)
    spec0 = base_spec(cfg)
    seeds = list(range(1, runs + 1))
    out: dict = {"scaling_runs": runs, "scaling_duration_s": duration, "scaling_batch": batch}
    for w in (1, 2):
        ex = make_executor(w)
        try:
            ex.warm_up(spec0)
            with tempfile.TemporaryDirectory(prefix="tiltctl-scaling-") as tmp:
                res = run(cfg, seeds, Path(tmp) / "s.parquet", batch=batch, executor=ex, progress=progress,
                          make_plot=False)
                rows = read_results(Path(tmp) / "s.parquet")[0]
        finally:
            ex.close()
        out[f"sweep_runs_per_s_{w}w"] = runs / res["wall_s"]
        # CPU seconds per run (worker processes): flat between 1 and 2 workers when the work itself
        # scales; a 2-worker wall ratio below 2 with flat CPU cost means the cores were not free.
        tasks = {(r["worker"], r["task_wall_s"]): r["task_cpu_s"] for r in rows}
        out[f"sweep_cpu_s_per_run_{w}w"] = sum(tasks.values()) / runs
    out["sweep_2w_vs_1w_ratio"] = out["sweep_runs_per_s_2w"] / out["sweep_runs_per_s_1w"]
    out["sweep_cpu_per_run_2w_vs_1w_ratio"] = out["sweep_cpu_s_per_run_2w"] / out["sweep_cpu_s_per_run_1w"]
    out["load_average_1m"] = os.getloadavg()[0]
    # per-run cost vs duration: one task of cost_seeds flights per duration, in this process
    spec_d = {**spec0, "seeds": list(range(1, cost_seeds + 1))}
    run_batch({**spec_d, "duration": 0.05})          # load the compiled functions first
    walls = []
    for d in durations:
        rows = run_batch({**spec_d, "duration": float(d)})
        walls.append(rows[0]["task_wall_s"] / len(rows))
    slope, intercept = np.polyfit(np.asarray(durations, float), np.asarray(walls), 1)
    pred = intercept + slope * np.asarray(durations, float)
    ss_res = float(np.sum((np.asarray(walls) - pred) ** 2))
    ss_tot = float(np.sum((np.asarray(walls) - np.mean(walls)) ** 2))
    out.update({"cost_durations_s": [float(d) for d in durations], "cost_wall_per_run_s": walls,
                "cost_batch": cost_seeds, "cost_slope_s_per_flight_s": float(slope),
                "cost_intercept_s": float(intercept), "cost_fit_r2": 1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0,
                "cost_level": level})
    return out


# ------------------------------------------------------------------------------------ CLI

def _parse_seeds(args) -> list[int]:
    if args.seeds < 1:
        raise ValueError(f"--seeds: expected at least 1 run, found {args.seeds}")
    if args.seed_start < 0:
        raise ValueError(f"--seed-start: expected a seed >= 0, found {args.seed_start}")
    return list(range(args.seed_start, args.seed_start + args.seeds))


def _parse_challenges(text: str | None) -> tuple:
    from .plant import CHALLENGES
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


def config_from_args(args) -> Config:
    wind = parse_range(args.wind, "wind")
    servo = parse_range(args.servo_rate, "servo_rate")
    ch = set(_parse_challenges(args.challenge))
    if wind is not None:
        ch.add("wind")
    if servo is not None:
        ch.add("servo-rate")
    from .plant import CHALLENGES
    cfg = Config(level=args.level, controller=args.controller, net=args.net, model=args.model,
                 maneuver=args.maneuver, duration=args.duration, challenges=tuple(c for c in CHALLENGES if c in ch),
                 wind=wind, servo_rate=servo, actuation_mode=args.actuation_mode)
    validate(cfg)
    return cfg


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The sweep's flags (the caller adds --json and --no-progress)."""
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
    p.add_argument("--batch", type=int, metavar="N", help="runs per task (default 10 at mil, 2 at sil)")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the number of cores)")
    p.add_argument("--scheduler", metavar="ADDR", help="a Dask scheduler (tcp://HOST:PORT) instead of the local pool")
    p.add_argument("--out", metavar="FILE", help="results parquet (default build/sweep/<controller>-<level>.parquet); "
                   "an existing file is resumed")
    p.add_argument("--plot", metavar="FILE", help="summary figure (default: the results file with .png)")
    p.add_argument("--fresh", action="store_true", help="ignore (overwrite) an existing results file")
    p.add_argument("--scaling", action="store_true",
                   help="measure throughput with 1 and 2 workers and per-run cost vs duration instead")


def main_from_args(args) -> dict:
    progress = not getattr(args, "no_progress", False)
    quiet = getattr(args, "json", False)
    if args.scaling:
        res = scaling(level=args.level if args.level in LEVELS else "mil", progress=progress)
        if not quiet:
            print(json.dumps(res, indent=1))
        return res
    if args.batch is not None and args.batch < 1:
        raise ValueError(f"--batch: expected at least 1, found {args.batch}")
    cfg = config_from_args(args)
    seeds = _parse_seeds(args)
    label = (cfg.controller if cfg.controller == "smc" else
             f"{cfg.controller}-{cfg.net or (Path(cfg.model).name if cfg.model else 'lstm')}")
    out = Path(args.out) if args.out else Path("build") / "sweep" / f"{label}-{cfg.level}.parquet"
    if out.suffix != ".parquet":
        raise ValueError(f"--out: expected a .parquet file name, found {str(out)!r}")
    res = run(cfg, seeds, out, plot_path=Path(args.plot) if args.plot else None, workers=args.workers,
              scheduler=args.scheduler, batch=args.batch, fresh=args.fresh, progress=progress)
    if not quiet:
        print(format_table(res, cfg))
        print(f"results: {res['results_file']}  plot: {res['plot']}  ({res['runs_new']} new runs, "
              f"{res['runs_resumed']} resumed, {res['wall_s']:.1f} s)")
    return res


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m tiltctl.sweep", description=__doc__.split("\n\n")[0])
    p.add_argument("--json", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    add_arguments(p)
    args = p.parse_args(argv)
    try:
        res = main_from_args(args)
    except ValueError as e:
        print(f"sweep: error: {e}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(res, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
