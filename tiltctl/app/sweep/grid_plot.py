"""The map of a grid sweep: heat maps of divergence rate and TT-MAE, one per controller and metric
(and per value of a third axis), the cells where nothing diverged outlined in green, the paper's
single challenged condition outlined in black."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from tiltctl.app.sweep.grid import AXES
from tiltctl.common.fileio import replacing

LABELS = {"wind": "wind / weight", "servo-rate": "servo rate (deg/s)", "model-error": "model error (x paper's)"}


def layout(axes: list) -> tuple:
    """(x axis, y axis or None, panel axis or None): wind along x and servo rate along y when present."""
    names = [name for name, _ in axes]
    x = "wind" if "wind" in names else names[0]
    rest = [n for n in names if n != x]
    y = "servo-rate" if "servo-rate" in rest else (rest[0] if rest else None)
    rest = [n for n in rest if n != y]
    return x, y, (rest[0] if rest else None)


def plot_grid(summaries: dict, path: Path, title: str) -> Path:
    """summaries: {controller label: summarise_grid(...)}, all of the same grid."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle
    first = next(iter(summaries.values()))
    axes = [(name, list(v)) for name, v in first["axes"]]
    values = dict(axes)
    xn, yn, pn = layout(axes)
    xs, ys = values[xn], values[yn] if yn else [None]
    panels = values[pn] if pn else [None]
    rows = [(label, metric) for label in summaries for metric in ("diverged_rate", "tt_mae_median")]
    fig, axs = plt.subplots(len(rows), len(panels), figsize=(max(3.6 * len(panels), 6.0) + 1.2, 2.9 * len(rows) + 0.8),
                            squeeze=False)
    tt_all = [c["tt_mae_median"] for g in summaries.values() for c in g["cells"] if c["tt_mae_median"] is not None]
    tt_lo, tt_hi = (min(tt_all), max(tt_all)) if tt_all else (1e-3, 1.0)
    norm_tt = matplotlib.colors.LogNorm(vmin=tt_lo, vmax=max(tt_hi, tt_lo * 1.01))
    for r, (label, metric) in enumerate(rows):
        g = summaries[label]
        paper = set(g["paper_cells"])
        for p, pv in enumerate(panels):
            ax = axs[r, p]
            grid = np.full((len(ys), len(xs)), np.nan)
            cells = {}
            for c in g["cells"]:
                if pn and c[AXES[pn][0]] != pv:
                    continue
                i = ys.index(c[AXES[yn][0]]) if yn else 0
                j = xs.index(c[AXES[xn][0]])
                cells[(i, j)] = c
                v = c[metric]
                grid[i, j] = np.nan if v is None else v
            if metric == "diverged_rate":
                im = ax.imshow(grid, origin="lower", cmap="Reds", vmin=0.0, vmax=1.0, aspect="auto")
            else:
                im = ax.imshow(np.ma.masked_invalid(grid), origin="lower", cmap="viridis", norm=norm_tt, aspect="auto")
            for (i, j), c in cells.items():
                if metric == "diverged_rate":
                    text = f"{c['diverged']}/{c['runs']}"
                else:
                    text = "-" if c["tt_mae_median"] is None else f"{c['tt_mae_median']:.3g}"
                ax.text(j, i, text, ha="center", va="center", fontsize=7,
                        color="w" if (metric == "diverged_rate" and (c["diverged_rate"] or 0) > 0.5) else "k")
                if c["runs"] and c["diverged"] == 0:
                    ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="tab:green", lw=1.6))
                if c["cell"] in paper:
                    ax.add_patch(Rectangle((j - 0.45, i - 0.45), 0.9, 0.9, fill=False, ec="k", lw=2.0, ls="--"))
            ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs], fontsize=7)
            ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys] if yn else [""], fontsize=7)
            ax.set_xlabel(LABELS[xn], fontsize=8)
            if p == 0:
                ax.set_ylabel(f"{label}\n{LABELS[yn] if yn else ''}", fontsize=8)
            head = "diverged" if metric == "diverged_rate" else "TT-MAE median (not diverged)"
            ax.set_title(head + (f", {LABELS[pn]} {pv:g}" if pn else ""), fontsize=8)
            fig.colorbar(im, ax=ax, fraction=0.046, pad=0.03)
    fig.suptitle(f"{title}\ngreen: no flight diverged; dashed black: the paper's challenged condition\n"
                 "(wind 0.05-0.10 of the weight, 150 deg/s, model error 1)", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.7 / fig.get_figheight()))
    path = Path(path)
    with replacing(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)
    return path
