"""PIL-host: the firmware as a host process on a pty, driven in lockstep, against the in-process SIL."""
from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np

from hil import protocol
from hil.compare import compare_runs
from hil.lockstep import Link, decode_step_out, run_lockstep, upload_trajectory
from hil.tlog import read_tlog
from hil.transports import PtyTransport
from hil_support import DT, REPO, TRAJ, DummyPlant, record_figure, sil_reference


def _assert_gone(proc):
    assert proc.poll() is not None, "firmware process still running"
    try:
        os.kill(proc.pid, 0)
    except ProcessLookupError:
        return
    raise AssertionError(f"process {proc.pid} still exists")


def test_host_lockstep_2000_steps_bit_exact_vs_sil(host_fw, sil_ctl, tmp_path):
    n = 2000
    sil = sil_reference(sil_ctl, n)
    tlog = tmp_path / "host.tlog"
    with PtyTransport([str(host_fw)]) as t:
        res = run_lockstep(t, TRAJ, DT, n, DummyPlant(), np.zeros(6), np.zeros(6), tlog_path=tlog,
                           shutdown=True)
        assert t.wait(5.0) == 0
        proc = t.proc
    _assert_gone(proc)
    cmp = compare_runs(sil, res)
    assert cmp["bit_exact"], cmp["first"]
    assert np.array_equal(sil.status, res.status)
    assert res.retries == 0 and res.link_status["frames_ok"] >= n + 1
    assert res.ack["ctl_size"] == sil_ctl.ctl_size
    assert res.cost_unit == 0  # host: nanoseconds
    record_figure("sil_steps_per_s", sil.steps_per_s)
    record_figure("host_pty_steps_per_s", res.steps_per_s)
    # the .tlog is readable by pymavlink's mavutil with the dialect
    msgs = read_tlog(tlog)
    types = [m.get_type() for m in msgs]
    assert types.count("TILT_STEP_IN") == n
    assert types.count("TILT_STEP_OUT") >= n
    assert "HEARTBEAT" in types and "TILT_TRAJ" in types and "TILT_TRAJ_ACK" in types
    first = {}            # the first answer logged for each step (a repeat is answered again, the same)
    for m in msgs:
        if m.get_type() == "TILT_STEP_OUT":
            rec = protocol.decode_raw(m)
            first.setdefault(int(rec["step"]), rec["w"])
    assert sorted(first) == list(range(n))
    w_log = np.array([first[k] for k in range(n)], np.float32)
    assert np.array_equal(w_log.view(np.uint32), res.w.view(np.uint32))
    # and by pymavlink's mavlogdump tool
    code = ("import sys, runpy; import hil.protocol as p; p.load_dialect(); "
            "sys.argv = ['mavlogdump.py', '--dialect', 'tiltctl', '--types', 'TILT_STEP_OUT', sys.argv[1]]; "
            "runpy.run_module('pymavlink.tools.mavlogdump', run_name='__main__')")
    dump = subprocess.run([sys.executable, "-c", code, str(tlog)], capture_output=True, text=True,
                          timeout=120, cwd=str(REPO))
    assert dump.returncode == 0, dump.stderr
    assert dump.stdout.count("TILT_STEP_OUT") >= n


def test_repeat_is_answered_from_cache_and_idempotent(host_fw, sil_ctl):
    x = np.linspace(-0.3, 0.4, 6).astype(np.float32)
    xd = np.linspace(0.2, -0.1, 6).astype(np.float32)
    assert sil_ctl.init(TRAJ, DT) == 0
    ref0 = sil_ctl.step(0, x, xd)
    ref1 = sil_ctl.step(1, x, xd)
    with PtyTransport([str(host_fw)]) as t:
        link = Link(t)
        upload_trajectory(link, TRAJ, DT)
        outs = []
        for k in (0, 0, 0, 1):
            link.send(protocol.pack_step_in(link.mav, k, x, xd))
            m = link.wait_for("TILT_STEP_OUT", 2.0)
            assert m is not None
            outs.append(decode_step_out(m))
        st = link.request_status()
    for o in outs[:3]:
        assert o.step == 0 and o.status == ref0[0]
        assert np.array_equal(o.w.view(np.uint32), ref0[1].view(np.uint32))
        assert np.array_equal(o.beta.view(np.uint32), ref0[2].view(np.uint32))
    assert outs[1].cost == outs[0].cost  # the cached cost, not a new measurement
    # step 1 sees the controller state after exactly one step 0
    assert np.array_equal(outs[3].w.view(np.uint32), ref1[1].view(np.uint32))
    assert st["repeats"] == 2 and st["out_of_order"] == 0


def test_link_errors_counted_not_crashing(host_fw, sil_ctl):
    """Garbage, bad CRC, unknown ids and out-of-order steps mid-run: counted, and the run stays exact."""
    n = 60
    sil = sil_reference(sil_ctl, n)
    rng = np.random.default_rng(7)
    mav = protocol.new_mav()
    holder = {}

    class InjectingPlant(DummyPlant):
        def __call__(self, k, out):
            t = holder["t"]
            if k == 10:
                t.write(bytes(rng.integers(0, 256, 3000, dtype=np.uint8)))  # garbage, 0xFD included
                t.write(bytes(300))                                         # flush a false frame start
            if k == 20:
                f = bytearray(protocol.pack_step_in(mav, 99, np.ones(6), np.ones(6)))
                f[15] ^= 0x10
                t.write(bytes(f))                                           # bad CRC
            if k == 30:
                f = bytearray(protocol.pack_step_in(mav, 99, np.ones(6), np.ones(6)))
                f[7:10] = b"\xf0\xff\x7f"
                t.write(bytes(f))                                           # unknown id
                t.write(mav.attitude_encode(1, 0.1, 0.2, 0.3, 0, 0, 0).pack(mav))  # not handled
            if k == 40:
                t.write(protocol.pack_step_in(mav, k + 5, np.ones(6), np.ones(6)))  # out of order
                t.write(protocol.pack_step_in(mav, k - 3, np.ones(6), np.ones(6)))  # old step
            return super().__call__(k, out)

    with PtyTransport([str(host_fw)]) as t:
        holder["t"] = t
        res = run_lockstep(t, TRAJ, DT, n, InjectingPlant(), np.zeros(6), np.zeros(6), step_timeout=0.3)
        alive = t.proc.poll() is None
    assert alive
    cmp = compare_runs(sil, res)
    assert cmp["bit_exact"], cmp["first"]
    st = res.link_status
    assert st["bad_crc"] >= 1
    assert st["unknown_id"] >= 2
    assert st["out_of_order"] == 2
    assert st["bad_crc"] + st["unknown_id"] + st["parse_errors"] >= 4


def test_failsafe_when_input_stops(host_fw, sil_ctl):
    """A 300 ms stall with a 50 ms timeout: failsafe reported with the safe output, then recovery;
    the stall does not change any step's bits."""
    n = 30
    sil = sil_reference(sil_ctl, n)
    safe_w, safe_beta, _ = sil_ctl.safe_output()

    class StallingPlant(DummyPlant):
        def __call__(self, k, out):
            if k == 14:
                time.sleep(0.3)
            return super().__call__(k, out)

    with PtyTransport([str(host_fw)]) as t:
        res = run_lockstep(t, TRAJ, DT, n, StallingPlant(), np.zeros(6), np.zeros(6), timeout_ms=50)
    assert compare_runs(sil, res)["bit_exact"]
    fs = res.extra["failsafe_frames"]
    assert len(fs) >= 2  # on entry, and again every timeout_ms while in failsafe
    assert all(f.step == 14 and f.status == -10 and f.cost == 0 for f in fs)
    assert np.array_equal(fs[0].w.view(np.uint32), safe_w.view(np.uint32))
    assert np.array_equal(fs[0].beta.view(np.uint32), safe_beta.view(np.uint32))
    assert res.link_status["failsafe_count"] == 1


def test_no_orphan_after_harness_is_killed(host_fw, tmp_path):
    """SIGTERM, SIGINT and SIGKILL of the harness process: the firmware dies with it."""
    import signal
    script = ("import sys, time; from hil.transports import PtyTransport; "
              "t = PtyTransport([sys.argv[1]]); print(t.proc.pid, flush=True); time.sleep(60)")
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGKILL):
        p = subprocess.Popen([sys.executable, "-c", script, str(host_fw)], stdout=subprocess.PIPE,
                             text=True, cwd=str(REPO))
        pid = int(p.stdout.readline())
        os.kill(pid, 0)  # running
        p.send_signal(sig)
        p.wait(10)
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            with open(f"/proc/{pid}/stat") as f:
                if f.read().split()[2] == "Z":
                    break  # zombie of the dead harness: reaped by init
            time.sleep(0.05)
        else:
            os.kill(pid, 9)
            raise AssertionError(f"firmware {pid} survived {sig!r} of its harness")


def test_serial_transport_on_a_pty_pair(host_fw, sil_ctl):
    """SerialTransport (pyserial) against the host firmware on the other side of a pty pair: the
    same code path a real board on /dev/ttyACM0 uses."""
    from hil.transports import SerialTransport, kill_group
    master, slave = os.openpty()
    path = os.ttyname(slave)
    proc = subprocess.Popen([str(host_fw), "--fd", str(master)], pass_fds=(master,), start_new_session=True)
    os.close(master)
    try:
        with SerialTransport(path, 921600) as t:
            os.close(slave)
            n = 200
            res = run_lockstep(t, TRAJ, DT, n, DummyPlant(), np.zeros(6), np.zeros(6), shutdown=True)
        assert proc.wait(5) == 0
    finally:
        kill_group(proc)
    assert compare_runs(sil_reference(sil_ctl, n), res)["bit_exact"]


def test_host_firmware_under_valgrind(host_fw, sil_ctl):
    """memcheck over a run with garbage on the link: no invalid access, no leak, clean exit."""
    from hil_support import require_tool
    require_tool("valgrind")
    n = 100
    rng = np.random.default_rng(11)
    holder = {}

    class GarbagePlant(DummyPlant):
        def __call__(self, k, out):
            if k in (20, 60):
                holder["t"].write(bytes(rng.integers(0, 256, 2000, dtype=np.uint8)) + bytes(300))
            return super().__call__(k, out)

    cmd = ["valgrind", "-q", "--error-exitcode=9", "--leak-check=full", str(host_fw)]
    with PtyTransport(cmd) as t:
        holder["t"] = t
        res = run_lockstep(t, TRAJ, DT, n, GarbagePlant(), np.zeros(6), np.zeros(6), step_timeout=2.0,
                           boot_timeout=30.0, shutdown=True)
        code = t.wait(30.0)
    assert code == 0, f"valgrind reported errors (exit {code})"
    assert compare_runs(sil_reference(sil_ctl, n), res)["bit_exact"]


def test_lost_reply_is_recovered_by_resend_from_cache(host_fw, sil_ctl):
    """Step 5's reply is lost on the way back: the harness times out and re-sends step 5, the firmware
    answers the repeat from its cache (not re-running the controller), the run stays bit-exact."""
    from hil.transports import Transport

    class LossyReplies(Transport):
        name = "lossy"

        def __init__(self, inner):
            super().__init__()
            self.inner, self.proc = inner, inner.proc
            self.swallow_until = 0.0
            self.sent5 = 0

        def write(self, data):
            self.inner.write(data)
            if data[7:10] == (42502).to_bytes(3, "little") and int.from_bytes(data[10:14], "little") == 5:
                self.sent5 += 1
                if self.sent5 == 1:
                    self.swallow_until = time.monotonic() + 0.1

        def read(self, timeout):
            data = self.inner.read(timeout)
            return b"" if time.monotonic() < self.swallow_until else data

        def close(self):
            super().close()
            self.inner.close()

    n = 20
    with LossyReplies(PtyTransport([str(host_fw)])) as t:
        res = run_lockstep(t, TRAJ, DT, n, DummyPlant(), np.zeros(6), np.zeros(6), step_timeout=0.2)
    assert t.sent5 == 2 and res.retries == 1
    assert res.link_status["repeats"] == 1
    assert compare_runs(sil_reference(sil_ctl, n), res)["bit_exact"]


def test_dead_target_is_reported_quickly(host_fw):
    import pytest

    from hil.lockstep import LockstepError

    class DyingPlant(DummyPlant):
        def __call__(self, k, out):
            if k == 3:
                holder["t"].proc.kill()
                holder["t"].proc.wait()
            return super().__call__(k, out)

    holder = {}
    t0 = time.monotonic()
    with PtyTransport([str(host_fw)]) as t:
        holder["t"] = t
        with pytest.raises(LockstepError, match="exited"):
            run_lockstep(t, TRAJ, DT, 10, DyingPlant(), np.zeros(6), np.zeros(6), step_timeout=0.2)
    assert time.monotonic() - t0 < 3.0


def _compilers(binary) -> str:
    """The .comment section of an ELF: each compiler that built one of its objects leaves its line."""
    return subprocess.run(["readelf", "-p", ".comment", str(binary)], capture_output=True, text=True,
                          check=True).stdout


def test_host_firmware_and_sil_come_from_different_compilers(host_fw, sil_ctl):
    """The host firmware's objects are clang's and SIL's gcc's, so every host-vs-SIL bit-exact verdict
    crosses compilers (a build both made with gcc proves little about the arithmetic)."""
    from tiltctl.common import toolchain
    assert (toolchain.HOST_CC, toolchain.HOST_FIRMWARE_CC) == ("gcc", "clang")
    assert "clang version" in _compilers(host_fw)
    assert "clang" not in _compilers(sil_ctl.lib_path) and "GCC:" in _compilers(sil_ctl.lib_path)


def test_sil_library_is_rebuilt_when_an_included_runtime_file_changes(tmp_path, monkeypatch, fake_gen_dir):
    """SIL's cache key covers firmware_c's included files, the generated tables (.inc) too: a changed
    table row gives another library, never the stale one."""
    import shutil

    from hil import sil
    fw = tmp_path / "firmware_c"
    shutil.copytree(sil.FIRMWARE, fw, ignore=shutil.ignore_patterns("fuzz", "examples", "boards", "proto"))
    monkeypatch.setattr(sil, "FIRMWARE", fw)
    first = sil.build_library(fake_gen_dir, build=tmp_path / "sil")
    inc = fw / "tilt_math_tables.inc"
    text = inc.read_text()
    row = text.index("    {", text.index("tilt_sigmoid_rows_")) + len("    {")
    inc.write_text(text[:row] + "0.25f," + text[row:].split(",", 1)[1])     # one coefficient another
    second = sil.build_library(fake_gen_dir, build=tmp_path / "sil")
    assert second != first and second.is_file()
