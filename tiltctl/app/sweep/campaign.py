"""A sweep campaign: dispatch the tasks, checkpoint the rows, resume an interrupted file, summarise."""
from __future__ import annotations

import time
from pathlib import Path

from tiltctl.app.sweep.config import Config, base_spec, chunks
from tiltctl.app.sweep.executors import make_executor
from tiltctl.app.sweep.flights import run_batch
from tiltctl.app.sweep.grid import cells as grid_cells, summarise_grid
from tiltctl.app.sweep.grid_plot import plot_grid
from tiltctl.app.sweep.plot import plot
from tiltctl.app.sweep.config import CHECKPOINT_S

GRID_BATCH = 50      # runs per MIL task of a grid: the batched simulation's cost per flight flattens there
from tiltctl.app.sweep.results import read_results, summarise, write_results

def run(cfg: Config, seeds, out: Path, *, plot_path: Path | None = None, workers: int | None = None,
        scheduler: str | None = None, batch: int | None = None, fresh: bool = False,
        progress: bool = True, executor=None, stop_after: int | None = None, make_plot: bool = True) -> dict:
    """Run (or resume) a campaign; returns the summary dict (``main_from_args`` keys).

    ``executor``: an already made executor (``make_executor``) to reuse (kept open);
    ``stop_after``: stop after that many completed tasks (what an interruption leaves, for tests);
    ``make_plot``: False skips the figure (``plot`` is then None)."""
    from tiltctl.common.progress import bar as progress_bar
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
    # A run is (cell, seed): every grid cell flies every seed; a seed sweep has the one cell None.
    keys = [(c, s) for c in range(len(grid_cells(cfg.grid))) for s in seeds] if cfg.grid else [(None, s) for s in seeds]
    wanted = set(keys)

    def key(r):
        return (r.get("cell"), r["seed"])
    done = {key(r) for r in rows}
    todo = [k for k in keys if k not in done]
    batch = batch or ((GRID_BATCH if cfg.grid else 10) if cfg.level == "mil" else 2)
    tasks = chunks(todo, batch)
    own = executor is None
    ex = executor
    new_rows = 0
    completed = 0
    if tasks:
        ex = ex or make_executor(workers, scheduler)
        bar = progress_bar(total=len(keys), desc="sweep", unit="run", enabled=progress, initial=len(keys) - len(todo))
        futures = [ex.submit(run_batch, {**spec0, "seeds": [s for _, s in c], "runs": [list(k) for k in c]})
                   for c in tasks]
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
    selected = [r for r in rows if key(r) in wanted]
    summ = summarise(selected)
    title = (f"{spec0['label']} at {cfg.level.upper()}, maneuver {cfg.maneuver}, {cfg.duration:g} s")
    png = None
    if cfg.grid:
        summ["grid"] = summarise_grid(selected, cfg.grid)
        if selected and make_plot:
            png = plot_grid({spec0["label"]: summ["grid"]}, plot_path or out.with_suffix(".png"),
                            f"{title}, {len(seeds)} seed(s) per cell")
    elif selected and make_plot:
        png = plot(selected, plot_path or out.with_suffix(".png"), title)
    wall = time.perf_counter() - t0
    summ.update({"results_file": str(out), "plot": None if png is None else str(png), "wall_s": wall,
                 "runs_new": new_rows, "runs_resumed": len(keys) - len(todo), "tasks": len(tasks),
                 "complete": len(selected) == len(keys), "level": cfg.level, "controller": spec0["label"],
                 "settings": meta,
                 "runs_per_s": new_rows / wall if new_rows else None,
                 "executor": ("dask " + scheduler) if scheduler else
                             (f"local process pool ({ex.workers} workers)" if ex is not None else None)})
    return summ
