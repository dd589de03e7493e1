"""Regression (found by libFuzzer, firmware_c/fuzz/fuzz_link.c): a COMMAND_LONG whose param1 is NaN,
infinite or outside int32 (here -5.3e16, 3e9) made handle_command convert it with (int32_t), which is
undefined behaviour (UBSan: "outside the range of representable values of type 'int'"). Fixed in
tilt_fw.c by param_to_i32 (out of range -> INT32_MIN, no id). Each crash-* file here must now run
cleanly through the sanitized fuzz target, and the host firmware must answer a NaN request as an
unknown command and keep running.
"""
from __future__ import annotations

import importlib.util
import shutil
import subprocess
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent.parent


def _builder():
    spec = importlib.util.spec_from_file_location("build_fuzz", REPO / "firmware_c" / "fuzz" / "build_fuzz.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_crash_inputs_run_clean_under_sanitizers():
    if shutil.which("clang") is None:
        pytest.fail("clang (with libFuzzer) is required by this test and is not on PATH", pytrace=False)
    exe = _builder().build()
    crashes = sorted(HERE.glob("crash-*"))
    assert len(crashes) >= 4
    proc = subprocess.run([str(exe), *map(str, crashes)], capture_output=True, text=True, timeout=120)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "runtime error" not in out and "ERROR:" not in out, out[-4000:]


def test_host_firmware_survives_nan_command_param():
    if shutil.which("gcc") is None:
        pytest.fail("gcc is required by this test", pytrace=False)
    from hil import protocol
    from hil.build import build_firmware
    from hil.lockstep import Link
    from hil.transports import PtyTransport
    fw = build_firmware("host", _builder().exact_gen_dir())
    mod = protocol.load_dialect()
    with PtyTransport([str(fw)]) as t:
        link = Link(t)
        assert link.wait_for("HEARTBEAT", 5.0) is not None
        assert link.wait_for("TILT_STATUS", 5.0) is not None   # the boot announcement
        mav = protocol.new_mav()
        for p1 in (float("nan"), float("inf"), -5.3e16, 3e9):
            link.send(mav.command_long_encode(1, 1, mod.MAV_CMD_REQUEST_MESSAGE, 0, p1, 0, 0, 0, 0, 0, 0).pack(mav))
            link.send(mav.command_long_encode(1, 1, mod.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0, p1, 0, 0, 0, 0, 0,
                                              0).pack(mav))
        st = link.request_status()
        assert st is not None and st["unknown_id"] == 8, st
        assert t.proc.poll() is None
        link.shutdown()
        assert t.wait(5.0) == 0
