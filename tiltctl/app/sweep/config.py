"""What a sweep flies: the campaign's settings (``Config``), the per-run values drawn from the seed,
and the spec a worker receives (settings plus the model's files and the exported C, as bytes)."""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from tiltctl.common.paths import build_path

DT = 1e-3
SWEEP_STREAM = 0x5357        # the second entropy word of the sweep's own random stream
CHECKPOINT_S = 2.0
LEVELS = ("mil", "sil")
SWEEP_CONTROLLERS = ("smc", "neural-smc", "direct")
RANGES = {   # name -> (flag, unit, lower bound, upper bound)
    "wind": ("--wind", "fraction of the nominal weight", 0.0, 1.0),
    "servo_rate": ("--servo-rate", "deg/s", 1e-6, 1e5),
}
COLUMNS = ("seed", "cell", "level", "controller", "maneuver", "duration_s", "challenges", "wind_frac",
           "servo_rate_dps", "model_error", "tt_mae", "tt_mae_axes", "diverged", "t_diverge", "steps", "wall_s",
           "task_wall_s", "task_cpu_s", "task_runs", "worker")
TIMING_COLUMNS = ("wall_s", "task_wall_s", "task_cpu_s", "worker")   # the only columns that differ between repeats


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
    grid: tuple | None = None        # ((axis, (values...)), ...): tiltctl.app.sweep.grid
    vehicle: dict | None = None      # the vehicle every flight flies (tiltctl.vehicle.vehicles.Vehicle.record()); None: nominal
    allocation: str | None = None    # the SMC's slew-aware allocation (tiltctl.control.smc.ALLOCATIONS) or "paper" (the
                                     # paper's law, slew_dps 0); None: the default law
    slew: float | str | None = None  # the servo rate the SMC's law plans with (deg/s, 0 the paper's law), or "matched":
                                     # each flight's own servo (its cell's or draw's rate; no servo challenge: ideal, 0);
                                     # None: the default (smc.SLEW_DPS)

    def key(self) -> dict:
        d = dataclasses.asdict(self)
        d["model_sha256"] = _model_hash(self)
        d.pop("model")
        if d["grid"] is None:        # a seed sweep's settings as before grids existed: old files resume
            d.pop("grid")
        if d["vehicle"] is None:     # likewise before vehicles
            d.pop("vehicle")
        if d["allocation"] is None:  # and before the allocation could be chosen
            d.pop("allocation")
        if d["slew"] is None:        # and before the law's servo rate could be
            d.pop("slew")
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
    from tiltctl.app import controllers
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
    from tiltctl.learning.modeldir import read_meta
    kind = "pdp" if cfg.controller == "neural-smc" else "direct"
    try:
        meta = read_meta(d, kind)
    except ValueError as e:
        raise ValueError(f"--model: {e}") from e
    if cfg.net and meta.get("arch") != cfg.net:
        raise ValueError(f"--model: {d} holds a {meta.get('arch')} model, not the --net {cfg.net} asked for")
    return files


def validate(cfg: Config) -> None:
    from tiltctl.vehicle.plant import CHALLENGES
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
    if cfg.allocation is not None:
        from tiltctl.control.smc import ALLOCATIONS
        if cfg.allocation not in (*ALLOCATIONS, "paper"):
            raise ValueError(f"allocation: expected one of {', '.join(ALLOCATIONS)} or paper, found {cfg.allocation!r}")
        if cfg.level != "mil" or cfg.controller == "direct":
            raise ValueError("allocation: the SMC's allocation at --level mil (smc or neural-smc)")
    if cfg.slew is not None:
        from tiltctl.control.smc import SLEW_MATCHED
        if cfg.slew != SLEW_MATCHED and not (isinstance(cfg.slew, (int, float)) and math.isfinite(cfg.slew)
                                          and cfg.slew >= 0):
            raise ValueError(f"--slew: expected the law's servo rate in deg/s (a number >= 0; 0 the paper's law) "
                             f"or matched, found {cfg.slew!r}")
        if cfg.level != "mil" or cfg.controller == "direct":
            raise ValueError("--slew: the SMC's law at --level mil (smc or neural-smc); at sil the export's "
                             "slew_dps is compiled in (tiltctl export --gains)")
        if cfg.allocation == "paper":
            raise ValueError("--slew: not with the paper's allocation (it plans with no servo rate)")
    if cfg.maneuver not in (1, 2, 3, 4, 5):
        raise ValueError(f"--maneuver: expected 1..5, found {cfg.maneuver!r}")
    if not (cfg.duration > 0 and math.isfinite(cfg.duration)):
        raise ValueError(f"--duration: expected a positive number of seconds, found {cfg.duration!r}")
    for c in cfg.challenges:
        if c not in CHALLENGES:
            raise ValueError(f"--challenge: unknown challenge {c!r}; expected a comma-separated list of "
                             f"{', '.join(CHALLENGES)} (or all, none)")
    if cfg.grid is not None:
        from tiltctl.app.sweep.grid import AXES
        names = [name for name, _ in cfg.grid]
        for flag, name, rng in (("--wind", "wind", cfg.wind), ("--servo-rate", "servo-rate", cfg.servo_rate)):
            if rng is not None and name in names:
                raise ValueError(f"--grid: the axis {name} and {flag} both set it; give one of them")
        off = [name for name in names if AXES[name][4] not in cfg.challenges]
        if off:
            raise ValueError(f"--grid: the axis {off[0]} needs its challenge {AXES[off[0]][4]!r} on")


def materialise(kind: str, files: dict) -> Path:
    """Write shipped files (name -> bytes) once per content into build/sweep/<kind>/<hash>/."""
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode())
        h.update(files[name])
    root = build_path("sweep", kind)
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


def base_spec(cfg: Config) -> dict:
    """Everything a worker needs (model weights and exported C as bytes), seeds left out."""
    validate(cfg)
    spec = {"level": cfg.level, "controller": cfg.controller, "net": cfg.net, "maneuver": int(cfg.maneuver),
            "duration": float(cfg.duration), "challenges": list(cfg.challenges), "wind": cfg.wind,
            "servo_rate": cfg.servo_rate, "actuation_mode": cfg.actuation_mode,
            "grid": None if cfg.grid is None else [[name, list(v)] for name, v in cfg.grid],
            "vehicle": cfg.vehicle}
    if cfg.allocation is not None:
        spec["allocation"] = cfg.allocation
    if cfg.slew is not None:
        spec["slew"] = cfg.slew if isinstance(cfg.slew, str) else float(cfg.slew)     # SLEW_MATCHED (validated)
    spec["label"] = cfg.controller if cfg.controller == "smc" else f"{cfg.controller}-{cfg.net or 'lstm'}"
    if cfg.controller != "smc":
        spec["model_files"] = _model_files(cfg)
        spec["model_sha256"] = _model_hash(cfg)
        arch = json.loads(spec["model_files"]["model.json"]).get("arch")
        spec["net"] = cfg.net or arch
        spec["label"] = f"{cfg.controller}-{spec['net']}"
    if cfg.level == "sil":
        from tiltctl.app.export import export
        with tempfile.TemporaryDirectory(prefix="tiltctl-sweep-gen-") as tmp:
            if cfg.controller == "smc":
                export(None, tmp, exact=True)
            else:
                export(materialise("models", spec["model_files"]), tmp)
            files = {str(p.relative_to(tmp)): p.read_bytes() for p in sorted(Path(tmp).rglob("*"))
                     if p.is_file() and p.suffix in (".c", ".h")}
        spec["gen_files"] = files
        spec["gen_sha256"] = hashlib.sha256(b"".join(k.encode() + v for k, v in sorted(files.items()))).hexdigest()
    return spec


def chunks(seeds, size: int):
    seeds = list(seeds)
    return [seeds[i:i + size] for i in range(0, len(seeds), max(1, size))]
