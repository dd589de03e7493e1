"""One call per HIL level, for the `tiltctl hil` command and the end-to-end tests.

    out = run_target("m4f", gen_dir, traj, dt, n_steps, make_plant, x0, x_dot0)
    out["bit_exact"], out["mismatches"], out["steps_per_s"], out["step_instructions_max"]

target: "sil" (in-process), "host" (host firmware on a pty), "m4f" (QEMU mps2-an386), "serial"
(a real board on `port` at `baud`, flashed with the m4f build of the same controller).
make_plant() must return a fresh plant callable plant_step(k, out) -> (x, x_dot) for each run:
every level except "sil" is also run against a SIL reference with its own plant, and the two runs'
actuator commands are compared bit for bit.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .build import build_firmware
from .compare import compare_runs
from .lockstep import LockstepResult, run_lockstep
from .sil import SilController, run_sil
from .transports import PtyTransport, QemuTransport, SerialTransport

QEMU_ICOUNT = "shift=7,align=off,sleep=off"


def run_target(target: str, gen_dir: Path, traj: dict, dt: float, n_steps: int, make_plant, x0, x_dot0,
               *, port: str | None = None, baud: int = 921600, tlog_path: Path | None = None,
               timeout_ms: int = 0, reference: LockstepResult | None = None) -> dict:
    ctl = SilController(gen_dir)
    sil = reference or run_sil(ctl, traj, dt, n_steps, make_plant(), x0, x_dot0)
    if target == "sil":
        res = sil
    else:
        if target == "host":
            transport = PtyTransport([str(build_firmware("host", gen_dir))])
        elif target == "m4f":
            transport = QemuTransport(build_firmware("m4f", gen_dir), icount=QEMU_ICOUNT)
        elif target == "serial":
            if not port:
                raise ValueError("target 'serial' needs port=")
            transport = SerialTransport(port, baud)
        else:
            raise ValueError(f"unknown target {target!r} (sil, host, m4f, serial)")
        with transport:
            res = run_lockstep(transport, traj, dt, n_steps, make_plant(), x0, x_dot0, tlog_path=tlog_path,
                               timeout_ms=timeout_ms, target=target, shutdown=target != "serial")
    cmp = compare_runs(sil, res)
    c = res.cost.astype(np.float64)
    return {"target": target, "steps": res.steps, "bit_exact": cmp["bit_exact"],
            "mismatches": cmp["mismatches"], "first_mismatch": cmp["first"],
            "steps_per_s": res.steps_per_s, "wall_s": res.wall_s,
            "step_instructions_max": int(c.max()) if target == "m4f" and c.size else None,
            "step_instructions_median": float(np.median(c)) if target == "m4f" and c.size else None,
            "cost_unit": res.cost_unit, "retries": res.retries, "stale": res.stale,
            "link_status": res.link_status, "result": res, "reference": sil}
