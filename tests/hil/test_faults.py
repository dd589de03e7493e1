"""Reliability of the link: seeded fault injection (hil/faults.py) on a real generated controller
(the exact-model SMC, tests/shared_gen.py's export), on the host firmware (pty) and on the M4F (QEMU).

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
from hil.transports import QEMU_RT_ICOUNT, PtyTransport, QemuTransport
from hil_support import record_figure, require_tool

DT = 1e-3


def exact_gen_dir() -> Path:
    from shared_gen import exact_gen
    return exact_gen()


def _scenario():
    from tiltctl.vehicle.plant import Challenges
    from tiltctl.vehicle.trajectory import maneuver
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


def classify(frames: list[bytes], calls: list[list[bytes]], at_end: list[bytes]) -> dict:
    """What happened to each written frame, judged only from what came out of the injector (not from
    its counters): ``calls[k]`` are the chunks delivered while frame k was written, ``at_end`` those
    of the final release. drop: never seen; bitflip: same length, one byte differs; truncate: a proper
    prefix; garbage: bytes, then the intact frame; duplicate: delivered twice; reorder: delivered
    right after the next frame; delay: delivered only at the end."""
    counts = {k: 0 for k in KINDS}
    for k, f in enumerate(frames):
        mine = [c for c in calls[k] if c != (frames[k - 1] if k else None)]
        if mine == [f, f]:
            counts["duplicate"] += 1
        elif mine == [f]:
            pass
        elif len(mine) == 1 and len(mine[0]) == len(f) and sum(a != b for a, b in zip(mine[0], f)) == 1:
            counts["bitflip"] += 1
        elif len(mine) == 1 and len(mine[0]) < len(f) and f.startswith(mine[0]):
            counts["truncate"] += 1
        elif len(mine) == 1 and len(mine[0]) > len(f) and mine[0].endswith(f):
            counts["garbage"] += 1
        elif not mine and k + 1 < len(frames) and calls[k + 1][1:2] == [f]:
            counts["reorder"] += 1
        elif not mine and f in at_end:
            counts["delay"] += 1
        elif not mine:
            counts["drop"] += 1
        else:
            raise AssertionError(f"frame {k}: unexpected delivery {mine}")
    return counts


def test_fault_sequence_is_seeded_and_counted():
    """Same seed, same frames: the same faults; and what the injector counts is what came out of it
    (judged independently from the bytes delivered, frame by frame)."""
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
        sink = Sink()
        t = FaultyTransport(sink, 0.2, seed=42, delay_s=3600.0)   # delayed frames come out at the end
        calls = []
        for fr in frames:
            n0 = len(sink.out)
            t.write(fr)
            calls.append(sink.out[n0:])
        n0 = len(sink.out)
        t.release_all()
        logs.append(t.log)
        c = t.injected_counts()
        assert all(c["h2t"][k] > 0 for k in KINDS), c
        seen = classify(frames, calls, sink.out[n0:])
        assert seen == c["h2t"], (seen, c["h2t"])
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
    _cut_run(lambda: QemuTransport(elf, icount=QEMU_RT_ICOUNT, log_path=tmp_path / "q.log"),
             exact, 30, 15, 0.4)


# -- the accounting rule row by row (reconcile), on a host that miscounts ---------------------------

def test_reconcile_sees_a_host_that_miscounts_its_resends(exact):
    """A real faulty host flight reconciles; the same flight with the host's resend count off by one
    either way fails on the resends row alone (the expected resends are the injector's, never the
    host's own count)."""
    from hil.faults import reconcile
    traj, make_plant = _scenario()
    out = run_target("host", exact, traj_dict(traj), DT, 300, make_plant, np.zeros(6), np.zeros(6),
                     fault_rate=0.08, fault_seed=4)
    res, inj = out["result"], out["faults_injected"]
    assert reconcile(inj, res)["match"] and inj["resends_seen"] > 0, out["fault_accounting"]
    honest = res.retries
    for off in (1, -1):
        res.retries = honest + off
        acc = reconcile(inj, res)
        assert acc["match"] is False and acc["mismatched"] == ["resends"], acc
        assert acc["expected"]["resends"] == inj["resends_seen"] and acc["observed"]["resends"] == honest + off


class _Counted:
    """A LockstepResult's counters only (what reconcile reads)."""

    def __init__(self, retries, stale, bad_frames, before, after):
        self.retries, self.stale, self.bad_frames = retries, stale, bad_frames
        self.extra = {"status_before": before}
        self.link_status = after


# Every count different (and most of them prime) so that a sign or a term swapped in a row changes it.
_INJ = {"h2t": {"drop": 2, "bitflip": 3, "truncate": 5, "duplicate": 7, "reorder": 11, "delay": 13, "garbage": 17},
        "t2h": {"drop": 19, "bitflip": 23, "truncate": 29, "duplicate": 31, "reorder": 37, "delay": 41, "garbage": 43},
        "garbage_bytes": {"h2t": 101, "t2h": 103}, "filler_consumed": 59, "filler_bytes": 307,
        "resends_seen": 97, "spurious": 47, "unrecovered": 0, "late_out_of_order": 53}
_TARGET_KEYS = ("bad_crc", "out_of_order", "repeats", "parse_errors", "unknown_id", "failsafe_count")


def _consistent(inj=_INJ):
    """The host and target counts that the rule of hil/faults.py's docstring asks for, written out
    here from the docstring (not from reconcile), over a target whose counters did not start at 0."""
    h, t, late, sp = inj["h2t"], inj["t2h"], inj["late_out_of_order"], inj["spurious"]
    delta = {"bad_crc": h["bitflip"] + h["truncate"], "out_of_order": late,
             "repeats": (h["duplicate"] + h["reorder"] + h["delay"] - late)
             + (t["drop"] + t["bitflip"] + t["truncate"] + t["reorder"] + t["delay"]) + sp,
             "parse_errors": inj["garbage_bytes"]["h2t"] + inj["filler_bytes"] - inj["filler_consumed"],
             "unknown_id": 0, "failsafe_count": 0}
    before = {k: 1000 + 10 * i for i, k in enumerate(_TARGET_KEYS)}
    after = {k: before[k] + delta[k] for k in _TARGET_KEYS}
    stale = (h["duplicate"] + h["reorder"] + h["delay"] - late) + (t["duplicate"] + t["reorder"] + t["delay"]) + sp
    return _Counted(inj["resends_seen"], stale, t["bitflip"] + t["truncate"] + t["garbage"], before, after)


def test_reconcile_holds_on_the_counts_the_rule_asks_for():
    from hil.faults import reconcile
    acc = reconcile(_INJ, _consistent())
    assert acc["match"] is True and acc["mismatched"] == [], acc
    assert acc["expected"] == acc["observed"] and acc["spurious_timeouts"] == _INJ["spurious"]
    assert acc["expected"]["target_repeats"] == (7 + 11 + 13 - 53) + (19 + 23 + 29 + 37 + 41) + 47
    assert acc["expected"]["target_parse_errors"] == 101 + 307 - 59


@pytest.mark.parametrize("row, where, key", [
    ("resends", "host", "retries"), ("host_discarded", "host", "stale"), ("host_bad_frames", "host", "bad_frames"),
    *[(f"target_{k}", "target", k) for k in _TARGET_KEYS]])
@pytest.mark.parametrize("off", [1, -1])
def test_each_row_fails_on_its_own_count(row, where, key, off):
    """One count of the host or of the target off by one, either way: that row and no other fails."""
    from hil.faults import reconcile
    res = _consistent()
    if where == "host":
        setattr(res, key, getattr(res, key) + off)
    else:
        res.link_status[key] += off
    acc = reconcile(_INJ, res)
    assert acc["match"] is False and acc["mismatched"] == [row], acc
    if where == "target":                       # the same seen as a counter that started one higher
        res.link_status[key] -= off
        res.extra["status_before"][key] -= off
        assert reconcile(_INJ, res)["mismatched"] == [row]


@pytest.mark.parametrize("kind", ["h2t", "t2h", "garbage_bytes", "filler_consumed", "filler_bytes", "resends_seen",
                                  "spurious", "late_out_of_order"])
def test_each_injector_count_is_used(kind):
    """One more fault of any kind (or one more of the injector's other counts) than the host and the
    target account for: some row fails. (A dropped host frame costs only its resend, which the
    injector counts in resends_seen, and host garbage counts by its bytes: no row of their own.)"""
    import copy
    from hil.faults import KINDS, reconcile
    res = _consistent()
    keys = KINDS if kind in ("h2t", "t2h") else ("h2t",) if kind == "garbage_bytes" else (None,)
    for k in keys:
        if kind == "h2t" and k in ("drop", "garbage"):
            continue
        inj = copy.deepcopy(_INJ)
        if k is None:
            inj[kind] += 1
        else:
            inj[kind][k] += 1
        acc = reconcile(inj, res)
        if kind == "t2h" and k == "drop":
            assert acc["mismatched"] == ["target_repeats"], (kind, k, acc)
        assert acc["match"] is False, (kind, k, acc)


def test_an_unrecovered_fault_or_a_missing_status_fails():
    import copy
    from hil.faults import reconcile
    inj = copy.deepcopy(_INJ)
    inj["unrecovered"] = 1
    acc = reconcile(inj, _consistent())
    assert acc["match"] is False and acc["mismatched"] == ["unrecovered_faults"]
    for gone in ("before", "after"):
        res = _consistent()
        if gone == "before":
            res.extra["status_before"] = {}
        else:
            res.link_status = None
        acc = reconcile(_INJ, res)
        assert acc["match"] is False, gone
    # a counter neither report carries counts 0 on both sides
    res = _consistent()
    for status in (res.extra["status_before"], res.link_status):
        del status["unknown_id"], status["failsafe_count"]
    assert reconcile(_INJ, res)["match"] is True
    # a target that starts from zero and ends consistent still matches (the rule needs both reports)
    res = _consistent()
    res.extra["status_before"] = {"bad_crc": 0}
    res.link_status = {k: v - 1000 - 10 * i for i, (k, v) in enumerate(res.link_status.items())}
    assert reconcile(_INJ, res)["match"] is True


def test_resend_counts_of_the_injector():
    """What the injector counts from its own records: every write after a step's first is a resend;
    a step hit by a fault that needs a resend owes one, the others are spurious; a step so hit and
    never resent is unrecovered (duplicate and garbage need no resend)."""
    from hil.faults import FaultyTransport
    hit = {1: ("h2t", "drop"), 2: ("t2h", "delay"), 3: ("h2t", "duplicate"), 4: ("t2h", "bitflip"),
           5: ("h2t", "garbage")}
    writes = {0: 1, 1: 2, 2: 4, 3: 2, 4: 1, 5: 1, 6: 3, 7: 2}
    assert FaultyTransport._resend_counts(hit, writes) == {"resends_seen": 1 + 3 + 1 + 2 + 1,
                                                           "spurious": 0 + 2 + 1 + 2 + 1, "unrecovered": 1}
    assert FaultyTransport._resend_counts({}, {0: 1}) == {"resends_seen": 0, "spurious": 0, "unrecovered": 0}
