"""reproduce's schedule (tiltctl/app/schedule.py): parts on several worker processes in dependency
order, failures that stop what needs them, the idle-machine estimate; and the mixed batch that flies
baseline and challenged flights together (tiltctl/app/sweep/flights.py mixed_plant)."""
from __future__ import annotations

import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tiltctl.app.schedule import Part, Stage, makespan, run_stages


def make_ctx(out: str):
    return SimpleNamespace(out=Path(out))


def write(ctx, name: str, text: str = "x", delay: float = 0.0) -> dict:
    time.sleep(delay)         # a slow part: what needs it must wait for it, whatever the cores
    (ctx.out / name).write_text(text)
    return {"wrote": name}


def read(ctx, name: str) -> dict:
    return {"read": (ctx.out / name).read_text()}


def meet(ctx, mine: str, theirs: str) -> dict:
    """Write my file, then wait for the other part's: only two parts running at once both return."""
    (ctx.out / mine).write_text(mine)
    t0 = time.time()
    while not (ctx.out / theirs).exists():
        if time.time() - t0 > 60:
            raise TimeoutError(f"{theirs} never appeared: the parts did not run at the same time")
        time.sleep(0.05)
    return {"met": theirs}


def boom(ctx) -> dict:
    raise RuntimeError("this part fails")


def _run(tmp_path, stages, workers):
    got = []
    out = run_stages(stages, None, {"out": str(tmp_path)}, make_ctx, workers=workers,
                     on_stage=lambda name, d: got.append(name), log=lambda m: None)
    return out, got


@pytest.mark.parametrize("workers", [1, 2])
def test_parts_run_after_what_they_need(tmp_path, workers):
    stages = [Stage("b", (Part("r", read, {"name": "a.txt"}, after=("a",)),)),
              Stage("a", (Part("w", write, {"name": "a.txt", "text": "hello", "delay": 1.0}),))]
    out, got = _run(tmp_path, stages, workers)
    assert out["b"]["read"] == "hello" and got == ["a", "b"]
    assert set(out["a"]["parts"]["w"]) == {"wall_s", "start_s", "cpu_s"}


def test_two_workers_run_two_parts_at_once(tmp_path):
    stages = [Stage("s", (Part("one", meet, {"mine": "1", "theirs": "2"}),
                          Part("two", meet, {"mine": "2", "theirs": "1"})),
                    merge=lambda ctx, parts: {"parts_met": sorted(p["met"] for p in parts.values())})]
    out, _ = _run(tmp_path, stages, 2)
    assert out["s"]["parts_met"] == ["1", "2"], out["s"]


def test_a_failed_part_stops_what_needs_it_only(tmp_path):
    stages = [Stage("bad", (Part("x", boom),)),
              Stage("needs_bad", (Part("r", read, {"name": "never"}, after=("bad",)),)),
              Stage("fine", (Part("w", write, {"name": "f.txt"}),))]
    out, _ = _run(tmp_path, stages, 2)
    assert "this part fails" in out["bad"]["error"] and "RuntimeError" in out["bad"]["traceback"]
    assert "not run" in out["needs_bad"]["error"] and "bad.x" in out["needs_bad"]["error"]
    assert "error" not in out["fine"] and out["fine"]["wrote"] == "f.txt"


def test_unknown_dependency_is_refused(tmp_path):
    with pytest.raises(ValueError, match="neither a stage nor a part"):
        _run(tmp_path, [Stage("a", (Part("w", write, {"name": "a"}, after=("nothing",)),))], 1)


def test_makespan_of_a_known_schedule():
    # a (4) -> b (4); c (3) and d (3) free: on 2 cores the chain a-b goes first (longest ahead),
    # c and d share the other core: 6; b ends at 8. On 1 core: 14.
    stages = [Stage("a", (Part("p", write, est=4),)), Stage("b", (Part("p", write, after=("a",), est=4),)),
              Stage("c", (Part("p", write, est=3),)), Stage("d", (Part("p", write, est=3),))]
    secs = {"a.p": 4.0, "b.p": 4.0, "c.p": 3.0, "d.p": 3.0}
    assert makespan(stages, secs, 2) == 8.0
    assert makespan(stages, secs, 1) == 14.0


def test_mixed_batch_flies_as_the_separate_batches_bit_for_bit():
    from tiltctl.app.sweep.flights import mixed_plant
    from tiltctl.control.smc import SMC
    from tiltctl.vehicle import sim, trajectory
    from tiltctl.vehicle.plant import Challenges
    m5, m3 = trajectory.maneuver(5), trajectory.maneuver(3)
    nom, _ = sim.simulate(SMC(), [m5], [1], 1.0, Challenges(), log_every=10)
    ch, _ = sim.simulate(SMC(), [m5, m3], [1, 2], 1.0, Challenges.parse(None, all_on=True), log_every=10)
    mixed, _ = sim.simulate(SMC(), [m5, m5, m3], [1, 1, 2], 1.0, Challenges.parse(None, all_on=True),
                            plant=mixed_plant([False, True, True], [1, 1, 2]), log_every=10)
    for a, b in zip([nom[0], ch[0], ch[1]], mixed):
        assert a.tt_mae == b.tt_mae and a.tt_mae_axes == b.tt_mae_axes
        assert np.array_equal(a.log["x"], b.log["x"]) and np.array_equal(a.log["u"], b.log["u"])
    assert nom[0].tt_mae != ch[0].tt_mae      # the two plants do differ
