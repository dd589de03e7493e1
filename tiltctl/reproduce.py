"""``tiltctl reproduce``: the whole pipeline on its defaults, one Markdown report.

Each stage is a function ``stage(ctx) -> Section``; a stage that fails is reported as failed in the
report (with its error) and the job exits non-zero, so nothing is silently missing.
"""
from __future__ import annotations

import dataclasses
import json
import os
import time
import traceback
from pathlib import Path

import numpy as np

from . import plots, sim, trajectory
from .plant import Challenges
from .smc import SMC


@dataclasses.dataclass
class Context:
    out: Path
    quick: bool
    progress: bool
    results: dict = dataclasses.field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Flight time of the evaluation flights (the paper does not state it)."""
        return 10.0 if self.quick else 100.0


@dataclasses.dataclass
class Section:
    title: str
    markdown: str
    data: dict


def fmt(v, digits=4) -> str:
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(v)
    return f"{v:.{digits}g}"


def table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(c if isinstance(c, str) else fmt(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def stage_mil(ctx: Context) -> Section:
    """The exact-model SMC on the paper's five maneuvers, nominal plant and challenged plant."""
    trajs = [trajectory.maneuver(m) for m in range(1, 6)]
    runs = {}
    for label, ch in (("nominal", Challenges()), ("challenged", Challenges.parse(None, all_on=True))):
        res, wall = sim.simulate(SMC(), trajs, [1] * 5, ctx.duration, ch, log_every=20, progress=ctx.progress)
        runs[label] = (res, wall)
    rows = []
    for i in range(5):
        n, c = runs["nominal"][0][i], runs["challenged"][0][i]
        rows.append([f"{i + 1} ({trajectory.MANEUVER_USAGE[i + 1]})", n.tt_mae, c.tt_mae,
                     "yes" if (n.diverged or c.diverged) else "no", c.max_abs_beta_deg, c.max_w])
    fig = plots.flight_figure([runs["nominal"][0][4].log, runs["challenged"][0][4].log],
                              ["nominal plant", "challenged plant (seed 1)"], ctx.out / "mil_smc_m5.png",
                              "Exact-model SMC on the test trajectory (maneuver 5)")
    md = (f"Flights of {ctx.duration:g} s at 1 kHz from rest at the origin; challenged = all four of the "
          "paper's challenges (MODEL.md decisions), seed 1.\n\n"
          + table(["maneuver", "TT-MAE nominal", "TT-MAE challenged", "diverged", "max abs(beta) deg (ch.)",
                   "max w rad/s (ch.)"], rows)
          + f"\n\n![exact-model SMC]({fig.name})\n")
    data = {label: [r.summary() for r in res] for label, (res, _) in runs.items()}
    data["wall_s"] = {label: wall for label, (_, wall) in runs.items()}
    return Section("Model in the loop: the exact-model SMC", md, data)


STAGES = [stage_mil]


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def run(out: Path, quick: bool = False, progress: bool = True, stages=None) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ctx = Context(out, quick, progress)
    sections, failed = [], []
    t0 = time.perf_counter()
    for stage in stages or STAGES:
        t1 = time.perf_counter()
        name = stage.__name__.removeprefix("stage_")
        if progress:
            print(f"[reproduce] {name} ...", flush=True)
        try:
            sec = stage(ctx)
        except Exception as exc:   # a failed stage is reported, never hidden
            failed.append(name)
            sec = Section(f"Stage '{name}' FAILED", f"```\n{traceback.format_exc()}\n```\n", {"error": str(exc)})
        sec.data["stage_wall_s"] = time.perf_counter() - t1
        ctx.results[name] = sec.data
        sections.append(sec)
    wall = time.perf_counter() - t0
    md = [f"# tiltctl reproduce{' (quick)' if quick else ''}\n",
          "The paper's experiments re-run on this project's model (MODEL.md). Every number below was "
          f"measured by this run (total {wall:.0f} s).\n"]
    for sec in sections:
        md.append(f"## {sec.title}\n\n{sec.markdown}\n")
    _write_atomic(out / "report.md", "\n".join(md))
    _write_atomic(out / "results.json", json.dumps(ctx.results, indent=1, default=_json_default))
    return {"report": str(out / "report.md"), "wall_s": wall, "stages": [s.__name__ for s in stages or STAGES],
            "failed": failed, "exit_status": 1 if failed else 0}


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)
