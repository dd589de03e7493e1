"""Regression (found by fault injection, hil/faults.py kind "garbage"): bytes between frames were
skipped by mavlink's parser without any count, so line noise on the host->target link was invisible
on the target (INVARIANTS.md 2 says bytes the parser drops are counted). Fixed in tilt_fw.c: every
byte that is not a start byte while the parser is idle counts in stats.parse_errors.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent.parent.parent


def _exact() -> Path:
    from shared_gen import exact_gen
    return exact_gen()


def test_garbage_bytes_between_frames_are_counted_exactly():
    if shutil.which("gcc") is None:
        pytest.fail("gcc is required by this test", pytrace=False)
    from hil.build import build_firmware
    from hil.lockstep import Link
    from hil.transports import PtyTransport
    fw = build_firmware("host", _exact())
    with PtyTransport([str(fw)]) as t:
        link = Link(t)
        assert link.wait_for("HEARTBEAT", 5.0) is not None
        assert link.wait_for("TILT_STATUS", 5.0) is not None   # the boot announcement
        st0 = link.request_status()
        noise = bytes(range(0, 0xFD)) + b"\xff\x00\x01"      # 256 bytes, no start byte (0xFD/0xFE)
        t.write(noise)
        st1 = link.request_status()
        assert st1["parse_errors"] - st0["parse_errors"] == len(noise)
        assert st1["bad_crc"] == st0["bad_crc"] and st1["unknown_id"] == st0["unknown_id"]
        link.shutdown()
        assert t.wait(5.0) == 0
