"""The real-time mode: the loop on the wall clock at the control rate, as a flight stack runs it,
instead of in lockstep.

    res = run_realtime(transport, traj, dt, n, plant_step, x0, x_dot0, initial=safe_command)
    res.extra["deadline_miss"], res.extra["latency_s"]        # per step

Schedule: step k's period starts at t_k = t_0 + k dt on the host's monotonic clock. At t_k the
harness sends TILT_STEP_IN(k, x_k) without waiting for anything, then integrates the plant over step
k with the command in force, u_applied(k), and waits (select, then a short spin) for t_{k+1}, taking
every reply that arrives meanwhile. The reply to step k is on time when it has arrived before
t_{k+1}, the end of its period: it is then the command of step k + 1. So the controller's command
for state k acts at step k + 1 (a one-step delay, as on a flight board where the actuators are
written at the next control instant), and step 0 flies ``initial`` (the controller's safe output:
hover speed, zero tilt). A reply that has not arrived by the end of its period is a deadline miss:
the previous command is held for one more step, as a flight stack would, and the reply is still
recorded (and compared) when it comes. Nothing is resent: a real flight stack never resends an old
state.

The comparison stays bit for bit: hil.sil.run_sil(..., delay=True, held=deadline_miss) models the
same one-step delay and holds the command on the same steps, so the SIL sees the same states and
must compute the same commands. A reply that never arrives (``tail_s`` after the last period) is
filled with a value no controller returns (status -128, NaN payload 0x7fc0dead), so it counts as a
mismatch: the run is not bit-exact when a command is unaccounted for.

The garbage collector is off during the loop (``no_gc``): a young-generation collection of this
process takes about 1 ms (median, measured on a 5 s flight), one period. Reference counting still
frees what the loop drops; what gc would find is collected after it. Real-time scheduling
(SCHED_FIFO, pinning, mlockall for the harness and the target) is hil/rtsched.py's, applied by
hil.targets.run_target(rt_priority=...).

Timing is the harness's: a reply is stamped when the harness reads it, so one that lands while the
plant is being integrated (about 0.1 ms a step) is stamped when that ends. ``latency_s`` is the
reply's time after its period began (t_k): a miss is a latency beyond one period. The send of step k
is late by the harness's oversleep (``send_late_s``; the deadlines stay on the fixed schedule), and
``round_trip_s`` is the reply's time after the send actually left.

Whose miss: the harness is one of the two ends of the loop, and on a shared or virtual machine it is
itself taken off its CPU (stretches of milliseconds). The loop records every stretch over
``HELD_UP_S`` in which the harness was not waiting as it meant to (a wait that overslept, or work that
took that long: the CPU was taken from it). A miss is the harness's when that lost time, between the
period's start and the reply's stamp, accounts for the lateness: without it the reply would have been
stamped before the period's end (``latency - lost <= period``). The rest are the target's or the
link's (which still includes the target's own CPU being taken). Both stay misses: the flight held the
command on them, and the verdict counts them all.
"""
from __future__ import annotations

import contextlib
import gc
import select
import time
from pathlib import Path

import numpy as np

from hil import protocol
from hil.lockstep import FAILSAFE, Link, LockstepError, LockstepResult, StepOut, _check_alive, decode_step_out, \
    upload_trajectory

LOST_STATUS = -128
LOST_BITS = np.uint32(0x7FC0DEAD)
# A stretch the harness lost: over its own work between two clock reads (send + plant step: p99.9
# 0.24 ms) and over a wait's usual wake-up lateness (p99 0.2 ms; both on a 5 s host flight, CFS).
HELD_UP_S = 5e-4


class HeldUp:
    """The stretches in which the harness was not running as it meant to (module docstring): call
    ``mark(now, slept)`` at each clock read, ``slept`` being how long it meant to wait since the last."""

    def __init__(self, threshold_s: float = HELD_UP_S) -> None:
        self.threshold, self.first, self.last = threshold_s, None, None
        self.starts: list[float] = []
        self.ends: list[float] = []

    def mark(self, now: float, slept: float = 0.0) -> None:
        if self.last is None:
            self.first = now
        else:
            lost = now - self.last - slept
            if lost > self.threshold:
                self.starts.append(now - lost)
                self.ends.append(now)
        self.last = now

    def lost_between(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The time lost within each window [a_i, b_i] (the stretches are disjoint and in order)."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        if not self.starts:
            return np.zeros_like(a)
        starts, ends = np.asarray(self.starts), np.asarray(self.ends)
        cum = np.concatenate([[0.0], np.cumsum(ends - starts)])

        def before(t: np.ndarray) -> np.ndarray:
            i = np.searchsorted(ends, t)                    # stretches 0..i-1 end before t
            into = np.clip(t - starts[np.minimum(i, len(starts) - 1)], 0.0, None)
            return cum[i] + np.where(i < len(starts), into, 0.0)

        return np.where(b > a, before(b) - before(a), 0.0)

    def summary(self) -> dict:
        lost = np.asarray(self.ends) - np.asarray(self.starts)
        return {"stretches": int(lost.size), "over_1_ms": int((lost > 1e-3).sum()),
                "lost_ms": float(lost.sum()) * 1e3, "max_ms": float(lost.max()) * 1e3 if lost.size else 0.0}


def misses_by_cause(miss: np.ndarray, latency_s: np.ndarray, lost_s: np.ndarray, period_s: float) -> np.ndarray:
    """Which misses are the harness's: those the harness's own lost time accounts for (module
    docstring). A reply that never came is not."""
    return miss & np.isfinite(latency_s) & (latency_s - lost_s <= period_s)


def _percentiles_ms(values: np.ndarray) -> dict:
    v = values[np.isfinite(values)]
    if not v.size:
        return {}
    return {**{f"p{p:g}": float(np.percentile(v, p)) * 1e3 for p in (50, 90, 99, 99.9)},
            "max": float(v.max()) * 1e3, "mean": float(v.mean()) * 1e3}


def latency_summary(latency_s: np.ndarray, miss: np.ndarray, period_s: float, send_late_s=None,
                    round_trip_s=None, harness_miss=None, held_up: dict | None = None) -> dict:
    """Percentiles (ms) of the reply latency after the period's start over the replies received,
    the deadline misses (and, given ``harness_miss``, whose they are), a histogram of the latency
    (counts per bin of ``period_s / 20``, up to 3 periods; later ones in the last bin), and the
    percentiles of the sends' lateness and of the round trips."""
    got = latency_s[np.isfinite(latency_s)]
    out = {"deadline_misses": int(miss.sum()), "replies_lost": int((~np.isfinite(latency_s)).sum()),
           "period_ms": period_s * 1e3, "latency_ms": _percentiles_ms(latency_s)}
    if harness_miss is not None:
        ours = int(np.asarray(harness_miss).sum())
        out["misses_by_cause"] = {"harness_held_up": ours, "target_or_link": out["deadline_misses"] - ours}
    if held_up is not None:
        out["harness_held_up"] = held_up
    if got.size:
        edges = np.arange(0, 3 * period_s + 1e-12, period_s / 20)
        counts, _ = np.histogram(np.minimum(got, edges[-1] - 1e-12), bins=edges)
        out["latency_histogram"] = {"bin_ms": period_s / 20 * 1e3, "counts": counts.tolist()}
    if send_late_s is not None:
        out["send_late_ms"] = _percentiles_ms(np.asarray(send_late_s))
    if round_trip_s is not None:
        out["round_trip_ms"] = _percentiles_ms(np.asarray(round_trip_s))
    return out


def run_realtime(transport, traj: dict, dt: float, n_steps: int, plant_step, x0, x_dot0, *, initial: StepOut,
                 period_s: float | None = None, timeout_ms: int = 0, boot_timeout: float = 10.0,
                 tlog_path: Path | None = None, target: str | None = None, link: Link | None = None,
                 shutdown: bool = False, spin_s: float = 0.0003, lead_s: float = 0.02,
                 tail_s: float = 0.2) -> LockstepResult:
    """Fly ``n_steps`` on the wall clock (period ``period_s``, default ``dt``); see the module
    docstring. Raises LockstepError when the target dies or the upload fails."""
    period = float(period_s or dt)
    own_link = link is None
    link = link or Link(transport, tlog_path)
    try:
        ack = upload_trajectory(link, traj, dt, timeout_ms=timeout_ms, boot_timeout=boot_timeout)
        w = np.zeros((n_steps, 4), np.float32)
        beta = np.zeros((n_steps, 4), np.float32)
        w.view(np.uint32)[:] = LOST_BITS
        beta.view(np.uint32)[:] = LOST_BITS
        status = np.full(n_steps, LOST_STATUS, np.int8)
        cost = np.zeros(n_steps, np.uint32)
        xs = np.zeros((n_steps, 6), np.float32)
        xds = np.zeros((n_steps, 6), np.float32)
        sent = np.full(n_steps, np.nan)
        scheduled = np.full(n_steps, np.nan)
        arrived = np.full(n_steps, np.nan)
        send_late = np.zeros(n_steps)
        miss = np.zeros(n_steps, bool)
        applied_from = np.full(n_steps, -1, np.int64)    # the step whose reply flew step k (-1: initial)
        replies: dict[int, StepOut] = {}
        stale = failsafe = 0
        x = np.asarray(x0, np.float32).copy()
        xd = np.asarray(x_dot0, np.float32).copy()
        applied, applied_k = initial, -1
        sock = _selectable(transport)
        held = HeldUp()

        def take(deadline: float) -> None:
            """Read replies until the monotonic time ``deadline`` (select, then a spin); past it, what
            has arrived is still read once, so a harness catching up after a stall stamps each reply
            when it first could, not when it is back on schedule."""
            nonlocal stale, failsafe
            while True:
                now = time.perf_counter()
                held.mark(now)
                left = deadline - now
                wait = max(0.0, left - spin_s) if sock is not None else 0.0
                if wait > 0:
                    select.select([sock], [], [], wait)
                    held.mark(time.perf_counter(), wait)
                m = link.recv(0.0)
                while m is not None:
                    t_read = time.perf_counter()
                    if m.get_type() == "TILT_STEP_OUT":
                        so = decode_step_out(m)
                        if so.status == FAILSAFE:
                            failsafe += 1
                        elif 0 <= so.step < n_steps and so.step not in replies:
                            replies[so.step] = so
                            arrived[so.step] = t_read
                        else:
                            stale += 1
                    m = link.recv(0.0)
                if left <= 0:
                    return

        t0 = time.perf_counter() + lead_s
        take(t0)
        with no_gc():   # see the module docstring
            for k in range(n_steps):
                t_k = t0 + k * period
                take(t_k)
                xs[k], xds[k] = x, xd
                link.send(protocol.pack_step_in(link.mav, k, x, xd))
                sent[k] = time.perf_counter()
                scheduled[k] = t_k
                send_late[k] = sent[k] - t_k
                if k > 0:
                    # the reply to step k-1 flies step k if it came before the end of its period, t_k
                    prev = k - 1
                    if prev in replies and arrived[prev] <= t_k:
                        applied, applied_k = replies[prev], prev
                    else:
                        miss[prev] = True
                applied_from[k] = applied_k
                x, xd = plant_step(k, applied)
                x = np.asarray(x, np.float32)
                xd = np.asarray(xd, np.float32)
                if k % 64 == 0:
                    _check_alive(transport)
            t_end = t0 + n_steps * period
            take(t_end)
            last = n_steps - 1
            if n_steps and not (last in replies and arrived[last] <= t_end):
                miss[last] = True
            # late replies still count for the comparison: wait a little for the stragglers
            deadline = t_end + tail_s
            while len(replies) < n_steps and time.perf_counter() < deadline:
                take(min(deadline, time.perf_counter() + 0.01))
        _check_alive(transport)
        wall = time.perf_counter() - t0
        for k, so in replies.items():
            w[k], beta[k], status[k], cost[k] = so.w, so.beta, so.status, so.cost
        latency = arrived - scheduled
        round_trip = arrived - sent
        lost = held.lost_between(scheduled, np.where(np.isfinite(arrived), arrived, scheduled))
        harness_miss = misses_by_cause(miss, latency, lost, period)
        st = link.request_status()
        if shutdown:
            link.shutdown()
        summary = latency_summary(latency, miss, period, send_late, round_trip, harness_miss, held.summary())
        return LockstepResult(target=target or getattr(transport, "name", "link"), steps=n_steps, w=w, beta=beta,
                              status=status, cost=cost, x_in=xs, x_dot_in=xds, wall_s=wall, stale=stale,
                              recoveries={"failsafe_frames": failsafe, "discarded": stale},
                              cost_unit=ack.get("cost_unit"), ack=ack, link_status=st,
                              extra={"realtime": summary, "latency_s": latency, "deadline_miss": miss,
                                     "send_late_s": send_late, "round_trip_s": round_trip, "applied_from": applied_from,
                                     "harness_lost_s": lost, "harness_miss": harness_miss,
                                     "board_messages": list(link.board_messages)})
    finally:
        if own_link:
            link.close()


@contextlib.contextmanager
def no_gc():
    """The cyclic garbage collector off (and what exists frozen out of its view) for a block."""
    was = gc.isenabled()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()
        gc.unfreeze()


def _selectable(transport):
    """What select() can wait on for this transport's input (None: poll it)."""
    inner = getattr(transport, "inner", transport)
    for attr in ("_master", "_sock"):
        fd = getattr(inner, attr, None)
        if fd is not None:
            return fd
    ser = getattr(inner, "_ser", None)
    return ser.fileno() if ser is not None and hasattr(ser, "fileno") else None
