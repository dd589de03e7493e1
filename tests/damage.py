"""Damaged-file generation shared by the property tests of every file parser (trajectory, model
directory, data set: tests/test_damaged_files.py; the three flight-log readers:
tests/ecosystem/test_flight_logs.py). On the import path through pyproject's pytest ``pythonpath``."""
from __future__ import annotations

from hypothesis import strategies as st

# One damage: (kind, position as a fraction of the file, bytes); one to four damages a file.
damage = st.lists(st.tuples(st.sampled_from(["flip", "cut", "insert", "zero"]), st.floats(0, 1),
                            st.binary(min_size=1, max_size=8)), min_size=1, max_size=4)


def damaged(data: bytes, damages) -> bytes:
    """``data`` with each damage applied in turn (a flipped byte, a cut, inserted or zeroed bytes)."""
    b = bytearray(data)
    for kind, where, payload in damages:
        i = min(int(where * len(b)), max(len(b) - 1, 0))
        if kind == "flip" and b:
            b[i] ^= payload[0] or 0x01
        elif kind == "cut":
            del b[i:]
        elif kind == "insert":
            b[i:i] = payload
        elif kind == "zero" and b:
            b[i:i + len(payload)] = bytes(min(len(payload), len(b) - i))
    return bytes(b)
