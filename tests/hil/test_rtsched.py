"""Real-time scheduling of the real-time mode (hil/rtsched.py, `tiltctl hil --realtime --rt-priority`)
and the host firmware's socket link: the policy is really applied to the harness and to the firmware
process during the loop, given back afterwards, refused with the reason (exit status 2), and the
run stays bit-exact with the delayed SIL. No figure of time is asserted."""
from __future__ import annotations

import os

import pytest

from hil import rtsched
from hil.transports import TransportWrapper
from test_realtime import cli_json, exact_gen, rt_run  # noqa: F401 (exact_gen is a fixture)


class PolicySpy(TransportWrapper):
    """Records the scheduling policy of the harness and of the target process at each send."""

    def __init__(self, inner):
        super().__init__(inner)
        self.seen = set()

    def write(self, data: bytes) -> None:
        self.seen.add((os.sched_getscheduler(0), os.sched_getscheduler(self.inner.proc.pid),
                       tuple(os.sched_getaffinity(self.inner.proc.pid))))
        self.inner.write(data)


def test_rt_priority_applied_during_the_loop_and_given_back(exact_gen):
    before = (os.sched_getscheduler(0), os.sched_getaffinity(0))
    spies = []

    def spy(t):
        spies.append(PolicySpy(t))
        return spies[-1]

    r = rt_run(exact_gen, duration=0.3, transport=spy, rt_priority=10)
    assert r["bit_exact"] and r["realtime"]["replies_lost"] == 0
    sched = r["realtime"]["scheduling"]
    cpu = max(os.sched_getaffinity(0))
    assert sched["harness"] == {"policy": "SCHED_FIFO", "priority": 10, "cpu": cpu, "memory_locked": True}
    assert sched["target"]["priority"] == 11 and sched["target"]["cpu"] == cpu
    # every step's send (the upload's frames come before the policy is set)
    assert (os.SCHED_FIFO, os.SCHED_FIFO, (cpu,)) in spies[0].seen
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == before   # the SIL and report run as before


def test_socket_link_realtime_bit_exact(exact_gen):
    kinds = []
    r = rt_run(exact_gen, duration=0.5, link="socket", transport=lambda t: kinds.append(type(t).__name__) or t)
    assert r["link"] == "socket" and kinds == ["SocketTransport"]
    assert r["bit_exact"] and r["mismatches"] == 0 and r["realtime"]["replies_lost"] == 0


def test_rt_priority_refused_or_misused_is_exit_2(exact_gen, capsys, monkeypatch):
    rt = ["--target", "host", "--gen", str(exact_gen), "--realtime", "--duration", "0.1"]
    for bad in (["--target", "host", "--gen", str(exact_gen), "--rt-priority", "10"],
                rt + ["--rt-priority", "100"], rt + ["--rt-cpu", "0"], rt + ["--rt-priority", "10", "--rt-cpu", "64"]):
        code, _, err = cli_json(bad, capsys, monkeypatch)
        assert code == 2 and err.strip(), (bad, err)

    def refuse(*a):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(rtsched.os, "sched_setscheduler", refuse)
    code, _, err = cli_json(rt + ["--rt-priority", "10"], capsys, monkeypatch)
    assert code == 2 and "CAP_SYS_NICE" in err and "refused" in err, err
    assert err.strip().count("\n") == 0          # one line: the reason, no traceback
    with pytest.raises(rtsched.RtPermissionError):
        rtsched.apply(10)


def test_spin_stalls_counts_the_gaps_a_busy_loop_sees():
    """The stall probe on a scripted clock: reads 10 us apart, with one 2 ms and one 0.3 ms gap."""
    steps = iter([0.0] + [1e-5] * 50 + [2e-3] + [1e-5] * 50 + [3e-4] + [1e-5] * 1000)
    t = [0.0]

    def clock():
        t[0] += next(steps)
        return t[0]

    r = rtsched.spin_stalls(0.004, clock=clock)
    assert (r["over_0.1_ms"], r["over_0.5_ms"], r["over_1_ms"]) == (2, 1, 1)
    assert abs(r["max_ms"] - 2.0) < 1e-9 and r["reads"] > 100
    assert abs(r["taken_ms"] - 2.3) < 1e-9 and abs(r["taken_fraction"] - 2.3e-3 / r["seconds"]) < 1e-12
    assert abs(r["taken_over_1_ms_fraction"] - 2e-3 / r["seconds"]) < 1e-12      # the 2 ms gap only


def test_steal_is_the_8th_field_of_the_cpu_s_line_in_ms():
    hz = os.sysconf("SC_CLK_TCK")
    stat = ("cpu  837368 0 67874 422714 3505 0 1245 2876 0 0\n"
            "cpu0 358547 0 30627 277740 1091 0 297 1346 0 0\n"
            "cpu1 478821 0 37246 144973 2414 0 947 1530 0 0\n")
    assert rtsched.cpu_steal_ms(1, stat) == 1530 * 1e3 / hz and rtsched.cpu_steal_ms(0, stat) == 1346 * 1e3 / hz
    assert rtsched.cpu_steal_ms(7, stat) is None
    # this machine's: a count that only grows, and a pinned probe reports its change
    cpu = sorted(os.sched_getaffinity(0))[-1]
    assert rtsched.cpu_steal_ms(cpu) is not None
    (row,) = rtsched.run_probes([f"cfs+cpu{cpu}"], 0.2, True, False)
    assert row["steal_ms"] is not None and 0.0 <= row["steal_ms"] <= 1e3 * row["seconds"] + 20


def test_rt_throttling_reads_the_kernel_s_budget():
    thr = rtsched.rt_throttling()
    runtime = int(open("/proc/sys/kernel/sched_rt_runtime_us").read())
    period = int(open("/proc/sys/kernel/sched_rt_period_us").read())
    assert (thr["runtime_us"], thr["period_us"]) == (runtime, period)
    assert thr["stopped_ms_per_period"] == (None if runtime < 0 else (period - runtime) / 1e3)


def test_spin_stalls_in_bursts_measures_only_the_bursts():
    """Bursts below the RT budget: the rests between them (the sleeps) are not counted as gaps."""
    t, slept = [0.0], []

    def clock():
        t[0] += 1e-5
        return t[0]

    def sleep(s):
        slept.append(s)
        t[0] += s

    r = rtsched.spin_stalls(0.05, clock=clock, burst_s=0.02, rest_s=0.2, sleep=sleep)
    assert slept == [0.2, 0.2] and r["over_0.1_ms"] == 0 and abs(r["seconds"] - 0.05) < 1e-4


def test_machine_floor_sums_the_cpus_time_in_gaps_over_a_period(monkeypatch):
    """The estimate: the CPUs' summed share of time in gaps over 1 ms, times the periods; each CPU
    probed with the loop's policy; a probe that failed is an error, not a zero."""
    asked = []

    def probes(configs, seconds, spin, parallel):
        asked.append((configs, seconds, spin, parallel))
        return [{"config": c, "taken_fraction": 0.02, "taken_over_1_ms_fraction": 0.001 * (i + 1), "over_1_ms": 3,
                 "max_ms": 4.0, "taken_ms": 40.0, "steal_ms": 10.0 * i} for i, c in enumerate(configs)]

    monkeypatch.setattr(rtsched, "run_probes", probes)
    cpus = sorted(os.sched_getaffinity(0))
    f = rtsched.machine_floor(2.0, True, 100_000)
    assert asked == [([f"fifo+mlock+cpu{c}" for c in cpus], 2.0, True, True)]
    assert [c["cpu"] for c in f["per_cpu"]] == cpus and f["policy"] == "SCHED_FIFO"
    assert f["misses_estimate"] == round(sum(0.001 * (i + 1) for i in range(len(cpus))) * 100_000)
    assert [c["steal_ms"] for c in f["per_cpu"]] == [10.0 * i for i in range(len(cpus))]
    rtsched.machine_floor(1.0, False, 10)
    assert asked[-1][0] == [f"cfs+cpu{c}" for c in cpus]
    monkeypatch.setattr(rtsched, "run_probes", lambda c, *a: [{"config": c[0], "error": "Operation not permitted"}])
    with pytest.raises(rtsched.RtPermissionError, match="Operation not permitted"):
        rtsched.machine_floor(1.0, True, 10)


def test_probe_machine_reported_beside_the_run(exact_gen, capsys, monkeypatch):
    """The real probe (0.3 s on every CPU) before a real run: in the result, not in the verdict;
    misused, exit status 2."""
    rt = ["--target", "host", "--gen", str(exact_gen), "--realtime", "--duration", "0.3"]
    code, r, _ = cli_json(rt + ["--probe-machine", "0.3", "--max-deadline-misses", "300"], capsys, monkeypatch)
    mp = r["realtime"]["machine_probe"]
    assert code == 0 and r["bit_exact"] and mp["policy"] == "CFS" and mp["periods"] == 300
    assert [c["cpu"] for c in mp["per_cpu"]] == sorted(os.sched_getaffinity(0))
    assert all(0.0 <= c["taken_over_1_ms_fraction"] <= c["taken_fraction"] < 1.0 for c in mp["per_cpu"])
    assert all(c["steal_ms"] is not None and c["steal_ms"] >= 0 for c in mp["per_cpu"])
    for bad in (["--target", "host", "--gen", str(exact_gen), "--probe-machine", "1"], rt + ["--probe-machine", "0"]):
        code, _, err = cli_json(bad, capsys, monkeypatch)
        assert code == 2 and "--probe-machine" in err, (bad, err)
