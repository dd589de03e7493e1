"""``tiltctl soak``: one long host flight with faults both ways, checked step by step.

    res = run_soak(SoakSpec(ControllerArtefact(exact=True), Flight(maneuver(5), duration=1000.0)))
    res["bit_exact"], res["faults_match"], res["memory"], res["exit_status"]

The host firmware flies the flight's steps (duration / 1 ms) in lockstep on a pty behind hil.faults.FaultyTransport
(``fault_rate`` of the critical-path frames damaged in each direction). Nothing grows with the
length of the flight: each step's command (w, beta, status bits) is compared at once with the
in-process SIL controller stepped at the very state the firmware saw (the same comparison as
`tiltctl hil`, whose SIL run flies the same states when the two agree), the plant accumulates its
TT-MAE instead of keeping its states, the lockstep keeps no per-step arrays and the injector folds
its per-step records into counters. So the memory of both processes must stay flat. Sampled every
``sample_every`` steps: the resident set (VmRSS from /proc) of both, and for the harness what it
holds: bytes in use by malloc (glibc mallinfo2: numpy buffers, large objects) and Python's allocated
blocks (small objects, which live in pymalloc's own arenas). The harness's RSS alone is blind to a
leak smaller than the free heap the export leaves behind (tens of MiB: tests/hil/test_soak.py). The
growth from the first sample after the warm-up (``warmup`` of the flight) to the end is held to a
limit.

Verdict (exit status 1 when any fails): every command bit-exact, the fault accounting of
hil/faults.py holds (every fault counted), the firmware's RSS grows by at most
FIRMWARE_RSS_GROWTH_KIB, the harness's malloc bytes in use by at most HARNESS_HEAP_GROWTH_KIB and its
Python blocks by at most HARNESS_BLOCKS_GROWTH.
"""
from __future__ import annotations

import ctypes
import dataclasses
import gc
import os
import sys
import time
from pathlib import Path

import numpy as np

from hil.compare import compare_step
from tiltctl.app.hil_run import DT, ControllerArtefact, Flight, export_artefact, with_verdict

# The firmware is fixed-size C with no allocator: after the warm-up its pages are all touched, so
# any growth is a leak. 64 KiB (16 pages) leaves room for the kernel's pty buffers being counted.
FIRMWARE_RSS_GROWTH_KIB = 64
# The harness: 8 MiB of malloc and 100,000 Python blocks are ~8 bytes and 0.1 object per step of a
# million-step run, far below what keeping any per-step record would cost (~100 B, a few objects).
HARNESS_HEAP_GROWTH_KIB = 8192
HARNESS_BLOCKS_GROWTH = 100_000


@dataclasses.dataclass(frozen=True)
class SoakSpec:
    controller: ControllerArtefact
    flight: Flight                   # 1,000 s at 1 kHz: a million steps
    fault_rate: float = 0.01
    fault_seed: int = 1
    sample_every: int = 10_000
    warmup: float = 0.1              # fraction of the flight before the first memory reference sample
    step_timeout: float = 0.1        # s, before a resend (as `tiltctl hil --fault-rate`)
    firmware_gen: Path | None = None  # tests only: the firmware from another controller


def rss_kib(pid: int | None = None) -> int:
    """Resident set size of a process (default: this one) in KiB, from /proc/<pid>/status."""
    path = Path("/proc") / (str(pid) if pid else "self") / "status"
    for line in path.read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError(f"{path}: no VmRSS line")


class _MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                                     "fsmblks", "uordblks", "fordblks", "keepcost")]


def malloc_in_use_kib() -> int:
    """Bytes this process holds from malloc (in-use heap chunks + mmapped blocks), glibc mallinfo2."""
    libc = ctypes.CDLL(None)
    try:
        fn = libc.mallinfo2
    except AttributeError as exc:
        raise RuntimeError("the soak's memory check needs glibc >= 2.33 (mallinfo2)") from exc
    fn.restype = _MallInfo2
    mi = fn()
    return int((mi.uordblks + mi.hblkhd) // 1024)


class StepChecker:
    """The plant callback of the lockstep that first checks the target's command for state x_k
    against the SIL controller's at the same state, then advances the plant with it."""

    def __init__(self, sil, plant, x0, x_dot0) -> None:
        self.sil, self.plant = sil, plant
        self.x, self.x_dot = np.asarray(x0, np.float32), np.asarray(x_dot0, np.float32)
        self.mismatches = 0
        self.first_mismatch: dict | None = None
        self.status_counts: dict[int, int] = {}
        self.cost_max = 0

    def __call__(self, k: int, out):
        st, w, beta, _ = self.sil.step(k, self.x, self.x_dot)
        bad = compare_step(k, (out.w, out.beta, int(out.status)), (w, beta, st))    # a: target, b: SIL
        if bad is not None:
            self.mismatches += 1
            if self.first_mismatch is None:
                self.first_mismatch = bad
        self.status_counts[int(out.status)] = self.status_counts.get(int(out.status), 0) + 1
        self.cost_max = max(self.cost_max, int(out.cost))
        self.x, self.x_dot = self.plant(k, out)
        return self.x, self.x_dot


def memory_verdict(samples: list[dict], warmup_step: int) -> dict:
    """Growth of each process's RSS from the first sample at or after ``warmup_step`` to the last."""
    ref = next((s for s in samples if s["step"] >= warmup_step), samples[0])
    end = samples[-1]
    out = {"samples": samples, "reference_step": ref["step"]}
    for name, key, limit in (("firmware_rss", "firmware_kib", FIRMWARE_RSS_GROWTH_KIB),
                             ("harness_rss", "harness_kib", None),
                             ("harness_heap", "heap_kib", HARNESS_HEAP_GROWTH_KIB),
                             ("harness_blocks", "py_blocks", HARNESS_BLOCKS_GROWTH)):
        growth = end[key] - ref[key]
        out[name] = {"start": samples[0][key], "reference": ref[key], "end": end[key],
                     "max": max(s[key] for s in samples), "growth": growth, "growth_limit": limit,
                     "flat": None if limit is None else growth <= limit}
    return out


def run_soak(spec: SoakSpec, progress: bool = True) -> dict:
    from tiltctl.common.progress import bar as progress_bar

    from hil.build import build_firmware
    from hil.faults import MAX_RATE, FaultyTransport, reconcile
    from hil.lockstep import Link, run_lockstep
    from hil.plant_link import PlantLink, traj_dict
    from hil.sil import SilController
    from hil.transports import PtyTransport
    n_steps = spec.flight.steps
    if n_steps < 1:
        raise ValueError(f"--duration: expected at least one 1 ms step, found {spec.flight.duration} s")
    if not 0.0 < spec.fault_rate <= MAX_RATE:
        raise ValueError(f"--fault-rate: expected a rate in (0, {MAX_RATE}], found {spec.fault_rate}")
    if spec.sample_every < 1:
        raise ValueError(f"--sample-every: expected at least 1 step, found {spec.sample_every}")
    fl = spec.flight
    gen, source = export_artefact(spec.controller)
    traj = traj_dict(fl.trajectory)
    sil = SilController(gen)
    st = sil.init(traj, DT)
    if st != 0:
        raise RuntimeError(f"tilt_ctl_init of the SIL controller returned {st}")
    x0, xd0 = np.zeros(6, np.float32), np.zeros(6, np.float32)
    checker = StepChecker(sil, PlantLink(fl.trajectory, fl.challenges, fl.seed, DT, record=False), x0, xd0)
    fw = build_firmware("host", spec.firmware_gen or gen)
    transport = FaultyTransport(PtyTransport([str(fw)]), spec.fault_rate,
                                spec.fault_seed, delay_s=1.5 * spec.step_timeout, keep_log=False)
    samples: list[dict] = []
    bar = progress_bar(total=n_steps, desc="soak", unit="step", enabled=progress, mininterval=1.0)

    def sample(k: int) -> None:
        samples.append({"step": k, "harness_kib": rss_kib(), "heap_kib": malloc_in_use_kib(),
                        "py_blocks": sys.getallocatedblocks(), "firmware_kib": rss_kib(transport.proc.pid)})

    def on_step(k: int) -> None:
        if k % spec.sample_every == 0:
            sample(k)
        if k % 1000 == 999:
            bar.update(1000)

    # What ran before the soak may have left garbage: collected now, a full collection during the
    # flight cannot free it and hide a growth of live blocks behind the drop.
    gc.collect()
    t0 = time.perf_counter()
    with transport:
        link = Link(transport, None)
        try:
            res = run_lockstep(transport, traj, DT, n_steps, checker, x0, xd0, link=link, timeout_ms=5000,
                               target="host", step_timeout=spec.step_timeout, progress=on_step, record=False,
                               shutdown=False)
            sample(n_steps)
            link.shutdown()
        finally:
            link.close()
            bar.close()
    wall = time.perf_counter() - t0
    acc = reconcile(transport.injected_counts(), res)
    mem = memory_verdict(samples, int(spec.warmup * n_steps))
    result = {"target": "host", "controller": source, "gen_dir": str(gen), "steps": n_steps,
              "trajectory": fl.trajectory.name, "seed": fl.seed, "challenges": fl.challenges.names,
              "vehicle": fl.challenges.vehicle_name,
              "fault_rate": spec.fault_rate, "fault_seed": spec.fault_seed, "wall_s": wall,
              "steps_per_s": n_steps / wall, "bit_exact": checker.mismatches == 0,
              "mismatches": checker.mismatches, "first_mismatch": checker.first_mismatch,
              "status_counts": {str(k): v for k, v in sorted(checker.status_counts.items())},
              "step_cost_max": checker.cost_max, "faults_injected": transport.injected_counts(),
              "faults_match": acc["match"], "fault_accounting": acc, "memory": mem,
              **checker.plant.metrics(), "pid": os.getpid()}
    failed = []
    if checker.mismatches:
        fm = checker.first_mismatch
        failed.append(f"not bit-exact vs SIL: {checker.mismatches} steps differ, first at step {fm['step']} ({fm['field']})")
    if not acc["match"]:
        failed.append("fault accounting does not match: rows " + ", ".join(acc["mismatched"]))
    for name, what in (("firmware_rss", "firmware RSS (KiB)"), ("harness_heap", "harness malloc in use (KiB)"),
                       ("harness_blocks", "harness Python blocks")):
        m = mem[name]
        if not m["flat"]:
            failed.append(f"{what} grew by {m['growth']} (limit {m['growth_limit']}) from step "
                          f"{mem['reference_step']} to the end")
    return with_verdict(result, failed)


def print_soak(res: dict) -> None:
    fi = res["faults_injected"]
    print(f"soak: {res['steps']} host steps in {res['wall_s']:.0f} s ({res['steps_per_s']:.0f} steps/s), "
          f"TT-MAE {res['tt_mae']:.5f}{' (diverged)' if res['diverged'] else ''}")
    print(f"  bit-exact vs SIL at every step: {res['bit_exact']} ({res['mismatches']} mismatches)")
    print(f"  faults injected: {fi['total']} (h2t {sum(fi['h2t'].values())}, t2h {sum(fi['t2h'].values())}); "
          f"accounting {'matches' if res['faults_match'] else 'DOES NOT MATCH'}")
    mem = res["memory"]
    for name, what in (("firmware_rss", "firmware RSS, KiB"), ("harness_rss", "harness RSS, KiB"),
                       ("harness_heap", "harness malloc in use, KiB"), ("harness_blocks", "harness Python blocks")):
        m = mem[name]
        limit = "" if m["growth_limit"] is None else f", limit {m['growth_limit']}"
        print(f"  {what}: start {m['start']}, at step {mem['reference_step']} {m['reference']}, end {m['end']} "
              f"(growth {m['growth']}{limit})")
    v = res["verdict"]
    print("verdict: " + ("holds" if v["holds"] else "FAILED: " + "; ".join(v["failed"])))
