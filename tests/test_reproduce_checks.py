"""`tiltctl reproduce`'s verdict from its checks, without running the stages: a check record, and the
exit status of a run whose stages report chosen checks (the stages' scheduler and the report writer
replaced; the real run is tests/test_reproduce.py)."""
from __future__ import annotations

import pytest

from tiltctl.app import reproduce
from tiltctl.app.reproduce_context import check


def test_a_check_holds_only_when_ok_unless_it_does_not_apply():
    assert check("a", True, "d") == {"name": "a", "ok": True, "applies": True, "detail": "d"}
    assert check("a", False) == {"name": "a", "ok": False, "applies": True, "detail": ""}
    assert check("a", 0)["ok"] is False and check("a", [1])["ok"] is True      # any truth value, as a bool
    assert check("a", False, applies=False) == {"name": "a", "ok": True, "applies": False, "detail": ""}
    assert check("a", True, applies=False)["ok"] is True


@pytest.mark.parametrize("results, failed, failed_checks", [
    ({"mil": {"checks": [check("x", True)]}, "data": {"checks": []}}, [], []),
    ({"mil": {"checks": [check("x", True), check("y", False)]}, "data": {}}, [], ["y"]),
    ({"mil": {"checks": [check("x", False, applies=False)]}, "data": {"error": "boom"}}, ["data"], []),
    ({"mil": {"checks": [check("x", False)]}, "data": {"checks": [check("z", False)]}}, [], ["x", "z"]),
])
def test_the_run_fails_on_a_failed_stage_or_a_failed_check(monkeypatch, tmp_path, results, failed, failed_checks):
    def fake_stages(todo, ctx, *_a, on_stage=None, **_k):
        for name, data in results.items():
            on_stage(name, data)

    monkeypatch.setattr(reproduce, "run_stages", fake_stages)
    monkeypatch.setattr(reproduce, "_write", lambda *a, **k: None)
    out = reproduce.run(tmp_path, quick=True, progress=False, workers=1)
    assert out["failed"] == failed and out["failed_checks"] == failed_checks
    assert out["exit_status"] == (1 if failed or failed_checks else 0)


def test_the_law_told_its_servo_fails_on_a_divergence_in_its_region(tmp_path):
    """reproduce's robustness check of the row told its servo (issue 26 part 4): a divergence at any
    servo rate with wind and model error within the paper's fails it; one beyond them is data."""
    from tiltctl.app import reproduce_beyond as rb
    from tiltctl.app.reproduce_context import Context
    from tiltctl.app.sweep.grid import summarise_grid

    grid = rb.robustness_grid(True)              # wind 0, 0.2 x servo-rate 150, 600 x model-error 1

    def part(diverged_cells):
        rows = [{"cell": c, "seed": 1, "tt_mae": 0.01, "diverged": c in diverged_cells,
                 **dict(zip(("wind_frac", "servo_rate_dps", "model_error"), vals))}
                for c, vals in enumerate((w, s, m) for w in (0.0, 0.2) for s in (150.0, 600.0) for m in (1.0,))]
        return {"grid": summarise_grid(rows, grid), "runs": len(rows), "diverged": len(diverged_cells),
                "wall_s": 0.0, "results_file": "x.parquet", "duration_s": 2.0}

    def verdict(diverged_cells):
        ctx = Context(tmp_path, quick=False, progress=False)
        checks = rb.merge_robustness(ctx, {name: part(diverged_cells) for name in rb.ROBUST_MATCHED})["checks"]
        return [c for c in checks if c["name"].startswith(tuple(rb.ROBUST_MATCHED))]

    assert [c["ok"] for c in verdict(set())] == [True]
    assert [c["ok"] for c in verdict({3})] == [True]                  # wind 0.2: beyond the paper's
    (bad,) = verdict({1})                                             # wind 0, 600 deg/s
    assert bad["ok"] is False and bad["detail"] == "wind 0, 600 deg/s, model error 1: 1 of 1"


def test_model_error_2_within_its_factor_of_model_error_0_up_to_the_papers_wind(tmp_path):
    """reproduce's robustness check of issue 26 part 4: per wind (up to the paper's) and servo rate where
    model error 0 flies, model error 2's median TT-MAE within MODEL_ERROR_2_RATIO_MAX of model error 0's,
    and no divergence there; beyond the paper's wind it is data."""
    from tiltctl.app import reproduce_beyond as rb
    from tiltctl.app.reproduce_context import Context
    from tiltctl.app.sweep import parse_grid
    from tiltctl.app.sweep.grid import summarise_grid

    grid = parse_grid("wind=0,0.2,servo-rate=150,model-error=0,2")
    cells = [(w, 150.0, m) for w in (0.0, 0.2) for m in (0.0, 2.0)]

    def part(tt2_at_wind0, diverged=()):       # two seeds a cell; ``diverged``: (cell, seed) pairs
        rows = [{"cell": c, "seed": s, "tt_mae": (tt2_at_wind0 if (w, m) == (0.0, 2.0) else 1.0 if m else 0.01),
                 "diverged": (c, s) in diverged, "wind_frac": w, "servo_rate_dps": v, "model_error": m}
                for c, (w, v, m) in enumerate(cells) for s in (1, 2)]
        return {"grid": summarise_grid(rows, grid), "runs": len(rows), "diverged": len(diverged),
                "wall_s": 0.0, "results_file": "x.parquet", "duration_s": 2.0}

    def verdict(*a):
        ctx = Context(tmp_path, quick=False, progress=False)
        checks = rb.merge_robustness(ctx, {name: part(*a) for name in rb.ROBUST_CONTROLLERS})["checks"]
        return [c for c in checks if "model error 2 within" in c["name"]]

    ok = verdict(0.03)                         # 3.0x at wind 0; wind 0.2 at 100x: beyond the paper's wind
    assert [c["ok"] for c in ok] == [True] * len(rb.ROBUST_CONTROLLERS) and ok[0]["detail"] == "at most 3.0x"
    bad = verdict(0.031)
    assert not any(c["ok"] for c in bad) and bad[0]["detail"] == "wind 0, 150 deg/s: 3.1x"
    (first, *_) = verdict(0.02, ((1, 2),))     # one flight of model error 2 diverged at wind 0
    assert first["ok"] is False and first["detail"] == "wind 0, 150 deg/s: 1 of 2 diverged"
    assert all(c["ok"] for c in verdict(0.02, ((0, 2),)))     # model error 0's cell diverged: not compared
