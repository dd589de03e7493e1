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
