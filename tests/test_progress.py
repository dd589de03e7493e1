"""Progress of long work (tiltctl/common/progress.py): a bar on a terminal; off one, a line at most
every minute and one at the end, so a redirected 12-minute run is not silent; nothing when off."""
from __future__ import annotations

import io

from tiltctl.app.cli import main as cli_main
from tiltctl.common.progress import LineProgress, bar


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_lines_at_most_every_interval_with_the_time_left():
    out, clock = io.StringIO(), Clock()
    p = LineProgress(600, "evaluate", "flight", every_s=60.0, stream=out, clock=clock)
    for _ in range(59):                    # 10 flights a second for 59 s: nothing yet
        clock.t += 1.0
        p.update(10)
    assert out.getvalue() == ""
    clock.t += 1.0
    p.update(10)                           # 60 s: the first line (all 600 done, none left)
    assert out.getvalue() == "evaluate: 600/600 flights (100 %) in 1 min 0 s, about 0 s left\n"
    p.close()                              # nothing new since that line
    assert out.getvalue().count("\n") == 1


def test_time_left_is_the_rate_so_far_and_the_end_has_a_line():
    out, clock = io.StringIO(), Clock()
    p = LineProgress(1000, "sweep", "run", every_s=60.0, initial=100, stream=out, clock=clock)
    clock.t = 90.0
    p.update(300)                          # 300 runs in 90 s (the 100 resumed not in the rate): 600 left, 3 min
    clock.t = 200.0
    p.update(10)                           # 310 in 200 s: 590 left, 381 s
    clock.t = 250.0
    p.update(5)                            # within the minute: no line, but the end will say it
    with p:
        clock.t = 3725.0
    lines = out.getvalue().splitlines()
    assert lines[0] == "sweep: 400/1000 runs (40 %) in 1 min 30 s, about 3 min 0 s left"
    assert lines[1] == "sweep: 410/1000 runs (41 %) in 3 min 20 s, about 6 min 21 s left"
    assert lines[2] == "sweep: 415/1000 runs (42 %) in 1 h 2 min"
    assert len(lines) == 3


def test_bar_kinds():
    out = io.StringIO()                     # not a terminal
    assert isinstance(bar(5, "x", "step", stream=out), LineProgress)
    off = bar(5, "x", "step", enabled=False, stream=out)
    off.update(5)
    off.close()
    assert out.getvalue() == ""


def test_a_redirected_evaluate_says_it_ended(capsys, tmp_path):
    import sys
    from pathlib import Path
    from tiltctl.learning import modeldir
    sys.path.insert(0, str(Path(__file__).resolve().parent / "codegen"))
    from random_nets import make_net
    model = modeldir.save_pdp(tmp_path / "m", make_net("mlp", "a", 1), make_net("mlp", "G", 2), arch="mlp")
    argv = ["evaluate", "--model", str(model), "--n", "1", "--duration", "0.2", "--plant", "nominal"]
    assert cli_main(argv) in (0, 1)            # an untrained net may diverge: the verdict is not the point
    err = capsys.readouterr().err
    assert "evaluate: 2/2 flights (100 %) in " in err, err      # the exact SMC and the model
    assert cli_main([*argv, "--no-progress"]) in (0, 1)
    assert "evaluate:" not in capsys.readouterr().err
