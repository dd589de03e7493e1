"""hil.targets.run_target: the one-call API over every level."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from hil.targets import run_target
from hil_support import DT, FAKE, TRAJ, DummyPlant


def test_run_target_every_level_bit_exact(sil_ctl, host_fw, m4f_elf, qemu):
    ref = None
    for target in ("sil", "host", "m4f"):
        out = run_target(target, FAKE, TRAJ, DT, 200, DummyPlant, np.zeros(6), np.zeros(6), reference=ref)
        ref = out["reference"]
        if target == "sil":                 # the reference: nothing to compare it with
            assert out["bit_exact"] is None and out["mismatches"] is None
        else:
            assert out["bit_exact"] is True and out["mismatches"] == 0, (target, out["first_mismatch"])
        assert out["steps"] == 200
        if target == "m4f":
            assert out["step_instructions_max"] > 0 and out["cost_unit"] == 1



def test_run_target_every_qemu_board_on_both_links(sil_ctl, qemu, monkeypatch):
    """Each QEMU board's default lockstep link is the semihosting one, and ``link="uart"`` still runs
    its UART build, both on the board's own QEMU machine and cpu: both bit-exact, the same counted
    instructions every step."""
    import hil.targets as tg
    from hil.boards import BOARDS
    started = []

    def spy(cls, link):
        def make(elf, **kw):
            started.append((link, Path(elf).parent.name, kw["machine"], kw["cpu"]))
            return cls(elf, **kw)
        return make

    monkeypatch.setattr(tg, "QemuSemihostTransport", spy(tg.QemuSemihostTransport, "semihost"))
    monkeypatch.setattr(tg, "QemuTransport", spy(tg.QemuTransport, "uart"))
    for target, b in BOARDS.items():
        ref, costs = None, {}
        for link in (None, "uart"):
            started.clear()
            out = run_target(target, FAKE, TRAJ, DT, 150, DummyPlant, np.zeros(6), np.zeros(6), reference=ref,
                             link=link)
            ref = out["reference"]
            used = out["link"]
            assert used == (link or "semihost"), (target, used)
            build = b.semihost_build if used == "semihost" else b.qemu_build
            assert started == [(used, build, b.machine, b.cpu)], (target, started)
            assert out["bit_exact"] is True and out["mismatches"] == 0, (target, used, out["first_mismatch"])
            costs[used] = out["result"].cost
        assert np.array_equal(costs["semihost"], costs["uart"]), target
