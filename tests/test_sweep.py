"""The robustness sweep: local process pool, Dask cluster (same rows), resume, bad input."""
from __future__ import annotations

import json

import pyarrow.parquet as pq
import pytest

from tiltctl.app import sweep

SEEDS = [1, 2, 3, 4]
CFG = sweep.Config(level="mil", controller="smc", duration=1.0, wind=(0.0, 0.2), servo_rate=(50.0, 600.0))


def _strip(rows):
    return sorted(({k: v for k, v in r.items() if k not in sweep.TIMING_COLUMNS} for r in rows),
                  key=lambda r: r["seed"])


@pytest.fixture(scope="module")
def pool_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "pool.parquet"
    res = sweep.run(CFG, SEEDS, out, workers=2, batch=2, progress=False)
    return out, res


def test_process_pool_sweep(pool_run):
    out, res = pool_run
    assert res["runs"] == 4 and res["runs_new"] == 4 and res["complete"]
    rows = pq.read_table(out).to_pylist()
    assert [r["seed"] for r in rows] == SEEDS
    for r in rows:
        assert set(sweep.COLUMNS) <= set(r)
        assert 0.0 <= r["wind_frac"] <= 0.2 and 50.0 <= r["servo_rate_dps"] <= 600.0
        assert len(r["tt_mae_axes"]) == 6 and r["tt_mae"] > 0 and r["steps"] == 1000
        assert r["diverged"] is False and r["t_diverge"] is None
    # the per-run values come from the seed alone
    assert rows[0]["wind_frac"] == sweep.draw_values(1, (0.0, 0.2), (50.0, 600.0))["wind_frac"]
    for k in ("tt_mae_median", "tt_mae_p95", "tt_mae_worst", "diverged_rate", "results_file", "plot", "wall_s"):
        assert k in res
    assert res["tt_mae_worst"] == max(r["tt_mae"] for r in rows)
    assert res["diverged_rate"] == 0.0
    assert res["plot"].endswith(".png")


def test_dask_cluster_gives_identical_rows(pool_run, tmp_path):
    distributed = pytest.importorskip("distributed")
    out, _ = pool_run
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        res = sweep.run(CFG, SEEDS, tmp_path / "dask.parquet", scheduler=cluster.scheduler_address,
                        batch=2, progress=False)
    assert res["executor"].startswith("dask") and res["runs_new"] == 4
    assert _strip(pq.read_table(tmp_path / "dask.parquet").to_pylist()) == _strip(pq.read_table(out).to_pylist())


def test_resume_runs_only_the_missing(pool_run, tmp_path):
    import shutil
    out, _ = pool_run
    f = tmp_path / "resume.parquet"
    shutil.copy(out, f)
    t = pq.read_table(f)
    meta = t.schema.metadata
    keep = [r for r in t.to_pylist() if r["seed"] in (1, 3)]
    sweep.write_results(f, keep, json.loads(meta[b"tiltctl.sweep"]))   # as a crash would leave it
    (tmp_path / ".resume.parquet.tmp999").write_bytes(b"half a parquet")      # a torn temporary file
    res = sweep.run(CFG, SEEDS, f, workers=1, batch=2, progress=False)
    assert res["runs_resumed"] == 2 and res["runs_new"] == 2 and res["tasks"] == 1 and res["complete"]
    assert _strip(pq.read_table(f).to_pylist()) == _strip(pq.read_table(out).to_pylist())
    # complete: nothing left to do
    again = sweep.run(CFG, SEEDS, f, workers=1, progress=False)
    assert again["runs_new"] == 0 and again["tasks"] == 0 and again["runs_resumed"] == 4


def test_interrupted_sweep_keeps_completed_tasks(tmp_path):
    f = tmp_path / "stop.parquet"
    cfg = sweep.Config(duration=0.3, challenges=("wind",))
    first = sweep.run(cfg, [1, 2, 3, 4], f, workers=1, batch=1, progress=False, stop_after=2)
    assert first["runs_new"] == 2 and not first["complete"]
    assert len(pq.read_table(f)) == 2
    second = sweep.run(cfg, [1, 2, 3, 4], f, workers=1, batch=1, progress=False)
    assert second["runs_new"] == 2 and second["runs_resumed"] == 2 and second["complete"]


def test_resume_refuses_other_settings(pool_run, tmp_path):
    import shutil
    out, _ = pool_run
    shutil.copy(out, tmp_path / "x.parquet")
    with pytest.raises(ValueError, match="--out: .*other settings.*duration"):
        sweep.run(sweep.Config(duration=2.0, wind=(0.0, 0.2), servo_rate=(50.0, 600.0)), SEEDS,
                  tmp_path / "x.parquet", workers=1, progress=False)


@pytest.mark.parametrize("flag,text", [("--wind", "0-0.2"), ("--wind", "0.3:0.1"), ("--wind", "a:b"),
                                       ("--wind", "0:2"), ("--servo-rate", "50:600:700"),
                                       ("--servo-rate", "-5:10"), ("--servo-rate", "nan:1")])
def test_bad_range_syntax(flag, text, capsys):
    from tiltctl.app import cli
    assert cli.main(["sweep", f"{flag}={text}"]) == 2
    assert flag in capsys.readouterr().err


@pytest.mark.parametrize("argv,flag", [(["--controller", "pid"], "--controller"),
                                       (["--level", "pil"], "--level"),
                                       (["--controller", "neural-smc", "--model", "/nonexistent"], "--model"),
                                       (["--challenge", "gusts"], "--challenge"),
                                       (["--seeds", "0"], "--seeds"),
                                       (["--out", "x.csv"], "--out"),
                                       (["--scheduler", "localhost:8786"], "--scheduler"),
                                       (["--slew", "fast"], "--slew"), (["--slew", "-1"], "--slew"),
                                       (["--slew", "matched", "--level", "sil"], "--slew")])
def test_bad_input_names_the_flag(argv, flag, tmp_path, capsys):
    from tiltctl.app import cli
    assert cli.main(["sweep", *argv, *([] if "--out" in argv else ["--out", str(tmp_path / "r.parquet")])]) == 2
    assert flag in capsys.readouterr().err


def test_range_parsing():
    assert sweep.parse_range("0:0.2", "wind") == (0.0, 0.2)
    assert sweep.parse_range("0.1", "wind") == (0.1, 0.1)
    assert sweep.parse_range(None, "servo_rate") is None
    v = sweep.draw_values(7, None, (50.0, 600.0))
    assert v["wind_frac"] is None and 50.0 <= v["servo_rate_dps"] <= 600.0
    # turning the wind range on does not change the servo rate drawn for the same seed
    assert sweep.draw_values(7, (0.0, 0.2), (50.0, 600.0))["servo_rate_dps"] == v["servo_rate_dps"]


def test_resume_refuses_a_foreign_parquet(tmp_path):
    import pyarrow as pa
    f = tmp_path / "foreign.parquet"
    pq.write_table(pa.table({"seed": [1, 2]}), f)
    with pytest.raises(ValueError, match="--out: .*not a tiltctl sweep results file"):
        sweep.run(CFG, SEEDS, f, workers=1, progress=False)


# --- grid sweeps (the robustness envelope) -------------------------------------------------------
GRID = sweep.parse_grid("wind=0:0.2:2,servo-rate=150,600,model-error=0,1")
GRID_CFG = sweep.Config(level="mil", controller="smc", duration=0.5, grid=GRID)


def test_grid_parsing():
    assert GRID == (("wind", (0.0, 0.2)), ("servo-rate", (150.0, 600.0)), ("model-error", (0.0, 1.0)))
    assert sweep.parse_grid(["wind=0.1", "servo-rate=50:600:3"]) == (("wind", (0.1,)),
                                                                    ("servo-rate", (50.0, 325.0, 600.0)))
    assert len(sweep.grid_cells(GRID)) == 8 and sweep.grid_cells(GRID)[1] == {
        "wind_frac": 0.0, "servo_rate_dps": 150.0, "model_error": 1.0}
    # the paper's condition: wind inside 0.05-0.10 (none here: the nearest, 0.0), 150 deg/s, model error 1
    assert sweep.paper_cells(GRID) == [1]
    assert sweep.paper_cells(sweep.parse_grid("wind=0,0.05,0.1,0.2")) == [1, 2]


@pytest.mark.parametrize("text", ["gust=0:1:3", "wind", "wind=0:0.2", "wind=0.2:0:3", "wind=0:2:3", "wind=a,b",
                                  "servo-rate=0,100", "wind=0.1,0.1", "wind=0:0.1:1", "model-error=-1",
                                  "wind=0.1,wind=0.2", "0.1,wind=0.2"])
def test_bad_grid_names_the_flag(text, tmp_path, capsys):
    from tiltctl.app import cli
    assert cli.main(["sweep", "--grid", text, "--out", str(tmp_path / "g.parquet")]) == 2
    assert "--grid" in capsys.readouterr().err


def test_grid_conflicts_are_bad_input(tmp_path, capsys):
    from tiltctl.app import cli
    assert cli.main(["sweep", "--grid", "wind=0,0.1", "--wind", "0:0.2", "--out", str(tmp_path / "g.parquet")]) == 2
    assert "--grid" in capsys.readouterr().err


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("grid") / "grid.parquet"
    res = sweep.run(GRID_CFG, [1, 2], out, workers=2, batch=5, progress=False)
    return out, res


def test_grid_flies_every_cell_with_every_seed(grid_run):
    out, res = grid_run
    rows = pq.read_table(out).to_pylist()
    assert sorted((r["cell"], r["seed"]) for r in rows) == [(c, s) for c in range(8) for s in (1, 2)]
    cells = sweep.grid_cells(GRID)
    for r in rows:
        for k, v in cells[r["cell"]].items():
            assert r[k] == v
        assert r["challenges"] == "motor-lag,servo-rate,actuation-error,params,wind"
    g = res["grid"]
    assert [c["runs"] for c in g["cells"]] == [2] * 8
    assert sum(c["diverged"] for c in g["cells"]) == sum(r["diverged"] for r in rows)
    assert g["safe_cells"] == [c["cell"] for c in g["cells"] if c["diverged"] == 0]
    assert res["plot"].endswith(".png")
    # the same seed in two cells differs only by the cells' values: wind 0 and 0.2 give other flights
    by = {(r["cell"], r["seed"]): r["tt_mae"] for r in rows}
    assert by[(0, 1)] != by[(4, 1)]


def test_grid_resumes_only_the_missing_cells(grid_run, tmp_path):
    out, _ = grid_run
    t = pq.read_table(out)
    keep = [r for r in t.to_pylist() if r["cell"] < 5]
    f = tmp_path / "g.parquet"
    sweep.write_results(f, keep, json.loads(t.schema.metadata[b"tiltctl.sweep"]))
    res = sweep.run(GRID_CFG, [1, 2], f, workers=1, batch=20, progress=False, make_plot=False)
    assert res["runs_resumed"] == 10 and res["runs_new"] == 6 and res["complete"]
    # the same flights whatever the batching (task_runs: the task's size, not the flight)
    def same(rows):
        return sorted(({k: v for k, v in r.items() if k != "task_runs"} for r in _strip(rows)),
                      key=lambda r: (r["cell"], r["seed"]))
    assert same(pq.read_table(f).to_pylist()) == same(t.to_pylist())


def test_model_error_scales_the_papers_parameter_errors():
    """model error 0 with the params challenge on flies the exact parameters (as params off does),
    1 the paper's challenged ones."""
    from tiltctl.app.sweep.config import base_spec
    from tiltctl.app.sweep.flights import run_batch
    base = {**base_spec(sweep.Config(duration=0.5, challenges=("params",))), "seeds": [3]}
    off = run_batch({**base_spec(sweep.Config(duration=0.5, challenges=())), "seeds": [3]})[0]
    paper = run_batch(base)[0]
    gspec = base_spec(sweep.Config(duration=0.5, challenges=("params",), grid=sweep.parse_grid("model-error=0,1,2")))
    g = {c: run_batch({**gspec, "seeds": [3], "runs": [[c, 3]]})[0] for c in range(3)}
    assert g[0]["tt_mae"] == off["tt_mae"] and g[0]["model_error"] == 0.0
    assert g[1]["tt_mae"] == pytest.approx(paper["tt_mae"], rel=1e-9) and paper["model_error"] == 1.0
    assert g[2]["tt_mae"] != pytest.approx(g[1]["tt_mae"], rel=1e-3)


def test_grid_command_prints_the_map_and_exits_0(tmp_path, capsys):
    from tiltctl.app import cli
    out = tmp_path / "g.parquet"
    assert cli.main(["sweep", "--grid", "wind=0,0.1", "--grid", "servo-rate=150", "--seeds", "1", "--duration", "0.3",
                     "--workers", "1", "--out", str(out), "--json", "--no-progress"]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    g = doc["grid"]
    assert g["axes"] == [["wind", [0.0, 0.1]], ["servo-rate", [150.0]]] and len(g["cells"]) == 2
    assert g["paper_cells"] == [1] and doc["runs"] == 2 and out.with_suffix(".png").stat().st_size > 5_000


def test_a_law_told_its_servo_holds_where_the_default_diverges():
    """--slew matched: each flight's law plans with that flight's own servo rate. On 50 deg/s servos
    (a third of the 150 the default law assumes), wind 5 % of the weight and the paper's parameter
    errors, the default law diverges on both seeds, the matched one on neither; each flight of a mixed
    batch gets its own law (a 50 and a 600 deg/s cell flown in one task give what each flies alone)."""
    from tiltctl.app.sweep.config import base_spec
    from tiltctl.app.sweep.flights import run_batch
    grid = sweep.parse_grid("wind=0.05,servo-rate=50,600,model-error=1")
    runs = [[0, 1], [0, 2], [1, 1]]
    default = run_batch({**base_spec(sweep.Config(duration=10.0, grid=grid)), "runs": runs})
    matched_spec = base_spec(sweep.Config(duration=10.0, grid=grid, slew="matched"))
    matched = run_batch({**matched_spec, "runs": runs})
    assert [r["diverged"] for r in default[:2]] == [True, True]
    assert [r["diverged"] for r in matched] == [False, False, False]
    told = run_batch({**base_spec(sweep.Config(duration=10.0, grid=grid, slew=600.0)), "runs": [[1, 1]]})[0]
    alone = run_batch({**matched_spec, "runs": [[0, 1]]})[0]
    assert matched[2]["tt_mae"] == told["tt_mae"] and matched[0]["tt_mae"] == alone["tt_mae"]
