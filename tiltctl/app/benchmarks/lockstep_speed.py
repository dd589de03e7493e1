"""Where the time of one lockstep step goes, per level, in one run (ratios against SIL: the machine
may be loaded, so only figures of the same run are compared).

    python -m tiltctl.app.benchmarks.lockstep_speed [--steps 1000] [--targets host m4f m4f:uart f405 f405:uart m7 m7:uart]
        [--filler K]

A level is a target of hil.targets, ``target:link`` for a QEMU board's byte path (``m4f``, ``m7``,
``f405`` are their default, the semihosting link; ``m4f:uart`` etc. the UART). Each level flies the same flight (the
exact-model controller, maneuver 5, the Python plant); the wall time of a step is split by timing
wrappers around the plant callback and the transport:

* plant:  the Python plant integrating one step (the harness's own work, the same at every level);
* write:  the host writing one TILT_STEP_IN (one write call per frame);
* wait:   from the write to the TILT_STEP_OUT's last byte read, split into
  * first: from the write to the reply's first byte read: the frame through the link (pty, QEMU's
           character back end and UART model, or the semihosting FIFO), the guest parsing it,
           stepping, and the first byte of its reply coming back;
  * rest:  from the reply's first byte to its last (the guest sending 53 bytes: one at a time
           through QEMU's UART model, one trap on the semihosting link);
* other:  the rest (packing, parsing on the host, bookkeeping).

``--filler K`` adds a row per level with K zero bytes sent ahead of every frame (the firmware's
parser skips them): (first(K) - first(0)) / K is what one received byte costs on that path.

The guest's share of ``wait`` is given in instructions (-icount: exact): the step itself
(TILT_STEP_OUT.cost) is a few thousand, the same on every byte path. On the semihosting link the
whole wait (the FIFO hops, the two traps, the guest's parse, step and reply) bounds the guest's
share from above; the UART path's wait beyond it is QEMU moving bytes one at a time (its UART models
accept one received byte per main-loop pass and write each sent byte on its own).
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from hil.transports import TransportWrapper

DT = 1e-3


class Timed:
    """Adds the time spent in ``fn`` to ``self.s``."""

    def __init__(self, fn):
        self.fn, self.s, self.n = fn, 0.0, 0

    def __call__(self, *a, **kw):
        t = time.perf_counter()
        try:
            return self.fn(*a, **kw)
        finally:
            self.s += time.perf_counter() - t
            self.n += 1


class TimedTransport(TransportWrapper):
    """A transport whose write and read calls are timed (the reads are the waiting for the reply),
    with each exchange's time to the first byte read and from there to the last; ``filler`` zero
    bytes go ahead of every frame."""

    def __init__(self, inner, filler: int = 0):
        super().__init__(inner)
        self.filler = bytes(filler)
        self.write = Timed(self._write)
        self.read = Timed(self._read)
        self.first_s = self.rest_s = 0.0
        self.exchanges = 0
        self._sent = self._first = self._last = None

    def _write(self, data: bytes) -> None:
        self._end_exchange()
        self.inner.write(self.filler + data)
        self._sent = time.perf_counter()

    def _read(self, timeout: float) -> bytes:
        data = self.inner.read(timeout)
        if data and self._sent is not None:
            self._last = time.perf_counter()
            self._first = self._first or self._last
        return data

    def _end_exchange(self) -> None:
        if self._first is not None:
            self.first_s += self._first - self._sent
            self.rest_s += self._last - self._first
            self.exchanges += 1
        self._sent = self._first = self._last = None


def measure(level: str, gen, n_steps: int, filler: int = 0) -> dict:
    from hil import targets as tg
    from hil.lockstep import run_lockstep
    from hil.plant_link import PlantLink, traj_dict
    from hil.sil import SilController, run_sil
    from tiltctl.vehicle.plant import Challenges
    from tiltctl.vehicle.trajectory import maneuver
    target, _, link = level.partition(":")
    traj = maneuver(5)
    plant = Timed(PlantLink(traj, Challenges(), 1, DT))
    x0 = np.zeros(6, np.float32)
    if target == "sil":
        res = run_sil(SilController(gen), traj_dict(traj), DT, n_steps, plant, x0, x0)
        tr = None
    else:
        tr = TimedTransport(tg._transport(target, gen, None, 921600, False, link or None), filler)
        with tr:
            t_boot = time.perf_counter()
            res = run_lockstep(tr, traj_dict(traj), DT, n_steps, plant, x0, x0, shutdown=True)
            boot = time.perf_counter() - t_boot - res.wall_s
            tr._end_exchange()
    per = 1e3 / n_steps
    out = {"target": level + (f"+{filler}" if filler else ""), "link": tg.board_link(target, link or None, False),
           "filler_bytes": filler, "steps_per_s": res.steps_per_s, "step_ms": res.wall_s * per,
           "plant_ms": plant.s * per}
    if tr is not None:
        # the upload and status exchanges outside the timed loop are a few frames: not subtracted
        out.update(write_ms=tr.write.s * per, wait_ms=tr.read.s * per, reads_per_step=tr.read.n / n_steps,
                   boot_and_upload_s=boot, wait_first_ms=tr.first_s / tr.exchanges * 1e3,
                   wait_rest_ms=tr.rest_s / tr.exchanges * 1e3)
        out["other_ms"] = out["step_ms"] - out["plant_ms"] - out["write_ms"] - out["wait_ms"]
    else:
        out["other_ms"] = out["step_ms"] - out["plant_ms"]   # the C step through ctypes, bookkeeping
    if res.cost_unit == 1:
        out["step_instructions_median"] = float(np.median(res.cost))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--targets", nargs="+", default=["host", "m4f", "m4f:uart", "f405", "f405:uart", "m7", "m7:uart"],
                    help="levels: a target, or target:link for a QEMU board's byte path (semihost, uart)")
    ap.add_argument("--filler", type=int, default=0, metavar="K",
                    help="also each level with K zero bytes ahead of every frame (the cost of a received byte)")
    ap.add_argument("--gen", help="an exported controller folder (default: the exact-model controller)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    from pathlib import Path
    from tiltctl.app.export import exact_controller
    gen = Path(args.gen) if args.gen else exact_controller()
    rows = [measure(t, gen, args.steps) for t in ["sil", *args.targets]]
    if args.filler > 0:
        rows += [measure(t, gen, args.steps, args.filler) for t in args.targets]
    sil = rows[0]["steps_per_s"]
    for r in rows:
        r["ratio_vs_sil"] = r["steps_per_s"] / sil
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'level':13s} {'steps/s':>8s} {'vs SIL':>7s} {'step ms':>8s} {'plant':>7s} {'write':>7s} "
          f"{'wait':>7s} {'first':>7s} {'rest':>7s} {'other':>7s} {'reads':>6s} {'instr':>7s}")
    for r in rows:
        f = lambda k: f"{r[k]:7.3f}" if k in r else "      -"  # noqa: E731
        print(f"{r['target']:13s} {r['steps_per_s']:8.0f} {r['ratio_vs_sil']:7.3f} {r['step_ms']:8.3f} "
              f"{f('plant_ms')} {f('write_ms')} {f('wait_ms')} {f('wait_first_ms')} {f('wait_rest_ms')} {f('other_ms')} "
              f"{r.get('reads_per_step', float('nan')):6.1f} {r.get('step_instructions_median', float('nan')):7.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
