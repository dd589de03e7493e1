"""`tiltctl hil --realtime` (hil/realtime.py): the loop on the wall clock, compared bit for bit with a
SIL of the same one-step delay and the same held steps; deadline misses counted and in the verdict.

Real parts: the exported exact-model controller, the host firmware on a pty (and on a serial port:
a pty's slave opened with pyserial), the m4f's wall-clock build under QEMU -icount sleep=on. No
figure of time is asserted: a loaded machine misses deadlines, and those misses must still be
accounted for exactly (held command, bit-exact). The misses asserted are provoked: a link that
stalls its replies, a firmware step that spins for tens of milliseconds.
"""
from __future__ import annotations

import json
import os
import subprocess
import time
import tty

import numpy as np
import pytest

from hil.build import build_firmware
from hil.compare import compare_runs
from hil.faults import frame_msgid, frame_step
from hil.transports import TransportWrapper
from hil.sil import SilController, run_sil
from hil_support import require_tool
from test_verdicts import at_call, variant
from tiltctl.app import cli, hil_run
from tiltctl.vehicle.trajectory import maneuver

DT = 1e-3
STEP_IN_ID = 42502   # firmware_c/proto/tiltctl.xml


@pytest.fixture(scope="module")
def exact_gen():
    require_tool("gcc")
    from shared_gen import exact_gen
    return exact_gen()


def rt_run(gen, target="host", duration=1.0, limit=None, transport=None, **kw):
    steps = int(round(duration / DT))
    spec = hil_run.HilSpec(target=target, controller=hil_run.ControllerArtefact(gen=gen),
                           flight=hil_run.Flight(maneuver(5), duration=duration), realtime=True,
                           max_deadline_misses=steps if limit is None else limit, keep_result=True,
                           realtime_transport=transport, **kw)
    return hil_run.run(spec, progress_print=False)


def sil_of(gen, res, delay=True, held=None):
    """The SIL of the same flight (maneuver 5, nominal), with or without the one-step delay."""
    from hil.plant_link import PlantLink, traj_dict
    from tiltctl.vehicle.plant import Challenges
    traj = maneuver(5)
    return run_sil(SilController(gen), traj_dict(traj), DT, res.steps, PlantLink(traj, Challenges(), 1, DT),
                   np.zeros(6, np.float32), np.zeros(6, np.float32), delay=delay, held=held)


def assert_accounted(r) -> None:
    """Every figure of the real-time summary agrees with the per-step record it comes from."""
    res, rt = r["_lockstep"], r["realtime"]
    lat, miss = res.extra["latency_s"], res.extra["deadline_miss"]
    assert rt["deadline_misses"] == int(miss.sum())
    # a miss is a reply later than its period's end, or none (the last reply: by the run's end)
    late = ~np.isfinite(lat) | (lat > DT)
    assert np.array_equal(miss[:-1], late[:-1])
    assert sum(rt["latency_histogram"]["counts"]) == res.steps - rt["replies_lost"]
    # the command that flew step k + 1: the reply to k when on time, else the one before (held)
    src = res.extra["applied_from"]
    assert src[0] == -1
    for k in range(res.steps - 1):
        assert src[k + 1] == (k if not miss[k] else src[k]), k
    # whose misses: the harness's are misses, and the two causes add up to them all
    ours = res.extra["harness_miss"]
    assert not (ours & ~miss).any()
    assert rt["misses_by_cause"] == {"harness_held_up": int(ours.sum()),
                                     "target_or_link": int(miss.sum()) - int(ours.sum())}


def test_host_realtime_bit_exact_against_the_delayed_sil(exact_gen):
    r = rt_run(exact_gen, duration=2.0)
    res = r["_lockstep"]
    assert (r["exit_status"], r["bit_exact"], r["mismatches"]) == (0, True, 0), r["first_mismatch"]
    assert r["realtime"]["replies_lost"] == 0 and r["realtime"]["period_ms"] == 1.0
    assert_accounted(r)
    # the one-step delay is what makes the comparison hold: the lockstep SIL differs
    assert compare_runs(sil_of(exact_gen, res, held=res.extra["deadline_miss"]), res)["bit_exact"]
    assert not compare_runs(sil_of(exact_gen, res, delay=False), res)["bit_exact"]


class StallingReplies(TransportWrapper):
    """Holds back every byte from the target for ``stall_s`` after the TILT_STEP_IN of each step in
    ``steps`` is written (the stream's order is kept): the replies to those steps miss their period."""

    def __init__(self, inner, steps, stall_s=0.003):
        super().__init__(inner)
        self._steps, self._stall = set(steps), stall_s
        self._until, self._held = 0.0, b""

    def write(self, data: bytes) -> None:
        self.inner.write(data)
        if len(data) > 12 and frame_msgid(data) == STEP_IN_ID and frame_step(data) in self._steps:
            self._until = time.perf_counter() + self._stall

    def read(self, timeout: float) -> bytes:
        self._held += self.inner.read(0.0 if self._held else timeout)
        if time.perf_counter() < self._until:
            return b""
        out, self._held = self._held, b""
        return out


def test_delayed_replies_are_misses_held_and_still_bit_exact(exact_gen):
    stalled = list(range(50, 1000, 97))
    r = rt_run(exact_gen, duration=1.0, limit=0, transport=lambda t: StallingReplies(t, stalled))
    res = r["_lockstep"]
    miss = res.extra["deadline_miss"]
    assert miss[stalled].all(), [k for k in stalled if not miss[k]]
    assert r["realtime"]["deadline_misses"] >= len(stalled)
    # where the harness itself lost under a period, the replies were late: the target's or the link's
    # (a loaded machine may hold the harness up too: those steps are left to the rule)
    on_time = [k for k in stalled if res.extra["harness_lost_s"][k] < DT]
    assert on_time and not res.extra["harness_miss"][on_time].any(), on_time
    assert (r["bit_exact"], r["mismatches"]) == (True, 0), r["first_mismatch"]
    assert r["exit_status"] == 1 and "deadline misses" in r["verdict"]["failed"][0]
    assert_accounted(r)
    # the held steps are what the SIL must model: without them it flies other states
    assert compare_runs(sil_of(exact_gen, res, held=miss), res)["bit_exact"]
    assert not compare_runs(sil_of(exact_gen, res), res)["bit_exact"]


class StallingHarness(TransportWrapper):
    """The harness itself held up: after writing the TILT_STEP_IN of each step in ``steps`` its
    thread sleeps ``stall_s`` (as when it is taken off its CPU), while the target is free to answer.
    ``answered[k]``: the target's reply was waiting to be read when the harness came back."""

    def __init__(self, inner, steps, stall_s=0.003):
        super().__init__(inner)
        self._steps, self._stall = set(steps), stall_s
        self.answered = {}

    def write(self, data: bytes) -> None:
        import select
        from hil.realtime import _selectable
        self.inner.write(data)
        if len(data) > 12 and frame_msgid(data) == STEP_IN_ID and frame_step(data) in self._steps:
            time.sleep(self._stall)
            fd = _selectable(self.inner)
            self.answered[frame_step(data)] = bool(select.select([fd], [], [], 0)[0])


def test_misses_of_a_held_up_harness_are_the_harness_s(exact_gen):
    """Up to three flights: a reply the target had sent before the stalled harness came back is the
    harness's miss. The harness can also lose CPU after it comes back, in stretches too short to be
    recorded (under 0.5 ms), when the suite's other worker is busy: one step of ten was judged the
    target's in a full `make test`. A flight the machine left alone passes; a classification that
    ignores the lost time (the mutants this test kills) misjudges every stalled step of every flight."""
    stalled = list(range(50, 1000, 97))
    for attempt in range(3):
        wrappers = []

        def wrap(t):
            # 8 ms: catching up takes the harness a few periods of work, so a reply read only once it is
            # back on schedule (not as soon as it could be) is stamped too late for its stall to explain
            wrappers.append(StallingHarness(t, stalled, stall_s=0.008))
            return wrappers[-1]

        r = rt_run(exact_gen, duration=1.0, limit=0, transport=wrap)
        res, rt = r["_lockstep"], r["realtime"]
        miss, ours = res.extra["deadline_miss"], res.extra["harness_miss"]
        # every stall is in the harness's lost time, and the reply to a stalled step, read after it, missed
        assert res.extra["harness_lost_s"][stalled].min() >= 0.0075, res.extra["harness_lost_s"][stalled]
        assert miss[stalled].all() and rt["harness_held_up"]["over_1_ms"] >= len(stalled)
        assert (r["bit_exact"], r["exit_status"]) == (True, 1)
        assert_accounted(r)
        # where the target had answered before the harness came back, the miss is the harness's (a loaded
        # machine may delay the target too: those steps are left to the rule)
        answered = [k for k, a in wrappers[0].answered.items() if a]
        assert answered
        wrong = [k for k in answered if not ours[k]]
        if not wrong:
            break
    assert not wrong, (attempt, wrong)


def test_a_harness_held_up_while_it_waits_is_seen(exact_gen):
    """The CPU taken from the harness at any moment (most of a period it waits in select): a timer
    signal whose handler spins 3 ms every 97 ms. Each of those stretches is in the lost time."""
    import signal
    from hil.realtime import HeldUp
    spins, kept = [], []

    class Keep(HeldUp):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            kept.append(self)

    def hold(signum, frame):
        a = time.perf_counter()
        while time.perf_counter() < a + 0.003:
            pass
        spins.append((a, time.perf_counter()))

    old = signal.signal(signal.SIGALRM, hold)
    try:
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr("hil.realtime.HeldUp", Keep)
            signal.setitimer(signal.ITIMER_REAL, 0.0973, 0.0973)
            r = rt_run(exact_gen, duration=1.0)
            signal.setitimer(signal.ITIMER_REAL, 0.0)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)
    # within the periods (the first mark is 20 ms of lead before the first one)
    during = [(a, b) for a, b in spins if kept[0].first + 0.025 < a and b < kept[0].last]
    assert len(during) >= 8, spins
    a, b = np.array(during).T
    # lost: all of a spin but the part the harness would have waited anyway (under one period)
    covered = kept[0].lost_between(a, b)
    assert (covered >= (b - a) - DT).all(), list(zip(b - a, covered))
    assert_accounted(r)


def test_held_up_stretches_and_the_lost_time_in_a_window():
    from hil.realtime import HeldUp, misses_by_cause
    h = HeldUp(threshold_s=5e-4)
    for now, slept in ((0.0, 0.0), (1.0001, 1.0), (1.0021, 0.0), (1.0030, 0.0005), (2.0, 0.990), (2.0004, 0.0)):
        h.mark(now, slept)
    # kept: 2 ms of work (1.0001 to 1.0021) and a 7 ms oversleep; not: a wait 0.4 ms over, under 0.5 ms
    assert np.allclose(h.starts, [1.0001, 1.993]) and np.allclose(h.ends, [1.0021, 2.0])
    lost = h.lost_between(np.array([0.0, 1.0011, 1.0021, 1.995, 2.0]), np.array([3.0, 1.0016, 1.5, 2.5, 1.0]))
    assert np.allclose(lost, [0.009, 0.0005, 0.0, 0.005, 0.0])
    assert h.summary()["over_1_ms"] == 2 and abs(h.summary()["lost_ms"] - 9.0) < 1e-6
    # a miss is the harness's when its lost time accounts for the lateness; a lost reply is not
    miss = np.array([True, True, True, False])
    lat = np.array([0.0030, 0.0030, np.nan, 0.0005])
    assert misses_by_cause(miss, lat, np.array([0.0025, 0.0015, 0.0, 0.0]), 1e-3).tolist() == \
        [True, False, False, False]


def cli_json(argv, capsys, monkeypatch, firmware_gen=None):
    if firmware_gen is not None:
        monkeypatch.setenv(cli.TEST_FIRMWARE_GEN_ENV, str(firmware_gen))
    code = cli.main(["hil", "--maneuver", "5", "--json", "--no-progress", *argv])
    out, err = capsys.readouterr()
    lines = out.strip().splitlines()
    return code, (json.loads(lines[-1]) if code in (0, 1) and lines else None), err


SLOW_STEP = "for (volatile uint32_t tilt_spin_ = 0u; tilt_spin_ < 30000000u; tilt_spin_++) { }"


def test_realtime_exit_statuses(exact_gen, tmp_path, capsys, monkeypatch):
    rt = ["--target", "host", "--gen", str(exact_gen), "--realtime", "--duration", "0.3"]
    code, r, _ = cli_json(rt + ["--max-deadline-misses", "300"], capsys, monkeypatch)
    assert (code, r["bit_exact"]) == (0, True)
    # one step that spins for tens of ms: a real miss (or more) at step 29, exit 1, still bit-exact
    fw = variant(exact_gen, tmp_path / "slow", at_call(30, SLOW_STEP))
    code, r, _ = cli_json(rt + ["--max-deadline-misses", "0"], capsys, monkeypatch, firmware_gen=fw)
    assert (code, r["bit_exact"], r["exit_status"]) == (1, True, 1)
    assert r["realtime"]["deadline_misses"] >= 1 and r["realtime"]["latency_ms"]["max"] > 1.0
    monkeypatch.delenv(cli.TEST_FIRMWARE_GEN_ENV)
    fw = variant(exact_gen, tmp_path / "trap", at_call(30, "__builtin_trap();"))
    code, r, err = cli_json(rt, capsys, monkeypatch, firmware_gen=fw)
    assert code == 3 and r is None and "killed by a signal" in err, err
    monkeypatch.delenv(cli.TEST_FIRMWARE_GEN_ENV)
    for bad in (["--target", "sil", "--exact", "--realtime"], rt + ["--fault-rate", "0.1"],
                rt + ["--max-deadline-misses", "-1"], ["--target", "host", "--exact", "--max-deadline-misses", "3"],
                ["--target", "host", "--exact", "--latency-plot", str(tmp_path / "p.png")]):
        code, _, err = cli_json(bad, capsys, monkeypatch)
        assert code == 2 and err.strip(), (bad, err)


def test_latency_plot_written(exact_gen, tmp_path):
    p = tmp_path / "lat.png"
    r = rt_run(exact_gen, duration=0.3, latency_plot=p)
    assert r["realtime"]["plot"] == str(p) and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_port_prints_the_byte_budget_per_period(exact_gen, capsys, monkeypatch):
    """--port DEV --baud 921600: a serial device (the slave of a pty, opened with pyserial) with the
    host firmware on the master side; the link's byte budget per period is printed and returned."""
    fw = build_firmware("host", exact_gen)
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    proc = subprocess.Popen([str(fw), "--fd", str(master)], pass_fds=(master,), stderr=subprocess.PIPE)
    try:
        code = cli.main(["hil", "--gen", str(exact_gen), "--maneuver", "5", "--duration", "0.3", "--realtime",
                         "--max-deadline-misses", "300", "--port", os.ttyname(slave), "--baud", "921600",
                         "--no-progress"])
        out = capsys.readouterr().out
    finally:
        proc.kill()
        proc.wait(5)
        os.close(master)
        os.close(slave)
    assert code == 0, out
    from hil.protocol import link_budget
    lb = link_budget(921600, 1000.0)
    assert lb["bytes_per_period_each_way"] == pytest.approx(92.16)
    line = next(ln for ln in out.splitlines() if "bytes per period" in ln)
    assert "921600 baud: 92.2 bytes per period each way" in line, line
    assert f"TILT_STEP_IN {lb['step_in_bytes']} B" in line and f"TILT_STEP_OUT {lb['step_out_bytes']} B" in line


def test_m4f_realtime_on_qemu_wall_clock_build(exact_gen):
    """The m4f's wall-clock build (m4f-rt) under -icount sleep=on. QEMU runs the guest slower than
    real time when the host is busy (measured here: round trips of 100+ ms, replies still queued when
    the run ends), so no count of misses is expected; what must hold whatever the load: every reply
    that came is bit-exact against the delayed SIL, and every one that did not is a miss and a
    mismatch (never a silent pass)."""
    from hil.compare import OUTPUT_FIELDS, compare_bits, outputs_matrix
    require_tool("arm-none-eabi-gcc")
    require_tool("qemu-system-arm")
    r = rt_run(exact_gen, target="m4f", duration=0.5)
    res, rt = r["_lockstep"], r["realtime"]
    assert_accounted(r)
    got = np.isfinite(res.extra["latency_s"])
    assert got.sum() > 0, "no reply at all"
    sil = sil_of(exact_gen, res, held=res.extra["deadline_miss"])
    assert compare_bits(outputs_matrix(sil)[got], outputs_matrix(res)[got], OUTPUT_FIELDS)["bit_exact"]
    assert r["bit_exact"] is (rt["replies_lost"] == 0)
    assert rt["deadline_misses"] >= rt["replies_lost"]
    print(f"m4f real time on QEMU: {rt['deadline_misses']} misses, {rt['replies_lost']} lost of {res.steps}, "
          f"latency p50 {rt['latency_ms'].get('p50', float('nan')):.1f} ms")
