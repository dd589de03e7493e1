"""One call per HIL level, for the `tiltctl hil` command and the end-to-end tests.

    out = run_target("f405", gen_dir, traj, dt, n_steps, make_plant, x0, x_dot0)
    out["bit_exact"], out["mismatches"], out["steps_per_s"], out["step_instructions_max"]

target: "sil" (in-process), "host" (host firmware on a pty), a QEMU board of hil.boards.BOARDS
("m4f": mps2-an386, "m7": mps2-an500, "f405": netduinoplus2), "serial" (a real board on `port` at
`baud`, flashed with the image of the same controller). make_plant() must return a fresh plant
callable plant_step(k, out) -> (x, x_dot) for each run: every level except "sil" is also run
against a SIL reference with its own plant, and the two runs' actuator commands are compared bit
for bit.

realtime=True (not for "sil") runs hil/realtime.py instead of the lockstep: TILT_STEP_IN each
period of the wall clock, the command for state k flying step k + 1, deadline misses holding the
previous command. The SIL reference is then run afterwards with the same one-step delay and the
target's misses replayed (hil.sil.run_sil(delay=True, held=...)), so the comparison is still bit for
bit. On QEMU the m4f uses its wall-clock build (m4f-rt) under ``-icount shift=7,align=off,sleep=on``
(idle virtual time follows the host clock, so the firmware's failsafe timer is real time); m7 and
f405 have no such build and run their lockstep build (their board clock then stands still while
they wait: the failsafe cannot fire, the answers are the same). The result adds ``realtime``:
deadline misses, replies lost, latency percentiles and histogram, and, with a port, the link's byte
budget per period.

link is the byte path. A QEMU board ("semihost" or "uart"; default: the board's first,
hil/boards.py): every board runs its semihosting-link build (m4f-semihost, m7-semihost, f405-semihost:
a frame per trap through two host FIFOs, the same step code) unless link="uart"; the real-time mode
always runs on the UART. The
host firmware: "pty" (default) or "socket" (a Unix socket pair: no kernel worker between the two
processes, hil.transports.SocketTransport). The result's ``link`` names it (None for sil, serial).

fault_rate > 0 (lockstep only, not for "sil") wraps the link in hil.faults.FaultyTransport(rate,
fault_seed): the lockstep frames are damaged in both directions, the host recovers, and the result
adds `faults_injected` (counts by direction and kind), `recoveries` (resends, discards, bad frames,
the target's counters) and `faults_match` (the accounting rule of hil/faults.py holds); `bit_exact`
must stay true. The step timeout is then shortened (`step_timeout`, default 0.1 s on every target:
a step answers within a millisecond on each link, QEMU's included, so that is a hundred times the
need; a later answer on a loaded machine is a spurious timeout, which the accounting counts exactly)
and the firmware's failsafe timeout lengthened (5 s, unless timeout_ms is given) so that a
recovery never trips the failsafe.
"""
from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np

from hil.boards import BOARDS, HOST_LINKS
from hil.build import build_firmware
from hil.faults import FaultyTransport, reconcile
from hil.compare import compare_runs, envelope_counts
from hil.errors import TargetError, tail
from hil.lockstep import Link, LockstepResult, StepOut, run_lockstep
from hil.sil import SilController, run_sil
from hil.transports import (QEMU_ICOUNT, QEMU_RT_ICOUNT, PtyTransport, QemuSemihostTransport,  # noqa: F401 - the
                            QemuTransport, SerialTransport, SocketTransport)                  # icounts re-exported


FAULT_STEP_TIMEOUT_S = 0.1     # the step timeout under fault injection (the module docstring says why)
TARGETS = ("sil", "host", *BOARDS, "serial")




def board_link(target: str, link: str | None, realtime: bool) -> str | None:
    """The byte path a target runs on (None for sil and serial): ``link``, or the default. The host
    firmware: a pty (default) or a socket pair. A QEMU board: its default (hil/boards.py), but the
    real-time mode always takes the UART (the semihosting link has no read timeout)."""
    if target == "host":
        if link not in (None, *HOST_LINKS):
            raise ValueError(f"link={link!r}: target host has {', '.join(HOST_LINKS)}")
        return link or HOST_LINKS[0]
    if target not in BOARDS:
        if link is not None:
            raise ValueError(f"link={link!r}: only the host and a QEMU board ({', '.join(BOARDS)}) have a "
                             f"choice of link")
        return None
    links = BOARDS[target].links()
    if link is None:
        return "uart" if realtime else links[0]
    if link not in links:
        raise ValueError(f"link={link!r}: target {target} has {', '.join(links)}")
    if realtime and link != "uart":
        raise ValueError("the real-time mode runs on the UART: the semihosting link has no read timeout")
    return link


def _transport(target: str, fw_gen: Path, port: str | None, baud: int, realtime: bool, link: str | None = None):
    if target == "host":
        cls = SocketTransport if board_link(target, link, realtime) == "socket" else PtyTransport
        return cls([str(build_firmware("host", fw_gen))])
    if target in BOARDS:
        b = BOARDS[target]
        if board_link(target, link, realtime) == "semihost":
            return QemuSemihostTransport(build_firmware(b.semihost_build, fw_gen), icount=QEMU_ICOUNT,
                                         machine=b.machine, cpu=b.cpu)
        rt = realtime and b.rt_build is not None
        elf = build_firmware(b.rt_build if rt else b.qemu_build, fw_gen)
        return QemuTransport(elf, icount=QEMU_RT_ICOUNT if rt else QEMU_ICOUNT, machine=b.machine, cpu=b.cpu)
    if target == "serial":
        if not port:
            raise ValueError("target 'serial' needs port=")
        return SerialTransport(port, baud)
    raise ValueError(f"unknown target {target!r} ({', '.join(TARGETS)})")


def run_target(target: str, gen_dir: Path, traj: dict, dt: float, n_steps: int, make_plant, x0, x_dot0,
               *, port: str | None = None, baud: int = 921600, tlog_path: Path | None = None,
               timeout_ms: int = 0, reference: LockstepResult | None = None,
               fault_rate: float = 0.0, fault_seed: int = 0, fault_kinds=None,
               step_timeout: float | None = None, firmware_gen_dir: Path | None = None,
               realtime: bool = False, realtime_transport=None, link: str | None = None,
               rt_priority: int = 0, rt_cpu: int | None = None) -> dict:
    """One run at ``target``; see the module docstring. ``firmware_gen_dir`` (tests only) builds the
    firmware from another controller than the SIL reference, to prove a mismatch is caught;
    ``realtime_transport(transport)`` (tests only) wraps the real-time link, e.g. to delay replies.
    Raises hil.errors.TargetError (with the target's last output) when the target fails."""
    ctl = SilController(gen_dir)
    link_used = board_link(target, link, realtime)     # a bad choice fails before anything runs
    if rt_priority and not realtime:
        raise ValueError("rt_priority belongs to the real-time mode")
    if realtime and (target == "sil" or fault_rate > 0):
        raise ValueError("the real-time mode needs a link (not sil) and injects no faults")
    sil = None if realtime else (reference or run_sil(ctl, traj, dt, n_steps, make_plant(), x0, x_dot0))
    fw_gen = firmware_gen_dir or gen_dir
    if target == "sil":
        res = sil
    else:
        transport = _transport(target, fw_gen, port, baud, realtime, link)
        kw = {}
        if fault_rate > 0:
            if step_timeout is None:
                step_timeout = FAULT_STEP_TIMEOUT_S
            if timeout_ms == 0:
                timeout_ms = 5000
            kinds = {} if fault_kinds is None else {"kinds": tuple(fault_kinds)}
            transport = FaultyTransport(transport, fault_rate, fault_seed, delay_s=1.5 * step_timeout, **kinds)
        if step_timeout is not None:
            kw["step_timeout"] = step_timeout
        if realtime and realtime_transport is not None:
            transport = realtime_transport(transport)
        with transport:
            link = Link(transport, tlog_path)
            try:
                if realtime:
                    from hil.realtime import run_realtime
                    sw, sb, ss = ctl.safe_output()
                    sched = contextlib.nullcontext()
                    if rt_priority:
                        from hil.rtsched import RealtimeScheduling
                        proc = getattr(transport, "proc", None)
                        sched = RealtimeScheduling(rt_priority, proc.pid if proc is not None else None, rt_cpu)
                    with sched:
                        res = run_realtime(transport, traj, dt, n_steps, make_plant(), x0, x_dot0, link=link,
                                           initial=StepOut(step=-1, w=sw, beta=sb, status=0, cost=0, s=ss),
                                           timeout_ms=timeout_ms, target=target, shutdown=target != "serial")
                    if rt_priority:
                        res.extra["realtime"]["scheduling"] = sched.applied
                else:
                    res = run_lockstep(transport, traj, dt, n_steps, make_plant(), x0, x_dot0, link=link,
                                       timeout_ms=timeout_ms, target=target, shutdown=target != "serial", **kw)
            except TargetError as exc:
                if exc.output:   # the target's own log (QEMU's): the frames it sent last still help
                    exc.output += "\nlast frames received: " + (", ".join(link.last_messages) or "(none)")
                raise exc.with_output(last_output(transport, link)) from None
            finally:
                link.close()
        if realtime:
            sil = run_sil(ctl, traj, dt, n_steps, make_plant(), x0, x_dot0, delay=True,
                          held=res.extra["deadline_miss"])
    faults = {}
    if fault_rate > 0 and target != "sil":
        acc = reconcile(transport.injected_counts(), res)
        faults = {"faults_injected": transport.injected_counts(), "faults_match": acc["match"],
                  "fault_accounting": acc, "fault_rate": fault_rate, "fault_seed": fault_seed}
    rt = {}
    if realtime:
        rt = {"realtime": dict(res.extra["realtime"])}
        if target == "serial":
            from hil.protocol import link_budget
            rt["realtime"]["link_budget"] = link_budget(baud, 1.0 / dt)
    # SIL is the reference: it has no bit-exact verdict of its own (nothing to compare it with).
    cmp = compare_runs(sil, res) if target != "sil" else {"bit_exact": None, "mismatches": None, "first": None}
    c = res.cost.astype(np.float64)
    instr = res.cost_unit == 1 and c.size > 0
    return {"target": target, "steps": res.steps, "bit_exact": cmp["bit_exact"],
            "mismatches": cmp["mismatches"], "first_mismatch": cmp["first"],
            "steps_per_s": res.steps_per_s, "wall_s": res.wall_s,
            "step_instructions_max": int(c.max()) if instr else None,
            "step_instructions_median": float(np.median(c)) if instr else None,
            "cost_unit": res.cost_unit, "retries": res.retries, "stale": res.stale,
            "recoveries": res.recoveries, "link_status": res.link_status, **envelope_counts(res),
            "board_messages": res.extra.get("board_messages", []), **faults, **rt,
            "link": link_used,
            "result": res, "reference": sil}


def last_output(transport, link: Link) -> str:
    """What the user needs to see of a failed target: its exit status, the tail of its stderr or
    QEMU's log, and the last frames the host received from it."""
    parts = []
    proc = getattr(transport, "proc", None)
    if proc is not None:
        code = proc.poll()
        parts.append("process: still running (it stopped answering)" if code is None else
                     f"process: exited with status {code}" + (" (killed by a signal)" if code < 0 else ""))
    log = transport.log_text() if hasattr(transport, "log_text") else ""
    parts.append("stderr/log: " + (tail(log) if log.strip() else "(empty)"))
    parts.append("last frames received: " + (", ".join(link.last_messages) or "(none)"))
    return "\n".join(parts)
