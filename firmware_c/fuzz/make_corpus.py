"""Write the seed corpus of fuzz_link.c (firmware_c/fuzz/corpus/) from real frames. Run once:

    .venv/bin/python firmware_c/fuzz/make_corpus.py

Frames are packed by the project's pymavlink dialect (hil.protocol) exactly as the harness sends
them: a TILT_TRAJ of the HIL tests' trajectory, then TILT_STEP_IN frames of a short flight's states.
Raw-mode files start with 0x00, structured-mode files with 0x01 (see fuzz_link.c).
"""
from __future__ import annotations

import struct
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent))

from hil import protocol  # noqa: E402

TRAJ = {"amplitude": [0.5, 0.4, 0.3, 0.1, 0.1, 0.2], "frequency": [1.0, 2.0, 0.5, 3.0, 1.5, 0.7],
        "phase": [0.0, 0.1, 0.2, 0.3, 0.4, 0.5], "offset": [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]}


def states(n):
    k = np.arange(n)[:, None]
    x = (0.01 * np.sin(0.1 * k + np.arange(6))).astype(np.float32)
    x[:, 2] += 1.0
    xd = (0.05 * np.cos(0.1 * k + np.arange(6))).astype(np.float32)
    return x, xd


def main() -> None:
    out = HERE / "corpus"
    out.mkdir(exist_ok=True)
    mav = protocol.new_mav()
    traj = protocol.pack_traj(mav, TRAJ, 1e-3, timeout_ms=50)
    x, xd = states(6)
    steps = [protocol.pack_step_in(mav, k, x[k], xd[k]) for k in range(6)]
    files = {
        "raw_traj_steps": b"\0" + traj + b"".join(steps),
        "raw_traj_repeat_out_of_order": b"\0" + traj + steps[0] + steps[1] + steps[1] + steps[4] + steps[2],
        "raw_status_shutdown": b"\0" + protocol.pack_request_status(mav) + protocol.pack_request_heartbeat(mav)
                               + traj + steps[0] + protocol.pack_shutdown(mav),
        "raw_failsafe": b"\0" + traj + steps[0] + b"\0\xff\0\xff" + steps[1],
        "raw_nan_step": b"\0" + traj + protocol.pack_step_in(mav, 0, np.full(6, np.nan), np.full(6, np.inf)),
    }
    # structured: [sel][len][payload], payloads in the wire layout (fields sorted by size, floats raw)
    traj_payload = struct.pack("<24f", *sum((TRAJ[k] for k in ("amplitude", "frequency", "phase", "offset")), [])) \
        + struct.pack("<fHB", 1e-3, 50, 0)
    rec = bytes([1, len(traj_payload)]) + traj_payload
    for k in range(4):
        p = struct.pack("<I6f6f", k, *x[k], *xd[k])
        rec += bytes([0 | 0x08, len(p)]) + p
    files["struct_traj_steps"] = b"\x01" + rec
    files["struct_failsafe"] = b"\x01" + rec + bytes([0x10 | 0x08 | 0, 52]) + struct.pack("<I6f6f", 0, *x[4], *xd[4])
    for name, data in files.items():
        (out / name).write_bytes(data)
        print(f"{name}: {len(data)} bytes")


if __name__ == "__main__":
    main()
