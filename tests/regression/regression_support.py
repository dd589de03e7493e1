"""Shared by the regression tests: the host firmware with the real exact controller on a pty, and a
few frames built by hand (what an independent MAVLink client could send).

Nothing here skips: a missing gcc fails the test that needs it, loudly.
"""
from __future__ import annotations

import shutil
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent.parent
FAILSAFE = -10
TRAJ = {"amplitude": [0.5, 0.4, 0.3, 0.1, 0.1, 0.2],
        "frequency": [1.0, 2.0, 0.5, 3.0, 1.5, 0.7],
        "phase": [0.0, 0.1, 0.2, 0.3, 0.4, 0.5],
        "offset": [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]}
DT = 1e-3


def require_tool(tool: str) -> str:
    path = shutil.which(tool)
    if path is None:
        pytest.fail(f"{tool} is required by this test and is not on PATH", pytrace=False)
    return path


def exact_gen_dir() -> Path:
    from shared_gen import exact_gen
    return exact_gen()


def host_firmware() -> Path:
    """The host firmware (firmware_c, board host) with the exact-model controller."""
    require_tool("gcc")
    require_tool("make")
    from hil.build import build_firmware
    return build_firmware("host", exact_gen_dir())


@contextmanager
def firmware_link(fw: Path):
    """A Link to a freshly started host firmware, its boot HEARTBEAT and TILT_STATUS consumed;
    on leaving, the firmware is asked to shut down and must exit with status 0."""
    from hil.lockstep import Link
    from hil.transports import PtyTransport
    with PtyTransport([str(fw)]) as t:
        link = Link(t)
        assert link.wait_for("HEARTBEAT", 5.0) is not None
        assert link.wait_for("TILT_STATUS", 5.0) is not None
        yield link
        assert t.proc.poll() is None, "the firmware died"
        link.shutdown()
        assert t.wait(5.0) == 0


def collect(link, seconds: float) -> list:
    """Every good message the target sends within `seconds`."""
    out = []
    deadline = time.monotonic() + seconds
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return out
        m = link.recv(left)
        if m is not None:
            out.append(m)


def step_outs(msgs) -> list:
    from hil.lockstep import decode_step_out
    return [decode_step_out(m) for m in msgs if m.get_type() == "TILT_STEP_OUT"]


def status_delta(before: dict, after: dict) -> dict:
    return {k: after[k] - before[k] for k in before if k != "millis"}


def upload(link, traj: dict = TRAJ, dt: float = DT, timeout_ms: int = 0, timeout: float = 2.0):
    """Send one TILT_TRAJ; return (TILT_TRAJ_ACK as a dict, the other messages received before it).
    Unlike hil.lockstep.upload_trajectory it neither retries nor raises on a rejection."""
    from hil import protocol
    from hil.lockstep import msg_dict
    others = []
    link.send(protocol.pack_traj(link.mav, traj, dt, timeout_ms=timeout_ms))
    ack = link.wait_for("TILT_TRAJ_ACK", timeout, on_other=others.append)
    assert ack is not None, "no TILT_TRAJ_ACK"
    return msg_dict(ack), others


def step(link, k: int, x, x_dot, timeout: float = 2.0):
    """Send TILT_STEP_IN(k); return (the answer to step k, failsafe reports received meanwhile)."""
    from hil import protocol
    from hil.lockstep import decode_step_out
    link.send(protocol.pack_step_in(link.mav, k, x, x_dot))
    reports = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = link.wait_for("TILT_STEP_OUT", deadline - time.monotonic())
        if m is None:
            break
        so = decode_step_out(m)
        if so.status == FAILSAFE:
            reports.append(so)
        elif so.step == k:
            return so, reports
    raise AssertionError(f"no answer to step {k}")


def bits(a) -> list[int]:
    import numpy as np
    return np.asarray(a, np.float32).view(np.uint32).tolist()
