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
