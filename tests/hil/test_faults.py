"""Reliability of the link: seeded fault injection (hil/faults.py) on a real generated controller
(the exact-model SMC in build/gen/exact), on the host firmware (pty) and on the M4F (QEMU).

Every injected fault must be recovered without changing a bit of the flight (compared with the
in-process SIL run), and the faults must reconcile with the recoveries counted on both sides
(the accounting rule in hil/faults.py). Also the failsafe with the link cut, on the real controller.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil.build import build_firmware
from hil.compare import compare_runs
from hil.faults import KINDS, FaultyTransport, Framer, frame_step
from hil.lockstep import run_lockstep
from hil.plant_link import PlantLink, traj_dict
from hil.sil import SilController, run_sil
from hil.targets import run_target
from hil.transports import PtyTransport, QemuTransport
from hil_support import REPO, record_figure, require_tool

EXACT = REPO / "build" / "gen" / "exact"
DT = 1e-3


def exact_gen_dir() -> Path:
    from codegen.cli import exact_controller
    return exact_controller(EXACT)


def _scenario():
    from tiltctl.plant import Challenges
    from tiltctl.trajectory import maneuver
    traj = maneuver(1)
    return traj, (lambda: PlantLink(traj, Challenges(), 1, DT))


@pytest.fixture(scope="module")
def exact():
    require_tool("gcc")
    return exact_gen_dir()


def _check(out, min_faults):
    acc = out["fault_accounting"]
    inj = out["faults_injected"]
    assert out["bit_exact"], out["first_mismatch"]
    assert out["faults_match"], acc
    assert acc["spurious_timeouts"] >= 0
    assert sum(inj["h2t"].values()) >= min_faults and sum(inj["t2h"].values()) >= min_faults, inj
    return acc, inj


def test_framer_and_step_field():
    from hil import protocol
    mav = protocol.new_mav()
    a = protocol.pack_step_in(mav, 7, np.zeros(6), np.zeros(6))   # zero payload: trimmed by v2
    b = protocol.pack_step_in(mav, 70000, np.ones(6), np.ones(6))
    f = Framer()
    chunks = f.feed(b"\x01\x02" + a + b[:10]) + f.feed(b[10:])
    assert chunks == [b"\x01\x02", a, b]
    assert frame_step(a) == 7 and frame_step(b) == 70000


def test_fault_sequence_is_seeded_and_counted():
    """Same seed, same frames: the same faults; every injected fault is in the counts and the log."""
    from hil import protocol

    class Sink:
        name = "sink"

        def __init__(self):
            self.out = []

        def write(self, data):
            self.out.append(bytes(data))

        def read(self, timeout):
            return b""

        def close(self):
            pass

    mav = protocol.new_mav()
    frames = [protocol.pack_step_in(mav, k, np.full(6, k), np.zeros(6)) for k in range(2000)]
    logs = []
    for _ in range(2):
        t = FaultyTransport(Sink(), 0.2, seed=42, delay_s=0.0)
        for fr in frames:
            t.write(fr)
        t.release_all()
        logs.append(t.log)
        c = t.injected_counts()
        assert c["total"] == len(t.log) == sum(c["h2t"].values())
        assert all(c["h2t"][k] > 0 for k in KINDS), c
    assert logs[0] == logs[1]
    with pytest.raises(ValueError):
        FaultyTransport(Sink(), 0.1, kinds=("melt",))


@pytest.mark.parametrize("target, steps, seed, min_faults", [("host", 2000, 1, 5), ("m4f", 1000, 3, 3)])
def test_one_percent_faults_bit_exact(exact, target, steps, seed, min_faults):
    """The host firmware (2000 steps) and the Cortex-M4F under QEMU -icount (1000 steps), 1 % of the
    lockstep frames damaged in each direction."""
    if target == "m4f":
        require_tool("arm-none-eabi-gcc")
        require_tool("qemu-system-arm")
    traj, make_plant = _scenario()
    out = run_target(target, exact, traj_dict(traj), DT, steps, make_plant, np.zeros(6), np.zeros(6),
                     fault_rate=0.01, fault_seed=seed)
    acc, inj = _check(out, min_faults)
    record_figure(f"faults_{target}_1pct", {"injected": inj, "observed": acc["observed"],
                                            "spurious": acc["spurious_timeouts"],
                                            "steps_per_s": out["steps_per_s"]})


def test_host_every_fault_kind_reconciles(exact):
    """A harsher run (12 %) in which every kind occurs in both directions: the rule is exact."""
    traj, make_plant = _scenario()
    out = run_target("host", exact, traj_dict(traj), DT, 400, make_plant, np.zeros(6), np.zeros(6),
                     fault_rate=0.12, fault_seed=7)
    acc, inj = _check(out, 20)
    for d in ("h2t", "t2h"):
        assert all(inj[d][k] >= 1 for k in KINDS), inj
    obs = acc["observed"]
    assert obs["target_bad_crc"] == inj["h2t"]["bitflip"] + inj["h2t"]["truncate"]
    assert obs["host_bad_frames"] == inj["t2h"]["bitflip"] + inj["t2h"]["truncate"] + inj["t2h"]["garbage"]
    assert obs["target_unknown_id"] == 0 and obs["target_failsafe_count"] == 0


# -- failsafe with the link cut, on the real controller ---------------------------------------------

def _cut_run(transport_factory, exact, n, cut_at, cut_s):
    traj, make_plant = _scenario()
    ctl = SilController(exact)
    sil = run_sil(ctl, traj_dict(traj), DT, n, make_plant(), np.zeros(6), np.zeros(6))
    safe_w, safe_beta, _ = ctl.safe_output()
    plant = make_plant()
    with FaultyTransport(transport_factory(), 0.0) as t:
        def cutting(k, out):
            if k == cut_at:
                t.cut(cut_s)
            return plant(k, out)
        res = run_lockstep(t, traj_dict(traj), DT, n, cutting, np.zeros(6), np.zeros(6), timeout_ms=50,
                           step_timeout=cut_s + 0.2, shutdown=True)
        cut = dict(t.cut_frames)
    assert compare_runs(sil, res)["bit_exact"]          # the outage changed no bit of any step
    fs = res.extra["failsafe_frames"]
    assert fs, "no failsafe report after the link came back"
    assert all(f.step == cut_at and f.status == -10 and f.cost == 0 for f in fs)
    assert np.array_equal(fs[0].w.view(np.uint32), safe_w.view(np.uint32))
    assert np.array_equal(fs[0].beta.view(np.uint32), safe_beta.view(np.uint32))
    assert res.link_status["failsafe_count"] == 1
    assert res.link_status["last_step"] == n - 1 and res.retries >= 1
    assert cut["h2t"] >= 1
    return res


def test_host_failsafe_link_cut_real_controller(exact):
    fw = build_firmware("host", exact)
    _cut_run(lambda: PtyTransport([str(fw)]), exact, 40, 20, 0.3)


def test_qemu_failsafe_link_cut_real_controller(exact, tmp_path):
    """m4f-rt (wall-clock board) under -icount sleep=on, as a real board would see the outage."""
    require_tool("arm-none-eabi-gcc")
    require_tool("qemu-system-arm")
    elf = build_firmware("m4f-rt", exact)
    _cut_run(lambda: QemuTransport(elf, icount="shift=7,align=off,sleep=on", log_path=tmp_path / "q.log"),
             exact, 30, 15, 0.4)
