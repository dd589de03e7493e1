"""Real-time scheduling for the real-time HIL mode, and what this machine's scheduler allows.

    apply(priority=50, cpu=1, lock_memory=True)          # this process: SCHED_FIFO 50, CPU 1, mlockall
    apply(priority=51, cpu=1, pid=proc.pid)              # another process (the host firmware)
    sleep_jitter(1e-3, 5000, busy_tail_s=3e-4)           # a 1 kHz loop's wake-up lateness, in ms
    spin_stalls(10.0)                                    # the gaps a loop that never sleeps still sees

A 1 kHz loop on a general-purpose kernel misses its period when the scheduler wakes it late: under
CFS a woken task waits behind others on its CPU (and a sleep is rounded up by the task's 50 us
timer slack). SCHED_FIFO puts the harness and the firmware ahead of every normal task and gives
them no timer slack; pinning keeps them off a migrating CPU; mlockall keeps page faults out of the
loop. Each needs CAP_SYS_NICE / CAP_IPC_LOCK (root): ``apply`` raises RtPermissionError with the
reason when they are refused, never runs on silently without them.
"""
from __future__ import annotations

import ctypes
import os
import time
from pathlib import Path

import numpy as np

MCL_CURRENT, MCL_FUTURE = 1, 2


class RtPermissionError(PermissionError):
    """Real-time scheduling was refused (not root, no CAP_SYS_NICE, RLIMIT_RTPRIO, a container)."""


def apply(priority: int, cpu: int | None = None, lock_memory: bool = False, pid: int = 0) -> dict:
    """SCHED_FIFO at ``priority`` (1-99) for ``pid`` (0: this process), pinned to ``cpu`` if given,
    its memory locked if ``lock_memory`` (this process only). What was set, as a dict."""
    if not 1 <= priority <= 99:
        raise ValueError(f"real-time priority {priority}: expected 1..99 (SCHED_FIFO)")
    who = "this process" if pid == 0 else f"process {pid}"
    try:
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError as e:
        raise RtPermissionError(f"SCHED_FIFO priority {priority} refused for {who} ({e.strerror}): run as root "
                                f"or grant CAP_SYS_NICE (or raise RLIMIT_RTPRIO, ulimit -r)") from None
    out = {"policy": "SCHED_FIFO", "priority": priority, "cpu": None, "memory_locked": False}
    if cpu is not None:
        try:
            os.sched_setaffinity(pid, {cpu})
        except OSError as e:
            raise RtPermissionError(f"pinning {who} to CPU {cpu} refused ({e.strerror}); this machine has "
                                    f"CPUs {sorted(os.sched_getaffinity(0))}") from None
        out["cpu"] = cpu
    if lock_memory:
        if pid != 0:
            raise ValueError("lock_memory is for this process only (mlockall)")
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
            err = ctypes.get_errno()
            raise RtPermissionError(f"mlockall refused ({os.strerror(err)}): run as root or grant CAP_IPC_LOCK "
                                    f"(or raise RLIMIT_MEMLOCK, ulimit -l)")
        out["memory_locked"] = True
    return out


def wait_until(deadline: float, busy_tail_s: float = 0.0) -> None:
    """Sleep until ``busy_tail_s`` before the perf_counter time ``deadline``, then spin to it."""
    left = deadline - time.perf_counter() - busy_tail_s
    if left > 0:
        time.sleep(left)
    while time.perf_counter() < deadline:
        pass


def sleep_jitter(period_s: float = 1e-3, n: int = 5000, busy_tail_s: float = 0.0) -> dict:
    """A loop waking at t_0 + k period (a fixed schedule): the wake-ups' lateness after their
    instant, in ms (percentiles, max) and the count beyond 0.1, 0.5 and 1 period."""
    late = np.zeros(n)
    t0 = time.perf_counter() + period_s
    for k in range(n):
        t_k = t0 + k * period_s
        wait_until(t_k, busy_tail_s)
        late[k] = time.perf_counter() - t_k
    ms = late * 1e3
    return {"n": n, "period_ms": period_s * 1e3, "busy_tail_ms": busy_tail_s * 1e3,
            **{f"p{p:g}": float(np.percentile(ms, p)) for p in (50, 99, 99.9)}, "max": float(ms.max()),
            **{f"over_{f:g}_period": int((late > f * period_s).sum()) for f in (0.1, 0.5, 1.0)}}


def spin_stalls(seconds: float = 5.0, clock=time.perf_counter, burst_s: float | None = None,
                rest_s: float = 0.2, sleep=time.sleep) -> dict:
    """A loop that never sleeps, reading the clock as fast as it can: every gap between two reads
    is time the CPU was taken from it (an interrupt, another task, or the hypervisor running
    something else on this virtual CPU). Gap counts beyond 0.1, 0.5 and 1 ms, the largest in ms,
    over ``seconds`` of spinning; the share of that time taken in gaps beyond 0.1 ms
    (``taken_fraction``) and in gaps beyond 1 ms (``taken_over_1_ms_fraction``: a 1 kHz loop loses
    about one period per millisecond of those, so it estimates that loop's misses). Under SCHED_FIFO the kernel's RT
    throttling (``rt_throttling()``) stops a task that never sleeps for the rest of each period
    (50 ms a second by default): give ``burst_s`` below the RT budget and the probe spins in bursts
    of it with ``rest_s`` of sleep between them (not measured), so a FIFO probe sees only what even
    SCHED_FIFO cannot hold off."""
    import gc
    gc_was = gc.isenabled()
    gc.disable()
    try:
        counts, largest, reads, spun, taken, taken_1ms = [0, 0, 0], 0.0, 0, 0.0, 0.0, 0.0
        while spun < seconds:
            burst = min(seconds - spun, burst_s or seconds)
            start = last = clock()
            while last - start < burst:
                now = clock()
                gap = now - last
                if gap > 1e-4:
                    counts[0] += 1
                    counts[1] += gap > 5e-4
                    counts[2] += gap > 1e-3
                    largest = max(largest, gap)
                    taken += gap
                    taken_1ms += gap if gap > 1e-3 else 0.0
                last = now
                reads += 1
            spun += last - start
            if spun < seconds:
                sleep(rest_s)
    finally:
        if gc_was:
            gc.enable()
    return {"seconds": spun, "burst_s": burst_s, "reads": reads, "over_0.1_ms": counts[0], "over_0.5_ms": counts[1],
            "over_1_ms": counts[2], "max_ms": largest * 1e3,
            "taken_ms": taken * 1e3, "taken_fraction": taken / spun if spun else 0.0,
            "taken_over_1_ms_fraction": taken_1ms / spun if spun else 0.0}


def rt_throttling() -> dict:
    """The kernel's RT throttling: SCHED_FIFO tasks together get ``runtime_us`` of every
    ``period_us`` on a CPU (-1: unlimited); a task that never sleeps is stopped for the rest."""
    def read(name: str) -> int | None:
        try:
            return int(open(f"/proc/sys/kernel/{name}").read())
        except (OSError, ValueError):
            return None
    runtime, period = read("sched_rt_runtime_us"), read("sched_rt_period_us")
    stop = None if runtime is None or period is None or runtime < 0 else (period - runtime) / 1e3
    return {"runtime_us": runtime, "period_us": period, "stopped_ms_per_period": stop}


CONFIGS = {   # name: (SCHED_FIFO priority or 0, pinned CPU or None, mlockall, busy tail in s)
    "cfs": (0, None, False, 0.0),
    **{f"cfs+cpu{c}": (0, c, False, 0.0) for c in sorted(os.sched_getaffinity(0))},
    "cfs+tail": (0, None, False, 3e-4),
    "fifo": (50, None, False, 0.0),
    "fifo+mlock": (50, None, True, 0.0),
    **{f"fifo+mlock+cpu{c}": (50, c, True, 0.0) for c in sorted(os.sched_getaffinity(0))},
    **{f"fifo+mlock+cpu{c}+tail": (50, c, True, 3e-4) for c in sorted(os.sched_getaffinity(0))},
}


def cpu_steal_ms(cpu: int, stat: str | None = None) -> float | None:
    """The time the hypervisor reports it ran something else on virtual CPU ``cpu`` since boot
    (/proc/stat's 8th field of ``cpuN``, in USER_HZ ticks), in ms; None where the line is missing."""
    text = stat if stat is not None else Path("/proc/stat").read_text()
    for line in text.splitlines():
        f = line.split()
        if f and f[0] == f"cpu{cpu}" and len(f) > 8:
            return int(f[8]) * 1e3 / os.sysconf("SC_CLK_TCK")
    return None


def _one(config: str, seconds: float, spin: bool = False) -> dict:
    prio, cpu, lock, tail = CONFIGS[config]
    if prio:
        apply(prio, cpu, lock)
    elif cpu is not None:
        os.sched_setaffinity(0, {cpu})
    if spin:
        thr = rt_throttling()
        budget_s = None if not prio or thr["stopped_ms_per_period"] is None else thr["runtime_us"] / 1e6
        steal0 = None if cpu is None else cpu_steal_ms(cpu)
        row = {"config": config, **spin_stalls(seconds, burst_s=None if budget_s is None else 0.8 * budget_s)}
        # a pinned probe: of the time taken from it, what the hypervisor itself counted as stolen
        # (the rests between FIFO bursts included; USER_HZ ticks, 10 ms here)
        steal1 = None if cpu is None else cpu_steal_ms(cpu)
        row["steal_ms"] = None if steal0 is None or steal1 is None else steal1 - steal0
        return row
    return {"config": config, **sleep_jitter(1e-3, int(seconds * 1000), tail)}


def run_probes(configs: list[str], seconds: float, spin: bool, parallel: bool) -> list[dict]:
    """Each configuration in a child process of its own (so a SCHED_FIFO one leaves this process and
    the next untouched), one after another or all at once; a row per configuration, with the load
    average at its start, or its error."""
    import json
    import subprocess
    import sys
    rows = []

    def start(c: str):
        return subprocess.Popen([sys.executable, "-m", "hil.rtsched", "--one", c, "--seconds", str(seconds),
                                 *(["--spin"] if spin else [])], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)

    def finish(c: str, p, load: float) -> None:
        out, err = p.communicate()
        if p.returncode != 0:
            rows.append({"config": c, "error": err.strip().splitlines()[-1] if err.strip() else p.returncode})
        else:
            rows.append({**json.loads(out.strip().splitlines()[-1]), "load_1min": load})

    if parallel:
        load = os.getloadavg()[0]
        for c, p in [(c, start(c)) for c in configs]:
            finish(c, p, load)
    else:
        for c in configs:
            load = os.getloadavg()[0]
            finish(c, start(c), load)
    return rows


def machine_floor(seconds: float, fifo: bool, periods: int) -> dict:
    """The spin probe on every CPU at once (SCHED_FIFO in bursts, or CFS, as the loop will run) just
    before a real-time loop of 1 ms periods: how often each CPU was taken, and the misses that
    predicts in ``periods`` periods. A gap of more than a period on either CPU (the harness's or the
    target's) costs about one period per millisecond, shorter ones fit in the slack: the estimate is
    the CPUs' summed share of time in gaps over 1 ms times the periods. Of the machine, not a verdict."""
    cpus = sorted(os.sched_getaffinity(0))
    rows = run_probes([f"{'fifo+mlock' if fifo else 'cfs'}+cpu{c}" for c in cpus], seconds, True, True)
    bad = [r for r in rows if "error" in r]
    if bad:
        raise RtPermissionError(f"the machine probe failed on {bad[0]['config']}: {bad[0]['error']}")
    keys = ("taken_fraction", "taken_over_1_ms_fraction", "over_1_ms", "max_ms", "taken_ms", "steal_ms")
    per_cpu = [{"cpu": c, **{k: r.get(k) for k in keys}} for c, r in zip(cpus, rows)]
    lost = sum(r["taken_over_1_ms_fraction"] for r in per_cpu)
    return {"seconds": seconds, "policy": "SCHED_FIFO" if fifo else "CFS", "per_cpu": per_cpu,
            "misses_estimate": round(lost * periods), "periods": periods}


def main(argv=None) -> int:
    """Each configuration of CONFIGS in a child process of its own (so a SCHED_FIFO one leaves the
    next untouched): the 1 kHz loop's lateness distribution, with the load average beside it."""
    import argparse
    import json
    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--seconds", type=float, default=5.0, help="per configuration (default 5)")
    ap.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    ap.add_argument("--spin", action="store_true",
                    help="instead of the sleeping 1 kHz loop, a loop that never sleeps (spin_stalls): the gaps "
                         "in which the CPU was taken from it, the floor under any loop's lateness (a +tail "
                         "configuration is the same as its plain one here; a fifo one spins in bursts below the "
                         "RT throttling budget)")
    ap.add_argument("--parallel", action="store_true",
                    help="run the configurations at the same time (e.g. one pinned probe per CPU, as the "
                         "harness and the firmware are), not one after another")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(_one(args.one, args.seconds, args.spin)))
        return 0
    rows = run_probes(args.configs, args.seconds, args.spin, args.parallel)
    if args.spin:
        thr = rt_throttling()
        if thr["stopped_ms_per_period"]:
            print(f"RT throttling on (kernel.sched_rt_runtime_us = {thr['runtime_us']} of {thr['period_us']}): a "
                  f"SCHED_FIFO loop that never sleeps would be stopped {thr['stopped_ms_per_period']:g} ms each "
                  "period, so the fifo rows spin in bursts of 0.8 x the budget (rests not measured)")
        print(f"{'config':22s} {'s':>5s} {'reads':>10s} {'>0.1ms':>7s} {'>0.5ms':>7s} {'>1ms':>5s} {'max ms':>7s} "
              f"{'taken%':>7s} {'taken ms':>8s} {'steal ms':>8s} {'load':>5s}")
        for r in rows:
            steal = "-" if r.get("steal_ms") is None else f"{r['steal_ms']:.0f}"
            print(f"{r['config']:22s} error: {r['error']}" if "error" in r else
                  f"{r['config']:22s} {r['seconds']:5g} {r['reads']:10d} {r['over_0.1_ms']:7d} {r['over_0.5_ms']:7d} "
                  f"{r['over_1_ms']:5d} {r['max_ms']:7.3f} {100 * r['taken_fraction']:7.3f} {r['taken_ms']:8.1f} "
                  f"{steal:>8s} {r['load_1min']:5.2f}")
        print("taken ms: time in gaps over 0.1 ms; steal ms (pinned rows): what the hypervisor counted as run "
              "elsewhere on that virtual CPU meanwhile. The rest of the taken time is interrupts, other tasks, "
              "or host time the hypervisor does not count")
        return 0
    print(f"{'config':22s} {'n':>6s} {'p50 ms':>7s} {'p99':>7s} {'p99.9':>7s} {'max':>7s} {'>0.1T':>6s} "
          f"{'>0.5T':>6s} {'>1T':>5s} {'load':>5s}")
    for r in rows:
        if "error" in r:
            print(f"{r['config']:22s} error: {r['error']}")
            continue
        print(f"{r['config']:22s} {r['n']:6d} {r['p50']:7.3f} {r['p99']:7.3f} {r['p99.9']:7.3f} {r['max']:7.3f} "
              f"{r['over_0.1_period']:6d} {r['over_0.5_period']:6d} {r['over_1_period']:5d} {r['load_1min']:5.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


class RealtimeScheduling:
    """A context: the harness (this process) and the target's process under SCHED_FIFO for the
    real-time loop, back to their former policy, CPUs and unlocked memory afterwards (the SIL
    reference and the report that follow need no real-time priority).

    The target gets ``priority + 1``: when its input arrives it preempts the harness (which is
    integrating the plant meanwhile), so its reply is not queued behind the harness's work. Both are
    pinned to ``cpu`` (default: the last CPU): a woken SCHED_FIFO task on its own CPU runs at once,
    and a second CPU stays for everything else on the machine (the pty's kernel worker among it)."""

    def __init__(self, priority: int, target_pid: int | None, cpu: int | None = None) -> None:
        self.priority, self.target_pid = priority, target_pid
        self.cpu = max(os.sched_getaffinity(0)) if cpu is None else cpu
        self.applied: dict = {}
        self._saved = None

    def __enter__(self):
        self._saved = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, os.sched_getaffinity(0))
        try:
            self.applied["harness"] = apply(self.priority, self.cpu, lock_memory=True)
            if self.target_pid is not None:
                self.applied["target"] = apply(min(99, self.priority + 1), self.cpu, pid=self.target_pid)
        except BaseException:
            self._restore()
            raise
        return self

    def __exit__(self, *exc):
        self._restore()
        return False

    def _restore(self) -> None:
        policy, prio, cpus = self._saved
        try:
            ctypes.CDLL(None).munlockall()
            os.sched_setscheduler(0, policy, os.sched_param(prio))
            os.sched_setaffinity(0, cpus)
        except OSError:  # pragma: no cover - restoring what was set a moment ago
            pass

