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

``--grid AXIS=VALUES,...``: a robustness envelope instead of random draws: every cell of a grid over
wind, servo rate and model error flies every seed (tiltctl.app.sweep.grid); a run is then (cell,
seed), the results carry the cell, the summary each cell's divergence rate and TT-MAE, and the plot is
the map (grid_plot).

``--scaling``: instead of a campaign, measure the sweep's throughput with 1 and 2 workers and the
per-run cost against flight duration (see ``scaling``).
"""
from __future__ import annotations

from tiltctl.app.sweep.campaign import run
from tiltctl.app.sweep.grid import cells as grid_cells, paper_cells, parse_grid, summarise_grid
from tiltctl.app.sweep.config import COLUMNS, LEVELS, TIMING_COLUMNS, Config, draw_values, parse_range, validate
from tiltctl.app.sweep.results import format_table, read_results, summarise, write_results
from tiltctl.app.sweep.scaling import scaling

__all__ = ["COLUMNS", "LEVELS", "TIMING_COLUMNS", "Config", "draw_values", "format_table", "grid_cells", "paper_cells",
           "parse_grid", "parse_range", "read_results", "run", "scaling", "summarise", "summarise_grid", "validate",
           "write_results"]
