"""A grid sweep (``tiltctl sweep --grid ...``): the robustness envelope of one controller.

Instead of drawing the challenge values from each seed, a grid fixes them per cell: every cell of the
product of the axes is flown with the same seeds (``--seeds``, ``--seed-start``), so the cells differ
only in the axes' values (the seed still draws the actuation errors and the wind's direction). Axes:

* ``wind``: the wind magnitude as a fraction of the nominal weight m g (the paper: 0.05-0.10);
* ``servo-rate``: the servo slew limit in deg/s (the paper: 150, "0.4 s per 60 deg");
* ``model-error``: a multiple of the paper's parameter errors (m +5 %, J +20 %, kf and km -10 %, CG
  offset 0.06 m): 0 is the exact model, 1 the paper's challenge, 2 twice each error. It is the third
  axis because it is what the learned part of the controller answers for: the SMC's switching gain
  has to dominate the model error (a - a_hat, G - G_hat) on top of the wind, and a PDP's own
  prediction error adds to the plant's mismatch; the wind and the servo rate do not change the model.

An axis is ``NAME=LO:HI:N`` (N evenly spaced values, ends included) or ``NAME=V1,V2,...``; axes are
separated by commas (a value list continues until the next ``NAME=``), or given as repeated --grid.
An axis turns its challenge on. The paper's single challenged condition is wind 0.05-0.10, servo rate
150 deg/s, model error 1 (``PAPER_CONDITION``); ``paper_cells`` picks the grid's cells nearest to it.
"""
from __future__ import annotations

import itertools
import math

import numpy as np

# name -> (row column, unit, lower bound, upper bound, challenge it turns on)
AXES = {
    "wind": ("wind_frac", "fraction of the nominal weight", 0.0, 1.0, "wind"),
    "servo-rate": ("servo_rate_dps", "deg/s", 1e-6, 1e5, "servo-rate"),
    "model-error": ("model_error", "x the paper's parameter errors", 0.0, 5.0, "params"),
}
PAPER_CONDITION = {"wind": (0.05, 0.10), "servo-rate": (150.0, 150.0), "model-error": (1.0, 1.0)}
MAX_CELLS = 10_000


def _axis_values(name: str, text: str) -> tuple:
    col, unit, lo_min, hi_max, _ = AXES[name]
    if ":" in text:
        parts = text.split(":")
        try:
            lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2]) if len(parts) == 3 else None
        except (ValueError, IndexError):
            n = None
        if len(parts) != 3 or n is None:
            raise ValueError(f"--grid: {name}: expected LO:HI:N (two numbers and a count) or V1,V2,..., "
                             f"found {text!r}")
        if n < 1 or (n == 1 and lo != hi):
            raise ValueError(f"--grid: {name}: N must be at least 2 for LO < HI (1 for a single value), found {n}")
        if lo > hi:
            raise ValueError(f"--grid: {name}: the lower end {lo:g} is above the upper end {hi:g}")
        values = [lo] if n == 1 else [float(v) for v in np.linspace(lo, hi, n)]
    else:
        try:
            values = [float(v) for v in text.split(",") if v.strip()]
        except ValueError:
            values = []
        if not values:
            raise ValueError(f"--grid: {name}: expected LO:HI:N or a list of numbers, found {text!r}")
    if not all(math.isfinite(v) and lo_min <= v <= hi_max for v in values):
        raise ValueError(f"--grid: {name}: values must be finite and lie in [{lo_min:g}, {hi_max:g}] ({unit}), "
                         f"found {text!r}")
    if len(set(values)) != len(values):
        raise ValueError(f"--grid: {name}: values must differ, found {text!r}")
    return tuple(sorted(values))


def parse_grid(texts) -> tuple | None:
    """--grid texts (one or several) -> ((axis, (values...)), ...) in the order given; None for none."""
    if not texts:
        return None
    if isinstance(texts, str):
        texts = [texts]
    raw: list[list] = []
    for text in texts:
        for token in str(text).split(","):
            token = token.strip()
            if "=" in token:
                name, value = token.split("=", 1)
                raw.append([name.strip(), [value.strip()]])
            elif token and raw:
                raw[-1][1].append(token)
            elif token:
                raise ValueError(f"--grid: expected NAME=VALUES (axes {', '.join(AXES)}), found {token!r}")
    if not raw:
        raise ValueError(f"--grid: expected NAME=VALUES (axes {', '.join(AXES)}), found {texts!r}")
    axes, seen = [], set()
    for name, values in raw:
        if name not in AXES:
            raise ValueError(f"--grid: unknown axis {name!r}; expected {', '.join(AXES)}")
        if name in seen:
            raise ValueError(f"--grid: axis {name!r} given twice")
        seen.add(name)
        axes.append((name, _axis_values(name, ",".join(values))))
    n = math.prod(len(v) for _, v in axes)
    if n > MAX_CELLS:
        raise ValueError(f"--grid: {n} cells; at most {MAX_CELLS} (a coarser grid, or several sweeps)")
    return tuple(axes)


def challenges_of(grid) -> set:
    return {AXES[name][4] for name, _ in grid or ()}


def cells(grid) -> list[dict]:
    """The cells in order (the first axis varies slowest): {row column: value} per cell."""
    names = [name for name, _ in grid]
    return [{AXES[n][0]: v for n, v in zip(names, combo)} for combo in itertools.product(*(v for _, v in grid))]


def paper_cells(grid) -> list[int]:
    """The cells nearest to the paper's condition: on each axis the values inside its range, or
    the nearest one to the range's middle when none is."""
    picks = []
    for name, values in grid:
        lo, hi = PAPER_CONDITION[name]
        inside = [v for v in values if lo - 1e-12 <= v <= hi + 1e-12]
        picks.append(inside or [min(values, key=lambda v: abs(v - (lo + hi) / 2))])
    keep = set(itertools.product(*picks))
    return [i for i, combo in enumerate(itertools.product(*(v for _, v in grid))) if combo in keep]


def summarise_grid(rows: list[dict], grid) -> dict:
    """Per cell: runs, diverged, divergence rate and the TT-MAE of the flights that did not diverge
    (median, p95; None when every flight diverged: a diverged flight's TT-MAE covers only the part
    flown, so it would flatter the cell). ``safe_cells``: the cells where nothing diverged."""
    out = []
    for i, values in enumerate(cells(grid)):
        rs = [r for r in rows if r.get("cell") == i]
        tt = np.array([r["tt_mae"] for r in rs if not r["diverged"]], dtype=float)
        div = sum(bool(r["diverged"]) for r in rs)
        out.append({"cell": i, **values, "runs": len(rs), "diverged": div,
                    "diverged_rate": div / len(rs) if rs else None,
                    "tt_mae_median": float(np.median(tt)) if tt.size else None,
                    "tt_mae_p95": float(np.percentile(tt, 95)) if tt.size else None})
    flown = [c for c in out if c["runs"]]
    paper = paper_cells(grid)
    return {"axes": [[name, list(v)] for name, v in grid], "cells": out,
            "safe_cells": [c["cell"] for c in flown if c["diverged"] == 0],
            "safe_fraction": (sum(c["diverged"] == 0 for c in flown) / len(flown)) if flown else None,
            "paper_cells": paper,
            "paper_diverged": sum(out[i]["diverged"] for i in paper),
            "paper_runs": sum(out[i]["runs"] for i in paper)}


def format_grid(g: dict) -> str:
    """The per-cell table (console and report)."""
    names = [name for name, _ in g["axes"]]
    cols = [AXES[n][0] for n in names]
    lines = ["| " + " | ".join(names) + " | runs | diverged | TT-MAE median (not diverged) | paper's condition |",
             "|" + "---|" * (len(names) + 4)]
    for c in g["cells"]:
        tt = "-" if c["tt_mae_median"] is None else f"{c['tt_mae_median']:.4f}"
        lines.append("| " + " | ".join(f"{c[k]:g}" for k in cols) + f" | {c['runs']} | {c['diverged']} | {tt} | "
                     + ("yes" if c["cell"] in g["paper_cells"] else "") + " |")
    return "\n".join(lines)
