"""Running reproduce's stages on every core: each stage is a set of parts, a part is one function run
in a worker process, and a part starts as soon as the parts it needs have finished.

A ``Part`` is a top-level function ``fn(ctx, **kwargs) -> dict`` (picklable: the spawn start method
imports it by name in the worker); it exchanges data with other parts through files under the run's
folder only (models, data sets), never through memory. ``after`` names what it waits for: a stage
(all of that stage's parts, merged) or a part, as "stage.part". A ``Stage``'s ``merge(ctx, parts)``
runs in this process on the parts' results (figures, checks) and gives the stage's result.

Which ready part starts next: the one with the longest chain of estimated seconds (``est``) still
ahead of it, so the longest dependency chain never waits behind short work. A part that raises fails
its stage; the stages and parts that need it are not run (reported as such).
"""
from __future__ import annotations

import concurrent.futures
import dataclasses
import multiprocessing
import os
import resource
import time
import traceback
from typing import Callable

# One BLAS/OpenMP thread per worker: with a worker per core, more threads only oversubscribe.
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@dataclasses.dataclass(frozen=True)
class Part:
    name: str
    fn: Callable
    kwargs: dict = dataclasses.field(default_factory=dict)
    after: tuple = ()         # stage names or "stage.part"
    est: float = 10.0         # estimated seconds (scheduling priority only)


@dataclasses.dataclass(frozen=True)
class Stage:
    name: str
    parts: tuple
    merge: Callable | None = None     # merge(ctx, {part: result}) -> dict; None: the one part's result

    def __post_init__(self):
        if self.merge is None and len(self.parts) != 1:
            raise ValueError(f"stage {self.name}: several parts need a merge")


def _cpu_s() -> float:
    """CPU seconds of this process and of its finished children (compilers, QEMU, firmware)."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _call(fn, ctx_fields: dict, kwargs: dict, make_ctx) -> tuple:
    """In the worker: run one part; (result or None, traceback or None, wall s, start time, CPU s)."""
    for k, v in WORKER_ENV.items():
        os.environ.setdefault(k, v)
    t0, c0 = time.time(), _cpu_s()
    try:
        res, tb = fn(make_ctx(**ctx_fields), **kwargs), None
    except Exception:   # noqa: BLE001 - reported as the stage's failure
        res, tb = None, traceback.format_exc()
    return res, tb, time.time() - t0, t0, _cpu_s() - c0


def _graph(stages: list) -> tuple:
    """{"stage.part": (stage, part)}, each part's set of parts it waits for, and its priority
    (the longest chain of estimated seconds from its start to the end of the run)."""
    parts = {f"{s.name}.{p.name}": (s, p) for s in stages for p in s.parts}
    by_stage = {s.name: s for s in stages}
    deps = {}
    for key, (_, p) in parts.items():
        deps[key] = set()
        for a in p.after:
            if a not in by_stage and a not in parts:
                raise ValueError(f"part {key}: waits for {a!r}, which is neither a stage nor a part")
            deps[key] |= {f"{a}.{q.name}" for q in by_stage[a].parts} if a in by_stage else {a}
    users = {k: [u for u in parts if k in deps[u]] for k in parts}
    chain: dict = {}

    def ahead(k) -> float:
        if k not in chain:
            chain[k] = parts[k][1].est + max((ahead(u) for u in users[k]), default=0.0)
        return chain[k]
    return parts, deps, ahead


class _Inline:
    """workers=1: the parts run one after the other in this process (same order rule)."""

    def submit(self, fn, *args):
        f = concurrent.futures.Future()
        f.set_result(fn(*args))
        return f

    def shutdown(self, **_):
        pass


def run_stages(stages: list, ctx, ctx_fields: dict, make_ctx, workers: int = 2, on_stage=None,
               log=print) -> dict:
    """Run every part; returns {stage: result dict} in ``stages`` order, each with "stage_wall_s"
    (first part's start to merge), "parts" ({part: {"wall_s", "start_s"}}) and, on failure, "error"."""
    parts, deps, ahead = _graph(stages)
    by_stage = {s.name: s for s in stages}

    t_run = time.time()
    done, failed, results = {}, {}, {}
    stage_out: dict = {}
    pending = set(parts)
    running: dict = {}
    pool = _Inline() if workers <= 1 else concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context("spawn"))

    def finish_stage(s):
        res = {p.name: results[f"{s.name}.{p.name}"] for p in s.parts}
        times = {p.name: done[f"{s.name}.{p.name}"] for p in s.parts}
        t1 = time.time()
        try:
            data = s.merge(ctx, res) if s.merge else dict(next(iter(res.values())))
        except Exception as exc:   # noqa: BLE001 - a failed merge fails its stage
            data = {"error": str(exc), "traceback": traceback.format_exc(), "checks": []}
            failed[s.name] = data["error"]
        start = min(t["start"] for t in times.values())
        data["stage_wall_s"] = max(t["start"] + t["wall_s"] for t in times.values()) + (time.time() - t1) - start
        data["parts"] = {n: {"wall_s": t["wall_s"], "start_s": t["start"] - t_run, "cpu_s": t["cpu_s"]}
                         for n, t in times.items()}
        data["stage_busy_s"] = sum(t["wall_s"] for t in times.values())
        stage_out[s.name] = data
        if on_stage:
            on_stage(s.name, data)

    def fail_stage(s, why: str, tb: str = ""):
        if s.name in stage_out:
            return
        stage_out[s.name] = {"error": why, "traceback": tb or why, "checks": [], "stage_wall_s": 0.0}
        failed[s.name] = why
        if on_stage:
            on_stage(s.name, stage_out[s.name])

    try:
        while pending or running:
            blocked = [k for k in pending if any(d in failed or parts[d][0].name in failed for d in deps[k])]
            for k in blocked:
                pending.discard(k)
                bad = sorted(d for d in deps[k] if d in failed or parts[d][0].name in failed)
                failed[k] = f"not run: needs {', '.join(bad)}, which failed"
                fail_stage(parts[k][0], f"part {k} {failed[k]}")
            ready = sorted((k for k in pending if deps[k] <= set(done)), key=ahead, reverse=True)
            while ready and len(running) < max(1, workers):
                k = ready.pop(0)
                pending.discard(k)
                s, p = parts[k]
                log(f"[reproduce] {k} ...")
                running[pool.submit(_call, p.fn, ctx_fields, p.kwargs, make_ctx)] = k
            if not running:
                if pending:
                    raise ValueError(f"parts that wait for each other: {sorted(pending)}")
                break
            finished, _ = concurrent.futures.wait(list(running), return_when=concurrent.futures.FIRST_COMPLETED)
            for f in finished:
                k = running.pop(f)
                s, p = parts[k]
                res, tb, wall, start, cpu = f.result()
                log(f"[reproduce] {k} {'done' if tb is None else 'FAILED'} ({wall:.0f} s)")
                if tb is not None:
                    failed[k] = tb.strip().splitlines()[-1]
                    fail_stage(s, f"part {p.name}: {failed[k]}", tb)
                    continue
                done[k] = {"wall_s": wall, "start": start, "cpu_s": cpu}
                results[k] = res
                if s.name not in stage_out and all(f"{s.name}.{q.name}" in done for q in s.parts):
                    finish_stage(s)
    finally:
        pool.shutdown(cancel_futures=True)
    return {s.name: stage_out[s.name] for s in stages if s.name in stage_out}


def makespan(stages: list, seconds: dict, workers: int) -> float:
    """The wall time of the same schedule (dependencies, priority rule) on ``workers`` cores with
    nothing else running, if each part took ``seconds["stage.part"]`` (e.g. its measured CPU seconds:
    an estimate of an idle machine's wall time from a loaded one, where wall times stretch)."""
    parts, deps, ahead = _graph(stages)
    t, end, running, pending = 0.0, {}, {}, set(parts)
    while pending or running:
        ready = sorted((k for k in pending if all(d in end and end[d] <= t for d in deps[k])), key=ahead, reverse=True)
        while ready and len(running) < workers:
            k = ready.pop(0)
            pending.discard(k)
            running[k] = t + seconds.get(k, 0.0)
        k = min(running, key=running.get)
        t = running.pop(k)
        end[k] = t
    return t
