"""Record every frame sent and received to a .tlog (pymavlink's telemetry log format).

A .tlog is a sequence of records: an 8-byte big-endian timestamp in microseconds since the Unix
epoch, then the raw MAVLink frame. ``mavutil.mavlink_connection(path, dialect="tiltctl")`` (after
``hil.protocol.load_dialect()``) and ``mavlogdump.py`` read it.
"""
from __future__ import annotations

import struct
import time
from pathlib import Path


class TlogWriter:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "wb")
        self.frames = 0

    def write(self, frame: bytes, t: float | None = None) -> None:
        usec = int((time.time() if t is None else t) * 1e6)
        self._f.write(struct.pack(">Q", usec))
        self._f.write(frame)
        self.frames += 1

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def read_tlog(path: Path) -> list:
    """All messages of a .tlog through pymavlink's mavutil with the tiltctl dialect."""
    from pymavlink import mavutil

    from .protocol import load_dialect
    load_dialect()
    conn = mavutil.mavlink_connection(str(path), dialect="tiltctl", robust_parsing=True)
    out = []
    while True:
        m = conn.recv_match(blocking=False)
        if m is None:
            break
        out.append(m)
    conn.close()
    return out
