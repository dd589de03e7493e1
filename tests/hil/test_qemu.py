"""PIL-m4f: the firmware on QEMU's Cortex-M4F (mps2-an386), in lockstep, against the SIL."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np

from hil import protocol
from hil.build import build_firmware
from hil.compare import compare_runs
from hil.lockstep import run_lockstep
from hil.tlog import read_tlog
from hil.transports import QEMU_ICOUNT as ICOUNT, QEMU_RT_ICOUNT, QemuTransport
from hil_support import DT, FAKE, REPO, TRAJ, DummyPlant, record_figure, sil_reference

# Steps/s is printed, never asserted (it depends on the host's load): the benchmark
# tiltctl/app/benchmarks/lockstep_speed.py measures it as a ratio against SIL.


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] == "Z"
    except FileNotFoundError:
        return True


def _run(elf, n, tmp_path, name, **kw):
    with QemuTransport(elf, icount=kw.pop("icount", ICOUNT), log_path=tmp_path / f"{name}.log") as t:
        res = run_lockstep(t, TRAJ, DT, n, kw.pop("plant", None) or DummyPlant(), np.zeros(6),
                           np.zeros(6), tlog_path=tmp_path / f"{name}.tlog", shutdown=True, **kw)
        code = t.wait(10.0)
        pid = t.proc.pid
        log = t.log_text()
    assert _gone(pid), "QEMU still running after close"
    return res, code, log


def test_qemu_lockstep_bit_exact_and_deterministic_cost(m4f_elf, sil_ctl, qemu, tmp_path):
    n = 1000
    sil = sil_reference(sil_ctl, n)
    a, code_a, log_a = _run(m4f_elf, n, tmp_path, "a")
    assert code_a == 0, log_a  # semihosting SYS_EXIT_EXTENDED after the shutdown command
    cmp = compare_runs(sil, a)
    assert cmp["bit_exact"], cmp["first"]
    assert np.array_equal(sil.status, a.status)
    assert a.cost_unit == 1  # instructions
    assert a.link_status["failsafe_count"] == 0 and a.stale == 0
    types = [m.get_type() for m in read_tlog(tmp_path / "a.tlog")]
    assert types.count("TILT_STEP_IN") == n and types.count("TILT_STEP_OUT") == n
    b, code_b, _ = _run(m4f_elf, n, tmp_path, "b")
    assert code_b == 0
    assert compare_runs(a, b)["bit_exact"]
    assert np.array_equal(a.cost, b.cost), "per-step instruction counts differ between runs"
    assert a.cost.min() > 0
    speed = max(a.steps_per_s, b.steps_per_s)
    record_figure("qemu_steps_per_s", [a.steps_per_s, b.steps_per_s])
    record_figure("qemu_round_trip_ms_median", [a.summary()["round_trip_ms_median"],
                                                b.summary()["round_trip_ms_median"]])
    record_figure("qemu_step_instructions", {"max": int(a.cost.max()), "median": float(np.median(a.cost)),
                                             "p99": float(np.percentile(a.cost, 99))})
    print(f"QEMU lockstep: {a.steps_per_s:.0f} and {b.steps_per_s:.0f} steps/s; "
          f"instructions per step max {int(a.cost.max())}")


def test_qemu_link_errors_counted_not_crashing(m4f_elf, sil_ctl, qemu, tmp_path):
    n = 40
    sil = sil_reference(sil_ctl, n)
    rng = np.random.default_rng(3)
    mav = protocol.new_mav()
    holder = {}

    class InjectingPlant(DummyPlant):
        def __call__(self, k, out):
            t = holder["t"]
            if k == 10:
                t.write(bytes(rng.integers(0, 256, 1000, dtype=np.uint8)) + bytes(300))
            if k == 20:
                f = bytearray(protocol.pack_step_in(mav, 99, np.ones(6), np.ones(6)))
                f[15] ^= 0x10
                t.write(bytes(f))
                f = bytearray(protocol.pack_step_in(mav, 99, np.ones(6), np.ones(6)))
                f[7:10] = b"\xf0\xff\x7f"
                t.write(bytes(f))
            if k == 30:
                t.write(protocol.pack_step_in(mav, k + 5, np.ones(6), np.ones(6)))
            return super().__call__(k, out)

    with QemuTransport(m4f_elf, icount=ICOUNT, log_path=tmp_path / "err.log") as t:
        holder["t"] = t
        res = run_lockstep(t, TRAJ, DT, n, InjectingPlant(), np.zeros(6), np.zeros(6), step_timeout=0.5)
        assert t.proc.poll() is None
    assert compare_runs(sil, res)["bit_exact"]
    st = res.link_status
    assert st["bad_crc"] >= 1 and st["unknown_id"] >= 1 and st["out_of_order"] == 1


def test_qemu_failsafe_when_input_stops(m4f_rt_elf, sil_ctl, qemu, tmp_path):
    """The wall-clock build (m4f-rt) under -icount sleep=on: a 400 ms stall trips the 50 ms failsafe."""
    n = 20
    sil = sil_reference(sil_ctl, n)
    safe_w, _, _ = sil_ctl.safe_output()

    class StallingPlant(DummyPlant):
        def __call__(self, k, out):
            if k == 9:
                time.sleep(0.4)
            return super().__call__(k, out)

    res, code, log = _run(m4f_rt_elf, n, tmp_path, "fs", icount=QEMU_RT_ICOUNT,
                          plant=StallingPlant(), timeout_ms=50)
    assert code == 0, log
    assert compare_runs(sil, res)["bit_exact"]
    fs = res.extra["failsafe_frames"]
    assert fs and all(f.step == 9 and f.status == -10 for f in fs)
    assert np.array_equal(fs[0].w.view(np.uint32), safe_w.view(np.uint32))
    assert res.link_status["failsafe_count"] >= 1


def test_qemu_hardfault_reports_and_exits_nonzero(qemu, tmp_path):
    elf = build_firmware("m4f", FAKE, build_dir=REPO / "build" / "fw" / "fault-test",
                         make_vars={"M4F_EXTRA": "-DTILT_MPS2_FAULT_TEST"})
    with QemuTransport(elf, icount=ICOUNT, log_path=tmp_path / "fault.log") as t:
        uart = b""
        deadline = time.monotonic() + 10
        while b"FAULT" not in uart and time.monotonic() < deadline:
            uart += t.read(0.2)
        code = t.wait(10.0)
        log = t.log_text()
    assert code == 70, log
    assert b"FAULT" in uart and "FAULT" in log  # on the UART and through semihosting (stderr)
    assert "cfsr=" in log


def test_no_qemu_orphan_when_harness_dies(m4f_elf, qemu):
    script = ("import sys, time; from hil.transports import QemuTransport; "
              "t = QemuTransport(sys.argv[1]); print(t.proc.pid, flush=True); "
              "time.sleep(60) if sys.argv[2] != 'raise' else (_ for _ in ()).throw(RuntimeError('crash'))")
    for how in ("SIGINT", "SIGTERM", "SIGKILL", "raise"):
        p = subprocess.Popen([sys.executable, "-c", script, str(m4f_elf), how], stdout=subprocess.PIPE,
                             stderr=subprocess.DEVNULL, text=True, cwd=str(REPO))
        pid = int(p.stdout.readline())
        if how != "raise":
            p.send_signal(getattr(signal, how))
        p.wait(15)
        deadline = time.monotonic() + 5
        while not _gone(pid):
            if time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                raise AssertionError(f"QEMU {pid} survived its harness ({how})")
            time.sleep(0.05)


def test_qemu_two_runs_on_one_link(m4f_elf, sil_ctl, qemu, tmp_path):
    """A second trajectory upload on a running target restarts the sequence at step 0 (the boot
    HEARTBEAT is long gone: the harness asks for one)."""
    from hil.lockstep import Link
    n = 50
    sil = sil_reference(sil_ctl, n)
    with QemuTransport(m4f_elf, icount=ICOUNT, log_path=tmp_path / "two.log") as t:
        link = Link(t)
        r1 = run_lockstep(t, TRAJ, DT, n, DummyPlant(), np.zeros(6), np.zeros(6), link=link)
        r2 = run_lockstep(t, TRAJ, DT, n, DummyPlant(), np.zeros(6), np.zeros(6), link=link)
    assert compare_runs(sil, r1)["bit_exact"] and compare_runs(sil, r2)["bit_exact"]
    assert np.array_equal(r1.cost, r2.cost)


def test_qemu_whole_step_instructions_with_link(qemu, tmp_path):
    """The whole firmware per step (parse 64 B, controller, pack and send 53 B) in instructions,
    from a test build that feeds canned frames (no host in the loop)."""
    import re
    elf = build_firmware("m4f", FAKE, build_dir=REPO / "build" / "fw" / "link-bench",
                         make_vars={"M4F_EXTRA": "-DTILT_MPS2_LINK_BENCH"})
    with QemuTransport(elf, icount=ICOUNT, log_path=tmp_path / "bench.log") as t:
        deadline = time.monotonic() + 20
        while t.proc.poll() is None and time.monotonic() < deadline:
            t.read(0.1)  # drain the replies
        code = t.wait(5.0)
        log = t.log_text()
    assert code == 0, log
    m = re.search(r"LINKBENCH steps=(\d+) total_instr_max=(\d+) total_instr_min=(\d+) ctl_instr_max=(\d+)", log)
    assert m, log
    steps, tmax, tmin, cmax = map(int, m.groups())
    assert steps == 200 and tmax >= tmin > cmax > 0
    record_figure("m4f_whole_step_instructions", {"max": tmax, "min": tmin, "controller_max": cmax,
                                                  "link_max": tmax - cmax})
