"""`collect`'s law: the paper design flies the paper's (no slew plan), the envelope design the
slew-aware one, `--slew` chooses, and dataset.json records it (issue 25 part 6)."""
from __future__ import annotations

import pytest

from tiltctl.app.cli import main
from tiltctl.control.smc import SLEW_DPS
from tiltctl.learning import dataset


@pytest.mark.parametrize("argv, slew", [(["--design", "paper", "--duration", "0.5"], 0.0),
                                        (["--design", "paper", "--duration", "0.5", "--slew", "150"], 150.0),
                                        (["--flights", "3", "--duration", "0.5"], SLEW_DPS),
                                        (["--flights", "3", "--duration", "0.5", "--slew", "0"], 0.0)])
def test_the_collecting_law_is_chosen_and_recorded(tmp_path, argv, slew):
    assert main(["collect", *argv, "--out", str(tmp_path / "d"), "--no-progress"]) == 0
    assert dataset.load(tmp_path / "d").meta["slew_dps"] == slew


def test_the_law_changes_the_flights(tmp_path):
    for s in ("0", "150"):
        assert main(["collect", "--design", "paper", "--duration", "2", "--slew", s, "--out", str(tmp_path / s),
                     "--no-progress"]) == 0
    a, b = (dataset.load(tmp_path / s).arrays["u"] for s in ("0", "150"))
    assert a.shape == b.shape and (a != b).any()


@pytest.mark.parametrize("bad", ["-1", "inf", "fast"])
def test_a_bad_slew_exits_2(tmp_path, bad, capsys):
    with pytest.raises(SystemExit) as e:
        main(["collect", "--slew", bad, "--out", str(tmp_path / "d")])
    assert e.value.code == 2 and "--slew" in capsys.readouterr().err
