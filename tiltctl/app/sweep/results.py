"""A sweep's results: one parquet row per run (written atomically, resumable) and their summary."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tiltctl.app.sweep.config import COLUMNS, Config
from tiltctl.common.fileio import replacing

def _table(rows: list[dict], meta: dict):
    import pyarrow as pa
    schema = pa.schema([("seed", pa.int64()), ("cell", pa.int64()), ("level", pa.string()), ("controller", pa.string()),
                        ("maneuver", pa.int64()), ("duration_s", pa.float64()), ("challenges", pa.string()),
                        ("wind_frac", pa.float64()), ("servo_rate_dps", pa.float64()), ("model_error", pa.float64()),
                        ("tt_mae", pa.float64()),
                        ("tt_mae_axes", pa.list_(pa.float64())), ("diverged", pa.bool_()),
                        ("t_diverge", pa.float64()), ("steps", pa.int64()), ("wall_s", pa.float64()),
                        ("task_wall_s", pa.float64()), ("task_cpu_s", pa.float64()), ("task_runs", pa.int64()),
                        ("worker", pa.string())],
                       metadata={b"tiltctl.sweep": json.dumps(meta, sort_keys=True).encode()})
    rows = sorted(rows, key=lambda r: (-1 if r.get("cell") is None else r["cell"], r["seed"]))
    return pa.Table.from_pylist([{c: r.get(c) for c in COLUMNS} for r in rows], schema=schema)


def write_results(path: Path, rows: list[dict], meta: dict) -> None:
    """Atomic: a temporary parquet beside ``path``, then a rename."""
    import pyarrow.parquet as pq
    with replacing(path) as tmp:
        pq.write_table(_table(rows, meta), tmp)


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
